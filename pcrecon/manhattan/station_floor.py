"""The floor on the scanner's side of a partition (issue 17).

A scanner stands on the floor of its room: that floor is seen all round it, up to the room's
walls.  When the room's extent runs through a door in a wall plane and every floor point of
the extent lies beyond that plane, on the side away from the stations, the floor is a
neighbour's, seen through the door; the scanner's own room has no floor in the scan (Duplex
B205, a utility room with no floor slab: the model took in the 0.8 m room beyond its corner
door and stood on that room's floor).  A box would then be the neighbour's room with the
scanner's ceiling.  This never closes a room: it refuses, by name, a room whose stations stand
over no floor at all, which a single room with its scanner on its own floor cannot be.  It
refuses only where the feet of the walls on the stations' side were seen (the scanner looked
down to the floor's height there): a floor hidden in the scanner's blind cone is no evidence.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import ReconstructionError

#: half-height (m) of the band of floor points around the floor plane: a level floor's noise
#: and the scanner's levelling (0.5 deg over 2 m: 2 cm); a step or a sill beyond is not floor
FLOOR_BAND = 0.03
#: a horizontal plane this far (m) below the lowest station may be the floor it stands on (a
#: scanner's head is 1-2 m above its floor): every such plane counts, so that a table top, a
#: step or a sunken part on the stations' side keeps the room
BELOW_STATION = 0.3
#: points this close (m) to a wall plane are its foot, not floor
WALL_MARGIN = 0.1
#: plan cell (m) of the floor image, and the points a cell needs (a mixed pixel is one point)
CELL = 0.1
CELL_POINTS = 3
#: the partition lies at least this far (m) inside the extent's bounds: a plane at the bound
#: is the room's own wall
INSIDE = 0.3
#: floor seen on the stations' side below this area (m^2) counts as none (a few stray returns
#: from the sill of the door), and beyond it at least this area: a real floor, not a ledge
NONE_AREA = 0.05
FLOOR_AREA = 0.5
#: the walls' feet (points at the floor's height by the walls) seen on the stations' side over
#: at least this many cells' area (m^2: 0.5 m of foot): the scanner looked down to the floor's
#: height there, so a floor in front of those feet would have been seen.  A tripod scanner's
#: blind cone (30 deg round the nadir: 0.8 m of floor under a head 1.4 m high) hides the whole
#: floor of a WC, but then it hides the near walls' feet too, and the room is kept
FEET_AREA = 0.05


def _floor_area(pts: np.ndarray, lo: np.ndarray) -> float:
    if not len(pts):
        return 0.0
    c = np.floor((pts[:, :2] - lo[:2]) / CELL).astype(np.int64)
    _, counts = np.unique(c, axis=0, return_counts=True)
    return float((counts >= CELL_POINTS).sum()) * CELL ** 2


def refuse_floor_beyond_partition(xyz: np.ndarray, lo: np.ndarray, hi: np.ndarray, horizontal: list,
                                  stations: np.ndarray | None, walls: dict) -> None:
    """Raise when every floor point inside ``lo``..``hi`` lies beyond a wall plane from the stations.

    ``horizontal``: the horizontal planes (``.position``) inside the walls; those more than
    ``BELOW_STATION`` below the lowest station are the floors looked for.  ``walls``: axis
    (0, 1) -> the dominant wall planes of the extent.
    """
    if stations is None or not len(stations):
        return
    floors = [p.position for p in horizontal if p.position < stations[:, 2].min() - BELOW_STATION]
    if not floors:
        return
    floor = min(floors)
    near = np.all((xyz[:, :2] > lo[:2] - WALL_MARGIN) & (xyz[:, :2] < hi[:2] + WALL_MARGIN), axis=1)
    on = np.zeros(len(xyz), dtype=bool)
    for f in floors:
        on |= np.abs(xyz[:, 2] - f) < FLOOR_BAND
    pts = np.compress(near & on, xyz, axis=0)
    foot = ~np.all((pts[:, :2] > lo[:2] + WALL_MARGIN) & (pts[:, :2] < hi[:2] - WALL_MARGIN), axis=1)
    for axis in (0, 1):
        for p in walls[axis]:
            foot |= np.abs(pts[:, axis] - p.position) < WALL_MARGIN
    pts, feet = pts[~foot], pts[foot]
    for axis in (0, 1):
        for p in walls[axis]:
            q = p.position
            if not lo[axis] + INSIDE < q < hi[axis] - INSIDE:
                continue
            side = np.sign(stations[:, axis] - q)
            if not (np.all(side < 0) or np.all(side > 0)):
                continue  # stations on both sides: the room spans the plane
            mine = (pts[:, axis] - q) * side[0] > 0
            if _floor_area(pts[mine], lo) >= NONE_AREA or _floor_area(pts[~mine], lo) < FLOOR_AREA:
                continue
            if _floor_area(feet[(feet[:, axis] - q) * side[0] > 0], lo) < FEET_AREA:
                continue  # (the walls' feet unseen there too: the floor may lie in the scanner's blind cone)
            raise ReconstructionError(
                f"no floor on the scanner's side of the wall plane {'xy'[axis]} = {q:.2f} m (pose frame): the "
                f"floor at {floor:.2f} m is seen only beyond it, through its opening (the next room's floor); "
                "the scanner's own room has no floor in the scan, though the feet of its walls are (not scanned, or "
                "missing from the scene), so the room cannot be closed")
