"""Point features for the scaffold classifier (seed 002 §2.4).

``fpfh`` is the paper's descriptor (33-bin Fast Point Feature Histogram, Open3D).
``covariance`` are multi-scale eigenvalue features (linearity, planarity, width,
orientation) and ``context`` places a point relative to the facade found by the
plane grouping (distance to the wall and to each scaffold row).  The bench
measures the classifier with each set; the default (:data:`DEFAULT_SET`) is
the best measured.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import require
from pcrecon.geometry.neighbourhoods import neighbourhood_pca

#: feature sets the classifier can use, by name
FEATURE_SETS = ("fpfh", "geom", "fpfh+geom")
DEFAULT_SET = "geom"
SCALES = (10, 20, 40)


def fpfh(xyz: np.ndarray, voxel: float, viewpoint: np.ndarray | None = None) -> np.ndarray:
    """33-bin FPFH of every point, (m, 33) float32 (each histogram sums to ~300).

    Normals from a 2.5-voxel neighbourhood, oriented towards ``viewpoint`` (a point
    in front of the facade) so that the histograms do not flip with the normal sign;
    FPFH radius 6 voxels (about 25 cm at 4 cm voxels: a few tube diameters).
    """
    o3d = require("open3d")
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
    if viewpoint is not None:
        n = np.asarray(pcd.normals)
        flip = np.einsum("ij,ij->i", n, np.asarray(viewpoint) - xyz) < 0
        n[flip] *= -1
        pcd.normals = o3d.utility.Vector3dVector(n)
    f = o3d.pipelines.registration.compute_fpfh_feature(
        pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=6 * voxel, max_nn=100))
    return np.asarray(f.data).T.astype(np.float32)


def covariance(xyz: np.ndarray, u: np.ndarray, scales=SCALES, support: np.ndarray | None = None,
               chunk: int = 20000) -> np.ndarray:
    """Multi-scale eigen features, (m, 8 * len(scales)) float32.

    Per scale k (nearest neighbours): linearity, planarity, sphericity, the
    square roots of the largest and middle eigenvalues (metres: a tube is thin,
    a toeboard 15 cm high, a plank wide), |z| of the principal direction, |z| of
    the normal, |u| of the principal direction (along the facade).  Neighbours
    come from ``support`` (default: the points themselves), so that points at the
    edge of a facade's zone see their whole surroundings.
    """
    from scipy.spatial import cKDTree

    xyz = np.asarray(xyz, float)
    src = xyz if support is None else np.asarray(support, float)
    kmax = min(max(scales), len(src))
    _, idx = cKDTree(src).query(xyz, k=kmax, workers=-1)
    xyz = src
    out = np.empty((len(idx), 8 * len(scales)), np.float32)
    for lo in range(0, len(idx), chunk):  # bounded memory on big facades
        rows = idx[lo:lo + chunk]
        cols = []
        for k in scales:
            k = min(k, kmax)
            w, v = neighbourhood_pca(xyz, rows[:, :k])  # ascending
            w = np.clip(w, 1e-12, None)
            l1, l2, l3 = w[:, 2], w[:, 1], w[:, 0]
            e1, e3 = v[:, :, 2], v[:, :, 0]
            cols += [(l1 - l2) / l1, (l2 - l3) / l1, l3 / l1, np.sqrt(l1), np.sqrt(l2),
                     np.abs(e1[:, 2]), np.abs(e3[:, 2]), np.abs(e1 @ u)]
        out[lo:lo + len(rows)] = np.column_stack(cols)
    return out


def context(usz: np.ndarray, inner: float | None, outer: float | None, z_base: float) -> np.ndarray:
    """Facade context, (m, 4) float32: distance from the wall, signed distances to the
    inner and outer row planes (clipped to +-1 m; +1 when the row is missing),
    height above the facade base clipped to [0, 1] m (near-ground indicator)."""
    s = usz[:, 1]
    di = np.clip(s - inner, -1, 1) if inner is not None else np.ones_like(s)
    do = np.clip(s - outer, -1, 1) if outer is not None else np.ones_like(s)
    hz = np.clip(usz[:, 2] - z_base, 0, 1)
    return np.column_stack([s, di, do, hz]).astype(np.float32)


def point_features(xyz: np.ndarray, usz: np.ndarray, facade, voxel: float,
                   which: str = DEFAULT_SET, support: np.ndarray | None = None) -> np.ndarray:
    """Feature matrix of the named set (:data:`FEATURE_SETS`) for the points of a facade.

    ``support`` (k, 3): the points the neighbourhoods are taken from (the facade's
    zone with a margin, a superset of ``xyz``); default ``xyz``.
    """
    from pcrecon.errors import InvalidParameter

    if which not in FEATURE_SETS:
        raise InvalidParameter(f"feature set must be one of {FEATURE_SETS}, got {which!r}")
    parts = []
    if "fpfh" in which:
        view = facade.world(np.array([[np.mean(facade.u_range), 30.0, np.mean(facade.z_range)]]))[0]
        if support is None:
            parts.append(fpfh(xyz, voxel, view))
        else:
            from scipy.spatial import cKDTree

            full = fpfh(support, voxel, view)
            parts.append(full[cKDTree(support).query(xyz)[1]])
    if "geom" in which:
        parts.append(covariance(xyz, facade.u, support=support))
        parts.append(context(usz, facade.inner, facade.outer, facade.z_range[0]))
    return np.hstack(parts)
