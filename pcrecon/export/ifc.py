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
from pcrecon.export.ifc_kernel import Kernel, epoch, identity, rounded
from pcrecon.export.ifc_keys import ANGLE_SECTOR, AREA_BIN_RATIO, GUID_TOLERANCE, IDENTITY_GRID, KeysMixin  # noqa: F401
from pcrecon.export.ifc_layout import plan_layout
from pcrecon.export.ifc_openings import OpeningsMixin
from pcrecon.export.ifc_plans import Layout, level_area
from pcrecon.export.ifc_roofs import RoofsMixin
from pcrecon.export.ifc_slabs import SlabsMixin
from pcrecon.export.ifc_spaces import SpacesMixin, _inside  # noqa: F401 - _inside: ifc_building
# the header helpers and the styles are importable from here as before (issue 20 moved them)
from pcrecon.export.ifc_spatial import SpatialMixin, check_crs, crs_name, storey_name  # noqa: F401
from pcrecon.export.ifc_styles import _NOT_SURVEYED, _STYLES, StylesMixin  # noqa: F401
from pcrecon.export.ifc_walls import WallsMixin

SCHEMAS = ("IFC4", "IFC2X3")
_FAR = 100.0  # metres: local coordinates beyond this are shifted towards the origin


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


class _Writer(SpatialMixin, SpacesMixin, WallsMixin, OpeningsMixin, SlabsMixin, RoofsMixin, StylesMixin, KeysMixin,
              GeometryMixin):
    """Builds one IFC file; methods are the steps, state is the kernel and the model's frames.

    The steps of each topic are a mixin of their own module: header objects and georeferencing
    (:mod:`~pcrecon.export.ifc_spatial`), the space and its boundaries (:mod:`~pcrecon.export.ifc_spaces`),
    walls (:mod:`~pcrecon.export.ifc_walls`), doors and windows (:mod:`~pcrecon.export.ifc_openings`),
    slabs, stairs and coverings (:mod:`~pcrecon.export.ifc_slabs`), styles and materials
    (:mod:`~pcrecon.export.ifc_styles`), GlobalId keys (:mod:`~pcrecon.export.ifc_keys`), geometry
    (:mod:`~pcrecon.export.ifc_geometry`).
    """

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

    def local(self, p) -> np.ndarray:
        return np.asarray(p, float) - self.shift

    def storey_rel(self, p, k) -> np.ndarray:
        """Local-frame point(s) -> coordinates relative to storey k's placement."""
        return self.local(p) - np.array([0.0, 0.0, self.layout.storeys[k].elevation - self.shift[2]])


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
    w.roof_slabs(slab_thickness)  # (a room under sloped ceilings only)
    w.coverings()
    w.space_boundaries()
    return w.k.finish()
