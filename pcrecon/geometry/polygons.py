"""Plane polygons and 2D point sets: signed area and orientation, hull, minimum-area
rectangle, containment.

Array functions on (n, 2) float64 coordinates in metres.  Containment and
simplification go through shapely (a runtime dependency) rather than a
hand-written crossing-number test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter, ReconstructionError
from pcrecon.geometry.transforms import fold_angle


@dataclass(frozen=True)
class MinAreaRect:
    """Minimum-area enclosing rectangle of a 2D point set.

    Parameters
    ----------
    angle : float, radians in (-pi/4, pi/4]
        Rotation about Z that makes the rectangle axis-aligned
        (``rotate_xy(p, angle)`` aligns it).  Of the four equivalent angles
        (Manhattan ambiguity) the one with the smallest absolute value is kept.
    area : float, square metres
    size : (2,) float64, metres
        Side lengths along x and y after rotation.
    centre : (2,) float64, metres
        Centre of the rectangle in the input frame.
    """

    angle: float
    area: float
    size: np.ndarray
    centre: np.ndarray


def polygon_area(poly: np.ndarray) -> float:
    """Signed area (m^2) of a (k, 2) polygon, or of the XY projection of a (k, 3) one; positive
    when counter-clockwise."""
    p = np.asarray(poly, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def counter_clockwise(poly) -> np.ndarray:
    """(k, 2) float64 copy of a polygon's vertices, reversed when they run clockwise.

    ``poly`` is (k, 2) or (k, 3) (z is dropped: exporters and the synthetic truth want the plan
    ring).  A ring without a positive area (zero: collinear, repeated or fewer than three
    vertices; NaN) has no orientation to find and comes back reversed, as all three former
    copies of this function did; callers pass rooms, slabs and holes of positive area.
    """
    p = np.asarray(poly, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 2:
        raise InvalidParameter(f"polygon must be (k, 2) or (k, 3) vertices, got shape {p.shape}")
    p = p[:, :2]
    return p.copy() if polygon_area(p) > 0 else p[::-1].copy()


def convex_hull(xy: np.ndarray) -> np.ndarray:
    """Convex hull by Andrew's monotone chain.

    Parameters
    ----------
    xy : (n, 2) float64

    Returns
    -------
    (h, 2) float64
        Hull vertices counter-clockwise, no repeated first vertex, collinear
        points dropped.
    """
    pts = np.unique(np.asarray(xy, dtype=np.float64), axis=0)  # sorted by x then y
    if len(pts) < 3:
        return pts

    def half(points: np.ndarray) -> list:
        chain: list = []
        for p in points:
            while len(chain) >= 2:
                o, a = chain[-2], chain[-1]
                if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                    chain.pop()
                else:
                    break
            chain.append(p)
        return chain

    # Python loop over the points: reduce first to the x-extreme candidates per
    # unique x (only the min and max y of each x can be on the hull).
    lower = half(pts)
    upper = half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _hull_candidates(xy: np.ndarray) -> np.ndarray:
    # Only the lowest and highest point of each x column can lie on the hull;
    # this cuts a 10 cm virtual-point set from ~1e5 to ~1e3 points before the
    # Python-level monotone chain.
    xy = np.asarray(xy, dtype=np.float64)
    order = np.lexsort((xy[:, 1], xy[:, 0]))
    s = xy[order]
    first = np.ones(len(s), dtype=bool)
    first[1:] = s[1:, 0] != s[:-1, 0]
    last = np.ones(len(s), dtype=bool)
    last[:-1] = s[1:, 0] != s[:-1, 0]
    return s[first | last]


def min_area_rectangle(xy: np.ndarray) -> MinAreaRect:
    """Exact minimum-area rectangle by rotating calipers over the hull edges.

    Parameters
    ----------
    xy : (n, 2) float64, metres

    Returns
    -------
    MinAreaRect
    """
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 3:
        raise ReconstructionError(f"pose normalisation needs at least 3 distinct points in plan, got {len(xy)}")
    hull = convex_hull(_hull_candidates(xy))
    if len(hull) < 3:
        raise ReconstructionError("the points are collinear in plan (a single line): nothing to reconstruct")
    edges = np.roll(hull, -1, axis=0) - hull
    # Angle that rotates each edge onto the x axis, folded into (-pi/4, pi/4].
    ang = -np.arctan2(edges[:, 1], edges[:, 0])
    ang = fold_angle(ang)
    c, s = np.cos(ang), np.sin(ang)
    # Rotated hull coordinates for every candidate angle at once: (h_angles, h_points).
    xr = c[:, None] * hull[None, :, 0] - s[:, None] * hull[None, :, 1]
    yr = s[:, None] * hull[None, :, 0] + c[:, None] * hull[None, :, 1]
    w = xr.max(1) - xr.min(1)
    h = yr.max(1) - yr.min(1)
    area = w * h
    # Deterministic tie-break: smallest area, then smallest |angle|, then angle.
    best_area = area.min()
    tie = np.flatnonzero(area <= best_area * (1 + 1e-9))
    i = tie[np.lexsort((ang[tie], np.abs(ang[tie])))][0]
    cx = 0.5 * (xr[i].max() + xr[i].min())
    cy = 0.5 * (yr[i].max() + yr[i].min())
    # Centre back in the input frame (inverse rotation).
    centre = np.array([c[i] * cx + s[i] * cy, -s[i] * cx + c[i] * cy])
    return MinAreaRect(float(ang[i]), float(area[i]), np.array([w[i], h[i]]), centre)


def points_in_polygon(xy: np.ndarray, polygon, boundary: bool = True) -> np.ndarray:
    """Which points lie in a polygon (holes and multi-polygons as shapely defines them).

    Parameters
    ----------
    xy : (n, 2) float64, metres
    polygon : shapely Polygon / MultiPolygon, or (k >= 3, 2) float64 vertices in order
        (closing vertex optional; a self-intersecting ring is taken as shapely reads it).
    boundary : bool
        True: points on the boundary count as inside (``shapely.intersects_xy``);
        False: strictly inside (``shapely.contains_xy``).

    Returns
    -------
    (n,) bool
    """
    import shapely

    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if not hasattr(polygon, "geom_type"):
        polygon = shapely.Polygon(np.asarray(polygon, dtype=np.float64))
    if len(xy) == 0 or polygon.is_empty:
        return np.zeros(len(xy), dtype=bool)
    shapely.prepare(polygon)
    test = shapely.intersects_xy if boundary else shapely.contains_xy
    return np.asarray(test(polygon, xy[:, 0], xy[:, 1]), dtype=bool)


def line_meet(p, u, q, v, parallel: float = 1e-9):
    """Parameter s of the point ``p + s u`` that lies on the line ``q + r v`` (plan, 2D), or None
    when the lines are parallel (``|u x v| < parallel``; for unit directions, the sine of their angle)."""
    den = u[0] * v[1] - u[1] * v[0]
    if abs(den) < parallel:
        return None
    w = q - p
    return float((w[0] * v[1] - w[1] * v[0]) / den)


def clip_half_plane(poly, a, b: float) -> np.ndarray:
    """The part of a (k, 2) polygon where ``a . p <= b`` (Sutherland-Hodgman against one line).

    A non-convex polygon cut into several pieces comes back as one ring joined along the line
    (zero-width bridges); callers clip rooms by roof planes, whose pieces stay one.  Returns
    (m, 2) float64, ``m == 0`` when nothing is left.
    """
    p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(a, dtype=np.float64).reshape(2)
    s = p @ a - float(b)
    out = []
    for i in range(len(p)):
        j = (i + 1) % len(p)
        if s[i] <= 0.0:
            out.append(p[i])
        if (s[i] < 0.0 < s[j]) or (s[j] < 0.0 < s[i]):  # the edge crosses the line
            out.append(p[i] + (p[j] - p[i]) * (s[i] / (s[i] - s[j])))
    return np.array(out, dtype=np.float64).reshape(-1, 2)
