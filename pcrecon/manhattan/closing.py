"""A partition that closes the room under a ceiling it shares with the next room (issue 17).

The room's extent ends at the edge of the ceiling footprint
(:func:`pcrecon.manhattan.extent.robust_extent`).  Where one ceiling runs on over a
partition into the next room (a suspended ceiling over a utility room and the bathroom next
to it, the partition's head in the ceiling band), the footprint runs on through the door,
and the next room's far wall is taken for the room's: the outline then takes in what is
seen through the door.  A plane between the stations and that edge closes the room when it
is built like a wall with an opening in it, not like the end of an L's notch or a beam:

- at the ceiling it spans the room's width (the wall over the door, its lintel: the room
  seen beyond it is seen *through* the plane);
- low down it stands over a good part of the width (the wall beside the door; a beam or a
  bulkhead has nothing there).

An L-shaped room's notch wall leaves the other arm open at the ceiling, and stays.

Thresholds (name: value, reason):

``CLOSE_BAND`` 0.03 m
    a point this close to the plane is on it (range noise and out-of-plumb walls).
``CLOSE_CELL`` 0.1 m
    cells along the plane's width (a 0.8 m door is 8 of them; the sample's points on a
    wall lie a few cm apart).
``CLOSE_TOP`` 0.35 m
    the band under the ceiling that holds the lintel (door heads lie 0.2-0.6 m below it).
``CLOSE_TOP_SHARE`` 0.85
    of the width covered in the top band: the lintel runs the whole width, broken only by
    a stray missing cell.
``CLOSE_LOW`` (0.1, 1.0) m above the floor
    the band beside a door (a skirting and furniture feet below 0.1 m are left out).
``CLOSE_LOW_SHARE`` 0.25
    of the width covered there: a 0.9 m door in a 1.2 m wall leaves a quarter.
``CLOSE_MIN_WIDTH`` 0.5 m
    the room's width across the plane: narrower, a door fills the wall.
"""

from __future__ import annotations

import numpy as np

CLOSE_BAND = 0.03
CLOSE_CELL = 0.1
CLOSE_TOP = 0.35
CLOSE_TOP_SHARE = 0.85
CLOSE_LOW = (0.1, 1.0)
CLOSE_LOW_SHARE = 0.25
CLOSE_MIN_WIDTH = 0.5


def closing_sides(xyz: np.ndarray, walls: dict, st: np.ndarray | None, open_sides: list, lo: np.ndarray,
                  hi: np.ndarray, zband: tuple) -> list:
    """Move each bounding side of ``lo``/``hi`` in to the nearest closing partition past the stations.

    Parameters
    ----------
    xyz : (n, 3) float64, pose frame (a sample of the scan)
    walls : axis (0, 1) -> list of Plane, the dominant vertical planes
    st : (k, 3) float64 or None, the stations (pose frame); None: nothing is moved
    open_sides : sides ("xmin", ...) with no wall (left as they are)
    lo, hi : (3,) float64, modified in place
    zband : (floor, ceiling) heights of the wall search

    Returns
    -------
    list of str: the sides moved ("ymax", ...).
    """
    from pcrecon.manhattan.extent import STATION_CLEARANCE

    if st is None or not len(st):
        return []
    moved = []
    zl, zt = zband
    for axis in (0, 1):
        other = 1 - axis
        width = hi[other] - lo[other]
        if width < CLOSE_MIN_WIDTH:
            continue
        for side, bound in (("min", lo), ("max", hi)):
            if f"{'xyz'[axis]}{side}" in open_sides:
                continue
            s0, s1 = (bound[axis], st[:, axis].min()) if side == "min" else (st[:, axis].max(), bound[axis])
            cand = [pl.position for pl in walls[axis] if s0 + CLOSE_BAND < pl.position < s1 - CLOSE_BAND
                    and np.all(np.abs(st[:, axis] - pl.position) > STATION_CLEARANCE)]
            # nearest to the stations first
            cand.sort(key=lambda c: -c if side == "min" else c)
            for c in cand:
                if _closes(xyz, axis, c, lo[other], hi[other], zl, zt):
                    bound[axis] = c
                    moved.append(f"{'xyz'[axis]}{side}")
                    break
    return moved


def _closes(xyz: np.ndarray, axis: int, c: float, a: float, b: float, zl: float, zt: float) -> bool:
    # the plane coord[axis] = c spans a..b along the other axis at the ceiling, and a share of it low down
    other = 1 - axis
    on = np.abs(xyz[:, axis] - c) < CLOSE_BAND
    on &= (xyz[:, other] > a) & (xyz[:, other] < b)
    p = np.compress(on, xyz, axis=0)
    n = max(1, int(np.floor((b - a) / CLOSE_CELL)))
    cells = np.clip(np.floor((p[:, other] - a) / CLOSE_CELL).astype(np.int64), 0, n - 1)
    top = (p[:, 2] > zt - CLOSE_TOP) & (p[:, 2] < zt - CLOSE_BAND)
    low = (p[:, 2] > zl + CLOSE_LOW[0]) & (p[:, 2] < zl + CLOSE_LOW[1])
    top_share = np.unique(cells[top]).size / n
    low_share = np.unique(cells[low]).size / n
    return bool(top_share >= CLOSE_TOP_SHARE and low_share >= CLOSE_LOW_SHARE)
