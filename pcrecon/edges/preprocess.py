"""Pre-processing of the edges method: statistical outlier removal, voxel down-sampling.

Uses the shared :mod:`pcrecon.preprocess` when it is available and falls back to
equivalent local implementations otherwise (same definitions: SOR on the mean
distance to k neighbours, voxel centroids).  :func:`outliers_and_spacing` does
the SOR and measures the point spacing from the same neighbour query (the
single most expensive step of the method, done once).
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter


def outlier_mask(xyz: np.ndarray, k: int = 16, std_ratio: float = 2.0) -> np.ndarray:
    """(n,) bool, True for points kept by statistical outlier removal."""
    try:
        from pcrecon.preprocess import statistical_outlier_mask
    except ImportError:
        statistical_outlier_mask = None
    if statistical_outlier_mask is not None:
        return np.asarray(statistical_outlier_mask(xyz, k=k, std_ratio=std_ratio), bool)
    from scipy.spatial import cKDTree

    k = min(k, len(xyz) - 1)
    if k < 1:
        return np.ones(len(xyz), bool)
    d, _ = cKDTree(xyz).query(xyz, k=k + 1, workers=-1)
    m = d[:, 1:].mean(axis=1)
    return m <= m.mean() + std_ratio * m.std()


def voxel_downsample(xyz: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel centroids (m, 3) and the voxel of each input point (n,) int64."""
    if not size > 0:
        raise InvalidParameter(f"voxel size must be > 0 metres, got {size}")
    try:
        from pcrecon.preprocess import voxel_downsample as shared
    except ImportError:
        shared = None
    if shared is not None:
        c, inv = shared(xyz, size)
        return np.asarray(c, float), np.asarray(inv, np.int64)
    keys = np.floor((xyz - xyz.min(axis=0)) / size).astype(np.int64)
    _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    c = np.zeros((len(counts), 3))
    np.add.at(c, inv, xyz)
    return c / counts[:, None], inv.astype(np.int64)


def estimate_spacing(xyz: np.ndarray, sample: int = 20000, seed: int = 0) -> float:
    """Median nearest-neighbour distance of a random sample, metres."""
    try:
        from pcrecon.preprocess import estimate_spacing as shared
    except ImportError:
        shared = None
    if shared is not None:
        return float(shared(xyz, sample=sample, seed=seed))
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    sel = xyz if len(xyz) <= sample else xyz[rng.choice(len(xyz), sample, replace=False)]
    d, _ = cKDTree(xyz).query(sel, k=2, workers=-1)
    return float(np.median(d[:, 1]))


def outliers_and_spacing(xyz: np.ndarray, k: int = 16, std_ratio: float = 2.0,
                         sample: int = 20000, seed: int = 0, return_tree: bool = False):
    """Statistical outlier removal and the median nearest-neighbour distance.

    Same filter as :func:`pcrecon.preprocess.statistical_outlier_mask`: a point
    is an outlier when its mean distance to its ``k`` neighbours exceeds
    ``mean + std_ratio * std`` of that statistic.  Open3D's parallel C++
    implementation is used when available (2.5x less CPU than a scipy query of
    17 neighbours); the spacing is measured on a random sample of kept points.

    Returns
    -------
    keep : (n,) bool
    spacing : float, metres
        Median distance to the nearest neighbour (NaN for tiny clouds).
    tree : scipy.spatial.cKDTree, only with ``return_tree``
        kd-tree of the kept points ``xyz[keep]`` (reused by later stages).
    """
    from scipy.spatial import cKDTree

    if k < 1 or not std_ratio > 0:
        raise InvalidParameter(f"outlier removal needs k >= 1 and std_ratio > 0, got {k}, {std_ratio}")
    n = len(xyz)
    if n <= k + 1:
        keep = np.ones(n, bool)
        return (keep, float("nan"), cKDTree(xyz)) if return_tree else (keep, float("nan"))
    try:
        import open3d as o3d
    except ImportError:  # pragma: no cover - open3d is a dependency
        o3d = None
    if o3d is not None:
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(xyz)))
        _, ind = pcd.remove_statistical_outlier(nb_neighbors=k, std_ratio=std_ratio)
        keep = np.zeros(n, bool)
        keep[np.asarray(ind, np.int64)] = True
    else:
        d, _ = cKDTree(xyz).query(xyz, k=k + 1, workers=-1)
        m = d[:, 1:].mean(axis=1)
        keep = m <= m.mean() + std_ratio * m.std()
    x = xyz[keep]
    tree = cKDTree(x)
    rng = np.random.default_rng(seed)
    sel = np.arange(len(x)) if len(x) <= sample else rng.choice(len(x), sample, replace=False)
    d2, _ = tree.query(x[sel], k=2, workers=-1)
    spacing = float(np.median(d2[:, 1])) if len(x) > 1 else float("nan")
    return (keep, spacing, tree) if return_tree else (keep, spacing)
