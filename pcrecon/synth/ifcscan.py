"""Simulated terrestrial scan of an IFC model (scan-vs-BIM tests with real designs).

The model is tessellated with ``ifcopenshell.geom`` in world coordinates
(``use-world-coords``); every element with a body becomes one
:class:`~pcrecon.synth.scene.SceneObject` (kind = its IFC class), and the
generic scanner (:func:`pcrecon.synth.scanner.simulate`) casts rays from the
stations.  Ray casting runs in a frame centred on the model (Open3D works in
float32), the points come back in the model's world frame: local coordinates
plus the cloud offset (whole metres, non-zero only for map-scale coordinates).

Per point, ``object_id`` indexes :attr:`IfcScanInfo.elements` (GlobalId, IFC
class, name).  Without stations, one station stands 1.5 m above the floor of
every ``IfcSpace`` (at the centre of its bounding box); a model without spaces
(a steel structure, say) is scanned from four stations around it.

Whole buildings (issue 18): :func:`scan_ifc_building` scans a model as a site survey
would (one station per IfcSpace at the point of its section farthest from its walls,
1.5 m above its floor and clear of every solid; doors and windows left out, so their
openings are holes; a ground plane outside) and :func:`ifc_building_truth` gives the
:class:`pcrecon.synth.building.BuildingTruth` of the model in the cloud's frame: the
architects' IfcSpaces are the rooms, nobody here drew them.

What the two reference models hold (checked, not fixed):

* ``AC20-FZK-Haus.ifc`` (IFC4): 2 storeys (Erdgeschoss 0.0, Dachgeschoss 2.7), 7 spaces.
  Section areas of the space solids equal ``BaseQuantities.GrossFloorArea`` (to 1 mm^2);
  ``NetFloorArea`` is 3 % smaller for most rooms and 30 % for the Galerie (headroom under
  the pitched roof not counted).  Küche and Wohnen share an edge with *no wall* between
  them (an open plan split by a virtual boundary; a scan sees one room there).  The
  ground-floor spaces stop at 2.5 m, the slab above is 2.5-2.7.  The Galerie (2.70-6.09)
  is under the pitched roof (two IfcSlab ROOF, left out of the slab truth as sloped).
  The terrace door is 2.01 x 2.375 m.  A spiral stair (IfcStair "Wendeltreppe") stands in
  the ground floor without a stair space of its own; the slab above has an IfcOpeningElement
  ("Slab Opening") for it, not inside the outline of the slab's section (115.6 m^2, the
  ground slab's 120 m^2; the section has no hole).
* ``Ifc2x3_Duplex_Architecture.ifc`` (IFC2X3, Revit): 4 storeys (T/FDN -1.25 without
  spaces, Level 1 0.0, Level 2 3.1, Roof 6.0 with one attic space R301 6.0-9.0), 21
  spaces, two mirrored units A and B.  Space floors are 1-2 cm above their storey (on the
  finish floor).  Section areas are 7-23 % below Revit's ``PSet_Revit_Dimensions.Area``
  (A102 27.66 vs 30.14 m^2, the stair A105 3.80 vs 4.92: the more the smaller the room, as
  if Revit measured to another boundary in the walls); there is no BaseQuantities.  The stair spaces A105 and
  B105 ("Room") span both storeys (0.02-5.70) and overlap the Level 2 bedrooms A203/B203
  by 0.15 m^2 in plan; the hallways A201/B201 reach 6.0 (a skylight well; 4 thin walls
  of 0.054 m line it) while the other Level 2 spaces stop at 5.70, and their solids have
  inconsistently oriented triangles (trimesh gives them negative volumes).  Some walls
  belong to Level 1 but stand on its ceiling void (2.61-6.0): the truth puts a wall in
  the storey of its mid-height.  Floors are several IfcSlabs (slab on grade, joists,
  finish layers 13-19 mm); the truth merges those of a storey that touch.  Windows are
  stacked (three IfcWindows above each other in one wall).  Foundation walls (T/FDN)
  have no room on either side (``TruthWall.scannable`` False; the scorer leaves them out).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import IfcError, InputFileNotFound, InvalidParameter

#: classes never scanned: no physical surface, or a void
SKIP_CLASSES = ("IfcOpeningElement", "IfcSpace", "IfcAnnotation", "IfcVirtualElement", "IfcGrid",
                "IfcSpatialZone", "IfcOpeningStandardCase")

_CLASS_RGB = {
    "IfcWall": (0.85, 0.84, 0.80), "IfcSlab": (0.60, 0.58, 0.55), "IfcRoof": (0.65, 0.30, 0.25),
    "IfcWindow": (0.55, 0.70, 0.85), "IfcDoor": (0.60, 0.42, 0.28), "IfcBeam": (0.55, 0.45, 0.35),
    "IfcColumn": (0.70, 0.70, 0.70), "IfcMember": (0.55, 0.45, 0.35), "IfcStair": (0.50, 0.50, 0.50),
    "IfcRailing": (0.30, 0.30, 0.30), "IfcSite": (0.40, 0.45, 0.33),
}


@dataclass(frozen=True, eq=False)
class IfcScanInfo:
    """What a simulated IFC scan saw.

    Parameters
    ----------
    elements : tuple of dict
        ``{"index", "guid", "ifc_class", "name"}`` per scanned element; the cloud's
        ``object_id`` indexes it.
    stations : (k, 3) float64, metres
        Station positions in the local frame of the cloud (global = local + offset).
    offset : (3,) float64
    source : str
    schema : str
    scan : dict
        Scanner settings and seed.
    """

    elements: tuple
    stations: np.ndarray
    offset: np.ndarray
    source: str
    schema: str
    scan: dict = field(default_factory=dict)

    def classes(self) -> np.ndarray:
        """(n_elements,) IFC class per element; ``info.classes()[cloud.attributes["object_id"]]``."""
        return np.array([e["ifc_class"] for e in self.elements], dtype=object)

    def guids(self) -> np.ndarray:
        """(n_elements,) GlobalId per element."""
        return np.array([e["guid"] for e in self.elements], dtype=object)

    def global_stations(self) -> np.ndarray:
        """(k, 3) station positions in global coordinates (the frame of ``cloud.global_xyz()``).

        Row ``i`` is where the points with ``scan_index == i`` were scanned from: what
        :func:`pcrecon.workflows.deviation.analyse` takes as ``stations`` (the per-point index is
        the cloud's ``scan_index`` attribute).
        """
        return np.asarray(self.stations, dtype=np.float64) + np.asarray(self.offset, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class _Tessellation:
    guids: tuple
    classes: tuple
    names: tuple
    meshes: tuple  # (vertices (v,3) float64 world, triangles (t,3))
    spaces: tuple  # (name, vertices) of IfcSpace
    schema: str


_CACHE: dict = {}


def tessellate_ifc(path: str | os.PathLike, classes: Sequence[str] | None = None) -> _Tessellation:
    """Triangles of every physical element (and the spaces' vertices), world coordinates.

    Cached per (path, size, mtime, classes) within the process: tessellating a house
    takes seconds.
    """
    import ifcopenshell
    import ifcopenshell.geom

    p = Path(path)
    if not p.is_file():
        raise InputFileNotFound(f"{p}: IFC file not found")
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns, tuple(classes) if classes else None)
    if key in _CACHE:
        return _CACHE[key]
    try:
        f = ifcopenshell.open(str(p))
    except Exception as exc:
        msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise IfcError(f"{p}: cannot read IFC ({msg}); expected an IFC2X3/IFC4/IFC4X3 STEP file") from None
    if classes:
        wanted = []
        for c in classes:
            try:
                wanted += f.by_type(c)
            except RuntimeError:
                raise IfcError(f"{p}: '{c}' is not an entity of schema {f.schema}") from None
    else:
        wanted = list(f.by_type("IfcProduct"))
    # (a class and its subclass both asked for, e.g. IfcWall and IfcWallStandardCase,
    # list an element twice: each element is scanned once)
    wanted = list({e.id(): e for e in wanted}.values())
    products = [e for e in wanted if getattr(e, "Representation", None) is not None
                and not any(e.is_a(s) for s in SKIP_CLASSES)]
    spaces = [e for e in f.by_type("IfcSpace") if e.Representation is not None]
    shapes = {}
    for group in (products, spaces):
        if not group:
            continue
        try:
            shapes.update(_shapes(f, group))
        except Exception as exc:
            raise IfcError(f"{p}: ifcopenshell cannot tessellate the model ({exc})") from None
    order = [e for e in products if e.id() in shapes]
    if not order:
        raise IfcError(f"{p}: no element with 3D geometry to scan")
    tess = _Tessellation(
        guids=tuple(e.GlobalId for e in order),
        classes=tuple(e.is_a() for e in order),
        names=tuple(str(e.Name or "") for e in order),
        meshes=tuple(shapes[e.id()] for e in order),
        spaces=tuple((str(e.Name or e.GlobalId), shapes[e.id()][0]) for e in spaces if e.id() in shapes),
        schema=f.schema,
    )
    _CACHE[key] = tess
    return tess


def _rgb(cls: str) -> tuple:
    for k, v in _CLASS_RGB.items():
        if cls.startswith(k):
            return v
    return (0.6, 0.6, 0.6)


def ifc_scene(path: str | os.PathLike, stations: np.ndarray | None = None,
              classes: Sequence[str] | None = None, station_height: float = 1.5, ground: bool = False):
    """Scene of an IFC model: one object per element, kind = IFC class.

    ``ground=True`` appends a 200 m ground plane (kind "ground") 2 cm below the model's
    lowest point, as the last object.

    Returns ``(scene, tessellation)``; the scene frame is the IFC world frame shifted by
    ``scene.translation`` (the whole-metre centre of the model), ``stations`` are world
    coordinates (default: one per IfcSpace, see the module docstring).
    """
    from pcrecon.synth.scene import Scene, SceneObject

    tess = tessellate_ifc(path, classes)
    allv = np.vstack([v for v, _ in tess.meshes])
    centre = np.floor(0.5 * (allv.min(axis=0) + allv.max(axis=0)))
    objs = [SceneObject(f"{c}:{g}", c, v - centre, t, _rgb(c), 0.6)
            for g, c, (v, t) in zip(tess.guids, tess.classes, tess.meshes)]
    if ground:
        from pcrecon.geometry.meshes import quad_mesh

        z = allv[:, 2].min() - 0.02 - centre[2]
        e = 100.0
        v, t = quad_mesh(np.array([[-e, -e, z], [e, -e, z], [e, e, z], [-e, e, z]]))
        objs.append(SceneObject("ground", "ground", v, t, _rgb("IfcSite"), 0.35))
    if isinstance(stations, str):
        if stations == "spaces":
            stations = default_ifc_stations(tess, station_height)
            if len(stations) == 0:
                raise InvalidParameter(f"{path}: the model has no IfcSpace to stand in; use stations='around' "
                                       "or pass stations=[[x, y, z], ...]")
        elif stations == "around":
            stations = stations_around(allv, station_height)
        else:
            raise InvalidParameter(f"stations must be 'spaces', 'around' or an (k, 3) array, got {stations!r}")
    elif stations is None:
        stations = default_ifc_stations(tess, station_height)
        if len(stations) == 0:
            stations = stations_around(allv, station_height)
    stations = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
    if len(stations) == 0 or not np.isfinite(stations).all():
        raise InvalidParameter(f"{path}: need at least one finite scanner station, got {stations.tolist()}")
    scene = Scene(tuple(objs), stations - centre, 0.0, centre, Path(path).stem, None, 0.5)
    return scene, tess


def stations_around(vertices: np.ndarray, height: float = 1.5) -> np.ndarray:
    """Four stations outside the model's bounding box (one facing each side), ``height`` above its bottom.

    They stand ``max(5 m, 30 % of the plan diagonal)`` away from the box: a survey of
    the outside of a building or of a steel structure.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    c = 0.5 * (lo + hi)
    gap = max(5.0, 0.3 * float(np.linalg.norm(hi[:2] - lo[:2])))
    z = lo[2] + height
    return np.array([[lo[0] - gap, c[1], z], [hi[0] + gap, c[1], z], [c[0], lo[1] - gap, z], [c[0], hi[1] + gap, z]])


def default_ifc_stations(tess: _Tessellation, height: float = 1.5) -> np.ndarray:
    """One station per IfcSpace: centre of its bounding box, ``height`` above its bottom.

    Spaces smaller than 1.5 m in plan or lower than ``height`` + 0.3 m are skipped.
    """
    out = []
    for _name, v in tess.spaces:
        lo, hi = v.min(axis=0), v.max(axis=0)
        if np.any(hi[:2] - lo[:2] < 1.5) or hi[2] - lo[2] < height + 0.3:
            continue
        out.append([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] + height])
    return np.asarray(out, dtype=np.float64).reshape(-1, 3)


def scan_ifc(ifc_path: str | os.PathLike, stations: np.ndarray | None = None, *, step_deg: float = 0.5,
             settings=None, seed: int = 0, classes: Sequence[str] | None = None, ground: bool = False,
             progress=None) -> tuple[PointCloud, IfcScanInfo]:
    """Simulate a terrestrial scan of an IFC model.

    Parameters
    ----------
    ifc_path : path of an IFC file (read in place, never modified)
    stations : (k, 3) float64 (metres, IFC world coordinates), "spaces", "around" or None
        "spaces": one per IfcSpace (1.5 m above its floor, centre of its bounding box);
        "around": four outside the model (:func:`stations_around`); None: "spaces" when the
        model has spaces, else "around".
    step_deg : float, degrees
        Angular step (ignored when ``settings.step_deg`` is set).
    settings : pcrecon.synth.ScannerSettings, optional
    seed : int
    classes : IFC class names to scan (subclasses included); default every physical element.
    ground : bool
        Add a ground plane under the model; its points get the last element index, whose
        table entry has ``ifc_class == "ground"`` and an empty GlobalId.

    Returns
    -------
    cloud : PointCloud
        IFC world coordinates (global = local + offset); attributes as
        :func:`pcrecon.synth.scanner.simulate`, ``object_id`` = element index.
    info : IfcScanInfo
    """
    from pcrecon.synth.scanner import ScannerSettings, simulate

    settings = settings or ScannerSettings()
    if settings.step_deg is None:
        settings = replace(settings, step_deg=step_deg)
    scene, tess = ifc_scene(ifc_path, stations, classes, ground=ground)
    cloud = simulate(scene, settings=settings, seed=seed, progress=progress)
    cloud = PointCloud(cloud.xyz, cloud.offset, cloud.attributes, source=f"synth:ifc:{Path(ifc_path).name}")
    elements = tuple({"index": i, "guid": g, "ifc_class": c, "name": n}
                     for i, (g, c, n) in enumerate(zip(tess.guids, tess.classes, tess.names)))
    if ground:
        elements += ({"index": len(elements), "guid": "", "ifc_class": "ground", "name": "synthetic ground"},)
    info = IfcScanInfo(elements, scene.to_local(scene.stations), scene.offset, str(ifc_path), tess.schema,
                       dict(settings.to_dict(), seed=int(seed), points=len(cloud)))
    return cloud, info


# ================================================================== whole-building truth from IfcSpaces
#: name -> (value, reason) of the IFC building truth
IFC_TRUTH = {
    "section_above_floor": (0.05, "footprint = section of the space solid this far above its lowest point (m)"),
    "simplify": (1e-3, "tessellation vertices closer than this to a straight outline are dropped (m)"),
    "max_slab_rise": (0.6, "a slab whose z range is larger is sloped (a roof) and not a horizontal slab truth (m)"),
    "min_slab_area": (0.5, "separate slab pieces smaller than this (m^2) are left out"),
    "slab_touch": (0.01, "slabs of one storey whose z ranges are this close are one slab with its finishes (m)"),
    "probe": (0.25, "rooms on each side of a wall / opening: probed this far beyond its faces (m)"),
    "station_height": (1.5, "station above the space's floor (m)"),
    "station_headroom": (0.3, "a station stays this far below the space's top (m)"),
}

#: classes left out of the scan of a building survey (doors and windows are holes)
SURVEY_SKIP = ("IfcDoor", "IfcWindow")


_FILES: dict = {}


def _open(path):
    """ifcopenshell file of ``path``, opened once per (path, size, mtime) in the process."""
    import ifcopenshell

    p = Path(path)
    if not p.is_file():
        raise InputFileNotFound(f"{p}: IFC file not found")
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _FILES:
        try:
            _FILES[key] = ifcopenshell.open(str(p))
        except Exception as exc:
            msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise IfcError(f"{p}: cannot read IFC ({msg})") from None
    return _FILES[key]


def _shapes(f, elements, openings: bool = True):
    """{element id: (vertices (v,3) world, triangles (t,3))} of elements with a body.

    ``openings=False`` skips the opening subtractions (much faster; for extents only).
    """
    import ifcopenshell.geom

    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    if not openings:
        settings.set("disable-opening-subtractions", True)
    out = {}
    els = [e for e in elements if getattr(e, "Representation", None) is not None]
    if not els:
        return out
    it = ifcopenshell.geom.iterator(settings, f, 1, include=els)
    ok = it.initialize()
    while ok:
        sh = it.get()
        v = np.asarray(sh.geometry.verts, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(sh.geometry.faces, dtype=np.int64).reshape(-1, 3)
        if len(t):
            out[sh.id] = (v, t)
        ok = it.next()
    return out


def mesh_section(v: np.ndarray, t: np.ndarray, z: float):
    """Horizontal section of a closed triangle mesh at height ``z``: a shapely (Multi)Polygon (even-odd)."""
    from shapely import polygonize
    from shapely.geometry import LineString, Polygon
    from shapely.ops import unary_union

    v = np.asarray(v, dtype=np.float64)
    t = np.asarray(t, dtype=np.int64)
    dz = v[:, 2] - z
    dz = np.where(np.abs(dz) < 1e-9, 1e-9, dz)  # vertices on the plane count as just above
    above = dz > 0
    # edges crossing the plane, each computed once from its lower vertex index (shared by
    # the two triangles of the edge, so the section's segments join exactly)
    cut = {}
    segs = []
    for tri in t:
        s = above[tri]
        if s.all() or not s.any():
            continue
        pts = []
        for i in range(3):
            a, b = int(tri[i]), int(tri[(i + 1) % 3])
            if above[a] != above[b]:
                key = (min(a, b), max(a, b))
                q = cut.get(key)
                if q is None:
                    a, b = key
                    w = dz[a] / (dz[a] - dz[b])
                    q = tuple(v[a, :2] + w * (v[b, :2] - v[a, :2]))
                    cut[key] = q
                pts.append(q)
        if len(pts) == 2 and pts[0] != pts[1]:
            segs.append(LineString(pts))
    if not segs:
        return Polygon()
    merged = unary_union(segs)
    polys = list(polygonize(list(getattr(merged, "geoms", [merged]))).geoms)
    region = Polygon()
    for q in polys:
        region = region.symmetric_difference(q)
    return region


def _largest(g):
    from shapely.geometry import Polygon

    if g.is_empty:
        return Polygon()
    if g.geom_type == "Polygon":
        return g
    polys = [q for q in getattr(g, "geoms", []) if q.geom_type == "Polygon"]
    return max(polys, key=lambda q: q.area, default=Polygon())


def _outline(g) -> np.ndarray:
    from pcrecon.building.model import polygon_area

    import shapely

    g = _largest(g).simplify(IFC_TRUTH["simplify"][0])
    # snapped to a micrometre grid: tessellation noise (1e-11 m) makes GEOS overlay of two rooms
    # sharing a near-collinear edge go wrong (their intersection came out as one whole room)
    g = _largest(shapely.set_precision(g, 1e-6))
    p = np.asarray(g.exterior.coords, dtype=np.float64)[:-1]
    return p if polygon_area(p) > 0 else p[::-1].copy()


@dataclass(frozen=True, eq=False)
class _IfcSpaceGeom:
    guid: str
    name: str
    long_name: str
    storey_guid: str
    vertices: np.ndarray
    triangles: np.ndarray
    floor: float
    top: float
    footprint: object  # shapely polygon (world frame)


def _ifc_spaces(f) -> list:
    import ifcopenshell.util.element as ue

    spaces = list(f.by_type("IfcSpace"))
    shapes = _shapes(f, spaces)
    out = []
    for sp in spaces:
        if sp.id() not in shapes:
            continue
        v, t = shapes[sp.id()]
        z0, z1 = float(v[:, 2].min()), float(v[:, 2].max())
        sec = mesh_section(v, t, z0 + IFC_TRUTH["section_above_floor"][0])
        st = ue.get_aggregate(sp) or ue.get_container(sp)
        while st is not None and not st.is_a("IfcBuildingStorey"):
            st = ue.get_aggregate(st)
        out.append(_IfcSpaceGeom(sp.GlobalId, str(sp.Name or sp.GlobalId), str(sp.LongName or ""),
                                 st.GlobalId if st is not None else "", v, t, z0, z1, _largest(sec)))
    return out


def ifc_space_stations(path: str | os.PathLike, height: float | None = None) -> tuple[np.ndarray, list]:
    """One station per IfcSpace, IFC world coordinates: ``height`` above its floor at the point of
    its section at that height farthest from the walls (pole of inaccessibility), and outside
    every element solid (a stair flight in a stair space moves it to the next-best free point).

    Returns ``(stations (k, 3), space GlobalIds (k,))``.
    """
    from shapely.ops import polylabel

    height = IFC_TRUTH["station_height"][0] if height is None else height
    f = _open(path)
    spaces = _ifc_spaces(f)
    occ = _occupancy(path)
    out, guids = [], []
    for sp in spaces:
        z = sp.floor + height
        if z > sp.top - IFC_TRUTH["station_headroom"][0]:
            z = 0.5 * (sp.floor + sp.top)
        sec = _largest(mesh_section(sp.vertices, sp.triangles, z))
        if sec.is_empty:
            continue
        cands = [polylabel(sec, 0.01)]
        # fall-backs: grid points of the section, most clearance first
        lo, hi = np.asarray(sec.bounds[:2]), np.asarray(sec.bounds[2:])
        from shapely.geometry import Point

        g = [Point(x, y) for x in np.arange(lo[0] + 0.2, hi[0], 0.2) for y in np.arange(lo[1] + 0.2, hi[1], 0.2)]
        g = sorted((p for p in g if sec.contains(p)), key=lambda p: -sec.exterior.distance(p))
        cands += g
        for c in cands:
            p = np.array([c.x, c.y, z])
            if not occ(p):
                out.append(p)
                guids.append(sp.guid)
                break
    return np.asarray(out, dtype=np.float64).reshape(-1, 3), guids


def _occupancy(path):
    """Callable p (3,) -> True when p is inside (or within 0.3 m of) a scanned element's solid."""
    import open3d as o3d

    tess = tessellate_ifc(path, _survey_classes(path))
    rc = o3d.t.geometry.RaycastingScene()
    allv = np.vstack([v for v, _ in tess.meshes])
    c = np.floor(0.5 * (allv.min(axis=0) + allv.max(axis=0)))
    for v, t in tess.meshes:
        rc.add_triangles(o3d.core.Tensor((v - c).astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32)))

    def occ(p):
        q = o3d.core.Tensor(np.asarray([p - c], dtype=np.float32))
        inside = rc.compute_occupancy(q, nsamples=3).numpy()[0] > 0.5
        return bool(inside or rc.compute_distance(q).numpy()[0] < 0.3)

    return occ


def _survey_classes(path) -> tuple:
    """Every class of physical element in the model except doors and windows."""
    f = _open(path)
    cls = {e.is_a() for e in f.by_type("IfcProduct") if getattr(e, "Representation", None) is not None}
    return tuple(sorted(c for c in cls if c not in SURVEY_SKIP and c not in SKIP_CLASSES))


def ifc_building_truth(path: str | os.PathLike, stations: np.ndarray | None = None,
                       offset: np.ndarray | None = None):
    """Whole-building truth of an IFC model from its storeys, IfcSpaces, walls, doors, windows, slabs.

    In the local frame of :func:`scan_ifc_building`'s cloud (global = local + offset).

    * storeys: every IfcBuildingStorey, by elevation (``Elevation``, else its placement);
      ``height`` = to the next storey (top: to its highest space top); ``ceiling`` = its
      highest space top;
    * rooms: one per IfcSpace with a body; footprint = section of the space solid 5 cm
      above its lowest point (largest polygon, CCW); floor / ceiling = z range of the
      solid (a pitched-roof space: its ridge); one ceiling part;
    * walls: one per IfcWall (plan minimum rotated rectangle of its body: axis along the
      long side, thickness the short side, z range), rooms = the spaces 25 cm beyond each
      face at its middle (OUTSIDE if none);
    * openings: per IfcDoor / IfcWindow, from the opening element it fills (plan extent along
      the wall = width, z range = sill and height), centre projected on the wall axis, rooms
      probed on both sides; all open (a survey sees them as holes);
    * slabs: horizontal IfcSlabs (z range <= 0.6 m; sloped roofs are left out), footprint =
      each separate polygon of their mid-height section (>= 0.5 m^2), ``holes`` its holes;
    * no stair truth (IfcStair / IfcStairFlight geometry is not parsed).

    ``stations``: (k, 3) IFC world coordinates, or None for :func:`ifc_space_stations`
    (an empty array: no stations, every room ``has_station`` False).  ``offset``: the
    cloud's offset (None: the one :func:`scan_ifc_building` gives, which needs the
    model's full tessellation; pass zeros for a model in small coordinates to skip it).
    """
    from pcrecon.synth.building import BuildingTruth

    p = Path(path)
    f = _open(p)
    if stations is None:
        stations, st_guids = ifc_space_stations(p)
    else:
        stations = np.asarray(stations, float).reshape(-1, 3)
        st_guids = None
    if offset is None:
        scene, _ = ifc_scene(p, stations if len(stations) else None, _survey_classes(p))
        off, trans = scene.offset, scene.translation
    else:
        off = np.asarray(offset, dtype=np.float64).reshape(3)
        trans = off.copy()
    spaces = _ifc_spaces(f)
    sts, s_index = _storey_elevations(f)
    # rooms (ordered by storey, then name)
    spaces.sort(key=lambda sp: (s_index.get(sp.storey_guid, -1), sp.name))
    st_guids = _station_spaces(spaces, stations) if st_guids is None else st_guids
    st_local = stations - off
    rooms = _truth_rooms(spaces, s_index, st_guids, st_local, off)
    room_of_guid = {sp.guid: rid for rid, sp in enumerate(spaces)}
    storeys = _truth_storeys(sts, rooms, off)
    fps = [(r, _poly_of(r.footprint)) for r in rooms]
    walls, wall_of = _truth_walls(f, off, fps, storeys)
    openings = _truth_openings(f, off, fps, walls, wall_of)
    slabs = _truth_slabs(f, off, s_index)
    return BuildingTruth(tuple(storeys), tuple(rooms), tuple(walls), tuple(openings), tuple(slabs), (),
                         st_local, np.array([room_of_guid.get(g, -1) for g in st_guids], np.int64),
                         off.copy(), 0.0, np.asarray(trans, float).copy(), f"ifc:{p.name}",
                         {"schema": f.schema, "spaces": len(spaces)})


def _storey_elevations(f) -> tuple[list, dict]:
    """``[(elevation, IfcBuildingStorey)]`` by elevation (``Elevation``, else its placement) and
    the index of each storey's GlobalId in that list."""
    sts = []
    for s in f.by_type("IfcBuildingStorey"):
        e = s.Elevation
        if e is None and s.ObjectPlacement is not None:
            import ifcopenshell.util.placement as up

            e = float(up.get_local_placement(s.ObjectPlacement)[2, 3])
        sts.append((float(e or 0.0), s))
    sts.sort(key=lambda x: x[0])
    return sts, {s.GlobalId: i for i, (_, s) in enumerate(sts)}


def _station_spaces(spaces, stations) -> list:
    """The GlobalId of the first space holding each station ("" for none)."""
    from shapely.geometry import Point

    st_guids = []
    for q in stations:
        hit = [sp.guid for sp in spaces if sp.floor <= q[2] <= sp.top and sp.footprint.contains(Point(q[:2]))]
        st_guids.append(hit[0] if hit else "")
    return st_guids


def _truth_rooms(spaces, s_index, st_guids, st_local, off) -> list:
    """One room per space (local frame), with the stations standing in it."""
    from pcrecon.synth.building import TruthRoom

    rooms = []
    for rid, sp in enumerate(spaces):
        fp = _outline(sp.footprint) - off[:2]
        sel = np.array([g == sp.guid for g in st_guids], bool)
        rooms.append(TruthRoom(rid, sp.name, s_index.get(sp.storey_guid, 0),
                               "stair" if "stair" in (sp.long_name + sp.name).lower() else "room", fp,
                               sp.floor - off[2], sp.top - off[2], ((fp, sp.top - off[2]),),
                               st_local[sel] if len(st_local) else np.zeros((0, 3)), bool(sel.any())))
    return rooms


def _truth_storeys(sts, rooms, off) -> list:
    """Storeys: ``height`` to the next one (top: to its highest room ceiling), ``ceiling`` the
    highest ceiling of its rooms."""
    from pcrecon.synth.building import TruthStorey

    storeys = []
    for i, (e, s) in enumerate(sts):
        rs = [r for r in rooms if r.storey == i]
        top = max((r.ceiling for r in rs), default=e - off[2])
        h = (sts[i + 1][0] - e) if i + 1 < len(sts) else top - (e - off[2])
        storeys.append(TruthStorey(i, str(s.Name or f"{i:02d}"), e - off[2], float(h), float(top),
                                   tuple(r.id for r in rs)))
    return storeys


def _room_at(fps, xy, z) -> int:
    """The first room (of ``fps``, ``[(room, footprint polygon)]``) holding the point, else OUTSIDE."""
    from shapely.geometry import Point

    from pcrecon.building.model import OUTSIDE

    for r, g in fps:
        if r.floor - 0.05 <= z <= r.ceiling + 0.05 and g.contains(Point(xy)):
            return r.id
    return OUTSIDE


def _storey_at(storeys, z) -> int:
    """The storey a wall belongs to: the highest whose elevation is below its mid-height
    (a wall's container can be the storey below when it stands on a ceiling void)."""
    k = 0
    for i, s_ in enumerate(storeys):
        if s_.elevation <= z:
            k = i
    return k


def _truth_walls(f, off, fps, storeys) -> tuple[list, dict]:
    """One wall per IfcWall with a body (plan minimum rotated rectangle: axis along the long side,
    thickness the short side), its rooms probed beyond each face; and wall index by entity id."""
    from shapely.geometry import MultiPoint

    from pcrecon.synth.building import TruthWall

    wall_els = [w for w in f.by_type("IfcWall")]
    wshapes = _shapes(f, wall_els, openings=False)
    walls, wall_of = [], {}
    probe = IFC_TRUTH["probe"][0]
    for w in wall_els:
        if w.id() not in wshapes:
            continue
        v, _t = wshapes[w.id()]
        v = v - off
        rect = MultiPoint([tuple(q) for q in v[:, :2]]).minimum_rotated_rectangle
        c = np.asarray(rect.exterior.coords)[:4]
        e0, e1 = c[1] - c[0], c[2] - c[1]
        if np.linalg.norm(e0) >= np.linalg.norm(e1):
            axis = np.array([0.5 * (c[0] + c[3]), 0.5 * (c[1] + c[2])])
            th = float(np.linalg.norm(e1))
        else:
            axis = np.array([0.5 * (c[0] + c[1]), 0.5 * (c[3] + c[2])])
            th = float(np.linalg.norm(e0))
        d = (axis[1] - axis[0]) / np.linalg.norm(axis[1] - axis[0])
        nl = np.array([-d[1], d[0]])
        mid = axis.mean(axis=0)
        zb, zt = float(v[:, 2].min()), float(v[:, 2].max())
        zp = min(zb + 1.0, 0.5 * (zb + zt))
        rl = _room_at(fps, mid + nl * (th / 2 + probe), zp)
        rr = _room_at(fps, mid - nl * (th / 2 + probe), zp)
        wall_of[w.id()] = len(walls)
        walls.append(TruthWall(len(walls), _storey_at(storeys, 0.5 * (zb + zt)), axis, th, zb, zt, (rl, rr)))
    return walls, wall_of


def _truth_openings(f, off, fps, walls, wall_of) -> list:
    """Per IfcDoor / IfcWindow in a truth wall, from the opening element it fills (else its own
    body): extent along the wall clipped to it, rooms probed on both sides; all open."""
    from pcrecon.synth.building import TruthOpening

    probe = IFC_TRUTH["probe"][0]
    openings = []
    fills = [e for e in list(f.by_type("IfcDoor")) + list(f.by_type("IfcWindow"))]
    op_els = {}
    for e in fills:
        for rel in getattr(e, "FillsVoids", ()) or ():
            op_els[e.id()] = rel.RelatingOpeningElement
    oshapes = _shapes(f, list(op_els.values()) + [e for e in fills if e.id() not in op_els])
    for e in fills:
        oe = op_els.get(e.id())
        host = None
        if oe is not None and oe.VoidsElements:
            host = oe.VoidsElements[0].RelatingBuildingElement
        if host is None or host.id() not in wall_of:
            continue
        w = walls[wall_of[host.id()]]
        sh = oshapes.get(oe.id()) if oe is not None else None
        if sh is None:
            sh = oshapes.get(e.id())
        if sh is None:
            continue
        v = sh[0] - off
        d = (w.axis[1] - w.axis[0]) / np.linalg.norm(w.axis[1] - w.axis[0])
        nl = np.array([-d[1], d[0]])
        u = (v[:, :2] - w.axis[0]) @ d
        # the opening element may be deeper than the wall: clip its extent to the wall's
        u0, u1 = float(u.min()), float(u.max())
        zb, zt = float(v[:, 2].min()), float(v[:, 2].max())
        zb, zt = max(zb, w.bottom), min(zt, w.top)
        c = w.axis[0] + d * 0.5 * (u0 + u1)
        zp = zb + min(1.0, 0.5 * (zt - zb))
        ra = _room_at(fps, c + nl * (w.thickness / 2 + probe), zp)
        rb = _room_at(fps, c - nl * (w.thickness / 2 + probe), zp)
        kind = "door" if e.is_a("IfcDoor") else "window"
        openings.append(TruthOpening(len(openings), kind, False, w.id, w.storey, (ra, rb), c, u1 - u0, zt - zb, zb,
                                     w.thickness))
    return openings


def _truth_slabs(f, off, s_index) -> list:
    """Horizontal IfcSlabs of a storey whose z ranges touch (a structural slab and its finish
    layers) become one slab: union footprint, one slab per separate polygon, z range of all."""
    import ifcopenshell.util.element as ue
    from shapely.ops import unary_union

    from pcrecon.synth.building import TruthSlab

    def storey_of(el):
        st = ue.get_container(el)
        return s_index.get(st.GlobalId, 0) if st is not None else 0

    pieces = []
    sl_els = list(f.by_type("IfcSlab"))
    sshapes = _shapes(f, sl_els)
    for s in sl_els:
        if s.id() not in sshapes:
            continue
        v, t = sshapes[s.id()]
        zb, zt = float(v[:, 2].min()), float(v[:, 2].max())
        if zt - zb > IFC_TRUTH["max_slab_rise"][0]:
            continue
        sec = mesh_section(v, t, 0.5 * (zb + zt))
        if sec.is_empty:
            continue
        kind = "roof" if str(getattr(s, "PredefinedType", "")) == "ROOF" else "floor"
        pieces.append((storey_of(s), kind, zb, zt, sec))
    pieces.sort(key=lambda q: (q[0], q[1], q[2]))
    groups = []
    for q in pieces:
        g = groups[-1] if groups else None
        if g is not None and g[0] == q[0] and g[1] == q[1] and q[2] <= g[3] + IFC_TRUTH["slab_touch"][0]:
            groups[-1] = (g[0], g[1], min(g[2], q[2]), max(g[3], q[3]), g[4] + [q[4]])
        else:
            groups.append((q[0], q[1], q[2], q[3], [q[4]]))
    slabs = []
    for st, kind, zb, zt, secs in groups:
        g = unary_union(secs)
        # one slab per separate piece (the Duplex's two units have a slab each)
        for piece in sorted(getattr(g, "geoms", [g]), key=lambda q: -q.area):
            if piece.geom_type != "Polygon" or piece.area < IFC_TRUTH["min_slab_area"][0]:
                continue
            holes = tuple(np.asarray(r.coords, dtype=np.float64)[:-1] - off[:2] for r in piece.interiors)
            slabs.append(TruthSlab(len(slabs), st, kind, _outline(piece) - off[:2], zb - off[2], zt - off[2],
                                   holes))
    return slabs

def _poly_of(p):
    from shapely.geometry import Polygon

    return Polygon(np.asarray(p, float))


def scan_ifc_building(path: str | os.PathLike, seed: int = 0, step_deg: float = 0.5, *, settings=None,
                      ground: bool = True, progress=None):
    """Survey-like scan of an IFC building: one station per IfcSpace (:func:`ifc_space_stations`),
    doors and windows left out (their openings are holes), a ground plane outside.

    Returns ``(cloud, info, truth)``: the cloud (local frame, global = local + offset), its
    :class:`IfcScanInfo` and the :func:`ifc_building_truth` in the same frame.
    """
    stations, guids = ifc_space_stations(path)
    if len(stations) == 0:
        raise InvalidParameter(f"{path}: no IfcSpace to stand in")
    cloud, info = scan_ifc(path, stations, step_deg=step_deg, settings=settings, seed=seed,
                           classes=_survey_classes(path), ground=ground, progress=progress)
    truth = ifc_building_truth(path, stations, cloud.offset)
    return cloud, info, truth


def model_frame(path: str | os.PathLike) -> np.ndarray:
    """(3,) translation from an IFC model's coordinates to the global ones it records.

    From its IfcMapConversion (IFC4), ePSet_MapConversion on the project (IFC2X3) or
    ``Pcrecon_LocalFrame`` on the site (what :mod:`pcrecon.export.ifc` writes without a CRS);
    zeros when it records none.  A rotated or scaled map conversion is refused (not needed yet).
    """
    import ifcopenshell.util.element as ue

    f = _open(path)
    vals = None
    try:
        mc = f.by_type("IfcMapConversion")
    except RuntimeError:  # IFC2X3 has no such entity
        mc = []
    if mc:
        m = mc[0]
        vals = dict(Eastings=m.Eastings, Northings=m.Northings, OrthogonalHeight=m.OrthogonalHeight,
                    XAxisAbscissa=m.XAxisAbscissa, XAxisOrdinate=m.XAxisOrdinate, Scale=m.Scale)
    else:
        for ent, pset in (("IfcProject", "ePSet_MapConversion"), ("IfcSite", "Pcrecon_LocalFrame")):
            for e in f.by_type(ent):
                ps = ue.get_psets(e).get(pset)
                if ps:
                    vals = ps
                    break
            if vals:
                break
    if not vals:
        return np.zeros(3)
    xa, xo, sc = vals.get("XAxisAbscissa"), vals.get("XAxisOrdinate"), vals.get("Scale")
    if (xo not in (None, 0, 0.0)) or (xa not in (None, 1, 1.0)) or (sc not in (None, 1, 1.0)):
        raise InvalidParameter(f"{path}: a rotated or scaled map conversion is not supported here")
    return np.array([float(vals.get(k) or 0.0) for k in ("Eastings", "Northings", "OrthogonalHeight")])


def ifc_as_building(path: str | os.PathLike, offset: np.ndarray | None = None):
    """Any IFC model (a reconstruction's ``model.ifc``, Cloud2BIM's output, an architect's model)
    read as a :class:`pcrecon.building.model.Building`, to score it with
    :func:`pcrecon.building.evaluate.score` by the same code as everything else.

    Read exactly as :func:`ifc_building_truth` reads a model (IfcSpaces as rooms, IfcWall
    bodies, doors / windows from their openings, horizontal slabs), then
    :func:`pcrecon.building.evaluate.truth_as_building`.  Coordinates: the model's, plus the
    frame it records (:func:`model_frame`), minus ``offset`` (3,), the offset of the truth it
    is scored against (``truth.offset``; default zeros).  So ``pcrecon``'s own ``model.ifc``
    of a scan scores with ``offset=truth.offset`` whatever shift the writer chose.
    """
    from pcrecon.building.evaluate import truth_as_building

    off = np.zeros(3) if offset is None else np.asarray(offset, dtype=np.float64).reshape(3)
    return truth_as_building(ifc_building_truth(path, np.zeros((0, 3)), off - model_frame(path)))
