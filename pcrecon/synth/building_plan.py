"""The plan of a generated building (issue 18), drawn from a seed in the building frame.

Storey layouts (rows of rooms off a corridor), rooms with their ceilings, doors, windows,
furniture, the stair's slot and flight, the scanner stations; metres, z above the storey
floor.  :func:`pcrecon.synth.building.random_building` draws with these functions and
documents the ranges (:data:`RANGES`, :data:`PROBABILITIES`); the solid is built from the
plan by :mod:`pcrecon.synth.building_shell`, the truth by :mod:`pcrecon.synth.building_walls`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.building.model import OUTSIDE
from pcrecon.errors import InvalidParameter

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

MIN_ROOMS, MAX_ROOMS = 4, 30  # rooms per storey accepted (4: the least)
MIN_ROOM_WIDTH = 2.6  # a row is refitted until every room is at least this wide
MIN_LOWERED_CEILING = 2.25  # door tops (2.1) + 0.15
OPENING_END_CLEARANCE = 0.3  # opening edge to the wall end
FURNITURE_WALL_GAP = 0.02
STAIR_MIN_DEPTH = 5.0  # row A depth of a building with a stair (flight + landing fit)
STAIR_START = 0.3  # first riser from the shaft's exterior-side wall
STAIR_LANDING = 1.1  # landing depth at the top (the slab, left whole), doors under and onto it
STAIR_TREAD = 0.27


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
