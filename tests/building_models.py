"""A hand-built :class:`pcrecon.building.model.Building` for the exporter tests (exact, no reconstruction).

Two storeys of one plan: a corridor along the south side and three rooms north of it, 0.12 m
partitions, 0.30 m exterior walls, a door from every room to the corridor, an entrance door,
windows in the exterior walls; the upper storey's east room seen only through its door (no
model, partially observed).  The whole plan is turned by ``angle`` (default 30 degrees) about
the origin, so that no wall is along an axis, and lies at a UTM-like offset.
"""

from __future__ import annotations

import numpy as np

PARTITION = 0.12
EXTERIOR = 0.30
STOREY_HEIGHT = 3.0
CEILING = 2.7  # floor to ceiling
ROOF = 0.25
#: plan of the axes (before the turn): x in [0, 12], y in [0, 8]; corridor y < CORRIDOR
CORRIDOR = 2.5
XS = (0.0, 4.0, 8.0, 12.0)
DOOR = (0.9, 2.1)
WINDOW = (1.2, 1.2, 0.9)  # width, height, sill


def _turn(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def prism_model(footprint, floor, ceiling, offset):
    """A room's BuildingModel: its footprint extruded from ``floor`` to ``ceiling``, by hand."""
    from pcrecon.model import BuildingModel, Level, Mesh, WallFace

    fp = np.asarray(footprint, float)
    k = len(fp)
    verts = np.vstack([np.c_[fp, np.full(k, floor)], np.c_[fp, np.full(k, ceiling)]])
    tris = [(0, i + 1, i) for i in range(1, k - 1)]  # floor, seen from below (convex footprint)
    tris += [(k, k + i, k + i + 1) for i in range(1, k - 1)]
    for i in range(k):
        j = (i + 1) % k
        tris += [(i, j, k + j), (i, k + j, k + i)]
    walls, edges = [], []
    for i in range(k):
        a, b = fp[i], fp[(i + 1) % k]
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0], 0.0])  # left of a counter-clockwise edge: into the room
        walls.append(WallFace(i, np.array([[*a, floor], [*b, floor], [*b, ceiling], [*a, ceiling]]), n))
        edges += [([*a, floor], [*b, floor]), ([*a, ceiling], [*b, ceiling]), ([*a, floor], [*a, ceiling])]
    levels = (Level("floor", float(floor), (fp.copy(),)), Level("ceiling", float(ceiling), (fp.copy(),)))
    return BuildingModel(solid=Mesh(verts, np.asarray(tris, np.int64)), cuboids=(), rotation=0.0,
                         pivot=np.zeros(3), corners=verts.copy(), wall_faces=tuple(walls), openings=(),
                         levels=levels, wireframe=np.asarray(edges, float), wireframe_kinds=np.array(["room"] * len(edges)),
                         offset=np.asarray(offset, float))


def _walls_of_storey(k, z0, z1, turn, first_id):
    """(axis (2, 2), thickness, rooms (left, right), source) of storey ``k``'s walls, plan turned."""
    from pcrecon.building.model import OUTSIDE

    c, r = 4 * k, lambda i: 4 * k + 1 + i  # room ids: corridor, then the three rooms west to east
    runs = [((0, 0), (12, 0), (c, OUTSIDE), EXTERIOR, "reveals")]
    for i in range(3):
        x0, x1 = XS[i], XS[i + 1]
        runs.append(((x1, 8), (x0, 8), (r(i), OUTSIDE), EXTERIOR, "reveals" if i != 1 else "default"))
        runs.append(((x1, CORRIDOR), (x0, CORRIDOR), (c, r(i)), PARTITION, "two faces"))
    for i in (1, 2):
        runs.append(((XS[i], CORRIDOR), (XS[i], 8), (r(i - 1), r(i)), PARTITION, "two faces"))
    runs += [((0, CORRIDOR), (0, 0), (c, OUTSIDE), EXTERIOR, "default"),
             ((0, 8), (0, CORRIDOR), (r(0), OUTSIDE), EXTERIOR, "default"),
             ((12, 0), (12, CORRIDOR), (c, OUTSIDE), EXTERIOR, "reveals"),
             ((12, CORRIDOR), (12, 8), (r(2), OUTSIDE), EXTERIOR, "reveals")]
    from pcrecon.building.model import Wall

    out = []
    for n, (a, b, rooms, t, src) in enumerate(runs):
        axis = np.array([a, b], float) @ turn.T
        out.append(Wall(first_id + n, k, axis, t, z0, z1, rooms, src))
    return out


def _footprints(turn):
    """Interior outlines (room side of the walls), counter-clockwise, plan turned: corridor, rooms."""
    e, p = EXTERIOR / 2, PARTITION / 2
    boxes = [(e, 12 - e, e, CORRIDOR - p)]
    for i in range(3):
        x0 = XS[i] + (e if i == 0 else p)
        x1 = XS[i + 1] - (e if i == 2 else p)
        boxes.append((x0, x1, CORRIDOR + p, 8 - e))
    return [np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]) @ turn.T for x0, x1, y0, y1 in boxes]


def two_storey_building(angle=np.radians(30.0), offset=(500000.0, 5400000.0, 100.0)):
    """The Building described in the module docstring."""
    from pcrecon.building.model import OUTSIDE, Building, BuildingOpening, Room, Slab, Storey

    turn = _turn(angle)
    storeys, rooms, walls, openings, slabs, adjacency = [], [], [], [], [], []
    e = EXTERIOR / 2
    outline = np.array([(-e, -e), (12 + e, -e), (12 + e, 8 + e), (-e, 8 + e)]) @ turn.T
    for k in range(2):
        z0 = k * STOREY_HEIGHT
        z1 = z0 + CEILING
        ids = []
        for n, fp in enumerate(_footprints(turn)):
            rid = 4 * k + n
            partial = k == 1 and n == 3
            model = None if partial else prism_model(fp, z0, z1, offset)
            st = np.zeros((0, 3)) if partial else np.array([[*fp.mean(0), z0 + 1.5]])
            rooms.append(Room(rid, f"{k:02d}.{n:02d}", k, fp, z0, z1, model, st, "partial" if partial else "full"))
            ids.append(rid)
        storeys.append(Storey(k, f"{k:02d}", z0, STOREY_HEIGHT if k == 0 else CEILING, tuple(ids)))
        ws = _walls_of_storey(k, z0, z1, turn, len(walls))
        walls += ws
        for w in ws:
            a, b = w.axis
            mid = 0.5 * (a + b)
            if OUTSIDE in w.rooms and w.rooms[0] % 4 != 0 and w.length > 3.0:
                wid, hei, sill = WINDOW
                openings.append(BuildingOpening(len(openings), "window", w.id, w.rooms, mid, wid, hei, z0 + sill,
                                                w.thickness))
            elif OUTSIDE not in w.rooms and w.rooms[0] % 4 == 0:  # corridor -> room: a door
                openings.append(BuildingOpening(len(openings), "door", w.id, w.rooms, mid, *DOOR, z0,
                                                w.thickness))
                adjacency.append((min(w.rooms), openings[-1].id, max(w.rooms)))
            elif k == 0 and w.rooms[0] == 0 and OUTSIDE in w.rooms and w.length > 10:  # the entrance
                at = a + 0.25 * (b - a)
                openings.append(BuildingOpening(len(openings), "door", w.id, w.rooms, at, 1.0, 2.2, z0, None))
                adjacency.append((0, openings[-1].id, OUTSIDE))
        slabs.append(Slab(len(slabs), k, "floor", outline, z0 - (0.3 if k else 0.25), z0, k > 0))
    slabs.append(Slab(len(slabs), 1, "roof", outline, STOREY_HEIGHT + CEILING, STOREY_HEIGHT + CEILING + ROOF, False))
    notes = ("room 01.03 was seen only through its door: partially observed",)
    return Building(tuple(storeys), tuple(rooms), tuple(walls), tuple(openings), tuple(slabs), tuple(adjacency),
                    np.asarray(offset, float), None, {"wall_thickness": 0.2}, {}, notes)
