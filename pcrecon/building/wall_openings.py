"""Openings of a building: each room's doors and windows placed in the walls that carry them (issue 18).

A doorway in a partition is found from both rooms (two openings on the two
faces of one wall, their centres a wall thickness apart across it and a few
centimetres apart along it): it is one :class:`BuildingOpening` connecting both
rooms, its size the mean of the two sides.  An opening seen from one side only
connects the spaces of its wall (so a door to a room that was not reconstructed
still connects to it when that room's footprint is behind the wall); windows of
exterior walls connect the room and :data:`~pcrecon.building.model.OUTSIDE`.
Thresholds: ``opening_match`` and ``behind_probe`` of
:data:`pcrecon.building.walls.WALL_PARAMS`.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pcrecon.building.model import OUTSIDE, BuildingOpening


def _observations(rooms: Sequence, walls: Sequence, p: dict) -> tuple[list, list]:
    """Each room opening as (wall id, room id, kind, s, width, height, sill, depth); notes of the unplaced."""
    obs, notes = [], []
    for r in rooms:
        if r.model is None:
            continue
        stats = r.model.stats.get("openings") or []
        for k, o in enumerate(r.model.openings):
            c = np.asarray(o.corners, dtype=np.float64)
            ctr = c[:, :2].mean(axis=0)
            w = _carrier(walls, r.id, int(o.wall_id), ctr)
            if w is None:
                notes.append(f"room {r.id}: {o.kind} on face {o.wall_id} is in no wall (left out)")
                continue
            a = np.asarray(w.axis, dtype=np.float64)
            s = float((ctr - a[0]) @ w.direction)
            st = stats[k] if k < len(stats) and isinstance(stats[k], dict) else {}
            dep = st.get("reveal_depth")
            obs.append((w.id, r.id, o.kind, s, o.width, float(c[:, 2].max() - c[:, 2].min()), o.sill,
                        None if dep is None else float(dep) - p["reveal_bias"]))
    return obs, notes


def _carrier(walls: Sequence, room: int, face: int, ctr: np.ndarray):
    """The wall carrying face ``face`` of room ``room`` nearest to the plan point ``ctr`` (else a wall of the room)."""
    cand = [w for w in walls if (room, face) in w.faces] or [w for w in walls if room in w.rooms]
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


def _groups(obs: list, p: dict) -> list:
    """Observations of one opening: same wall, other rooms, centres within ``opening_match`` along the wall."""
    obs = sorted(obs, key=lambda o: (o[0], o[3], o[1]))
    groups: list = []
    for o in obs:
        g = groups[-1] if groups else None
        if (g is not None and g[0][0] == o[0] and all(x[1] != o[1] for x in g)
                and abs(o[3] - np.mean([x[3] for x in g])) <= p["opening_match"]):
            g.append(o)
        else:
            groups.append([o])
    return groups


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
    w = walls[g[0][0]]
    kinds = [o[2] for o in g]
    kind = "door" if kinds.count("door") >= kinds.count("window") else "window"
    seen = sorted({o[1] for o in g})
    note = None
    if len(seen) >= 2:
        linked = tuple(seen[:2])
    elif OUTSIDE not in w.rooms:
        linked = tuple(sorted(w.rooms))
    else:
        other = _behind(rooms, w, seen[0], float(np.mean([o[3] for o in g])), p)
        linked = (seen[0], OUTSIDE) if other == OUTSIDE else tuple(sorted((seen[0], other)))
        if other != OUTSIDE:
            note = f"room {seen[0]}: {kind} in an unpaired wall leads to room {other} behind it"
    s = float(np.mean([o[3] for o in g]))
    a = np.asarray(w.axis, dtype=np.float64)
    deps = [o[7] for o in g if o[7] is not None]
    op = BuildingOpening(id=k, kind=kind, wall=w.id, rooms=linked, centre=a[0] + s * w.direction,
                         width=float(np.mean([o[4] for o in g])), height=float(np.mean([o[5] for o in g])),
                         sill=float(np.mean([o[6] for o in g])),
                         depth=float(np.median(deps)) if deps else None)
    return op, note


def wall_openings(rooms: Sequence, walls: Sequence, p: dict) -> tuple[tuple, tuple, list]:
    """(openings, adjacency, notes): the rooms' openings as building openings in ``walls``.

    ``adjacency`` holds (room a, opening id, room b) per door, a < b when both are
    rooms, b = OUTSIDE for a door to the outside.
    """
    obs, notes = _observations(rooms, walls, p)
    by_id = {w.id: w for w in walls}
    ops, adj = [], []
    for k, g in enumerate(_groups(obs, p)):
        op, note = _opening(k, g, by_id, rooms, p)
        ops.append(op)
        if note:
            notes.append(note)
        if op.kind == "door":
            a, b = op.rooms
            adj.append((b, k, a) if a == OUTSIDE else (a, k, b))
    return tuple(ops), tuple(adj), notes
