"""Objects of a whole building's ``model.obj`` (written by :func:`pcrecon.export.obj.write_obj`).

One object (``o`` and ``g`` of one name) per room and per storey's walls, openings and slabs, storey
by storey, local frame (as the single-room OBJ):

* ``S<ss>_R<room name>_room``: the room's reconstructed solid (triangles), else its footprint from
  floor to ceiling (a partially observed room without a model);
* ``S<ss>_walls``: every wall body of the storey, joined as in the IFC
  (:mod:`pcrecon.export.building_layout`), as prisms (two polygons and a quad per side each);
* ``S<ss>_door_<id>_wall_<w>`` / ``S<ss>_window_<id>_wall_<w>``: each opening as one quad on its
  wall's axis plane (a round window: one polygon on its circle);
* ``S<ss>_stair_<id>``: each stair flight on its lower storey, a prism per tread (floor to tread);
* ``S<ss>_slab_<kind>_<id>``: each slab (floor, roof) as a prism (its stair wells are not cut out).
"""

from __future__ import annotations

import numpy as np

from pcrecon.building.model import Building
from pcrecon.export.building_layout import opening_outline, prism, to_plan, wall_bodies
from pcrecon.export.obj import checked_mesh
from pcrecon.geometry.polygons import counter_clockwise


def storey_prefix(k: int) -> str:
    """``S00``, ``S01``, ``S-1``: the storey part of object and layer names."""
    return f"S{k:02d}"


def room_object_name(room) -> str:
    return f"{storey_prefix(room.storey)}_R{room.name}_room"


def _flight(st) -> tuple:
    """(vertices, faces) of a stair flight: one prism per tread, from the floor to the tread."""
    a, e = np.asarray(st.start, float), np.asarray(st.end, float)
    d = (e - a) / max(float(np.linalg.norm(e - a)), 1e-12)
    n = np.array([-d[1], d[0]]) * (0.5 * st.width)
    verts, faces = [], []
    for i in range(1, st.risers):
        c0, c1 = a + d * ((i - 1) * st.going), a + d * (i * st.going)
        v, f = prism(counter_clockwise(np.array([c0 - n, c1 - n, c1 + n, c0 + n])), st.bottom, st.bottom + i * st.riser)
        base = sum(len(x) for x in verts)
        verts.append(v)
        faces += [tuple(base + j for j in face) for face in f]
    return np.vstack(verts), faces


def building_objects(b: Building) -> tuple:
    """(header comments (without ``#``), [(name, vertices, faces)]) of the building's OBJ."""
    objects = []
    bodies = wall_bodies(b.walls)
    walls_by_id = {w.id: w for w in b.walls}
    for s in b.storeys:
        for r in b.rooms_of(s.index):
            if r.model is not None and len(np.asarray(r.model.solid.faces)):
                v, f = checked_mesh(r.model.solid, f"room {r.name}'s solid")
                objects.append((room_object_name(r), v, [tuple(t) for t in f.tolist()]))
            else:
                objects.append((room_object_name(r), *prism(counter_clockwise(r.footprint), r.floor, r.ceiling)))
        verts, faces = [], []
        for w in (w for w in b.walls if w.storey == s.index):
            v, f = prism(to_plan(w, bodies[w.id].outline), w.bottom, w.top)
            base = sum(len(x) for x in verts)
            verts.append(v)
            faces += [tuple(base + i for i in face) for face in f]
        if verts:
            objects.append((f"{storey_prefix(s.index)}_walls", np.vstack(verts), faces))
        for o in b.openings:
            w = walls_by_id.get(o.wall)
            if w is not None and w.storey == s.index:
                ring = opening_outline(w, o)  # (a round window: a polygon on its circle)
                objects.append((f"{storey_prefix(s.index)}_{o.kind}_{o.id}_wall_{w.id}", ring,
                                [tuple(range(len(ring)))]))
        for st in (x for x in getattr(b, "stairs", ()) if x.storey_from == s.index):
            objects.append((f"{storey_prefix(s.index)}_stair_{st.id}", *_flight(st)))
        for sl in (x for x in b.slabs if x.storey == s.index):
            objects.append((f"{storey_prefix(s.index)}_slab_{sl.kind}_{sl.id}", *prism(counter_clockwise(sl.footprint), sl.bottom,
                                                                                       sl.top)))
    for name, v, _ in objects:
        if not np.isfinite(np.asarray(v, float)).all():
            from pcrecon.errors import InvalidParameter

            raise InvalidParameter(f"{name} has NaN/inf vertices; cannot write an OBJ")
    kinds = [o.kind for o in b.openings]
    header = [f"building: {len(b.storeys)} storeys, {len(b.rooms)} rooms, {len(b.walls)} walls",
              f"openings {len(b.openings)} ({kinds.count('door')} doors, {kinds.count('window')} windows)"]
    return header, objects
