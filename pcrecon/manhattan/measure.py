"""Stage 1 of the Manhattan reconstruction: spacing and noise, levelling, the pose
start and the resolved parameters (:func:`measure_stage` -> :class:`Measured`).

The start of the pose search needs no measured parameter: it runs on a second
thread while spacing and noise are measured (both are mostly numpy/scipy work that
releases the GIL).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan import params as prm
from pcrecon.manhattan.levelling import Levelling, estimate_levelling, level
from pcrecon.manhattan.params import THRESHOLDS as T
from pcrecon.manhattan.pose import sharpness_angle
from pcrecon.manhattan.sampling import sample

#: smallest input the method can model (also the fewest points inside the extent)
MIN_POINTS = 1000
#: largest span, metres, of the central 98 % of a scan's points along any axis: the
#: largest halls are a few hundred metres; beyond this the coordinates are not a scan
#: of an interior (wrong units, a terrain or airborne tile), and the pose histograms
#: (2 cm bins over the span) would take gigabytes before any other check refuses
MAX_EXTENT_M = 2000.0
#: largest median point spacing, as a share of min_element: the projection grid
#: must stay below a third of the smallest element and hold >= 2 spacings
#: (params.resolve), so a sparser scan cannot resolve it (a storey thinned to
#: 10 cm spacing is refused with this reason, not with a missing wall)
SPARSE_LIMIT = 1.0 / 3.0
#: a scan too sparse for the default min_element is modelled at a coarser one (spacing /
#: SPARSE_LIMIT, said in the notes) up to this size, metres: rooms, walls and doors
#: (0.8 m) are still resolved; a sparser scan is refused
COARSE_MAX_ELEMENT = 0.40
#: inlier band of the largest plane whose points measure the range noise of a sparse
#: scan, metres: wide against noise (mm to 1 cm), narrow against furniture tops and
#: skirting (5 cm and more off the floor)
PLANE_NOISE_BAND = 0.03
#: fewest points of that plane for its noise to be used
PLANE_NOISE_MIN_POINTS = 200


@dataclass(frozen=True, eq=False)
class Measured:
    """What the later stages need of the scan's measurements."""

    xyz: np.ndarray  #: (n, 3) the scan, levelled when ``lev.applied``
    stations: np.ndarray | None  #: the given stations (levelled with the scan), or None
    lev: Levelling
    p: dict  #: the resolved parameters (every name of params.DEFAULTS)
    sigma: float  #: noise sigma used for bands, >= THRESHOLDS.noise_floor
    vp: np.ndarray  #: virtual points (pose_voxel centres)
    angle0: float  #: the histogram-sharpness start angle, radians
    seed: int


def virtual_points(xyz: np.ndarray, size: float) -> np.ndarray:
    # only the centres are used here: no index maps
    from pcrecon.voxel import voxel_centres

    return voxel_centres(xyz, size)


def measure(xyz: np.ndarray, seed: int) -> tuple[float, float, float, tuple]:
    """Spacing, noise, spacing of the sparse parts, and the sampled local planes
    (points, normals, surface variation) the levelling classifies."""
    from pcrecon.preprocess import estimate_spacing, knn_tree

    n = len(xyz)
    sub = sample(xyz, T.sample_measure, seed)
    tree = knn_tree(sub)  # one tree for both measurements
    s = estimate_spacing(sub, seed=seed, tree=tree)
    # Spacing on a surface scales with 1/sqrt(density): correct for the sampling.
    corr = np.sqrt(len(sub) / n)
    noise, far, local = prm.local_stats(sub, seed=seed, tree=tree, normals=True)
    return float(s * corr), float(noise), float(far * corr), local


def pose_start(xyz: np.ndarray, pose_voxel: float, seed: int):
    """Virtual points, 5 cm voxel centroids and the histogram-sharpness angle."""
    from pcrecon.preprocess import voxel_downsample

    # A seeded sample of at most 1 M points: the 10 cm voxels stay occupied
    # (with 400 k, the hull of a 13 M point hallway scan turned 1.5 degrees).
    vp = virtual_points(sample(xyz, T.sample_pose, seed), pose_voxel)
    # Robust start: histogram sharpness (exterior points seen through openings
    # can tilt the hull of the whole scan).  Then (in the pose stage) the exact
    # minimum-area rectangle of the virtual points inside the room's robust
    # extent.  On 5 cm voxel centroids: they even out the density (the dense
    # floor rings right around a scanner would otherwise dominate the score).
    # Not on the virtual points themselves: those sit on a lattice aligned
    # with the input axes, which would make angle 0 look sharpest.
    cen, _ = voxel_downsample(sample(xyz, T.sample_centroids, seed), T.centroid_voxel)
    angle0 = sharpness_angle(sample(cen[:, :2], T.sample_sharpness, seed), bin_size=T.sharpness_bin)
    return vp, cen, angle0


def measure_stage(xyz: np.ndarray, overrides: dict, stations) -> Measured:
    """Measure the scan, level it when tilted, start the pose search, resolve the parameters."""
    from pcrecon.parallel import executor, workers

    seed = int(overrides.get("seed", 0))
    sample(xyz, T.sample_measure, seed)  # the scan's draw, made once before the threads share it
    pose_voxel = float(overrides.get("pose_voxel", prm.DEFAULTS["pose_voxel"][0]))
    pool = executor(workers()) if workers() > 1 else None
    # Levelling (pcrecon.manhattan.levelling): the pose search turns about z
    # only; a tilted scan is levelled first and the model rotated back into its
    # frame at the end.  Spacing and noise do not change under a rotation: they
    # are measured on the scan as given while the second thread levels it.
    # The pose start runs on the scan as given (most scans are level): only a
    # tilted scan pays for a second one, on its levelled points.
    use_level = bool(overrides.get("level", prm.DEFAULTS["level"][0]))
    if use_level:
        lev = None
    else:
        lev = Levelling(np.eye(3), np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.0, False, "off", 0)
    if pool is None:  # one CPU (or called from a task of the pool itself)
        spacing, noise, spacing_far, local = measure(xyz, seed)
        lev = lev or estimate_levelling(xyz, seed, max(noise, T.noise_floor), local)
        if lev.applied:
            xyz = level(xyz, lev)
        vp, cen, angle0 = pose_start(xyz, pose_voxel, seed)
    else:
        start = pool.submit(pose_start, xyz, pose_voxel, seed)
        try:
            spacing, noise, spacing_far, local = measure(xyz, seed)
            # (from the normals the noise measurement computed: a few plane fits)
            lev = lev or estimate_levelling(xyz, seed, max(noise, T.noise_floor), local)
        except BaseException:
            start.exception()  # (the pose start ends before the error is raised)
            raise
        vp, cen, angle0 = start.result()
        if lev.applied:
            xyz = level(xyz, lev)
            vp, cen, angle0 = pose_start(xyz, pose_voxel, seed)
    if lev.applied and stations is not None:
        stations = level(np.asarray(stations, dtype=np.float64).reshape(-1, 3), lev)
    p = prm.resolve(overrides, spacing, noise, spacing_far)
    _check_density(p)
    return Measured(xyz, stations, lev, p, max(p["noise"], T.noise_floor), vp, angle0, seed)


def coarse(xyz: np.ndarray, overrides: dict) -> dict:
    """Overrides for one room of a storey scan too sparse for the default ``min_element``
    (used by :func:`pcrecon.building.jobs.model_room`).

    A room whose points lie more than ``SPARSE_LIMIT * min_element`` apart (a storey
    thinned to 10 cm) cannot resolve a 15 cm riser, but its walls and doors are still
    there: it is modelled with the smallest element ``spacing / SPARSE_LIMIT`` (at most
    :data:`COARSE_MAX_ELEMENT`; a ``min_element`` the user gave is kept and refused if too
    small).  The neighbourhood noise is then wrong too: 16 neighbours 10 cm apart span
    40 cm of edges and clutter (3-5 cm "noise" on a real storey whose floor is 5 mm
    thick), so the noise is measured on the room's largest plane (:func:`plane_noise`).
    A denser room: ``overrides`` unchanged.

    Not used for a single-room scan: there the room's extent comes from the scan alone,
    and thinned real room scans (``room_scan1/2.pcd`` at 9-10 cm) gave outlines metres
    off; a storey's rooms are regions of its free-space plan first.
    """
    from pcrecon.preprocess import estimate_spacing

    me = float(prm.DEFAULTS["min_element"][0])
    if "min_element" in overrides or len(xyz) < MIN_POINTS:
        return overrides
    seed = int(overrides.get("seed", 0))
    if "spacing" in overrides:
        spacing = float(overrides["spacing"])
    else:
        sub = sample(xyz, T.sample_measure, seed)
        spacing = float(estimate_spacing(sub, seed=seed) * np.sqrt(len(sub) / len(xyz)))
    want = float(np.ceil(100 * spacing / SPARSE_LIMIT) / 100)
    if spacing <= SPARSE_LIMIT * me or want > COARSE_MAX_ELEMENT:
        return overrides  # dense, or refused by the room naming its spacing
    out = {**overrides, "min_element": want}
    if "noise" not in overrides:
        pn = plane_noise(xyz, seed)
        if pn is not None:
            out["noise"] = pn
    return out


def plane_noise(xyz: np.ndarray, seed: int) -> float | None:
    """Range noise sigma (metres) of the points of the scan's largest plane.

    The plane with most points within :data:`PLANE_NOISE_BAND` (seeded RANSAC on a
    sample: a floor, a ceiling or a long wall, whatever the scan's tilt), refitted
    to its points (PCA) with three rounds of 3-MAD trimming (furniture on the floor,
    a slight bow); the noise is the MAD sigma of the last residuals.  None with fewer
    than :data:`PLANE_NOISE_MIN_POINTS` points on it.
    """
    from pcrecon.geometry.fitting import ransac_plane

    q = sample(xyz, T.sample_measure, seed)
    found = ransac_plane(q, PLANE_NOISE_BAND, seed=seed)
    if found is None:
        return None
    s = q[found[2]]
    mad = None
    for _ in range(3):
        if len(s) < PLANE_NOISE_MIN_POINTS:
            return None
        c = s.mean(axis=0)
        n = np.linalg.eigh(np.cov((s - c).T))[1][:, 0]
        r = (s - c) @ n
        mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
        s = s[np.abs(r - np.median(r)) <= max(3.0 * mad, 1e-4)]
    return mad if len(s) >= PLANE_NOISE_MIN_POINTS else None


def _check_density(p: dict) -> None:
    if p["spacing"] > SPARSE_LIMIT * p["min_element"]:
        raise ReconstructionError(
            f"the scan's points are {100 * p['spacing']:.1f} cm apart (median nearest-neighbour distance); "
            f"the Manhattan reconstruction needs at most {100 * SPARSE_LIMIT * p['min_element']:.0f} cm to "
            f"resolve elements of {100 * p['min_element']:.0f} cm (min_element): the scan is too sparse "
            "(thinned?); use the original scan")
