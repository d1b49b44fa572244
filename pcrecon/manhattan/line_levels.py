"""Where a plan line of a room outline lies: the robust level of its points, and the wall surface
in front of a line that lies on no surface of its own (used by :mod:`pcrecon.manhattan.boundary`).

Lengths in metres, in the outline's 2-D frame (``col`` across the line, ``other`` along it).
"""

from __future__ import annotations

import numpy as np

#: points a plane in front of a line must hold before the line moves onto it (a surface, not
#: a few scan lines of a sill; :func:`surface_inward`)
SURFACE_MIN_POINTS = 30
#: m^2: a line whose own points cover this (cells of SURFACE_CELL with 6 of 8 neighbours) lies
#: on a surface and stays (a 25 cm strip of wall above a tall wardrobe along 1 m)
SURFACE_OWN_AREA = 0.2
SURFACE_CELL = 0.1
#: m: the line's own surface is looked for this far behind it too (a sparse wall's mode set a
#: few cm in front of it: room_scan2, 7 cm spacing, 4 cm)
SURFACE_BEHIND = 0.05


def robust_level(values: np.ndarray, guess: float, band: float, sigma: float) -> tuple[float, int]:
    # Mode-seeking mean: histogram peak within the band, then the mean of the
    # points within +-2.5 sigma of it, iterated (clutter and the other walls'
    # points near a corner fall outside the window and do not bias the line).
    # Returns (guess, 0) when there is no surface: the points in the band are
    # spread evenly (e.g. an occluded stair riser seen in YZ, where only the
    # side walls project), and a "mode" would be a random value.
    v = values[np.abs(values - guess) < band]
    if v.size < 10:
        return guess, 0
    b = max(sigma, 1e-3)
    nb = max(3, int(np.ceil(2 * band / b)))
    h, edges = np.histogram(v, bins=nb, range=(guess - band, guess + band))
    hs = np.convolve(h, [1, 2, 3, 2, 1], mode="same")
    c = 0.5 * (edges[:-1] + edges[1:])[int(np.argmax(hs))]
    win = 2.5 * sigma
    for _ in range(3):
        s = v[np.abs(v - c) < win]
        if s.size < 3:
            break
        c = float(np.mean(s))
    support = int(np.sum(np.abs(v - c) < win))
    uniform = v.size * min(1.0, 2 * win / (2 * band))
    if support < 3.0 * uniform or support < 10:
        return guess, 0
    return float(c), support


def surface_inward(col: np.ndarray, other: np.ndarray, rho: float, inward: float, along: tuple,
                    depth: float, ratio: float, sigma: float,
                    third: np.ndarray | None = None) -> tuple[float, int] | None:
    # The wall surface in front of a line that lies on no surface of its own.  Where a wall is
    # mostly openings (a 4.8 m window and a door in a 5.8 m wall) and their heads reach the
    # ceiling-level band, the silhouette runs along the reveals' outer ends: the line then sits
    # on the scan lines of sills, soffits and jambs crossing it (evenly spread in depth), while
    # the surface the piers and heads share lies up to a wall's thickness inward.  That plane
    # explains the wall's points; the reveals behind it are openings.  A wall face that has
    # points of its own (a wall behind a low cabinet, a wall above a radiator) keeps its line:
    # the plane inward must hold ``ratio`` times the line's own points, and (given ``third``,
    # the plane's missing coordinate) the line's own points must not cover a patch of
    # SURFACE_OWN_AREA (the wall above a tall wardrobe: few points, but a surface; crossing
    # surfaces cover lines of cells only).
    win = 2.5 * max(sigma, 1e-3)
    s_lo, s_hi = along
    sel = np.flatnonzero((other > s_lo) & (other < s_hi))
    d = (col[sel] - rho) * inward  # > 0: into the room
    near = (d > -SURFACE_BEHIND) & (d < depth)
    sel, d = sel[near], d[near]
    on = np.abs(d) < win
    # the line's own points: the densest slab of 2 win at the line or just behind it (a
    # sparse wall's mode may be missed by a few cm: its plane is still there)
    back = np.sort(d[d < win])
    own = int(np.max(np.searchsorted(back, back + 2 * win) - np.arange(len(back)))) if len(back) else 0
    ahead = d[d >= 2 * win]
    if ahead.size < 10:
        return None
    half = 0.5 * (depth - 2 * win)
    c, sup = robust_level(ahead, 2 * win + half, half, sigma)
    if sup < SURFACE_MIN_POINTS or sup < ratio * max(own, 1):
        return None
    if third is not None and own >= 10:
        from pcrecon.manhattan.extent import patch_area

        uv = np.stack([other[sel[on]], third[sel[on]]], axis=1)
        if patch_area(uv, SURFACE_CELL) >= SURFACE_OWN_AREA:
            return None
    return rho + inward * c, sup
