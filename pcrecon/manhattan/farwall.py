"""The wall of a sparse far end, found from the lines of sight (issue 17).

The room's extent ends at the edge of the ceiling footprint (10 cm cells,
:func:`pcrecon.manhattan.extent.robust_extent`).  At a far end of a room
scanned from one station, 6-8 m away, the ceiling is seen at grazing
incidence: its scan rings lie 0.5 m and more apart, the footprint breaks up
and ends metres before the wall, and no dense wall plane lies near its edge.
Points do not say where the wall is by their density there, but the rays do:
a scanner records the first surface each ray meets, so the wall is the plane
where the rays through the room's cross-section *end* (most of what is seen
through it lies on it, little behind), whatever the spacing of its points
(:func:`pcrecon.geometry.sight.sight_counts`).  A plane short of the wall
lets the rays through to the wall behind it; an open end (a hall beyond)
lets them through everywhere, and stays open.

Thresholds (name: value, reason):

``FAR_STEP`` 0.05 m
    candidate planes this far apart (the hit band is +-``FAR_REACH``, so the
    steps leave no gap); the best candidate is then refined on the points.
``FAR_REACH`` 0.05 m
    a point this close to a candidate plane is a hit (a real scanner's range
    noise at 8 m, and a room's walls out of plumb by 1-2 degrees over 3 m).
``FAR_GAP`` 0.15 m
    a point this far behind the plane was seen through it; nearer behind is the
    wall's own spread (out of plumb, skirting, reveals), neither hit nor through.
``FAR_MARGIN`` 0.10 m
    the cross-section is shrunk by this (the floor, the ceiling and the side
    walls along its edges are not the wall).
``FAR_MIN_HITS`` 30
    fewest hits of a wall: a few stray points on a plane are no wall.
``FAR_MAX_THROUGH`` 0.5
    at most this share of the rays ending on or behind the plane may end behind
    it (windows and doors in the far wall let some through; a plane short of the
    wall lets nearly all of them through: 0.2-0.3 hits for 1 through on the real
    PCL room scans).
"""

from __future__ import annotations

import numpy as np

from pcrecon.geometry.sight import sight_counts

FAR_STEP = 0.05
FAR_REACH = 0.05
FAR_GAP = 0.15
FAR_MARGIN = 0.10
FAR_MIN_HITS = 30
FAR_MAX_THROUGH = 0.5
#: the ceiling must continue up to the wall: no stretch longer than this without a
#: ceiling point across the room (the real PCL scans leave 0.3 m at 7 m; a 2 degree step
#: under a ceiling 1.3 m above the scanner leaves 1 m at 8 m); an opening onto the outside
#: has no ceiling at the room's height beyond it, and the outside's walls, which stop
#: rays too, are no wall of the room
FAR_CEILING_GAP = 1.5
#: half-height of the ceiling band (a real scan's far ceiling lies up to 10 cm off its
#: level near the station: extent.CEILING_FOOTPRINT_BAND)
FAR_CEILING_BAND = 0.2
#: largest sample of the scan the candidates are counted on
FAR_SAMPLE = 60_000


def _counts(P: np.ndarray, stations: np.ndarray, axis: int, rho: float, other: tuple, z: tuple):
    o = 1 - axis
    c = np.zeros((4, 3))
    c[:, axis] = rho
    c[[0, 3], o], c[[1, 2], o] = other
    c[[0, 1], 2], c[[2, 3], 2] = z
    n = np.zeros(3)
    n[axis] = 1.0
    tot = np.zeros(3, dtype=np.int64)
    for s in stations:
        tot += sight_counts(P, s, c, n, FAR_REACH, FAR_GAP, FAR_MARGIN)
    return tot  # hits, before, beyond


def wall_beyond(P: np.ndarray, stations, axis: int, side: str, edge: float, other: tuple,
                z: tuple, inset: float = 0.0) -> float | None:
    """Position of the wall beyond a footprint edge with no wall, or None (an open end).

    Parameters
    ----------
    P : (n, 3) float64, pose frame (a sample of the scan)
    stations : (k, 3) float64 or None, pose frame
    axis : 0 or 1, the axis the side bounds
    side : "min" or "max"
    edge : float, the footprint's edge on that side
    other : (lo, hi) the room's extent along the other horizontal axis
    z : (floor, ceiling)
    inset : float, metres
        The search starts this far inside the edge (a footprint of sparse ceiling
        rings can end beyond the wall as well as before it).

    Returns
    -------
    float or None
        The nearest plane beyond ``edge`` (outward from every station) where the
        rays end (:data:`FAR_MAX_THROUGH`), refined to the candidate with most hits
        within ``FAR_REACH`` of it; None without stations or when the rays pass
        through every candidate (nothing closes that side).
    """
    if stations is None or not len(stations):
        return None
    st = np.asarray(stations, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    if len(P) > FAR_SAMPLE:
        P = P[:: len(P) // FAR_SAMPLE]
    sign = 1.0 if side == "max" else -1.0
    far = P[:, axis] * sign
    # only what lies outward of the edge can be the wall beyond it
    if not np.any(far > sign * edge - inset):
        return None
    top = float(np.max(far))
    o = 1 - axis
    strip = (P[:, o] > other[0] + FAR_MARGIN) & (P[:, o] < other[1] - FAR_MARGIN)
    ceil = np.sort(far[strip & (np.abs(P[:, 2] - z[1]) < FAR_CEILING_BAND) & (far > sign * edge - inset)])
    if not ceil.size or ceil[0] - (sign * edge - inset) > FAR_CEILING_GAP:
        return None
    # the ceiling reaches as far as its points follow each other without a long gap
    gaps = np.flatnonzero(np.diff(ceil) > FAR_CEILING_GAP)
    ceiling_end = float(ceil[gaps[0]] if gaps.size else ceil[-1])
    top = min(top, ceiling_end + FAR_CEILING_GAP)
    rhos = sign * np.arange(sign * edge - inset, top + FAR_STEP, FAR_STEP)
    for k, rho in enumerate(rhos):
        hits, _, beyond = _counts(P, st, axis, float(rho), other, z)
        if hits >= FAR_MIN_HITS and beyond <= FAR_MAX_THROUGH * (hits + beyond):
            # the densest of this candidate and the next ones within the hit band
            near = [float(r) for r in rhos[k:k + 3]]
            hit = [_counts(P, st, axis, r, other, z)[0] for r in near]
            best = near[int(np.argmax(hit))]
            # refined on the points: the median of the hits of the best candidate
            v = P[:, axis]
            sel = (np.abs(v - best) < FAR_REACH) & (P[:, o] > other[0] + FAR_MARGIN) & \
                  (P[:, o] < other[1] - FAR_MARGIN) & (P[:, 2] > z[0] + FAR_MARGIN) & (P[:, 2] < z[1] - FAR_MARGIN)
            return float(np.median(v[sel])) if np.count_nonzero(sel) >= FAR_MIN_HITS else best
    return None


def close_far_sides(xyz: np.ndarray, stations, open_sides: list, lo: np.ndarray, hi: np.ndarray, z: tuple,
                    inset: float, walls: dict) -> list:
    """The open sides of a room's extent closed by the wall where the rays end (:func:`wall_beyond`).

    ``open_sides`` (names such as ``"xmax"``), ``lo`` / ``hi`` (the extent, bounded by the
    footprint on the open sides) and ``walls`` (axis -> sorted list of
    :class:`pcrecon.manhattan.extent.Plane`) are updated in place: a side whose wall is
    found is bounded by it, and the wall joins that axis's planes.  Returns the sides closed.
    """
    from pcrecon.manhattan.extent import Plane

    closed = []
    for side in list(open_sides):
        axis, end = "xyz".index(side[0]), side[1:]
        bound = hi if end == "max" else lo
        o = 1 - axis
        pos = wall_beyond(xyz, stations, axis, end, float(bound[axis]), (float(lo[o]), float(hi[o])), z,
                          inset=inset)
        if pos is None:
            continue
        bound[axis] = pos
        walls[axis].append(Plane(axis, pos, 0, 0.0))
        walls[axis].sort(key=lambda pl: pl.position)
        open_sides.remove(side)
        closed.append(side)
    return closed
