"""DBSCAN clustering of edge candidates (seed 000, section 4.3)."""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter


def dbscan(xyz: np.ndarray, eps: float, min_samples: int = 4) -> np.ndarray:
    """DBSCAN labels of points, -1 for noise, clusters numbered by decreasing size.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    eps : float, metres
        Neighbourhood radius (the paper: 5-6 cm at 3 cm voxels).
    min_samples : int
        Points within ``eps`` (the point included) that make a core point.

    Returns
    -------
    (n,) int64
    """
    if not eps > 0:
        raise InvalidParameter(f"DBSCAN eps must be > 0 metres, got {eps}")
    if min_samples < 1:
        raise InvalidParameter(f"DBSCAN min_samples must be >= 1, got {min_samples}")
    xyz = np.asarray(xyz, float)
    if len(xyz) == 0:
        return np.zeros(0, np.int64)
    from sklearn.cluster import DBSCAN

    raw = DBSCAN(eps=eps, min_samples=min_samples, algorithm="kd_tree", n_jobs=-1).fit_predict(xyz)
    # renumber by decreasing size (ties by first point) so labels are stable
    labels = np.full(len(xyz), -1, np.int64)
    ids, first, counts = np.unique(raw[raw >= 0], return_index=True, return_counts=True)
    order = np.lexsort((first, -counts))
    remap = np.full(raw.max() + 2 if len(ids) else 1, -1, np.int64)
    remap[ids[order]] = np.arange(len(ids))
    ok = raw >= 0
    labels[ok] = remap[raw[ok]]
    return labels
