"""Preprocessing shared by the methods: spacing estimate, outlier removal,
voxel down-sampling, pass-through crops.  All take (n, 3) float64 arrays in
metres and return arrays or boolean masks, so they compose with
:meth:`PointCloud.subset`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.geometry.grids import packed_keys, unique_keys, voxel_keys  # noqa: F401
from pcrecon.geometry.neighbourhoods import _check  # the one (n, 3) float64 points check
from pcrecon.geometry.neighbourhoods import knn, knn_tree, statistical_outlier_mask  # noqa: F401


def estimate_spacing(xyz: np.ndarray, k: int = 1, sample: int = 20000, seed: int = 0, tree=None) -> float:
    """Median distance to the k-th nearest neighbour, metres.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    k : int
        Which neighbour (1 = nearest).
    sample : int
        Number of query points drawn (seeded) to keep it fast on large clouds;
        the tree is built on all points so the estimate is unbiased.
    tree : optional
        A tree of ``xyz`` already built (:func:`knn_tree` or a scipy cKDTree).
    """
    xyz = _check(xyz)
    if len(xyz) <= k:
        raise InvalidPointCloud(f"need more than {k} points to estimate spacing, got {len(xyz)}")
    rng = np.random.default_rng(seed)
    q = xyz if len(xyz) <= sample else xyz[rng.choice(len(xyz), sample, replace=False)]
    tree = knn_tree(xyz) if tree is None else tree
    # Scans often hold exact duplicates (e.g. merged passes): skip zero distances
    # so the k-th *distinct* neighbour is measured, among the k + 1 + extra nearest.
    extra = 8
    kk = min(len(xyz), k + 1 + extra)

    def kth_distinct(d: np.ndarray) -> np.ndarray:
        d = np.where(d > 1e-9, d, np.inf)
        d.sort(axis=1)
        return d[:, k - 1]

    # Most query points have one zero distance (themselves): for those the
    # k + 1 nearest already hold the answer, and only the points with more
    # zeros are asked for all kk neighbours (the same values; a k + 1 query is
    # half the cost of a k + 9 one).
    d, _ = knn(tree, q, k + 1)
    dups = np.flatnonzero(np.count_nonzero(d <= 1e-9, axis=1) >= 2) if kk > k + 1 else np.zeros(0, int)
    out = kth_distinct(d)
    if dups.size:
        out[dups] = kth_distinct(knn(tree, q[dups], kk)[0])
    d = out[np.isfinite(out)]
    if d.size == 0:
        return 0.0
    return float(np.median(d))


def _group_points(xyz: np.ndarray, size: float) -> np.ndarray:
    # Voxel index (floor(xyz / size)) of every point, voxels in sorted key
    # order (deterministic): the keys packed into one int64 when they fit.
    if not size > 0:
        raise InvalidParameter(f"voxel size must be > 0 metres, got {size}")
    try:
        return unique_keys(packed_keys(xyz, size, floor=True), return_inverse=True)[1]
    except InvalidParameter:  # a huge extent: the slower row-wise unique
        return np.unique(voxel_keys(xyz, size), axis=0, return_inverse=True)[1].reshape(-1)


def voxel_downsample(xyz: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroid of the points of each occupied voxel.

    Returns
    -------
    centroids : (m, 3) float64
        One point per voxel, ordered by voxel key (deterministic).
    inverse : (n,) int64
        Voxel index of every input point.
    """
    xyz = _check(xyz)
    if len(xyz) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    inverse = _group_points(xyz, size)
    m = int(inverse.max()) + 1
    counts = np.bincount(inverse, minlength=m).astype(np.float64)
    cent = np.stack([np.bincount(inverse, weights=xyz[:, i], minlength=m) for i in range(3)], 1)
    return cent / counts[:, None], inverse.astype(np.int64)


def crop_box_mask(xyz: np.ndarray, lo, hi) -> np.ndarray:
    """Pass-through filter: points with ``lo <= p <= hi`` on every axis, (n,) bool.

    ``lo``/``hi`` may contain ``-inf``/``inf`` (or None) to leave an axis open.
    """
    xyz = _check(xyz)
    lo = np.array([-np.inf if v is None else v for v in np.broadcast_to(np.asarray(lo, dtype=object), (3,))], dtype=np.float64)
    hi = np.array([np.inf if v is None else v for v in np.broadcast_to(np.asarray(hi, dtype=object), (3,))], dtype=np.float64)
    if (lo > hi).any():
        raise InvalidParameter(f"crop box has lo > hi: lo={lo.tolist()}, hi={hi.tolist()}")
    return ((xyz >= lo) & (xyz <= hi)).all(axis=1)


def crop_polygon_mask(xyz: np.ndarray, polygon_xy: np.ndarray, z_range: tuple | None = None) -> np.ndarray:
    """Points whose XY lies inside a polygon (or on its boundary), optionally within a z range.

    Parameters
    ----------
    polygon_xy : (k, 2) float64, metres
        Vertices in order (closing vertex optional).
    """
    from pcrecon.geometry.polygons import points_in_polygon

    xyz = _check(xyz)
    poly = np.asarray(polygon_xy, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise InvalidParameter(f"crop polygon must be (k >= 3, 2) xy vertices, got shape {poly.shape}")
    mask = points_in_polygon(xyz[:, :2], poly)
    if z_range is not None:
        mask &= (xyz[:, 2] >= z_range[0]) & (xyz[:, 2] <= z_range[1])
    return mask
