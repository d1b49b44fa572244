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

Modules: this one scans (:func:`ifc_scene`, :func:`scan_ifc`, :func:`scan_ifc_building`);
:mod:`pcrecon.synth.ifcscan_read` reads and tessellates the model and its spaces,
:mod:`pcrecon.synth.ifcscan_stations` places the stations, :mod:`pcrecon.synth.ifcscan_truth`
derives the building truth.  Every name stays importable from here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter

# (the parts, each importable from here as before the split)
from pcrecon.synth.ifcscan_read import (  # noqa: F401
    _CACHE,
    _FILES,
    IFC_TRUTH,
    SKIP_CLASSES,
    SURVEY_SKIP,
    _ifc_spaces,
    _IfcSpaceGeom,
    _largest,
    _open,
    _outline,
    _shapes,
    _survey_classes,
    _Tessellation,
    mesh_section,
    model_frame,
    tessellate_ifc,
)
from pcrecon.synth.ifcscan_stations import (  # noqa: F401
    _occupancy,
    default_ifc_stations,
    ifc_space_stations,
    stations_around,
)
from pcrecon.synth.ifcscan_truth import (  # noqa: F401
    _poly_of,
    _room_at,
    _station_spaces,
    _storey_at,
    _storey_elevations,
    _truth_openings,
    _truth_rooms,
    _truth_slabs,
    _truth_storeys,
    _truth_walls,
    ifc_as_building,
    ifc_building_truth,
)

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
