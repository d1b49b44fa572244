"""Reading an IFC model for the simulated scans: files, tessellation, sections of its spaces.

Files are opened once per process (:func:`_open`), elements tessellated in world
coordinates with ``ifcopenshell.geom`` (:func:`tessellate_ifc`, cached; :func:`_shapes`),
horizontal sections of closed meshes (:func:`mesh_section`) give the IfcSpaces' footprints
(:func:`_ifc_spaces`), and :func:`model_frame` reads the global frame a model records.
:mod:`pcrecon.synth.ifcscan` scans what this reads, :mod:`pcrecon.synth.ifcscan_stations`
places the stations, :mod:`pcrecon.synth.ifcscan_truth` derives the building truth.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.errors import IfcError, InputFileNotFound, InvalidParameter

#: classes never scanned: no physical surface, or a void
SKIP_CLASSES = ("IfcOpeningElement", "IfcSpace", "IfcAnnotation", "IfcVirtualElement", "IfcGrid",
                "IfcSpatialZone", "IfcOpeningStandardCase")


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


def _survey_classes(path) -> tuple:
    """Every class of physical element in the model except doors and windows."""
    f = _open(path)
    cls = {e.is_a() for e in f.by_type("IfcProduct") if getattr(e, "Representation", None) is not None}
    return tuple(sorted(c for c in cls if c not in SURVEY_SKIP and c not in SKIP_CLASSES))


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
