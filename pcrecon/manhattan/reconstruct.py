"""The Manhattan interior reconstruction, stage by stage (seed 001).

:func:`reconstruct` takes a :class:`~pcrecon.cloud.PointCloud` and returns a
:class:`~pcrecon.model.BuildingModel`; it never writes files.

Stages (timings in seconds recorded in ``model.stats["timing"]``):

1. measure spacing (median and 90th percentile) and noise on a seeded sample;
   resolve the parameters (:mod:`pcrecon.manhattan.params`);
2. levels from the scanner stations (known, or estimated from the density of
   floor and ceiling points, :mod:`pcrecon.manhattan.stations`): the floor and
   ceiling are the planes the stations stand between, a wall bounds the room
   only with every station on its inner side (an outside world above the
   ceiling or ground below the floor, seen through openings, decides nothing);
   pose: a robust starting angle from the sharpness of the x/y histograms of
   5 cm voxel centroids (points seen through openings can tilt the hull of
   the whole scan); the robust extent (ceiling footprint, dominant wall
   planes, floor inside the walls); the exact minimum-area rectangle
   (rotating calipers) of the 10 cm virtual points inside that extent; two
   refinements of the angle on the original points of the dominant walls;
3. per plane XY, YZ, XZ: count image, occupancy (XY masked at ceiling level
   so open doors' reveals do not notch it), boundary, Douglas-Peucker, group
   merging, Manhattan lines refined on the original points, occluded corners
   and shallow excursions resolved; lines whose face no point supports (and
   no occluder hides) dropped and the outline rebuilt from the arrangement of
   the supported lines (:mod:`pcrecon.manhattan.support`);
4. line positions of the three planes are snapped together per axis (one wall
   seen in two projections is one plane), polygons -> rectangles -> cuboids;
5. CSG (manifold3d) -> interior solid; wireframe, corners, wall faces, levels;
6. openings (``pcrecon.manhattan.openings.detect_openings``) on the wall faces,
   in the pose-normalised frame, and their reveal depths
   (:mod:`pcrecon.manhattan.reveals`, in ``stats["openings"]``);
7. everything rotated back into the scan's local frame; a tilted scan is levelled
   first (:mod:`pcrecon.manhattan.levelling`) and its model stays in the levelled
   local frame (``model.level_rotation`` / ``level_centre`` lead back to the scan's).
"""

from __future__ import annotations

import threading
import time
import weakref

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud, ReconstructionError
from pcrecon.model import BuildingModel, Level, Mesh, Opening, Projection, WallFace
from pcrecon.progress import report

from pcrecon.manhattan import boundary as bnd
from pcrecon.manhattan import params as prm
from pcrecon.manhattan import stages
from pcrecon.manhattan.csg import interior_solid
from pcrecon.manhattan.levelling import LEVEL_MIN_TILT_DEG, Levelling, estimate_levelling, level
from pcrecon.manhattan.pose import (fold_angle, from_pose, min_area_rectangle, refine_angle, rotation_matrix,
                                    sharpness_angle, to_pose, to_pose_columns)
from pcrecon.manhattan.primitives import extrude, polygon_to_rectangles
from pcrecon.manhattan.projection import PLANES, occupancy, plan_occupancy, project_many, robust_extent
from pcrecon.manhattan.wireframe import feature_edges, levels as solid_levels, solid_corners, wall_faces

#: smallest input the method can model
MIN_POINTS = 1000
#: largest median point spacing, as a share of min_element: the projection grid
#: must stay below a third of the smallest element and hold >= 2 spacings
#: (params.resolve), so a sparser scan cannot resolve it (a storey thinned to
#: 10 cm spacing is refused with this reason, not with a missing wall)
SPARSE_LIMIT = 1.0 / 3.0
#: sample sizes of the measurements
_SAMPLE_MEASURE = 120_000
_SAMPLE_EXTENT = 150_000
_SAMPLE_LINES = 400_000


def _virtual_points(xyz: np.ndarray, size: float) -> np.ndarray:
    # only the centres are used here: no index maps
    from pcrecon.voxel import voxel_centres

    return voxel_centres(xyz, size)


def _measure(xyz: np.ndarray, seed: int) -> tuple[float, float, float, tuple]:
    # spacing, noise, spacing of the sparse parts, and the sampled local planes
    # (points, normals, surface variation) the levelling classifies
    from pcrecon.preprocess import estimate_spacing, knn_tree

    n = len(xyz)
    sub = _sample(xyz, _SAMPLE_MEASURE, seed)
    tree = knn_tree(sub)  # one tree for both measurements
    s = estimate_spacing(sub, seed=seed, tree=tree)
    # Spacing on a surface scales with 1/sqrt(density): correct for the sampling.
    corr = np.sqrt(len(sub) / n)
    noise, far, local = prm.local_stats(sub, seed=seed, tree=tree, normals=True)
    return float(s * corr), float(noise), float(far * corr), local


_UNIFORM: dict = {}
_UNIFORM_LOCK = threading.Lock()
#: largest sample drawn through the cached index (bigger ones compare all n draws)
_SAMPLE_CAP = 1_000_000


def _sample(xyz: np.ndarray, m: int, seed: int) -> np.ndarray:
    # Seeded Bernoulli sample of about m points, in input order (O(n), unlike
    # a permutation).  One uniform draw per (length, seed) is reused, so the
    # samples of one run are nested, and samples of the scan and of its
    # rotated copy (same length) are the same points.  The indices and draws
    # below the largest rate are kept: later samples cost O(m), not O(n).
    # Samples of the cached array are read-only and shared between callers.
    n = len(xyz)
    if n <= m:
        return xyz
    key = (n, seed)
    with _UNIFORM_LOCK:  # (the pose search starts on a second thread)
        if key not in _UNIFORM:
            if len(_UNIFORM) >= 4:  # a few lengths per run (scan, voxel centroids, ...)
                _UNIFORM.pop(next(iter(_UNIFORM)))
            u = np.random.default_rng(seed).random(n, dtype=np.float32)
            idx = np.flatnonzero(u < min(1.0, _SAMPLE_CAP / n))
            _UNIFORM[key] = (u, idx, u[idx], [None, None, {}])
        u, idx, u_sub, rows = _UNIFORM[key]
        if m > _SAMPLE_CAP:
            return xyz[u < m / n]
        if rows[0] is None or rows[0]() is not xyz:
            # The rows of the largest sample, gathered once per array: the
            # smaller samples of the same array are then sequential selections
            # from it, not random gathers over the whole scan (on a 3.6 M point
            # scan the gathers cost ~0.1 s).  Rows of other arrays of the same
            # length (the scan rotated) are gathered directly.  (A weak
            # reference: the cache must not keep a scan alive, and its rows
            # go when the scan goes.)
            if rows[0] is not None and rows[0]() is not None:
                return xyz.take(idx[u_sub < m / n], axis=0)
            sub = _frozen(xyz.take(idx, axis=0))  # (take: a row gather ~2x faster than xyz[idx])
            rows[:] = [weakref.ref(xyz, lambda _, rows=rows: rows.__setitem__(slice(None), [None, None, {}])),
                       sub, {}]
        sub, done = rows[1], rows[2]
        if m in done:  # the same sample again (a run asks for each size two or three times)
            return done[m]
    keep = u_sub < m / n
    # all rows of the largest sample: the rows themselves, not a copy of them
    out = sub if keep.all() else _frozen(np.compress(keep, sub, axis=0))
    with _UNIFORM_LOCK:
        return done.setdefault(m, out)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _in_box(P: np.ndarray, lo: np.ndarray, hi: np.ndarray, axes=(0, 1, 2)) -> np.ndarray:
    # Column-wise box test: avoids the (n, 3) temporaries of np.all(P >= lo ...).
    m = np.ones(len(P), dtype=bool)
    for ax in axes:
        c = P[:, ax]
        m &= c >= lo[ax]
        m &= c <= hi[ax]
    return m


def _pose_start(xyz: np.ndarray, pose_voxel: float, seed: int):
    """Virtual points, 5 cm voxel centroids and the histogram-sharpness angle."""
    from pcrecon.preprocess import voxel_downsample

    # A seeded sample of at most 1 M points: the 10 cm voxels stay occupied
    # (with 400 k, the hull of a 13 M point hallway scan turned 1.5 degrees).
    vp = _virtual_points(_sample(xyz, 1_000_000, seed), pose_voxel)
    # Robust start: histogram sharpness (exterior points seen through openings
    # can tilt the hull of the whole scan).  Then (in reconstruct) the exact
    # minimum-area rectangle of the virtual points inside the room's robust
    # extent.  On 5 cm voxel centroids: they even out the density (the dense
    # floor rings right around a scanner would otherwise dominate the score).
    # Not on the virtual points themselves: those sit on a lattice aligned
    # with the input axes, which would make angle 0 look sharpest.
    cen, _ = voxel_downsample(_sample(xyz, 400_000, seed), 0.05)
    angle0 = sharpness_angle(_sample(cen[:, :2], 40_000, seed), bin_size=0.02)
    return vp, cen, angle0


def _retrack(P: np.ndarray, planes: dict, lo: np.ndarray, hi: np.ndarray, band: float,
             margin: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """Wall planes re-measured after a small rotation: the median coordinate of
    the points within ``band`` of each old position (inside the room's box in
    the other horizontal axis); the extent follows the walls that bound it."""
    from dataclasses import replace

    out = dict(planes)
    lo, hi = lo.copy(), hi.copy()
    for ax in (0, 1):
        other = 1 - ax
        c = P[:, ax]
        near_box = (P[:, other] >= lo[other] - margin) & (P[:, other] <= hi[other] + margin)
        moved = []
        for pl in planes[ax]:
            sel = near_box & (np.abs(c - pl.position) < band)
            pos = float(np.median(c[sel])) if np.count_nonzero(sel) >= 10 else pl.position
            moved.append(replace(pl, position=pos))
            if lo[ax] == pl.position:
                lo[ax] = pos
            if hi[ax] == pl.position:
                hi[ax] = pos
        out[ax] = moved
    return lo, hi, out


def _count_in_box(cols: tuple, lo: np.ndarray, hi: np.ndarray) -> int:
    # points of the (x, y, z) columns inside the box, chunk by chunk
    from pcrecon.parallel import map_chunks

    def part(i: int, j: int) -> int:
        m = np.ones(j - i, dtype=bool)
        for ax, c in enumerate(cols):
            m &= c[i:j] >= lo[ax]
            m &= c[i:j] <= hi[ax]
        return int(np.count_nonzero(m))

    return int(sum(map_chunks(part, len(cols[0]))))


def _snap(values: list[tuple[float, int]], tol: float) -> tuple[np.ndarray, np.ndarray]:
    # Cluster line positions of one axis (from two projections) and return the
    # sorted raw values and their cluster representatives (support-weighted).
    if not values:
        return np.zeros(0), np.zeros(0)
    v = np.array([a for a, _ in values], dtype=np.float64)
    w = np.array([max(b, 1) for _, b in values], dtype=np.float64)
    order = np.argsort(v, kind="stable")
    v, w = v[order], w[order]
    cluster = np.r_[0, np.cumsum(np.diff(v) > tol)]
    rep = np.zeros(cluster[-1] + 1)
    for c in range(len(rep)):
        m = cluster == c
        rep[c] = np.sum(v[m] * w[m]) / np.sum(w[m])
    return v, rep[cluster]


def _snap_value(x: float, raw: np.ndarray, rep: np.ndarray) -> float:
    i = int(np.argmin(np.abs(raw - x)))
    return float(rep[i])


def reconstruct(cloud, params: dict | None = None, progress=None, stations=None) -> BuildingModel:
    """Reconstruct the Manhattan interior of one building component.

    Parameters
    ----------
    cloud : PointCloud or (n, 3) float64 array (local metres)
    params : dict, optional
        Overrides of :data:`pcrecon.manhattan.params.DEFAULTS` (``None`` = automatic).
    progress : callable(stage, fraction), optional
    stations : (k, 3) float64, optional
        Scanner positions in the cloud's local frame (E57 poses, PCD VIEWPOINT, a
        stations file); default: estimated from the scan
        (:func:`pcrecon.manhattan.stations.estimate_stations`).  The floor and
        ceiling are the planes the stations stand between, and a wall has every
        station on its inner side.

    Returns
    -------
    BuildingModel
        In the cloud's local frame; ``cuboids`` and ``projections`` in the
        pose-normalised frame (``p_pose = R(rotation) (p - pivot)``).

    Raises
    ------
    ReconstructionError
        The input cannot be modelled (too few points, no closed Manhattan room).
    InvalidParameter
        A parameter override is invalid.
    """
    from pcrecon.cloud import PointCloud

    t0 = time.perf_counter()
    times: dict = {}
    if isinstance(cloud, PointCloud):
        xyz, offset, crs = cloud.xyz, np.asarray(cloud.offset, dtype=np.float64), cloud.crs
    else:
        xyz, offset, crs = np.asarray(cloud, dtype=np.float64), np.zeros(3), None
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InvalidPointCloud(f"expected points of shape (n, 3), got {xyz.shape}")
    if len(xyz) < MIN_POINTS:
        raise ReconstructionError(f"the scan has {len(xyz)} points; the Manhattan reconstruction "
                                  f"needs at least {MIN_POINTS} (a room scan has 1e5-1e7)")
    if not isinstance(cloud, PointCloud) and not np.isfinite(xyz).all():  # a PointCloud is finite
        keep = np.isfinite(xyz).all(axis=1)
        xyz = xyz[keep]
    overrides = prm.validate(params)
    seed = int(overrides.get("seed", 0))
    # Walls at several plan angles (issue 19): modelled by pcrecon.anyangle; a
    # scan whose walls follow one Manhattan frame goes on below, unchanged.
    from pcrecon.anyangle.dispatch import route

    other = route(xyz, offset, crs, overrides, progress, stations)
    if other is not None:
        return other


    # 1. measurements and parameters -------------------------------------------
    report(progress, "measuring spacing and noise", 0.02)
    # The start of the pose search needs no measured parameter: it runs on a
    # second thread while spacing and noise are measured (both are mostly
    # numpy/scipy work that releases the GIL).
    from pcrecon.parallel import executor, workers

    _sample(xyz, _SAMPLE_MEASURE, seed)  # the scan's draw, made once before the threads share it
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
        spacing, noise, spacing_far, local = _measure(xyz, seed)
        lev = lev or estimate_levelling(xyz, seed, max(noise, 5e-4), local)
        if lev.applied:
            xyz = level(xyz, lev)
        vp, cen, angle0 = _pose_start(xyz, pose_voxel, seed)
    else:
        start = pool.submit(_pose_start, xyz, pose_voxel, seed)
        try:
            spacing, noise, spacing_far, local = _measure(xyz, seed)
            # (from the normals the noise measurement computed: a few plane fits)
            lev = lev or estimate_levelling(xyz, seed, max(noise, 5e-4), local)
        except BaseException:
            start.exception()  # (the pose start ends before the error is raised)
            raise
        vp, cen, angle0 = start.result()
        if lev.applied:
            xyz = level(xyz, lev)
            vp, cen, angle0 = _pose_start(xyz, pose_voxel, seed)
    if lev.applied and stations is not None:
        stations = level(np.asarray(stations, dtype=np.float64).reshape(-1, 3), lev)
    p = prm.resolve(overrides, spacing, noise, spacing_far)
    sigma = max(p["noise"], 5e-4)
    if p["spacing"] > SPARSE_LIMIT * p["min_element"]:
        raise ReconstructionError(
            f"the scan's points are {100 * p['spacing']:.1f} cm apart (median nearest-neighbour distance); "
            f"the Manhattan reconstruction needs at most {100 * SPARSE_LIMIT * p['min_element']:.0f} cm to "
            f"resolve elements of {100 * p['min_element']:.0f} cm (min_element): the scan is too sparse "
            "(thinned?); use the original scan")
    times["measure"] = time.perf_counter() - t0

    # 2. pose normalisation and extent ------------------------------------------
    t = time.perf_counter()
    report(progress, "pose normalisation", 0.1)
    # (vp, cen and angle0 come from _pose_start, run during the measurements.)
    pivot = np.array([float(np.median(vp[:, 0])), float(np.median(vp[:, 1])), 0.0])
    margin = max(4 * sigma, 2 * max(p["grid_xy"], p["grid_yz"], p["grid_xz"]), 0.02)

    S = _sample(xyz, _SAMPLE_EXTENT, seed)

    # Horizontal planes do not move under a rotation about Z (nor, with the
    # pivot at z = 0, in z): found once, with the floor and ceiling of the
    # stations (known or estimated).
    if stations is not None:
        stations = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
        if not len(stations) or not np.isfinite(stations).all():
            raise InvalidParameter(f"stations must be a (k, 3) array of finite positions, got {stations.tolist()}")
    horizontal, st_levels = stages.levels_of(S, p, stations)
    last_angle: list = []  # the angle at which the walls were last measured

    def extent_of(angle: float):
        P = to_pose(S, angle, pivot)
        kw = {}
        if st_levels is not None:
            kw = dict(stations=to_pose(st_levels.stations, angle, pivot),
                      levels=(st_levels.floors, st_levels.ceilings))
        out = robust_extent(P, p["plane_bin"], min_coverage=p["min_wall_area"],
                            rel_coverage=p["rel_wall_area"], horizontal=horizontal, **kw)
        last_angle[:] = [angle]
        return out

    def retrack_at(angle: float, planes_: dict, lo_: np.ndarray, hi_: np.ndarray):
        # the known walls re-measured after a small turn (see _retrack)
        out = _retrack(to_pose(S, angle, pivot), planes_, lo_, hi_, 0.05, margin)
        last_angle[:] = [angle]
        return out

    lo, hi, planes = extent_of(angle0)
    V = to_pose(vp, angle0, pivot)
    inroom = _in_box(V, lo - 0.3, hi + 0.3)
    angle_hull = angle0
    if inroom.sum() >= 10:
        # (no np.unique of the plan points first: the hull does not change, and
        # min_area_rectangle keeps only each x column's extremes before its own
        # unique; the row-wise unique of ~40 k points cost ~50 ms)
        rect = min_area_rectangle(np.compress(inroom, vp[:, :2], axis=0))
        # The minimum-area rectangle of a Manhattan room is aligned with its
        # walls except for unusual plans (e.g. a staircase-shaped footprint):
        # trust it only close to the histogram angle.
        if abs(fold_angle(rect.angle - angle0)) < np.deg2rad(2.0):
            angle_hull = rect.angle
    angle = angle_hull
    # how far the turn to the hull's angle moves the room's farthest wall point
    reach = float(np.max(np.abs(np.stack([lo[:2], hi[:2]])))) * abs(angle_hull - angle0)
    if reach > 0.025:
        lo, hi, planes = extent_of(angle)
    elif angle_hull != angle0:
        # the walls moved by less than half the 5 cm band: the known walls are
        # re-measured where they now are (as in the refinement below)
        lo, hi, planes = retrack_at(angle, planes, lo, hi)
    refine_info = []
    if p["refine_pose"]:
        # The hull of 10 cm virtual points is good to about half a degree; a
        # wide band first, until the correction is small, then a tight one,
        # until it vanishes.  A wide band sees only the middle of a long wall
        # that is still turned, so each step undershoots: starting 1.5 degrees
        # off (a poor hull), it takes several wide steps, not a fixed two.
        # After a large correction the walls have moved (up to L * d about
        # the pivot): their positions are re-measured before going on.
        tight = max(3 * sigma, 0.01)
        wide = True
        for it in range(12):
            band = 0.05 if wide else tight
            P = to_pose(S, angle, pivot)
            inside = _in_box(P, lo - margin, hi + margin)
            d, used = refine_angle(np.compress(inside, P[:, :2], axis=0), [pl.position for pl in planes[0]],
                                   [pl.position for pl in planes[1]], band)
            refine_info.append((float(np.rad2deg(d)), used))
            angle += d
            if abs(d) > np.deg2rad(0.5):
                lo, hi, planes = extent_of(angle)
            elif abs(d) > np.deg2rad(0.05):
                # a small turn moves a wall by less than the band: re-measuring
                # the known walls where they now are is enough (and ~20x cheaper)
                lo, hi, planes = retrack_at(angle, planes, lo, hi)
            if wide:
                wide = it < 1 or abs(d) >= np.deg2rad(0.05)
            elif abs(d) < np.deg2rad(0.002):
                break
        # Keep the reported rotation in (-45, 45] degrees (Manhattan ambiguity
        # resolved to the smallest |angle|) even when a refinement crossed 45.
        angle = float(fold_angle(angle))
        # Re-measured unless the angle is within the loop's 0.002 degree stop
        # criterion of the last measurement (walls move < 0.4 mm over 10 m); after
        # a turn of less than 0.05 degrees (< 9 mm over 10 m) the known walls
        # are re-measured in place rather than searched for again.
        turned = abs(angle - last_angle[0])
        if turned > np.deg2rad(0.05):
            lo, hi, planes = extent_of(angle)
        elif turned > np.deg2rad(0.002):
            lo, hi, planes = retrack_at(angle, planes, lo, hi)
    times["pose"] = time.perf_counter() - t

    # 3. per-plane boundary lines -----------------------------------------------
    t = time.perf_counter()
    # The whole scan is rotated once; the images are counted from it in place
    # (project_many) and the line fits use seeded samples of it: no (n, 3)
    # copy of the in-extent points is made (on 10 M points the copies and
    # masks of separate passes cost more than the counting).
    # The scan in the pose frame as contiguous x, y, z columns (what the
    # whole-scan passes read); samples of it are the rotated samples of xyz.
    cols = to_pose_columns(xyz, angle, pivot, dtype=np.float32)
    n_all = len(xyz)
    box_lo, box_hi = lo - margin, hi + margin
    n_in = int(np.count_nonzero(_in_box(to_pose(_sample(xyz, _SAMPLE_EXTENT, seed), angle, pivot),
                                        box_lo, box_hi)))
    if n_in * n_all < MIN_POINTS * min(n_all, _SAMPLE_EXTENT):
        raise ReconstructionError(f"only about {n_in * n_all // min(n_all, _SAMPLE_EXTENT)} points lie "
                                  "inside the room's extent; nothing to reconstruct")
    # Millimetre line positions need thousands of points per line, not all
    # of them: a seeded sample bounds the cost on 10 M point scans.
    L = to_pose(_sample(xyz, _SAMPLE_LINES, seed), angle, pivot)
    # (np.compress: a row selection ~2x faster than boolean indexing of (n, 3) rows)
    L = np.compress(_in_box(L, box_lo, box_hi), L, axis=0)
    plane_lines = {}
    notes_xy: list = []
    support_notes: list = []
    plane_data = {}
    images: dict = {}

    def request_images(names, lo_, hi_):
        rq, keys = [], []
        for name in names:
            g = p[f"grid_{name.lower()}"]
            rq.append(dict(plane=name, grid=g, lo=lo_ - margin, hi=hi_ + margin))
            keys.append(name)
            if name == "XY" and planes.get("ceilings"):
                rq.append(dict(plane=name, grid=g, lo=lo_ - margin, hi=hi_ + margin,
                               zmin=min(planes["ceilings"]) - p["plan_band"]))
                keys.append("XY_high")
        images.update(zip(keys, project_many(cols, rq)))

    request_images(["XY"], lo, hi)
    for k, name in enumerate(("XY", "YZ", "XZ")):
        report(progress, f"boundary lines {name}", 0.2 + 0.1 * k)
        a, b, _ = PLANES[name]
        g = p[f"grid_{name.lower()}"]
        if name == "YZ":
            request_images(["YZ", "XZ"], lo, hi)
        counts, origin = images[name]
        close_max = max(1, int(p["min_element"] / g) | 1)
        if name == "XY" and planes.get("ceilings"):
            # Plan outline masked by the ceiling-level image: open doors'
            # reveals do not notch it (see projection.plan_occupancy).
            counts_high, _ = images["XY_high"]
            img, used_high = plan_occupancy(counts, counts_high, p["density_frac"],
                                            max(1, int(round(p["plan_cell"] / g))), close_max=close_max)
            notes_xy = [] if used_high else ["XY outline: ceiling-level image too sparse, plain silhouette used"]
        else:
            # Side views: rows are z, so each column is one floor-to-ceiling
            # interval of a room without overhangs.
            img = occupancy(counts, p["density_frac"], close_max=close_max,
                            fill_columns=bool(p["fill_columns"]))
        pts2 = L[:, [a, b]]
        try:
            boundary, lines = bnd.model_boundary(img, origin, g, pts2, p[f"dp_{name.lower()}"],
                                                 sigma, p["snap"], min_depth=p["min_element"] * 0.99,
                                                 max_turn=np.deg2rad(p["merge_angle"]))
            # (the plan's cells are judged on the plain silhouette: the ceiling-level
            # mask that keeps open doors' reveals out of the outline also cuts the
            # room's far ends where the ceiling is sparse, and the reveals lie beyond
            # the outermost supported wall anyway)
            full = stages.seen(counts, g) if name == "XY" and planes.get("ceilings") else None
            img, boundary, lines, n_dropped = stages.support_pass(name, img, origin, g, boundary, lines, L, lo, hi,
                                                            sigma, p, pts2, planes.get("open_sides", ()), full,
                                                            None if st_levels is None else
                                                            to_pose(st_levels.stations, angle, pivot))
        except ReconstructionError as exc:
            raise ReconstructionError(f"{name} plane: {exc}") from None
        if n_dropped:
            support_notes.append(f"{name} outline: {n_dropped} boundary line(s) without wall points dropped "
                                 "(occlusion shadows or gaps of the projection, not faces)")
        plane_lines[name] = lines
        plane_data[name] = (img, origin, g, boundary)
        if name == "XY":
            # The plan outline (masked at ceiling level) bounds the room in x
            # and y at least as tightly as the extent; on open sides (no wall
            # found) it is tighter, and the side projections must not collect
            # what lies beyond it.
            poly = bnd.corners(lines)
            new_lo = np.maximum(lo[:2], poly.min(axis=0))
            new_hi = np.minimum(hi[:2], poly.max(axis=0))
            if (new_hi - new_lo > 0.5).all() and (np.abs(new_lo - lo[:2]) + np.abs(new_hi - hi[:2]) > 1e-9).any():
                lo[:2], hi[:2] = new_lo, new_hi
                L = np.compress(_in_box(L, lo - margin, hi + margin, axes=(0, 1)), L, axis=0)
    times["boundary"] = time.perf_counter() - t

    # 4. snap line positions across planes; rectangles; cuboids ------------------
    t = time.perf_counter()
    per_axis: dict = {0: [], 1: [], 2: []}
    for name, lines in plane_lines.items():
        a, b, _ = PLANES[name]
        for ln in lines:
            per_axis[a if ln.vertical else b].append((ln.rho, ln.support))
    snapped = {ax: _snap(vals, p["snap"]) for ax, vals in per_axis.items()}
    per_plane = {}
    polygons = {}
    ext_lo = lo - 1.0
    ext_hi = hi + 1.0
    for name, lines in plane_lines.items():
        a, b, c = PLANES[name]
        fixed = []
        for ln in lines:
            ax = a if ln.vertical else b
            raw, rep = snapped[ax]
            fixed.append(bnd.Line(ln.vertical, _snap_value(ln.rho, raw, rep), ln.start, ln.end, ln.support))
        poly = bnd.clean_polygon(bnd.corners(fixed))
        if len(poly) < 4:
            raise ReconstructionError(f"{name} plane: the boundary collapsed to {len(poly)} corners")
        polygons[name] = poly
        per_plane[name] = polygon_to_rectangles(poly)
    # Cuboids by extrusion with the room's extent along the missing axis (the
    # extent of the snapped line positions of the other two planes).  The CSG
    # uses the same rectangles extruded 1 m beyond it, so that no face of one
    # plane's solid is coplanar with the extent of another's by accident.
    model_lo = np.array([snapped[ax][1].min() if snapped[ax][1].size else lo[ax] for ax in range(3)])
    model_hi = np.array([snapped[ax][1].max() if snapped[ax][1].size else hi[ax] for ax in range(3)])
    csg_cubs = {}
    for name, rects in list(per_plane.items()):
        c = PLANES[name][2]
        csg_cubs[name] = extrude(rects, name, ext_lo[c], ext_hi[c])
        per_plane[name] = extrude(rects, name, model_lo[c], model_hi[c])
    cuboids = tuple(cb for name in ("XY", "YZ", "XZ") for cb in per_plane[name])
    times["primitives"] = time.perf_counter() - t

    # 5. CSG, wireframe, faces --------------------------------------------------
    t = time.perf_counter()
    report(progress, "CSG and wireframe", 0.55)
    extents = {name: (ext_lo[PLANES[name][2]], ext_hi[PLANES[name][2]]) for name in polygons}
    solid = interior_solid(csg_cubs, polygons, extents)
    if solid.volume <= 0:
        raise ReconstructionError("the reconstructed interior has no volume")
    edges = feature_edges(solid)
    corners = solid_corners(solid)
    faces = wall_faces(solid)
    lvls = solid_levels(solid)
    if len(faces) < 4:
        raise ReconstructionError(f"the interior solid has {len(faces)} wall faces; a room needs >= 4")
    times["wireframe"] = time.perf_counter() - t

    # Sanity: a Manhattan interior puts most points on the model's planes.
    S = to_pose(_sample(xyz, 200_000, seed), angle, pivot)
    S = np.compress(_in_box(S, lo - margin, hi + margin), S, axis=0)
    tol = max(4 * sigma, 0.02)
    on = np.zeros(len(S), dtype=bool)
    for ax in range(3):
        vals = np.unique(snapped[ax][1])
        if vals.size:
            j = np.clip(np.searchsorted(vals, S[:, ax]), 1, max(len(vals) - 1, 1))
            d = np.minimum(np.abs(S[:, ax] - vals[j - 1]), np.abs(S[:, ax] - vals[np.minimum(j, len(vals) - 1)]))
            on |= d < tol
    on_frac = float(on.mean())
    if on_frac < 0.25:
        raise ReconstructionError(f"only {on_frac:.0%} of the points lie on the axis-parallel planes of "
                                  "the model: the scan does not look like a Manhattan interior")

    # 6. openings -----------------------------------------------------------------
    t = time.perf_counter()
    notes = list(notes_xy) + support_notes
    if st_levels is None:
        notes.append("the scanner stations' floor and ceiling could not be decided: the room's levels "
                     "follow the scan's lowest and highest planes (check for ground or roofs seen outside)")
    if lev.applied:
        notes.append(f"the scan is tilted {np.rad2deg(lev.tilt):.3f} degrees (up from its {lev.source}): the model "
                     "is in the levelled local frame (p_scan = level_rotation^T (p - level_centre) + level_centre)")
    elif lev.source not in ("off", "none") and lev.tilt > np.deg2rad(LEVEL_MIN_TILT_DEG):
        notes.append(f"the scan looks tilted {np.rad2deg(lev.tilt):.2f} degrees, but its horizontal planes and its "
                     f"walls disagree by {np.rad2deg(lev.disagreement):.2f} degrees (no single tilt): not levelled")
    if planes.get("open_sides"):
        notes.append("no wall found at " + ", ".join(planes["open_sides"]) + " (pose frame): the room is "
                     "bounded there by the extent of the ceiling points (an open or unscanned end)")
    if planes.get("far_walls"):
        notes.append("sparse far end(s) at " + ", ".join(planes["far_walls"]) + " (pose frame): the wall is the "
                     "plane where the stations' rays end (pcrecon.manhattan.farwall), not a dense wall plane")
    openings_pose: tuple = ()
    if p["openings"]:
        report(progress, "openings", 0.65)
        try:
            from pcrecon.manhattan.openings import detect_openings
        except ImportError as exc:
            notes.append(f"openings skipped: pcrecon.manhattan.openings is not available ({exc})")
        else:
            # Openings are told apart from occlusion shadows by what is seen
            # through them, so points up to ~1.5 m behind the walls are passed too.
            # (detect_openings selects the points near each wall itself, so
            # the whole pose-frame scan is passed, not a copy of its near part)
            oparams = {"buffer": p["wall_buffer"], "seen_through": bool(p["openings_seen_through"])}
            if p["opening_grid"] is not None:
                oparams["grid"] = p["opening_grid"]
            openings_pose = tuple(detect_openings(None, tuple(faces), tuple(lvls), oparams, columns=cols,
                                                  stations=None if st_levels is None else
                                                  to_pose(st_levels.stations, angle, pivot)))
    opening_stats = stages.opening_stats(openings_pose, faces, cols, p)
    times["openings"] = time.perf_counter() - t

    # 7. back to the scan's local frame (the levelled one for a tilted scan: walls
    # vertical and levels horizontal, as the exporters need) ---------------------------
    back = lambda a: from_pose(a, angle, pivot)  # noqa: E731
    Rz = rotation_matrix(angle)
    Rl = lev.rotation if lev.applied else np.eye(3)
    faces_local = tuple(WallFace(f.id, back(f.corners), np.asarray(f.normal) @ Rz) for f in faces)
    openings_local = tuple(Opening(o.kind, o.wall_id, back(o.corners)) for o in openings_pose)
    lvls_local = tuple(Level(lv.kind, lv.elevation, tuple(back(pg) for pg in lv.polygons)) for lv in lvls)
    wf = [edges]
    kinds = ["room"] * len(edges)
    for o in openings_pose:
        c = np.asarray(o.corners)
        wf.append(np.stack([c, np.roll(c, -1, axis=0)], axis=1))
        kinds += [o.kind] * 4
    wire = np.concatenate(wf) if len(wf) > 1 else edges
    projections = tuple(
        Projection(name, plane_data[name][0], plane_data[name][1], plane_data[name][2],
                   plane_data[name][3], polygons[name])
        for name in ("XY", "YZ", "XZ"))
    dims = hi - lo
    stats = {
        "points": {"input": int(len(xyz)), "in_extent": _count_in_box(cols, lo - margin, hi + margin),
                   "virtual": int(len(vp))},
        "levelling": lev.stats(),
        "rotation_deg": float(np.rad2deg(angle)),
        "rotation_histogram_deg": float(np.rad2deg(angle0)),
        "rotation_hull_deg": float(np.rad2deg(angle_hull)),
        "rotation_refinement": refine_info,
        "pivot": pivot.tolist(),
        "extent_pose": {"lo": model_lo.tolist(), "hi": model_hi.tolist(), "size": (model_hi - model_lo).tolist()},
        "extent_planes": {"lo": lo.tolist(), "hi": hi.tolist(), "size": dims.tolist()},
        "dominant_planes": {"xyz"[ax]: [round(pl.position, 4) for pl in planes[ax]] for ax in range(3)},
        "points_on_model_planes": on_frac,
        # sides of the extent (pose frame, e.g. "xmax") with no wall seen / with the wall found from the rays
        "sides": {"open": list(planes.get("open_sides", ())), "far_walls": list(planes.get("far_walls", ()))},
        "openings": opening_stats,
        "stations": None if st_levels is None else {
            "estimated": bool(st_levels.estimated),
            "positions": np.round(st_levels.stations, 3).tolist(),
            "floors": [None if not np.isfinite(v) else round(float(v), 4) for v in st_levels.floors],
            "ceilings": [None if not np.isfinite(v) else round(float(v), 4) for v in st_levels.ceilings]},
        "volume_m3": float(solid.volume),
        "notes": notes,
        "timing": {**times, "total": time.perf_counter() - t0},
    }
    return BuildingModel(
        solid=Mesh(back(solid.vertices), np.asarray(solid.faces)),
        cuboids=cuboids,
        rotation=float(angle),
        pivot=pivot,
        level_rotation=np.array(Rl),
        level_centre=np.array(lev.centre if lev.applied else np.zeros(3)),
        corners=back(corners) if len(corners) else np.zeros((0, 3)),
        wall_faces=faces_local,
        openings=openings_local,
        levels=lvls_local,
        wireframe=back(wire) if len(wire) else np.zeros((0, 2, 3)),
        wireframe_kinds=np.array(kinds, dtype=object).astype(str),
        offset=offset,
        crs=crs,
        parameters=p,
        stats=stats,
        projections=projections,
    )
