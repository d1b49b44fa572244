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
