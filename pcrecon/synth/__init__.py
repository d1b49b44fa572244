"""Synthetic terrestrial laser scans with exact ground truth.

Quick start
-----------
>>> from pcrecon import synth
>>> scene = synth.office(seed=0)                     # or l_hallway, stairway, georef_room
>>> cloud, gt = synth.scan(scene, seed=0, step_deg=1.0)   # coarse: fast, for tests
>>> synth.write_scan("office.laz", cloud, gt)        # office.laz + office.gt.json

Frames
------
*room frame* (scene frame): where scenes are defined, axis-aligned, small numbers;
stations are given here.  *local frame*: the frame of the returned PointCloud and of
the ground truth, ``local = Rz(rotation) @ room + translation - offset``.  *global*:
``local + offset``; ``offset`` is ``floor(translation)`` for UTM-scale placements, else 0.
``scene.to_local / to_scene`` and ``gt.to_local / to_room`` convert (float64, exact).

Scenes (``pcrecon.synth.scenes``)
---------------------------------
Manhattan interiors: unions of axis-aligned boxes in a *room frame*, walls of
real thickness (20 cm; slabs 25 cm) made by CSG (manifold3d), door and window
openings cut through the walls, closed doors (a leaf recessed 3 cm behind the
wall face: ground truth says wall), clutter standing on the floor (desks,
cabinets 2 cm off a wall, partitions; never touching the ceiling), and a world
outside (ground 12 cm below the floor, buildings 6-30 m away, trees) seen
through the openings.  The room frame is rotated about Z and translated.

* ``office(seed=0)``: two ceiling heights (2.7 / 3.2 m), step in plan, 2 open doors,
  3 windows, 1 closed door, 2 stations, rotated 23.7 deg, at (1250.37, -842.61, 3.2).
* ``l_hallway(seed=0, rooms_behind=False)``: L-shape (12 m + 8 m arms), 6 open doors,
  1 closed door, 1 window, 4 stations; ``rooms_behind=True`` adds offices (kind
  "neighbour") behind the doors, seen through them 0.2-4 m beyond the walls.
* ``stairway(seed=0, n_steps=12)``: lower landing, 12 risers of 17.5 cm, upper landing,
  flat ceiling, 2 doors + 1 window, 3 stations (landings + half-way up).
* ``georef_room(seed=0)``: 5 x 4 x 2.8 m room at (512345.25, 5403210.75, 40.0).
* ``random_room(seed)``: random union of 1-3 boxes (own ceiling heights), 3-6 openings +
  1 closed door, clutter, random rotation/translation; for property tests.
* ``manhattan_scene(boxes, openings, clutter, stations, *, wall_thickness, rotation,
  translation, seed, ...)``: your own; openings from ``door(axis, coord, u0, width,
  height, floor, closed)`` and ``window(axis, coord, u0, width, sill, height, floor)``
  (``axis`` 0: wall plane x = coord, 1: y = coord, in the room frame);
  ``neighbours=[(lo, hi), ...]`` adjacent rooms (``rooms_behind_doors`` makes them).
Every factory takes ``rotation=`` (radians), ``translation=``, ``clutter=``, ``exterior=``;
office / l_hallway / georef_room / manhattan_scene also ``frames=True`` (door and window
frames, kind "frame", 6-12 cm behind the wall face; the ground-truth opening stays the hole)
and ``glass=True`` (window panes, kind "glass", 9 cm behind the wall face, transmittance
0.92: a few pulses return from the pane, most go through).

Scanner (``pcrecon.synth.scanner``; generic, for any triangle scene)
--------------------------------------------------------------------
``simulate(scene, stations=None, settings=ScannerSettings(), seed=0, step_deg=None)``
casts one ray per azimuth/elevation cell (elevation -60..+90 deg) from each station
with Open3D's RaycastingScene; range noise ``sigma = noise_a + noise_b * range``
(2 mm + 0.1 mm/m), mixed pixels at depth jumps (points between foreground and
background along the ray, ``outlier == 1``), optional spurious returns
(``outlier == 2``), max range 80 m, intensity from incidence angle x reflectance,
RGB per object, transparent objects (``SceneObject.transmittance``: a pulse passes
with that probability and goes on to the next surface), optional registration error of stations 2.. (``registration_sigma``,
``registration_angle_sigma``).  Returned attributes: ``intensity`` float32, ``rgb`` (n, 3)
float32, ``scan_index`` int32 (station), ``object_id`` int32 (index into
``scene.objects``; ``scene.kinds()[object_id]`` or ``gt.object_kinds()[...]``
gives "wall", "floor", "ceiling", "reveal", "facade", "door_leaf", "clutter",
"ground", "exterior", "neighbour", "frame", "glass"), ``outlier`` uint8, ``range`` float32.
Build a scene from your own meshes with
``scene_from_meshes([(name, kind, vertices, triangles[, rgb[, reflectance]]), ...],
stations, rotation=, translation=)`` (or :class:`SceneObject` / :class:`Scene`).
Points come back in the scene's *local frame*: ``scene.to_local(p_room)``;
``cloud.offset == scene.offset`` (``floor(translation)`` when UTM-scale, else 0),
so millimetres survive georeferenced placements.

Ground truth (``pcrecon.synth.groundtruth``)
--------------------------------------------
``ground_truth(scene) -> GroundTruth`` (frozen), in the local frame of the cloud:
``corners`` (c, 3) true 3D corners of the interior polyhedron; ``edges`` (e, 2, 3)
wireframe; ``wall_faces`` (``pcrecon.model.WallFace``: rectangles, inward normal,
split along vertical lines); ``openings`` / ``closed_doors`` (``pcrecon.model.Opening``:
kind, wall_id, 4 corners on the room-side wall plane, BL/BR/TR/TL seen from
inside); ``opening_info`` (name, width, height, sill above its floor, ...);
``levels`` (``pcrecon.model.Level``: floor/ceiling elevations + polygons);
``rotation``, ``translation``, ``offset``, ``interior_volume``, ``stations``,
``objects`` (id, name, kind table), ``scan`` (settings), ``corner_visible`` (c,) bool
and ``wall_visible`` (f,) fractions + ``opening_info[i]["visible_fraction"]`` (line of
sight from the stations; clutter may hide a corner).  Helpers:
``to_room / to_local / inside(xyz)``, ``match_corners(found, tol)`` (recall,
precision, rmse), ``nearest_corner_distances``, ``match_openings(found, tol)``
(order-free corner distance, kind errors, closed doors reported as openings count
as false positives),
``surface_points(spacing)`` (for completeness/correctness), ``to_json(path)`` /
``GroundTruth.from_json(text_or_path)`` (versioned JSON).

Scan + write
------------
``scan(scene, stations=None, settings=None, seed=0, step_deg=None, with_normals=False)
-> (PointCloud, GroundTruth)`` (stations in the room frame; default ``scene.stations``;
default step ``scene.default_step_deg`` gives 0.85-1.35 M points, 1-2 deg is right for
tests).  ``write_scan(path, cloud, gt)`` writes LAS/LAZ/PLY via ``pcrecon.io.write`` (or
E57: one scan per station in its own scanner frame with its pose) and
``<stem>.gt.json`` beside it; ``read_scan(path) -> (PointCloud, GroundTruth)``.

IFC (``pcrecon.synth.ifcscan``)
-------------------------------
``scan_ifc(ifc_path, stations=None, step_deg=0.5, seed=0, classes=None, ground=False)
-> (PointCloud, IfcScanInfo)`` tessellates an IFC model in world coordinates
(ifcopenshell.geom, ``use-world-coords``; cached per process) and scans it;
``object_id`` indexes ``info.elements`` (GlobalId, IFC class, name), ``info.classes()``.
Stations: an (k, 3) array in IFC world coordinates, ``"spaces"`` (one per IfcSpace,
1.5 m above its floor), ``"around"`` (four outside), or None (spaces, else around).

Buildings (``pcrecon.synth.building``, issue 18)
-------------------------------------------------
``random_building(seed, storeys=None, rooms=None, corridor=None, stair=None,
drop_station=False) -> BuildingScene`` (``.scene``, ``.truth``): 1-3 storeys of 4-15
rooms off single / double / L corridors, partitions 0.10-0.15 m, exterior walls
0.25-0.50 m, open and closed doors, windows, lowered ceilings, slabs 0.20-0.35 m, a
straight stair in a two-storey shaft, furniture, ground and neighbours outside,
random rotation and UTM offset (ranges: ``building.RANGES``).
``scan_building(bscene, seed=0, step_deg=None, noise=None, stations=True) -> (cloud,
stations_global)``.  ``BuildingTruth`` (storeys, rooms, walls, openings, slabs, stairs;
local frame; ``to_json`` / ``from_json``); ``write_building_scan`` / ``read_building_scan``
(``<stem>.building.json`` beside the cloud).  Scoring: ``pcrecon.building.evaluate.score``.
``TUNING_SEEDS`` (0..19) for development, ``HELD_OUT_SEEDS`` (1000..1009) for reporting only.
IFC: ``ifcscan.scan_ifc_building(path, seed, step_deg) -> (cloud, info, truth)`` and
``ifcscan.ifc_building_truth(path)`` (IfcSpaces as rooms).

Samples: ``python -m pcrecon.synth.samples samples`` (see samples/README.md).
"""

from __future__ import annotations

import os
from pathlib import Path

from pcrecon.errors import InvalidParameter
from pcrecon.synth.groundtruth import GroundTruth, ground_truth
from pcrecon.synth.scanner import CLEAN, MIXED_PIXEL, SPURIOUS, ScannerSettings, simulate
from pcrecon.synth.scene import Scene, SceneObject, scene_from_meshes
from pcrecon.synth.scenes import (
    SCENES,
    ClutterSpec,
    ManhattanSpec,
    OpeningSpec,
    door,
    georef_room,
    l_hallway,
    manhattan_scene,
    office,
    random_room,
    rooms_behind_doors,
    stairway,
    window,
)

__all__ = [
    "CLEAN", "MIXED_PIXEL", "SPURIOUS", "SCENES", "ClutterSpec", "GroundTruth", "ManhattanSpec",
    "OpeningSpec", "Scene", "SceneObject", "ScannerSettings", "door", "georef_room", "ground_truth",
    "gt_path", "l_hallway", "manhattan_scene", "office", "random_room", "read_scan", "rooms_behind_doors", "scan", "scan_ifc",
    "scene_from_meshes", "simulate", "stairway", "window", "write_scan",
]


def scan(scene: Scene, stations=None, settings: ScannerSettings | None = None, seed: int = 0,
         step_deg: float | None = None, progress=None, **kwargs):
    """Scan a Manhattan scene; returns ``(PointCloud, GroundTruth)`` in the same local frame.

    Parameters
    ----------
    scene : Scene
        From a factory or :func:`manhattan_scene`.
    stations : (k, 3) float64, room frame, optional
        Default ``scene.stations``.
    settings : ScannerSettings, optional
    seed : int
        Same seed, same points.
    step_deg : float, optional
        Angular step in degrees (default ``scene.default_step_deg``: 0.3-1.5 M points;
        1.0-2.0 for fast tests).
    kwargs
        Passed to :func:`simulate` (e.g. ``with_normals=True``).
    """
    from dataclasses import replace

    settings = settings or ScannerSettings()
    if step_deg is not None:
        settings = replace(settings, step_deg=step_deg)
    if settings.step_deg is None:
        settings = replace(settings, step_deg=scene.default_step_deg)
    cloud = simulate(scene, stations, settings, seed, progress, **kwargs)
    record = dict(settings.to_dict(), seed=int(seed), points=len(cloud))
    gt = ground_truth(scene if stations is None else scene.with_stations(stations), record)
    return cloud, gt


def gt_path(path: str | os.PathLike) -> Path:
    """``scan.laz`` -> ``scan.gt.json``."""
    p = Path(path)
    return p.with_name(p.stem + ".gt.json")


def write_scan(path: str | os.PathLike, cloud, gt: GroundTruth | None = None, **options) -> Path:
    """Write the cloud (LAS/LAZ/PLY/E57 by extension, atomically) and ``<stem>.gt.json``.

    ``options`` go to :func:`pcrecon.io.write` (e.g. ``scale``), or for ``.e57`` to
    :func:`pcrecon.synth.scanner.write_e57` (one scan per station in its own frame, with its
    pose).  Returns the cloud path.
    """
    from pcrecon import io

    if Path(path).suffix.lower() == ".e57":
        if gt is None:
            raise InvalidParameter("writing E57 needs the ground truth (its stations give the scan poses)")
        from pcrecon.synth.scanner import write_e57

        write_e57(path, cloud, gt.stations, **options)
    else:
        io.write(path, cloud, **options)
    if gt is not None:
        gt.to_json(gt_path(path))
    return Path(path)


def read_scan(path: str | os.PathLike):
    """Read a scan written by :func:`write_scan`: ``(PointCloud, GroundTruth)``."""
    from pcrecon import io

    return io.read(path), GroundTruth.from_json(gt_path(path))


def scan_ifc(*args, **kwargs):
    """Scan an IFC model; see :func:`pcrecon.synth.ifcscan.scan_ifc`."""
    from pcrecon.synth.ifcscan import scan_ifc as _scan_ifc

    return _scan_ifc(*args, **kwargs)
