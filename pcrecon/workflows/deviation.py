"""Workflows of the steel-deviation job: ``sample_ifc`` and ``deviation``.

The only place that knows the order of the stages in :mod:`pcrecon.deviation`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.errors import InvalidParameter, PcreconError
from pcrecon.io.atomic import atomic_paths, owns_outputs
from pcrecon.progress import Progress, report


@dataclass(frozen=True)
class SampleIfcResult:
    output: str
    table: str
    n_points: int
    n_elements: int


#: the deviation job's optional engines (registration: Open3D, M3C2: numba) and the extra that brings them
ENGINES = ("open3d", "numba")
EXTRA = "pcrecon[deviation]"


def check_engines() -> None:
    """Raise :class:`~pcrecon.errors.MissingDependency` naming the extra when an engine is missing
    (before reading the inputs: the job would fail only after its first minutes)."""
    from pcrecon.errors import require_installed

    require_installed(ENGINES, EXTRA, "the deviation job")


def table_path(output: str | os.PathLike) -> Path:
    """Side-car JSON of the element lookup table of an as-designed cloud."""
    p = Path(output)
    return p.with_name(p.name + ".elements.json") if p.suffix == "" else p.with_suffix(".elements.json")


@owns_outputs("output", ("design",), lambda a: [a["output"], table_path(a["output"])], kind="file")
def sample_ifc(design: str | os.PathLike, output: str | os.PathLike, spacing: float = 0.02,
               classes: Sequence[str] | str | None = None,
               progress: Progress | None = None) -> SampleIfcResult:
    """IFC -> as-designed cloud file (+ ``<output>.elements.json`` lookup table).

    Per point: ``element`` (index into the table), ``ifc_class`` (index into the
    sorted class names of the table) and the outward ``normals``.
    """
    from pcrecon import io
    from pcrecon.deviation.sample_ifc import load_design, sample_design

    if not (0.001 <= spacing <= 1.0):
        raise InvalidParameter(f"--spacing must be between 0.001 and 1 m, got {spacing}")
    if Path(output).suffix.lower() not in (".ply", ".las", ".laz"):
        raise InvalidParameter(f"output must end in .ply, .las or .laz, got {output}")
    report(progress, "reading IFC", 0.0)
    d = load_design(design, classes)
    check_design_spacing(d, spacing)
    report(progress, "sampling", 0.5)
    s = sample_design(d, spacing)
    class_names = sorted(set(s.classes))
    table = {"source": str(design), "schema": d.schema, "spacing": spacing,
             "ifc_classes": class_names, "elements": s.table()}
    tpath = table_path(output)
    report(progress, "writing", 0.8)
    # the pair is one output: both complete, or neither replaced
    with atomic_paths([output, tpath]) as (ctmp, ttmp):
        ttmp.write_text(json.dumps(table, indent=1))
        io.write(ctmp, s.to_cloud())
    report(progress, "done", 1.0)
    return SampleIfcResult(str(output), str(tpath), len(s), len(s.guids))


def check_design_spacing(design, spacing: float, option: str = "--spacing") -> None:
    """Refuse a sampling ``spacing`` outside 1 mm..1 m or making more points than the named limit.

    Checked on the design's surface area (its triangles, already in memory) before
    a single sample is drawn: each square metre gives about ``1 / spacing**2`` points.
    """
    from pcrecon.limits import check_generated

    if not (0.001 <= spacing <= 1.0):
        raise InvalidParameter(f"{option} must be between 0.001 and 1 m, got {spacing}")
    area = sum(e.area() for e in design.elements)
    check_generated(area / spacing**2, f"{option} {spacing:g} m", f"on the design's {area:,.0f} m2 of surface")


# --------------------------------------------------------------------------- deviation
@dataclass(frozen=True, eq=False)
class DeviationResult:
    """Everything the deviation job computed (arrays in the design frame, metres).

    Attributes
    ----------
    registration : pcrecon.deviation.registration.Registration (scan -> design)
    design : Design; sample : DesignSample
    xyz : (n, 3) extracted scan points in the design frame
    element : (n,) element index per point (-1: none within reach)
    distance, lod : (n,) M3C2 signed distance and level of detection (NaN if undefined)
    members : list of MemberDeviation
    tolerance : metres
    timings : dict stage -> seconds
    n_scan : number of scan points read (after the optional crop)
    stations : (k, 3) scanner positions in the design frame, or None when not known
    station_index : (n,) station each extracted point was seen from (-1: unknown), or None
    stations_estimated : whether ``stations`` were estimated from the scan (none were given)
    """

    registration: object
    design: object
    sample: object
    xyz: np.ndarray
    element: np.ndarray
    distance: np.ndarray
    lod: np.ndarray
    members: list
    tolerance: float
    timings: dict
    n_scan: int
    stations: np.ndarray | None = None
    station_index: np.ndarray | None = None
    stations_estimated: bool = False


def _without_contacts(s):
    """DesignSample without the points that lie on (within one spacing of) another element."""
    from dataclasses import replace

    from scipy.spatial import cKDTree

    tree = cKDTree(s.xyz)
    d, i = tree.query(s.xyz, k=8, distance_upper_bound=s.spacing * 0.75)
    other = np.isfinite(d) & (s.element[np.minimum(i, len(s.xyz) - 1)] != s.element[:, None])
    keep = ~other.any(axis=1)
    return replace(s, xyz=s.xyz[keep], normals=s.normals[keep], element=s.element[keep],
                   face=None if s.face is None else s.face[keep])


#: a scan whose points all lie within this RMS distance of one plane (or line) has no 3D
#: structure to register a design to: refused at once (registration would search for
#: a minute and then fail on normals it cannot estimate).  A steel frame seen from
#: anywhere has member depths of 0.1 m and more.
MIN_SCAN_THICKNESS_M = 0.01


def _check_3d_structure(xyz: np.ndarray) -> None:
    from pcrecon.errors import ReconstructionError

    sample = xyz[:: max(1, len(xyz) // 200_000)]
    spread = np.sqrt(np.maximum(np.linalg.eigvalsh(np.cov((sample - sample.mean(axis=0)).T)), 0.0))
    if spread[0] < MIN_SCAN_THICKNESS_M:
        shape = "a line" if spread[1] < MIN_SCAN_THICKNESS_M else "a plane"
        raise ReconstructionError(
            f"the scan cannot be registered to the design: its points lie within {spread[0] * 1000:.1f} mm "
            f"(RMS) of {shape}, it has no 3D structure (a scan of a steel structure has member depths)")


def analyse(design, scan, *, tolerance: float = 0.01, classes=None, spacing: float = 0.02,
            crop=None, coarse: str = "auto", fine: str = "icp", extract_cell: float = 0.2,
            cyl_radius: float = 0.03, max_distance: float = 0.1, max_points: int = 1_500_000,
            seed: int = 0, progress: Progress | None = None, stations=None,
            station_index: np.ndarray | None = None) -> DeviationResult:
    """Run prepare -> register -> extract -> M3C2 -> per-member analysis.

    Parameters
    ----------
    design : path of an IFC file, or a :class:`~pcrecon.deviation.sample_ifc.Design`
    scan : path of a scan, a :class:`~pcrecon.cloud.PointCloud` or an (n, 3) array (global coords)
    tolerance : metres, the member status threshold
    crop : optional (xmin, ymin, zmin, xmax, ymax, zmax) pass-through box in scan coordinates
    coarse, fine : registration methods (see :func:`pcrecon.deviation.registration.register`)
    extract_cell : leaf size of the design-occupancy extraction, metres
    cyl_radius, max_distance : M3C2 cylinder radius and half-length, metres
    max_points : the analysis voxel-thins larger scans to about this many points
    stations : optional (k, 3) scanner positions in the scan's (global) frame, or the path of a
        stations file (:func:`pcrecon.io.stations.read_stations`); default: the scan file's own
        (E57 poses, PCD VIEWPOINT: :func:`pcrecon.io.read_scan`), else none; ``False`` ignores
        them.  A scan point lies on a design surface facing the station it was seen from, which tells the two faces of a plate apart and
        rejects clutter behind a member
    station_index : optional (n,) station of each scan point (index into ``stations``, -1 =
        unknown); default the cloud's ``scan_index`` (one per E57 scan) or ``scan_id`` attribute
        when there is one.  Without it a point may come from any station (a weaker test)
    """
    import time

    check_engines()
    from pcrecon.cloud import PointCloud
    from pcrecon.deviation import registration as reg
    from pcrecon import io
    from pcrecon.deviation.sample_ifc import Design, load_design, sample_design
    from pcrecon.errors import InvalidPointCloud

    if not (0 < tolerance < 1):
        raise InvalidParameter(f"--tolerance must be between 0 and 1 m, got {tolerance}")
    timings = {}
    t = time.perf_counter()
    if not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32:
        raise InvalidParameter(f"seed must be an integer in 0..{2**32 - 1}, got {seed!r}")
    report(progress, "reading design", 0.0)
    d = design if isinstance(design, Design) else load_design(design, classes)
    check_design_spacing(d, spacing)
    s = sample_design(d, spacing)
    timings["design"] = time.perf_counter() - t
    t = time.perf_counter()
    report(progress, "reading scan", 0.1)
    if isinstance(scan, np.ndarray):  # global coordinates: a cloud of offset 0 holds them as they are
        scan = PointCloud(np.asarray(scan, dtype=np.float64))
    # the stations (given, a stations file, E57 poses, PCD VIEWPOINT) and the station of
    # each point (given, else the file's scan_index / scan_id) come with the scan
    sc = io.read_scan(scan, stations, station_index=station_index)
    xyz = sc.cloud.global_xyz()
    st = sc.global_stations()
    sidx = sc.indexed_stations()
    sidx = np.full(len(xyz), -1, np.int64) if sidx is None else sidx
    if crop is not None:
        lo, hi = np.asarray(crop[:3], float), np.asarray(crop[3:], float)
        inside = np.all((xyz >= lo) & (xyz <= hi), axis=1)
        xyz = xyz[inside]
        sidx = sidx[inside]
    if len(xyz) < 100:
        raise InvalidPointCloud(f"the scan has {len(xyz)} points (after cropping); need at least 100")
    _check_3d_structure(xyz)
    n_scan = len(xyz)
    if len(xyz) > max_points:
        from pcrecon.preprocess import voxel_downsample

        vs = 0.004
        while True:
            cen, inv = voxel_downsample(xyz - xyz.min(axis=0), vs)
            if len(cen) <= max_points:
                break
            vs *= 1.5
        # a voxel of a few mm rarely mixes stations: keep the station of its first point
        first = np.unique(inv, return_index=True)[1]
        xyz, sidx = cen + xyz.min(axis=0), sidx[first]
    timings["read"] = time.perf_counter() - t
    report(progress, "registering", 0.2)
    try:
        r = reg.register(xyz, s.xyz, s.normals, coarse=coarse, fine=fine, seed=seed, design_element=s.element,
                         stations=st, station_index=sidx if st is not None else None,
                         design_triangles=None if stations is False else [e.triangles() for e in d.elements])
    except RuntimeError as exc:
        if isinstance(exc, PcreconError) or "open3d" not in str(exc).lower():
            raise
        # Open3D gives up on a scan without 3D structure (a plane, a line: "no normal")
        import re

        from pcrecon.errors import ReconstructionError

        text = [ln.strip() for ln in re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).splitlines() if ln.strip()]
        why = text[-1].rsplit(": ", 1)[-1][-120:] if text else type(exc).__name__
        raise ReconstructionError(f"the scan cannot be registered to the design (Open3D: {why}); is it a "
                                  "flat or degenerate scan, or one of something else?") from exc
    timings["registration"] = r.time
    report(progress, "extracting", 0.6)
    q = reg.apply(r.transform, xyz)
    st_d = None if st is None else reg.apply(r.transform, st)
    mm = measure_members(d, s, q, tolerance=tolerance, stations=st_d,
                         station_index=sidx if st_d is not None else None, extract_cell=extract_cell, cyl_radius=cyl_radius, max_distance=max_distance,
                         registration_error=r.rms, seed=seed, progress=progress,
                         estimate_stations=stations is not False)
    timings.update(mm.timings)
    report(progress, "done", 1.0)
    return DeviationResult(r, d, mm.sample, mm.xyz, mm.element, mm.distance, mm.lod, mm.members,
                           tolerance, timings, n_scan, mm.stations, mm.station_index, mm.stations_estimated)


@dataclass(frozen=True, eq=False)
class MemberMeasurement:
    """What :func:`measure_members` found (design frame, metres).

    Attributes
    ----------
    sample : DesignSample the points were compared with (contact faces removed)
    xyz : (n, 3) the scan points kept (on or near the design)
    element : (n,) final element of each point (-1: none)
    distance, lod : (n,) M3C2 distance to the point's member and its level of detection (NaN: none)
    members : list of MemberDeviation, one per design element
    station_index : (n,) station of each kept point (-1: unknown), or None without stations
    timings : dict stage -> seconds
    stations : (k, 3) the scanner positions used (design frame), or None
    stations_estimated : whether they were estimated from the scan
    """

    sample: object
    xyz: np.ndarray
    element: np.ndarray
    distance: np.ndarray
    lod: np.ndarray
    members: list
    station_index: np.ndarray | None
    timings: dict
    stations: np.ndarray | None = None
    stations_estimated: bool = False


def _estimated_stations(design, s, tree, q: np.ndarray, ii: np.ndarray, max_distance: float, seed: int):
    """Stations estimated from a bare cloud on the members it shows, each point's own, and the
    nearest design surfaces found again with them: (stations, origin (n, 3), ii), or None when
    no station was found."""
    from pcrecon.deviation import extract
    from pcrecon.deviation.visibility import MEMBER_STATION_MIN_GAIN, member_stations, station_heights

    el0 = np.where(ii < len(s.xyz), s.element[np.minimum(ii, len(s.xyz) - 1)], -1)
    lo_d, hi_d = design.bounds()
    st = member_stations(q, el0, [e.triangles() for e in design.elements], 30, seed=seed,
                         heights=station_heights(lo_d[2], hi_d[2]), min_gain=MEMBER_STATION_MIN_GAIN)
    if not len(st):
        return None
    from pcrecon.deviation.visibility import seeing_station

    # each point's own estimated station: the nearest one that sees it past the built
    # members other than its own (with candidates at several heights every face of a
    # plate faces some station; only one that sees the point tells which face it is
    # on), unknown when stations on both sides of its plate see it
    cnt = np.bincount(el0[el0 >= 0], minlength=len(design.elements))
    built = [e for e in np.flatnonzero(cnt >= 30) if len(design.elements[e].triangles())]
    tris = [design.elements[e].triangles() for e in built]
    k_seen = seeing_station(q, np.concatenate(tris), st, point_element=el0,
                            triangle_element=np.repeat(built, [len(t) for t in tris]),
                            normals=s.normals[np.minimum(ii, len(s.xyz) - 1)].astype(np.float64))
    origin = np.full((len(q), 3), np.nan)
    origin[k_seen >= 0] = st[k_seen[k_seen >= 0]]
    ii, _ = extract.nearest_surface(tree, s.normals.astype(np.float64), q, max_distance,
                                    origin=origin, stations=st)
    return st, origin, ii


def measure_members(design, sample, xyz: np.ndarray, *, tolerance: float = 0.01,
                    stations: np.ndarray | None = None, station_index: np.ndarray | None = None,
                    extract_cell: float = 0.2, cyl_radius: float = 0.03, max_distance: float = 0.1,
                    registration_error: float = 0.0, seed: int = 0,
                    progress: Progress | None = None, estimate_stations: bool = True) -> MemberMeasurement:
    """Extract -> M3C2 -> per-member analysis of a scan already in the design frame.

    The part of :func:`analyse` after registration (tests feed it simulated points whose pose
    is known).

    Parameters
    ----------
    design : Design; sample : its DesignSample
    xyz : (n, 3) scan points in the design frame, metres
    stations : optional (k, 3) scanner positions in the design frame
    station_index : optional (n,) station of each point (-1 = unknown; see :func:`analyse`)
    registration_error : metres, added to the M3C2 level of detection
    estimate_stations : without ``stations``, estimate them from the scan
        (:func:`pcrecon.deviation.visibility.estimate_stations`): which side of a plate a point
        was seen from then follows from where a scanner could have stood
    """
    import time

    from scipy.spatial import cKDTree

    from pcrecon.deviation import extract, m3c2, members as mem
    from pcrecon.errors import ReconstructionError

    timings = {}
    t = time.perf_counter()
    s = sample
    q = np.asarray(xyz, dtype=np.float64)
    sidx = np.full(len(q), -1, np.int64) if station_index is None else np.asarray(station_index, np.int64)
    if stations is not None:
        stations = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
        if sidx.max(initial=-1) >= len(stations):
            raise InvalidParameter(f"station_index refers to station {sidx.max()} but only {len(stations)} are known")
    keep = extract.occupied_mask(q, s.xyz, extract_cell, dilate=1)
    q, sidx = q[keep], sidx[keep]
    origin = None
    if stations is not None and (sidx >= 0).any():
        origin = np.full((len(q), 3), np.nan)
        origin[sidx >= 0] = stations[sidx[sidx >= 0]]
    if len(q) < 100:
        raise ReconstructionError("after registration fewer than 100 scan points lie on the design; "
                                  "the scan does not show this structure")
    # faces where two members touch (a beam end against a column) cannot be scanned and
    # would steal the other member's points: drop design samples lying on another member
    s = _without_contacts(s)
    tree = cKDTree(s.xyz)
    ii, _ = extract.nearest_surface(tree, s.normals.astype(np.float64), q, max_distance, origin=origin,
                                    stations=stations)
    estimated = False
    if stations is None and estimate_stations:
        # a bare cloud: where scanners could have stood tells which face of a plate its points
        # are on (guessed from the neighbouring members otherwise, which can pick the far face
        # of a flat bar seen from below); estimated on the members the scan shows
        t_st = time.perf_counter()
        found = _estimated_stations(design, s, tree, q, ii, max_distance, seed)
        if found is not None:
            (stations, origin, ii), estimated = found, True
        timings["stations"] = time.perf_counter() - t_st
    near = ii < len(s.xyz)
    q, ii, sidx = q[near], ii[near], sidx[near]
    origin = None if origin is None else origin[near]
    el = s.element[ii].astype(np.int64)
    timings["extract"] = time.perf_counter() - t - timings.get("stations", 0.0)
    t = time.perf_counter()
    report(progress, "members", 0.7)
    m3c2_out = {}

    def measure(surface):
        # M3C2 against the design face of each point's final member (the member stage first
        # settles which member a point belongs to), per planar face of the design
        t0 = time.perf_counter()
        on = surface < len(s.xyz)
        si = np.minimum(surface, len(s.xyz) - 1)
        nrm = s.normals[si].astype(np.float64)
        fc = np.where(on, s.face[si], -1)
        res = m3c2.m3c2(s.xyz, q, q, cyl_radius=cyl_radius, max_distance=max_distance, normals=nrm,
                        labels1=s.face, labels2=fc, core_labels=fc, registration_error=registration_error)
        dist, lod = res.distance.copy(), res.lod.copy()
        dist[~on], lod[~on] = np.nan, np.nan
        m3c2_out.update(distance=dist, lod=lod, time=time.perf_counter() - t0)
        return dist

    members, el = mem.member_deviations(q, el, measure, s, design, tolerance=tolerance, seed=seed,
                                        surface_index=ii, origin=origin, stations=stations, outline=sample,
                                        stations_complete=not estimated,
                                        # rays from estimated stations are no evidence of a move
                                        # (16-22 false flags per scan when followed)
                                        min_see_through=0 if estimated else 3)
    timings["m3c2"] = m3c2_out["time"]
    timings["members"] = time.perf_counter() - t - m3c2_out["time"]
    return MemberMeasurement(s, q, el, m3c2_out["distance"], m3c2_out["lod"], members,
                             sidx if stations is not None and not estimated else None, timings,
                             stations, estimated)


#: every file :func:`deviation` may write (a run replaces this set as a whole)
OUTPUTS = ("registration.json", "members.json", "members.csv", "deviation.laz", "deviation.ply", "heatmap.png",
           "histogram.png", "report.html", "deviation.ifc", "deviation.bcf")


@owns_outputs("outdir", ("scan", "design", "stations"), OUTPUTS)
def deviation(design: str | os.PathLike, scan, outdir: str | os.PathLike, *, tolerance: float = 0.01,
              classes=None, progress: Progress | None = None, **kwargs):
    """:func:`analyse` then write every output into ``outdir`` (atomically).

    Returns
    -------
    (DeviationResult, dict of written files)
    """
    from pcrecon.deviation.report import write_all

    res = analyse(design, scan, tolerance=tolerance, classes=classes, progress=progress, **kwargs)
    files = write_all(res, outdir, design_path=str(design) if not hasattr(design, "elements") else None,
                      scan_path=str(scan) if isinstance(scan, (str, os.PathLike)) else None)
    return res, files
