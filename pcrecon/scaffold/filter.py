"""Pre-processing and selection of the main building body (seed 002 §2.2, §2.3.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud, ReconstructionError

#: most pixels of the ground counting image: 5e7 (about 1 x 1 km at 15 cm) is 0.4 GB for
#: each of the image's copies (counts, local maximum, labels, distances); a facade with
#: its scaffold spans well under a kilometre, a larger plan is strays or not a facade scan
MAX_IMAGE_PIXELS = 50_000_000


@dataclass(frozen=True, eq=False)
class Voxelised:
    """Filtered and voxelised cloud.

    Parameters
    ----------
    keep : (n,) bool
        Points that survived the statistical outlier filter.
    centres : (m, 3) float64, metres
        Centroid of the kept points of each occupied voxel.
    inverse : (n,) int64
        Voxel index of every input point, -1 for filtered points.
    counts : (m,) int64
        Kept points per voxel.
    size : float
        Voxel edge, metres.
    """

    keep: np.ndarray
    centres: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray
    size: float


def voxelise(xyz: np.ndarray, size: float = 0.04, k: int = 16, std_ratio: float = 2.0) -> Voxelised:
    """Statistical outlier filter then a voxel grid of edge ``size`` (seed 002: 4 cm)."""
    from pcrecon.geometry.neighbourhoods import statistical_outlier_mask
    from pcrecon.preprocess import voxel_downsample

    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 100:
        raise InvalidPointCloud(
            f"scaffold detection needs an (n, 3) cloud of at least 100 points, got shape {xyz.shape}"
        )
    if not 0.005 <= size <= 0.5:
        raise InvalidParameter(f"voxel size must be in [0.005, 0.5] m, got {size}")
    keep = statistical_outlier_mask(xyz, k=k, std_ratio=std_ratio)
    cent, inv = voxel_downsample(xyz[keep], size)
    inverse = np.full(len(xyz), -1, np.int64)
    inverse[keep] = inv
    counts = np.bincount(inv, minlength=len(cent)).astype(np.int64)
    return Voxelised(keep, cent, inverse, counts, float(size))


@dataclass(frozen=True, eq=False)
class CountingImage:
    """Ground-projected counting image (seed 002 eq. 1-2).

    ``image`` (h, w) int64 voxel counts per pixel, ``local_max`` its 3x3 maximum,
    ``origin`` (2,) xy of pixel (0, 0)'s corner, ``pixel`` edge in metres,
    ``selected`` (h, w) bool main-body pixels.
    """

    image: np.ndarray
    local_max: np.ndarray
    origin: np.ndarray
    pixel: float
    selected: np.ndarray


def counting_image(centres: np.ndarray, pixel: float, layer: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Count occupied voxel layers per ground pixel.

    Seed 002 counts the points falling into each pixel.  We count the distinct
    occupied layers of height ``layer`` above the pixel instead: a wall or a
    standard fills every layer of its height, while a low box face or a patch of
    ground, however densely sampled, fills only a few, so the count measures the
    height of the structure and the threshold below does not depend on density.

    Returns (image (h, w) int64, origin (2,), pixel index (m, 2) of every centre).
    """
    origin = centres[:, :2].min(axis=0)
    ij = np.floor((centres[:, :2] - origin) / pixel).astype(np.int64)
    shape = ij.max(axis=0) + 1  # eq. 1: ceil(l / P_size)
    if int(shape[0]) * int(shape[1]) > MAX_IMAGE_PIXELS:  # (exact: Python integers)
        raise ReconstructionError(
            "the scan spans {:.3g} x {:.3g} m in plan: its ground image of {:.2g} pixels of {:.2f} m is above the "
            "limit of {:.0e} (a facade with its scaffold spans well under a kilometre); crop the scan to the "
            "facade".format(*np.ptp(centres[:, :2], axis=0), float(shape[0]) * float(shape[1]), pixel,
                            MAX_IMAGE_PIXELS))
    k = np.floor((centres[:, 2] - centres[:, 2].min()) / layer).astype(np.int64)
    key = (ij[:, 0] * shape[1] + ij[:, 1]) * (k.max() + 1) + k
    cell = np.unique(key) // (k.max() + 1)
    img = np.bincount(cell, minlength=shape[0] * shape[1]).reshape(shape).astype(np.int64)
    return img, origin, ij


def select_main_body(
    vox: Voxelised,
    pixel: float = 0.15,
    min_height: float = 1.2,
    min_component: float = 0.15,
    reach: float = 2.0,
) -> tuple[np.ndarray, CountingImage]:
    """Select the voxels of the building body and the scaffold next to it.

    A pixel of about three tube diameters (seed 002) holds the column of voxels
    above it.  A pixel is kept when the 3x3 local maximum of the counts (eq. 2)
    reaches the count of a column ``min_height`` tall (see :func:`counting_image`), i.e. it is on or next to a
    tall structure (wall, standard, row of ledgers); low clutter and bare ground
    fall below.  Of the kept pixels, connected groups with at least
    ``min_component`` of the largest group's pixels stay (the main body), and so
    do smaller groups within ``reach`` metres of them (the scaffold in front).

    Returns
    -------
    mask : (m,) bool over ``vox.centres``
    image : CountingImage
    """
    from scipy import ndimage

    img, origin, ij = counting_image(vox.centres, pixel, vox.size)
    local = ndimage.maximum_filter(img, size=3, mode="constant")
    thr = max(3.0, min_height / vox.size)
    sel = local >= thr
    lab, nlab = ndimage.label(sel, structure=np.ones((3, 3)))
    if nlab == 0:
        mask = np.zeros(len(vox.centres), bool)
        return mask, CountingImage(img, local, origin, pixel, sel)
    sizes = np.bincount(lab.ravel())[1:]
    big = np.flatnonzero(sizes >= min_component * sizes.max()) + 1
    # small groups (a standard of a low scaffold: its ledgers are too few layers to
    # connect it) belong to the main body when they stand within reach of a big group
    dist = ndimage.distance_transform_edt(~np.isin(lab, big)) * pixel
    near = np.unique(lab[(lab > 0) & (dist <= reach)])
    sel = np.isin(lab, np.union1d(big, near))
    mask = sel[ij[:, 0], ij[:, 1]]
    return mask, CountingImage(img, local, origin, pixel, sel)
