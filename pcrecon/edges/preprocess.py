"""Pre-processing of the edges method: statistical outlier removal, voxel down-sampling.

Voxel centroids are the shared ones of :mod:`pcrecon.preprocess`.
:func:`outliers_and_spacing` does the SOR (Open3D's parallel implementation of the
filter of :func:`pcrecon.geometry.neighbourhoods.statistical_outlier_mask`) and
measures the point spacing on the kept points (the single most expensive step of
the method, done once).
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter


def voxel_downsample(xyz: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel centroids (m, 3) and the voxel of each input point (n,) int64."""
    from pcrecon.preprocess import voxel_downsample as shared

    if not size > 0:
        raise InvalidParameter(f"voxel size must be > 0 metres, got {size}")
    c, inv = shared(xyz, size)
    return np.asarray(c, float), np.asarray(inv, np.int64)


def outliers_and_spacing(xyz: np.ndarray, k: int = 16, std_ratio: float = 2.0,
                         sample: int = 20000, seed: int = 0, return_tree: bool = False):
    """Statistical outlier removal and the median nearest-neighbour distance.

    The filter is :func:`pcrecon.geometry.neighbourhoods.statistical_outlier_mask` with
    its Open3D engine (a point is an outlier when its mean distance to its ``k``
    neighbours exceeds ``mean + std_ratio * std`` of that statistic; 2.5x less CPU
    than a scipy query of 17 neighbours); the spacing is measured on a random sample
    of kept points.

    Returns
    -------
    keep : (n,) bool
    spacing : float, metres
        Median distance to the nearest neighbour (NaN for tiny clouds).
    tree : scipy.spatial.cKDTree, only with ``return_tree``
        kd-tree of the kept points ``xyz[keep]`` (reused by later stages).
    """
    from scipy.spatial import cKDTree

    from pcrecon.geometry.neighbourhoods import statistical_outlier_mask

    if k < 1 or not std_ratio > 0:
        raise InvalidParameter(f"outlier removal needs k >= 1 and std_ratio > 0, got {k}, {std_ratio}")
    n = len(xyz)
    if n <= k + 1:
        keep = np.ones(n, bool)
        return (keep, float("nan"), cKDTree(xyz)) if return_tree else (keep, float("nan"))
    keep = statistical_outlier_mask(xyz, k=k, std_ratio=std_ratio, engine="open3d")
    x = xyz[keep]
    tree = cKDTree(x)
    rng = np.random.default_rng(seed)
    sel = np.arange(len(x)) if len(x) <= sample else rng.choice(len(x), sample, replace=False)
    d2, _ = tree.query(x[sel], k=2, workers=-1)
    spacing = float(np.median(d2[:, 1])) if len(x) > 1 else float("nan")
    return (keep, spacing, tree) if return_tree else (keep, spacing)
