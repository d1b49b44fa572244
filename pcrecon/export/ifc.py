"""IFC export of a reconstructed interior: walls, slabs, spaces, doors and windows.

:func:`write_ifc` turns a :class:`~pcrecon.model.BuildingModel` into an IFC4 (default)
or IFC2X3 file with ifcopenshell (entities created directly: the same relationships, types,
materials, property sets and quantities ``ifcopenshell.api`` would create, without importing
it, which alone costs more than writing the file).  The geometry is the model's: the interior
solid becomes the IfcSpace body, every floor-to-ceiling wall face gets an IfcWall of
``wall_thickness`` standing *outside* it (the room keeps its scanned size), each
opening becomes an IfcOpeningElement that voids its wall and is filled by an IfcDoor
or IfcWindow.  The only decisions the exporter takes itself (wall thickness, corner
joins, which faces are steps of a stair) are made in :mod:`pcrecon.export.ifc_layout`.
The IfcSpace is bounded by first-level IfcRelSpaceBoundary surfaces: every face of the
interior solid, related to the wall, slab, stair flight or covering behind it, with the
openings as inner boundaries filled by their door or window.

Conventions (checked against Bonsai's ``project0-openings.ifc`` and ArchiCAD's
``AC20-FZK-Haus.ifc``):

* IfcProject > IfcSite > IfcBuilding > IfcBuildingStorey (IfcRelAggregates); walls,
  slabs, coverings, stairs, doors and windows contained in their storey; the IfcSpace
  aggregated under the storey; opening placements relative to their wall, door and
  window placements relative to their opening; IfcRelConnectsPathElements ATEND /
  ATSTART between joined walls; IfcMaterialLayerSetUsage AXIS2 POSITIVE offset 0 (the
  wall axis is the room face, the layer grows away from the room).
* Geometry stays near the origin: coordinates are the model's local metres; the global
  offset (and the CRS) go into IfcMapConversion (IFC4) or ePSet_MapConversion /
  ePSet_ProjectedCRS on the IfcProject (IFC2X3, the convention ifcopenshell and Bonsai
  read).  A model whose local coordinates are themselves far from the origin (> 100 m)
  is shifted by a whole number of metres, and the shift goes into the map conversion.
* Deterministic: GlobalIds are uuid5 of a digest of the input and the export options
  plus the entity's rank, the time stamp is a parameter (default ``SOURCE_DATE_EPOCH``
  or 2000-01-01), so the same input gives the same bytes.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import uuid
from pathlib import Path

import numpy as np

from pcrecon.errors import IfcError, InvalidParameter
from pcrecon.export.atomic import atomic_path
from pcrecon.export.ifc_layout import Layout, WallPlan, level_area, plan_layout, polygon_area

SCHEMAS = ("IFC4", "IFC2X3")
_NAMESPACE = uuid.UUID("6f1c7f4e-2b55-5d0c-9a57-70637265636f")  # fixed: pcrecon's GUID namespace
_DEFAULT_EPOCH = 946684800  # 2000-01-01T00:00:00Z
_FAR = 100.0  # metres: local coordinates beyond this are shifted towards the origin
_GUID_PLACEHOLDER = "0" * 22  # every GlobalId is replaced by the deterministic pass (_Writer.finish)
#: value type of each property pcrecon writes (the Pset templates' types)
_PROPERTY_TYPES = {"Reference": "IfcIdentifier", "Status": "IfcLabel", "IsExternal": "IfcBoolean",
                   "Name": "IfcLabel", "Description": "IfcLabel"}


def write_ifc(path, model, schema: str = "IFC4", wall_thickness: float = 0.2, **options) -> Path:
    """Write ``model`` as an IFC file, atomically.

    Parameters
    ----------
    path : str or PathLike
        Output ``.ifc`` file (replaced only once the new one is complete).
    model : BuildingModel
        The reconstruction (local metres, ``model.offset`` the global offset).
    schema : {"IFC4", "IFC2X3"}
        IFC2X3 writes IfcWallStandardCase, an owner history on every object,
        ``BaseQuantities`` and ePSet_MapConversion for older tools.
    wall_thickness : float, metres
        Thickness of every wall, placed outside its interior face.
    author, organization : str
        Written to the header and to the owner history.
    slab_thickness, ceiling_thickness : float, metres
        Floor slabs below each floor level, ceiling coverings above each ceiling level.
    opening_margin : float, metres
        How far each opening element reaches beyond both wall faces (and beyond the
        wall's outline where the opening touches it), so that it cuts cleanly.
    timestamp : datetime, float (epoch seconds) or None
        Creation time written to the header and owner history.  None: the
        ``SOURCE_DATE_EPOCH`` environment variable, else 2000-01-01T00:00:00Z, so
        that the same input always gives the same file.
    max_riser, tread_max_area, storey_min_height
        See :func:`pcrecon.export.ifc_layout.plan_layout`.
    **options
        The keyword parameters of :func:`build_ifc` (author, organization,
        project_name, site_name, building_name, space_name, slab_thickness,
        ceiling_thickness, opening_margin, timestamp, max_riser, tread_max_area,
        storey_min_height), described above.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidParameter
        Unknown schema or a thickness out of range.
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


def model_digest(model, extra: str = "") -> str:
    """SHA-256 hex digest of everything in ``model`` the IFC depends on (plus ``extra``)."""
    h = hashlib.sha256()

    def arr(a):
        a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
        h.update(str(a.shape).encode())
        h.update(a.tobytes())

    arr(model.solid.vertices)
    h.update(np.ascontiguousarray(np.asarray(model.solid.faces, dtype=np.int64)).tobytes())
    for w in model.wall_faces:
        h.update(f"w{w.id}".encode())
        arr(w.corners)
        arr(w.normal)
    for o in model.openings:
        h.update(f"o{o.kind}{o.wall_id}".encode())
        arr(o.corners)
    for lv in model.levels:
        h.update(f"l{lv.kind}{float(lv.elevation)!r}".encode())
        for p in lv.polygons:
            arr(p)
    arr(model.offset)
    h.update(str(model.crs).encode())
    h.update(extra.encode())
    return h.hexdigest()


def _timestamp(value) -> int:
    if value is None:
        env = os.environ.get("SOURCE_DATE_EPOCH")
        return int(env) if env and env.strip().isdigit() else _DEFAULT_EPOCH
    if isinstance(value, _dt.datetime):
        if value.tzinfo is None:
            value = value.replace(tzinfo=_dt.timezone.utc)
        return int(value.timestamp())
    try:
        return int(float(value))
    except (TypeError, ValueError):
        raise InvalidParameter(f"timestamp must be a datetime or epoch seconds, got {value!r}") from None


def _crs_fields(crs) -> tuple[str, str | None]:
    """IfcProjectedCRS Name/Description from the cloud's CRS string (EPSG code or WKT)."""
    if crs is None:
        return "unknown", "the scan carried no coordinate reference system; offsets are the scan's own"
    s = str(crs).strip()
    if len(s) <= 64 and "[" not in s:
        return s, None
    # WKT: the first quoted string is the CRS name; keep the whole WKT as description
    name = s.split('"')[1] if s.count('"') >= 2 else s[:64]
    return name[:255], s


class _Writer:
    """Builds one IFC file; methods are the steps, state is the file and its contexts."""

    def __init__(self, model, layout: Layout, schema: str, opts: dict):
        import ifcopenshell

        self.model = model
        self.layout = layout
        self.schema = schema
        self.o = opts
        self.f = ifcopenshell.file(schema=schema)
        self.v2x3 = schema == "IFC2X3"
        self._dirs: dict = {}
        self.level_entity: dict = {}  # level index -> slab, flight or covering holding it
        self.fillers: dict = {}  # opening index -> IfcDoor / IfcWindow
        self._aggregates: dict = {}  # relating object id -> IfcRelAggregates
        self._containers: dict = {}  # spatial structure id -> IfcRelContainedInSpatialStructure
        # geometry near the origin: shift far-away local coordinates by whole metres
        pts = [np.asarray(model.solid.vertices, float).reshape(-1, 3), np.zeros((0, 3))]
        pts += [np.asarray(w.corners, float) for w in model.wall_faces]
        allp = np.concatenate(pts)
        allp = allp if len(allp) else np.zeros((1, 3))
        centre = np.round(0.5 * (allp.min(0) + allp.max(0)))
        far = np.abs(allp).max(0) > _FAR
        far[:2] = far[:2].any()  # plan coordinates move together
        self.shift = np.where(far, centre, 0.0)

    # ---- small geometry helpers ---------------------------------------------------------
    @staticmethod
    def _c(v) -> tuple:
        return tuple(float(round(float(x), 9)) + 0.0 for x in v)

    def pt(self, v):
        return self.f.createIfcCartesianPoint(self._c(v))

    def dir(self, v):
        key = self._c(v)
        if key not in self._dirs:
            self._dirs[key] = self.f.createIfcDirection(key)
        return self._dirs[key]

    def axis3(self, loc=(0.0, 0.0, 0.0), z=(0.0, 0.0, 1.0), x=(1.0, 0.0, 0.0)):
        return self.f.createIfcAxis2Placement3D(self.pt(loc), self.dir(z), self.dir(x))

    def place(self, product, rel_to, loc=(0.0, 0.0, 0.0), z=(0.0, 0.0, 1.0), x=(1.0, 0.0, 0.0)):
        pl = self.f.createIfcLocalPlacement(rel_to, self.axis3(loc, z, x))
        product.ObjectPlacement = pl
        return pl

    def polyline(self, pts2d):
        pts = [self.f.createIfcCartesianPoint(self._c(p)) for p in pts2d]
        return self.f.createIfcPolyline(pts + [pts[0]])

    def profile(self, outer, holes=()):
        if holes:
            return self.f.createIfcArbitraryProfileDefWithVoids(
                "AREA", None, self.polyline(outer), [self.polyline(h) for h in holes])
        return self.f.createIfcArbitraryClosedProfileDef("AREA", None, self.polyline(outer))

    def rect(self, x0, y0, w, h):
        pos = self.f.createIfcAxis2Placement2D(self.f.createIfcCartesianPoint(self._c((x0 + w / 2, y0 + h / 2))),
                                               None)
        return self.f.createIfcRectangleProfileDef("AREA", None, pos, float(w), float(h))

    def extrude(self, profile, depth, position=None, direction=(0.0, 0.0, 1.0)):
        return self.f.createIfcExtrudedAreaSolid(profile, position or self.axis3(), self.dir(direction),
                                                 float(depth))

    def shape(self, reps):
        return self.f.createIfcProductDefinitionShape(None, None, reps)

    def body(self, items, kind="SweptSolid"):
        return self.f.createIfcShapeRepresentation(self.body_ctx, "Body", kind, list(items))

    def curve2d(self, pts2d):
        """An open 2D curve through ``pts2d``: IfcIndexedPolyCurve (IFC4) or IfcPolyline (IFC2X3)."""
        f = self.f
        pts = [tuple(float(c) for c in p) for p in pts2d]
        if self.v2x3:
            return f.createIfcPolyline([f.createIfcCartesianPoint(p) for p in pts])
        return f.createIfcIndexedPolyCurve(f.createIfcCartesianPointList2D(pts), None, False)

    def mesh(self, verts, faces):
        """Triangle mesh body: IfcPolygonalFaceSet (IFC4) or IfcFacetedBrep (IFC2X3)."""
        f = self.f
        if self.v2x3:
            pts = [f.createIfcCartesianPoint(v) for v in verts]
            shell = []
            for tri in faces:
                loop = f.createIfcPolyLoop([pts[int(i)] for i in tri])
                shell.append(f.createIfcFace([f.createIfcFaceOuterBound(loop, True)]))
            item = f.createIfcFacetedBrep(f.createIfcClosedShell(shell))
            return self.body([item], "Brep")
        coords = f.createIfcCartesianPointList3D([tuple(v) for v in verts])
        polys = [f.createIfcIndexedPolygonalFace([int(i) + 1 for i in tri]) for tri in faces]
        return self.body([f.createIfcPolygonalFaceSet(coords, None, polys, None)], "Tessellation")

    def wall_axis(self, length):
        return self.f.createIfcShapeRepresentation(self.axis_ctx, "Axis", "Curve2D",
                                                   [self.curve2d([(0.0, 0.0), (length, 0.0)])])

    def wall_body(self, length, height, thickness):
        """The wall's box: its plan rectangle (x along the wall, y away from the room) extruded up."""
        f = self.f
        curve = self.curve2d([(0.0, 0.0), (0.0, thickness), (length, thickness), (length, 0.0), (0.0, 0.0)])
        up = f.createIfcDirection((0.0, 0.0, 1.0))
        prof = f.createIfcArbitraryClosedProfileDef("AREA", None, curve)
        pos = f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, 0.0)),
                                          f.createIfcDirection((0.0, 0.0, 1.0)), f.createIfcDirection((1.0, 0.0, 0.0)))
        return self.body([f.createIfcExtrudedAreaSolid(prof, pos, up, float(height))])

    # ---- IFC relationships, written directly (what ifcopenshell.api would create, without its
    # per-call bookkeeping and its import cost; the deterministic pass in finish() sets GlobalIds) ----
    def root(self, ifc_class, name=None, **attrs):
        """A new IfcRoot entity with the shared owner history (the defaults of ``api.root.create_entity``)."""
        e = self.f.create_entity(ifc_class, GlobalId=_GUID_PLACEHOLDER, OwnerHistory=self.history, **attrs)
        if name:
            e.Name = name
        if e.is_a("IfcElementType") and hasattr(e, "PredefinedType") and not e.PredefinedType:
            e.PredefinedType = "NOTDEFINED"
        if self.v2x3:
            if e.is_a("IfcSpatialStructureElement"):
                e.CompositionType = "ELEMENT"
            elif e.is_a("IfcDoorStyle") or e.is_a("IfcWindowStyle"):
                e.OperationType = "NOTDEFINED"
                e.ConstructionType = "NOTDEFINED"
                e.ParameterTakesPrecedence = False
                e.Sizeable = False
        elif e.is_a("IfcDoorType"):
            e.OperationType = "NOTDEFINED"
        elif e.is_a("IfcWindowType"):
            e.PartitioningType = "NOTDEFINED"
        return e

    def aggregate(self, products, relating):
        """Aggregate ``products`` under ``relating`` (one IfcRelAggregates per relating object)."""
        rel = self._aggregates.get(relating.id())
        if rel is None:
            self._aggregates[relating.id()] = self.root("IfcRelAggregates", RelatingObject=relating,
                                                        RelatedObjects=list(products))
        else:
            rel.RelatedObjects = list(rel.RelatedObjects) + list(products)

    def contain(self, products, structure):
        """Contain ``products`` in a spatial structure (one relationship per structure)."""
        rel = self._containers.get(structure.id())
        if rel is None:
            self._containers[structure.id()] = self.root(
                "IfcRelContainedInSpatialStructure", RelatedElements=list(products), RelatingStructure=structure)
        else:
            rel.RelatedElements = list(rel.RelatedElements) + list(products)

    def assign_type(self, objects, relating_type):
        """IfcRelDefinesByType; a type with a predefined type other than NOTDEFINED defines the
        occurrences' type, whose own PredefinedType / ObjectType are then left unset."""
        self.root("IfcRelDefinesByType", RelatedObjects=list(objects), RelatingType=relating_type)
        predefined = getattr(relating_type, "PredefinedType", None)
        if predefined is not None and predefined != "NOTDEFINED":
            for o in objects:
                o.ObjectType = None
                if hasattr(o, "PredefinedType"):
                    o.PredefinedType = None

    def associate_material(self, products, material):
        return self.root("IfcRelAssociatesMaterial", RelatedObjects=list(products), RelatingMaterial=material)

    def _define(self, product, definition):
        self.root("IfcRelDefinesByProperties", RelatedObjects=[product], RelatingPropertyDefinition=definition)

    def qto(self, product, name4, props):
        f = self.f
        q = self.root("IfcElementQuantity", name="BaseQuantities" if self.v2x3 else name4,
                      MethodOfMeasurement="BaseQuantities")
        self._define(product, q)
        quantities = []
        for k, v in props.items():
            kind = "Area" if k.endswith("Area") else "Volume" if k.endswith("Volume") else "Length"
            args = [k, None, None, float(v)] + ([] if self.v2x3 else [None])
            quantities.append(f.create_entity(f"IfcQuantity{kind}", *args))
        q.Quantities = quantities
        return q

    def pset(self, product, name, props):
        f = self.f
        p = self.root("IfcPropertySet", name=name)
        self._define(product, p)
        values = []
        for k, v in props.items():
            if not hasattr(v, "is_a"):
                v = f.create_entity(_PROPERTY_TYPES[k], v)
            values.append(f.create_entity("IfcPropertySingleValue", k, None, v, None))
        p.HasProperties = values
        return p

    # ---- steps ------------------------------------------------------------------------------
    def header_and_owner(self):
        import ifcopenshell

        import pcrecon

        o, f = self.o, self.f
        stamp = _dt.datetime.fromtimestamp(o["epoch"], tz=_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
        view = "CoordinationView_V2.0" if self.v2x3 else "DesignTransferView"
        f.header.file_description.description = (f"ViewDefinition [{view}]",)
        f.header.file_name.name = o["file_name"]
        f.header.file_name.time_stamp = stamp
        f.header.file_name.author = (o["author"],)
        f.header.file_name.organization = (o["organization"],)
        f.header.file_name.preprocessor_version = f"IfcOpenShell {ifcopenshell.version}"
        f.header.file_name.originating_system = f"pcrecon {pcrecon.__version__}"
        f.header.file_name.authorization = o["author"]
        ident = "Id" if self.v2x3 else "Identification"
        person = f.create_entity("IfcPerson", FamilyName=o["author"], GivenName=None, **{ident: o["author"]})
        org = f.create_entity("IfcOrganization", Name=o["organization"], **{ident: o["organization"]})
        user = f.create_entity("IfcPersonAndOrganization", person, org)
        dev = f.create_entity("IfcOrganization", Name="pcrecon", **{ident: "pcrecon"})
        app = f.create_entity("IfcApplication", ApplicationDeveloper=dev, Version=pcrecon.__version__,
                              ApplicationFullName="pcrecon Scan-to-BIM", ApplicationIdentifier="pcrecon")
        self.history = f.create_entity(
            "IfcOwnerHistory", OwningUser=user, OwningApplication=app, State="READWRITE",
            ChangeAction="NOCHANGE", LastModifiedDate=o["epoch"], LastModifyingUser=user,
            LastModifyingApplication=app, CreationDate=o["epoch"])

    def project(self):
        f = self.f
        self.proj = self.root("IfcProject", name=self.o["project_name"])
        self.proj.LongName = "As-built model reconstructed from a laser scan"
        self.proj.Phase = "as-built"
        units = [f.create_entity("IfcSIUnit", UnitType=u, Name=n) for u, n in (
            ("LENGTHUNIT", "METRE"), ("AREAUNIT", "SQUARE_METRE"), ("VOLUMEUNIT", "CUBIC_METRE"),
            ("PLANEANGLEUNIT", "RADIAN"))]
        self.proj.UnitsInContext = f.create_entity("IfcUnitAssignment", Units=units)
        self.length_unit = units[0]
        origin = f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, 0.0)), f.createIfcDirection(
            (0.0, 0.0, 1.0)), f.createIfcDirection((1.0, 0.0, 0.0)))
        model_ctx = f.createIfcGeometricRepresentationContext(None, "Model", 3, 1e-05, origin)
        self.proj.RepresentationContexts = [model_ctx]

        def sub(identifier, view):
            return f.create_entity("IfcGeometricRepresentationSubContext", ContextIdentifier=identifier,
                                   ContextType="Model", ParentContext=model_ctx, TargetView=view)

        self.body_ctx = sub("Body", "MODEL_VIEW")
        self.axis_ctx = sub("Axis", "GRAPH_VIEW")
        self.model_ctx = model_ctx

    def spatial(self):
        m = self.model
        off = np.asarray(m.offset, float) + self.shift
        self.site = self.root("IfcSite", name=self.o["site_name"])
        self.site.RefElevation = float(off[2])
        self.building = self.root("IfcBuilding", name=self.o["building_name"])
        self.building.ElevationOfRefHeight = float(off[2])
        self.aggregate([self.site], self.proj)
        self.aggregate([self.building], self.site)
        self.place(self.site, None)
        self.place(self.building, self.site.ObjectPlacement)
        self.storeys = []
        for s in self.layout.storeys:
            st = self.root("IfcBuildingStorey", name=s.name)
            z = s.elevation - self.shift[2]
            st.Elevation = float(round(z, 9))
            if not self.v2x3:
                st.LongName = f"floor at {z:+.3f} m"
            self.aggregate([st], self.building)
            self.place(st, self.building.ObjectPlacement, (0.0, 0.0, z))
            self.storeys.append(st)

    def georeference(self):
        m = self.model
        off = np.asarray(m.offset, float) + self.shift
        if not np.any(off != 0) and m.crs is None:
            return
        f = self.f
        name, desc = _crs_fields(m.crs)
        if self.v2x3:
            # the property sets ifcopenshell and Bonsai read for IFC2X3 georeferencing
            conv_pset = self.root("IfcPropertySet", name="ePSet_MapConversion")
            self._define(self.proj, conv_pset)
            crs_pset = self.root("IfcPropertySet", name="ePSet_ProjectedCRS")
            self._define(self.proj, crs_pset)
            crs = {"Name": name}
            if desc:
                crs["Description"] = desc
            crs_pset.HasProperties = [f.create_entity("IfcPropertySingleValue", k, None, f.createIfcLabel(v), None)
                                      for k, v in crs.items()]
            conv = {"Eastings": f.createIfcLengthMeasure(float(off[0])),
                    "Northings": f.createIfcLengthMeasure(float(off[1])),
                    "OrthogonalHeight": f.createIfcLengthMeasure(float(off[2])),
                    "XAxisAbscissa": f.createIfcReal(1.0), "XAxisOrdinate": f.createIfcReal(0.0),
                    "Scale": f.createIfcReal(1.0)}
            conv_pset.HasProperties = [f.create_entity("IfcPropertySingleValue", k, None, v, None)
                                       for k, v in conv.items()]
            return
        crs = f.create_entity("IfcProjectedCRS", Name=name, Description=desc, MapUnit=self.length_unit)
        f.create_entity("IfcMapConversion", SourceCRS=self.model_ctx, TargetCRS=crs, Eastings=float(off[0]),
                        Northings=float(off[1]), OrthogonalHeight=float(off[2]), XAxisAbscissa=1.0,
                        XAxisOrdinate=0.0, Scale=1.0)

    def local(self, p) -> np.ndarray:
        return np.asarray(p, float) - self.shift

    def storey_rel(self, p, k) -> np.ndarray:
        """Local-frame point(s) -> coordinates relative to storey k's placement."""
        return self.local(p) - np.array([0.0, 0.0, self.layout.storeys[k].elevation - self.shift[2]])

    def space(self):
        f, m = self.f, self.model
        verts = np.asarray(m.solid.vertices, float)
        faces = np.asarray(m.solid.faces, np.int64)
        sp = self.root("IfcSpace", name=self.o["space_name"])
        sp.LongName = "Scanned interior"
        if self.v2x3:
            sp.InteriorOrExteriorSpace = "INTERNAL"
        else:
            sp.PredefinedType = "INTERNAL"
        sp.CompositionType = "ELEMENT"
        self.aggregate([sp], self.storeys[0])
        self.place(sp, self.storeys[0].ObjectPlacement)
        self.space_entity = sp
        if len(verts) and len(faces):
            rel = self.storey_rel(verts, 0)
            sp.Representation = self.shape([self.mesh([self._c(v) for v in rel], faces)])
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
        self.pset(sp, "Pset_SpaceCommon", {"Reference": "scanned", "IsExternal": False})

    def walls(self):
        f = self.f
        cls = "IfcWallStandardCase" if self.v2x3 else "IfcWall"
        self.wall_entities: dict[int, object] = {}
        self.wall_plans: dict[int, WallPlan] = {}
        if not self.layout.walls:
            return
        mat = f.create_entity("IfcMaterial", Name="As-built (material not surveyed)")
        if not self.v2x3:
            mat.Category = "unknown"
        # one wall type (with its one-layer set) per thickness: the default one, and thinner
        # ones where a partition or column between two parts of the room is thinner
        types: dict[float, tuple] = {}
        for th in sorted({round(wp.thickness, 6) for wp in self.layout.walls}, reverse=True):
            wtype = self.root("IfcWallType", name=f"As-built wall {th * 1000:.0f} mm")
            wtype.PredefinedType = "STANDARD" if self.v2x3 else "SOLIDWALL"
            lset = f.create_entity("IfcMaterialLayerSet", LayerSetName=wtype.Name)
            layer = f.create_entity("IfcMaterialLayer", Material=mat, LayerThickness=float(th))
            if not self.v2x3:
                layer.Name = "Core"
            lset.MaterialLayers = [layer]
            self.associate_material([wtype], lset)
            types[th] = (wtype, lset)
        by_storey: dict[int, list] = {}
        by_type: dict[float, list] = {}
        for wp in self.layout.walls:
            k = self.layout.storey_of(wp.origin[2])
            w = self.root(cls, name=f"Wall {wp.face_id}")
            w.Description = f"behind interior face {wp.face_id}"
            by_storey.setdefault(k, []).append(w)
            by_type.setdefault(round(wp.thickness, 6), []).append(w)
            self.wall_entities[wp.face_id] = w
            self.wall_plans[wp.face_id] = wp
        for k, ws in sorted(by_storey.items()):
            self.contain(ws, self.storeys[k])
        for th, ws in sorted(by_type.items(), reverse=True):
            wtype, lset = types[th]
            self.assign_type(ws, wtype)
            # the layer grows away from the room: axis on the room face, positive direction
            usage = f.create_entity("IfcMaterialLayerSetUsage", ForLayerSet=lset, LayerSetDirection="AXIS2",
                                    DirectionSense="POSITIVE", OffsetFromReferenceLine=0.0)
            self.associate_material(ws, usage)
        for wp in self.layout.walls:
            w = self.wall_entities[wp.face_id]
            k = self.layout.storey_of(wp.origin[2])
            self.place(w, self.storeys[k].ObjectPlacement, self.storey_rel(wp.origin, k), (0.0, 0.0, 1.0),
                       wp.xdir)
            axis = self.wall_axis(float(wp.length))
            body = self.wall_body(float(wp.length), float(wp.height), float(wp.thickness))
            w.Representation = self.shape([axis, body])
            cuts = [cu for op in self.layout.openings for cu in op.cuts if cu[0] == wp.face_id]
            side = sum(cu[5] for cu in cuts)
            foot = sum((min(cu[2], wp.length) - max(cu[1], 0.0)) * wp.thickness for cu in cuts if cu[3] <= 1e-3)
            L, H, T = wp.length, wp.height, wp.thickness
            self.qto(w, "Qto_WallBaseQuantities", {
                "Length": L, "Width": T, "Height": H, "GrossFootprintArea": L * T, "NetFootprintArea": L * T - foot,
                "GrossSideArea": L * H, "NetSideArea": L * H - side, "GrossVolume": L * H * T,
                "NetVolume": (L * H - side) * T})
            # IsExternal, LoadBearing, ExtendToStructure: a scan from inside cannot tell, so not stated
            props = {"Reference": types[round(wp.thickness, 6)][0].Name}
            if not self.v2x3:
                props["Status"] = "EXISTING"
            self.pset(w, "Pset_WallCommon", props)
        for j in self.layout.joins:
            a, b = self.wall_entities[j.end_face], self.wall_entities[j.start_face]
            f.create_entity("IfcRelConnectsPathElements", GlobalId=self._tmp_guid(), OwnerHistory=self.history,
                            Description=f"{j.kind} corner", RelatingElement=a, RelatedElement=b,
                            RelatingPriorities=[], RelatedPriorities=[], RelatingConnectionType="ATEND",
                            RelatedConnectionType="ATSTART")

    @staticmethod
    def _tmp_guid():
        return _GUID_PLACEHOLDER  # replaced by the deterministic pass

    def openings(self):
        f, m = self.f, self.model
        margin = float(self.o["opening_margin"])
        types = {}
        for kind in ("door", "window"):
            if not any(o.kind == kind for o in m.openings):
                continue
            if self.v2x3:
                cls = "IfcDoorStyle" if kind == "door" else "IfcWindowStyle"
                ty = self.root(cls, name=f"As-built {kind}")
                ty.OperationType = "NOTDEFINED"
                ty.ConstructionType = "NOTDEFINED"
                ty.ParameterTakesPrecedence = False
                ty.Sizeable = False
            else:
                cls = "IfcDoorType" if kind == "door" else "IfcWindowType"
                ty = self.root(cls, name=f"As-built {kind}")
                ty.PredefinedType = kind.upper()
                if kind == "door":
                    ty.OperationType = "NOTDEFINED"
                else:
                    ty.PartitioningType = "NOTDEFINED"
            types[kind] = (ty, [])
        counters = {"door": 0, "window": 0}
        for plan in self.layout.openings:
            o = m.openings[plan.index]
            counters[o.kind] += 1
            label = f"{o.kind.capitalize()} {counters[o.kind]}"
            primary = None
            for part, (face_id, u0, u1, z0, z1, area) in enumerate(plan.cuts):
                wp, wall = self.wall_plans[face_id], self.wall_entities[face_id]
                w, h, t = u1 - u0, z1 - z0, wp.thickness
                name = f"Opening for {label}" + (f" (part {part + 1})" if part else "")
                op = self.root("IfcOpeningElement", name=name)
                if not self.v2x3:
                    op.PredefinedType = "OPENING"
                else:
                    op.ObjectType = "Opening"
                self.root("IfcRelVoidsElement", RelatingBuildingElement=wall, RelatedOpeningElement=op)
                self.place(op, wall.ObjectPlacement, (u0, 0.0, z0))
                # the void: deeper than the wall on both sides, and past the wall's outline where the
                # opening touches or crosses it, so that no face of the cut is coplanar with a wall face
                e0 = margin if u0 <= 1e-3 else 0.0
                e1 = margin if u1 >= wp.length - 1e-3 else 0.0
                eb = margin if z0 <= 1e-3 else 0.0
                et = margin if z1 >= wp.height - 1e-3 else 0.0
                prof = self.rect(-e0, -eb, w + e0 + e1, h + eb + et)
                # extrusion frame: X along the wall, extrusion along -Y (towards the room), profile Y up
                pos = self.axis3((0.0, t + margin, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
                op.Representation = self.shape([self.body([self.extrude(prof, t + 2 * margin, pos)])])
                if not self.v2x3:
                    self.qto(op, "Qto_OpeningElementBaseQuantities", {"Width": w, "Height": h, "Depth": t,
                                                                      "Area": area, "Volume": area * t})
                if primary is None:
                    primary = (op, wp, w, h, t)
            op, wp, w, h, t = primary
            cls = "IfcDoor" if o.kind == "door" else "IfcWindow"
            el = self.root(cls, name=label)
            el.OverallWidth = float(w)
            el.OverallHeight = float(h)
            if not self.v2x3:
                el.PredefinedType = o.kind.upper()
                if o.kind == "door":
                    el.OperationType = "NOTDEFINED"
                else:
                    el.PartitioningType = "NOTDEFINED"
            el.Description = f"in wall face {plan.wall}"
            self.root("IfcRelFillsElement", RelatingOpeningElement=op, RelatedBuildingElement=el)
            self.fillers[plan.index] = el
            k = self.layout.storey_of(float(np.asarray(o.corners, float)[:, 2].min()))
            self.contain([el], self.storeys[k])
            self.place(el, op.ObjectPlacement)
            el.Representation = self.shape([self.body(self._filling_items(o.kind, w, h, t))])
            qname = "Qto_DoorBaseQuantities" if o.kind == "door" else "Qto_WindowBaseQuantities"
            self.qto(el, qname, {"Width": w, "Height": h, "Area": w * h})
            props = {"Reference": types[o.kind][0].Name}
            if not self.v2x3:
                props["Status"] = "EXISTING"
            self.pset(el, "Pset_DoorCommon" if o.kind == "door" else "Pset_WindowCommon", props)
            types[o.kind][1].append(el)
        for kind, (ty, els) in sorted(types.items()):
            if els:
                self.assign_type(els, ty)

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
            st = self.root("IfcStair", name=f"Stair {s + 1}")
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
            fe = self.root("IfcStairFlight", name=f"Flight {n + 1}")
            if self.v2x3:
                fe.NumberOfRiser = int(fp.risers)
            else:
                fe.NumberOfRisers = int(fp.risers)
                fe.PredefinedType = "STRAIGHT"
            fe.NumberOfTreads = len(fp.treads)
            fe.RiserHeight = float(fp.riser_height)
            parts[fp.stair].append(fe)
            flights.append((fe, fp, k))
        slab_items: dict[int, list] = {}
        by_storey: dict[int, list] = {}
        for sp in lay.slabs:
            lv = m.levels[sp.level_index]
            if sp.role == "tread":
                fe, fp, k = flights[sp.flight]
                slab_items.setdefault(sp.flight, []).extend(self._level_items(lv, sp.bottom, sp.top, k))
                self.level_entity[sp.level_index] = fe
                continue
            k = stairs[sp.stair][1] if sp.role == "landing" else lay.storey_of(sp.top)
            name = "Landing" if sp.role == "landing" else "Floor"
            sl = self.root("IfcSlab", name=f"{name} {sp.top - self.shift[2]:+.3f}")
            sl.PredefinedType = "LANDING" if sp.role == "landing" else "FLOOR"
            self.level_entity[sp.level_index] = sl
            if sp.role == "landing":
                parts[sp.stair].append(sl)
            else:
                by_storey.setdefault(k, []).append(sl)
            # a landing is part of its stair and placed relative to it; a floor relative to its storey
            parent = stairs[sp.stair][0] if sp.role == "landing" else self.storeys[k]
            self.place(sl, parent.ObjectPlacement)
            items = self._level_items(lv, sp.bottom, sp.top, k)
            if items:
                sl.Representation = self.shape([self.body(items)])
            area = abs(level_area(lv))
            perim = sum(float(np.linalg.norm(np.diff(np.vstack([p, p[:1]])[:, :2], axis=0), axis=1).sum())
                        for p in lv.polygons)
            th = sp.top - sp.bottom
            self.qto(sl, "Qto_SlabBaseQuantities", {"Width": th, "Perimeter": perim, "GrossArea": area,
                                                     "NetArea": area, "GrossVolume": area * th,
                                                     "NetVolume": area * th})
            props = {"Reference": "as-built floor"}
            if not self.v2x3:
                props["Status"] = "EXISTING"
            self.pset(sl, "Pset_SlabCommon", props)
        for n, (fe, fp, k) in enumerate(flights):
            items = slab_items.get(n, [])
            self.place(fe, stairs[fp.stair][0].ObjectPlacement)
            if items:
                fe.Representation = self.shape([self.body(items)])
        for s, (st, k) in enumerate(stairs):
            if parts[s]:
                self.aggregate(parts[s], st)
        for k, els in sorted(by_storey.items()):
            self.contain(els, self.storeys[k])

    def coverings(self):
        f, m, lay = self.f, self.model, self.layout
        cov = []
        for cp in lay.coverings:
            lv = m.levels[cp.level_index]
            k = lay.storey_of(cp.bottom)
            c = self.root("IfcCovering", name=f"Ceiling {cp.bottom - self.shift[2]:+.3f}")
            c.PredefinedType = "CEILING"
            self.level_entity[cp.level_index] = c
            self.contain([c], self.storeys[k])
            self.place(c, self.storeys[k].ObjectPlacement)
            items = self._level_items(lv, cp.bottom, cp.top, k)
            if items:
                c.Representation = self.shape([self.body(items)])
            area = abs(level_area(lv))
            self.qto(c, "Qto_CoveringBaseQuantities", {"Width": cp.top - cp.bottom, "GrossArea": area,
                                                        "NetArea": area})
            cov.append(c)
        if cov:
            attr = "RelatedSpace" if self.v2x3 else "RelatingSpace"
            f.create_entity("IfcRelCoversSpaces", GlobalId=self._tmp_guid(), OwnerHistory=self.history,
                            RelatedCoverings=cov, **{attr: self.space_entity})

    def space_boundaries(self):
        """First-level space boundaries (IfcRelSpaceBoundary, PHYSICAL): every face of the interior
        solid related to the element behind it, openings as inner boundaries filled by their door or
        window.  Surfaces are IfcCurveBoundedPlane in the space's coordinates, normals pointing away
        from the space."""
        from pcrecon.export.ifc_layout import _face_frame

        f, m, lay = self.f, self.model, self.layout
        sp = self.space_entity
        step_level, soffit_level, ceiling_slab = lay.step_level or {}, lay.soffit_level or {}, lay.ceiling_slab or {}

        def boundary(element, origin, z, x, outer, inners=(), what=""):
            plane = f.createIfcPlane(self.axis3(origin, z, x))
            surf = f.createIfcCurveBoundedPlane(plane, self.polyline(outer), [self.polyline(h) for h in inners])
            f.create_entity("IfcRelSpaceBoundary", GlobalId=self._tmp_guid(), OwnerHistory=self.history,
                            Name="1stLevel", Description=what, RelatingSpace=sp, RelatedBuildingElement=element,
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
                for cut in plan.cuts:
                    if cut[0] != face.id:
                        continue
                    u0, u1 = max(cut[1] - a0, 0.0), min(cut[2] - a0, length)
                    v0, v1 = max(cut[3], 0.0), min(cut[4], h)
                    if u1 - u0 > 1e-6 and v1 - v0 > 1e-6:
                        rect = [(u0, -v0), (u0, -v1), (u1, -v1), (u1, -v0)]
                        holes.append(rect)
                        fills.append((self.fillers.get(plan.index), rect[::-1]))
            origin = self.storey_rel(start, 0)
            boundary(element, origin, ydir, xdir, [(0.0, 0.0), (length, 0.0), (length, -h), (0.0, -h)], holes,
                     what)
            for filler, rect in fills:
                if filler is not None:
                    boundary(filler, origin, ydir, xdir, rect, (), "opening")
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
                         [to2(hh) for hh in inner], "floor" if down else "ceiling")

    def finish(self, digest: str):
        """Deterministic GlobalIds: uuid5 of the digest and the entity's rank among the IfcRoot
        entities in creation order.  Every root already carries the one shared owner history, and
        every SET attribute was filled from a list in creation order, so the bytes depend only on
        the model and the options."""
        import ifcopenshell.guid

        roots = sorted(self.f.by_type("IfcRoot"), key=lambda e: e.id())
        for rank, e in enumerate(roots):
            e.GlobalId = ifcopenshell.guid.compress(uuid.uuid5(_NAMESPACE, f"{digest}:{rank}").hex)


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
    organization: str = "pcrecon",
    project_name: str = "pcrecon as-built survey",
    site_name: str = "Site",
    building_name: str = "Building",
    space_name: str = "Room",
    slab_thickness: float = 0.2,
    ceiling_thickness: float = 0.05,
    opening_margin: float = 0.05,
    timestamp=None,
    max_riser: float = 0.25,
    tread_max_area: float = 1.5,
    storey_min_height: float = 2.2,
    file_name: str = "model.ifc",
):
    """Build the IFC of ``model`` in memory; same parameters as :func:`write_ifc`.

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
    offset = np.asarray(model.offset, float).reshape(-1)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise IfcError(f"model.offset must be 3 finite numbers, got {model.offset!r}")
    layout = plan_layout(model, wall_thickness=wall_thickness, slab_thickness=slab_thickness,
                         ceiling_thickness=ceiling_thickness, max_riser=max_riser, tread_max_area=tread_max_area,
                         storey_min_height=storey_min_height)
    opts = dict(author=str(author), organization=str(organization), project_name=str(project_name),
                site_name=str(site_name), building_name=str(building_name), space_name=str(space_name),
                opening_margin=float(opening_margin), epoch=_timestamp(timestamp), file_name=str(file_name))
    extra = repr((schema, float(wall_thickness), float(slab_thickness), float(ceiling_thickness),
                  float(opening_margin), float(max_riser), float(tread_max_area), float(storey_min_height),
                  sorted(opts.items())))
    w = _Writer(model, layout, schema, opts)
    w.header_and_owner()
    w.project()
    w.spatial()
    w.georeference()
    w.space()
    w.walls()
    w.openings()
    w.slabs_and_stairs()
    w.coverings()
    w.space_boundaries()
    w.finish(model_digest(model, extra))
    return w.f
