"""Boundary line modelling on one coordinate plane (seed 001, section 2.3.1).

Binary image -> outer boundary (OpenCV ``findContours``) -> Douglas-Peucker
corner candidates -> consecutive segment groups merged while they turn by
<= 45 degrees -> one Manhattan line per group in Hessian form
``u cos(theta) + v sin(theta) = rho`` with theta in {0, pi/2}: rho from a Hough
accumulator of the group's boundary pixels, then refined by least squares on
the group's ORIGINAL points (the pixels only locate the line to a grid cell; the
original points with 2-3 mm noise locate it to a millimetre) -> corners from
intersections of adjacent lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.geometry.polygons import polygon_area
from pcrecon.manhattan.line_levels import robust_level, surface_inward


@dataclass(frozen=True)
class Line:
    """A Manhattan boundary line of a plane polygon.

    Parameters
    ----------
    vertical : bool
        True for ``u = rho`` (theta = 0), False for ``v = rho`` (theta = pi/2).
    rho : float, metres
    start, end : float
        Extent along the line (the other coordinate), in boundary order.
    support : int
        Number of original points used in the least-squares refinement.
    span : (float, float)
        Smallest and largest along-line coordinate of the group's boundary
        points (a one-pixel spur traced out and back reaches farther than its
        end points).
    diagonal : bool
        A group that is not Manhattan (occluded corner traced as a slope); it
        carries its end points ``p0``, ``p1`` and is resolved by
        :func:`resolve_diagonals`.
    """

    vertical: bool
    rho: float
    start: float
    end: float
    support: int
    diagonal: bool = False
    p0: tuple = ()
    p1: tuple = ()
    span: tuple = ()

    @property
    def theta(self) -> float:
        return 0.0 if self.vertical else np.pi / 2


def trace_boundary(image: np.ndarray, origin: np.ndarray, grid: float) -> np.ndarray:
    """Outer boundary of the largest region, in plane coordinates.

    Parameters
    ----------
    image : (h, w) bool, row 0 = lowest second coordinate
    origin : (2,) float64
    grid : float

    Returns
    -------
    (k, 2) float64
        Boundary pixel centres, counter-clockwise (plane coordinates, metres).
    """
    import cv2

    contours, _ = cv2.findContours(image.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ReconstructionError("no boundary found in the projected image")
    c = max(contours, key=cv2.contourArea)[:, 0, :].astype(np.float64)  # (col, row)
    pts = origin + (c + 0.5) * grid
    # Counter-clockwise in plane coordinates (rows grow with v, so OpenCV's
    # orientation is already mathematical, but make it explicit).
    if polygon_area(pts) < 0:
        pts = pts[::-1]
    return pts


def douglas_peucker(points: np.ndarray, eps: float, min_step: float | None = None, pixel: float = 0.0,
                    step_tilt: float = np.deg2rad(20.0)) -> np.ndarray:
    """Douglas-Peucker vertices of a closed polyline.

    Parameters
    ----------
    points : (k, 2) float64
    eps : float, metres
    min_step : float, metres, optional
        A chord within ``step_tilt`` of an axis that rises across that axis by at least this
        (a step of the smallest modelled depth) is split at its farthest point even when that
        point lies within ``eps``, if it lies more than ``pixel`` off the chord.  Such a chord
        joins the nosing of one stair tread to the back of the next: it becomes part of one
        axis line and the riser between them is lost, although the riser is deeper than the
        smallest element.  Its corners lie ``r g / sqrt(4 g^2 + r^2)`` off the chord (8.4 cm for
        17.5 cm risers and 28 cm goings), close to ``eps`` (half the smallest element): which
        steps survive depended on a pixel of quantisation (the grid follows the spacing, so a
        thinned scan or another seed's spacing sample lost other treads).  A traced straight
        edge stays within a pixel of its chord, so a true slope is not split.
    pixel : float, metres
        The traced boundary's pixel (see ``min_step``).

    Returns
    -------
    (m,) int64
        Sorted indices into ``points`` of the kept vertices.
    """
    k = len(points)
    if k < 4:
        return np.arange(k)
    # Split the closed curve at the point nearest the lower-left and the point
    # farthest from it; both are kept.
    i0 = int(np.argmin(points[:, 0] + points[:, 1]))
    i1 = int(np.argmax(np.linalg.norm(points - points[i0], axis=1)))
    keep = np.zeros(k, dtype=bool)
    keep[[i0, i1]] = True
    order = np.r_[np.arange(i0, k), np.arange(0, i0)]  # start at i0
    pos1 = int(np.flatnonzero(order == i1)[0])
    seq = points[order]
    stack = [(0, pos1), (pos1, k)]  # (a, b): chord seq[a] -> seq[b % k]
    kept_pos = {0, pos1}
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        p, q = seq[a], seq[b % k]
        mid = seq[a + 1:b]
        d = q - p
        nrm = np.hypot(d[0], d[1])
        if nrm < 1e-12:
            dist = np.linalg.norm(mid - p, axis=1)
        else:
            dist = np.abs(d[0] * (mid[:, 1] - p[1]) - d[1] * (mid[:, 0] - p[0])) / nrm
        j = int(np.argmax(dist))
        if dist[j] > eps or (min_step is not None and dist[j] > pixel and _hides_step(d, min_step, step_tilt)):
            m = a + 1 + j
            kept_pos.add(m)
            stack.append((a, m))
            stack.append((m, b))
    idx = order[sorted(kept_pos)]
    return np.sort(idx)


def _hides_step(chord: np.ndarray, min_step: float, step_tilt: float) -> bool:
    # a chord near an axis (it would join that axis' line) rising across it by a step
    return bool(_tilt(chord) <= step_tilt and min(abs(chord[0]), abs(chord[1])) >= min_step)


def _tilt(d: np.ndarray) -> np.ndarray:
    # Angle between a direction and the nearest axis, radians in [0, pi/4].
    a = np.abs(np.arctan2(d[..., 1], d[..., 0])) % (np.pi / 2)
    return np.minimum(a, np.pi / 2 - a)


def segment_groups(points: np.ndarray, vertices: np.ndarray, max_turn: float = np.pi / 4,
                   long_diagonal: float | None = None,
                   diagonal_tilt: float = np.deg2rad(20.0)) -> list[np.ndarray]:
    """Group consecutive Douglas-Peucker segments that turn by <= ``max_turn``.

    Parameters
    ----------
    points : (k, 2) float64, closed boundary
    vertices : (m,) int64, sorted vertex indices
    max_turn : float, radians (paper: 45 degrees)
    long_diagonal : float, metres, optional
        Segments longer than this and tilted by more than ``diagonal_tilt`` from
        both axes are kept as their own group instead of being merged into an
        axis-parallel neighbour.  Such slopes are corners that the scanner
        could not see (the riser behind a stair nosing), not noise; merging them
        would erase the step.

    Returns
    -------
    list of (j,) int64 arrays
        Boundary point indices of each group, in boundary order (cyclic).
    """
    k = len(points)
    m = len(vertices)
    if m < 3:
        raise ReconstructionError("the traced boundary has fewer than 3 corners")
    nxt = np.roll(vertices, -1)
    d = points[nxt] - points[vertices]
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.roll(ang, -1) - ang + np.pi) % (2 * np.pi) - np.pi)  # turn at end of seg i
    # Segment i starts a new group if the turn from segment i-1 exceeds max_turn.
    new = np.roll(turn, 1) > max_turn
    if long_diagonal is not None:
        diag = (_tilt(d) > diagonal_tilt) & (np.hypot(d[:, 0], d[:, 1]) > long_diagonal)
        new |= diag != np.roll(diag, 1)
    starts = np.flatnonzero(new)
    if len(starts) < 3:
        raise ReconstructionError("the traced boundary does not turn like a polygon "
                                  "(fewer than 3 distinct directions): not a Manhattan outline")
    groups = []
    for g, s in enumerate(starts):
        e = starts[(g + 1) % len(starts)]
        a = vertices[s]
        b = vertices[e]
        if b > a:
            idx = np.arange(a, b + 1)
        else:
            idx = np.r_[np.arange(a, k), np.arange(0, b + 1)]
        groups.append(idx)
    return groups


def fit_lines(boundary: np.ndarray, groups: list[np.ndarray], points2d: np.ndarray, grid: float,
              sigma: float, band: float | None = None,
              diagonal_tilt: float | None = np.deg2rad(20.0), surface_depth: float = 0.0,
              surface_ratio: float = np.inf, surface_vertical_only: bool = False) -> list[Line]:
    """One Manhattan line per group: Hough in Hessian form, then least squares.

    Parameters
    ----------
    boundary : (k, 2) float64, traced boundary (plane coordinates)
    groups : list of index arrays from :func:`segment_groups`
    points2d : (n, 2) or (n, 3) float64
        ORIGINAL points projected to the plane (used for the refinement); a third column
        (the plane's missing coordinate) lets the wall-surface search tell a line's own
        surface from the surfaces crossing it.
    grid : float, metres
    sigma : float, metres (noise)
    band : float, optional
        Half-width of the search band around the Hough line (default
        ``2 grid + 4 sigma``).
    diagonal_tilt : float, radians, optional
        Groups whose chord is tilted more than this from both axes become
        diagonal placeholders (see :func:`resolve_diagonals`).
    surface_depth, surface_ratio : float
        A line with a plane up to ``surface_depth`` into the room (the boundary is
        counter-clockwise: the room lies on its left) that holds ``surface_ratio`` times
        the line's own points is moved onto that plane (see :func:`~pcrecon.manhattan.line_levels.surface_inward`);
        ``surface_depth = 0``: never.
    surface_vertical_only : bool
        Only the lines ``u = rho`` are walls (side views: the others are floors and
        ceilings, whose furniture tops are planes in front of them too).

    Returns
    -------
    list of Line, in boundary order.
    """
    if band is None:
        band = 2 * grid + 4 * sigma
    lines = []
    # Contiguous coordinate columns, read once per group each: the band
    # selections below are then two 1-D passes and gathers, not strided
    # passes and boolean row selections of the (n, 2) array (the same points).
    cols = [np.ascontiguousarray(points2d[:, j]) for j in range(2)] if groups else []
    for idx in groups:
        p = boundary[idx]
        chord = p[-1] - p[0]
        vertical = abs(chord[1]) > abs(chord[0])
        if diagonal_tilt is not None and _tilt(chord) > diagonal_tilt:
            lines.append(Line(bool(vertical), float("nan"), 0.0, 0.0, 0, True,
                              tuple(map(float, p[0])), tuple(map(float, p[-1]))))
            continue
        ax = 0 if vertical else 1  # coordinate that is constant on the line (rho)
        # Hough accumulator in Hessian form restricted to the Manhattan angle of
        # this group: rho = u cos(theta) + v sin(theta), one bin per grid cell.
        rho_px = p[:, ax]
        lo = rho_px.min() - grid
        nb = int(np.ceil((rho_px.max() - lo) / grid)) + 2
        acc = np.bincount(np.floor((rho_px - lo) / grid).astype(np.int64), minlength=nb)
        rho0 = lo + (int(np.argmax(acc)) + 0.5) * grid
        a0, a1 = p[0, 1 - ax], p[-1, 1 - ax]
        s_lo, s_hi = min(a0, a1), max(a0, a1)
        # Stay clear of the neighbouring walls at both ends.
        margin = min(max(2 * band, 3 * grid), 0.25 * (s_hi - s_lo))
        col, other = cols[ax], cols[1 - ax]
        near = np.flatnonzero((col > rho0 - band) & (col < rho0 + band))
        along = other[near]
        rho, support = robust_level(col[near[(along > s_lo + margin) & (along < s_hi - margin)]],
                                     rho0, band, sigma)
        if surface_depth > 0 and (vertical or not surface_vertical_only):
            inward = float(np.sign(-chord[1] if vertical else chord[0]))
            moved = surface_inward(col, other, rho, inward, (s_lo + margin, s_hi - margin),
                                    surface_depth, surface_ratio, sigma,
                                    points2d[:, 2] if points2d.shape[1] > 2 else None)
            if moved is not None:
                rho, support = moved
        span = (float(p[:, 1 - ax].min()), float(p[:, 1 - ax].max()))
        lines.append(Line(bool(vertical), rho, float(a0), float(a1), support, span=span))
    return lines


def _toward(ln: Line, start_side: bool) -> float:
    # The span end nearest to the line's start (start_side) or farthest from it.
    if not ln.span:
        return ln.start if start_side else ln.end
    lo, hi = ln.span
    near_lo = abs(lo - ln.start) <= abs(hi - ln.start)
    return (lo if near_lo else hi) if start_side else (hi if near_lo else lo)


def resolve_diagonals(lines: list[Line], points2d: np.ndarray | None = None, sigma: float = 0.002,
                      band: float = 0.05, tol: float = 0.02, min_support: int = 30) -> list[Line]:
    """Replace diagonal placeholders by Manhattan geometry.

    * A slope between two collinear lines (|rho difference| <= ``tol``) is a
      spur or noise: dropped, the two lines merged.
    * A slope between two parallel lines becomes the perpendicular step.
      Occlusion only removes points, so the true outline contains the traced
      one: of the candidate positions (the first line's farthest reach, the
      second line's nearest, the slope's end points) the step goes where the
      polygon is largest (the riser in front of a stair nosing, not behind
      it).  It is refined on the original points when a surface is there.
      This needs both lines to be supported by a surface (``min_support``
      points); otherwise the step goes through the middle of the slope.
    * A slope between perpendicular lines is a cut corner: dropped (the
      lines' intersection restores it).
    """
    out = list(lines)
    changed = True
    while changed:
        changed = False
        n = len(out)
        for i in range(n):
            d = out[i]
            if not d.diagonal:
                continue
            ia, ib = (i - 1) % n, (i + 1) % n
            a, b = out[ia], out[ib]
            if a.diagonal or b.diagonal or a.vertical != b.vertical:
                out = out[:i] + out[i + 1:]
                changed = True
                break
            if abs(a.rho - b.rho) <= tol:
                w1, w2 = max(a.support, 1), max(b.support, 1)
                spans = [x for x in (a.span, b.span) if x]
                span = (min(x[0] for x in spans), max(x[1] for x in spans)) if spans else ()
                merged = Line(a.vertical, (a.rho * w1 + b.rho * w2) / (w1 + w2), a.start, b.end,
                              a.support + b.support, span=span)
                keep = [j for j in range(n) if j not in (ia, i, ib)]
                # Put the merged line where a was, keeping cyclic order.
                res = []
                for j in range(n):
                    if j == ia:
                        res.append(merged)
                    elif j in keep:
                        res.append(out[j])
                out = res
                changed = True
                break
            ax = 1 if a.vertical else 0  # the step is perpendicular to a and b
            cands = [_toward(a, False), _toward(b, True), float(d.p0[ax]), float(d.p1[ax])]
            if min(a.support, b.support) < min_support:
                # Neighbours without a surface of their own (a sparse scan's
                # ragged outline, not an occluded riser between two treads):
                # no reason to expand; the step goes through the slope's middle.
                cands = [0.5 * (float(d.p0[ax]) + float(d.p1[ax]))]
            best = None
            for rho in cands:
                step = Line(not a.vertical, float(rho), a.rho, b.rho, 0)
                cand = out[:i] + [step] + out[i + 1:]
                if any(c.diagonal for c in cand):
                    area = -abs(rho - d.p1[ax])  # unresolved neighbours: nearest the slope's end
                else:
                    area = abs(polygon_area(np.array(_raw_corners(cand))))
                if best is None or area > best[0] + 1e-12:
                    best = (area, step)
            step = best[1]
            if points2d is not None:
                v = points2d[:, ax]
                lo_, hi_ = sorted((a.rho, b.rho))
                m_ = min(band, 0.25 * (hi_ - lo_))
                sel = (np.abs(v - step.rho) < band) & (points2d[:, 1 - ax] > lo_ + m_) & \
                      (points2d[:, 1 - ax] < hi_ - m_)
                if sel.sum() >= 30:
                    rho, sup = robust_level(v[sel], step.rho, band, sigma)
                    if sup >= 30:
                        step = Line(step.vertical, rho, step.start, step.end, sup)
            out = out[:i] + [step] + out[i + 1:]
            changed = True
            break
    return out


def _raw_corners(lines: list[Line]) -> list:
    pts = []
    n = len(lines)
    for i in range(n):
        a, b = lines[i], lines[(i + 1) % n]
        if a.vertical == b.vertical:
            continue
        pts.append((a.rho, b.rho) if a.vertical else (b.rho, a.rho))
    return pts


def remove_excursions(lines: list[Line], depth: float, tol: float) -> list[Line]:
    """Remove bumps and notches shallower than ``depth``.

    An excursion is three lines (perpendicular, parallel, perpendicular) that
    leave a line and come back to the same line (the lines before and after
    are collinear within ``tol``) less than ``depth`` away: a data hole under a
    scanner, a light fitting, a skirting board.  Features smaller than the
    smallest structural element are not modelled (paper: grid and threshold
    below the smallest element).
    """
    out = list(lines)
    changed = True
    while changed and len(out) > 4:
        changed = False
        n = len(out)
        for i in range(n):
            a, b = out[(i - 2) % n], out[i]
            c = out[(i + 2) % n]
            if b.diagonal or a.diagonal or c.diagonal:
                continue
            if a.vertical != b.vertical or c.vertical != b.vertical:
                continue
            if abs(a.rho - c.rho) > tol or abs(b.rho - a.rho) >= depth:
                continue
            drop = {(i - 1) % n, i, (i + 1) % n}
            out = [ln for j, ln in enumerate(out) if j not in drop]
            changed = True
            break
    return out


def merge_collinear(lines: list[Line], tol: float) -> list[Line]:
    """Merge neighbouring lines of equal orientation; insert steps where needed.

    Two consecutive lines of the same orientation either are the same line
    (|rho difference| <= tol: merged, weighted by support) or form a step whose
    riser was lost (a perpendicular connector is inserted at the junction).
    """
    out = list(lines)
    changed = True
    while changed and len(out) >= 2:
        changed = False
        n = len(out)
        for i in range(n):
            a, b = out[i], out[(i + 1) % n]
            if a.vertical != b.vertical:
                continue
            if abs(a.rho - b.rho) <= tol:
                w = max(a.support, 1) + max(b.support, 1)
                rho = (a.rho * max(a.support, 1) + b.rho * max(b.support, 1)) / w
                merged = Line(a.vertical, rho, a.start, b.end, a.support + b.support)
                if (i + 1) % n == 0:
                    out = [merged] + out[1:i]
                else:
                    out = out[:i] + [merged] + out[i + 2:]
            else:
                junction = 0.5 * (a.end + b.start)
                conn = Line(not a.vertical, junction, a.rho, b.rho, 0)
                out = out[:i + 1] + [conn] + out[i + 1:]
            changed = True
            break
    if len(out) < 4 or len(out) % 2:
        raise ReconstructionError(f"the boundary gave {len(out)} Manhattan lines; a closed "
                                  "Manhattan outline needs an even number >= 4")
    return out


def corners(lines: list[Line]) -> np.ndarray:
    """Polygon vertices from the intersections of adjacent lines.

    Returns
    -------
    (m, 2) float64, counter-clockwise.
    """
    pts = []
    n = len(lines)
    for i in range(n):
        a, b = lines[i], lines[(i + 1) % n]
        if a.vertical:
            pts.append((a.rho, b.rho))
        else:
            pts.append((b.rho, a.rho))
    poly = np.array(pts, dtype=np.float64)
    if polygon_area(poly) < 0:
        poly = poly[::-1]
    return poly


def clean_polygon(poly: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Drop repeated and collinear vertices of a rectilinear polygon."""
    p = np.asarray(poly, dtype=np.float64)
    changed = True
    while changed and len(p) >= 3:
        changed = False
        n = len(p)
        keep = np.ones(n, dtype=bool)
        for i in range(n):
            a, b, c = p[i - 1], p[i], p[(i + 1) % n]
            if np.all(np.abs(a - b) <= tol):
                keep[i] = False
                changed = True
                break
            cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
            if abs(cross) <= tol * max(1.0, np.abs(p).max()):
                keep[i] = False
                changed = True
                break
        p = p[keep]
    return p


def model_boundary(image: np.ndarray, origin: np.ndarray, grid: float, points2d: np.ndarray,
                   dp_threshold: float, sigma: float, merge_tol: float,
                   min_depth: float | None = None,
                   max_turn: float = np.pi / 4, surface: tuple = (0.0, np.inf, False)) -> tuple[np.ndarray, list[Line]]:
    """The whole chain for one plane: trace, segment, group, fit, merge.

    ``surface``: (depth, ratio, vertical only) of the search for a wall surface in front of
    a line on none (:func:`fit_lines`' ``surface_*``).

    Returns
    -------
    boundary : (k, 2) float64, traced boundary
    lines : list of Line (alternating orientation, counter-clockwise)
    """
    boundary = trace_boundary(image, origin, grid)
    # a step of min_depth may be traced a pixel shallower (each level is quantised to the grid)
    verts = douglas_peucker(boundary, dp_threshold, None if min_depth is None else min_depth - grid, grid)
    groups = segment_groups(boundary, verts, max_turn=max_turn, long_diagonal=1.5 * dp_threshold)
    # The true surface lies within about a Douglas-Peucker threshold of the
    # traced outline (occlusion can pull the outline in by that much).
    band = max(2 * grid + 4 * sigma, 2 * dp_threshold)
    lines = fit_lines(boundary, groups, points2d, grid, sigma, band=band, surface_depth=surface[0],
                      surface_ratio=surface[1], surface_vertical_only=surface[2])
    lines = resolve_diagonals(lines, points2d, sigma, band=band, tol=merge_tol)
    lines = merge_collinear(lines, merge_tol)
    if min_depth is not None:
        lines = merge_collinear(remove_excursions(lines, min_depth, merge_tol), merge_tol)
    return boundary, lines
