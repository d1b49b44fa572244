"""Openings of a building: each room's doors and windows placed in the walls that carry them (issue 18).

A doorway in a partition is found from both rooms (two openings on the two
faces of one wall, their centres a wall thickness apart across it and a few
centimetres apart along it, their extents overlapping): it is one
:class:`BuildingOpening` connecting both rooms, its size the mean of the two
views when they agree, else their intersection (the hole through the wall is
open on both sides; a wider view took in a dark patch beside it).  An opening
whose bottom is at its wall's floor is a door, whatever a view from a lower
floor (a stair shaft) called it.  A window in a wall between two scanned rooms
that only one of them saw is no hole through the wall (the other room's scan
shows wall there): it is left out, with a note.  An opening seen from one side only
connects the spaces of its wall (so a door to a room that was not reconstructed
still connects to it when that room's footprint is behind the wall); windows of
exterior walls connect the room and :data:`~pcrecon.building.model.OUTSIDE`.
A window a room saw as round (its stats row: ``shape`` "round", :mod:`pcrecon.manhattan.openings.round`)
is round in the building when every view of it is: the circle of their mean diameter, centred in the
views' square (width = height = the diameter).
Thresholds: ``opening_match``, ``opening_agree``, ``door_sill`` and ``behind_probe`` of
:data:`pcrecon.building.walls.WALL_PARAMS`.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from pcrecon.building.model import OUTSIDE, BuildingOpening


class _Obs(NamedTuple):
    """One room's view of an opening, along its wall: centre ``s`` (m from the axis start)."""

    wall: int
    room: int
    kind: str
    s: float
    width: float
    height: float
    sill: float
    depth: float | None
    diameter: float | None = None  #: a round window's (its stats row: shape "round"), else None


def _observations(rooms: Sequence, walls: Sequence, p: dict) -> tuple[list, list]:
    """Each room opening as an :class:`_Obs` in the wall carrying it; notes of the unplaced."""
    obs, notes = [], []
    for r in rooms:
        if r.model is None:
            continue
        stats = r.model.stats.get("openings") or []
        for k, o in enumerate(r.model.openings):
            c = np.asarray(o.corners, dtype=np.float64)
            ctr = c[:, :2].mean(axis=0)
            w = _carrier(walls, r.id, int(o.wall_id), ctr, float(c[:, 2].mean()))
            if w is None:
                notes.append(f"room {r.id}: {o.kind} on face {o.wall_id} is in no wall (left out)")
                continue
            a = np.asarray(w.axis, dtype=np.float64)
            st = stats[k] if k < len(stats) and isinstance(stats[k], dict) else {}
            dep = st.get("reveal_depth")
            dia = float(st["diameter"]) if st.get("shape") == "round" and st.get("diameter") else None
            obs.append(_Obs(w.id, r.id, o.kind, float((ctr - a[0]) @ w.direction), o.width,
                            float(c[:, 2].max() - c[:, 2].min()), o.sill,
                            None if dep is None else float(dep) - p["reveal_bias"], dia))
    return obs, notes


def _carrier(walls: Sequence, room: int, face: int, ctr: np.ndarray, zc: float):
    """The wall carrying face ``face`` of room ``room`` at height ``zc`` nearest to the plan point ``ctr``.

    Else the nearest wall of the room at that height; None when no wall is within its thickness + 0.5 m.
    """
    level = [w for w in walls if w.bottom <= zc <= w.top and room in w.rooms]
    cand = [w for w in level if (room, face) in w.faces] or level
    best = None
    for w in cand:
        a = np.asarray(w.axis, dtype=np.float64)
        s = np.clip(float((ctr - a[0]) @ w.direction), 0.0, w.length)
        dist = float(np.linalg.norm(a[0] + s * w.direction - ctr))
        if best is None or dist < best[0]:
            best = (dist, w)
    if best is None or best[0] > best[1].thickness + 0.5:
        return None
    return best[1]


def _overlap(a0: float, a1: float, b0: float, b1: float) -> float:
    return min(a1, b1) - max(a0, b0)


def _same(g: list, o: _Obs, p: dict) -> bool:
    """Whether ``o`` (another room's view) is the opening of group ``g``: centres close or extents overlapping."""
    if any(x.room == o.room for x in g):
        return False
    for x in g:
        ds = _overlap(x.s - x.width / 2, x.s + x.width / 2, o.s - o.width / 2, o.s + o.width / 2)
        dz = _overlap(x.sill, x.sill + x.height, o.sill, o.sill + o.height)
        if dz >= 0.5 * min(x.height, o.height) and (
                abs(x.s - o.s) <= p["opening_match"] or ds >= 0.5 * min(x.width, o.width)):
            return True
    return False


def _groups(obs: list, p: dict) -> list:
    """Observations of one opening: the same wall, seen from its two rooms."""
    groups: list = []
    for o in sorted(obs, key=lambda o: (o.wall, o.s, o.room)):
        for g in groups:
            if g[0].wall == o.wall and _same(g, o, p):
                g.append(o)
                break
        else:
            groups.append([o])
    return groups


def _extent(g: list, p: dict) -> tuple:
    """(s, width, sill, height) of one opening from its views.

    Views that agree within ``opening_agree`` are averaged; otherwise the hole
    through the wall is what is open on both sides: the intersection of the views
    (a wider view took in a dark patch next to the hole).
    """
    if len(g) == 1 or (np.ptp([o.width for o in g]) <= p["opening_agree"]
                       and np.ptp([o.height for o in g]) <= p["opening_agree"]):
        return (float(np.mean([o.s for o in g])), float(np.mean([o.width for o in g])),
                float(np.mean([o.sill for o in g])), float(np.mean([o.height for o in g])))
    s0 = max(o.s - o.width / 2 for o in g)
    s1 = min(o.s + o.width / 2 for o in g)
    z0 = max(o.sill for o in g)
    z1 = min(o.sill + o.height for o in g)
    return 0.5 * (s0 + s1), s1 - s0, z0, z1 - z0


def _behind(rooms: Sequence, wall, room: int, s: float, p: dict):
    """Id of a room whose footprint is behind ``wall`` (seen from ``room``) at position ``s``, else OUTSIDE."""
    from shapely.geometry import Point, Polygon

    a = np.asarray(wall.axis, dtype=np.float64)
    n = np.array([-wall.direction[1], wall.direction[0]])  # left of the axis
    side = 1.0 if wall.rooms[0] == room else -1.0  # the room's side; behind is the other one
    q = a[0] + s * wall.direction - side * n * (0.5 * wall.thickness + p["behind_probe"])
    for r in rooms:
        if r.id != room and len(r.footprint) >= 3 and r.floor < wall.top and r.ceiling > wall.bottom:
            if Polygon(np.asarray(r.footprint)[:, :2]).contains(Point(q)):
                return r.id
    return OUTSIDE


def _opening(k: int, g: list, walls: dict, rooms: Sequence, p: dict) -> tuple:
    """(BuildingOpening, note or None) of one group of observations."""
    w = walls[g[0].wall]
    s, width, sill, height = _extent(g, p)
    doorish = any(o.kind == "door" for o in g) or sill <= w.bottom + p["door_sill"]
    kind = "door" if doorish else "window"
    seen = sorted({o.room for o in g})
    note = None
    if len(seen) >= 2:
        linked = tuple(seen[:2])
    elif OUTSIDE not in w.rooms:
        linked = tuple(sorted(w.rooms))
    else:
        other = _behind(rooms, w, seen[0], s, p)
        linked = (seen[0], OUTSIDE) if other == OUTSIDE else tuple(sorted((seen[0], other)))
        if other != OUTSIDE:
            note = f"room {seen[0]}: {kind} in an unpaired wall leads to room {other} behind it"
    a = np.asarray(w.axis, dtype=np.float64)
    deps = [o.depth for o in g if o.depth is not None]
    shape, dia = "rectangle", None
    if kind == "window" and all(o.diameter is not None for o in g):
        # round seen from every side it was seen from: the circle of their mean diameter, about the
        # centre of the views' square (its width and height are the diameter)
        dia = float(np.mean([o.diameter for o in g]))
        shape, sill, width, height = "round", sill + 0.5 * (height - dia), dia, dia
    op = BuildingOpening(id=k, kind=kind, wall=w.id, rooms=linked, centre=a[0] + s * w.direction,
                         width=float(width), height=float(height), sill=float(sill),
                         depth=float(np.median(deps)) if deps else None, shape=shape, diameter=dia)
    return op, note


def wall_openings(rooms: Sequence, walls: Sequence, p: dict) -> tuple[tuple, tuple, list]:
    """(openings, adjacency, notes): the rooms' openings as building openings in ``walls``.

    ``adjacency`` holds (room a, opening id, room b) per door, a < b when both are
    rooms, b = OUTSIDE for a door to the outside.
    """
    obs, notes = _observations(rooms, walls, p)
    by_id = {w.id: w for w in walls}
    scanned = {r.id for r in rooms if r.model is not None and r.observed == "full"}
    ops, adj = [], []
    for g in _groups(obs, p):
        blind = _unseen_behind(g, by_id[g[0].wall], scanned)
        if blind is not None:
            notes.append(f"room {g[0].room}: window on wall {g[0].wall} not seen from room {blind} behind it, "
                         "so no hole through the wall (left out)")
            continue
        k = len(ops)
        op, note = _opening(k, g, by_id, rooms, p)
        ops.append(op)
        if note:
            notes.append(note)
        if op.kind == "door":
            a, b = op.rooms
            adj.append((b, k, a) if a == OUTSIDE else (a, k, b))
    return tuple(ops), tuple(adj), notes


def _unseen_behind(g: list, wall, scanned: set):
    """The scanned room behind a window only one side saw (a hole would show from both), else None.

    Doors seen from one side stay: a closed door's leaf sits in one face, the other side sees a wall.
    """
    if len({o.room for o in g}) > 1 or any(o.kind == "door" for o in g) or OUTSIDE in wall.rooms:
        return None
    other = [r for r in wall.rooms if r != g[0].room]
    return other[0] if other and other[0] in scanned else None
