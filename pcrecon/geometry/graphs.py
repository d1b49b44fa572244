"""Graphs given as index pairs: connected components.

The one "components from index pairs" of the tree (scipy's
``connected_components`` over a sparse adjacency), used by region growing,
footprint grouping, tube linking and mesh splitting.
"""

from __future__ import annotations

import numpy as np


def components(n: int, i, j=None) -> tuple[int, np.ndarray]:
    """Connected components of an undirected graph on ``n`` nodes.

    Parameters
    ----------
    n : int
        Number of nodes (0..n-1); nodes without an edge are components of their own.
    i, j : (e,) int arrays, or ``i`` an (e, 2) int array of pairs and ``j`` None
        Edge ends.

    Returns
    -------
    (count, labels) : (int, (n,) int32)
        Labels 0..count-1, numbered in order of each component's lowest node.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if j is None:
        pairs = np.asarray(i, dtype=np.int64).reshape(-1, 2)
        i, j = pairs[:, 0], pairs[:, 1]
    i = np.asarray(i, dtype=np.int64).ravel()
    j = np.asarray(j, dtype=np.int64).ravel()
    if len(i) == 0:
        return int(n), np.arange(n, dtype=np.int32)
    g = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    count, labels = connected_components(g, directed=False)
    return int(count), labels


def face_components(faces: np.ndarray, n_vertices: int) -> list[np.ndarray]:
    """The triangles of each vertex-connected component of a mesh.

    Parameters
    ----------
    faces : (f, 3) int
    n_vertices : int

    Returns
    -------
    list of (f_i, 3) int64
        In order of each component's first triangle.
    """
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    if not len(faces):
        return []
    nf = len(faces)
    # triangle t and vertex v are nodes t and nf + v of one bipartite graph
    _, label = components(nf + max(int(n_vertices), 1), np.repeat(np.arange(nf), 3), nf + faces.ravel())
    label = label[:nf]
    order = list(dict.fromkeys(label.tolist()))
    return [faces[label == c] for c in order]
