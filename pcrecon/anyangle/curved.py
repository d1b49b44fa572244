"""Curved walls: vertical cylinders found in the wall points of a scan (issue 19, "beyond").

A curved wall is a circle in plan.  :func:`find_arcs` looks for them among the
wall points (PCA normals, :class:`~pcrecon.anyangle.detect.ScanStructure`) that
no straight direction explains: RANSAC on pairs of points with their normals
(the centre is where the two normal lines cross), inliers within ``band`` of
the circle whose normal points at the centre, then the algebraic (Kasa) fit of
the inliers and Gauss-Newton on the geometric distances.  A circle is a wall
when it is supported over ``min_arc_len`` and ``min_arc_deg`` and its points
bend away from their chord by ``min_sagitta`` (a straight wall fits a huge
circle too: it is told apart by this).  Found circles join the wall lines in
the plan arrangement as polygons within ``seg_tol`` of the circle
(:func:`arc_points`), so the outline, the prisms and the spaces approximate
them by segments; the circle itself (centre, radius, the arc's angles) is
what the report and the IFC axis carry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: name -> (value, reason)
THRESHOLDS = {
    "band": (0.03, "m: points of a circle (noise 2-3 mm, PCA sample on a 3 cm voxel grid)"),
    "normal_tol_deg": (6.0, "degrees: a point's normal this close to the radial direction (PCA normals scatter "
                            "1-2 degrees; a 6 m circle turns 6 degrees over 60 cm)"),
    "min_radius": (1.0, "m: smaller cylinders are columns or clutter (the issue asks for radius >= 1.5 m)"),
    "max_radius": (30.0, "m: flatter arcs are told apart from straight walls by their sagitta only poorly"),
    "min_points": (150, "points of the sample on a curved wall (a 1 m arc of a 3 cm voxel sample has ~500)"),
    "min_arc_len": (1.0, "m of arc (5-95 % of the points' angles)"),
    "min_arc_deg": (12.0, "degrees of arc: less is as good as straight for a wall line"),
    "min_sagitta": (0.04, "m the arc bends away from its chord: >10x the noise, so a straight wall never passes"),
    "coverage_bin": (0.1, "m of arc per bin of the coverage test"),
    "min_coverage": (0.5, "share of the arc's 10 cm bins holding a point: a wall is seen along its arc (real curved "
                          "walls 0.75-0.82, generated ones ~1; a circle through scattered clutter of a real "
                          "Manhattan room (room_scan1) 0.19)"),
    "draws": (600, "RANSAC pairs (seeded): a wall with 10 % of the free points is hit ~6 times"),
    "pair_dist": (0.3, "m: the two points of a draw at least this far apart (crossing of normals well-posed)"),
    "max_arcs": (4, "curved walls per room"),
    "line_band": (0.04, "m: wall points this close to a straight wall line (and parallel to it) are not free"),
    "seg_tol": (0.002, "m: the segments of a circle's polygon lie within this of it (the outline, prisms, spaces)"),
    "tangent_tol": (0.01, "m: a wall line this close to touching a circle meets it tangentially (a rounded corner)"),
    "tangent_depth": (0.002, "m a tangent wall line is moved to cut its circle: beyond the +-1 mm of the circle's "
                             "polygon (seg_tol / 2), so the two always cross"),
    "smooth_turn_deg": (10.0, "degrees: a vertex on a circle where the outline turns less than this is a smooth "
                              "join (an arc vertex or where an arc meets a wall tangentially), not a corner"),
}


def T(name: str):
    return THRESHOLDS[name][0]


@dataclass(frozen=True)
class Arc:
    """A curved wall: a vertical cylinder in plan (local frame).

    Parameters
    ----------
    centre : (2,) tuple, metres
    radius : float, metres
    start_deg, end_deg : float, degrees
        Counter-clockwise angular range of the points seen on it (about the centre,
        from the x axis; end > start, end - start <= 360).
    rms : float, metres: RMS distance of its points to the circle
    support : int, points of the sample on it
    """

    centre: tuple
    radius: float
    start_deg: float
    end_deg: float
    rms: float
    support: int

    @property
    def arc_len(self) -> float:
        return float(np.deg2rad(self.end_deg - self.start_deg) * self.radius)


def arc_points(centre, radius: float, a0: float, a1: float, tol: float | None = None,
               inscribed: bool = False) -> np.ndarray:
    """Polygon vertices (k, 2) of the arc from angle ``a0`` to ``a1`` (radians, counter-clockwise
    when a1 > a0), both ends included, its chords within ``tol`` (default ``seg_tol``) of the circle.

    ``inscribed``: vertices on the circle (chords inside by up to ``tol``); else on the
    radius that splits the deviation (chords within +-tol/2 of the circle: the
    approximation of a measured circle in the outline).
    """
    tol = float(T("seg_tol") if tol is None else tol)
    step = 2.0 * np.arccos(max(1.0 - tol / radius, -1.0))
    n = max(1, int(np.ceil(abs(a1 - a0) / step)))
    t = np.linspace(a0, a1, n + 1)
    r = radius if inscribed else radius + 0.5 * radius * (1.0 - np.cos(0.5 * abs(a1 - a0) / n))
    return np.asarray(centre, float) + r * np.column_stack([np.cos(t), np.sin(t)])


def fit_circle(xy: np.ndarray, iters: int = 20) -> tuple[np.ndarray, float, float]:
    """Geometric circle fit of plan points (n, 2) (:mod:`pcrecon.geometry.circles`: Kasa start,
    Gauss-Newton).  Returns centre (2,), radius, RMS distance to the circle (metres)."""
    from pcrecon.geometry.circles import geometric_circle, kasa_circle

    xy = np.asarray(xy, float)
    c0 = xy.mean(axis=0)  # (fitted about the centroid: UTM-sized coordinates would cost digits)
    c, _ = kasa_circle(xy - c0)
    c, r = geometric_circle(xy - c0, c, iters)
    res = np.linalg.norm(xy - c0 - c, axis=1) - r
    return c + c0, float(r), float(np.sqrt(np.mean(res ** 2)))


def _inliers(xy, nrm, c, r, band):
    d = xy - c
    rho = np.linalg.norm(d, axis=1)
    radial = d / np.maximum(rho, 1e-12)[:, None]
    cos = np.abs(np.einsum("ij,ij->i", radial, nrm))
    return (np.abs(rho - r) < band) & (cos > np.cos(np.deg2rad(T("normal_tol_deg"))))


def _span(xy: np.ndarray, c: np.ndarray) -> tuple[float, float]:
    """Counter-clockwise angular range (degrees) of the points about ``c``: the complement of the widest gap."""
    a = np.sort(np.rad2deg(np.arctan2(xy[:, 1] - c[1], xy[:, 0] - c[0])) % 360.0)
    gaps = np.diff(np.r_[a, a[0] + 360.0])
    i = int(np.argmax(gaps))
    start = a[(i + 1) % len(a)]
    # 5-95 % of the angles from the start (robust to a few stray inliers)
    rel = np.sort((a - start) % 360.0)
    lo, hi = np.percentile(rel, [1, 99])
    return float(start + lo), float(start + hi)


def _accept(P, c, r):
    """(start_deg, end_deg) when the points on the circle make a curved wall, else None."""
    if not (T("min_radius") <= r <= T("max_radius")):
        return None
    a0, a1 = _span(P, c)
    ang = np.deg2rad(a1 - a0)
    if np.rad2deg(ang) < T("min_arc_deg") or ang * r < T("min_arc_len"):
        return None
    sag = r * (1.0 - np.cos(0.5 * min(ang, np.pi)))
    if sag < T("min_sagitta"):
        return None
    rel = (np.rad2deg(np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0])) - a0) % 360.0
    nb = max(1, int(ang * r / T("coverage_bin")))
    h, _ = np.histogram(rel, bins=nb, range=(0.0, a1 - a0))
    if (h > 0).mean() < T("min_coverage"):
        return None
    return a0, a1


def free_points(xy: np.ndarray, nrm: np.ndarray, lines: list) -> np.ndarray:
    """Mask of the wall points no straight wall line explains (off every line, or not parallel to it)."""
    free = np.ones(len(xy), bool)
    cos_tol = np.cos(np.deg2rad(T("normal_tol_deg")))
    for ln in lines:
        n = np.asarray(ln.normal, float)
        on = (np.abs(xy @ n - ln.offset) < T("line_band")) & (np.abs(nrm @ n) > cos_tol)
        free &= ~on
    return free


def find_arcs(xy: np.ndarray, nrm: np.ndarray, seed: int = 0) -> list[Arc]:
    """Curved walls among wall points ``xy`` (w, 2) with unit plan normals ``nrm`` (w, 2); largest first."""
    rng = np.random.default_rng([seed, 19, 77])
    xy = np.asarray(xy, float)
    nrm = np.asarray(nrm, float)
    free = np.ones(len(xy), bool)
    out: list[Arc] = []
    band = float(T("band"))
    for _ in range(int(T("max_arcs"))):
        idx = np.flatnonzero(free)
        if len(idx) < T("min_points"):
            break
        best, best_n = None, int(T("min_points")) - 1
        i = rng.choice(idx, int(T("draws")))
        j = rng.choice(idx, int(T("draws")))
        for a, b in zip(i, j):
            pa, pb, na, nb = xy[a], xy[b], nrm[a], nrm[b]
            if np.linalg.norm(pa - pb) < T("pair_dist"):
                continue
            M = np.column_stack([na, -nb])
            det = np.linalg.det(M)
            if abs(det) < np.sin(np.deg2rad(2.0)):
                continue  # (nearly) parallel normals: a straight wall or opposite walls
            t, s = np.linalg.solve(M, pb - pa)
            c = 0.5 * ((pa + t * na) + (pb + s * nb))
            r = 0.5 * (abs(t) + abs(s))
            if not (T("min_radius") <= r <= T("max_radius")) or abs(abs(t) - abs(s)) > band * 3:
                continue
            cnt = int(_inliers(xy[idx], nrm[idx], c, r, band).sum())
            if cnt > best_n:
                best, best_n = (c, r), cnt
        if best is None:
            break
        c, r = best
        m = free & _inliers(xy, nrm, c, r, band)
        for tight in (1.0, 0.7):
            c, r, _ = fit_circle(xy[m])
            m = free & _inliers(xy, nrm, c, r, tight * band)
        c, r, rms = fit_circle(xy[m])
        free &= ~_inliers(xy, nrm, c, r, band)
        acc = _accept(xy[m], c, r) if m.sum() >= T("min_points") else None
        if acc is None:
            continue
        out.append(Arc((float(c[0]), float(c[1])), float(r), acc[0], acc[1], rms, int(m.sum())))
    out.sort(key=lambda a: -a.support)
    return out


def circle_ring(arc: Arc) -> np.ndarray:
    """The whole circle of ``arc`` as a closed polygon (k, 2) within ``seg_tol`` (for the plan arrangement).

    Its vertices start at the arc's start angle, so the arc's own segments are the same
    whichever other lines cut the circle.
    """
    a0 = np.deg2rad(arc.start_deg)
    return arc_points(arc.centre, arc.radius, a0, a0 + 2 * np.pi)


def on_arc(xy: np.ndarray, arcs, tol: float = 0.01) -> np.ndarray:
    """Index of the arc (-1: none) each plan point (n, 2) lies on, within ``tol`` of its circle."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    out = np.full(len(xy), -1, np.int64)
    for k, a in enumerate(arcs):
        c, r = np.asarray(a["centre"] if isinstance(a, dict) else a.centre, float), float(
            a["radius"] if isinstance(a, dict) else a.radius)
        hit = (out < 0) & (np.abs(np.linalg.norm(xy - c, axis=1) - r) < tol)
        out[hit] = k
    return out


def with_arcs(st, lines: list, seed: int = 0) -> tuple[list, list[Arc]]:
    """(straight wall lines, curved walls) of a scan structure ``st`` given its straight ``lines``.

    The circles are searched among the wall points no line explains; a line most of
    whose points lie on a circle found is a chord the direction histogram saw on the
    curve (dropped), and the circles are searched again without it.
    """
    xy, nrm = st.wall_xy, st.wall_normal
    if len(xy) < T("min_points"):
        return lines, []
    arcs = find_arcs(xy[free_points(xy, nrm, lines)], nrm[free_points(xy, nrm, lines)], seed)
    if not arcs:
        return lines, []
    on = np.zeros(len(xy), bool)
    for a in arcs:
        on |= _inliers(xy, nrm, np.asarray(a.centre), a.radius, T("band"))
    kept = []
    for ln in lines:
        sup = ~free_points(xy, nrm, [ln])
        if sup.sum() == 0 or (on & sup).sum() < 0.5 * sup.sum():
            kept.append(ln)
    if len(kept) < len(lines):
        free = free_points(xy, nrm, kept)
        arcs = find_arcs(xy[free], nrm[free], seed)
    return [_secant(ln, arcs) for ln in kept], arcs


def _secant(line, arcs):
    """A line within ``tangent_tol`` of touching a circle, moved to cut it ``tangent_depth`` deep.

    A wall meeting an arc tangentially (a rounded corner) touches its circle: measured,
    the line passes a millimetre outside or inside it, and the arrangement either
    misses the join (the corner is filled square) or cuts a sliver.  Cut just inside,
    the two meet in a lens below ``min_cell_area`` and the outline runs from the wall
    onto the arc.
    """
    from dataclasses import replace

    n = np.asarray(line.normal, float)
    for a in arcs:
        s = float(np.asarray(a.centre) @ n - line.offset)
        if abs(abs(s) - a.radius) < T("tangent_tol"):
            return replace(line, offset=float(np.asarray(a.centre) @ n - np.sign(s) * (a.radius - T("tangent_depth"))))
    return line
