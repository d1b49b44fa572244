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
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.building.model import OUTSIDE
from pcrecon.errors import InvalidParameter

TRUTH_FORMAT = "pcrecon-building-truth"
TRUTH_VERSION = 1

TUNING_SEEDS = tuple(range(20))
HELD_OUT_SEEDS = tuple(range(1000, 1010))

#: every random range of the generator: name -> (low, high, reason)
RANGES = {
    "storeys": (1, 3, "issue 18: one to three storeys"),
    "rooms": (4, 15, "issue 18: storeys of 4-15 rooms off corridors"),
    "corridor_width": (1.4, 2.2, "office corridors"),
    "room_depth": (3.5, 6.0, "office rooms"),
    "room_width": (2.8, 5.5, "office rooms; >= 2.6 after a row is fitted"),
    "partition": (0.10, 0.15, "issue 18: partitions 0.10-0.15 m"),
    "exterior": (0.25, 0.50, "issue 18: exterior walls 0.25-0.50 m"),
    "storey_height": (2.7, 3.3, "clear height floor to slab underside"),
    "slab": (0.20, 0.35, "slab thickness"),
    "ceiling_drop": (0.05, 0.30, "suspended ceiling below the slab (40 % of rooms)"),
    "lowered_fraction": (0.25, 0.45, "share of the room width under a lowered ceiling"),
    "lowered_drop": (0.25, 0.50, "how much lower the lowered part is"),
    "door_width": (0.8, 1.0, "doors"),
    "door_height": (2.0, 2.1, "doors"),
    "window_width": (0.8, 2.0, "windows"),
    "window_sill": (0.8, 1.0, "windows"),
    "window_height": (1.0, 1.4, "windows"),
    "ground_drop": (0.3, 1.5, "ground below the ground floor (seen through windows)"),
    "neighbours": (4, 6, "neighbour blocks around"),
    "station_height": (1.4, 1.7, "tripod height above the floor"),
    "station_jitter": (-0.25, 0.25, "station offset from the room centre"),
    "offset_x": (500000.0, 501000.0, "UTM easting"),
    "offset_y": (5700000.0, 5701000.0, "UTM northing"),
    "offset_z": (20.0, 300.0, "height above the datum"),
    "risers": (16, 19, "risers of the stair flight"),
    "stair_width": (1.0, 1.2, "flight width"),
    "stair_lane": (0.6, 0.9, "free lane beside the flight (the doors are 0.8-1.0 wide)"),
}

#: probabilities: name -> (value, reason)
PROBABILITIES = {
    "corridor_single": (0.35, "single-loaded corridor"),
    "corridor_double": (0.45, "double-loaded corridor"),
    "corridor_l": (0.20, "L corridor"),
    "room_ceiling_drop": (0.40, "rooms with a suspended ceiling below the slab"),
    "room_lowered": (0.25, "rooms with two ceiling heights"),
    "door_closed": (0.20, "room-corridor doors that are closed"),
    "door_between_rooms": (0.20, "partitions between rooms with a door"),
    "second_window": (0.40, "second window in a long exterior face"),
    "stair": (0.80, "a stair in buildings of two storeys or more"),
    "corridor_end_window": (0.5, "window at a corridor end"),
}
CORRIDOR_KINDS = ("single", "double", "L")

DOOR_LEAF_RECESS = 0.03  # closed leaf: its face this far behind one wall face
DOOR_LEAF_THICKNESS = 0.04
GLASS_DEPTH = 0.09  # window pane behind the room-side face (glass=True)
GLASS_TRANSMITTANCE = 0.92  # share of pulses through a pane, as pcrecon.synth.scenes
MIN_ROOMS, MAX_ROOMS = 4, 30  # rooms per storey accepted (4: the least)
MAX_WALL = 0.6  # truth: the thickest wall body (exterior walls are at most 0.50)
MIN_ROOM_WIDTH = 2.6  # a row is refitted until every room is at least this wide
MIN_LOWERED_CEILING = 2.25  # door tops (2.1) + 0.15
OPENING_END_CLEARANCE = 0.3  # opening edge to the wall end
FURNITURE_WALL_GAP = 0.02
CUT_MARGIN = 0.01  # opening cut boxes reach this far into the rooms on both sides
STAIR_MIN_DEPTH = 5.0  # row A depth of a building with a stair (flight + landing fit)
STAIR_START = 0.3  # first riser from the shaft's exterior-side wall
STAIR_LANDING = 1.1  # landing depth at the top (the slab, left whole), doors under and onto it
STAIR_TREAD = 0.27
DEFAULT_STEP_DEG = 0.5  # ~1-2 M points for a 7-room storey
EXTENT = 90.0  # half size of the ground plane


# ================================================================== truth
@dataclass(frozen=True, eq=False)
class TruthStorey:
    """Storey: ``elevation`` = floor level, ``height`` = floor to floor (top: floor to its highest
    ceiling), ``ceiling`` = underside of the slab above (local z), ``rooms`` = room ids."""

    index: int
    name: str
    elevation: float
    height: float
    ceiling: float
    rooms: tuple


@dataclass(frozen=True, eq=False)
class TruthRoom:
    """Room (corridor and stair shaft included).

    ``footprint`` (k, 2) CCW at the interior faces; ``parts`` tuple of ((k, 2) polygon, ceiling z)
    (one part unless the room has a lowered ceiling); ``ceiling`` = highest; ``kind`` in
    {"room", "corridor", "stair"}; ``stations`` (s, 3) local; ``has_station`` False for a room
    seen only through its doorway.
    """

    id: int
    name: str
    storey: int
    kind: str
    footprint: np.ndarray
    floor: float
    ceiling: float
    parts: tuple
    stations: np.ndarray
    has_station: bool

    @property
    def ceilings(self) -> tuple:
        return tuple(sorted({round(z, 9) for _, z in self.parts}))

    @property
    def area(self) -> float:
        from pcrecon.building.model import polygon_area

        return abs(polygon_area(self.footprint))


@dataclass(frozen=True, eq=False)
class TruthWall:
    """Wall run: ``axis`` (2, 2) centre line, ``rooms`` (left, right) of start->end, OUTSIDE = -1."""

    id: int
    storey: int
    axis: np.ndarray
    thickness: float
    bottom: float
    top: float
    rooms: tuple

    @property
    def exterior(self) -> bool:
        return OUTSIDE in self.rooms

    @property
    def scannable(self) -> bool:
        """False when no room is on either side (a foundation wall, IFC truth): no station sees it."""
        return any(r != OUTSIDE for r in self.rooms)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.axis[1] - self.axis[0]))

    def plan_polygon(self) -> np.ndarray:
        """(4, 2) CCW rectangle of the wall body in plan."""
        from pcrecon.building.evaluate import wall_body

        return wall_body(self.axis, self.thickness)


@dataclass(frozen=True, eq=False)
class TruthOpening:
    """Door or window: ``closed`` True for a door with its leaf in; ``rooms`` = the wall's rooms;
    ``centre`` (2,) on the wall axis; ``sill`` local z of the bottom; ``depth`` = wall thickness."""

    id: int
    kind: str
    closed: bool
    wall: int
    storey: int
    rooms: tuple
    centre: np.ndarray
    width: float
    height: float
    sill: float
    depth: float


@dataclass(frozen=True, eq=False)
class TruthSlab:
    """Slab: ``kind`` "floor" (the floor of ``storey``) or "roof"; ``holes`` tuple of (k, 2) polygons."""

    id: int
    storey: int
    kind: str
    footprint: np.ndarray
    bottom: float
    top: float
    holes: tuple = ()

    @property
    def thickness(self) -> float:
        return float(self.top - self.bottom)


@dataclass(frozen=True, eq=False)
class TruthStair:
    """Straight flight from ``storey_from`` to ``storey_to``; ``room`` = the shaft's room id.

    ``start``, ``end`` (2,) plan points of the flight's centre line at the first and last
    riser; ``slab_opening`` (k, 2) CCW; ``risers`` count, ``riser`` height, ``tread`` going.
    """

    room: int
    storey_from: int
    storey_to: int
    footprint: np.ndarray
    slab_opening: np.ndarray
    start: np.ndarray
    end: np.ndarray
    width: float
    risers: int
    riser: float
    tread: float


@dataclass(frozen=True, eq=False)
class BuildingTruth:
    """Exact truth of a generated (or IFC) building, local frame of the cloud.

    ``stations`` (k, 3) local, ``station_rooms`` (k,) room id of each station (-1: none);
    ``offset`` (3,) global offset; ``rotation`` (radians) and ``translation`` place the
    building frame (global = Rz(rotation) @ p + translation); ``source`` what it was made from.
    """

    storeys: tuple
    rooms: tuple
    walls: tuple
    openings: tuple
    slabs: tuple
    stairs: tuple = ()
    stations: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    station_rooms: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: float = 0.0
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""
    parameters: dict = field(default_factory=dict)

    def rooms_of(self, storey: int) -> tuple:
        return tuple(r for r in self.rooms if r.storey == storey)

    def global_stations(self) -> np.ndarray:
        return np.asarray(self.stations, float) + np.asarray(self.offset, float)

    def adjacency(self, closed: bool = True) -> set:
        """{(a, b)} room pairs (a < b, OUTSIDE first) joined by a door (closed ones too unless ``closed=False``)."""
        out = set()
        for o in self.openings:
            if o.kind == "door" and (closed or not o.closed):
                a, b = sorted(o.rooms)
                out.add((a, b))
        return out

    # ---------------------------------------------------------- JSON
    def to_dict(self) -> dict:
        """JSON-able dict (versioned, :data:`TRUTH_FORMAT`)."""
        import dataclasses

        def enc(x):
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, (np.floating, np.integer)):
                return x.item()
            if isinstance(x, (list, tuple)):
                return [enc(v) for v in x]
            if isinstance(x, dict):
                return {str(k): enc(v) for k, v in x.items()}
            return x

        def rec(obj):
            return {f.name: enc(getattr(obj, f.name)) for f in dataclasses.fields(obj)}

        return {"format": TRUTH_FORMAT, "version": TRUTH_VERSION,
                "storeys": [rec(o) for o in self.storeys], "rooms": [rec(o) for o in self.rooms],
                "walls": [rec(o) for o in self.walls], "openings": [rec(o) for o in self.openings],
                "slabs": [rec(o) for o in self.slabs], "stairs": [rec(o) for o in self.stairs],
                "stations": enc(self.stations), "station_rooms": enc(self.station_rooms),
                "offset": enc(self.offset), "rotation": float(self.rotation),
                "translation": enc(self.translation), "source": self.source, "parameters": enc(self.parameters)}

    def to_json(self, path=None) -> str:
        """JSON text; also written atomically to ``path`` when given."""
        import json

        text = json.dumps(self.to_dict(), indent=1)
        if path is not None:
            from pcrecon.io.atomic import atomic_path

            with atomic_path(path) as tmp:
                Path(tmp).write_text(text)
        return text

    @classmethod
    def from_json(cls, text_or_path) -> "BuildingTruth":
        """Read :meth:`to_json` output (text or a path)."""
        import json

        from pcrecon.errors import CorruptFile

        src = "building truth"
        if isinstance(text_or_path, (str, bytes)) and str(text_or_path).lstrip().startswith("{"):
            text = text_or_path
        else:
            src = str(text_or_path)
            text = Path(text_or_path).read_text()
        try:
            d = json.loads(text)
        except ValueError as exc:
            raise CorruptFile(f"{src}: not JSON ({exc})") from None
        if not isinstance(d, dict) or d.get("format") != TRUTH_FORMAT:
            raise CorruptFile(f"{src}: not a pcrecon building truth")
        if int(d.get("version", -1)) > TRUTH_VERSION:
            raise CorruptFile(f"{src}: building truth version {d.get('version')} is newer than {TRUTH_VERSION}")
        a = np.asarray
        try:
            rooms = tuple(TruthRoom(r["id"], r["name"], r["storey"], r["kind"], a(r["footprint"], float),
                                    r["floor"], r["ceiling"],
                                    tuple((a(pp, float), float(z)) for pp, z in r["parts"]),
                                    a(r["stations"], float).reshape(-1, 3), bool(r["has_station"]))
                          for r in d["rooms"])
            return cls(
                tuple(TruthStorey(s["index"], s["name"], s["elevation"], s["height"], s["ceiling"], tuple(s["rooms"]))
                      for s in d["storeys"]),
                rooms,
                tuple(TruthWall(w["id"], w["storey"], a(w["axis"], float), w["thickness"], w["bottom"], w["top"],
                                tuple(w["rooms"])) for w in d["walls"]),
                tuple(TruthOpening(o["id"], o["kind"], bool(o["closed"]), o["wall"], o["storey"], tuple(o["rooms"]),
                                   a(o["centre"], float), o["width"], o["height"], o["sill"], o["depth"])
                      for o in d["openings"]),
                tuple(TruthSlab(s["id"], s["storey"], s["kind"], a(s["footprint"], float), s["bottom"], s["top"],
                                tuple(a(h, float) for h in s["holes"])) for s in d["slabs"]),
                tuple(TruthStair(st["room"], st["storey_from"], st["storey_to"], a(st["footprint"], float),
                                 a(st["slab_opening"], float), a(st["start"], float), a(st["end"], float),
                                 st["width"], st["risers"], st["riser"], st["tread"]) for st in d["stairs"]),
                a(d["stations"], float).reshape(-1, 3), a(d["station_rooms"], np.int64), a(d["offset"], float),
                float(d["rotation"]), a(d["translation"], float), d["source"], d["parameters"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CorruptFile(f"{src}: building truth incomplete ({exc})") from None

    def summary(self) -> dict:
        return {
            "storeys": len(self.storeys), "rooms": len(self.rooms), "walls": len(self.walls),
            "doors": sum(o.kind == "door" for o in self.openings),
            "closed_doors": sum(o.kind == "door" and o.closed for o in self.openings),
            "windows": sum(o.kind == "window" for o in self.openings),
            "slabs": len(self.slabs), "stairs": len(self.stairs), "stations": len(self.stations),
            "rooms_without_station": [r.name for r in self.rooms if not r.has_station],
        }


# ================================================================== plan
@dataclass
class _Room:
    kind: str
    rects: list  # [(x0, y0, x1, y1)]
    ceilings: list  # ceiling height above the storey floor per rect
    row: str = ""
    station: bool = True
    stations: list = field(default_factory=list)  # (x, y, h) in the building frame, h above floor


@dataclass
class _Opening:
    kind: str
    closed: bool
    a: int  # room index (storey-local) or OUTSIDE
    b: int
    axis: int  # 0: wall plane normal along x (wall runs along y); 1: normal along y
    lo: float  # the wall band across (coordinate range of the wall thickness)
    hi: float
    u0: float
    u1: float
    z0: float  # above the storey floor
    z1: float
    leaf_side: int = 0  # +1 / -1: the leaf is recessed from the hi / lo face


@dataclass
class _StoreyPlan:
    rooms: list
    openings: list
    furniture: list  # (lo (3,), hi (3,)) above the storey floor, kind name


def _u(rng, name):
    lo, hi, _ = RANGES[name]
    return float(rng.uniform(lo, hi))


def _i(rng, name):
    lo, hi, _ = RANGES[name]
    return int(rng.integers(lo, hi + 1))


def _p(rng, name):
    return bool(rng.random() < PROBABILITIES[name][0])


def _mm(x: float) -> float:
    return round(float(x), 3)


def _fit_row(rng, n: int, length: float, parts: list) -> list | None:
    """Widths of n rooms and n-1 partitions filling ``length``; None if rooms would be too narrow."""
    if n <= 0:
        return []
    t = [_mm(_u(rng, "partition")) for _ in range(n - 1)]
    free = length - sum(t)
    r = rng.uniform(0.75, 1.25, n)
    w = free * r / r.sum()
    w = np.round(w, 3)
    w[-1] = _mm(free - w[:-1].sum())
    if w.min() < MIN_ROOM_WIDTH:
        return None
    parts.append(t)
    return list(w)


class _Layout:
    """Building-wide dimensions shared by every storey."""

    def __init__(self, rng, n_rooms: int, kind: str | None, min_depth: float = 0.0):
        self.kind = kind or CORRIDOR_KINDS[int(rng.choice(3, p=[PROBABILITIES[f"corridor_{k.lower()}"][0]
                                                                   for k in CORRIDOR_KINDS]))]
        self.te = _mm(_u(rng, "exterior"))
        self.wc = _mm(_u(rng, "corridor_width"))
        self.dA = _mm(max(_u(rng, "room_depth"), min_depth + rng.uniform(0, 0.8)))
        self.dB = _mm(_u(rng, "room_depth")) if self.kind != "single" else 0.0
        self.tA = _mm(_u(rng, "partition"))
        self.tB = _mm(_u(rng, "partition")) if self.kind != "single" else 0.0
        nA = n_rooms if self.kind == "single" else int(np.ceil(n_rooms / 2))
        w = [rng.uniform(*RANGES["room_width"][:2]) for _ in range(nA)]
        self.L = _mm(sum(w) + 0.125 * (nA - 1))
        # y bands
        self.yc0 = self.dA + self.tA
        self.yc1 = self.yc0 + self.wc
        self.yB0 = self.yc1 + self.tB
        self.Y = self.yB0 + self.dB if self.kind != "single" else self.yc1
        self.xB1 = self.L - self.wc - self.tB if self.kind == "L" else self.L  # row B end (L: arm beyond)

    def corridor_rects(self):
        r = [(0.0, self.yc0, self.L, self.yc1)]
        if self.kind == "L":
            r.append((self.L - self.wc, self.yc1, self.L, self.Y))
        return r


def _storey_plan(rng, lay: _Layout, n_rooms: int, H: float, stair_slot: tuple | None,
                 stair_role: str) -> _StoreyPlan:
    """Rooms, openings and furniture of one storey (building frame, z above the storey floor)."""
    xA0, wA, wB, tA, tB = _fit_rows(rng, lay, n_rooms, stair_slot)
    rooms = _storey_rooms(rng, lay, H, stair_slot, xA0, wA, wB, tA, tB)
    ops: list[_Opening] = []
    _storey_doors(rng, lay, rooms, ops, H)
    _storey_windows(rng, lay, rooms, ops, H)
    furniture = _furniture(rng, rooms, ops)
    return _StoreyPlan(rooms, ops, furniture)


def _fit_rows(rng, lay: _Layout, n_rooms: int, stair_slot: tuple | None):
    """Room widths of rows A and B and the partitions between them, ``(xA0, wA, wB, tA, tB)``
    (xA0: where row A starts); a room less per row until they fit."""
    nA = n_rooms if lay.kind == "single" else int(np.ceil(n_rooms / 2))
    nB = n_rooms - nA
    for _ in range(50):
        parts: list = []
        xA0 = 0.0
        if stair_slot is not None:
            xA0 = stair_slot[1]  # row A starts after the shaft and its partition
        wA = _fit_row(rng, nA, lay.L - xA0, parts)
        wB = _fit_row(rng, nB, lay.xB1, parts) if nB else []
        if wA is not None and wB is not None:
            break
        if nB > 1 and rng.random() < 0.5:
            nB -= 1
        elif nA > 1:
            nA -= 1
    else:
        raise InvalidParameter("could not fit the rooms of a storey")
    tA = parts[0]
    tB = parts[1] if nB else []
    return xA0, wA, wB, tA, tB


def _room_ceiling(rng, H: float) -> float:
    """A room's ceiling height: the storey's, or dropped (suspended ceiling)."""
    return H - (_u(rng, "ceiling_drop") if _p(rng, "room_ceiling_drop") else 0.0)


def _storey_rooms(rng, lay: _Layout, H: float, stair_slot, xA0, wA, wB, tA, tB) -> list[_Room]:
    """The stair shaft (first), the rooms of rows A and B (some with a lowered part), the corridor (last)."""
    rooms: list[_Room] = []
    corr_c = _room_ceiling(rng, H)
    corr = _Room("corridor", lay.corridor_rects(), [_mm(corr_c)] * len(lay.corridor_rects()))
    if stair_slot is not None:
        x0, x1 = 0.0, stair_slot[0]
        shaft = _Room("stair", [(x0, 0.0, x1, lay.dA)], [H], row="A")
        rooms.append(shaft)
    rowA, x = [], xA0
    for i, w in enumerate(wA):
        rowA.append((x, 0.0, _mm(x + w), lay.dA))
        x = _mm(x + w + (tA[i] if i < len(tA) else 0))
    rowB, x = [], 0.0
    for i, w in enumerate(wB):
        rowB.append((x, lay.yB0, _mm(x + w), lay.Y))
        x = _mm(x + w + (tB[i] if i < len(tB) else 0))
    for row, rects in (("A", rowA), ("B", rowB)):
        for r in rects:
            c = _mm(_room_ceiling(rng, H))
            if _p(rng, "room_lowered") and c - RANGES["lowered_drop"][1] >= MIN_LOWERED_CEILING:
                f = _u(rng, "lowered_fraction")
                cut = _mm(r[0] + f * (r[2] - r[0]))
                low = _mm(c - _u(rng, "lowered_drop"))
                rooms.append(_Room("room", [(r[0], r[1], cut, r[3]), (cut, r[1], r[2], r[3])], [low, c], row=row))
            else:
                rooms.append(_Room("room", [r], [c], row=row))
    rooms.append(corr)
    return rooms


def _min_ceiling(rooms, k: int, H: float) -> float:
    return min(rooms[k].ceilings) if k != OUTSIDE else H


def _door(rng, ops, rooms, H, a, b, axis, lo, hi, u_lo, u_hi, closed=False) -> bool:
    """Add a door between rooms a and b in the wall ``lo..hi`` across ``axis``, somewhere in
    ``u_lo..u_hi``; False when the wall is too short for it."""
    w = _mm(_u(rng, "door_width"))
    if u_hi - u_lo < w + 2 * OPENING_END_CLEARANCE:
        return False
    lo_u = u_lo + OPENING_END_CLEARANCE
    u0 = _mm(rng.uniform(lo_u, max(lo_u, u_hi - OPENING_END_CLEARANCE - w)))
    h = _mm(min(_u(rng, "door_height"), _min_ceiling(rooms, a, H) - 0.15, _min_ceiling(rooms, b, H) - 0.15))
    ops.append(_Opening("door", closed, a, b, axis, lo, hi, u0, _mm(u0 + w), 0.0, h,
                        leaf_side=int(rng.choice([-1, 1]))))
    return True


def _storey_doors(rng, lay: _Layout, rooms, ops, H: float) -> None:
    """Doors from every room to the corridor (the last room), then between neighbours of a row."""
    ic = len(rooms) - 1
    # doors to the corridor
    for k, rm in enumerate(rooms):
        if rm.kind == "corridor":
            continue
        x0 = min(r[0] for r in rm.rects)
        x1 = max(r[2] for r in rm.rects)
        if rm.kind == "stair":  # lower storey: under the landing; upper storey: onto the landing
            _door(rng, ops, rooms, H, k, ic, 1, lay.dA, lay.yc0, x0 + 0.0, x1)
            continue
        if rm.row == "A":
            _door(rng, ops, rooms, H, k, ic, 1, lay.dA, lay.yc0, x0, x1, closed=_p(rng, "door_closed"))
        else:
            _door(rng, ops, rooms, H, k, ic, 1, lay.yc1, lay.yB0, x0, min(x1, lay.xB1),
                  closed=_p(rng, "door_closed"))
    # doors between neighbouring rooms of a row
    for row in ("A", "B"):
        idx = [k for k, rm in enumerate(rooms) if rm.row == row and rm.kind == "room"]
        for i in range(len(idx) - 1):
            if _p(rng, "door_between_rooms"):
                a, b = idx[i], idx[i + 1]
                xa = max(r[2] for r in rooms[a].rects)
                xb = min(r[0] for r in rooms[b].rects)
                y0, y1 = rooms[a].rects[0][1], rooms[a].rects[0][3]
                _door(rng, ops, rooms, H, a, b, 0, xa, xb, y0, y1)


def _windows(rng, ops, rooms, H, k, axis, lo, hi, u_lo, u_hi, n_max=2) -> None:
    """One (or, on a face over 4 m, maybe two) windows of room k in the exterior wall ``lo..hi``."""
    n = 1 + (n_max > 1 and u_hi - u_lo > 4.0 and _p(rng, "second_window"))
    seg = (u_hi - u_lo) / n
    for j in range(n):
        a0, a1 = u_lo + j * seg, u_lo + (j + 1) * seg
        w = np.floor(1000 * min(_u(rng, "window_width"), a1 - a0 - 2 * OPENING_END_CLEARANCE)) / 1000
        if w < 0.6:
            continue
        lo_u = a0 + OPENING_END_CLEARANCE
        u0 = np.ceil(1000 * rng.uniform(lo_u, max(lo_u, a1 - OPENING_END_CLEARANCE - w))) / 1000
        u0 = min(u0, np.floor(1000 * (a1 - OPENING_END_CLEARANCE - w)) / 1000)
        sill = _mm(_u(rng, "window_sill"))
        top = _mm(min(sill + _u(rng, "window_height"), _min_ceiling(rooms, k, H) - 0.15))
        ops.append(_Opening("window", False, k, OUTSIDE, axis, lo, hi, u0, _mm(u0 + w), sill, top))


def _storey_windows(rng, lay: _Layout, rooms, ops, H: float) -> None:
    """Windows in the exterior faces of rooms (row A: y = 0 side; row B: y = Y side; the end
    rooms: x sides) and maybe at the corridor's ends."""
    te = lay.te
    for k, rm in enumerate(rooms):
        if rm.kind == "stair":
            continue
        if rm.kind == "corridor":
            for side in (0, 1):
                if _p(rng, "corridor_end_window"):
                    if side == 0:
                        _windows(rng, ops, rooms, H, k, 0, -te, 0.0, lay.yc0, lay.yc1, 1)
                    else:
                        _windows(rng, ops, rooms, H, k, 0, lay.L, lay.L + te, lay.yc0, lay.yc1, 1)
            continue
        x0 = min(r[0] for r in rm.rects)
        x1 = max(r[2] for r in rm.rects)
        if rm.row == "A":
            _windows(rng, ops, rooms, H, k, 1, -te, 0.0, x0, x1)
        else:
            _windows(rng, ops, rooms, H, k, 1, lay.Y, lay.Y + te, x0, x1)
        if x0 == 0.0:
            y0, y1 = rm.rects[0][1], rm.rects[0][3]
            _windows(rng, ops, rooms, H, k, 0, -te, 0.0, y0, y1, 1)
        if x1 == lay.L:
            y0, y1 = rm.rects[0][1], rm.rects[0][3]
            _windows(rng, ops, rooms, H, k, 0, lay.L, lay.L + te, y0, y1, 1)

_FURNITURE = {  # kind: (depth, (width lo, hi), height)
    "desk": (0.8, (1.2, 1.8), 0.75),
    "cabinet": (0.5, (0.8, 1.2), 1.2),
    "bookcase": (0.35, (0.8, 1.6), 2.0),
}


def _furniture(rng, rooms, ops) -> list:
    out = []
    for k, rm in enumerate(rooms):
        if rm.kind != "room":
            continue
        x0 = min(r[0] for r in rm.rects)
        x1 = max(r[2] for r in rm.rects)
        y0, y1 = rm.rects[0][1], rm.rects[0][3]
        low = min(rm.ceilings)
        # keep-out: door swings (1.0 m in front of every door of the room) and windows below 0.9 m
        keep = []
        for o in ops:
            if k not in (o.a, o.b):
                continue
            if o.axis == 1:
                keep.append((o.u0 - 0.1, o.lo - 1.0, o.u1 + 0.1, o.hi + 1.0))
            else:
                keep.append((o.lo - 1.0, o.u0 - 0.1, o.hi + 1.0, o.u1 + 0.1))
        placed = []
        for _ in range(int(rng.integers(1, 4))):
            for _try in range(20):
                kind = str(rng.choice(list(_FURNITURE)))
                d, (wl, wh), h = _FURNITURE[kind]
                if h > low - 0.2:
                    continue
                w = float(rng.uniform(wl, wh))
                side = int(rng.integers(4))
                g = FURNITURE_WALL_GAP
                if side in (0, 1):  # along y = y0 / y1
                    if x1 - x0 < w + 0.2:
                        continue
                    u = rng.uniform(x0 + 0.1, x1 - 0.1 - w)
                    b = (u, y0 + g, u + w, y0 + g + d) if side == 0 else (u, y1 - g - d, u + w, y1 - g)
                else:
                    if y1 - y0 < w + 0.2:
                        continue
                    u = rng.uniform(y0 + 0.1, y1 - 0.1 - w)
                    b = (x0 + g, u, x0 + g + d, u + w) if side == 2 else (x1 - g - d, u, x1 - g, u + w)
                if any(b[0] < q[2] and b[2] > q[0] and b[1] < q[3] and b[3] > q[1] for q in keep + placed):
                    continue
                placed.append(b)
                out.append((k, kind, (b[0], b[1], 0.0), (b[2], b[3], h)))
                break
    return out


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


def _draw_room_counts(rng, storeys, rooms) -> tuple[int, list[int]]:
    """Number of storeys and rooms per storey (drawn where not given), validated."""
    ns = storeys if storeys is not None else _i(rng, "storeys")
    if not 1 <= ns <= 3:
        raise InvalidParameter(f"storeys must be 1..3, got {ns}")
    if rooms is None:
        nr = [_i(rng, "rooms") for _ in range(ns)]
    elif np.ndim(rooms) == 0:
        nr = [int(rooms)] * ns
    else:
        nr = [int(r) for r in rooms]
    if len(nr) != ns or min(nr) < MIN_ROOMS or max(nr) > MAX_ROOMS:
        raise InvalidParameter(f"rooms must be {MIN_ROOMS}..{MAX_ROOMS} per storey, one value per storey, "
                               f"got {rooms!r}")
    return ns, nr


def _draw_stair(rng, lay: _Layout, ns: int, elev: list) -> tuple[int, tuple, dict]:
    """The storey the stair starts from, the x range ``(shaft end, partition end)`` of its shaft
    at the start of row A, and its flight (risers, riser, tread, width, landing_y)."""
    stair_storey = int(rng.integers(0, ns - 1))
    rise = elev[stair_storey + 1] - elev[stair_storey]
    n_r = _i(rng, "risers")
    tread = min(STAIR_TREAD, (lay.dA - STAIR_START - STAIR_LANDING) / (n_r - 1))
    sw = _mm(_u(rng, "stair_width"))
    x_shaft = _mm(sw + _u(rng, "stair_lane"))
    stair_slot = (x_shaft, _mm(x_shaft + _mm(_u(rng, "partition"))))
    stair_info = dict(risers=n_r, riser=rise / n_r, tread=tread, width=sw,
                      landing_y=STAIR_START + (n_r - 1) * tread)
    return stair_storey, stair_slot, stair_info


def _join_stair_shaft(plans, stair_storey: int, stair_info: dict, H: list, elev: list) -> None:
    """The shaft spans both storeys: over the flight (the slab opening) the lower storey's
    stair room goes up to the upper ceiling; the slab over the landing is left whole."""
    low = plans[stair_storey].rooms[0]
    x0, y0, x1, y1 = low.rects[0]
    low.rects = [low.rects[0], (x0, y0, x1, _mm(stair_info["landing_y"]))]
    low.ceilings = [H[stair_storey], _mm(elev[stair_storey + 1] - elev[stair_storey] + H[stair_storey + 1])]
    plans[stair_storey + 1].rooms[0].kind = "stair_upper"  # the same room, above the slab


def _place_stations(srng, plans, stair_info: dict | None) -> None:
    """A station per room (jittered about its middle), one or two per corridor arm, one in the
    stair's lane beside the flight."""
    for s, pl in enumerate(plans):
        for rm in pl.rooms:
            if rm.kind == "stair_upper":
                continue
            if rm.kind == "corridor":
                arms = [rm.rects[0]] + ([(rm.rects[1][0], rm.rects[1][1] + 0.6, rm.rects[1][2], rm.rects[1][3])]
                                         if len(rm.rects) > 1 else [])
                for j, (x0, y0, x1, y1) in enumerate(arms):
                    k = 1 if (x1 - x0 < 12 and y1 - y0 < 12) else 2
                    for i in range(k):
                        if x1 - x0 >= y1 - y0:
                            p = (x0 + (x1 - x0) * (i + 0.5) / k, 0.5 * (y0 + y1))
                        else:
                            p = (0.5 * (x0 + x1), y0 + (y1 - y0) * (i + 0.5) / k)
                        rm.stations.append((p[0], p[1], _u(srng, "station_height")))
                continue
            x0 = min(r[0] for r in rm.rects)
            x1 = max(r[2] for r in rm.rects)
            y0, y1 = rm.rects[0][1], rm.rects[0][3]
            if rm.kind == "stair":
                # in the lane beside the flight, half-way along it (the second one is on the landing)
                xl = 0.5 * (x0 + stair_info["width"] + x1)
                rm.stations.append((xl, 0.5 * (y0 + stair_info["landing_y"]), 1.5))
                continue
            j = srng.uniform(*RANGES["station_jitter"][:2], 2)
            rm.stations.append((0.5 * (x0 + x1) + j[0], 0.5 * (y0 + y1) + j[1], _u(srng, "station_height")))


def _drop_a_station(srng, plans) -> None:
    """Remove the station of one room with an open door (drawn)."""
    cands = [(s, k) for s, pl in enumerate(plans) for k, rm in enumerate(pl.rooms)
             if rm.kind == "room" and any(o.kind == "door" and not o.closed and k in (o.a, o.b)
                                          for o in pl.openings)]
    if cands:
        s, k = cands[int(srng.integers(len(cands)))]
        plans[s].rooms[k].stations = []
        plans[s].rooms[k].station = False

def _exterior(lay: _Layout, rng, elev) -> list:
    from pcrecon.geometry.meshes import box_mesh, quad_mesh
    from pcrecon.synth.scene import SceneObject

    zg = -_u(rng, "ground_drop")
    c = np.array([lay.L / 2, lay.Y / 2])
    e = EXTENT
    v, t = quad_mesh(np.array([[c[0] - e, c[1] - e, zg], [c[0] + e, c[1] - e, zg],
                               [c[0] + e, c[1] + e, zg], [c[0] - e, c[1] + e, zg]]))
    objs = [SceneObject("ground", "ground", v, t, (0.42, 0.46, 0.33), 0.35)]
    lo = np.array([-lay.te, -lay.te]) - 8.0
    hi = np.array([lay.L + lay.te, lay.Y + lay.te]) + 8.0
    placed = [(lo, hi)]
    n = _i(rng, "neighbours")
    k = 0
    for _ in range(200):
        if k >= n:
            break
        size = rng.uniform([5, 5, 4], [20, 14, 25])
        ang = rng.uniform(0, 2 * np.pi)
        dist = rng.uniform(8, 40) + 0.5 * float(np.linalg.norm(hi - lo))
        ctr = c + dist * np.array([np.cos(ang), np.sin(ang)])
        a, b = ctr - size[:2] / 2, ctr + size[:2] / 2
        if not all(np.any(b < pl - 1) or np.any(a > ph + 1) for pl, ph in placed):
            continue
        placed.append((a, b))
        v, t = box_mesh([a[0], a[1], zg - 0.5], [b[0], b[1], zg + size[2]])
        objs.append(SceneObject(f"exterior:block:{k}", "exterior", v, t, tuple(rng.uniform(0.5, 0.8, 3)), 0.5))
        k += 1
    return objs


class _Built:
    """Geometry of a drawn building in its frame: CSG, scene objects and truth."""

    def __init__(self, lay, plans, H, slab_t, elev, stair_storey, stair_info):
        self.lay, self.plans, self.H, self.slab_t, self.elev = lay, plans, H, slab_t, elev
        self.stair_storey, self.stair_info = stair_storey, stair_info
        self.ns = len(plans)
        self.z_bottom = -slab_t[0]
        self.z_top = elev[-1] + H[-1] + slab_t[-1]
        # storey-local room index -> global room id (stair_upper rooms map to the lower stair room)
        self.ids = []
        n = 0
        for s, pl in enumerate(plans):
            m = {}
            for k, rm in enumerate(pl.rooms):
                if rm.kind == "stair_upper":
                    continue
                m[k] = n
                n += 1
            self.ids.append(m)
        if stair_storey is not None:
            self.ids[stair_storey + 1][0] = self.ids[stair_storey][0]

    # ---------------------------------------------------------- boxes
    def room_boxes(self):
        out = []
        for s, pl in enumerate(self.plans):
            e = self.elev[s]
            for rm in pl.rooms:
                for (x0, y0, x1, y1), c in zip(rm.rects, rm.ceilings):
                    out.append(((x0, y0, e), (x1, y1, e + c)))
        return out

    def opening_boxes(self):
        out = []
        for s, pl in enumerate(self.plans):
            e = self.elev[s]
            for o in pl.openings:
                if o.axis == 1:
                    lo = (o.u0, o.lo - CUT_MARGIN, e + o.z0)
                    hi = (o.u1, o.hi + CUT_MARGIN, e + o.z1)
                else:
                    lo = (o.lo - CUT_MARGIN, o.u0, e + o.z0)
                    hi = (o.hi + CUT_MARGIN, o.u1, e + o.z1)
                out.append((s, o, lo, hi))
        return out

    def step_boxes(self):
        """Stair steps (solid, added to the scene) and the top landing, building frame."""
        if self.stair_info is None:
            return []
        s = self.stair_storey
        e0 = self.elev[s]
        rm = self.plans[s].rooms[0]
        x0, y0, x1, y1 = rm.rects[0]
        si = self.stair_info
        w, n, r, tr = si["width"], si["risers"], si["riser"], si["tread"]
        xa, xb = x0, x0 + w
        out = []
        ys = y0 + STAIR_START
        for i in range(n - 1):
            out.append(((xa, ys + i * tr, e0), (xb, ys + (i + 1) * tr, e0 + (i + 1) * r)))
        return out

    def stair_landing_y(self):
        return self.stair_info["landing_y"]

    # ---------------------------------------------------------- scene
    def objects(self, furniture: bool, glass: bool = False) -> list:
        from pcrecon.geometry.meshes import box_mesh, quad_mesh
        from pcrecon.synth.scene import SceneObject, manifold_boxes, manifold_to_mesh

        lay = self.lay
        block = manifold_boxes([((-lay.te, -lay.te, self.z_bottom), (lay.L + lay.te, lay.Y + lay.te, self.z_top))])
        ob = self.opening_boxes()
        voids = manifold_boxes(self.room_boxes() + [(lo, hi) for _, _, lo, hi in ob])
        shell = block - voids
        steps = self.step_boxes()
        if steps:
            shell = shell + manifold_boxes(steps)
        v, t = manifold_to_mesh(shell)
        p = v[t]
        cen = p.mean(axis=1)
        nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-300
        kind = np.where(nrm[:, 2] > 0.9, "floor", np.where(nrm[:, 2] < -0.9, "ceiling", "wall")).astype(object)
        eps = 1e-6
        outer = ((np.abs(cen[:, 0] + lay.te) < eps) | (np.abs(cen[:, 0] - lay.L - lay.te) < eps)
                 | (np.abs(cen[:, 1] + lay.te) < eps) | (np.abs(cen[:, 1] - lay.Y - lay.te) < eps)
                 | (np.abs(cen[:, 2] - self.z_bottom) < eps) | (np.abs(cen[:, 2] - self.z_top) < eps))
        rev = np.zeros(len(t), bool)
        for _, _, lo, hi in ob:
            rev |= np.all((cen >= np.asarray(lo) - eps) & (cen <= np.asarray(hi) + eps), axis=1)
        kind[rev] = "reveal"
        kind[outer] = "facade"
        if steps:
            st = np.zeros(len(t), bool)
            for lo, hi in steps:
                st |= np.all((cen >= np.asarray(lo) - eps) & (cen <= np.asarray(hi) + eps), axis=1)
            kind[st & (kind != "facade")] = "stair"
        rgb = {"floor": (0.55, 0.5, 0.45), "ceiling": (0.92, 0.92, 0.9), "wall": (0.85, 0.84, 0.8),
               "reveal": (0.8, 0.8, 0.78), "facade": (0.7, 0.65, 0.6), "stair": (0.5, 0.5, 0.5)}
        objs = []
        for k in ("wall", "floor", "ceiling", "reveal", "stair", "facade"):
            sel = kind == k
            if not sel.any():
                continue
            used, inv = np.unique(t[sel].ravel(), return_inverse=True)
            objs.append(SceneObject(f"shell:{k}", k, v[used], inv.reshape(-1, 3), rgb[k], 0.6))
        # closed door leaves
        for s, o, lo, hi in ob:
            if not o.closed:
                continue
            lo, hi = np.array(lo), np.array(hi)
            a = 1 if o.axis == 1 else 0  # the axis across the wall
            if o.leaf_side > 0:
                hi[a] = o.hi - DOOR_LEAF_RECESS
                lo[a] = hi[a] - DOOR_LEAF_THICKNESS
            else:
                lo[a] = o.lo + DOOR_LEAF_RECESS
                hi[a] = lo[a] + DOOR_LEAF_THICKNESS
            vv, tt = box_mesh(lo, hi)
            objs.append(SceneObject(f"door_leaf:{s}:{o.a}:{o.b}:{o.u0}", "door_leaf", vv, tt, (0.6, 0.42, 0.28), 0.5))
        if glass:
            centre = (0.5 * lay.L, 0.5 * lay.Y)
            for s, o, lo, hi in ob:
                if o.kind != "window":
                    continue
                a = 1 if o.axis == 1 else 0  # the axis across the wall
                inner = o.lo if abs(o.lo - centre[a]) < abs(o.hi - centre[a]) else o.hi
                c = inner + (GLASS_DEPTH if inner == o.lo else -GLASS_DEPTH)
                e = self.elev[s]
                if a == 1:
                    q = [[o.u0, c, e + o.z0], [o.u1, c, e + o.z0], [o.u1, c, e + o.z1], [o.u0, c, e + o.z1]]
                else:
                    q = [[c, o.u0, e + o.z0], [c, o.u1, e + o.z0], [c, o.u1, e + o.z1], [c, o.u0, e + o.z1]]
                vv, tt = quad_mesh(np.array(q))
                objs.append(SceneObject(f"glass:{s}:{o.a}:{o.axis}:{o.u0}", "glass", vv, tt, (0.6, 0.75, 0.8), 0.3,
                                        GLASS_TRANSMITTANCE))
        if furniture:
            for s, pl in enumerate(self.plans):
                e = self.elev[s]
                for i, (k, kind_, lo, hi) in enumerate(pl.furniture):
                    vv, tt = box_mesh((lo[0], lo[1], e + lo[2]), (hi[0], hi[1], e + hi[2]))
                    objs.append(SceneObject(f"clutter:{kind_}:{s}:{i}", "clutter", vv, tt, (0.45, 0.35, 0.3), 0.5))
        return objs

    def stations(self) -> np.ndarray:
        out = []
        for s, pl in enumerate(self.plans):
            for rm in pl.rooms:
                for x, y, h in rm.stations:
                    out.append((x, y, self.elev[s] + h))
        if self.stair_info is not None:
            # a second station on the stair's top landing
            s = self.stair_storey
            x0, y0, x1, y1 = self.plans[s].rooms[0].rects[0]
            out.append((0.5 * (x0 + x1), 0.5 * (self.stair_landing_y() + y1), self.elev[s + 1] + 1.5))
        return np.asarray(out, float).reshape(-1, 3)

    def station_rooms(self) -> list:
        out = []
        for s, pl in enumerate(self.plans):
            for k, rm in enumerate(pl.rooms):
                out += [self.ids[s][k]] * len(rm.stations)
        if self.stair_info is not None:
            out.append(self.ids[self.stair_storey][0])
        return out

    # ---------------------------------------------------------- truth
    def walls(self):
        """Wall runs per storey in the building frame: (storey, axis (2,2), thickness, (left, right))."""
        lay = self.lay
        out = []
        for s, pl in enumerate(self.plans):
            rects = []
            for k, rm in enumerate(pl.rooms):
                for r in rm.rects:
                    rects.append((self.ids[s][k], r))
            xs = sorted({-lay.te, lay.L + lay.te} | {r[0] for _, r in rects} | {r[2] for _, r in rects})
            ys = sorted({-lay.te, lay.Y + lay.te} | {r[1] for _, r in rects} | {r[3] for _, r in rects})
            xs, ys = np.array(xs), np.array(ys)
            nx, ny = len(xs) - 1, len(ys) - 1
            WALL = -2
            lab = np.full((nx + 2, ny + 2), OUTSIDE, dtype=np.int64)
            lab[1:-1, 1:-1] = WALL
            mx, my = 0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1])
            for rid, (x0, y0, x1, y1) in rects:
                ii = np.flatnonzero((mx > x0) & (mx < x1))
                jj = np.flatnonzero((my > y0) & (my < y1))
                lab[np.ix_(ii + 1, jj + 1)] = rid
            # orientation of wall cells: 'h' when walking -y and +y over wall cells reaches a space
            # on both sides within MAX_WALL (a wall running along x), 'v' likewise along x; the key
            # is (orientation, space on the left, space on the right, band low, band high)
            dx, dy = np.diff(xs), np.diff(ys)

            def walk(i, j, di, dj):
                w = 0.0
                while lab[i, j] == WALL:
                    w += dx[i - 1] if di else dy[j - 1]
                    i, j = i + di, j + dj
                return int(lab[i, j]), w, (i, j)

            host = {}
            for i in range(1, nx + 1):
                for j in range(1, ny + 1):
                    if lab[i, j] != WALL:
                        continue
                    dn, wdn, (_, jd) = walk(i, j, 0, -1)
                    up, wup, (_, ju) = walk(i, j, 0, 1)
                    lf, wlf, (il, _) = walk(i, j, -1, 0)
                    rt, wrt, (ir, _) = walk(i, j, 1, 0)
                    wy = wdn + wup - dy[j - 1]
                    wx = wlf + wrt - dx[i - 1]
                    hy = wy <= MAX_WALL
                    vx = wx <= MAX_WALL
                    if hy and (not vx or wy <= wx):
                        host[(i, j)] = ("h", up, dn, float(ys[jd]), float(ys[ju - 1]))
                    elif vx:
                        host[(i, j)] = ("v", lf, rt, float(xs[il]), float(xs[ir - 1]))
            junc = [(i, j) for i in range(1, nx + 1) for j in range(1, ny + 1)
                    if lab[i, j] == WALL and (i, j) not in host]
            for _ in range(20):
                left = []
                for (i, j) in junc:
                    for q in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
                        hq = host.get(q)
                        if hq is not None and (hq[0] == "h") == (q[1] == j):
                            host[(i, j)] = hq
                            break
                    else:
                        left.append((i, j))
                junc = left
                if not junc:
                    break
            if junc:
                raise InvalidParameter(f"storey {s}: wall cells without a wall run: {junc[:3]}")
            # runs: the cells of one key, split where their columns (rows) are not contiguous
            keys = {}
            for (i, j), hh in host.items():
                keys.setdefault(hh, set()).add(i if hh[0] == "h" else j)
            for hh in sorted(keys, key=lambda k: (k[0], k[3], k[1], k[2])):
                o, a_, b_, lo, hi = hh
                idx = sorted(keys[hh])
                groups = [[idx[0]]]
                for q in idx[1:]:
                    if q == groups[-1][-1] + 1:
                        groups[-1].append(q)
                    else:
                        groups.append([q])
                for g in groups:
                    m = 0.5 * (lo + hi)
                    if o == "h":
                        axis = np.array([[xs[g[0] - 1], m], [xs[g[-1]], m]])
                    else:
                        axis = np.array([[m, ys[g[0] - 1]], [m, ys[g[-1]]]])
                    out.append((s, axis, float(round(hi - lo, 9)), (a_, b_)))
        return out

    def truth(self, scene, params) -> BuildingTruth:
        from shapely.geometry import Polygon, box
        from shapely.ops import unary_union

        def xy(p):
            p = np.asarray(p, float).reshape(-1, 2)
            q = scene.to_local(np.column_stack([p, np.zeros(len(p))]))
            return q[:, :2]

        zs = float(scene.translation[2] - scene.offset[2])
        lay = self.lay
        st_rooms = self.station_rooms()
        stations = scene.to_local(self.stations())
        rooms, storeys = [], []
        for s, pl in enumerate(self.plans):
            ids = []
            for k, rm in enumerate(pl.rooms):
                if rm.kind == "stair_upper":
                    continue
                rid = self.ids[s][k]
                ids.append(rid)
                poly = unary_union([box(*r) for r in rm.rects]).simplify(1e-9)
                fp = _ccw(np.asarray(poly.exterior.coords)[:-1])
                parts = tuple((xy(_ccw(np.asarray(box(*r).exterior.coords)[:-1])), zs + self.elev[s] + c)
                              for r, c in zip(rm.rects, rm.ceilings))
                sel = np.array([q == rid for q in st_rooms], bool)
                rooms.append(TruthRoom(rid, f"{s:02d}.{len(ids) - 1:02d}", s, "stair" if rm.kind == "stair" else
                                       rm.kind, xy(fp), zs + self.elev[s], max(z for _, z in parts), parts,
                                       stations[sel] if len(stations) else np.zeros((0, 3)),
                                       bool(sel.any())))
            ceil = self.elev[s] + self.H[s]
            # floor to floor; the top storey: floor to its highest ceiling (pcrecon.building.model)
            top = max(r.ceiling for r in rooms if r.storey == s) - (zs + self.elev[s])
            height = (self.elev[s + 1] - self.elev[s]) if s + 1 < self.ns else top
            storeys.append(TruthStorey(s, f"{s:02d}", zs + self.elev[s], height, zs + ceil, tuple(ids)))
        walls = []
        for wid, (s, axis, th, (a, b)) in enumerate(self.walls()):
            walls.append(TruthWall(wid, s, xy(axis), th, zs + self.elev[s], zs + self.elev[s] + self.H[s], (a, b)))
        wall_polys = [Polygon(w.plan_polygon()) for w in walls]
        openings = []
        for s, pl in enumerate(self.plans):
            for o in pl.openings:
                a = self.ids[s][o.a]
                b = OUTSIDE if o.b == OUTSIDE else self.ids[s][o.b]
                um = 0.5 * (o.u0 + o.u1)
                vm = 0.5 * (o.lo + o.hi)
                c = (um, vm) if o.axis == 1 else (vm, um)
                cl = xy(c)[0]
                from shapely.geometry import Point

                cand = [w for w, wp in zip(walls, wall_polys) if w.storey == s and set(w.rooms) == {a, b}
                        and wp.distance(Point(cl)) < 1e-6]
                if len(cand) != 1:
                    raise InvalidParameter(f"opening at {c} of storey {s}: {len(cand)} walls carry it")
                w = cand[0]
                openings.append(TruthOpening(len(openings), o.kind, bool(o.closed), w.id, s, w.rooms, cl,
                                             _mm(o.u1 - o.u0), _mm(o.z1 - o.z0), zs + self.elev[s] + o.z0,
                                             float(o.hi - o.lo)))
        outer = np.array([[-lay.te, -lay.te], [lay.L + lay.te, -lay.te], [lay.L + lay.te, lay.Y + lay.te],
                          [-lay.te, lay.Y + lay.te]])
        slabs = [TruthSlab(0, 0, "floor", xy(outer), zs - self.slab_t[0], zs)]
        stairs = []
        hole = None
        if self.stair_info is not None:
            s = self.stair_storey
            x0, y0, x1, y1 = self.plans[s].rooms[0].rects[0]
            ly = self.stair_landing_y()
            hole = xy(np.array([[x0, y0], [x1, y0], [x1, ly], [x0, ly]]))
            si = self.stair_info
            xm = x0 + si["width"] / 2
            rid = self.ids[s][0]
            stairs.append(TruthStair(rid, s, s + 1, xy(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])), hole,
                                     xy([xm, y0 + STAIR_START])[0], xy([xm, ly])[0], si["width"], si["risers"],
                                     float(si["riser"]), float(si["tread"])))
        for s in range(1, self.ns):
            holes = (hole,) if (hole is not None and s == self.stair_storey + 1) else ()
            slabs.append(TruthSlab(s, s, "floor", xy(outer), zs + self.elev[s] - self.slab_t[s], zs + self.elev[s],
                                   holes))
        top = self.elev[-1] + self.H[-1]
        slabs.append(TruthSlab(self.ns, self.ns - 1, "roof", xy(outer), zs + top, zs + top + self.slab_t[-1]))
        return BuildingTruth(tuple(storeys), tuple(rooms), tuple(walls), tuple(openings), tuple(slabs),
                             tuple(stairs), stations, np.asarray(st_rooms, np.int64), scene.offset.copy(),
                             float(scene.rotation), scene.translation.copy(), f"synth:building-{params['seed']}",
                             params)


def _ccw(p: np.ndarray) -> np.ndarray:
    from pcrecon.building.model import polygon_area

    p = np.asarray(p, float)
    return p if polygon_area(p) > 0 else p[::-1].copy()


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


# ================================================================== checks
def truth_surface_distance(truth: BuildingTruth, xyz: np.ndarray) -> np.ndarray:
    """Distance (m) of local points (n, 3) to the nearest room surface of the truth.

    Room boxes (every ceiling part) and opening cut volumes are the surfaces (a point on a
    reveal lies on its opening's box); use it on wall/floor/ceiling/reveal points.
    """
    q = np.asarray(xyz, float)
    best = np.full(len(q), np.inf)
    c, s = np.cos(-truth.rotation), np.sin(-truth.rotation)

    def boxes():
        for r in truth.rooms:
            for poly, z in r.parts:
                yield poly, r.floor, z
        for o in truth.openings:
            w = truth.walls[o.wall]
            a = np.asarray(w.axis)
            d = (a[1] - a[0]) / np.linalg.norm(a[1] - a[0])
            n = np.array([-d[1], d[0]])
            h = o.width / 2
            t = w.thickness / 2
            cc = np.asarray(o.centre)
            poly = np.array([cc - d * h - n * t, cc + d * h - n * t, cc + d * h + n * t, cc - d * h + n * t])
            yield poly, o.sill, o.sill + o.height
        for st in truth.stairs:
            up = truth.storeys[st.storey_to]
            yield st.footprint, up.elevation, up.ceiling

    for poly, z0, z1 in boxes():
        # boxes are axis-aligned in the building frame: turn back by -rotation
        p2 = np.asarray(poly) @ np.array([[c, s], [-s, c]])
        lo, hi = p2.min(axis=0), p2.max(axis=0)
        u = q[:, :2] @ np.array([[c, s], [-s, c]])
        dx = np.maximum(lo[0] - u[:, 0], u[:, 0] - hi[0])
        dy = np.maximum(lo[1] - u[:, 1], u[:, 1] - hi[1])
        dz = np.maximum(z0 - q[:, 2], q[:, 2] - z1)
        inside = (dx <= 0) & (dy <= 0) & (dz <= 0)
        d_in = -np.maximum(np.maximum(dx, dy), dz)
        d_out = np.linalg.norm(np.stack([np.maximum(dx, 0), np.maximum(dy, 0), np.maximum(dz, 0)], 1), axis=1)
        best = np.minimum(best, np.where(inside, d_in, d_out))
    return best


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
