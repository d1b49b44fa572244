"""Registered multi-station scans of whole buildings, with exact ground truth (issue 18).

:func:`random_building` draws a building from a seed: 1-3 storeys, each a row of
rooms on one or both sides of a corridor (single-loaded, double-loaded, or an L
corridor whose arm turns along one end), partitions and exterior walls of their
own thickness, doors from every room to the corridor (some closed, some extra
doors between neighbouring rooms), windows in the exterior walls, rooms with
their own ceiling heights and some with a lowered part, slabs between the storeys,
a straight stair in a shaft spanning two storeys with its opening in the slab,
furniture against the walls, and a world outside (ground and neighbour blocks)
seen through the windows.  It is built by CSG (manifold3d): one solid block per
building, the room interiors, openings and the stair shaft cut out of it.
:func:`scan_building` scans it from one station per room (one or two per corridor
arm, one at each end of the stair flight) with :func:`pcrecon.synth.scanner.simulate`.

The truth (:class:`BuildingTruth`) is derived from the building's definition, never
from the scan, in the *local* frame of the scanned cloud (global = local +
``cloud.offset``), with the conventions of :mod:`pcrecon.building.model`:
footprints counter-clockwise at the interior faces, wall axes in the middle of
the wall, ``rooms`` = (left, right) of the axis, :data:`OUTSIDE` = -1.

Walls are the cells of the plan that are no room: on the grid of all room-edge
coordinates each non-room cell bounded by rooms (or the outside) on two opposite
sides belongs to the wall run between those two spaces; a junction cell (corner,
T, X) is given to the wall on its -x side, else +x, -y, +y, so the wall bodies tile
the solid walls without gaps or overlaps.  A wall spans its storey from the floor
to the underside of the slab above (the space above a lowered ceiling is not wall).

Parameter ranges (all in :data:`RANGES`, metres unless said)
------------------------------------------------------------
storeys 1-3; rooms per storey 4-15 (corridor and stair not counted); corridor
kinds single / double / L (probabilities in :data:`PROBABILITIES`); corridor width
1.4-2.2; room depth 3.5-6.0 (5.0-6.0 on the stair side); the building's length is set
by its storey with the most rooms at widths 2.8-5.5, so a storey with fewer rooms has
wider ones (never below 2.6 m: rooms are dropped until they fit); partitions
0.10-0.15 (each its own); exterior walls 0.25-0.50 (one per building); clear
storey height 2.7-3.3; slabs 0.20-0.35 (each its own, ground slab and roof
included); room ceiling drop below the slab 0 (60 %) or 0.05-0.30; lowered part
(25 % of rooms) along a side wall, 25-45 % of the room width, 0.25-0.50 lower,
never below 2.25; doors 0.8-1.0 x 2.0-2.1, 20 % of room-corridor doors closed
(a leaf 4 cm thick recessed 3 cm from one face), 20 % of partitions between
rooms get an open door; 1-2 windows per exterior room face, 0.8-2.0 wide,
sill 0.8-1.0, 1.0-1.4 high; furniture 1-3 pieces per room (desks, cabinets,
bookcases 2 cm off a wall, clear of doors); ground 0.3-1.5 below the ground floor;
4-6 neighbour blocks 8-40 m away; rotation 0-2 pi about z; translation
x ~ 500000 + 0..1000, y ~ 5.7e6 + 0..1000, z 20-300 (stored as the cloud offset).
A stair (storeys >= 2, 80 %) replaces the first room of the lower storey's row A
(the same slot in the upper storey): a shaft from the lower floor to the upper
ceiling, a straight flight of 16-19 risers along its long side, a landing at the
upper floor level; the slab opening is the shaft minus the landing.

What is NOT modelled (honestly)
-------------------------------
* only axis-aligned plans (in the building frame; the whole building is rotated):
  no walls at an angle, no curved walls, no columns, no beams, no skirting, no
  door or window frames, no glass unless ``glass=True`` (windows are holes), no
  radiators, no people;
* every storey has the same outline; no split levels, no ramps, no basement;
  one stair at most, straight, no handrail;
* ceilings are flat; a room's parts are boxes; the space above a lowered ceiling
  and inside the walls is solid (never seen);
* no registration error between stations, no moving objects, no reflections
  (the scanner is :mod:`pcrecon.synth.scanner`: range noise, mixed pixels);
* the outside is crude (a flat ground plane and boxes).

Seeds
-----
:data:`TUNING_SEEDS` (0..19) are for developing and tuning methods.
:data:`HELD_OUT_SEEDS` (1000..1009) are for *reporting only*: never look at them
while tuning a method, and report figures on both.

Modules
-------
This module draws, scans and writes (:func:`random_building`, :func:`scan_building`,
:func:`write_building_scan`); the plan is drawn by :mod:`pcrecon.synth.building_plan`, the
solid and its scene objects built by :mod:`pcrecon.synth.building_shell`, the truth derived
by :mod:`pcrecon.synth.building_walls` into the types of :mod:`pcrecon.synth.building_truth`.
Every name stays importable from here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.errors import InvalidParameter

# (the generator's parts, each importable from here as before the split)
from pcrecon.synth.building_plan import (  # noqa: F401
    CORRIDOR_KINDS,
    FURNITURE_WALL_GAP,
    MAX_ROOMS,
    MIN_LOWERED_CEILING,
    MIN_ROOM_WIDTH,
    MIN_ROOMS,
    OPENING_END_CLEARANCE,
    PROBABILITIES,
    RANGES,
    STAIR_LANDING,
    STAIR_MIN_DEPTH,
    STAIR_START,
    STAIR_TREAD,
    _draw_room_counts,
    _draw_stair,
    _drop_a_station,
    _join_stair_shaft,
    _Layout,
    _mm,
    _p,
    _place_stations,
    _storey_plan,
    _u,
)
from pcrecon.synth.building_shell import (  # noqa: F401
    CUT_MARGIN,
    DOOR_LEAF_RECESS,
    DOOR_LEAF_THICKNESS,
    EXTENT,
    GLASS_RECESS,
    GLASS_TRANSMITTANCE,
    _Built,
    _exterior,
)
from pcrecon.synth.building_truth import (  # noqa: F401
    TRUTH_FORMAT,
    TRUTH_VERSION,
    BuildingTruth,
    TruthOpening,
    TruthRoom,
    TruthSlab,
    TruthStair,
    TruthStorey,
    TruthWall,
    truth_surface_distance,
)
from pcrecon.synth.building_walls import MAX_WALL  # noqa: F401

TUNING_SEEDS = tuple(range(20))
HELD_OUT_SEEDS = tuple(range(1000, 1010))

DEFAULT_STEP_DEG = 0.5  # ~1-2 M points for a 7-room storey


# ================================================================== scene
@dataclass(frozen=True, eq=False)
class BuildingScene:
    """A generated building: the triangle ``scene`` (building frame, stations in it) and its ``truth``."""

    scene: object
    truth: BuildingTruth
    seed: int


def random_building(seed: int = 0, *, storeys: int | None = None, rooms: int | Sequence[int] | None = None,
                    corridor: str | None = None, stair: bool | None = None, drop_station: bool = False,
                    furniture: bool = True, exterior: bool = True, glass: bool = False,
                    rotation: float | None = None,
                    translation: Sequence[float] | None = None) -> BuildingScene:
    """Draw a building from ``seed`` (see the module docstring for the ranges).

    Parameters
    ----------
    seed : int
    storeys : int in 1..3, optional
    rooms : int or one int per storey, optional
        Rooms per storey (corridor and stair not counted), 4-15 drawn, 4-30 accepted (fewer
        may fit: rooms narrower than 2.6 m are dropped).
    corridor : {"single", "double", "L"}, optional
    stair : bool, optional
        Default: 80 % of buildings with two storeys or more.
    drop_station : bool
        Remove the station of one room (drawn by the seed; a room with an open door):
        it is seen only through its doorway (``TruthRoom.has_station`` False).
    furniture, exterior : bool
    glass : bool
        A pane in every window (kind "glass", transmittance 0.92, 9 cm behind the room-side
        face): a few pulses return from it, most go through to the outside.
    rotation : radians, optional; translation : (3,), optional
        Placement of the building frame (default random, UTM-scale).
    """
    from pcrecon.synth.scene import Scene

    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidParameter(f"seed must be a non-negative integer, got {seed!r}")
    if corridor is not None and corridor not in CORRIDOR_KINDS:
        raise InvalidParameter(f"corridor must be one of {CORRIDOR_KINDS}, got {corridor!r}")
    rng = np.random.default_rng([int(seed), 18])
    ns, nr = _draw_room_counts(rng, storeys, rooms)
    has_stair = (ns >= 2) and (stair if stair is not None else _p(rng, "stair"))
    lay = _Layout(rng, max(nr), corridor, STAIR_MIN_DEPTH if has_stair else 0.0)
    # storey levels
    H = [_mm(_u(rng, "storey_height")) for _ in range(ns)]
    slab_t = [_mm(_u(rng, "slab")) for _ in range(ns + 1)]  # [ground, s1, ..., roof]
    elev = [0.0]
    for s in range(1, ns):
        elev.append(_mm(elev[-1] + H[s - 1] + slab_t[s]))
    stair_slot = None
    stair_storey = None
    stair_info = None
    if has_stair:
        stair_storey, stair_slot, stair_info = _draw_stair(rng, lay, ns, elev)
    plans = []
    for s in range(ns):
        role = ""
        slot = None
        if has_stair and s == stair_storey:
            slot, role = stair_slot, "lower"
        elif has_stair and s == stair_storey + 1:
            slot, role = stair_slot, "upper"
        plans.append(_storey_plan(rng, lay, nr[s], H[s], slot, role))
    if has_stair:
        _join_stair_shaft(plans, stair_storey, stair_info, H, elev)
    # stations
    srng = np.random.default_rng([int(seed), 18, 1])
    _place_stations(srng, plans, stair_info)
    if drop_station:
        _drop_a_station(srng, plans)
    # placement
    prng = np.random.default_rng([int(seed), 18, 2])
    if rotation is None:
        rotation = float(prng.uniform(0, 2 * np.pi))
    if translation is None:
        translation = (prng.uniform(*RANGES["offset_x"][:2]), prng.uniform(*RANGES["offset_y"][:2]),
                       prng.uniform(*RANGES["offset_z"][:2]))
    build = _Built(lay, plans, H, slab_t, elev, stair_storey, stair_info if has_stair else None)
    objs = build.objects(furniture, glass)
    if exterior:
        objs += _exterior(lay, np.random.default_rng([int(seed), 18, 3]), elev)
    stations = build.stations()
    scene = Scene(tuple(objs), stations, float(rotation), np.asarray(translation, float),
                  f"building-{seed}", None, DEFAULT_STEP_DEG)
    truth = build.truth(scene, dict(seed=int(seed), storeys=ns, rooms=nr, corridor=lay.kind,
                                    stair=bool(has_stair), drop_station=bool(drop_station)))
    return BuildingScene(scene, truth, int(seed))


# ================================================================== scan
def scan_building(bscene: BuildingScene, *, seed: int = 0, step_deg: float | None = None,
                  noise: float | None = None, settings=None, stations: bool = True, progress=None):
    """Scan a generated building from its stations.

    Parameters
    ----------
    bscene : BuildingScene
    seed : int
    step_deg : float, degrees, optional
        Angular step (default :data:`DEFAULT_STEP_DEG`, ~1-2 M points for 7 rooms; 1.5-3 for tests).
    noise : float, metres, optional
        Range noise at zero range (``ScannerSettings.noise_a``; default 2 mm).
    settings : ScannerSettings, optional
    stations : bool
        True: return the station positions (global frame) and keep ``scan_index``;
        False: return None and drop ``scan_index`` (a scan without station positions).

    Returns
    -------
    cloud : PointCloud (local frame, ``offset`` = UTM whole metres)
    stations_global : (k, 3) float64 or None
    """
    from pcrecon.cloud import PointCloud
    from pcrecon.synth.scanner import ScannerSettings, simulate

    settings = settings or ScannerSettings()
    if step_deg is not None:
        settings = replace(settings, step_deg=step_deg)
    if noise is not None:
        settings = replace(settings, noise_a=float(noise))
    cloud = simulate(bscene.scene, settings=settings, seed=seed, progress=progress)
    if not stations:
        attrs = {k: v for k, v in cloud.attributes.items() if k != "scan_index"}
        return PointCloud(cloud.xyz, cloud.offset, attrs, source=cloud.source), None
    return cloud, bscene.truth.global_stations()


def truth_path(path) -> Path:
    """``scan.e57`` -> ``scan.building.json``."""
    p = Path(path)
    return p.with_name(p.stem + ".building.json")


def write_building_scan(path, cloud, truth: BuildingTruth, stations_global: np.ndarray | None = None, **options):
    """Write a building scan (LAS/LAZ/PLY/E57 by extension) and ``<stem>.building.json`` beside it.

    E57: one scan per station with its pose (needs the cloud's ``scan_index``), as a
    registered survey delivers it; other formats via :func:`pcrecon.io.write` (``options``).
    ``stations_global`` defaults to ``truth.global_stations()``.  Returns the cloud path.
    """
    from pcrecon import io

    if Path(path).suffix.lower() == ".e57":
        from pcrecon.synth.scanner import write_e57

        st = truth.global_stations() if stations_global is None else np.asarray(stations_global, float)
        write_e57(path, cloud, st - cloud.offset, **options)
    else:
        io.write(path, cloud, **options)
    truth.to_json(truth_path(path))
    return Path(path)


def read_building_scan(path):
    """``(PointCloud, BuildingTruth)`` written by :func:`write_building_scan`."""
    from pcrecon import io

    return io.read(path), BuildingTruth.from_json(truth_path(path))
