"""Small multi-room test scenes for the building stages (until pcrecon.synth.building lands).

A storey of rooms off a corridor: the walls are one solid (the block minus the
rooms and the doorways), scanned from one station per room.  Truth: room boxes.
"""

from __future__ import annotations

import numpy as np

from pcrecon.synth.scanner import simulate
from pcrecon.synth.scene import manifold_boxes, manifold_to_mesh, scene_from_meshes

#: door leaf-less doorway size (m)
DOOR_W, DOOR_H = 0.9, 2.1
PARTITION = 0.12
EXTERIOR = 0.3


def storey_boxes(height: float = 2.7, z0: float = 0.0):
    """Three rooms north of a 1.6 m corridor, partitions 0.12 m; (rooms, doors) as (lo, hi) boxes."""
    t = PARTITION
    rooms = [((0.0, 0.0, z0), (9.0, 1.6, z0 + height))]  # corridor
    x = 0.0
    for w in (3.0, 2.6, 3.16):
        rooms.append(((x, 1.6 + t, z0), (x + w, 1.6 + t + 3.5, z0 + height)))
        x += w + t
    doors = []
    for (lo, hi) in rooms[1:]:
        cx = 0.5 * (lo[0] + hi[0])
        doors.append(((cx - DOOR_W / 2, 1.6 - 0.01, z0), (cx + DOOR_W / 2, 1.6 + t + 0.01, z0 + DOOR_H)))
    return rooms, doors


def storey_scan(step_deg: float = 0.6, seed: int = 0, rotation: float = 0.0, storeys: int = 1,
                slab: float = 0.25, height: float = 2.7, with_corridor_station: bool = True):
    """(cloud, stations local, truth room boxes) of a storey (or stacked storeys) of :func:`storey_boxes`."""
    rooms, doors, stations = [], [], []
    for s in range(storeys):
        z0 = s * (height + slab)
        r, d = storey_boxes(height, z0)
        rooms += r
        doors += d
        for k, (lo, hi) in enumerate(r):
            if k == 0 and not with_corridor_station:
                continue
            c = 0.5 * (np.asarray(lo) + np.asarray(hi))
            stations.append((c[0] + 0.31, c[1] - 0.17 * (k > 0), z0 + 1.5))
    lo = np.array([-EXTERIOR, -EXTERIOR, -slab])
    hi = np.array([9.0 + 3 * PARTITION + EXTERIOR - 0.12 * 2 + 0.0, 1.6 + PARTITION + 3.5 + EXTERIOR,
                   storeys * (height + slab)])
    hi[0] = max(r_[1][0] for r_ in rooms) + EXTERIOR
    block = manifold_boxes([(lo, hi)])
    solid = block - manifold_boxes(rooms + doors)
    v, t = manifold_to_mesh(solid)
    st = np.asarray(stations, dtype=np.float64)
    scene = scene_from_meshes([("walls", "wall", v, t)], st, rotation=rotation, name="storey")
    cloud = simulate(scene, step_deg=step_deg, seed=seed)
    st_local = scene.to_local(st) if hasattr(scene, "to_local") else st
    return cloud, np.asarray(st_local), rooms
