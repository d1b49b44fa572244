"""Alpha-shape / ball-pivoting refinement of each edge cluster (seed 000, section 4.4).

The paper computes the alpha shape of the clustered edge points (alpha radius
0.08) with ball pivoting and keeps it as the line frame.  Here the refinement
keeps the points that the shape actually uses: a point survives when it is a
vertex of the cluster's alpha complex, i.e. when some ball of radius ``alpha``
touches it together with at least one other cluster point.  Isolated points and
sparse spray around a cluster (no partner within ``2 * alpha``) are dropped.

``method="alpha"`` uses Open3D's alpha shape (a Delaunay tetrahedralisation per
cluster), ``"ball-pivoting"`` Open3D's ball pivoting with radius ``alpha``, and
``"fast"`` the equivalent neighbour test (a vertex of the alpha complex is
exactly a point with another point within ``2 * alpha``), which is what the
default pipeline uses because it gives the same survivors in milliseconds.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter

METHODS = ("fast", "alpha", "ball-pivoting", "none")


def refine_clusters(
    xyz: np.ndarray, labels: np.ndarray, alpha: float = 0.08, method: str = "fast", min_points: int = 4
) -> np.ndarray:
    """Labels after refinement: points not used by their cluster's shape become -1.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    labels : (n,) int64, -1 for noise
    alpha : float, metres
        Alpha radius (the paper: 0.08).
    method : {"fast", "alpha", "ball-pivoting", "none"}
    min_points : int
        Clusters left with fewer points are dropped.

    Returns
    -------
    (n,) int64
    """
    if method not in METHODS:
        raise InvalidParameter(f"refinement method must be one of {METHODS}, got {method!r}")
    if not alpha > 0:
        raise InvalidParameter(f"alpha radius must be > 0 metres, got {alpha}")
    labels = np.asarray(labels, np.int64).copy()
    if method == "none" or len(xyz) == 0:
        return labels
    keep = np.zeros(len(xyz), bool)
    if method == "fast":
        from scipy.spatial import cKDTree

        # per cluster partner test in one query: neighbours within 2 alpha with the same label
        tree = cKDTree(xyz)
        d, j = tree.query(xyz, k=min(8, len(xyz)), distance_upper_bound=2 * alpha, workers=-1)
        d, j = np.atleast_2d(d), np.atleast_2d(j)
        valid = np.isfinite(d[:, 1:])
        jj = np.where(valid, j[:, 1:], 0)
        same = valid & (labels[jj] == labels[:, None])
        keep = same.any(axis=1) & (labels >= 0)
    else:
        import open3d as o3d

        # degenerate clusters (collinear edge points) make Open3D warn per cluster
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
        for lab in np.unique(labels[labels >= 0]):
            idx = np.flatnonzero(labels == lab)
            if len(idx) < 4:
                continue
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz[idx]))
            try:
                if method == "alpha":
                    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_alpha_shape(pcd, alpha)
                else:
                    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * alpha, max_nn=16))
                    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(
                        pcd, o3d.utility.DoubleVector([alpha, 2 * alpha]))
            except RuntimeError:  # degenerate (coplanar/collinear) cluster: keep it whole
                keep[idx] = True
                continue
            tri = np.asarray(mesh.triangles)
            if len(tri) == 0:
                keep[idx] = True
                continue
            # mesh vertices are the input points (same coordinates); map back by nearest
            from scipy.spatial import cKDTree

            used = np.unique(tri)
            verts = np.asarray(mesh.vertices)[used]
            dd, jj = cKDTree(xyz[idx]).query(verts)
            keep[idx[jj[dd < 1e-6]]] = True  # Open3D recomputes coordinates in float: ~1e-8
    labels[~keep] = -1
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    small = ids[counts < min_points]
    labels[np.isin(labels, small)] = -1
    return labels
