"""Lines of sight from a scanner station through a planar rectangle.

A scanner records the first surface each ray meets.  The points whose rays
(station -> point) pass within a rectangle's outline, seen from the station,
tell what lies there: rays ending *on* the rectangle's plane (hits), rays
ending in front of it (something stands between the station and the plane:
the plane is hidden there), and rays ending *beyond* it (the scanner saw
through: no surface there).  This holds at any point density: a wall 8 m
away sampled every 20 cm stops all its rays as surely as a wall sampled
every millimetre (issue 17: a sparse far wall is still a wall, a face at the
edge of a sparse ceiling footprint, with the real wall metres behind it, is
not).
"""

from __future__ import annotations

import numpy as np


def sight_counts(xyz: np.ndarray, station: np.ndarray, corners: np.ndarray, normal: np.ndarray,
                 reach: float, gap: float, margin: float = 0.0) -> tuple[int, int, int]:
    """Rays of ``xyz`` seen from ``station`` through a rectangle: (hits, before, beyond).

    Parameters
    ----------
    xyz : (n, 3) float64, points (same frame as the rest)
    station : (3,) float64, where the scanner stood
    corners : (4, 3) float64, the rectangle, ``corners[0] -> corners[1]`` one edge,
        ``corners[3]`` the corner above ``corners[0]`` (a wall face of a model)
    normal : (3,) float64, the rectangle's unit normal (either sense)
    reach : float, metres
        A point within ``reach`` of the plane is a hit.
    gap : float, metres
        A point more than ``gap`` beyond the plane (on the far side from the
        station) was seen through it; between ``reach`` and ``gap`` beyond is
        neither (the plane's waviness, a reveal, a skirting).
    margin : float, metres
        The rectangle shrunk by this on every side (its neighbours' points
        along its edges decide nothing).

    Returns
    -------
    (hits, before, beyond) : counts of points whose ray crosses the plane inside
    the (shrunk) rectangle; points behind the station (relative to the plane) are
    not counted.
    """
    P = np.asarray(xyz, dtype=np.float64)
    c = np.asarray(corners, dtype=np.float64)
    s = np.asarray(station, dtype=np.float64).reshape(3)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    ds = float((s - c[0]) @ n)
    if abs(ds) < 1e-6:
        return 0, 0, 0  # the station stands in the plane: it sees the plane edge-on
    if ds < 0:  # signed distances positive on the station's side
        n, ds = -n, -ds
    u = c[1] - c[0]
    w = float(np.linalg.norm(u))
    v = c[3] - c[0]
    h = float(np.linalg.norm(v))
    if w <= 2 * margin or h <= 2 * margin:
        return 0, 0, 0
    u /= w
    v /= h
    dp = (P - c[0]) @ n
    toward = dp < ds  # the ray runs toward the plane
    dp = dp[toward]
    t = ds / (ds - dp)  # station + t (p - station) lies in the plane
    q = s + t[:, None] * (P[toward] - s)
    a = (q - c[0]) @ u
    b = (q - c[0]) @ v
    inside = (a > margin) & (a < w - margin) & (b > margin) & (b < h - margin)
    d = dp[inside]
    hits = int(np.count_nonzero(np.abs(d) < reach))
    before = int(np.count_nonzero(d >= reach))
    beyond = int(np.count_nonzero(d < -gap))
    return hits, before, beyond


#: direction bins of :func:`seen_from`, degrees: about the angular step of a coarse
#: terrestrial scan (0.5-1 deg), so a bin holds a few returns of one surface
SEEN_BIN_DEG = 1.0
#: a point lies behind its bin's nearest return when farther by this share of that range
#: plus :data:`SEEN_BEHIND_M` (range noise, mixed pixels at a depth jump stay in front)
SEEN_BEHIND_SHARE = 0.10
SEEN_BEHIND_M = 0.10
#: plan sectors around the viewpoint (a terrestrial scanner sees all around itself)
SEEN_SECTORS = 8
#: points :func:`seen_from` looks at (a deterministic stride sample of larger clouds)
SEEN_SAMPLE = 400_000


def seen_from(xyz: np.ndarray, origin: np.ndarray) -> tuple[float, float]:
    """How well the points look like one scan taken from ``origin``: (behind share, thinnest sector).

    A scanner records the first surface along each ray, so in a single scan seen from
    its own station almost no point lies behind another in the same direction; a
    cloud merged from several stations (or seen from a place where no scanner stood)
    has points hidden behind walls and furniture from there.  The directions from
    ``origin`` are binned (:data:`SEEN_BIN_DEG` in azimuth and elevation); a point is
    *behind* when its range exceeds its bin's nearest by :data:`SEEN_BEHIND_SHARE`
    of it plus :data:`SEEN_BEHIND_M`.

    Measured on real scans (issue 20): PCL's room_scan1/2 seen from their origin
    0.3 % / 0.2 % behind; the same seen from 3 m away 9.9 %; the two merged 16 %;
    the first station alone of the synthetic samples 0.2-0.8 %, all stations merged
    5.8-38 % (held-out numbers: BENCHMARKS.md, issue 20; ``bench/viewpoint_stations.py``).

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    origin : (3,) float64, the candidate viewpoint (same frame)

    Returns
    -------
    behind : float in [0, 1], the share of points behind their bin's nearest return
    sector : float in [0, 1], the smallest share of the points in one of
        :data:`SEEN_SECTORS` plan sectors around ``origin`` (1 / SEEN_SECTORS when
        the points surround it evenly, 0 when the origin lies outside them)
    """
    P = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    P = P[:: max(1, len(P) // SEEN_SAMPLE)]
    d = P - np.asarray(origin, dtype=np.float64).reshape(3)
    r = np.linalg.norm(d, axis=1)
    d, r = d[r > 1e-9], r[r > 1e-9]
    if not len(r):
        return 1.0, 0.0
    n_az, n_el = int(round(360 / SEEN_BIN_DEG)), int(round(180 / SEEN_BIN_DEG))
    az = (np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi)
    el = (np.arcsin(np.clip(d[:, 2] / r, -1.0, 1.0)) + np.pi / 2) / np.pi
    ia = np.minimum((az * n_az).astype(np.int64), n_az - 1)
    key = ia * n_el + np.minimum((el * n_el).astype(np.int64), n_el - 1)
    nearest = np.full(n_az * n_el, np.inf)
    np.minimum.at(nearest, key, r)
    behind = float(np.mean(r > nearest[key] * (1 + SEEN_BEHIND_SHARE) + SEEN_BEHIND_M))
    sectors = np.bincount(ia * SEEN_SECTORS // n_az, minlength=SEEN_SECTORS)
    return behind, float(sectors.min() / len(r))
