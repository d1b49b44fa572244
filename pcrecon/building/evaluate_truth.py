"""What is scored as a :class:`~pcrecon.building.model.Building` besides a reconstruction: the truth
itself (:func:`truth_as_building`, for writer tests and self-scoring) and today's single-room result
(:func:`single_room_building`, the baseline of issue 18)."""

from __future__ import annotations

import numpy as np

from pcrecon.building.model import OUTSIDE, Building, BuildingOpening, Room, Slab, Storey, Wall


def truth_as_building(truth) -> Building:
    """The truth as a :class:`Building` (rooms without a seed-001 model), for writer tests and self-scoring.

    Closed doors become doors too (an exporter writes an IfcDoor for them); the adjacency
    holds every door.  Walls with no room on either side (IFC foundation walls) are left
    out, as nothing could see them; the others are renumbered 0..n-1 in order.
    """
    rooms = tuple(Room(r.id, r.name, r.storey, np.asarray(r.footprint, float), float(r.floor), float(r.ceiling),
                       None, np.asarray(r.stations, float).reshape(-1, 3),
                       "full" if getattr(r, "has_station", True) else "partial") for r in truth.rooms)
    storeys = tuple(Storey(s.index, s.name, float(s.elevation), float(s.height), tuple(s.rooms))
                    for s in truth.storeys)
    kept = [w for w in truth.walls if any(r != OUTSIDE for r in w.rooms)]
    new_id = {w.id: i for i, w in enumerate(kept)}
    walls = tuple(Wall(new_id[w.id], w.storey, np.asarray(w.axis, float), float(w.thickness), float(w.bottom),
                       float(w.top), tuple(w.rooms), "two faces") for w in kept)
    openings = tuple(BuildingOpening(o.id, o.kind, new_id.get(o.wall, -1), tuple(o.rooms), np.asarray(o.centre, float),
                                     float(o.width), float(o.height), float(o.sill), float(o.depth))
                     for o in truth.openings)
    slabs = tuple(Slab(s.id, s.storey, s.kind, np.asarray(s.footprint, float), float(s.bottom), float(s.top), True)
                  for s in truth.slabs)
    adj = []
    for o in truth.openings:
        if o.kind != "door":
            continue
        a, b = o.rooms
        if b != OUTSIDE and a != OUTSIDE and a > b:
            a, b = b, a
        if a == OUTSIDE:
            a, b = b, a
        adj.append((int(a), int(o.id), int(b)))
    return Building(storeys, rooms, walls, openings, slabs, tuple(adj), np.asarray(truth.offset, float).copy(),
                    None, {"source": "truth"}, {}, ())


def single_room_building(model) -> Building:
    """Today's single-room result (:class:`pcrecon.model.BuildingModel`) as a one-room :class:`Building`.

    The room's footprint is the union of its floor polygons, floor / ceiling its lowest floor
    and highest ceiling level; its openings become openings of that room to the outside
    (centre = the middle of the opening rectangle in plan); no walls, one storey, no slab.
    For scoring what ``build`` gives today on a building scan (a baseline).
    """
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from pcrecon.building.model import polygon_area

    floors = [lv for lv in model.levels if lv.kind == "floor"]
    ceilings = [lv for lv in model.levels if lv.kind == "ceiling"]
    polys = [Polygon(np.asarray(p)[:, :2]) for lv in floors for p in lv.polygons]
    g = unary_union([p.buffer(0) for p in polys])
    if g.geom_type != "Polygon":
        g = max(g.geoms, key=lambda q: q.area)
    fp = np.asarray(g.exterior.coords)[:-1]
    if polygon_area(fp) < 0:
        fp = fp[::-1].copy()
    z0 = min(lv.elevation for lv in floors)
    z1 = max(lv.elevation for lv in ceilings)
    room = Room(0, "00.00", 0, fp, float(z0), float(z1), model, np.zeros((0, 3)))
    ops = []
    for i, o in enumerate(model.openings):
        c = np.asarray(o.corners, float)
        xy = c[:, :2]
        width = float(np.max(np.linalg.norm(xy[:, None] - xy[None], axis=2)))
        ops.append(BuildingOpening(i, o.kind, -1, (0, OUTSIDE), xy.mean(axis=0), width,
                                   float(np.ptp(c[:, 2])), float(c[:, 2].min())))
    adj = tuple((0, o.id, OUTSIDE) for o in ops if o.kind == "door")
    return Building((Storey(0, "00", float(z0), float(z1 - z0), (0,)),), (room,), (), tuple(ops), (), adj,
                    np.asarray(model.offset, float).copy(), model.crs, {"source": "single-room build"})
