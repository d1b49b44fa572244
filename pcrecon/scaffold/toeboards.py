"""Toeboards as thin cuboids: alpha shape + rotating calipers (seed 002 §2.5)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.geometry.polygons import min_area_rectangle

#: heights of standard toeboards, metres: 0.15 m is EN 12811-1's minimum and the
#: system boards' size; 0.225 m is a timber scaffold board on edge (BS EN 12811)
TOEBOARD_HEIGHTS = (0.15, 0.225)
#: a deck edge coplanar with the board shows at least this much below it, metres
MIN_DECK_EDGE = 0.02


@dataclass(frozen=True, eq=False)
class Toeboard:
    """A reconstructed toeboard.

    ``centre`` (3,) metres (cloud's local frame); ``axes`` (3, 3) rows: length,
    height, thickness unit directions; ``size`` (3,) metres along them;
    ``n_points`` supporting raw points.  ``height_source``: 'measured' (from the
    board face, its lower edge at the deck top when that is seen) or 'catalogue'
    (the face continues into a coplanar deck edge whose top is not seen: the board is
    the largest standard height the face holds, :data:`TOEBOARD_HEIGHTS`);
    ``height_evidence`` says why (JSON-ready).
    """

    centre: np.ndarray
    axes: np.ndarray
    size: np.ndarray
    n_points: int
    height_source: str = "measured"
    height_evidence: dict = field(default_factory=dict)

    def corners(self) -> np.ndarray:
        """(8, 3) box corners."""
        s = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
        return self.centre + (s * self.size) @ self.axes


def alpha_shape_points(xy: np.ndarray, alpha: float) -> np.ndarray:
    """Indices of the points on triangles of circumradius < ``alpha`` (the alpha
    shape's support: isolated stray points drop out)."""
    from scipy.spatial import Delaunay, QhullError

    if len(xy) < 4:
        return np.arange(len(xy))
    try:
        tri = Delaunay(xy)
    except QhullError:
        return np.arange(len(xy))
    a, b, c = (xy[tri.simplices[:, i]] for i in range(3))
    la, lb, lc = (np.linalg.norm(b - c, axis=1), np.linalg.norm(c - a, axis=1),
                  np.linalg.norm(a - b, axis=1))
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    R = la * lb * lc / np.maximum(4 * area, 1e-12)
    keep = tri.simplices[R < alpha]
    return np.unique(keep)


def _edges(t: np.ndarray, sigma: float) -> tuple[float, float]:
    """End points of a uniformly covered interval seen with Gaussian noise: the true
    end lies where a fraction sigma / (L sqrt(2 pi)) of the points is beyond it."""
    lo, hi = np.quantile(t, [0.0, 1.0])
    for _ in range(3):
        q = min(0.2, sigma / (max(hi - lo, 1e-3) * np.sqrt(2 * np.pi)))
        lo, hi = np.quantile(t, [q, 1 - q])
    return float(lo), float(hi)


def _dense_edges(t: np.ndarray, bin_: float = 0.01, frac: float = 0.3, max_gap: int = 4
                 ) -> tuple[float, float]:
    """Ends of the densely covered run of ``t`` around its median: a board's face seen
    by a laser has sharp edges, while the points of a tube or mixed pixels straying
    into the face's band are sparse (an extreme-point extent would follow them).
    Dense ``bin_`` bins hold ``frac`` of the median count; the run bridges up to
    ``max_gap`` bins without (a scanner's rows lie 2-4 cm apart on a board 25 m away)."""
    lo = float(t.min())
    k = np.floor((t - lo) / bin_).astype(int)
    cnt = np.bincount(k)
    dense = np.flatnonzero(cnt >= frac * np.median(cnt[cnt > 0]))
    m = int(np.floor((np.median(t) - lo) / bin_))
    i = int(np.searchsorted(dense, m))
    i = min(max(i, 0), len(dense) - 1)
    a = b = i
    while a > 0 and dense[a] - dense[a - 1] <= max_gap + 1:
        a -= 1
    while b < len(dense) - 1 and dense[b + 1] - dense[b] <= max_gap + 1:
        b += 1
    return lo + dense[a] * bin_, lo + (dense[b] + 1) * bin_


def fit_board(raw: np.ndarray, sigma: float, thickness: float, alpha: float = 0.1,
              deck: np.ndarray | None = None, in_plane_sigma: float | None = None):
    """One toeboard from its raw points (k, 3) in facade coordinates.

    The board plane is vertical (fitted to the points' horizontal positions);
    points are projected onto it, the alpha shape drops strays, rotating calipers
    give the rectangle's orientation (snapped to a horizontal long side within
    10 degrees), and the sides are placed by the noise-aware quantiles of
    :func:`_edges`.  The thickness is the prior; the visible face is the outer one,
    so the centre lies half a thickness behind it.  ``deck`` (k, 3) are plane-class
    points around the board: the plank top beside it, when found, is the board's
    lower edge.  ``in_plane_sigma``: the noise within the board's plane when it differs
    from ``sigma`` (a laser's range noise lies across a board facing the scanner, so
    its face keeps sharp edges).  Returns (centre, axes, size, n, height source,
    evidence) in facade coordinates or None.
    """
    if len(raw) < 12:
        return None
    xy = raw[:, :2]
    c = xy.mean(axis=0)
    _, _, vt = np.linalg.svd(xy - c, full_matrices=False)
    along = vt[0] if vt[0][0] >= 0 else -vt[0]
    normal = np.array([-along[1], along[0]])
    if normal[1] < 0:
        normal = -normal
    # keep the points of the board's plane only (plank tops and ledgers next to it go)
    off = (xy - c) @ normal
    for _ in range(2):
        face = np.median(off)
        near = np.abs(off - face) < 2.5 * sigma + thickness / 2
        if near.sum() < 12:
            return None
        c2 = xy[near].mean(axis=0)
        _, _, vt = np.linalg.svd(xy[near] - c2, full_matrices=False)
        along = vt[0] if vt[0][0] >= 0 else -vt[0]
        normal = np.array([-along[1], along[0]])
        if normal[1] < 0:
            normal = -normal
        off = (xy - c) @ normal
    raw, xy = raw[near], xy[near]
    a = (xy - c) @ along
    z = raw[:, 2]
    pts2 = np.column_stack([a, z])
    keep = alpha_shape_points(pts2, alpha)
    if len(keep) < 8:
        return None
    try:
        # the rectangle's first side: its rotation that aligns the rectangle, negated
        ang = -min_area_rectangle(pts2[keep]).angle
    except ReconstructionError:  # the face's points on one line: no board's extent to fit
        return None
    # orient the rectangle's long side; snap it to horizontal (scaffold constraint)
    R = np.array([[np.cos(ang), np.sin(ang)], [-np.sin(ang), np.cos(ang)]])
    r = pts2[keep] @ R.T
    if np.ptp(r[:, 1]) > np.ptp(r[:, 0]):
        ang += np.pi / 2
    ang = (ang + np.pi / 2) % np.pi - np.pi / 2
    if abs(ang) < np.radians(10):
        ang = 0.0
    d_len = np.array([np.cos(ang), np.sin(ang)])
    d_hgt = np.array([-np.sin(ang), np.cos(ang)])
    P = pts2[keep]
    s_in = sigma if in_plane_sigma is None else in_plane_sigma
    l0, l1 = _edges(P @ d_len, s_in)
    h0, h1 = _edges(P @ d_hgt, s_in) if in_plane_sigma is None else _dense_edges(P @ d_hgt)
    source, evidence = "measured", dict(face_height_m=round(h1 - h0, 4))
    if deck is not None and ang == 0.0:
        h0, source, evidence = _lower_edge(deck, c, along, normal, float(np.median((xy - c) @ normal)),
                                           l0, l1, h0, h1, evidence, laser=in_plane_sigma is not None)
    mid2 = d_len * (l0 + l1) / 2 + d_hgt * (h0 + h1) / 2
    face = float(np.median((xy[keep] - c) @ normal))
    cen_xy = c + along * mid2[0] + normal * (face - thickness / 2)
    centre = np.array([cen_xy[0], cen_xy[1], mid2[1]])
    L3 = np.array([along[0] * d_len[0], along[1] * d_len[0], d_len[1]])
    H3 = np.array([along[0] * d_hgt[0], along[1] * d_hgt[0], d_hgt[1]])
    T3 = np.array([normal[0], normal[1], 0.0])
    return (centre, np.vstack([L3, H3, T3]), np.array([l1 - l0, h1 - h0, thickness]), len(keep),
            source, evidence)


def _lower_edge(deck, c, along, normal, face, l0, l1, h0, h1, evidence, laser=False):
    """The board's lower edge: the deck top beside it when seen, else the face's.

    Under isotropic (photogrammetric) noise the deck top's points scatter over the
    face's lower end and every deck point within 8 cm of it counts.  A laser below
    the deck sees its underside there instead, so the top must lie at least
    :data:`MIN_DECK_EDGE` above that end.  When a laser sees no deck top, the face
    may continue into the coplanar edge of the deck the board stands on (it cannot
    be told from the board without the top): a face taller than a standard height
    plus :data:`MIN_DECK_EDGE` is then the largest standard board that fits, with
    ``catalogue`` as the height's source.
    """
    rel_a = (deck[:, :2] - c) @ along
    rel_n = (deck[:, :2] - c) @ normal
    over = (np.abs(rel_a - (l0 + l1) / 2) < (l1 - l0) / 2) & (np.abs(rel_n) < 0.6)
    near = over & (np.abs(deck[:, 2] - h0) < 0.08)
    # a laser's deck top: above the face's lower end and behind the face (not the
    # deck's own edge in the face's plane)
    top = deck[near & (deck[:, 2] > h0 + MIN_DECK_EDGE) & (rel_n < face - 0.02)] if laser else deck[near]
    if laser and len(top):
        # range noise along steep rays scatters the underside of the deck (seen from below,
        # level with the face's lower end) vertically by centimetres: its upper tail is no
        # top.  A top seen from above is the bulk of the points behind the face there.
        beh = deck[near & (rel_n < face - 0.02), 2]
        if np.median(beh) < h0 + MIN_DECK_EDGE:
            top = top[:0]
    if len(top) >= 20:
        # a toeboard stands on the deck: the plank top next to it fixes its lower edge
        # (the plank's edge face is coplanar with the board and blurs the quantile)
        z = float(np.median(top[:, 2]))
        return z, "measured", dict(evidence, lower_edge="deck top", deck_points=len(top))
    fits = [h for h in TOEBOARD_HEIGHTS if h <= h1 - h0 - MIN_DECK_EDGE]
    if laser and fits:
        behind = int((over & (rel_n < face - 0.02) & (deck[:, 2] < h0 + 0.1)).sum())
        return h1 - fits[-1], "catalogue", dict(
            evidence, lower_edge="deck top not seen: the face may continue into the deck edge",
            deck_points_behind=behind, catalogue_m=list(TOEBOARD_HEIGHTS))
    return h0, "measured", dict(evidence, lower_edge="face")


#: a board spans its bay: its ends stand this far inside the standards' axes, metres
#: (a standard's radius plus the clamp's clearance)
BAY_END = 0.045
#: a board seen over at least this share of its bay is extended to the bay's ends
MIN_BAY_SHARE = 0.4


def _span_bay(centre, axes, size, lo, hi, evidence):
    """A toeboard runs from standard to standard (EN 12811-1): a horizontal board seen
    over :data:`MIN_BAY_SHARE` of a bay bounded by standards either side (``lo``,
    ``hi``: their u) but hidden in part (a van, a brace in front) is extended to the
    bay's ends, and its evidence says so."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or abs(axes[0][0]) < 0.98:
        return centre, size, evidence
    half = size[0] / 2 * abs(axes[0][0])
    u0, u1 = centre[0] - half, centre[0] + half
    b0, b1 = lo + BAY_END, hi - BAY_END
    if (u1 - u0) < MIN_BAY_SHARE * (b1 - b0) or (u0 - b0 < 0.05 and b1 - u1 < 0.05):
        return centre, size, evidence
    u0, u1 = min(u0, b0), max(u1, b1)
    c = centre.copy()
    c[0] = (u0 + u1) / 2
    sz = size.copy()
    sz[0] = (u1 - u0) / abs(axes[0][0])
    return c, sz, dict(evidence, length="bay (standard to standard); seen %.2f m" % size[0])


def merge_pieces(pieces: list, max_gap: float = 1.0, ds: float = 0.05, dz: float = 0.06) -> list:
    """Merge the pieces of one board: (lo, hi, voxels (k, 3)) with the same bay bounds
    (standards either side), their faces within ``ds`` and heights within ``dz`` of
    each other, and gaps along the facade below ``max_gap`` (a standard or a brace in
    front of a board hides a stretch of it; the classifier leaves gaps)."""
    out = [list(p) for p in sorted(pieces, key=lambda p: (p[0], p[1], float(p[2][:, 0].min())))]
    merged = True
    while merged:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if (a[0], a[1]) != (b[0], b[1]):
                    continue
                pa, pb = a[2], b[2]
                gap = max(pb[:, 0].min() - pa[:, 0].max(), pa[:, 0].min() - pb[:, 0].max(), 0.0)
                if (abs(np.median(pa[:, 1]) - np.median(pb[:, 1])) < ds
                        and abs(np.median(pa[:, 2]) - np.median(pb[:, 2])) < dz and gap < max_gap):
                    a[2] = np.vstack([pa, pb])
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return [tuple(p) for p in out]


def reconstruct_toeboards(q: np.ndarray, raw: np.ndarray, raw_sigma, facade, standards: np.ndarray,
                          voxel: float, thickness: float = 0.03, min_length: float = 0.3,
                          planes: np.ndarray | None = None,
                          in_plane_sigma: float | None = None) -> list[Toeboard]:
    """Toeboards from toeboard-class voxel centres ``q`` and raw points ``raw`` (facade
    coordinates).  Connected groups are cut at the standards ``standards`` ((k, 2) u, s
    of vertical tubes), since a board spans one bay.  ``planes`` are the plane-class
    raw points (decks) used by :func:`fit_board`."""
    from scipy.spatial import cKDTree

    from pcrecon.geometry.graphs import components

    if len(q) < 6 or len(raw) < 12:
        return []
    # grown 5x further along the facade than across it: occlusion gaps within a bay
    # do not split a board
    pairs = cKDTree(q / np.array([5.0, 1, 1])).query_pairs(2.0 * voxel, output_type="ndarray")
    lab = components(len(q), pairs)[1]
    rtree = cKDTree(raw)
    ptree = cKDTree(planes) if planes is not None and len(planes) else None
    pieces = []
    for L in np.unique(lab):
        m = q[lab == L]
        if len(m) < 6:
            continue
        s_med = float(np.median(m[:, 1]))
        cuts = sorted(float(u) for u, s in standards if abs(s - s_med) < 0.2)
        bounds = [-np.inf, *cuts, np.inf]
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            piece = m[(m[:, 0] > lo) & (m[:, 0] < hi)]
            if len(piece) >= 3:
                pieces.append((lo, hi, piece))
    out = []
    for lo, hi, piece in merge_pieces(pieces):
        if len(piece) < 6 or np.ptp(piece[:, 0]) < min_length - 2 * voxel:
            continue
        # raw points of this piece: near its voxels and inside the bay
        near = rtree.query_ball_point(piece, 1.5 * voxel)
        ii = np.unique(np.concatenate([np.asarray(x, int) for x in near]))
        pts = raw[ii]
        pts = pts[(pts[:, 0] > lo) & (pts[:, 0] < hi)]
        mid = piece.mean(axis=0)
        deck = None
        if ptree is not None:
            ii = ptree.query_ball_point(mid, 0.5 * np.ptp(piece[:, 0]) + 0.6)
            deck = planes[np.asarray(ii, int)] if len(ii) else None
        if deck is None and in_plane_sigma is not None:
            # a laser that sees no plank near the board still sees the face, which may
            # continue into the deck's edge: the catalogue test of :func:`_lower_edge` applies
            deck = np.empty((0, 3))
        fit = fit_board(pts, float(raw_sigma(mid)), thickness, deck=deck, in_plane_sigma=in_plane_sigma)
        if fit is None:
            continue
        centre, axes, size, n, source, evidence = fit
        if size[0] < min_length:
            continue
        centre, size, evidence = _span_bay(centre, axes, size, lo, hi, evidence)
        wc = facade.world(centre[None])[0]
        R = np.column_stack([facade.u, facade.normal, [0, 0, 1.0]])  # facade -> world
        out.append(Toeboard(wc, axes @ R.T, size, n, source, evidence))
    return out
