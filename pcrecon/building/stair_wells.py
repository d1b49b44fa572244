"""Found stairs joined to a :class:`~pcrecon.building.model.Building` (issue 18, point 6).

:func:`with_stairs` runs :func:`pcrecon.building.stairs.find_stairs` on the building's scan and
adds its stairs: each well becomes a hole of its upper floor slab (the slab reaching over it,
its underside from the rooms beside the well); the room of the lower storey that holds the
flight reaches up through the well to the upper storey's ceiling, or, where no room holds
it, the well becomes a stair space of its own; the rooms holding the flight and above the
well are named on the stair.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pcrecon.building.model import polygon_area
from pcrecon.building.stairs import find_stairs


def _room_over(rooms, storey: int, well: np.ndarray) -> int:
    """Id of the room of ``storey`` covering most of the well (-1: none covers half of it)."""
    from shapely.geometry import Polygon

    wp = Polygon(well)
    best, rid = 0.5 * wp.area, -1
    for r in rooms:
        if r.storey != storey or len(r.footprint) < 3:
            continue
        a = Polygon(np.asarray(r.footprint)[:, :2]).buffer(0).intersection(wp).area
        if a > best:
            best, rid = a, r.id
    return rid


def _underside(rooms, slab, stairs) -> float:
    """The underside of a slab with stair wells: the highest ceiling of the lower storey's reconstructed
    rooms, leaving out those mostly inside a well (a piece of the stair room cut off by its steps has
    a tread or the well's rim as its 'ceiling'); the slab's own when no other room is left."""
    from shapely.geometry import Polygon

    from pcrecon.building.slabs import _top_ceiling

    wells = [Polygon(s.well).buffer(0) for s in stairs]
    lower = {s.storey_from for s in stairs}
    keep = []
    for r in rooms:
        if r.storey not in lower or len(r.footprint) < 3:
            continue
        fp = Polygon(np.asarray(r.footprint)[:, :2]).buffer(0)
        if sum(fp.intersection(w).area for w in wells) <= 0.5 * fp.area:
            keep.append(r)
    c = _top_ceiling(keep, slab.top)
    return float(slab.bottom) if c is None else float(c)


def _covering(footprint: np.ndarray, wells: Sequence) -> np.ndarray:
    """``footprint`` (k, 2) CCW grown to cover ``wells`` (its outer ring; the same array when it does)."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from pcrecon.building.slabs import SLAB_PARAMS

    fp = Polygon(footprint).buffer(0)
    add = [Polygon(w).buffer(0) for w in wells if not fp.buffer(1e-6).covers(Polygon(w))]
    if not add:
        return footprint
    u = unary_union([fp] + add)
    if u.geom_type != "Polygon":
        # a well against the outline's edge, a fraction of a mm off it (the outline is simplified),
        # is joined to it as the storey outline joins its rooms: else the largest part drops it
        g = 0.5 * SLAB_PARAMS["close_gap"][0]
        u = u.buffer(g, join_style=2).buffer(-g, join_style=2)
    if u.geom_type != "Polygon":
        u = max(u.geoms, key=lambda g: g.area)
    ring = np.asarray(u.simplify(1e-4).exterior.coords)[:-1]
    return ring if polygon_area(ring) > 0 else ring[::-1].copy()


def _through_well(room, stair, ceiling: float):
    """``room`` (holding ``stair``'s flight) grown up through the well to ``ceiling``: its solid
    united with the well's part of its footprint from its floor up (a stair space spans both
    storeys), its ceiling the upper one.  Returns (room, note or None)."""
    from dataclasses import replace

    from shapely.geometry import Polygon

    from pcrecon.building.room_extent import grow_model

    if ceiling <= room.ceiling + 0.05:
        return room, None
    fp = Polygon(np.asarray(room.footprint)[:, :2]).buffer(0)
    shaft = fp.intersection(Polygon(np.asarray(stair.well)[:, :2]).buffer(0))
    if shaft.area < 0.1 * Polygon(np.asarray(stair.well)[:, :2]).area:
        return room, None
    model = room.model
    if model is not None and len(np.asarray(model.solid.faces)):
        model = grow_model(model, [(shaft, float(room.floor), ceiling)], fp)
        if model is None:
            return room, None
    note = (f"room {room.name}: holds the flight of stair {stair.id} and reaches up through its well "
            f"({shaft.area:.1f} m^2) to the ceiling of storey {stair.storey_to} at {ceiling:.3f} m")
    return replace(room, ceiling=ceiling, model=model), note


def _well_spaces(building, stairs, levels):
    """A stair space for each stair whose flight no room of its lower storey holds: the well, from the
    lower floor to the upper storey's ceiling, spanning both storeys (the room split cuts a stair room
    where its steps stand in the wall band).  New rooms take the next ids and the next names of
    their storey; nothing else is renumbered."""
    from dataclasses import replace

    from pcrecon.building.model import Room

    rooms, storeys, out, notes = list(building.rooms), list(building.storeys), [], []
    for s in stairs:
        up = levels[s.storey_to]
        ceiling = max(up.ceilings, default=up.elevation + (up.elevation - s.bottom))
        if s.room >= 0:
            # the room holding the flight reaches up through the well to the upper storey's ceiling
            out.append(s)
            k = next(i for i, r in enumerate(rooms) if r.id == s.room)
            rooms[k], note = _through_well(rooms[k], s, float(ceiling))
            notes += [note] if note else []
            continue
        k = s.storey_from
        name = f"{k:02d}.{sum(1 for r in rooms if r.storey == k) + 1:02d}"
        rid = max((r.id for r in rooms), default=-1) + 1
        rooms.append(Room(rid, name, k, np.asarray(s.well, float), float(s.bottom), float(ceiling), None,
                          np.zeros((0, 3)), "full"))
        storeys = [replace(st, rooms=tuple(st.rooms) + (rid,)) if st.index == k else st for st in storeys]
        out.append(replace(s, room=rid))
        notes.append(f"room {name}: the stair well of stair {s.id} (no room of storey {k} held its flight), "
                     f"from the floor at {s.bottom:.3f} m to the ceiling of storey {s.storey_to} at {ceiling:.3f} m")
    if all(a is b for a, b in zip(rooms, building.rooms)) and len(rooms) == len(building.rooms):
        return building, stairs, notes
    return replace(building, rooms=tuple(rooms), storeys=tuple(storeys)), tuple(out), notes


def slabs_over_wells(slabs: Sequence, stairs: Sequence, rooms: Sequence, spaces=frozenset()) -> tuple:
    """``slabs`` with each stair's well cut out of its upper floor slab and covered by the slabs
    that reach over or under it: the upper floor's, the next floor's or the roof over the upper
    storey, and, for a stair whose room is in ``spaces`` (room ids of the stair spaces of their own,
    :func:`_well_spaces`: no model, the lower storey's outline may stop at the well), the lower
    storey's floor."""
    from dataclasses import replace

    out = []
    for sl in slabs:
        holes = tuple(s.well for s in stairs if sl.kind == "floor" and sl.storey == s.storey_to)
        # the slab with the well and the one over the upper storey reach over the well (a storey's
        # outline is its rooms' and walls': the stair's part of it may be missing from it)
        cover = [s.well for s in stairs if sl.storey == s.storey_to and sl.kind == "floor"
                 or (sl.storey == s.storey_to + 1 and sl.kind == "floor") or (sl.storey == s.storey_to and sl.kind == "roof")
                 # under a stair space of its own (no room of the lower storey held the flight, so
                 # the lower storey's outline may stop at the well): the lower floor reaches under it
                 or (sl.storey == s.storey_from and sl.kind == "floor" and s.room in spaces)]
        fp = _covering(np.asarray(sl.footprint, float), cover)
        if holes or fp is not sl.footprint:
            sl = replace(sl, footprint=fp, holes=tuple(sl.holes) + holes)
        if holes and sl.thickness_from_scan:
            sl = replace(sl, bottom=_underside(rooms, sl, [s for s in stairs if s.storey_to == sl.storey]))
        out.append(sl)
    return tuple(out)


def with_stairs(building, xyz: np.ndarray, levels: Sequence, params: dict | None = None):
    """``building`` with its stairs found (:func:`find_stairs`), each well cut out of its slab as a hole,
    and the rooms holding the flight and above the well named on the stair."""
    from dataclasses import replace

    ext = [np.asarray(s.footprint, float) for s in building.slabs] + \
        [np.asarray(r.footprint, float) for r in building.rooms]
    seed = int((params or {}).get("seed", 0) or 0)
    # the building's wall directions: those of its largest reconstructed room
    models = sorted((r for r in building.rooms if r.model is not None), key=lambda r: (-r.area, r.id))
    angle = float(models[0].model.rotation) if models else None
    stairs, notes = find_stairs(xyz, levels, np.concatenate(ext), params, seed, angle)
    if not stairs and not notes:
        return building
    stairs = tuple(replace(s, room=_room_over(building.rooms, s.storey_from, s.well),
                           upper_room=_room_over(building.rooms, s.storey_to, s.well)) for s in stairs)
    held = {s.room for s in stairs}
    building, stairs, wnotes = _well_spaces(building, stairs, levels)
    spaces = {s.room for s in stairs} - held
    notes += wnotes
    slabs = slabs_over_wells(building.slabs, stairs, building.rooms, spaces)
    for s in stairs:
        notes.append(f"stair {s.id}: storeys {s.storey_from}-{s.storey_to}, {s.risers} risers of "
                     f"{s.riser * 1000:.0f} mm, going {s.going * 1000:.0f} mm, width {s.width:.2f} m "
                     f"({s.treads_seen} of {s.risers - 1} treads seen)")
    return replace(building, slabs=slabs, stairs=stairs, notes=tuple(building.notes) + tuple(notes))
