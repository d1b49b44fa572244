"""The truth of a building (issue 18): what a reconstruction is scored against.

Storeys, rooms, walls, openings, slabs, stairs and stations in the *local* frame of the
scanned cloud (global = local + ``offset``), with the conventions of
:mod:`pcrecon.building.model` (footprints counter-clockwise at the interior faces, wall axes
in the middle of the wall, ``rooms`` = (left, right) of the axis, ``OUTSIDE`` = -1); versioned
JSON; and the distance of points to its room surfaces (a check of a scan against it).  Made
from a generated plan (:mod:`pcrecon.synth.building_walls`) or from an IFC model
(:mod:`pcrecon.synth.ifcscan_truth`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pcrecon.building.model import OUTSIDE

TRUTH_FORMAT = "pcrecon-building-truth"
TRUTH_VERSION = 1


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
        from pcrecon.building.slabs import wall_body

        return wall_body(self)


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
