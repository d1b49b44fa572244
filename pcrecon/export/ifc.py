"""IFC export of a reconstructed interior: walls, slabs, spaces, doors and windows.

:func:`write_ifc` turns a :class:`~pcrecon.model.BuildingModel` into an IFC4 (default)
or IFC2X3 file with ifcopenshell, through the shared :class:`~pcrecon.export.ifc_kernel.Kernel`
(header, owner history, GlobalIds, relationships and property sets, as ``ifcopenshell.api`` would
create them, without importing it, which alone costs more than writing the file).  The geometry
is the model's: the interior solid becomes the IfcSpace body, every floor-to-ceiling wall face gets
an IfcWall of ``wall_thickness`` standing *outside* it (the room keeps its scanned size), each
opening becomes an IfcOpeningElement that voids its wall and is filled by an IfcDoor
or IfcWindow.  The only decisions the exporter takes itself (wall thickness, corner
joins, which faces are steps of a stair) are made in :mod:`pcrecon.export.ifc_layout`.
The IfcSpace is bounded by first-level IfcRelSpaceBoundary surfaces: every face of the
interior solid, related to the wall, slab, stair flight or covering behind it, with the
openings as inner boundaries filled by their door or window.

Conventions (checked against Bonsai's ``project0-openings.ifc`` and ArchiCAD's
``AC20-FZK-Haus.ifc``, and by buildingSMART's validation rules, see ``ifc/RULES.md``):

* IfcProject > IfcSite > IfcBuilding > IfcBuildingStorey (IfcRelAggregates); walls,
  slabs, stairs, doors and windows contained in their storey, ceilings contained in the space
  (IFC4; IFC2X3: in the storey, with IfcRelCoversSpaces); the IfcSpace aggregated under the
  storey; opening placements relative to their wall, door and window placements relative to
  their opening; IfcRelConnectsPathElements ATEND / ATSTART between joined walls;
  IfcMaterialLayerSetUsage AXIS2 POSITIVE offset 0 (the wall axis is the room face, the layer
  grows away from the room).  Storeys named like a schedule (``00 Ground floor``), spaces by
  storey and number (``0.01``); elevations on the project datum (the lowest floor at ``datum``,
  default 0.00).
* Geometry stays near the origin.  Georeferencing only when the CRS is known (the scan's own, or
  ``crs=``): the offset goes into IfcMapConversion to an IfcProjectedCRS named by its EPSG code
  (IFC4) or ePSet_MapConversion / ePSet_ProjectedCRS on the IfcProject (IFC2X3).  Without a
  CRS the model is a local engineering frame: the offset is recorded in ``Pcrecon_LocalFrame``
  on the IfcSite, and no map conversion is written.
* Deterministic: GlobalIds from what each element is (:meth:`_Writer.wall_keys_of` and friends:
  storey, role, direction, ordinal among similar elements by position, clustered at
  ``GUID_TOLERANCE``; openings by their wall and their ordinal along it) and the building's
  identity, never from run options or creation order; the time stamp from
  :func:`pcrecon.export.ifc_kernel.epoch`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pcrecon.errors import IfcError, InvalidParameter
from pcrecon.io.atomic import atomic_path
from pcrecon.export.ifc_geometry import GeometryMixin
from pcrecon.export.ifc_kernel import (Kernel, direction_label, end_labels, epoch, frame_angle, identity,
                                       rank_labels, rounded)
from pcrecon.export.ifc_layout import Layout, WallPlan, level_area, plan_layout, polygon_area

SCHEMAS = ("IFC4", "IFC2X3")
_FAR = 100.0  # metres: local coordinates beyond this are shifted towards the origin
#: metres: positions in GlobalId keys are rounded to this, the survey's tolerance (LOD 200 /
#: USIBD LOA20 is +-15..50 mm): a re-survey moves a wall by millimetres, never by this much
GUID_TOLERANCE = 0.05
#: metres: the plan centre of the building in its identity is rounded this coarsely, so that a
#: re-survey keeps it (a centre that moves by d crosses a cell boundary with chance ~2 d / 10 m
#: per axis: 0.2 % for 1 cm) and a building elsewhere does not.  (The extent's six bounds on a
#: 1 m grid and the area on a 2 m^2 grid, before, changed every id of ~1 run in 6.)
IDENTITY_GRID = 10.0
#: degrees: wall orientation sectors in GlobalId keys
ANGLE_SECTOR = 10.0
#: the floor area and the height of the model in the identity, in bins of this ratio (two rooms
#: at one place differ; a value that changes by 1 % crosses a bin boundary with chance ~1/17)
AREA_BIN_RATIO = 2.0 ** 0.25
_STOREY_WORDS = {-2: "Second basement", -1: "Basement", 0: "Ground floor", 1: "First floor",
                 2: "Second floor", 3: "Third floor"}
#: surface style (name, RGB, transparency) and presentation layer of each class
_STYLES = {"wall": ("Wall (as-built)", (0.82, 0.80, 0.76), 0.0, "A-WALL"),
           "slab": ("Slab (as-built)", (0.62, 0.62, 0.64), 0.0, "A-FLOR"),
           "covering": ("Ceiling (as-built)", (0.95, 0.95, 0.93), 0.0, "A-CLNG"),
           "stair": ("Stair (as-built)", (0.55, 0.52, 0.50), 0.0, "A-FLOR-STRS"),
           "door": ("Door (as-built)", (0.55, 0.38, 0.22), 0.0, "A-DOOR"),
           "window": ("Window (as-built)", (0.55, 0.75, 0.90), 0.6, "A-GLAZ"),
           "space": ("Space", (0.40, 0.70, 0.40), 0.8, "A-AREA"),
           "opening": (None, None, 0.0, "A-OPNG")}
_NOT_SURVEYED = "As-built (material not surveyed)"
_EPSG = __import__("re").compile(r"^EPSG:\d{3,6}$")


def write_ifc(path, model, schema: str = "IFC4", wall_thickness: float = 0.2, **options) -> Path:
    """Write ``model`` as an IFC file, atomically.

    Parameters
    ----------
    path : str or PathLike
        Output ``.ifc`` file (replaced only once the new one is complete).
    model : BuildingModel or Building
        The reconstruction (local metres, ``model.offset`` the global offset); a
        :class:`~pcrecon.building.model.Building` is written by :mod:`pcrecon.export.ifc_building`.
    schema : {"IFC4", "IFC2X3"}
        IFC2X3 writes IfcWallStandardCase, an owner history on every object,
        ``BaseQuantities`` and ePSet_MapConversion for older tools.
    wall_thickness : float, metres
        Thickness of every wall, placed outside its interior face (a Building's walls carry
        their own, measured or defaulted by the reconstruction).
    **options
        The keyword parameters of :func:`build_ifc`.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidParameter
        Unknown schema, a thickness out of range, a CRS that is not ``EPSG:<code>``.
    IfcError
        The model cannot be exported (degenerate faces, an opening on a missing wall
        or outside its wall).
    """
    path = Path(path)
    if path.suffix.lower() != ".ifc":
        raise InvalidParameter(f"IFC output must end in .ifc, got '{path.name}'; e.g. model.ifc")
    f = build_ifc(model, schema=schema, wall_thickness=wall_thickness, file_name=path.name, **options)
    with atomic_path(path) as tmp:
        f.write(str(tmp))
    return path


def crs_name(crs) -> tuple[str, str | None]:
    """(IfcProjectedCRS.Name, Description) of a CRS string: ``EPSG:<code>`` as it is, a WKT by
    its EPSG code when pyproj can tell it, else by the name in the WKT (the WKT as description)."""
    s = str(crs).strip()
    if _EPSG.match(s.upper()):
        return s.upper(), None
    try:
        import pyproj

        code = pyproj.CRS.from_user_input(s).to_epsg()
        if code:
            return f"EPSG:{code}", s if "[" in s else None
    except Exception:  # noqa: BLE001 - pyproj missing or the string not a CRS: keep its own name
        pass
    name = s.split('"')[1] if s.count('"') >= 2 else s[:64]
    return name[:255], s


def check_crs(crs) -> str | None:
    """``crs`` normalised (``EPSG:25832``), or an InvalidParameter naming the expected form."""
    if crs is None:
        return None
    s = str(crs).strip().upper()
    if not _EPSG.match(s):
        raise InvalidParameter(f"--crs must be an EPSG code such as EPSG:25832, got {crs!r}")
    return s


def _centroid(polys) -> np.ndarray:
    pts = np.concatenate([np.asarray(p, float).reshape(-1, 3)[:, :3] for p in polys]) if polys else np.zeros((1, 3))
    return pts.mean(axis=0)


def storey_name(n: int) -> str:
    """``00 Ground floor``, ``01 First floor``, ``-01 Basement``, ``05 Floor 5``."""
    word = _STOREY_WORDS.get(n, f"Floor {n}" if n > 0 else f"Basement {-n}")
    return f"{'-' if n < 0 else ''}{abs(n):02d} {word}"


class _Writer(GeometryMixin):
    """Builds one IFC file; methods are the steps, state is the kernel and the model's frames."""

    def __init__(self, model, layout: Layout, schema: str, opts: dict):
        self.model = model
        self.layout = layout
        self.schema = schema
        self.o = opts
        self.v2x3 = schema == "IFC2X3"
        self._dirs: dict = {}
        self.level_entity: dict = {}  # level index -> slab, flight or covering holding it
        self.fillers: dict = {}  # opening index -> IfcDoor / IfcWindow
        self.offset = np.asarray(model.offset, float)
        # geometry near the origin: shift far-away local coordinates by whole metres; vertically
        # the lowest floor sits at the datum
        pts = [np.asarray(model.solid.vertices, float).reshape(-1, 3), np.zeros((0, 3))]
        pts += [np.asarray(w.corners, float) for w in model.wall_faces]
        allp = np.concatenate(pts)
        floors = [lv.elevation for lv in model.levels if lv.kind == "floor"]
        base = min(floors) if floors else (layout.storeys[0].elevation if layout.storeys else 0.0)
        area = sum(level_area(lv) for lv in model.levels if lv.kind == "floor")
        self.start(allp, base, area)

    def start(self, allp, base, area):
        """The file's frame and kernel, from every point of the model (local, (n, 3)), the lowest
        floor ``base`` and the floor area (m^2)."""
        opts = self.o
        allp = allp if len(allp) else np.zeros((1, 3))
        centre = np.round(0.5 * (allp.min(0) + allp.max(0)))
        far = np.abs(allp).max(0) > _FAR
        far[:2] = far[:2].any()  # plan coordinates move together
        self.shift = np.where(far, centre, 0.0)
        self.shift[2] = float(base) - float(opts["datum"])
        lo, hi = allp.min(0) + self.offset, allp.max(0) + self.offset
        # the building's identity: its CRS, names, plan centre, floor area and height (coarsely
        # rounded, so that a re-survey keeps it); every GlobalId is of it and of what the element is
        ident = identity("pcrecon building", opts["crs"], opts["project_name"], opts["building_name"],
                         rounded(0.5 * (lo + hi)[:2], IDENTITY_GRID),
                         round(math.log(max(area, 1.0)) / math.log(AREA_BIN_RATIO)),
                         round(math.log(max(hi[2] - lo[2], 0.1)) / math.log(AREA_BIN_RATIO)))
        self.k = Kernel(self.schema, ident, opts["epoch"], file_name=opts["file_name"], author=opts["author"],
                        organization=opts["organization"])
        self.f = self.k.f
        self.history = self.k.history
        self.root, self.aggregate, self.contain = self.k.root, self.k.aggregate, self.k.contain
        self.assign_type, self.qto, self.pset = self.k.assign_type, self.k.qto, self.k.pset

    # ---- keys: what an element is, and its ordinal among similar ones by position ----------
    def gkey(self, p) -> str:
        return rounded(np.asarray(p, float).reshape(-1)[:3] + self.offset, GUID_TOLERANCE)

    def wall_keys_of(self, walls, faces) -> dict:
        """{face id: key} of every wall: its storey, the right angle of the building frame it
        faces (:func:`~pcrecon.export.ifc_kernel.direction_label`), and its ordinal among the
        walls of that storey and direction: first by the offset of its plane along its normal,
        then (walls in one plane) along the wall, then (pieces above one another, beside a stair)
        by height (:func:`~pcrecon.export.ifc_kernel.rank_labels`, clustered at ``GUID_TOLERANCE``).
        The mid-point of its room face is the position.
        No grid: a wall that moves by less than the tolerance keeps its key wherever it lies."""
        theta0 = frame_angle([faces[wp.face_id].normal for wp in walls])
        groups: dict = {}
        for wp in walls:
            face = faces[wp.face_id]
            n = np.asarray(face.normal, float)
            c = np.asarray(face.corners, float)
            mid = 0.5 * (c.min(0) + c.max(0))
            k = self.layout.storey_of(wp.origin[2])
            label = direction_label(n, theta0, ANGLE_SECTOR)
            # the frame's axes for that direction: offset along the normal, position along the wall
            a = theta0 + (math.radians(90.0 * int(label[1:])) if label[0] == "d" else math.atan2(n[1], n[0]))
            u, t = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
            groups.setdefault((k, label), []).append((wp.face_id, (float(mid[:2] @ u), float(mid[:2] @ t),
                                                                  float(mid[2]))))
        keys = {}
        for (k, label), items in sorted(groups.items()):
            for (fid, _), r in zip(items, rank_labels([xy for _, xy in items], GUID_TOLERANCE)):
                keys[fid] = self.k.unique(f"wall|s{k}|{label}|{r}")
        return keys

    def level_key(self, role, level, z) -> str:
        """Key of a slab, covering or stair on ``level``: its role and the level's ordinal among
        the model's levels of its kind (floors, ceilings) by elevation, then (levels at one
        height) by plan position."""
        if not hasattr(self, "_level_labels"):
            self._level_labels = {}
            for kind in sorted({v.kind for v in self.model.levels}):
                lv = [v for v in self.model.levels if v.kind == kind]
                pos = [[v.elevation, *_centroid(v.polygons)[:2]] for v in lv]
                self._level_labels.update({id(v): r for v, r in zip(lv, rank_labels(pos, GUID_TOLERANCE))})
        return self.k.unique(f"{role}|{self._level_labels.get(id(level), self.gkey(_centroid(level.polygons)))}")

    # ---- presentation ---------------------------------------------------------------------
    def present(self, kind, rep):
        """Surface style of the class on every item of ``rep``, and its presentation layer."""
        name, rgb, transparency, layer = _STYLES[kind]
        if name is not None:
            self.k.styled(rep.Items, self.k.style(name, rgb, transparency))
        self.k.layer(layer, rep)
        return rep

    def material(self, name, category):
        cache = self.__dict__.setdefault("_materials", {})
        if name not in cache:
            m = self.f.create_entity("IfcMaterial", Name=name)
            if not self.v2x3:
                m.Category = category
            cache[name] = m
        return cache[name]

    def associate_material(self, products, material, key):
        return self.k.associate_material(products, material, key)

    def _define(self, product, definition):
        self.k.define([product], definition)

    # ---- steps ------------------------------------------------------------------------------
    def project(self):
        f = self.f
        self.proj = self.root("IfcProject", "project", name=self.o["project_name"])
        self.proj.LongName = "As-built model reconstructed from a laser scan"
        self.proj.Phase = "as-built"
        units = [f.create_entity("IfcSIUnit", UnitType=u, Name=n) for u, n in (
            ("LENGTHUNIT", "METRE"), ("AREAUNIT", "SQUARE_METRE"), ("VOLUMEUNIT", "CUBIC_METRE"),
            ("PLANEANGLEUNIT", "RADIAN"))]
        self.proj.UnitsInContext = f.create_entity("IfcUnitAssignment", Units=units)
        self.length_unit = units[0]
        model_ctx = f.createIfcGeometricRepresentationContext(None, "Model", 3, 1e-05, self.axis3())
        plan_ctx = f.createIfcGeometricRepresentationContext(None, "Plan", 2, 1e-05, self.axis3())
        self.proj.RepresentationContexts = [model_ctx, plan_ctx]

        def sub(identifier, view, parent=model_ctx, kind="Model"):
            return f.create_entity("IfcGeometricRepresentationSubContext", ContextIdentifier=identifier,
                                   ContextType=kind, ParentContext=parent, TargetView=view)

        self.body_ctx = sub("Body", "MODEL_VIEW")
        self.axis_ctx = sub("Axis", "GRAPH_VIEW")
        self.plan_ctx = sub("FootPrint", "PLAN_VIEW", plan_ctx, "Plan")
        self.model_ctx = model_ctx

    def site_and_building(self):
        """IfcSite and IfcBuilding under the project, at the reference height of the file's origin."""
        off = self.offset + self.shift
        self.site = self.root("IfcSite", "site", name=self.o["site_name"])
        self.site.RefElevation = float(off[2])
        self.building = self.root("IfcBuilding", "building", name=self.o["building_name"])
        self.building.ElevationOfRefHeight = float(off[2])
        self.aggregate([self.site], self.proj)
        self.aggregate([self.building], self.site)
        self.place(self.site, None)
        self.place(self.building, self.site.ObjectPlacement)

    def spatial(self):
        self.site_and_building()
        self.storeys = []
        zs = [s.elevation - self.shift[2] for s in self.layout.storeys]
        ground = int(np.argmin(np.abs(np.asarray(zs) - 0.0))) if zs else 0
        self.storey_numbers = [k - ground for k in range(len(zs))]
        for k, (s, z) in enumerate(zip(self.layout.storeys, zs)):
            self.storeys.append(self.new_storey(k, self.storey_numbers[k], z))

    def new_storey(self, k, number, z):
        """Storey ``k`` (schedule number ``number``) at elevation ``z`` on the datum, in the building."""
        st = self.root("IfcBuildingStorey", f"storey|{k}", name=storey_name(number))
        st.Elevation = float(round(z, 9))
        st.LongName = f"floor at {z:+.3f} m"
        self.aggregate([st], self.building)
        self.place(st, self.building.ObjectPlacement, (0.0, 0.0, z))
        return st

    def georeference(self):
        """IfcMapConversion (IFC4) / ePSet_MapConversion (IFC2X3) when the CRS is known; else the
        offset as a local engineering frame, said so in Pcrecon_LocalFrame on the site."""
        f = self.f
        off = np.round(self.offset + self.shift, 6) + 0.0  # micrometres: no float noise in the file
        crs = self.o["crs"]
        if crs is None:
            if np.any(off != 0):
                self.pset(self.site, "Pcrecon_LocalFrame", {
                    "Frame": "local engineering frame: no coordinate reference system is known",
                    "Eastings": f.createIfcLengthMeasure(float(off[0])),
                    "Northings": f.createIfcLengthMeasure(float(off[1])),
                    "OrthogonalHeight": f.createIfcLengthMeasure(float(off[2])),
                    "Note": "scan coordinates = model coordinates + (Eastings, Northings, OrthogonalHeight)"})
            return
        name, desc = crs_name(crs)
        if self.v2x3:
            # the property sets ifcopenshell and Bonsai read for IFC2X3 georeferencing
            props = {"Name": name}
            if desc:
                props["Description"] = desc
            self.pset(self.proj, "ePSet_ProjectedCRS", props)
            self.pset(self.proj, "ePSet_MapConversion", {
                "Eastings": f.createIfcLengthMeasure(float(off[0])),
                "Northings": f.createIfcLengthMeasure(float(off[1])),
                "OrthogonalHeight": f.createIfcLengthMeasure(float(off[2])),
                "XAxisAbscissa": f.createIfcReal(1.0), "XAxisOrdinate": f.createIfcReal(0.0),
                "Scale": f.createIfcReal(1.0)})
            return
        target = f.create_entity("IfcProjectedCRS", Name=name, Description=desc, MapUnit=self.length_unit)
        f.create_entity("IfcMapConversion", SourceCRS=self.model_ctx, TargetCRS=target, Eastings=float(off[0]),
                        Northings=float(off[1]), OrthogonalHeight=float(off[2]), XAxisAbscissa=1.0,
                        XAxisOrdinate=0.0, Scale=1.0)

    def local(self, p) -> np.ndarray:
        return np.asarray(p, float) - self.shift

    def storey_rel(self, p, k) -> np.ndarray:
        """Local-frame point(s) -> coordinates relative to storey k's placement."""
        return self.local(p) - np.array([0.0, 0.0, self.layout.storeys[k].elevation - self.shift[2]])

    def space(self):
        m = self.model
        verts = np.asarray(m.solid.vertices, float)
        faces = np.asarray(m.solid.faces, np.int64)
        n0 = self.storey_numbers[0] if self.storey_numbers else 0
        sp = self.new_space("space|0", self.o["space_name"] or f"{n0}.01", "Scanned interior")
        self.aggregate([sp], self.storeys[0])
        self.place(sp, self.storeys[0].ObjectPlacement)
        self.space_entity = sp
        if len(verts) and len(faces):
            rel = self.storey_rel(verts, 0)
            reps = [self.present("space", self.mesh([self._c(v) for v in rel], faces))]
            outlines = [self.storey_rel(np.asarray(p, float), 0) for lv in m.levels if lv.kind == "floor"
                        for p in lv.polygons if polygon_area(p) > 0]
            if outlines:
                reps.append(self.footprint(outlines))
            sp.Representation = self.shape(reps)
        floor_area = sum(level_area(lv) for lv in m.levels if lv.kind == "floor")
        height = float(np.ptp(verts[:, 2])) if len(verts) else 0.0
        vol = float(m.solid.volume) if len(faces) else 0.0
        wall_area = sum(w.width * w.height for w in m.wall_faces)
        open_area = sum(o.width * o.height for o in m.openings)
        ceiling_area = sum(level_area(lv) for lv in m.levels if lv.kind == "ceiling")
        self.qto(sp, "Qto_SpaceBaseQuantities", {"Height": height, "NetFloorArea": floor_area,
                                                  "GrossFloorArea": floor_area, "GrossWallArea": wall_area,
                                                  "NetWallArea": wall_area - open_area,
                                                  "GrossCeilingArea": ceiling_area, "NetVolume": vol,
                                                  "GrossVolume": vol})
        props = {"Reference": "scanned"}
        if not self.v2x3:  # IFC2X3's Pset_SpaceCommon has no IsExternal
            props["IsExternal"] = False
        self.pset(sp, "Pset_SpaceCommon", props)

    def new_space(self, key, name, long_name):
        """An internal IfcSpace (an element of its storey)."""
        sp = self.root("IfcSpace", key, name=name)
        sp.LongName = long_name
        if self.v2x3:
            sp.InteriorOrExteriorSpace = "INTERNAL"
        else:
            sp.PredefinedType = "INTERNAL"
        sp.CompositionType = "ELEMENT"
        return sp

    def wall_type(self, th, mat):
        """(IfcWallType, its one-layer IfcMaterialLayerSet) of the thickness ``th`` (metres)."""
        f = self.f
        mm = f"{th * 1000:.0f}"
        wtype = self.root("IfcWallType", self.k.unique(f"walltype|{mm}"), name=f"As-built wall {mm} mm")
        wtype.PredefinedType = "STANDARD" if self.v2x3 else "SOLIDWALL"
        lset = f.create_entity("IfcMaterialLayerSet", LayerSetName=wtype.Name)
        layer = f.create_entity("IfcMaterialLayer", Material=mat, LayerThickness=float(th))
        if not self.v2x3:
            layer.Name = "Core"
        lset.MaterialLayers = [layer]
        self.associate_material([wtype], lset, self.k.key(wtype))
        return wtype, lset

    def type_walls(self, by_storey, by_type, types, offset):
        """Walls contained in their storeys ({storey: walls}), typed and layered by thickness
        ({thickness: walls}, ``types`` {thickness: (type, layer set)}); ``offset(thickness)`` is the
        layer set's offset from the wall's axis."""
        for k, ws in sorted(by_storey.items()):
            self.contain(ws, self.storeys[k])
        for th, ws in sorted(by_type.items(), reverse=True):
            wtype, lset = types[th]
            self.assign_type(ws, wtype)
            usage = self.f.create_entity("IfcMaterialLayerSetUsage", ForLayerSet=lset, LayerSetDirection="AXIS2",
                                         DirectionSense="POSITIVE", OffsetFromReferenceLine=float(offset(th)))
            self.associate_material(ws, usage, f"walls|{th * 1000:.0f}")

    def walls(self):
        cls = "IfcWallStandardCase" if self.v2x3 else "IfcWall"
        self.wall_entities: dict[int, object] = {}
        self.wall_plans: dict[int, WallPlan] = {}
        self.wall_keys: dict[int, str] = {}
        if not self.layout.walls:
            return
        mat = self.material(_NOT_SURVEYED, "unknown")
        # one wall type (with its one-layer set) per thickness: the default one, and thinner
        # ones where a partition or column between two parts of the room is thinner
        types: dict[float, tuple] = {}
        for th in sorted({round(wp.thickness, 6) for wp in self.layout.walls}, reverse=True):
            types[th] = self.wall_type(th, mat)
        faces = {fc.id: fc for fc in self.model.wall_faces}
        by_storey: dict[int, list] = {}
        by_type: dict[float, list] = {}
        keys = self.wall_keys_of(self.layout.walls, faces)
        for wp in self.layout.walls:
            k = self.layout.storey_of(wp.origin[2])
            key = keys[wp.face_id]
            w = self.root(cls, key, name=f"Wall {wp.face_id}")
            w.Description = f"behind interior face {wp.face_id}"
            by_storey.setdefault(k, []).append(w)
            by_type.setdefault(round(wp.thickness, 6), []).append(w)
            self.wall_entities[wp.face_id] = w
            self.wall_plans[wp.face_id] = wp
            self.wall_keys[wp.face_id] = key
        # the layer grows away from the room: axis on the room face, positive direction
        self.type_walls(by_storey, by_type, types, lambda th: 0.0)
        for wp in self.layout.walls:
            w = self.wall_entities[wp.face_id]
            k = self.layout.storey_of(wp.origin[2])
            self.place(w, self.storeys[k].ObjectPlacement, self.storey_rel(wp.origin, k), (0.0, 0.0, 1.0),
                       wp.xdir)
            axis = self.wall_axis(float(wp.length)) if wp.arc is None else self.arc_axis(*wp.arc)
            body = self.present("wall", self.wall_body(float(wp.length), float(wp.height), float(wp.thickness),
                                                       wp.profile))
            w.Representation = self.shape([axis, body])
            cuts = [cu for op in self.layout.openings for cu in op.cuts if cu[0] == wp.face_id]
            side = sum(cu[5] for cu in cuts)
            foot = sum((min(cu[2], wp.length) - max(cu[1], 0.0)) * wp.thickness for cu in cuts if cu[3] <= 1e-3)
            L, H, T, A = wp.length, wp.height, wp.thickness, wp.plan_area  # (A = L * T but for mitred ends)
            self.qto(w, "Qto_WallBaseQuantities", {
                "Length": L, "Width": T, "Height": H, "GrossFootprintArea": A, "NetFootprintArea": A - foot,
                "GrossSideArea": L * H, "NetSideArea": L * H - side,
                "GrossVolume": L * H * T if wp.profile is None else A * H,
                "NetVolume": (L * H - side) * T})
            # IsExternal, LoadBearing, ExtendToStructure: a scan from inside cannot tell, so not stated
            self.pset(w, "Pset_WallCommon", {"Reference": types[round(wp.thickness, 6)][0].Name,
                                             "Status": "EXISTING"})
        for j in self.layout.joins:
            a, b = self.wall_entities[j.end_face], self.wall_entities[j.start_face]
            self.root("IfcRelConnectsPathElements", f"connects|{self.k.key(a)}|{self.k.key(b)}",
                      Description=f"{j.kind} corner", RelatingElement=a, RelatedElement=b,
                      RelatingPriorities=[], RelatedPriorities=[], RelatingConnectionType="ATEND",
                      RelatedConnectionType="ATSTART")

    def _opening_types(self):
        """One door / window type per operation the scan tells (today: none, so NOTDEFINED and a
        type that says the operation was not surveyed); the type dictates it (BLT001, BLT002)."""
        types = {}
        for o in self.model.openings:
            op = getattr(o, "operation", None)  # e.g. SINGLE_SWING_LEFT, when a reconstruction knows
            key = (o.kind, op or "NOTDEFINED")
            if key in types:
                continue
            what = "operation" if o.kind == "door" else "partitioning"
            label = f"As-built {o.kind}" + (f" ({op.lower().replace('_', ' ')})" if op else f" ({what} not surveyed)")
            if self.v2x3:
                ty = self.root("IfcDoorStyle" if o.kind == "door" else "IfcWindowStyle", f"{o.kind}type|{key[1]}",
                               name=label)
                ty.OperationType = key[1] if o.kind == "door" else "NOTDEFINED"
                ty.ConstructionType = "NOTDEFINED"
                ty.ParameterTakesPrecedence = False
                ty.Sizeable = False
            else:
                ty = self.root("IfcDoorType" if o.kind == "door" else "IfcWindowType", f"{o.kind}type|{key[1]}",
                               name=label)
                ty.PredefinedType = o.kind.upper()
                if o.kind == "door":
                    ty.OperationType = key[1]
                else:
                    ty.PartitioningType = "NOTDEFINED"
            ty.HasPropertySets = self._joinery_properties(o.kind, f"{o.kind}type|{key[1]}")
            types[key] = (ty, [])
        return types

    def _joinery_properties(self, kind, tkey):
        """Lining and panel properties of the nominal joinery the bodies draw (:meth:`_filling_items`:
        a 5 cm lining through the wall's depth (the nominal wall's), a 4 cm door leaf / 2 cm pane);
        operation and position are not surveyed."""
        depth = max((wp.thickness for wp in self.layout.walls), default=0.2)
        if kind == "door":
            lining = self.root("IfcDoorLiningProperties", f"lining|{tkey}", name="Lining (nominal)",
                               LiningDepth=float(depth), LiningThickness=0.05)
            panel = self.root("IfcDoorPanelProperties", f"panel|{tkey}", name="Panel (nominal)", PanelDepth=0.04,
                              PanelOperation="NOTDEFINED", PanelWidth=1.0, PanelPosition="NOTDEFINED")
        else:
            lining = self.root("IfcWindowLiningProperties", f"lining|{tkey}", name="Lining (nominal)",
                               LiningDepth=float(depth), LiningThickness=0.05)
            panel = self.root("IfcWindowPanelProperties", f"panel|{tkey}", name="Panel (nominal)",
                              OperationType="NOTDEFINED", PanelPosition="NOTDEFINED", FrameThickness=0.05)
        return [lining, panel]

    def openings(self):
        m = self.model
        margin = float(self.o["opening_margin"])
        types = self._opening_types()
        counters = {"door": 0, "window": 0}
        mats = {"door": ("Door (material not surveyed)", "wood"), "window": ("Window (material not surveyed)", "glass")}
        by_kind: dict[str, list] = {"door": [], "window": []}
        # key of a door or window: the wall it fills an opening of, and its ordinal among the
        # doors (windows) of that wall from the wall's end it is nearer to (then by sill height),
        # clustered at the survey's tolerance (no grid: see walls; :func:`end_labels`)
        on_wall: dict[tuple, list] = {}
        for plan in self.layout.openings:
            c = plan.cuts[0]
            on_wall.setdefault((plan.wall, plan.kind), []).append((plan.index, (0.5 * (c[1] + c[2]), c[3])))
        ordinal = {}
        for (fid, _), items in on_wall.items():
            length = self.wall_plans[fid].length if fid in self.wall_plans else 0.0
            ordinal.update(zip([i for i, _ in items], end_labels([p for _, p in items], length, GUID_TOLERANCE)))
        for plan in self.layout.openings:
            o = m.openings[plan.index]
            counters[o.kind] += 1
            label = f"{o.kind.capitalize()} {counters[o.kind]}"
            primary = None
            base = np.asarray(o.corners, float)
            okey = self.k.unique(f"{o.kind}|{self.wall_keys.get(plan.wall, plan.wall)}|{ordinal[plan.index]}")
            for part, (face_id, u0, u1, z0, z1, area) in enumerate(plan.cuts):
                wp, wall = self.wall_plans[face_id], self.wall_entities[face_id]
                w, h, t = u1 - u0, z1 - z0, wp.thickness
                name = f"Opening for {label}" + (f" (part {part + 1})" if part else "")
                op = self.root("IfcOpeningElement", f"opening|{okey}|{self.wall_keys[face_id]}", name=name)
                if not self.v2x3:
                    op.PredefinedType = "OPENING"
                else:
                    op.ObjectType = "Opening"
                self.root("IfcRelVoidsElement", f"voids|{self.k.key(op)}", RelatingBuildingElement=wall,
                          RelatedOpeningElement=op)
                if plan.arc is not None:  # (in a curved wall: on its chord, radial jambs)
                    from pcrecon.export.ifc_arc_openings import arc_void

                    rep = arc_void(self, op, wall, plan.arc, wp.height, margin)
                    self.k.layer(_STYLES["opening"][3], rep)
                    op.Representation = self.shape([rep])
                else:
                    self.place(op, wall.ObjectPlacement, (u0, 0.0, z0))
                    # the void: deeper than the wall on both sides, and past the wall's outline where the
                    # opening touches or crosses it, so that no face of the cut is coplanar with a wall face
                    op.Representation = self.shape([self.void(u0, u1, z0, z1, wp.length, wp.height, t, margin)])
                if not self.v2x3:
                    self.qto(op, "Qto_OpeningElementBaseQuantities", {"Width": w, "Height": h, "Depth": t,
                                                                      "Area": area, "Volume": area * t})
                if primary is None:
                    primary = (op, wp, w, h, t)
            op, wp, w, h, t = primary
            el = self.filler(o.kind, okey, label, w, h)
            el.Description = f"in wall face {plan.wall}"
            self.root("IfcRelFillsElement", f"fills|{okey}", RelatingOpeningElement=op, RelatedBuildingElement=el)
            self.fillers[plan.index] = el
            k = self.layout.storey_of(float(base[:, 2].min()))
            self.contain([el], self.storeys[k])
            self.filler_body(el, o.kind, op, w, h, t)
            ty, els = types[(o.kind, getattr(o, "operation", None) or "NOTDEFINED")]
            self.pset(el, "Pset_DoorCommon" if o.kind == "door" else "Pset_WindowCommon",
                      {"Reference": ty.Name, "Status": "EXISTING"})
            els.append(el)
            by_kind[o.kind].append(el)
        for kind, (ty, els) in sorted(types.items()):
            if els:
                self.assign_type(els, ty)
        for kind, els in by_kind.items():
            if els:  # (a material nothing uses would be an orphan resource, IFC106)
                self.associate_material(els, self.material(*mats[kind]), f"{kind}s")

    def void(self, u0, u1, z0, z1, length, height, t, margin):
        """Body of an opening element: the opening (u0..u1 along its wall of ``length``, z0..z1 up
        its ``height``) through the wall's thickness ``t``, in the opening's frame (origin u0, z0)."""
        e0 = margin if u0 <= 1e-3 else 0.0
        e1 = margin if u1 >= length - 1e-3 else 0.0
        eb = margin if z0 <= 1e-3 else 0.0
        et = margin if z1 >= height - 1e-3 else 0.0
        prof = self.rect(-e0, -eb, u1 - u0 + e0 + e1, z1 - z0 + eb + et)
        # extrusion frame: X along the wall, extrusion along -Y (towards the room), profile Y up
        pos = self.axis3((0.0, t + margin, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
        rep = self.body([self.extrude(prof, t + 2 * margin, pos)])
        self.k.layer(_STYLES["opening"][3], rep)
        return rep

    def filler(self, kind, okey, label, w, h):
        """The IfcDoor / IfcWindow of an opening, sized."""
        el = self.root("IfcDoor" if kind == "door" else "IfcWindow", okey, name=label)
        el.OverallWidth = float(w)
        el.OverallHeight = float(h)
        if not self.v2x3:
            el.PredefinedType = kind.upper()
        return el

    def filler_body(self, el, kind, op, w, h, t):
        """Place a door / window in its opening, with its nominal body and quantities."""
        self.place(el, op.ObjectPlacement)
        el.Representation = self.shape([self.present(kind, self.body(self._filling_items(kind, w, h, t)))])
        qname = "Qto_DoorBaseQuantities" if kind == "door" else "Qto_WindowBaseQuantities"
        self.qto(el, qname, {"Width": w, "Height": h, "Area": w * h})

    def slab_quantities(self, sl, area, perim, th):
        self.qto(sl, "Qto_SlabBaseQuantities", {"Width": th, "Perimeter": perim, "GrossArea": area,
                                                 "NetArea": area, "GrossVolume": area * th,
                                                 "NetVolume": area * th})

    def _filling_items(self, kind, w, h, t):
        """Door / window body in its own frame (origin bottom-left on the room face, x along the
        wall, y into it, z up): a lining through the wall's depth and a leaf / pane in its middle.
        The scan gives the opening, not the joinery, so these are plain nominal shapes."""
        fr = min(0.05, w / 4.0, h / 4.0)
        # profiles drawn in the wall plane (x along, y up), extruded from the far face back to the room
        through = self.axis3((0.0, t, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
        if kind == "door":  # U-shaped lining: jambs and head, open at the floor
            lining = self.profile([(0.0, 0.0), (fr, 0.0), (fr, h - fr), (w - fr, h - fr), (w - fr, 0.0), (w, 0.0),
                                   (w, h), (0.0, h)])
            leaf, x0, z0, z1 = min(0.04, 0.5 * t), fr, 0.0, h - fr
        else:  # ring lining around the pane
            lining = self.profile([(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)],
                                  [[(fr, fr), (fr, h - fr), (w - fr, h - fr), (w - fr, fr)]])
            leaf, x0, z0, z1 = min(0.02, 0.5 * t), fr, fr, h - fr
        panel = self.extrude(self.rect(x0, 0.5 * (t - leaf), w - 2 * x0, leaf), z1 - z0,
                             self.axis3((0.0, 0.0, z0)))
        return [self.extrude(lining, t, through), panel]

    def _level_items(self, level, bottom, top, k):
        """Extrusions of a level's polygons from ``bottom`` to ``top`` (storey k coordinates)."""
        outers, holes = [], []
        for p in level.polygons:
            p = np.asarray(p, float)
            if len(p) < 3:
                continue
            (outers if polygon_area(p) > 0 else holes).append(p)
        z0 = bottom - self.layout.storeys[k].elevation
        items = []
        for p in outers:
            inner = [h[::-1] for h in holes if _inside(np.asarray(h)[0, :2], p[:, :2])]
            xy = self.local(p)[:, :2]
            hxy = [self.local(h)[:, :2] for h in inner]
            items.append(self.extrude(self.profile(xy, hxy), top - bottom, self.axis3((0.0, 0.0, z0))))
        return items

    def slabs_and_stairs(self):
        m, lay = self.model, self.layout
        stairs = []
        for s in range(lay.n_stairs):
            fl = [fp for fp in lay.flights if fp.stair == s]
            k = lay.storey_of(min(fp.base for fp in fl))
            first = m.levels[fl[0].treads[0]]
            st = self.root("IfcStair", self.level_key("stair", first, fl[0].base), name=f"Stair {s + 1}")
            if self.v2x3:
                st.ShapeType = "NOTDEFINED"
            else:
                st.PredefinedType = "NOTDEFINED"
            self.contain([st], self.storeys[k])
            self.place(st, self.storeys[k].ObjectPlacement)
            stairs.append((st, k))
        parts: dict[int, list] = {s: [] for s in range(lay.n_stairs)}
        flights = []
        for n, fp in enumerate(lay.flights):
            st, k = stairs[fp.stair]
            fe = self.root("IfcStairFlight", f"flight|{self.k.key(st)}|{n}", name=f"Flight {n + 1}")
            if self.v2x3:
                fe.NumberOfRiser = int(fp.risers)
                fe.NumberOfTreads = len(fp.treads)
                fe.RiserHeight = float(fp.riser_height)
            else:  # IFC4 deprecates the attributes (IFC102): Pset_StairFlightCommon carries them
                fe.PredefinedType = "STRAIGHT"
                self.pset(fe, "Pset_StairFlightCommon", {"NumberOfRiser": int(fp.risers),
                                                         "NumberOfTreads": len(fp.treads),
                                                         "RiserHeight": float(fp.riser_height),
                                                         "Status": "EXISTING"})
            parts[fp.stair].append(fe)
            flights.append((fe, fp, k))
        slab_items: dict[int, list] = {}
        by_storey: dict[int, list] = {}
        slabs = []
        for sp in lay.slabs:
            lv = m.levels[sp.level_index]
            if sp.role == "tread":
                fe, fp, k = flights[sp.flight]
                slab_items.setdefault(sp.flight, []).extend(self._level_items(lv, sp.bottom, sp.top, k))
                self.level_entity[sp.level_index] = fe
                continue
            k = stairs[sp.stair][1] if sp.role == "landing" else lay.storey_of(sp.top)
            name = "Landing" if sp.role == "landing" else "Floor"
            sl = self.root("IfcSlab", self.level_key(sp.role, lv, sp.top),
                           name=f"{name} {sp.top - self.shift[2]:+.3f}")
            sl.PredefinedType = "LANDING" if sp.role == "landing" else "FLOOR"
            self.level_entity[sp.level_index] = sl
            slabs.append(sl)
            if sp.role == "landing":
                parts[sp.stair].append(sl)
            else:
                by_storey.setdefault(k, []).append(sl)
            # a landing is part of its stair and placed relative to it; a floor relative to its storey
            parent = stairs[sp.stair][0] if sp.role == "landing" else self.storeys[k]
            self.place(sl, parent.ObjectPlacement)
            items = self._level_items(lv, sp.bottom, sp.top, k)
            if items:
                sl.Representation = self.shape([self.present("slab", self.body(items))])
            area = abs(level_area(lv))
            perim = sum(float(np.linalg.norm(np.diff(np.vstack([p, p[:1]])[:, :2], axis=0), axis=1).sum())
                        for p in lv.polygons)
            self.slab_quantities(sl, area, perim, sp.top - sp.bottom)
            self.pset(sl, "Pset_SlabCommon", {"Reference": "as-built floor", "Status": "EXISTING"})
        for n, (fe, fp, k) in enumerate(flights):
            items = slab_items.get(n, [])
            self.place(fe, stairs[fp.stair][0].ObjectPlacement)
            if items:
                fe.Representation = self.shape([self.present("stair", self.body(items))])
        for s, (st, k) in enumerate(stairs):
            if parts[s]:
                self.aggregate(parts[s], st)
        for k, els in sorted(by_storey.items()):
            self.contain(els, self.storeys[k])
        if slabs:
            self.associate_material(slabs, self.material("Slab (material not surveyed)", "concrete"), "slabs")

    def coverings(self):
        m, lay = self.model, self.layout
        cov = []
        for cp in lay.coverings:
            lv = m.levels[cp.level_index]
            k = lay.storey_of(cp.bottom)
            c = self.root("IfcCovering", self.level_key("ceiling", lv, cp.bottom),
                          name=f"Ceiling {cp.bottom - self.shift[2]:+.3f}")
            c.PredefinedType = "CEILING"
            self.level_entity[cp.level_index] = c
            if self.v2x3:
                self.contain([c], self.storeys[k])
            self.place(c, self.storeys[k].ObjectPlacement)
            items = self._level_items(lv, cp.bottom, cp.top, k)
            if items:
                c.Representation = self.shape([self.present("covering", self.body(items))])
            area = abs(level_area(lv))
            self.qto(c, "Qto_CoveringBaseQuantities", {"Width": cp.top - cp.bottom, "GrossArea": area,
                                                        "NetArea": area})
            self.pset(c, "Pset_CoveringCommon", {"Reference": "as-built ceiling", "Status": "EXISTING"})
            cov.append(c)
        if not cov:
            return
        self.associate_material(cov, self.material("Ceiling (material not surveyed)", "plaster"), "coverings")
        if self.v2x3:
            self.root("IfcRelCoversSpaces", f"covers|{self.k.key(self.space_entity)}", RelatedSpace=self.space_entity,
                      RelatedCoverings=cov)
        else:  # IfcRelCoversSpaces is deprecated in IFC4 (IFC102): the space contains its ceilings
            self.contain(cov, self.space_entity)

    def space_boundaries(self):
        """First-level space boundaries (IfcRelSpaceBoundary, PHYSICAL): every face of the interior
        solid related to the element behind it, openings as inner boundaries filled by their door or
        window.  Surfaces are IfcCurveBoundedPlane in the space's coordinates, normals pointing away
        from the space."""
        from pcrecon.export.ifc_layout import _face_frame

        f, m, lay = self.f, self.model, self.layout
        sp = self.space_entity
        step_level, soffit_level, ceiling_slab = lay.step_level or {}, lay.soffit_level or {}, lay.ceiling_slab or {}

        def boundary(element, origin, z, x, outer, inners=(), what="", where=""):
            plane = f.createIfcPlane(self.axis3(origin, z, x))
            surf = f.createIfcCurveBoundedPlane(plane, self.polyline(outer), [self.polyline(h) for h in inners])
            key = self.k.unique(f"boundary|{self.k.key(element)}|{what}|{where}")
            self.root("IfcRelSpaceBoundary", key, Name="1stLevel", Description=what, RelatingSpace=sp,
                      RelatedBuildingElement=element,
                      ConnectionGeometry=f.createIfcConnectionSurfaceGeometry(surf, None),
                      PhysicalOrVirtualBoundary="PHYSICAL", InternalOrExternalBoundary="NOTDEFINED")

        for face in m.wall_faces:
            start, xdir, ydir, length, zb, zt = _face_frame(face, 1e-3)
            contained_in = lay.contained_in or {}
            if face.id in self.wall_entities:
                element, what = self.wall_entities[face.id], "wall face"
            elif face.id in contained_in:  # a sliver of wall inside its neighbour's body
                element, what = self.wall_entities.get(contained_in[face.id]), "wall face"
            elif face.id in step_level:
                element, what = self.level_entity.get(step_level[face.id]), "step face"
            else:
                element, what = self.level_entity.get(soffit_level.get(face.id)), "soffit face"
            if element is None:
                continue
            h = zt - zb
            # plane frame: z = ydir (away from the room), x = xdir, so local y points down
            holes, fills = [], []
            a0 = self.wall_plans[face.id].start_adjust if face.id in self.wall_plans else 0.0
            for plan in lay.openings:
                for cut in plan.cuts if plan.arc is None else ():  # (see ifc_arc_openings)
                    if cut[0] != face.id:
                        continue
                    u0, u1 = max(cut[1] - a0, 0.0), min(cut[2] - a0, length)
                    v0, v1 = max(cut[3], 0.0), min(cut[4], h)
                    if u1 - u0 > 1e-6 and v1 - v0 > 1e-6:
                        rect = [(u0, -v0), (u0, -v1), (u1, -v1), (u1, -v0)]
                        holes.append(rect)
                        fills.append((self.fillers.get(plan.index), rect[::-1]))
            origin = self.storey_rel(start, 0)
            where = "face"  # (a second boundary of the element is told apart by its ordinal)
            boundary(element, origin, ydir, xdir, [(0.0, 0.0), (length, 0.0), (length, -h), (0.0, -h)], holes,
                     what, where)
            for filler, rect in fills:
                if filler is not None:
                    boundary(filler, origin, ydir, xdir, rect, (), "opening", where)
        for idx, lv in enumerate(m.levels):
            element = self.level_entity.get(idx)
            if element is None and lv.kind == "ceiling":
                element = self.level_entity.get(ceiling_slab.get(idx))
            if element is None:
                continue
            down = lv.kind == "floor"
            origin = self.storey_rel(np.array([self.shift[0], self.shift[1], lv.elevation]), 0)
            outers, holes = [], []
            for p in lv.polygons:
                p = np.asarray(p, float)
                if len(p) >= 3:
                    (outers if polygon_area(p) > 0 else holes).append(p)
            for p in outers:
                inner = [hh for hh in holes if _inside(np.asarray(hh)[0, :2], p[:, :2])]
                # floor: plane normal down, local y = -Y; ceiling: normal up, local y = +Y
                sign = -1.0 if down else 1.0
                to2 = lambda q: [(float(a), sign * float(b)) for a, b in self.local(q)[:, :2]]
                boundary(element, origin, (0.0, 0.0, -1.0 if down else 1.0), (1.0, 0.0, 0.0), to2(p),
                         [to2(hh) for hh in inner], "floor" if down else "ceiling", "face")

def _inside(q, poly) -> bool:
    """Even-odd point-in-polygon test in XY."""
    x, y = float(q[0]), float(q[1])
    p = np.asarray(poly, float)
    inside = False
    for (x1, y1), (x2, y2) in zip(p, np.roll(p, -1, axis=0)):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def build_ifc(
    model,
    schema: str = "IFC4",
    wall_thickness: float = 0.2,
    *,
    author: str = "pcrecon",
    organization: str = "pcrecon contributors",
    project_name: str = "pcrecon as-built survey",
    site_name: str = "Site",
    building_name: str = "Building",
    space_name: str | None = None,
    slab_thickness: float = 0.2,
    ceiling_thickness: float = 0.05,
    opening_margin: float = 0.05,
    timestamp=None,
    source=None,
    crs=None,
    datum: float = 0.0,
    max_riser: float = 0.25,
    tread_max_area: float = 1.5,
    storey_min_height: float = 2.2,
    file_name: str = "model.ifc",
):
    """Build the IFC of ``model`` in memory.

    Parameters
    ----------
    author, organization : str
        Written to the header and to the owner history.
    project_name, site_name, building_name : str
        Names of the spatial structure; with the CRS and the building's rounded extent they are
        the building's identity, from which every GlobalId derives.
    space_name : str or None
        Name of the IfcSpace; None: its schedule number (``0.01``: storey 0, room 01).
    slab_thickness, ceiling_thickness : float, metres
        Floor slabs below each floor level, ceiling coverings above each ceiling level.
    opening_margin : float, metres
        How far each opening element reaches beyond both wall faces (and beyond the
        wall's outline where the opening touches it), so that it cuts cleanly.
    timestamp, source
        Creation time: see :func:`pcrecon.export.ifc_kernel.epoch` (``timestamp``, else
        ``SOURCE_DATE_EPOCH``, else the modification time of the ``source`` scan file).
    crs : str or None
        ``EPSG:<code>`` of the model's global coordinates; default the model's own (the scan's).
        Without one the model stays a local engineering frame (no IfcMapConversion).
    datum : float, metres
        Elevation of the lowest floor on the project datum (storey elevations follow).
    max_riser, tread_max_area, storey_min_height
        See :func:`pcrecon.export.ifc_layout.plan_layout`.

    Returns
    -------
    ifcopenshell.file
    """
    from pcrecon.errors import require

    require("ifcopenshell")
    schema = str(schema).upper()
    if schema not in SCHEMAS:
        raise InvalidParameter(f"schema must be one of {', '.join(SCHEMAS)}, got {schema!r}")
    if not (np.isfinite(opening_margin) and 0.0 < opening_margin <= 1.0):
        raise InvalidParameter(f"opening_margin must be in (0, 1] metres, got {opening_margin!r}")
    if not (np.isfinite(datum) and abs(datum) < 10000.0):
        raise InvalidParameter(f"datum must be an elevation in metres (|datum| < 10000), got {datum!r}")
    offset = np.asarray(model.offset, float).reshape(-1)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise IfcError(f"model.offset must be 3 finite numbers, got {model.offset!r}")
    crs = check_crs(crs) if crs is not None else (str(model.crs).strip() if model.crs else None)
    opts = dict(author=str(author), organization=str(organization), project_name=str(project_name),
                site_name=str(site_name), building_name=str(building_name), space_name=space_name,
                opening_margin=float(opening_margin), epoch=epoch(timestamp, source), file_name=str(file_name),
                crs=crs, datum=float(datum))
    from pcrecon.building.model import Building

    if isinstance(model, Building):  # a whole building: its walls carry their own thickness
        from pcrecon.export.ifc_building import build_ifc_building

        return build_ifc_building(model, schema, opts)
    layout = plan_layout(model, wall_thickness=wall_thickness, slab_thickness=slab_thickness,
                         ceiling_thickness=ceiling_thickness, max_riser=max_riser, tread_max_area=tread_max_area,
                         storey_min_height=storey_min_height)
    w = _Writer(model, layout, schema, opts)
    w.project()
    w.spatial()
    w.georeference()
    w.space()
    w.walls()
    w.openings()
    w.slabs_and_stairs()
    w.coverings()
    w.space_boundaries()
    return w.k.finish()
