"""The Manhattan interior reconstruction, stage by stage (seed 001).

:func:`reconstruct` takes a :class:`~pcrecon.cloud.PointCloud` and returns a
:class:`~pcrecon.model.BuildingModel`; it never writes files.

Each stage is a function of the earlier stages' frozen results, in its own module
(timings in seconds recorded in ``model.stats["timing"]``):

1. (:mod:`~pcrecon.manhattan.measure`) measure spacing (median and 90th percentile) and noise on a seeded sample;
   resolve the parameters (:mod:`pcrecon.manhattan.params`);
2. (:mod:`~pcrecon.manhattan.orient`) levels from the scanner stations (known, or estimated from the density of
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
3. (:mod:`~pcrecon.manhattan.outlines`) per plane XY, YZ, XZ: count image, occupancy (XY masked at ceiling level
   so open doors' reveals do not notch it), boundary, Douglas-Peucker, group
   merging, Manhattan lines refined on the original points, occluded corners
   and shallow excursions resolved; lines whose face no point supports (and
   no occluder hides) dropped and the outline rebuilt from the arrangement of
   the supported lines (:mod:`pcrecon.manhattan.support`);
4. (:mod:`~pcrecon.manhattan.solid`) line positions of the three planes are snapped together per axis (one wall
   seen in two projections is one plane), polygons -> rectangles -> cuboids;
5. CSG (manifold3d) -> interior solid; wireframe, corners, wall faces, levels;
6. (here) openings (``pcrecon.manhattan.openings.detect_openings``) on the wall faces,
   in the pose-normalised frame, and their reveal depths
   (:mod:`pcrecon.manhattan.reveals`, in ``stats["openings"]``);
7. (here) everything rotated back into the scan's local frame; a tilted scan is levelled
   first (:mod:`pcrecon.manhattan.levelling`) and its model stays in the levelled
   local frame (``model.level_rotation`` / ``level_centre`` lead back to the scan's).

The fixed thresholds of the stages are :class:`pcrecon.manhattan.params.Thresholds`
(each with its reason); the user's parameters are :data:`pcrecon.manhattan.params.DEFAULTS`.
"""

from __future__ import annotations

import time

import numpy as np

from pcrecon.errors import InvalidPointCloud, ReconstructionError
from pcrecon.model import BuildingModel, Level, Mesh, Opening, Projection, WallFace
from pcrecon.progress import report

from pcrecon.manhattan import params as prm
from pcrecon.manhattan import stages
from pcrecon.manhattan.extent import TooFewPlanes
from pcrecon.manhattan.levelling import LEVEL_MIN_TILT_DEG, refuse_tilted
from pcrecon.manhattan.measure import MAX_EXTENT_M, MIN_POINTS, SPARSE_LIMIT, Measured, measure, measure_stage
from pcrecon.manhattan.orient import Pose, pose_stage
from pcrecon.manhattan.outlines import Outlines, outline_stage
from pcrecon.manhattan.pose import from_pose, rotation_matrix
from pcrecon.manhattan import sampling
from pcrecon.manhattan.sampling import count_in_box, sample
from pcrecon.manhattan.solid import Interior, Primitives, on_planes, primitive_stage, solid_stage

__all__ = ["MIN_POINTS", "SPARSE_LIMIT", "reconstruct"]

# The names of these helpers before the stages moved to their modules (callers on
# other branches); new code imports them from measure and sampling.
_measure, _sample = measure, sample
_UNIFORM, _SAMPLE_CAP = sampling._UNIFORM, sampling._SAMPLE_CAP


def reconstruct(cloud, params: prm.ManhattanParams | dict | None = None, *, progress=None,
                stations=None) -> BuildingModel:
    """Reconstruct the Manhattan interior of one building component.

    Parameters
    ----------
    cloud : PointCloud or (n, 3) float64 array (local metres)
    params : ManhattanParams or dict, optional
        The parameters (:class:`pcrecon.manhattan.params.ManhattanParams`), or overrides
        of :data:`pcrecon.manhattan.params.DEFAULTS` (``None`` = automatic).
    progress : callable(stage, fraction), optional (keyword only, as ``stations``)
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
    t0 = time.perf_counter()
    xyz, offset, crs = _input(cloud)
    overrides = prm.validate(params)
    from pcrecon.manhattan.sloped_model import sloped_model
    from pcrecon.manhattan.slopes import sloped_over_model

    try:
        model = _reconstruct(xyz, offset, crs, overrides, progress, stations, t0)
    except ReconstructionError as exc:
        # a room under a pitched roof has no level ceiling over most of it: the box model
        # fails; the refusal then names the sloped ceilings and their pitch
        from pcrecon.manhattan.slopes import SlopedCeilingError, sloped_ceilings

        if isinstance(exc, SlopedCeilingError):
            raise
        found = sloped_ceilings(xyz, stations, int(overrides.get("seed", 0)))
        if found:
            # modelled under them when the scan decides the roof, else refused by name
            return sloped_model(xyz, offset, crs, found, stations, overrides, f"the box model failed: {exc}")
        raise
    # a box modelled under part of a pitched roof (its ridge taken for a flat ceiling) is not the room
    found = sloped_over_model(model, xyz, int(overrides.get("seed", 0)))
    if found:
        size = (model.stats.get("extent_pose") or {}).get("size")  # (in the frame its walls follow)
        size = np.ptp(np.asarray(model.solid.vertices), axis=0) if size is None else size
        return sloped_model(xyz, offset, crs, found, stations, overrides,
                            "the box model would be a {:.2f} x {:.2f} x {:.2f} m box under them".format(*size))
    from pcrecon.manhattan.unseen_ceiling import refuse_unseen

    # (a side with no wall, its floor going on under nothing seen: a slope with no points on it)
    refuse_unseen(model, xyz)
    return model


def _reconstruct(xyz, offset, crs, overrides, progress, stations, t0) -> BuildingModel:
    times: dict = {}
    # Walls at several plan angles (issue 19): modelled by pcrecon.anyangle; a
    # scan whose walls follow one Manhattan frame goes on below, unchanged.
    from pcrecon.anyangle.dispatch import route

    other = route(xyz, offset, crs, overrides, progress, stations)
    if other is not None:
        return other

    report(progress, "measuring spacing and noise", 0.02)
    m = measure_stage(xyz, overrides, stations)
    times["measure"] = time.perf_counter() - t0

    t = time.perf_counter()
    report(progress, "pose normalisation", 0.1)
    try:
        pose = pose_stage(m)
    except TooFewPlanes as exc:
        # (a scan tilted beyond what the box search tolerates and left unlevelled: named as such)
        raise refuse_tilted(m.xyz, m.lev, m.seed, m.sigma, exc) from exc
    times["pose"] = time.perf_counter() - t

    t = time.perf_counter()
    ol = outline_stage(m, pose, progress)
    times["boundary"] = time.perf_counter() - t

    t = time.perf_counter()
    pr = primitive_stage(ol, m.p)
    times["primitives"] = time.perf_counter() - t

    t = time.perf_counter()
    report(progress, "CSG and wireframe", 0.55)
    inner = solid_stage(pr)
    times["wireframe"] = time.perf_counter() - t
    on_frac = on_planes(m, pose, ol, pr)

    t = time.perf_counter()
    notes = _notes(m, pose, ol)
    openings_pose, surfaces = _openings(m, pose, ol, inner, notes, progress)
    opening_stats = stages.opening_stats(openings_pose, inner.faces, ol.cols, m.p, surfaces)
    times["openings"] = time.perf_counter() - t

    stats = _stats(m, pose, ol, pr, inner, on_frac, opening_stats, notes)
    stats["timing"] = {**times, "total": time.perf_counter() - t0}
    return _local_model(m, pose, ol, pr, inner, openings_pose, offset, crs, stats)


def _input(cloud) -> tuple:
    # (xyz, offset, crs) of a PointCloud or an (n, 3) array, checked
    from pcrecon.cloud import PointCloud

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
    # (on every 1/100 000th point: a few ms; far returns and strays are outside the 1-99 %)
    span = np.ptp(np.percentile(xyz[:: max(1, len(xyz) // 100_000)], [1, 99], axis=0), axis=0)
    if not span.max() <= MAX_EXTENT_M:
        raise ReconstructionError("the central 98 % of the scan's points spans {:.3g} x {:.3g} x {:.3g} m, more "
                                  "than the {:.0f} m of any building interior: not a room or building scan "
                                  "(wrong units, or a terrain tile?)".format(*span, MAX_EXTENT_M))
    return xyz, offset, crs


def _notes(m: Measured, pose: Pose, ol: Outlines) -> list:
    # what the reader of the model must know about how it was made
    notes = list(ol.notes)
    lev = m.lev
    if pose.st_levels is None:
        notes.append("the scanner stations' floor and ceiling could not be decided: the room's levels "
                     "follow the scan's lowest and highest planes (check for ground or roofs seen outside)")
    if lev.applied:
        notes.append(f"the scan is tilted {np.rad2deg(lev.tilt):.3f} degrees (up from its {lev.source}): the model "
                     "is in the levelled local frame (p_scan = level_rotation^T (p - level_centre) + level_centre)")
    elif lev.source not in ("off", "none") and lev.tilt > np.deg2rad(LEVEL_MIN_TILT_DEG):
        notes.append(f"the scan looks tilted {np.rad2deg(lev.tilt):.2f} degrees, but its horizontal planes and its "
                     f"walls disagree by {np.rad2deg(lev.disagreement):.2f} degrees (no single tilt): not levelled")
    if pose.planes.get("open_sides"):
        notes.append("no wall found at " + ", ".join(pose.planes["open_sides"]) + " (pose frame): the room is "
                     "bounded there by the extent of the ceiling points (an open or unscanned end)")
    if pose.planes.get("floor_void"):
        area, size = pose.planes["floor_void"]
        notes.append(f"the floor has an opening of about {area:.1f} m^2 ({size[0]:.1f} x {size[1]:.1f} m, pose "
                     "frame) the scanner saw down through (a stair opening): a small share of the floor, the "
                     "model's floor runs over it")
    if pose.planes.get("far_walls"):
        notes.append("sparse far end(s) at " + ", ".join(pose.planes["far_walls"]) + " (pose frame): the wall is the "
                     "plane where the stations' rays end (pcrecon.manhattan.farwall), not a dense wall plane")
    return notes


def _openings(m: Measured, pose: Pose, ol: Outlines, inner: Interior, notes: list, progress) -> tuple:
    # (openings on the wall faces, pose frame; the measured wall surface's offset per face id)
    # (a note in ``notes`` when they were skipped)
    p = m.p
    if not p["openings"]:
        return (), {}
    report(progress, "openings", 0.65)
    try:
        from pcrecon.manhattan.openings import detect_openings_detailed
    except ImportError as exc:
        notes.append(f"openings skipped: pcrecon.manhattan.openings is not available ({exc})")
        return (), {}
    # Openings are told apart from occlusion shadows by what is seen
    # through them, so points up to ~1.5 m behind the walls are passed too.
    # (detect_openings selects the points near each wall itself, so
    # the whole pose-frame scan is passed, not a copy of its near part)
    oparams = {"buffer": p["wall_buffer"], "seen_through": bool(p["openings_seen_through"])}
    if p["opening_grid"] is not None:
        oparams["grid"] = p["opening_grid"]
    res = detect_openings_detailed(None, tuple(inner.faces), tuple(inner.levels), oparams, columns=ol.cols,
                                   stations=pose.stations_pose())
    sparse = res.parameters.get("too_sparse", {})
    if sparse:
        # (a hole smaller than that on these walls was not reported: it is not told from sampling gaps)
        notes.append("openings: wall(s) " + ", ".join(f"{w} (sides < {v:.2f} m)" for w, v in sorted(sparse.items()))
                     + " too sparse to tell the smallest openings from the gaps between their points")
    return res.openings, dict(res.parameters.get("surface_offset", {}))


def _stats(m: Measured, pose: Pose, ol: Outlines, pr: Primitives, inner: Interior, on_frac: float,
           opening_stats: list, notes: list) -> dict:
    # model.stats without the timing
    lo, hi, planes, st_levels = ol.lo, ol.hi, pose.planes, pose.st_levels
    return {
        "points": {"input": int(len(m.xyz)), "in_extent": count_in_box(ol.cols, lo - pose.margin, hi + pose.margin),
                   "virtual": int(len(m.vp))},
        "levelling": m.lev.stats(),
        "rotation_deg": float(np.rad2deg(pose.angle)),
        "rotation_histogram_deg": float(np.rad2deg(pose.angle0)),
        "rotation_hull_deg": float(np.rad2deg(pose.angle_hull)),
        "rotation_refinement": pose.refine_info,
        "pivot": pose.pivot.tolist(),
        "extent_pose": {"lo": pr.model_lo.tolist(), "hi": pr.model_hi.tolist(),
                        "size": (pr.model_hi - pr.model_lo).tolist()},
        "extent_planes": {"lo": lo.tolist(), "hi": hi.tolist(), "size": (hi - lo).tolist()},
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
        "volume_m3": float(inner.solid.volume),
        "notes": notes,
    }


def _local_model(m: Measured, pose: Pose, ol: Outlines, pr: Primitives, inner: Interior, openings_pose: tuple,
                 offset: np.ndarray, crs, stats: dict) -> BuildingModel:
    # Stage 7: back to the scan's local frame (the levelled one for a tilted scan:
    # walls vertical and levels horizontal, as the exporters need)
    angle, pivot, lev = pose.angle, pose.pivot, m.lev
    back = lambda a: from_pose(a, angle, pivot)  # noqa: E731
    Rz = rotation_matrix(angle)
    Rl = lev.rotation if lev.applied else np.eye(3)
    edges, corners, solid = inner.edges, inner.corners, inner.solid
    faces_local = tuple(WallFace(f.id, back(f.corners), np.asarray(f.normal) @ Rz) for f in inner.faces)
    openings_local = tuple(Opening(o.kind, o.wall_id, back(o.corners)) for o in openings_pose)
    lvls_local = tuple(Level(lv.kind, lv.elevation, tuple(back(pg) for pg in lv.polygons)) for lv in inner.levels)
    wf = [edges]
    kinds = ["room"] * len(edges)
    for o in openings_pose:
        c = np.asarray(o.corners)
        wf.append(np.stack([c, np.roll(c, -1, axis=0)], axis=1))
        kinds += [o.kind] * 4
    wire = np.concatenate(wf) if len(wf) > 1 else edges
    projections = tuple(Projection(name, *ol.data[name], pr.polygons[name]) for name in ("XY", "YZ", "XZ"))
    return BuildingModel(
        solid=Mesh(back(solid.vertices), np.asarray(solid.faces)),
        cuboids=pr.cuboids,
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
        parameters=m.p,
        stats=stats,
        projections=projections,
    )
