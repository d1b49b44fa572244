"""Normals and region growing into smooth segments (seed 004, section 4.2).

Region growing is the breadth-first kind of Rabbani et al. (the paper's [5], as in
CGAL): two neighbouring points join when both are locally flat (low surface
variation), their normals agree within an angle, and each lies close to the other's
tangent plane.  Written as connected components of the k-nearest-neighbour graph whose
edges pass those tests, which is exactly the set of points a BFS from every seed would
reach, computed without a Python loop.  A segment may be planar or curved (a cylinder
wall grows smoothly); :mod:`pcrecon.facades.recognize` decides which with the Hough
transforms and splits segments that neither primitive explains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True)
class Normals:
    """Per-point PCA normals.

    Attributes
    ----------
    normals : (n, 3) float64 unit vectors (z >= 0, so a wall's normal is horizontal-ish)
    curvature : (n,) float64
        Surface variation ``l0 / (l0 + l1 + l2)`` of the neighbourhood covariance (0 flat).
    spacing : float
        Median distance to the nearest neighbour (m).
    """

    normals: np.ndarray
    curvature: np.ndarray
    spacing: float


def estimate_normals(xyz: np.ndarray, k: int = 16, tree=None, neighbors=None) -> Normals:
    """PCA normals over the k nearest neighbours.

    Parameters
    ----------
    xyz : (n, 3) float64 metres
    k : int
        Neighbourhood size (including the point itself).
    neighbors : (dist, idx) of a k-nearest-neighbour query with at least k columns, optional
        Reused instead of querying again.
    """
    from scipy.spatial import cKDTree

    from pcrecon.geometry.neighbourhoods import neighbourhood_pca

    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if k < 3:
        raise InvalidParameter(f"normals need k >= 3 neighbours, got {k}")
    if n < 3:
        return Normals(np.tile([0, 0, 1.0], (n, 1)), np.ones(n), 0.0)
    k = min(k, n)
    if neighbors is not None and neighbors[1].shape[1] >= k:
        dist, idx = neighbors[0][:, :k], neighbors[1][:, :k]
    else:
        tree = tree or cKDTree(xyz)
        dist, idx = tree.query(xyz, k=k)
    spacing = float(np.median(dist[:, 1])) if k > 1 else 0.0
    w, v = neighbourhood_pca(xyz, idx)
    normals = v[:, :, 0].copy()
    tot = w.sum(axis=1)
    curv = np.where(tot > 0, w[:, 0] / np.maximum(tot, 1e-30), 1.0)
    normals[normals[:, 2] < 0] *= -1
    return Normals(normals, curv, spacing)


def grow_regions(xyz: np.ndarray, normals: np.ndarray, curvature: np.ndarray, k: int = 12,
                 angle: float = np.radians(12.0), max_curvature: float = 0.05,
                 dist: float = 0.05, max_link: float = 1.0, min_points: int = 30,
                 tree=None, neighbors=None) -> np.ndarray:
    """Smooth region growing.

    Parameters
    ----------
    xyz, normals : (n, 3) float64
    curvature : (n,) float64
    k : int
        Neighbours considered for growing.
    angle : float
        Maximum angle (radians) between neighbouring normals.
    max_curvature : float
        Points above this surface variation (edges, vegetation) neither seed nor join.
    dist : float
        Maximum distance (m) of a neighbour to the point's tangent plane.
    max_link : float
        Neighbours farther than this (m) are not linked (gaps split regions).
    min_points : int
        Smaller components are discarded (label -1).
    neighbors : (dist, idx), optional
        A k-nearest-neighbour query to reuse (at least ``k`` columns).

    Returns
    -------
    (n,) int64
        Segment id per point, 0..s-1 ordered by decreasing size (ties: lowest point index),
        -1 for unsegmented points.
    """
    from scipy.spatial import cKDTree

    from pcrecon.geometry.graphs import components

    n = len(xyz)
    labels = np.full(n, -1, np.int64)
    if n < 2:
        return labels
    k = min(k, n)
    if neighbors is not None and neighbors[1].shape[1] >= k:
        d, idx = neighbors[0][:, :k], neighbors[1][:, :k]
    else:
        tree = tree or cKDTree(xyz)
        d, idx = tree.query(xyz, k=k)
    flat = curvature <= max_curvature
    i = np.repeat(np.arange(n), k - 1)
    j = idx[:, 1:].ravel()
    dd = d[:, 1:].ravel()
    ok = (j < n) & (dd <= max_link)
    i, j, dd = i[ok], j[ok], dd[ok]
    ok = flat[i] & flat[j]
    i, j = i[ok], j[ok]
    cosang = np.abs(np.einsum("ij,ij->i", normals[i], normals[j]))
    diff = xyz[j] - xyz[i]
    off_i = np.abs(np.einsum("ij,ij->i", diff, normals[i]))
    off_j = np.abs(np.einsum("ij,ij->i", diff, normals[j]))
    ok = (cosang >= np.cos(angle)) & (off_i <= dist) & (off_j <= dist)
    ncomp, comp = components(n, i[ok], j[ok])
    comp = np.where(flat, comp, -1)
    sizes = np.bincount(comp[comp >= 0], minlength=ncomp)
    first = np.full(ncomp, n, np.int64)
    np.minimum.at(first, comp[comp >= 0], np.flatnonzero(comp >= 0))
    order = np.lexsort((first, -sizes))
    order = order[sizes[order] >= min_points]
    remap = np.full(ncomp, -1, np.int64)
    remap[order] = np.arange(len(order))
    labels[comp >= 0] = remap[comp[comp >= 0]]
    return labels
