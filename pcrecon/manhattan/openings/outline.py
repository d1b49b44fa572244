"""Is a hole near the wall outline enclosed by this wall?  Decided on the points of the
strip between the hole and the outline, not by a fixed margin.

A hole whose component comes within the margin of the side or top outline may
continue beyond the face (a gap of the model, a reflex corner whose perpendicular
wall closes the image, the wall's unscanned edge, an occlusion shadow reaching the
corner); then it is no opening of this wall.  But a window set 5 cm from a corner or
9 cm below the ceiling (real architects' models) is one: what tells them apart is the
strip of wall between the hole's side and the outline.  It holds points of *this*
wall's surface (or reveal points behind it) along the whole side when the hole is
enclosed, and none (or only the perpendicular wall's / ceiling's points, which lie on
the outline line itself) when it is not.
"""

from __future__ import annotations

import numpy as np

#: fraction of a side's segments whose strip holds a surface or reveal point for the side
#: to be bounded by this wall (a few segments may be empty: sparse scans, a frame's edge)
BOUNDED_SIDE_COVER = 0.8
#: the perpendicular wall's (the ceiling's) points within the surface tolerance lie on the
#: outline line, within its noise: the strip starts this many surface tolerances inside it
CORNER_CLEARANCE = 2.0
#: a jamb's points end at the wall's other face; points behind the plane whose
#: JAMB_PERCENTILE-th depth exceeds JAMB_MAX_DEPTH of the depth looked at
#: (max_wall_thickness) are a wall running on behind it (walls thicker than this share
#: are not told apart: their holes at the outline stay rejected)
JAMB_PERCENTILE = 95.0
JAMB_MAX_DEPTH = 0.8


def side_hits(hit: np.ndarray, box: tuple, mrg: int) -> tuple:
    """``(sides, notch)``: which sides of the component's box (``'left'``, ``'right'``,
    ``'top'``) come within the margin of the forbidden outline, from ``hit`` (the
    margin-dilated component on forbidden pixels, in the padded window of the box);
    ``notch``: a hit within the box's own column and row span (an outline notch)."""
    x0, y0, w, h = box
    ys, xs = np.nonzero(hit)
    # padded window coordinates: column mrg is the box's first column
    xs = xs - mrg
    ys = ys - mrg
    left, right, top = xs < 0, xs >= w, ys >= h
    notch = bool(np.any(~left & ~right & ~top))
    sides = tuple(n for n, m in (("left", left), ("right", right), ("top", top)) if m.any())
    return sides, notch


def side_bounded(img, box: tuple, side: str, tol: float, thick: float) -> float:
    """Fraction of the segments along ``side`` of the pixel box ``(x0, y0, w, h)`` whose
    strip towards the outline holds a surface point or a reveal point of this wall."""
    G, P, g = img.ev.plane, img.ev.parts, img.ev.grid.g
    x0, y0, w, h = box
    s_a, s_b = G.smin + x0 * g, G.smin + (x0 + w) * g
    t_a, t_b = G.tmin + y0 * g, G.tmin + (y0 + h) * g
    reach = (img.mrg + 1) * g  # the strip spans the margin the dilation looked at
    # surface points count from a clearance inside the outline (the perpendicular wall's
    # / ceiling's points on the outline line are not this wall's); reveal points (behind
    # the surface: a jamb or lintel, which at a window set flush with the corner continues
    # the perpendicular wall's plane into the wall) count up to the outline line itself,
    # the perpendicular wall's points lie in front of the surface, not behind it
    S, T = _strip_points(P, G.rects, side, (s_a, s_b, t_a, t_b), reach, CORNER_CLEARANCE * tol, tol, thick, 0)
    RS, RT, RD = _strip_points(P, G.rects, side, (s_a, s_b, t_a, t_b), reach, -tol, tol, thick, 1)
    if len(RD) and np.percentile(RD, JAMB_PERCENTILE) > JAMB_MAX_DEPTH * thick:
        # points behind the plane at every depth looked at: not a jamb, which ends at the
        # wall's other face, but a perpendicular wall running on behind this plane (a
        # reflex corner); they bound nothing
        RS, RT = np.zeros(0), np.zeros(0)
    along = np.concatenate([T, RT]) if side != "top" else np.concatenate([S, RS])
    a0, a1 = (t_a, t_b) if side != "top" else (s_a, s_b)
    seg = img.seg_px * g
    n = max(1, int(np.floor((a1 - a0) / seg)))
    k = np.floor((along - a0) / (a1 - a0) * n).astype(np.int64)
    k = k[(k >= 0) & (k < n)]
    return float(len(np.unique(k))) / n


def _strip_points(P, rects: list, side: str, box: tuple, reach: float, clear: float, tol: float, thick: float,
                  which: int) -> tuple:
    """``(s, t)`` of the surface points (which 0) or ``(s, t, depth)`` of the reveal points
    (which 1) in the strip between the box's ``side`` and the outline, ``clear`` inside it."""
    s_a, s_b, t_a, t_b = box
    if side == "left":
        s0, s1, t0, t1 = max(s_a - reach, _edge(rects, s_a, t_a, t_b, -1) + clear), s_a, t_a, t_b
    elif side == "right":
        s0, s1, t0, t1 = s_b, min(s_b + reach, _edge(rects, s_b, t_a, t_b, +1) - clear), t_a, t_b
    else:
        s0, s1, t0, t1 = s_a, s_b, t_b, min(t_b + reach, _edge_top(rects, s_a, s_b, t_b) - clear)
    if s1 <= s0 or t1 <= t0:
        return np.zeros(0), np.zeros(0)  # no room for a strip between the hole and the outline
    out = P.strip(s0, s1, t0, t1, tol, thick)
    return out[:2] if which == 0 else out[2:]


def _edge(rects: list, s: float, t0: float, t1: float, sign: int) -> float:
    """The outline's end beyond ``s`` (sign -1: towards smaller s) over rows t0..t1: the
    end of the face rectangle that holds ``s`` there."""
    best = None
    for (a, b, c, d, _) in rects:
        if d <= t0 or c >= t1 or not (a - 1e-6 <= s <= b + 1e-6):
            continue
        e = a if sign < 0 else b
        best = e if best is None else (max(best, e) if sign < 0 else min(best, e))
    if best is None:
        return s  # not inside any face: no strip
    return best


def _edge_top(rects: list, s0: float, s1: float, t: float) -> float:
    """The outline's top above ``t`` over columns s0..s1: the lowest top of the faces there."""
    tops = [d for (a, b, c, d, _) in rects if b > s0 and a < s1 and c - 1e-6 <= t <= d + 1e-6]
    return min(tops) if tops else t
