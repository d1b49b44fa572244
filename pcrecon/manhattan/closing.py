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
- over a good part of the width it stands from the floor to the ceiling (the wall beside
  the door; a step of the ceiling, a bulkhead or a beam has nothing low down).

An L-shaped room's notch wall leaves the other arm open at the ceiling, and stays; so does a
wing under a lower ceiling (its soffit spans the width like a lintel, but beyond it there is
no ceiling at the room's height).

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
``CLOSE_FULL_HEIGHT`` 0.8
    a column (``CLOSE_CELL`` wide) of the plane stands from the floor to the ceiling when
    this share of its ``CLOSE_CELL`` height bins hold points (furniture in front of the
    wall, a switch or a shadow leave a few empty).
``CLOSE_LOW_SHARE`` 0.25
    of the width standing so: a 0.9 m door in a 1.2 m wall leaves a quarter.
``CLOSE_MIN_WIDTH`` 0.5 m
    the room's width across the plane: narrower, a door fills the wall.
``CLOSE_CEILING_BAND`` 0.05 m, ``CLOSE_BEYOND_AREA`` 0.2 m^2
    beyond the plane the ceiling runs on within this of the room's ceiling height over at
    least this area: the next room under the same ceiling (a wing under a lower ceiling,
    whose soffit looks like a lintel, is the room's own).
"""

from __future__ import annotations

import numpy as np

CLOSE_BAND = 0.03
CLOSE_CELL = 0.1
CLOSE_TOP = 0.35
CLOSE_TOP_SHARE = 0.85
CLOSE_LOW_SHARE = 0.25
CLOSE_FULL_HEIGHT = 0.8
CLOSE_MIN_WIDTH = 0.5
CLOSE_CEILING_BAND = 0.05
CLOSE_BEYOND_AREA = 0.2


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
                if _closes(xyz, axis, c, lo[other], hi[other], zl, zt) and \
                        _same_ceiling_beyond(xyz, axis, c, bound[axis], lo[other], hi[other], zt):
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
    top_share = np.unique(cells[top]).size / n
    if top_share < CLOSE_TOP_SHARE:
        return False
    # the wall beside the door stands from the floor to the ceiling: columns whose height bins
    # are filled (a step of the ceiling, a bulkhead or a beam has none)
    nz = max(1, int(np.floor((zt - zl) / CLOSE_CELL)))
    rows = np.floor((p[:, 2] - zl) / CLOSE_CELL).astype(np.int64)
    inz = (rows >= 0) & (rows < nz)
    filled = np.zeros((n, nz), dtype=bool)
    filled[cells[inz], rows[inz]] = True
    full = np.count_nonzero(filled.mean(axis=1) >= CLOSE_FULL_HEIGHT) / n
    return bool(full >= CLOSE_LOW_SHARE)


def _same_ceiling_beyond(xyz: np.ndarray, axis: int, c: float, bound: float, a: float, b: float, zt: float) -> bool:
    # beyond the plane (towards the old bound) the ceiling runs on at the room's height: the next
    # room under the shared ceiling, seen through the door (an alcove or a wing under a lower
    # ceiling, whose soffit is the "lintel", belongs to the room and has none)
    other = 1 - axis
    lo_, hi_ = sorted((c, bound))
    sel = (xyz[:, axis] > lo_ + CLOSE_CELL) & (xyz[:, axis] < hi_ - CLOSE_CELL)
    sel &= (xyz[:, other] > a) & (xyz[:, other] < b) & (np.abs(xyz[:, 2] - zt) < CLOSE_CEILING_BAND)
    q = np.compress(sel, xyz[:, :2], axis=0)
    cells = np.unique(np.floor(q / CLOSE_CELL).astype(np.int64), axis=0) if len(q) else q
    return len(cells) * CLOSE_CELL ** 2 >= CLOSE_BEYOND_AREA
