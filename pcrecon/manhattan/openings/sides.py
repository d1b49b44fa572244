"""Side refinement: each side of a candidate re-estimated on the original points.

Two estimates per side: the edge of the wall surface (:func:`refine_side`: per bin along
the side, the last surface point before the hole, plus half the scan-column spacing;
good to about half a point spacing) and the reveal planes across the wall next to it
(:func:`reveal_side`: jamb, sill, lintel; exact to the noise where the scan saw them).
:func:`locate_side` chooses between them.  ``a`` is the coordinate across the side,
``b`` along it (metres, wall frame); ``g`` the image pixel.
"""

from __future__ import annotations

import numpy as np


def locate_side(a, b, ra, rb, a_c, b0, b1, g, sigma, side, how="auto", columns=False, rd=None):
    """Position of one side of a hole.

    Two estimates: the edge of the wall surface (:func:`refine_side`; good to
    about half a point spacing) and the planes across the wall seen near it
    (:func:`reveal_side`; exact to the noise when the reveal was seen).  A
    reveal plane that agrees with the surface edge wins; a plane well inside
    the hole is a frame set into it, so then the surface edge is kept, unless the
    plane runs from the surface into the wall and nothing lies between it and the
    edge (the jamb, its wall surface in a shadow: :func:`reaches_surface`,
    :func:`shadowed`).  With no usable surface edge the outermost plane is taken.
    """
    # vertical sides (a = position along the wall) are crossed by the scan columns
    e_s, reliable, gap = refine_side(a, b, a_c, b0, b1, g, side, columns=columns, noise=sigma)
    if how == "surface":
        return e_s
    planes = reveal_side(ra, rb, a_c, b0, b1, g, sigma, side, rd)
    if not planes:
        return e_s
    if not reliable:
        return min(planes) if side < 0 else max(planes)
    # the last surface point touches a seen jamb: the wall ends on that plane
    raw = e_s - gap if side < 0 else e_s + gap
    touching = [q for q in planes if abs(q - raw) <= max(0.012, 4.0 * sigma)]
    if touching:
        return min(touching, key=lambda q: abs(q - raw))
    tol = float(np.clip(1.5 * gap, 0.02, 0.04))
    best = min(planes, key=lambda q: abs(q - e_s))
    if abs(best - e_s) <= tol:
        return best
    # a plane inside the hole whose points run from the wall surface into the wall is the
    # jamb itself, the surface beside it in a shadow (an open leaf's, a desk's) when the
    # strip between them holds no point at all: the hole looked larger there (synth.wild
    # seed 1: a door 8.7 cm wide); a frame set into the hole starts behind its recess, and
    # a strip with points behind the surface is a step of the wall (Duplex A104: a face
    # 1-2 cm back, 3.7 cm wide, beside the jamb), both left alone
    inner = [q for q in planes if (q - e_s) * side < -tol and reaches_surface(ra, rd, q, sigma)
             and shadowed(ra, e_s, q, sigma)]
    if inner:
        return min(inner) if side < 0 else max(inner)
    return e_s


#: a reveal plane is a jamb reaching the wall surface when some of its points lie within this
#: of it (behind; a frame: 6 cm recess in synth scenes and usual joinery, is not)
JAMB_SURFACE_REACH = 0.025
#: ... and at least this many of them
JAMB_SURFACE_POINTS = 3
#: the strip between a shadowed surface edge and the jamb holds at most this many points
#: behind the surface (stray noise); more is a face of the wall (a step), not a shadow
JAMB_STRIP_POINTS = 2


def shadowed(ra, e_s: float, q: float, sigma: float) -> bool:
    """Whether the strip between the surface edge ``e_s`` and a plane at ``q`` holds no point
    behind the surface (``ra``: the reveal points across the side) off the plane's band."""
    w = max(3.0 * sigma, 0.004)
    a = np.asarray(ra)
    lo, hi = min(e_s, q), max(e_s, q)
    between = (a > lo) & (a < hi) & (np.abs(a - q) >= 1.5 * w)
    return int(np.count_nonzero(between)) <= JAMB_STRIP_POINTS


def reaches_surface(ra, rd, q: float, sigma: float) -> bool:
    """Whether the reveal points (``ra`` across the side, ``rd`` depth, negative behind the
    surface) on the plane at ``q`` reach the wall surface (within JAMB_SURFACE_REACH)."""
    if rd is None:
        return False
    w = max(3.0 * sigma, 0.004)
    on = np.abs(np.asarray(ra) - q) < 1.5 * w
    return int(np.count_nonzero(np.asarray(rd)[on] > -JAMB_SURFACE_REACH)) >= JAMB_SURFACE_POINTS


def reveal_side(a: np.ndarray, b: np.ndarray, a_c: float, b0: float, b1: float, g: float, sigma: float,
                 side: int = -1, depth: np.ndarray | None = None):
    """Positions of the reveal planes (jamb, sill, lintel, frame) near a coarse side (sorted list).

    The reveal is a plane across the wall at the side's position, so its points
    (behind the wall surface) share one coordinate ``a`` up to the noise.
    Every mode of ``a`` near the coarse side holding at least 12 points spread
    over at least a third of the side's length and over at least 2.5 cm of
    depth (``depth``: distance behind the wall surface) is a plane across the
    wall (a face parallel to the wall, like a frame's front, is not).  A door
    or window frame set into the hole gives a second plane further in.
    """
    lo, hi = b0 + 2.0 * g, b1 - 2.0 * g
    if hi <= lo:
        return []
    sel = (a > a_c - 3 * g) & (a < a_c + 3 * g) & (b > lo) & (b < hi)
    if sel.sum() < 12:
        return []
    aa, bb = a[sel], b[sel]
    dd = depth[sel] if depth is not None else None
    w = max(3.0 * sigma, 0.004)
    edges = np.arange(a_c - 3 * g, a_c + 3 * g + w, w)
    h, e = np.histogram(aa, bins=edges)
    hs = np.convolve(h, [1, 1, 1], mode="same")
    # local maxima of the histogram (a jamb is one bin or two wide; a frame's
    # front face next to it is a broad plateau that must not hide it)
    hp = np.r_[0, h, 0]
    peaks = [k for k in range(len(h)) if hs[k] >= 12 and h[k] > 0 and h[k] >= hp[k] and h[k] >= hp[k + 2]]
    planes = []
    for k in peaks:
        m = float(np.median(aa[np.abs(aa - 0.5 * (e[k] + e[k + 1])) < 1.5 * w]))
        near = np.abs(aa - m) < 1.5 * w
        across = dd is None or np.subtract(*np.percentile(dd[near], [95, 5])) >= 0.025
        if near.sum() >= 12 and np.ptp(bb[near]) >= (hi - lo) / 3.0 and across:
            m = float(np.median(aa[near]))
            if all(abs(m - q) > 2 * w for q in planes):
                planes.append(m)
    return sorted(planes)


def refine_side(a: np.ndarray, b: np.ndarray, a_c: float, b0: float, b1: float, g: float, side: int,
                 columns: bool = False, noise: float = 0.002) -> float:
    """Refine one side of a hole from the wall-surface points bordering it.

    Parameters
    ----------
    a, b : (m,) float64
        Point coordinates across the side (a) and along it (b).
    a_c : float
        Coarse position of the side (pixel edge).
    b0, b1 : float
        Extent of the side along b.
    side : -1 or +1
        -1: the wall lies at smaller a (the hole's low side, e.g. the left
        jamb), +1: the wall lies at larger a.

    Returns
    -------
    position : float
        Per bin along b the last surface point before the hole, the
        :func:`nearest_edge` of the bins, plus the gap expected for the measured sampling (half the scan
        column spacing, or the median gap of a Poisson sample).
    reliable : bool
        False (and the coarse value returned) when too few points border the side.
    gap : float
        The gap that was added, metres.
    """
    h = max(2.0 * g, 0.03)
    lo, hi = b0 + 2.0 * g, b1 - 2.0 * g
    if hi - lo < h:
        lo, hi = b0 + 0.25 * (b1 - b0), b1 - 0.25 * (b1 - b0)
    if side < 0:
        sel = (a > a_c - 4 * g) & (a < a_c + 2 * g) & (b > lo) & (b < hi)
    else:
        sel = (a > a_c - 2 * g) & (a < a_c + 4 * g) & (b > lo) & (b < hi)
    if sel.sum() < 10:
        return float(a_c), False, g
    aa, bb = a[sel], b[sel]
    nb = max(int((hi - lo) / h), 1)
    k = np.clip(((bb - lo) / (hi - lo) * nb).astype(np.int64), 0, nb - 1)
    key = -aa if side < 0 else aa  # smallest key = point closest to the hole
    order = np.lexsort((key, k))
    ks = k[order]
    first = np.r_[True, ks[1:] != ks[:-1]]
    edge_pts = aa[order][first]
    counts = np.bincount(ks, minlength=nb)[ks[first]]
    good = counts >= 2
    if good.sum() < 3:
        return float(a_c), False, g
    # (a vertical side is crossed by scan columns: its per-bin edges are one column's
    # where unshadowed; a horizontal one is not, its per-bin edges spread and the median
    # is the unbiased one that ``gap`` below completes)
    edge = nearest_edge(edge_pts[good], side) if columns else float(np.median(edge_pts[good]))
    # density of surface points on the wall side of the side, per unit area
    if side < 0:
        ws = (aa > edge - 3 * g) & (aa < edge - 0.5 * g)
    else:
        ws = (aa < edge + 3 * g) & (aa > edge + 0.5 * g)
    rho = ws.sum() / (2.5 * g * (hi - lo))
    gap = np.log(2.0) / (rho * (hi - lo) / nb) if rho > 0 else 0.0
    if columns:
        # A terrestrial scanner samples a vertical wall in vertical columns (one
        # per azimuth), so the last point before a jamb is the last column, and
        # the edge lies uniformly within one column spacing beyond it: add half
        # the local column spacing (the Poisson gap above underestimates it).
        side_pts = np.sort(aa[ws | ((aa <= edge) if side < 0 else (aa >= edge))])
        if side > 0:
            side_pts = -side_pts[::-1]
        col = column_spacing(side_pts, edge if side < 0 else -edge, noise)
        if col is not None:
            gap = 0.5 * col
    elif good.sum() >= EDGE_SHARP_BINS:
        # the per-bin last points of a sampled edge spread over about the gap (the sampling
        # does not know where the edge is); when they agree to within the noise they are
        # points of the edge itself (the first centimetre of a sill or lintel seen across
        # it, within the surface tolerance) or one scan row along it: the gap is at most
        # their spread, not the density's (synth.wild seed 5: a sill found 4.5 cm high, the
        # capped density gap added to the sill's own points); where one scan row runs
        # along the edge this leaves up to one row spacing (wild 0-11 and 400-411: no
        # height worse by more than 4 mm)
        q1, q3 = np.percentile(edge_pts[good], [25, 75])
        gap = min(gap, max(float(q3 - q1), 2.0 * noise))
    gap = min(gap, g)
    return float(edge + gap if side < 0 else edge - gap), True, float(gap)


#: the wall-surface edge of a side is the per-bin edge that this share of the bins (and at
#: least EDGE_MIN_BINS) reach or pass towards the hole: an occluder in front of the wall
#: (a desk under a window, an open leaf) shadows part of a jamb and makes the hole look
#: larger there, never smaller, so the median of the bins falls into the shadow when it
#: covers half the side (a window 11 cm wide on synth.wild seed 0); a stray point in the
#: hole (noise, a mixed pixel) moves one bin only
EDGE_SHARE = 0.25
EDGE_MIN_BINS = 2
#: fewest per-bin edges of a horizontal side whose spread bounds its gap (refine_side)
EDGE_SHARP_BINS = 6


def nearest_edge(edges: np.ndarray, side: int) -> float:
    """The per-bin edge reached by ``EDGE_SHARE`` of the bins (at least ``EDGE_MIN_BINS``),
    counted from the hole: ``side`` -1, the wall at smaller ``a`` (its edges are maxima)."""
    e = np.sort(np.asarray(edges, dtype=np.float64))
    if side < 0:
        e = e[::-1]
    k = min(len(e), max(EDGE_MIN_BINS, int(np.ceil(EDGE_SHARE * len(e))))) - 1
    return float(e[k])


def column_spacing(x: np.ndarray, edge: float, noise: float):
    """Median spacing of the last scan columns before ``edge`` (x increasing towards it), or None."""
    x = x[(x <= edge + 1e-9) & (x > edge - 0.2)]
    if len(x) < 6:
        return None
    thr = max(2.5 * noise, 0.0015)
    br = np.flatnonzero(np.diff(x) > thr)
    starts = np.r_[0, br + 1]
    ends = np.r_[br + 1, len(x)]
    centres = np.array([x[a:b].mean() for a, b in zip(starts, ends)])
    sizes = ends - starts
    centres = centres[sizes >= 2]
    if len(centres) < 3:
        return None
    d = np.diff(centres[-6:])
    return float(np.median(d))
