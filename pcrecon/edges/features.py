"""Per-point PCA eigen-features on the k nearest neighbours (seed 000, section 4.3).

Everything is vectorized over all points: one kd-tree query (scipy's cKDTree
with ``workers=-1``) and the shared neighbourhood PCA
(:func:`pcrecon.geometry.neighbourhoods.neighbourhood_pca`: batched covariances and
``eigh``); there is no Python loop per point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.geometry.neighbourhoods import neighbourhood_pca


@dataclass(frozen=True, eq=False)
class Features:
    """Eigenvalue features of each point's neighbourhood.

    Attributes (all (n,) float64 unless noted)
    ----------------------------------------
    eigenvalues : (n, 3)
        ``l1 >= l2 >= l3 >= 0`` of the neighbourhood covariance, m^2.
    curvature : surface variation ``l3 / (l1 + l2 + l3)``, in [0, 1/3].
    anisotropy : ``(l1 - l3) / l1``, in [0, 1].
    linearity : ``(l1 - l2) / l1``.
    planarity : ``(l2 - l3) / l1``.
    verticality : ``1 - |n_z|`` of the normal (smallest eigenvector), 1 on walls.
    normals : (n, 3)
        Unit eigenvector of ``l3``.
    directions : (n, 3)
        Unit eigenvector of ``l1`` (the local line direction on an edge).
    boundary : centroid offset in the tangent plane over the mean neighbour
        distance, ~0 inside a surface and ~0.4-0.6 on its border.
    spacing : mean distance to the k neighbours, metres.
    """

    eigenvalues: np.ndarray
    curvature: np.ndarray
    anisotropy: np.ndarray
    linearity: np.ndarray
    planarity: np.ndarray
    verticality: np.ndarray
    normals: np.ndarray
    directions: np.ndarray
    boundary: np.ndarray
    spacing: np.ndarray

    def as_attributes(self) -> dict[str, np.ndarray]:
        """Per-point float32 arrays, named as PLY properties."""
        return {
            "curvature": self.curvature.astype(np.float32),
            "anisotropy": self.anisotropy.astype(np.float32),
            "linearity": self.linearity.astype(np.float32),
            "planarity": self.planarity.astype(np.float32),
            "verticality": self.verticality.astype(np.float32),
            "boundary": self.boundary.astype(np.float32),
            "normals": self.normals.astype(np.float32),
        }


def knn(xyz: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices and distances of the k nearest neighbours of every point (self included).

    Returns
    -------
    dist : (n, k) float64, metres
    idx : (n, k) int64
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(xyz)
    dist, idx = tree.query(xyz, k=k, workers=-1)
    return dist, idx


def pca_features(xyz: np.ndarray, k: int = 10) -> Features:
    """Eigen-features of every point's ``k``-neighbourhood (the point itself included).

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    k : int
        Neighbourhood size; the paper uses 10.

    Returns
    -------
    Features
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InvalidPointCloud(f"expected (n, 3) coordinates, got shape {xyz.shape}")
    if k < 4:
        raise InvalidParameter(f"k (neighbours for PCA) must be at least 4, got {k}")
    if len(xyz) <= k:
        raise InvalidPointCloud(
            f"PCA features need more than k={k} points, the cloud has {len(xyz)}; "
            "use a smaller voxel size or a larger scan"
        )
    dist, idx = knn(xyz, k)
    w, v = neighbourhood_pca(xyz, idx)  # ascending
    mean = xyz[idx].mean(axis=1)
    w = np.clip(w, 0.0, None)
    l3, l2, l1 = w[:, 0], w[:, 1], w[:, 2]
    tiny = 1e-18
    s = l1 + l2 + l3 + tiny
    normals = v[:, :, 0]
    directions = v[:, :, 2]
    l1s = l1 + tiny
    spacing = dist[:, 1:].mean(axis=1)
    # offset of the neighbourhood centroid from the point, within the tangent plane:
    # points on a surface's border have all their neighbours on one side
    off = mean - xyz
    off -= np.einsum("ni,ni->n", off, normals)[:, None] * normals
    boundary = np.linalg.norm(off, axis=1) / (spacing + tiny)
    return Features(
        eigenvalues=np.stack([l1, l2, l3], axis=1),
        curvature=l3 / s,
        anisotropy=(l1 - l3) / l1s,
        linearity=(l1 - l2) / l1s,
        planarity=(l2 - l3) / l1s,
        verticality=1.0 - np.abs(normals[:, 2]),
        normals=normals,
        directions=directions,
        boundary=boundary,
        spacing=spacing,
    )
