"""Neighbourhoods of points: k-NN tree, neighbourhood PCA, statistical outlier filter.

Array functions on (n, 3) float64 points in metres.  One k-d tree
(:func:`knn_tree`, pykdtree where installed, else scipy's) and one
eigen-decomposition of the k neighbours' covariance (:func:`neighbourhood_pca`)
serve the normals, curvature and linearity features of every method.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud


def _check(xyz: np.ndarray, what: str = "points") -> np.ndarray:
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InvalidPointCloud(f"expected {what} of shape (n, 3), got {xyz.shape}")
    return xyz


def knn_tree(xyz: np.ndarray):
    """A k-d tree of points for exact k-nearest-neighbour queries (:func:`knn`).

    Parameters
    ----------
    xyz : (n, 3) float64, metres

    Returns
    -------
    pykdtree.kdtree.KDTree, or scipy.spatial.cKDTree where pykdtree is not installed

    Notes
    -----
    pykdtree, not ``scipy.spatial.cKDTree``: the same exact neighbours at the
    same distances, built and queried 1.5-2.5x faster, and it imports in 2 ms
    where ``scipy.spatial`` takes 0.1-0.14 s of CPU (it loads scipy.sparse and
    scipy.linalg).  ``build`` needs nothing else from scipy.  pykdtree has no
    macOS wheels (it is not installed there): scipy's tree gives the same
    distances (a point among several at exactly the same distance may differ).
    """
    try:
        from pykdtree.kdtree import KDTree
    except ImportError:
        from scipy.spatial import cKDTree

        # sliding-midpoint splits build ~2x faster than median splits; the neighbours are the same
        return cKDTree(np.asarray(xyz, dtype=np.float64), balanced_tree=False, compact_nodes=False)
    return KDTree(np.ascontiguousarray(xyz, dtype=np.float64))


def knn(tree, q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest neighbours of query points, nearest first.

    Parameters
    ----------
    tree : a :func:`knn_tree` or a ``scipy.spatial.cKDTree``
    q : (m, 3) float64, metres
    k : int

    Returns
    -------
    dist : (m, k) float64, metres ((m,) for k = 1)
    idx : (m, k) intp ((m,) for k = 1)
    """
    if hasattr(tree, "query_ball_point"):  # scipy
        return tree.query(q, k=k, workers=-1)
    d, i = tree.query(np.ascontiguousarray(q, dtype=np.float64), k=k)
    return d, i.astype(np.intp)


def statistical_outlier_mask(xyz: np.ndarray, k: int = 16, std_ratio: float = 2.0, *,
                             engine: str = "scipy") -> np.ndarray:
    """Keep-mask of the statistical outlier filter (PCL's StatisticalOutlierRemoval).

    A point is an outlier when its mean distance to its ``k`` neighbours exceeds
    ``mean + std_ratio * std`` of that statistic over the cloud.

    Parameters
    ----------
    engine : ``"scipy"`` or ``"open3d"``
        ``"open3d"``: Open3D's parallel C++ filter (``remove_statistical_outlier``,
        about 2.5x less CPU than a scipy query of k + 1 neighbours; the edges method
        uses it).  Its neighbour count and standard deviation follow Open3D's own
        conventions, so a point right at the threshold may be kept by one engine and
        dropped by the other.

    Returns
    -------
    (n,) bool
        True for points to keep.
    """
    xyz = _check(xyz)
    if k < 1 or not std_ratio > 0:
        raise InvalidParameter(f"statistical outlier removal needs k >= 1 and std_ratio > 0, got k={k}, std_ratio={std_ratio}")
    if engine not in ("scipy", "open3d"):
        raise InvalidParameter(f"outlier filter engine must be 'scipy' or 'open3d', got {engine!r}")
    if engine == "open3d":
        from pcrecon.errors import require

        o3d = require("open3d", "pcrecon[deviation]")
        # Vector3dVector refuses a read-only array (a PointCloud's xyz is one): a writeable C copy
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.require(xyz, np.float64, ("C", "W"))))
        _, ind = pcd.remove_statistical_outlier(nb_neighbors=k, std_ratio=std_ratio)
        keep = np.zeros(len(xyz), bool)
        keep[np.asarray(ind, np.int64)] = True
        return keep
    from scipy.spatial import cKDTree

    if len(xyz) <= k:
        return np.ones(len(xyz), dtype=bool)
    d, _ = cKDTree(xyz).query(xyz, k=k + 1, workers=-1)
    mean = d[:, 1:].mean(axis=1)
    return mean <= mean.mean() + std_ratio * mean.std()


def neighbourhood_pca(points: np.ndarray, idx: np.ndarray, chunk: int = 200_000, vectors: bool = True):
    """Eigen-decomposition of each neighbourhood's covariance.

    Parameters
    ----------
    points : (n, 3) float64, metres
    idx : (m, k) int
        Indices into ``points`` of each neighbourhood (e.g. a k-NN query).
    chunk : int
        Neighbourhoods per pass (bounds the (chunk, k, 3) temporaries).
    vectors : bool
        False: the eigenvalues alone (``np.linalg.eigvalsh``).

    Returns
    -------
    eigenvalues : (m, 3) float64, ascending, square metres
        Of ``C = sum (p - mean)(p - mean)^T / k``.
    eigenvectors : (m, 3, 3) float64
        Column ``[:, :, j]`` belongs to eigenvalue ``j`` (``[:, :, 0]`` the normal,
        ``[:, :, 2]`` the principal direction); only with ``vectors``.
    """
    idx = np.asarray(idx)
    m, k = idx.shape
    w = np.empty((m, 3))
    v = np.empty((m, 3, 3)) if vectors else None
    for s in range(0, m, chunk):
        nb = points[idx[s:s + chunk]]
        c = nb - nb.mean(axis=1, keepdims=True)
        cov = np.einsum("mki,mkj->mij", c, c) / k
        if vectors:
            w[s:s + chunk], v[s:s + chunk] = np.linalg.eigh(cov)
        else:
            w[s:s + chunk] = np.linalg.eigvalsh(cov)
    return (w, v) if vectors else w
