"""Scanner stations and the levels they stand between (issue 17).

What points seen through openings cannot fake is where the scanner stood: the
room is the space around its stations.  Its floor is the horizontal plane the
scanner stands on (the densest plane below the head in the ring of floor the
scanner sees around its tripod), its ceiling the plane right above it.  The
ground outside, seen through a door a metre lower, and the top of a closed
outside world above the ceiling lie outside every station's column, so they
can never be taken for the room's floor or ceiling.

Stations come from the file where it records them (E57 poses, a per-point
``scan_index`` with the poses, a stations file) and are passed in; without
them :func:`estimate_stations` finds them in the scan itself.  (The estimator
of :mod:`pcrecon.deviation.visibility` needs the design's triangles to cast
rays against; a room scan has no design, so its evidence here is the scan's
own density: a terrestrial scanner samples the floor and ceiling right around
it far more densely than anything else, about as 1 / r^3.)

Thresholds (name: value, reason):

``STATION_CELL`` 0.2 m
    plan cell of the density image (finer than a tripod's blind cone, ~1 m).
``STATION_BLUR`` 0.5 m
    smoothing of that image: the blind cone under the scanner (radius about
    0.6 h) is a hole in the floor density; the blur fills it from the ring.
``STATION_MIN_PEAK`` 0.25
    a further station's peak must reach this fraction of the highest (a far
    station's ring is as dense as a near one's: it is the same scanner).
``STATION_MIN_SEP`` 2.0 m
    stations closer than this are one (a survey sets stations metres apart).
``COLUMN_RADIUS`` 2.5 m
    plan radius of a station's column: the floor ring a scanner on a 1.5 m
    tripod sees densely (elevations -60 to -30 degrees reach 0.9-2.6 m).
``LEVEL_MIN_SHARE`` 0.15
    the floor / ceiling must hold this share of the column's points on
    horizontal planes below / above the head (a desk top holds less).
``ESTIMATED_MIN_HEIGHT`` 1.5 m
    an estimated station's floor and ceiling are at least this far apart: a tripod head
    stands 1-1.8 m over its floor with the ceiling above it, so two planes closer than
    this are two ceilings (a soffit, a lowered ceiling beside the full height one), not a
    floor and a ceiling (a room with two ceiling heights whose floor ring, in the blind
    cone, holds fewer points than either ceiling had its "floor" 26 cm under its ceiling).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError

STATION_CELL = 0.2
STATION_BLUR = 0.5
STATION_MIN_PEAK = 0.25
STATION_MIN_SEP = 2.0
COLUMN_RADIUS = 2.5
LEVEL_MIN_SHARE = 0.15
ESTIMATED_MIN_HEIGHT = 1.5


@dataclass(frozen=True)
class StationLevels:
    """Floor and ceiling of each station.

    Parameters
    ----------
    stations : (k, 3) float64, metres (frame of the points given)
        z is the scanner head (estimated stations: midway between floor and ceiling).
    floors, ceilings : (k,) float64, metres
        Elevation of the plane each station stands on / under; NaN where undecided.
    estimated : bool
        True when the stations were estimated from the scan.
    """

    stations: np.ndarray
    floors: np.ndarray
    ceilings: np.ndarray
    estimated: bool


def _on_planes(z: np.ndarray, planes, band: float) -> tuple[np.ndarray, np.ndarray]:
    # index of the horizontal plane each point lies on (-1: none)
    pos = np.array([pl.position for pl in planes])
    which = np.full(len(z), -1, dtype=np.int64)
    if not len(pos):
        return which, pos
    j = np.clip(np.searchsorted(pos, z), 1, max(len(pos) - 1, 1))
    cand = np.stack([j - 1, np.minimum(j, len(pos) - 1)])
    d = np.abs(z[None, :] - pos[cand])
    best = cand[np.argmin(d, axis=0), np.arange(len(z))]
    which[np.min(d, axis=0) < band] = best[np.min(d, axis=0) < band]
    return which, pos


def estimate_stations(xyz: np.ndarray, horizontal, band: float, which: np.ndarray | None = None) -> np.ndarray:
    """Plan positions of the scanner stations from the density of horizontal-plane points.

    Parameters
    ----------
    xyz : (n, 3) float64, metres (a sample of the scan is enough)
    horizontal : list of :class:`~pcrecon.manhattan.extent.Plane` (axis 2)
    band : float, metres (half-width of a plane's point band)

    Returns
    -------
    (k, 2) float64 plan positions, densest first (k >= 1 when any plane has points).
    """
    import cv2

    if which is None:  # (station_levels passes the points' planes, found once)
        which, _ = _on_planes(xyz[:, 2], horizontal, band)
    xy = xyz[which >= 0, :2]
    if len(xy) < 50:
        return np.zeros((0, 2))
    lo = np.percentile(xy, 0.5, axis=0) - 1.0
    hi = np.percentile(xy, 99.5, axis=0) + 1.0
    shape = np.ceil((hi - lo) / STATION_CELL).astype(int) + 1
    if shape.prod() > 25_000_000:
        raise ReconstructionError(f"the scan spans {hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m in plan: "
                                  "too large for one room (is it in metres?)")
    c = np.floor((xy - lo) / STATION_CELL).astype(np.int64)
    ok = (c >= 0).all(axis=1) & (c < shape).all(axis=1)
    img = np.bincount(c[ok, 0] * shape[1] + c[ok, 1], minlength=int(shape.prod())).reshape(shape)
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), STATION_BLUR / STATION_CELL)
    peaks = []
    top = float(img.max())
    work = img.copy()
    r = int(np.ceil(STATION_MIN_SEP / STATION_CELL))
    for _ in range(16):
        i, j = np.unravel_index(int(np.argmax(work)), work.shape)
        if work[i, j] < STATION_MIN_PEAK * top or work[i, j] <= 0:
            break
        peaks.append(lo + (np.array([i, j]) + 0.5) * STATION_CELL)
        work[max(0, i - r): i + r + 1, max(0, j - r): j + r + 1] = 0
    return np.asarray(peaks, dtype=np.float64).reshape(-1, 2)


def station_levels(xyz: np.ndarray, horizontal, band: float, stations: np.ndarray | None = None) -> StationLevels:
    """Floor and ceiling of every station (known or estimated).

    For a station with a known head height, the floor is the horizontal plane below the head
    holding the most points of its column (at least ``LEVEL_MIN_SHARE`` of those below), the
    ceiling likewise above.  For an estimated station (no height) the two planes of its column
    with the most points are its floor (the lower) and ceiling (the upper).

    Parameters
    ----------
    xyz : (n, 3) float64, metres (pose or local frame; a sample of the scan)
    horizontal : list of Plane (axis 2), sorted by position
    band : float, metres
    stations : (k, 3) float64, optional (same frame as ``xyz``)

    Returns
    -------
    StationLevels
    """
    estimated = stations is None
    which, pos = _on_planes(xyz[:, 2], horizontal, band)
    if estimated:
        st2 = estimate_stations(xyz, horizontal, band, which)
        st = np.c_[st2, np.full(len(st2), np.nan)]
    else:
        st = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
    floors = np.full(len(st), np.nan)
    ceilings = np.full(len(st), np.nan)
    on = np.flatnonzero(which >= 0)  # (the columns are counted on the planes' points only)
    x_on, y_on, w_on = xyz[on, 0], xyz[on, 1], which[on]
    for k, s in enumerate(st):
        near = (x_on - s[0]) ** 2 + (y_on - s[1]) ** 2 < COLUMN_RADIUS ** 2
        cnt = np.bincount(w_on[near], minlength=len(pos)).astype(np.float64)
        if np.isnan(s[2]):
            if np.count_nonzero(cnt) < 2:
                continue
            two = _floor_and_ceiling(cnt, pos)
            floors[k], ceilings[k] = pos[two[0]], pos[two[1]]
            st[k, 2] = 0.5 * (pos[two[0]] + pos[two[1]])
            continue
        below = pos < s[2] - 0.3
        above = pos > s[2] + 0.1
        for mask, out in ((below, floors), (above, ceilings)):
            c = np.where(mask, cnt, 0.0)
            if c.sum() <= 0:
                continue
            i = int(np.argmax(c))
            if c[i] >= LEVEL_MIN_SHARE * c.sum():
                out[k] = pos[i]
    return StationLevels(st, floors, ceilings, estimated)


def _floor_and_ceiling(cnt: np.ndarray, pos: np.ndarray) -> tuple[int, int]:
    """Planes (lower, upper) of an estimated station's column: the pair holding the most of its
    points whose gap is at least ``ESTIMATED_MIN_HEIGHT``; no such pair: the two densest planes."""
    i, j = np.meshgrid(np.arange(len(pos)), np.arange(len(pos)), indexing="ij")
    ok = (pos[j] - pos[i] >= ESTIMATED_MIN_HEIGHT) & (cnt[i] > 0) & (cnt[j] > 0)
    if not ok.any():
        two = np.sort(np.argsort(-cnt, kind="stable")[:2])
        return int(two[0]), int(two[1])
    score = np.where(ok, cnt[i] + cnt[j], -1.0)
    b = int(np.argmax(score))  # (first in (i, j) order on ties: deterministic)
    return int(i.flat[b]), int(j.flat[b])
