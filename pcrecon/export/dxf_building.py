"""Lines and layers of a whole building's ``wireframe.dxf`` (written by :func:`pcrecon.export.dxf.write_dxf`).

Global coordinates (as the single-room DXF), one layer per room and per storey's walls, doors,
windows and slabs (the standard ``ROOM_EDGES``, ``DOORS``, ``WINDOWS`` layers stay, empty):

* ``S<ss>_R<room name>_room``: the room's reconstructed wireframe, else its footprint prism's edges;
* ``S<ss>_walls``: the edges of every joined wall body (:mod:`pcrecon.export.building_layout`);
* ``S<ss>_doors`` / ``S<ss>_windows``: each opening's rectangle on its wall's axis plane;
* ``S<ss>_slabs``: the edges of the floor and roof slabs.
"""

from __future__ import annotations

import numpy as np

from pcrecon.building.model import Building
from pcrecon.errors import InvalidParameter
from pcrecon.export.building_layout import opening_outline, prism_edges, to_plan, wall_bodies
from pcrecon.export.obj_building import room_object_name, storey_prefix
from pcrecon.geometry.polygons import counter_clockwise

#: ACI colour of each kind of building layer
LAYER_COLOURS = {"room": 7, "walls": 8, "doors": 3, "windows": 5, "slabs": 9}


def _room_edges(r) -> np.ndarray:
    m = r.model
    if m is not None and len(np.asarray(m.wireframe).reshape(-1, 2, 3)):
        return np.asarray(m.wireframe, float).reshape(-1, 2, 3)
    return prism_edges(counter_clockwise(r.footprint), r.floor, r.ceiling)


def building_edges(b: Building) -> tuple:
    """Global edges (e, 2, 3), the layer of each, and the layers beyond dxf.LAYERS (name, ACI colour)."""
    groups = []  # (layer, colour, edges)
    bodies = wall_bodies(b.walls)
    walls_by_id = {w.id: w for w in b.walls}
    for s in b.storeys:
        pre = storey_prefix(s.index)
        for r in b.rooms_of(s.index):
            groups.append((room_object_name(r), LAYER_COLOURS["room"], _room_edges(r)))
        walls = [w for w in b.walls if w.storey == s.index]
        groups.append((f"{pre}_walls", LAYER_COLOURS["walls"],
                       [prism_edges(to_plan(w, bodies[w.id].outline), w.bottom, w.top) for w in walls]))
        for kind in ("door", "window"):
            quads = [opening_outline(walls_by_id[o.wall], o) for o in b.openings
                     if o.kind == kind and o.wall in walls_by_id and walls_by_id[o.wall].storey == s.index]
            groups.append((f"{pre}_{kind}s", LAYER_COLOURS[f"{kind}s"],
                           [np.stack([q, np.roll(q, -1, axis=0)], axis=1) for q in quads]))
        groups.append((f"{pre}_slabs", LAYER_COLOURS["slabs"],
                       [prism_edges(counter_clockwise(x.footprint), x.bottom, x.top) for x in b.slabs if x.storey == s.index]))
    edges, layers, extra = [], [], []
    for name, colour, parts in groups:
        e = np.concatenate([np.asarray(p, float).reshape(-1, 2, 3) for p in parts]) if len(parts) else np.zeros((0, 2, 3))
        if not len(e):
            continue
        extra.append((name, colour))
        edges.append(e)
        layers += [name] * len(e)
    g = np.concatenate(edges) if edges else np.zeros((0, 2, 3))
    if not np.isfinite(g).all():
        raise InvalidParameter("the building's wireframe contains NaN/inf coordinates; cannot write a DXF")
    return g + np.asarray(b.offset, float).reshape(3), layers, extra
