"""Rooms of a generated building reconstructed one by one from its truth (for the walls stage's tests).

The room split is not what is tested here (that is the rooms stage): each true
room's points are cut from the scan and reconstructed by the single-room method
with that room's station, and :func:`pcrecon.building.walls.walls_between_rooms`
runs on those rooms.  The cut keeps a room's points and those up to
``MAX_WALL`` beyond its faces (reveals of exterior openings reach the outer
face), but none within ``half_partition`` of another room (each side of a
partition goes to its own room, as a room split assigns it).
"""

import numpy as np

from pcrecon.building.model import Building, Room, Storey

MAX_WALL = 0.6  # m, the deepest reveal kept in a room's cut (exterior walls are <= 0.5)


def _footprint(model) -> np.ndarray:
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from pcrecon.building.model import polygon_area

    polys = [Polygon(np.asarray(p)[:, :2]).buffer(0) for lv in model.levels if lv.kind == "floor" for p in lv.polygons]
    shape = unary_union([p for p in polys if p.area > 0])
    if shape.geom_type != "Polygon":
        shape = max(shape.geoms, key=lambda g: g.area)
    ring = np.asarray(shape.exterior.coords)[:-1]
    return ring if polygon_area(ring) > 0 else ring[::-1]


def room_cut(xyz: np.ndarray, truth, room, half_partition: float) -> np.ndarray:
    """Indices of the points of one true room (see the module docstring)."""
    import shapely
    from shapely.geometry import Polygon

    m = half_partition
    zsel = (xyz[:, 2] > room.floor - m) & (xyz[:, 2] < room.ceiling + m)
    idx = np.flatnonzero(zsel)
    x, y = xyz[idx, 0], xyz[idx, 1]
    keep = shapely.contains_xy(Polygon(room.footprint).buffer(MAX_WALL, join_style=2), x, y)
    for o in truth.rooms:
        if o.id == room.id or o.floor >= room.ceiling or o.ceiling <= room.floor:
            continue
        keep &= ~shapely.contains_xy(Polygon(o.footprint).buffer(m, join_style=2), x, y)
    return idx[keep]


def reconstructed_rooms(cloud, truth, half_partition: float = 0.05) -> tuple[list, list]:
    """(rooms, storeys) of the building: each true room reconstructed from its cut of ``cloud``."""
    from pcrecon.cloud import PointCloud
    from pcrecon.errors import ReconstructionError
    from pcrecon.manhattan.reconstruct import reconstruct

    rooms = []
    for tr in truth.rooms:
        idx = room_cut(cloud.xyz, truth, tr, half_partition)
        st = np.asarray(tr.stations, dtype=np.float64).reshape(-1, 3)
        try:
            model = reconstruct(PointCloud(cloud.xyz[idx], offset=cloud.offset), stations=st if len(st) else None)
        except ReconstructionError:
            continue
        lv = [v.elevation for v in model.levels]
        rooms.append(Room(len(rooms), tr.name, tr.storey, _footprint(model), float(min(lv)), float(max(lv)), model,
                          st, "full" if tr.has_station else "partial"))
    storeys = []
    for ts in truth.storeys:
        mine = [r for r in rooms if r.storey == ts.index]
        elev = float(np.median([r.floor for r in mine])) if mine else float(ts.elevation)
        storeys.append(Storey(ts.index, ts.name, elev, float(ts.height), tuple(r.id for r in mine)))
    return rooms, storeys


def as_building(rooms, storeys, res, offset) -> Building:
    """A :class:`Building` of the rooms and a :class:`~pcrecon.building.walls.WallsResult`, for the scorer."""
    return Building(tuple(storeys), tuple(rooms), res.walls, res.openings, res.slabs, res.adjacency,
                    np.asarray(offset, dtype=np.float64), None, dict(res.parameters), {}, res.notes)
