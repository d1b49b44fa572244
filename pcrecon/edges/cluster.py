"""DBSCAN clustering of edge candidates (seed 000, section 4.3).

``backend="scipy"`` (default) is DBSCAN written on a kd-tree and a sparse
connected-components pass, without importing scikit-learn (about 2 s): core
points have ``min_samples`` neighbours within ``eps``, the point included;
clusters are the connected components of core points; a border point (within
``eps`` of a core point, not core itself) joins the cluster of its *nearest*
core neighbour.  Core points and noise are exactly scikit-learn's; a border
point within ``eps`` of two clusters may differ, because scikit-learn gives it
to whichever cluster its expansion reaches first (it depends on the order of
the points), where this gives it to the nearer one (independent of order).
``backend="sklearn"`` calls :class:`sklearn.cluster.DBSCAN`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter

BACKENDS = ("scipy", "sklearn")


def _renumber(raw: np.ndarray) -> np.ndarray:
    # clusters numbered by decreasing size (ties: lowest first point), -1 kept
    labels = np.full(len(raw), -1, np.int64)
    ok = raw >= 0
    if not ok.any():
        return labels
    ids, first, counts = np.unique(raw[ok], return_index=True, return_counts=True)
    order = np.lexsort((first, -counts))
    remap = np.full(int(raw.max()) + 1, -1, np.int64)
    remap[ids[order]] = np.arange(len(ids))
    labels[ok] = remap[raw[ok]]
    return labels


def dbscan(xyz: np.ndarray, eps: float, min_samples: int = 4, backend: str = "scipy") -> np.ndarray:
    """DBSCAN labels of points, -1 for noise, clusters numbered by decreasing size.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    eps : float, metres
        Neighbourhood radius (the paper: 5-6 cm at 3 cm voxels).
    min_samples : int
        Points within ``eps`` (the point included) that make a core point.
    backend : {"scipy", "sklearn"}

    Returns
    -------
    (n,) int64
    """
    if not eps > 0:
        raise InvalidParameter(f"DBSCAN eps must be > 0 metres, got {eps}")
    if min_samples < 1:
        raise InvalidParameter(f"DBSCAN min_samples must be >= 1, got {min_samples}")
    if backend not in BACKENDS:
        raise InvalidParameter(f"DBSCAN backend must be one of {BACKENDS}, got {backend!r}")
    xyz = np.asarray(xyz, float)
    n = len(xyz)
    if n == 0:
        return np.zeros(0, np.int64)
    if backend == "sklearn":
        from sklearn.cluster import DBSCAN

        raw = DBSCAN(eps=eps, min_samples=min_samples, algorithm="kd_tree").fit_predict(xyz)
        return _renumber(np.asarray(raw, np.int64))
    from scipy.spatial import cKDTree

    from pcrecon.geometry.graphs import components

    tree = cKDTree(xyz)
    pairs = tree.query_pairs(eps, output_type="ndarray")
    deg = np.bincount(pairs.ravel(), minlength=n) + 1  # + the point itself
    core = deg >= min_samples
    raw = np.full(n, -1, np.int64)
    if core.any():
        cc = pairs[core[pairs[:, 0]] & core[pairs[:, 1]]]
        _, comp = components(n, cc)
        raw[core] = comp[core]
        # border points: the cluster of their nearest core neighbour
        border = np.flatnonzero(~core & (deg > 1))
        if len(border):
            a = np.concatenate([pairs[:, 0], pairs[:, 1]])
            b = np.concatenate([pairs[:, 1], pairs[:, 0]])
            sel = np.isin(a, border) & core[b]
            a, b = a[sel], b[sel]
            if len(a):
                d = np.linalg.norm(xyz[a] - xyz[b], axis=1)
                order = np.lexsort((d, a))
                a, b = a[order], b[order]
                first = np.concatenate([[True], a[1:] != a[:-1]])
                raw[a[first]] = comp[b[first]]
    return _renumber(raw)
