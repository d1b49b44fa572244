"""Facade recognition workflow (seed 004): cloud + footprints -> labelled cloud, facades, LOD1.

Order of stages: footprints (read, repair, move to the cloud's local frame, keep those
near the cloud) -> Regions of Influence -> point assignment -> per-RoI chunks on the
chosen executor -> global ids -> border polygons, resampling, LOD1 solids.
:func:`recognize_facades` works on arrays; :func:`run_facades` reads the files and
writes every output (atomically, into one directory).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.io.atomic import owns_outputs
from pcrecon.facades.footprints import FootprintSet, read_footprints
from pcrecon.facades.parametric import (Lod1Solid, Surface, border_polygon, fill_gaps,
                                        lod1_solids, thin)
from pcrecon.facades.partition import Regions, assign_points, compute_regions
from pcrecon.facades.recognize import CYLINDER, PLANE, FacadeParams
from pcrecon.progress import Progress, report


@dataclass(frozen=True)
class Facade:
    """One recognized facade (cloud-local frame unless said otherwise).

    ``params`` holds the paper's parameters in the chunk frame (``chunk_origin``
    subtracted: theta, phi, rho for planes; r1, r2, centre, axis for cylinders).
    """

    id: int
    primitive_id: int
    roi: int
    buildings: tuple
    kind: str
    params: dict
    surface: Surface
    chunk_origin: np.ndarray
    n_points: int
    rms: float
    zmin: float
    zmax: float
    width: float
    border: np.ndarray  # (k, 3) cloud-local


@dataclass(frozen=True)
class FacadeResult:
    """Everything the facade workflow computed.

    Per-point arrays are (n,) over the input cloud: ``roi`` int32 (-1 outside the
    domain), ``facade`` bool, ``primitive`` int32 global primitive id (-1 none),
    ``ptype`` uint8 (0 none, 1 plane, 2 cylinder), ``facade_id`` int32 (-1 none),
    ``opening`` bool (in a window or door of a facade plane; never facade).
    """

    cloud: PointCloud
    footprints: FootprintSet | None
    regions: Regions
    roi: np.ndarray
    facade: np.ndarray
    primitive: np.ndarray
    ptype: np.ndarray
    facade_id: np.ndarray
    facades: tuple
    n_primitives: int
    lod1: tuple
    resampled: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    resampled_facade: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    resampled_synthetic: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    problems: tuple = ()
    timings: dict = field(default_factory=dict)
    executor: str = "serial"
    opening: np.ndarray | None = None


def _local_footprints(fs: FootprintSet, cloud: PointCloud, margin: float) -> FootprintSet:
    """Footprints moved to the cloud's local frame, keeping those within ``margin`` of it."""
    from shapely.geometry import box

    from pcrecon.facades.footprints import make_footprints

    loc = fs.translated(-cloud.offset[0], -cloud.offset[1])
    lo, hi = cloud.xyz.min(axis=0), cloud.xyz.max(axis=0)
    area = box(lo[0] - margin, lo[1] - margin, hi[0] + margin, hi[1] + margin)
    keep = [f for f in loc.footprints if f.polygon.intersects(area)]
    if not keep:
        b = fs.bounds()
        g = cloud.offset[:2]
        raise InvalidParameter(
            f"none of the {len(fs)} footprints lies within {margin:g} m of the cloud: footprints "
            f"span x {b[0, 0]:.1f}..{b[1, 0]:.1f}, y {b[0, 1]:.1f}..{b[1, 1]:.1f}, the cloud "
            f"x {lo[0] + g[0]:.1f}..{hi[0] + g[0]:.1f}, y {lo[1] + g[1]:.1f}..{hi[1] + g[1]:.1f}; "
            "are both in the same coordinate reference system?")
    # Re-index: building ids are positions in the kept list; names keep the file's ids.
    out = make_footprints([f.polygon for f in keep], [f.name for f in keep], source=fs.source)
    return FootprintSet(out.footprints, fs.problems, fs.source)


def recognize_facades(cloud: PointCloud, footprints: FootprintSet | None = None,
                      boundary=None, params: FacadeParams | None = None,
                      executor: str = "local", scheduler: str | None = None, workers: int = 2,
                      processes: bool = True, resample: str = "auto", resample_step: float = 0.25,
                      margin: float = 10.0, progress: Progress | None = None) -> FacadeResult:
    """Recognize the facades of a cloud.

    Parameters
    ----------
    cloud : PointCloud
    footprints : FootprintSet, optional
        In the cloud's *global* XY (as read from the file). None: the whole cloud is one
        region (a terrestrial scan of one building).
    boundary : shapely.Polygon, optional
        Area boundary in global XY; default the box of footprints and points.
    params : FacadeParams
    executor, scheduler, workers, processes
        See :func:`pcrecon.facades.distributed.run_chunks`.
    resample : ``"auto"``, ``"fill"``, ``"thin"`` or ``"none"``
        Parametric resampling of every facade (auto: fill facades sparser than one point
        per ``resample_step`` square, thin those four times denser).
    resample_step : float
        Grid step (m) of the resampling.
    margin : float
        Footprints farther than this (m) from the cloud's extent are ignored.
    """
    from pcrecon.facades.distributed import run_chunks

    prm = params or FacadeParams()
    prm.validate()
    if resample not in ("auto", "fill", "thin", "none"):
        raise InvalidParameter(f"resample must be auto, fill, thin or none, got {resample!r}")
    _check_resample_step(resample_step, cloud, resample)
    n = len(cloud)
    if n < prm.min_points:
        raise InvalidPointCloud(f"the cloud has {n} points; facade recognition needs at least "
                                f"{prm.min_points}")
    t0 = time.perf_counter()
    timings = {}
    problems = []
    xyz = cloud.xyz
    fs = None
    if footprints is not None and len(footprints):
        fs = _local_footprints(footprints, cloud, margin)
        problems.extend(fs.problems)
    dom = None
    if boundary is not None:
        import shapely

        dom = shapely.transform(boundary, lambda c: c - cloud.offset[:2])
    report(progress, "partitioning into regions of influence", 0.02)
    regions = compute_regions(fs, domain=dom, xy=xyz[:, :2])
    problems.extend(regions.problems)
    roi = assign_points(xyz[:, :2], regions) if len(regions) > 1 or dom is not None else \
        np.zeros(n, np.int32)
    timings["partition_s"] = time.perf_counter() - t0
    tasks = []
    for r in range(len(regions)):
        idx = np.flatnonzero(roi == r)
        if len(idx) == 0:
            continue
        fps = [fs.footprints[b].polygon for b in regions.buildings[r]] if fs is not None else None
        tasks.append((xyz[idx], r, idx, fps, prm))
    t1 = time.perf_counter()
    results = run_chunks(tasks, executor=executor, scheduler=scheduler, workers=workers,
                         processes=processes, progress=progress, span=(0.1, 0.85))
    timings["recognition_s"] = time.perf_counter() - t1
    m = _merge_chunks(results, xyz, regions)
    report(progress, "parametric resampling and LOD1", 0.88)
    rs_pts, rs_fid, rs_syn = _resample(m, xyz, roi, resample, resample_step)
    # ---- LOD1
    lod1 = _lod1(xyz, roi, regions, fs, m.facades, m.surfaces, m.points)
    timings["total_s"] = time.perf_counter() - t0
    report(progress, "facades done", 0.95)
    return FacadeResult(cloud, fs, regions, roi, m.facade, m.primitive, m.ptype, m.facade_id, m.facades,
                        m.n_primitives, tuple(lod1), rs_pts, rs_fid, rs_syn, tuple(problems),
                        timings, "scheduler" if scheduler else executor, m.opening)


@dataclass(frozen=True, eq=False)
class _Merged:
    """The chunk results as global per-point arrays (n,) with global primitive ids, and the
    facades (with their surfaces and points, by facade id)."""

    facade: np.ndarray
    primitive: np.ndarray
    ptype: np.ndarray
    facade_id: np.ndarray
    opening: np.ndarray
    facades: tuple
    n_primitives: int
    surfaces: dict
    points: dict


def _merge_chunks(results: list, xyz: np.ndarray, regions) -> _Merged:
    """Merge the chunk results into global arrays with global ids."""
    n = len(xyz)
    facade = np.zeros(n, bool)
    prim = np.full(n, -1, np.int32)
    ptype = np.zeros(n, np.uint8)
    fid = np.full(n, -1, np.int32)
    opening = np.zeros(n, bool)
    facades = []
    next_prim = 0
    surfaces, fpoints = {}, {}
    for res in results:
        facade[res.index] = res.facade
        if res.opening is not None:
            opening[res.index] = res.opening
        ok = res.primitive >= 0
        prim[res.index[ok]] = res.primitive[ok] + next_prim
        ptype[res.index] = res.ptype
        for p in res.primitives:
            if not p.is_facade:
                continue
            gp = p.id + next_prim
            # a facade's points: its primitive's, less those in its windows and doors
            members = res.index[(res.primitive == p.id) & res.facade]
            if len(members) == 0:
                continue
            o = res.origin
            if p.kind == "plane":
                nrm = np.asarray(p.params["normal"])
                s = Surface("plane", normal=nrm, rho=float(p.params["rho"] + nrm @ o))
            else:
                s = Surface("cylinder", centre=np.asarray(p.params["centre"]) + o,
                            axis=np.asarray(p.params["axis"]), radius=float(p.params["radius"]))
            pts = xyz[members]
            border = border_polygon(s, pts)
            f = Facade(len(facades), gp, res.roi, tuple(regions.buildings[res.roi]), p.kind,
                       dict(p.params), s, o, p.n_points, p.rms, p.zmin + o[2], p.zmax + o[2],
                       p.width, border)
            fid[members] = f.id
            surfaces[f.id] = s
            fpoints[f.id] = pts
            facades.append(f)
        next_prim += len(res.primitives)
    return _Merged(facade, prim, ptype, fid, opening, tuple(facades), next_prim, surfaces, fpoints)


def _resample(m: _Merged, xyz: np.ndarray, roi: np.ndarray, resample: str, resample_step: float) -> tuple:
    """Parametric resampling of every facade: ``(points (k, 3) float64, facade id (k,) int32,
    synthetic (k,) uint8)`` (auto: fill facades sparser than one point per ``resample_step``
    square, thin those four times denser)."""
    rs_pts, rs_fid, rs_syn = [], [], []
    if resample != "none":
        for f in m.facades:
            pts = m.points[f.id]
            area = max(f.width * (f.zmax - f.zmin), 1e-6)
            density = len(pts) / area
            mode = resample
            if mode == "auto":
                mode = "fill" if density < 1.0 / resample_step**2 else (
                    "thin" if density > 4.0 / resample_step**2 else "none")
            if mode == "fill":
                gz = _ground_z(xyz, roi == f.roi, pts)
                new = fill_gaps(f.surface, pts, resample_step, ground_z=gz)
                rs_pts += [pts, new]
                rs_fid += [np.full(len(pts), f.id), np.full(len(new), f.id)]
                rs_syn += [np.zeros(len(pts), np.uint8), np.ones(len(new), np.uint8)]
            elif mode == "thin":
                new = thin(f.surface, pts, resample_step)
                rs_pts.append(new)
                rs_fid.append(np.full(len(new), f.id))
                rs_syn.append(np.ones(len(new), np.uint8))
    cat = (lambda a, d, e: np.concatenate(a).astype(d) if a else np.zeros(e, d))
    return cat(rs_pts, np.float64, (0, 3)), cat(rs_fid, np.int32, 0), cat(rs_syn, np.uint8, 0)


def _ground_z(xyz: np.ndarray, in_roi: np.ndarray, pts: np.ndarray) -> float:
    """Ground height near a facade: 5th percentile of the RoI's points within 5 m of it."""
    from scipy.spatial import cKDTree

    cand = np.flatnonzero(in_roi)
    lo, hi = pts[:, :2].min(axis=0) - 5, pts[:, :2].max(axis=0) + 5
    c = cand[np.all((xyz[cand, :2] >= lo) & (xyz[cand, :2] <= hi), axis=1)]
    if len(c) == 0:
        return float(pts[:, 2].min())
    d, _ = cKDTree(pts[:: max(1, len(pts) // 2000), :2]).query(xyz[c, :2], k=1)
    c = c[d <= 5.0]
    z = xyz[c, 2] if len(c) else pts[:, 2]
    return float(min(np.percentile(z, 5), pts[:, 2].min()))


def _lod1(xyz, roi, regions, fs, facades, surfaces, fpoints) -> list[Lod1Solid]:
    import shapely
    from shapely.geometry import MultiPoint

    if fs is not None:
        polys = [f.polygon for f in fs.footprints]
        names = [f.name for f in fs.footprints]
    else:
        if not facades:
            return []
        allp = np.vstack([fpoints[f.id][:, :2] for f in facades])
        hull = MultiPoint(allp[:: max(1, len(allp) // 5000)]).convex_hull
        if hull.geom_type != "Polygon" or _short_side(hull) < 3.0:
            return []  # a single facade seen from the street has no footprint
        polys, names = [hull], ["building"]
    gz, tz = {}, {}
    for bi, poly in enumerate(polys):
        r = next((k for k, b in enumerate(regions.buildings) if bi in b), 0) if fs else 0
        in_r = np.flatnonzero(roi == r)
        if len(in_r) == 0:
            continue
        pr = xyz[in_r]
        inner = poly.buffer(-0.5)
        near = poly.buffer(5.0)
        inside = shapely.contains_xy(inner, pr[:, 0], pr[:, 1]) if not inner.is_empty else \
            np.zeros(len(pr), bool)
        around = shapely.contains_xy(near, pr[:, 0], pr[:, 1]) & \
            ~shapely.contains_xy(poly, pr[:, 0], pr[:, 1])
        fz = [f.zmax for f in facades if f.roi == r and f.surface is not None
              and _near(poly, fpoints[f.id])]
        if around.sum() >= 10:
            gz[bi] = float(np.percentile(pr[around, 2], 5))
        else:
            gz[bi] = float(np.percentile(pr[:, 2], 2))
        if inside.sum() >= 10:
            tz[bi] = float(np.percentile(pr[inside, 2], 95))
        elif fz:
            tz[bi] = float(max(fz))
    return lod1_solids(polys, names, surfaces, fpoints, gz, tz)


def _short_side(poly) -> float:
    """Shorter side (m) of the minimum rotated rectangle of a polygon."""
    r = np.asarray(poly.minimum_rotated_rectangle.exterior.coords)
    e = np.linalg.norm(np.diff(r[:3], axis=0), axis=1)
    return float(e.min())


def _near(poly, pts, d: float = 3.0) -> bool:
    import shapely

    s = pts[:: max(1, len(pts) // 100)]
    return bool(np.median(shapely.distance(shapely.points(s[:, :2]), poly.exterior)) <= d)


#: every file :func:`run_facades` may write (a run replaces this set as a whole)
OUTPUTS = ("labelled.laz", "facades.json", "lod1.city.json", "lod1.obj", "rois.png", "facades_resampled.laz")


def _check_resample_step(step: float, cloud, resample: str) -> None:
    """Refuse a resampling step below the named limit, or one that would make too many points.

    The estimate is the cloud's bounding box sides (perimeter x height) over step**2:
    a lower bound of the facade area a fill may cover.
    """
    from pcrecon.limits import LIMITS, check_generated, limit

    if not (step > 0 and np.isfinite(step)):
        raise InvalidParameter(f"resample step must be > 0 m, got {step}")
    if resample == "none":
        return
    lo = limit("min_resample_step_m")
    if step < lo:
        raise InvalidParameter(f"--resample-step {step:g} m is below the limit of {lo:g} m "
                               f"({LIMITS['min_resample_step_m'][1]})")
    xyz = np.asarray(getattr(cloud, "xyz", cloud)) if len(cloud) else np.zeros((1, 3))
    size = xyz.max(axis=0) - xyz.min(axis=0)
    area = 2.0 * (size[0] + size[1]) * size[2]
    check_generated(area / step**2, f"--resample-step {step:g} m", f"on about {area:,.0f} m2 of facades")


@owns_outputs("outdir", ("cloud_path", "footprints_path", "boundary_path"), OUTPUTS)
def run_facades(cloud_path: str | Path, outdir: str | Path, footprints_path: str | Path | None = None,
                boundary_path: str | Path | None = None, params: FacadeParams | None = None,
                executor: str = "local", scheduler: str | None = None, workers: int = 2,
                processes: bool = True, resample: str = "auto", resample_step: float = 0.25,
                crs: str | None = None, progress: Progress | None = None) -> FacadeResult:
    """Read a cloud (and footprints), recognize facades, write every output into ``outdir``.

    ``crs`` (e.g. ``"EPSG:28992"``) labels the outputs when the cloud file has none.

    Outputs: ``labelled.laz``, ``facades.json``, ``lod1.city.json``, ``lod1.obj``,
    ``rois.png`` and, when resampling, ``facades_resampled.laz``.
    """
    from pcrecon import io
    from pcrecon.io.atomic import atomic_dir
    from pcrecon.export.facades import (write_cityjson, write_facades_json, write_labelled,
                                        write_lod1_obj, write_resampled, write_rois_png)

    report(progress, "reading", 0.0)
    fs = read_footprints(footprints_path) if footprints_path else None
    boundary = None
    if boundary_path:
        b = read_footprints(boundary_path, min_area=1.0)
        boundary = max(b.polygons(), key=lambda p: p.area)
    cloud = io.read(cloud_path)
    if crs:
        cloud = PointCloud(cloud.xyz, cloud.offset, cloud.attributes, crs, cloud.source)
    res = recognize_facades(cloud, fs, boundary, params, executor, scheduler, workers, processes,
                            resample, resample_step, progress=progress)
    report(progress, "writing", 0.96)
    with atomic_dir(outdir) as tmp:
        tmp = Path(tmp)
        write_labelled(tmp / "labelled.laz", res)
        write_facades_json(tmp / "facades.json", res, source=str(cloud_path))
        write_cityjson(tmp / "lod1.city.json", res)
        write_lod1_obj(tmp / "lod1.obj", res)
        write_rois_png(tmp / "rois.png", res)
        if len(res.resampled):
            write_resampled(tmp / "facades_resampled.laz", res)
    report(progress, "done", 1.0)
    return res


__all__ = ["Facade", "FacadeResult", "recognize_facades", "run_facades", "PLANE", "CYLINDER"]
