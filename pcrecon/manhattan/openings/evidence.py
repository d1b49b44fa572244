"""Evidence that a candidate is a hole and not an occlusion shadow.

A real opening is pierced: the scanner sees *into* the wall there (its reveals, just
behind the wall surface: :func:`support`, :func:`reveal_core`), or, with the scanner
stations known, sees *through* it (:func:`seen_through`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


#: seen-through test (name: value, reason):
#: largest sample of the scan whose sight lines are followed (what lies behind an
#: opening is metres of ground and facades: a sample shows it)
SEEN_THROUGH_SAMPLE = 600_000
#: margin kept off a candidate's sides (its reveals and frame lie there)
SEEN_THROUGH_INSET = 0.10
#: cell of the crossing-point coverage (as the support of the outline's faces)
SEEN_THROUGH_CELL = 0.10
#: a candidate is seen through when the sight lines of points behind the wall cross
#: this share of its cells: behind an occlusion shadow the wall is solid and no sight
#: line crosses it (the occluder stops them); through a hole they fill it, less the
#: wedge an open leaf hides
SEEN_THROUGH_MIN_COVER = 0.3
#: fewest crossings that locate a seen-through hole's sides
SEEN_THROUGH_MIN_POINTS = 30
#: a side of a seen-through candidate this far outside the crossings' span is an
#: occlusion shadow's (the region merged with it), and moves to the span
SEEN_THROUGH_TRIM = 0.05

#: in-sight test (:func:`in_sight`): the wall behind an occlusion shadow is hidden from
#: every station by the object in front of it; a hole is in sight of some station.
#: Points nearer the wall than this are the wall's own (its frames, a closed leaf, noise)
#: and hide nothing of it
IN_SIGHT_FRONT = 0.05  # m
#: points this near a station (along the wall's normal) are not between it and the wall
IN_SIGHT_STATION = 0.3  # m
#: the wall's own sampling is read this far around the rectangle (m): wall points (within
#: IN_SIGHT_FRONT of the plane) in the cells there, over the stations' view factor, give the
#: points per steradian a station puts on a surface (its angular sampling in the sample)
IN_SIGHT_RING = 1.0
#: a cell is hidden from a station when the points in front of the wall projected from it into
#: the cell's 3x3 neighbourhood are at least this share of what the station would put on a solid
#: surface filling that view (its angular sampling x the neighbourhood's solid angle).  A solid
#: occluder is sampled like the wall (a dark one at 0.35 of it, seen from one station of three
#: at a third); mixed pixels spread through the room's volume give (their density per m^3) x
#: (range^3 / 3) / (angular sampling x cos): synth.wild 605's window 7.7-9.5 m from its
#: stations ~0.1, where a count of 2 hid it
IN_SIGHT_DENSE = 0.25
#: fewest projections that hide a cell whatever the density (a lone mixed pixel hides nothing)
IN_SIGHT_MIN_HITS = 2
#: a station has a cell in sight only when it would sample it at least this share as densely as
#: the wall around the rectangle is sampled (the median of its cells with points): a view that
#: sparse (grazing, or far) leaves a solid wall looking empty at the wall's resolution, so it is
#: no evidence of a hole (synth.wild 11: a door leaf's shadow seen from a station 7 m along the
#: wall, 1.1 m in front, 81 deg off the normal; FZK-Haus space 1's door, 74 deg off, the one
#: station's view of that whole wall, is in sight)
IN_SIGHT_MIN_SAMPLING = 0.2
#: the stations explain a wall when at least this share of the ring's cells holding wall points
#: are in sight of one of them; else a station that scanned the wall there is missing and the
#: in-sight test has no say
IN_SIGHT_EXPLAINED = 0.5
#: a candidate of which less than this share is in sight of any station is an occlusion
#: shadow, whatever its reveal support (synth.wild 0-11: the leaf shadows beside doors that
#: took the door's jamb for their reveals 0.00; accepted holes 0.36-1.00, the lowest a
#: window whose lower part a piece of furniture hides)
IN_SIGHT_MIN = 0.15
#: a candidate without reveal support is kept as seen through only when this share of it
#: is in sight of a station as well (sight lines to points behind the wall that cross a
#: hidden wall were drawn from the wrong station: a station's shadow is no hole)
IN_SIGHT_THROUGH = 0.5


def through_sample(cloud) -> tuple:
    # every k-th point as float64 columns (scan order: an even spread)
    k = max(1, int(np.ceil(cloud.n / SEEN_THROUGH_SAMPLE)))
    if cloud.pts is not None:
        return tuple(np.ascontiguousarray(cloud.pts[::k, j], dtype=np.float64) for j in range(3))
    return tuple(np.ascontiguousarray(c[::k], dtype=np.float64) for c in cloud.cols)


def seen_through(sample: tuple, stations: np.ndarray, o: np.ndarray, u: np.ndarray, v: np.ndarray,
                 n: np.ndarray, rect: tuple, depth: float, extent: bool = False):
    """Share of a wall rectangle that sight lines to points behind the wall cross.

    A point more than ``depth`` behind the wall plane (``(p - o) . n < -depth``, ``n``
    into the room) was seen through a hole in it; the sight line from a station
    (in front of the wall) to it crosses the plane at one point.  Returns the share
    of the ``SEEN_THROUGH_CELL`` cells of ``rect`` = (s0, s1, t0, t1) (along ``u``,
    ``v`` from ``o``, inset by ``SEEN_THROUGH_INSET``) that hold a crossing, over
    the stations (each point's line from its nearest station).
    With ``extent``, returns ``(share, (a, b))``: also the span
    along ``u`` of the crossings within the rectangle's height (not inset along
    ``u``; ``rect``'s own span when there are fewer than ``SEEN_THROUGH_MIN_POINTS``).
    """
    r0, r1 = rect[0], rect[1]
    s0, s1, t0, t1 = rect
    s0, s1, t0, t1 = s0 + SEEN_THROUGH_INSET, s1 - SEEN_THROUGH_INSET, t0 + SEEN_THROUGH_INSET, t1 - SEEN_THROUGH_INSET
    none = (0.0, (r0, r1)) if extent else 0.0
    if s1 - s0 < SEEN_THROUGH_CELL or t1 - t0 < SEEN_THROUGH_CELL:
        return none
    x, y, z = sample
    d = (x - o[0]) * n[0] + (y - o[1]) * n[1] + (z - o[2]) * n[2]
    idx = np.flatnonzero(d < -depth)
    if not len(idx):
        return none
    P = np.stack([x[idx], y[idx], z[idx]], axis=1)
    dp = d[idx]
    ns_, nt_ = int((s1 - s0) / SEEN_THROUGH_CELL), int((t1 - t0) / SEEN_THROUGH_CELL)
    hit = np.zeros(ns_ * nt_, dtype=bool)
    along: list = []
    st = np.asarray(stations, dtype=np.float64)
    # each point's sight line from its nearest station only (which station saw it is
    # not known; a farther station's line to it may pass through the wall it was not
    # seen through: a point behind the plane of an L-shaped room's inner wall, seen
    # from the station in that wing)
    near = np.argmin(((P[:, None, :] - st[None, :, :]) ** 2).sum(axis=2), axis=1) if len(st) > 1 else \
        np.zeros(len(P), dtype=np.intp)
    for k, S in enumerate(st):
        ds = float((S - o) @ n)
        if ds <= 0:
            continue
        mine = near == k
        if not mine.any():
            continue
        lam = ds / (ds - dp[mine])  # in (0, 1): where the line S -> p meets the plane
        X = S[None, :] + lam[:, None] * (P[mine] - S[None, :]) - o[None, :]
        sc, tc = X @ u, X @ v
        m = (sc > s0) & (sc < s1) & (tc > t0) & (tc < t1)
        if m.any():
            i = np.minimum(((sc[m] - s0) / SEEN_THROUGH_CELL).astype(np.int64), ns_ - 1)
            j = np.minimum(((tc[m] - t0) / SEEN_THROUGH_CELL).astype(np.int64), nt_ - 1)
            hit[i * nt_ + j] = True
        if extent:
            along.append(sc[(sc > r0) & (sc < r1) & (tc > t0) & (tc < t1)])
    share = float(hit.mean())
    if not extent:
        return share
    a = np.concatenate(along) if along else np.zeros(0)
    if len(a) < SEEN_THROUGH_MIN_POINTS:
        return share, (r0, r1)
    # (the extreme crossings: sight lines end at the jambs, and nothing seen
    # behind the wall crosses it elsewhere)
    return share, (float(a.min()), float(a.max()))


def in_sight(sample: tuple, stations: np.ndarray, o: np.ndarray, u: np.ndarray, v: np.ndarray, n: np.ndarray,
             rect: tuple) -> float | None:
    """Share of a wall rectangle that some station has in sight (None: no station in front):
    the mean of :func:`sight_mask`."""
    seen = sight_mask(sample, stations, o, u, v, n, rect)
    return None if seen is None else float(seen.mean())


def _front_stations(stations, o, n) -> list:
    # (station, its distance in front of the wall) for the stations that stand in front of it
    out = []
    for S in np.asarray(stations, dtype=np.float64).reshape(-1, 3):
        ds = float((S - o) @ n)
        if ds > IN_SIGHT_FRONT + IN_SIGHT_STATION:
            out.append((S, ds))
    return out


def _view(S, ds, o, u, v, cs, ct) -> np.ndarray:
    # (nt, ns) view factor cos / r^2 = ds / r^3 of the cells at (cs, ct) seen from S: a station's
    # samples per cell on a surface there are its points per steradian times this (and the cell)
    Sl = S - o
    du, dv = cs[None, :] - float(Sl @ u), ct[:, None] - float(Sl @ v)
    r2 = du * du + dv * dv + ds * ds
    return ds / (r2 * np.sqrt(r2))


def wall_sampling(sample: tuple, front: list, o, u, v, n, rect: tuple):
    """The wall's own sampling around ``rect``: ``(rho, typical, counts)`` or None (no wall points).

    The wall points of the sample (within IN_SIGHT_FRONT of the plane) are counted in
    SEEN_THROUGH_CELL cells over ``rect`` grown by IN_SIGHT_RING.  ``rho``: the median over the
    cells that hold any of a cell's count over the summed view factors of the stations in front
    (the points per steradian a station puts on a surface, stations assumed alike); ``typical``:
    the median count of those cells; ``counts``: the (nt + 2g, ns + 2g) counts (g cells of ring).
    Cells of holes and shadows hold none and do not count.
    """
    s0, s1, t0, t1 = rect
    c = SEEN_THROUGH_CELL
    g = int(np.ceil(IN_SIGHT_RING / c))
    es, et = s0 - g * c, t0 - g * c
    ns = max(1, int(np.ceil((s1 - s0) / c))) + 2 * g
    nt = max(1, int(np.ceil((t1 - t0) / c))) + 2 * g
    x, y, z = sample
    d = (x - o[0]) * n[0] + (y - o[1]) * n[1] + (z - o[2]) * n[2]
    w = np.flatnonzero(np.abs(d) <= IN_SIGHT_FRONT)
    X = np.stack([x[w] - o[0], y[w] - o[1], z[w] - o[2]], axis=1)
    i = np.floor((X @ u - es) / c).astype(np.int64)
    j = np.floor((X @ v - et) / c).astype(np.int64)
    ok = (i >= 0) & (i < ns) & (j >= 0) & (j < nt)
    W = np.zeros((nt, ns))
    np.add.at(W, (j[ok], i[ok]), 1.0)
    has = W > 0
    if not has.any():
        return None
    cs, ct = es + (np.arange(ns) + 0.5) * c, et + (np.arange(nt) + 0.5) * c
    G = sum(_view(S, ds, o, u, v, cs, ct) for S, ds in front)
    return float(np.median(W[has] / G[has])), float(np.median(W[has])), W


def sight_mask(sample: tuple, stations: np.ndarray, o: np.ndarray, u: np.ndarray, v: np.ndarray, n: np.ndarray,
               rect: tuple) -> np.ndarray | None:
    """(nt, ns) bool: the cells of a wall rectangle some station has in sight (None: no station
    in front of the wall); row j, column i is the cell at ``t0 + j c``, ``s0 + i c``.

    For each station ``S`` in front of the wall (``n`` into the room), every point between it
    and the wall (more than IN_SIGHT_FRONT in front of the wall, less far than the station)
    is projected from ``S`` onto the wall plane: there it hides the wall from ``S``.  What a
    solid surface filling a view from ``S`` would give is the station's angular sampling (read
    off the wall's own points around the rectangle: :func:`wall_sampling`) times the view
    factor.  A ``SEEN_THROUGH_CELL`` cell of ``rect`` = (s0, s1, t0, t1) (along ``u``, ``v``
    from ``o``) is hidden from ``S`` when the projections in its 3x3 neighbourhood are at least
    IN_SIGHT_DENSE of that (and IN_SIGHT_MIN_HITS): mixed pixels scattered through the room
    are far sparser than a surface, however long the sight cone.  It is in sight of ``S`` when
    not hidden and ``S`` samples it at least IN_SIGHT_MIN_SAMPLING as densely as the wall
    around is sampled (a grazing or far view leaves a solid wall looking empty).  An occluded
    wall is hidden by a solid object from every station (that is why it has no points); a hole
    is in sight of the station that saw through it.  Which station scanned each point is not
    needed: a point hides what lies behind it from any station.  Without wall points around
    the rectangle, a cell is hidden by IN_SIGHT_MIN_HITS projections alone.
    """
    s0, s1, t0, t1 = rect
    c = SEEN_THROUGH_CELL
    ns, nt = max(1, int(np.ceil((s1 - s0) / c))), max(1, int(np.ceil((t1 - t0) / c)))
    front = _front_stations(stations, o, n)
    if not front:
        return None
    x, y, z = sample
    d = (x - o[0]) * n[0] + (y - o[1]) * n[1] + (z - o[2]) * n[2]
    ref = wall_sampling(sample, front, o, u, v, n, rect)
    # the grid of the rectangle grown by the ring (g cells each side): the rectangle's cells are
    # judged as before (projections inside it only), the ring's to check the stations
    g = int(np.ceil(IN_SIGHT_RING / c)) if ref is not None else 0
    NS, NT = ns + 2 * g, nt + 2 * g
    es, et = s0 - g * c, t0 - g * c
    cs, ct = es + (np.arange(NS) + 0.5) * c, et + (np.arange(NT) + 0.5) * c
    seen = np.zeros((NT, NS), dtype=bool)
    for S, ds in front:
        m = np.flatnonzero((d > IN_SIGHT_FRONT) & (d < ds - IN_SIGHT_STATION))
        lam = ds / (ds - d[m])  # > 1: the sight line S -> p meets the wall beyond p
        Sl = S - o
        X = Sl[None, :] + lam[:, None] * (np.stack([x[m], y[m], z[m]], axis=1) - S[None, :])
        i = np.floor((X @ u - es) / c).astype(np.int64)
        j = np.floor((X @ v - et) / c).astype(np.int64)
        ok = (i >= 0) & (i < NS) & (j >= 0) & (j < NT)
        cnt = np.zeros((NT + 2, NS + 2))
        np.add.at(cnt, (j[ok] + 1, i[ok] + 1), 1.0)
        inner = np.zeros((nt + 2, ns + 2))
        inner[1:-1, 1:-1] = cnt[g + 1:g + 1 + nt, g + 1:g + 1 + ns]
        hits = sum(cnt[a:a + NT, b:b + NS] for a in range(3) for b in range(3))
        hits[g:g + nt, g:g + ns] = sum(inner[a:a + nt, b:b + ns] for a in range(3) for b in range(3))
        if ref is None:
            seen |= hits < IN_SIGHT_MIN_HITS
            continue
        # (S's samples per cell on a solid surface there, the 3x3 neighbourhood's nine times it)
        expect = ref[0] * _view(S, ds, o, u, v, cs, ct)
        hidden = hits >= np.maximum(IN_SIGHT_MIN_HITS, IN_SIGHT_DENSE * 9.0 * expect)
        seen |= ~hidden & (expect >= IN_SIGHT_MIN_SAMPLING * ref[1])
    if ref is not None:
        ring = ref[2] > 0
        ring[g:g + nt, g:g + ns] = False
        if ring.any() and seen[ring].mean() < IN_SIGHT_EXPLAINED:
            # the wall's own points around the rectangle are hidden from these stations too:
            # a station that scanned them is missing (estimated stations), and what is hidden
            # from the others is no evidence (synth.wild 605: a window in the far wing of an L,
            # seen from the station the estimate missed)
            return None
    return seen[g:g + nt, g:g + ns]


def support(br, bc, bd, fy0, fy1, fx0, fx1, core, thick, seg_px) -> float:
    """Seen-into-the-wall support of a candidate: fraction of its perimeter with reveal points.

    The perimeter of the core rectangle is cut into segments of ``seg_px``
    pixels (long enough to hold a point at the wall's spacing, so the measure
    does not depend on the density); a segment is supported when a point
    just behind the wall surface projects within two pixels of it (reveals
    project onto the border).  A surface parallel to the wall inside the
    footprint that holds most of the footprint's inner points is the wall's
    own back face (a thin wall seen from outside through another opening):
    behind an occlusion shadow the wall is solid, so those points are dropped.
    """
    m = (br >= fy0) & (br < fy1) & (bc >= fx0) & (bc < fx1)
    r, c, d = br[m], bc[m], bd[m]
    X0, X1, Y0, Y1 = core
    inner = (r >= Y0 + 2) & (r < Y1 - 2) & (c >= X0 + 2) & (c < X1 - 2)
    di = d[inner & (d > -thick)]
    if len(di) >= 30:
        hst, e = np.histogram(di, bins=np.arange(-thick, 0.0 + 0.01, 0.01))
        k = int(np.argmax(np.convolve(hst, [1, 1, 1], mode="same")))
        zc = 0.5 * (e[k] + e[k + 1])
        slab = inner & (np.abs(d - zc) < 0.025)
        if slab.sum() >= 30 and slab.sum() >= 0.5 * len(di):
            keep = np.abs(d - zc) >= 0.025
            r, c, inner = r[keep], c[keep], inner[keep]
    r, c = r[~inner], c[~inner]
    W, H = X1 - X0, Y1 - Y0
    nw, nh = max(1, int(round(W / seg_px))), max(1, int(round(H / seg_px)))
    total = 2 * nw + 2 * nh
    if len(r) == 0:
        return 0.0
    # nearest side of each border point, and its segment along that side
    dist = np.stack([np.abs(c - X0), np.abs(c - (X1 - 1)), np.abs(r - Y0), np.abs(r - (Y1 - 1))], axis=1)
    side = np.argmin(dist, axis=1)
    along_r = np.clip((r - Y0) * nh // max(H, 1), 0, nh - 1)
    along_c = np.clip((c - X0) * nw // max(W, 1), 0, nw - 1)
    seg = np.where(side == 0, along_r, np.where(side == 1, nh + along_r,
                   np.where(side == 2, 2 * nh + along_c, 2 * nh + nw + along_c)))
    return len(np.unique(seg)) / float(total)


#: the box of a merged region's reveal points is a hole when this share of it is
#: empty (its border pixels hold the reveals' first points, a pixel or two wide)
MERGED_HOLE_EMPTY = 0.8


def reveal_core(br, bc, bd, box, depth: float, min_w_px: float, min_h_px: float):
    """Pixel box (X0, X1, Y0, Y1) of the reveal points inside ``box``, or None.

    Reveal points lie just behind the wall surface (within ``depth``): the jambs,
    sill and lintel of a hole inside a larger, irregular empty region.  The box
    spans their 1st-99th percentiles (a door's reaches the bottom of the region
    when they come within 3 pixels of it); it must be a proper part of ``box``
    and at least ``min_w_px`` x ``min_h_px``.
    """
    X0, X1, Y0, Y1 = box
    m = (br >= Y0) & (br < Y1) & (bc >= X0) & (bc < X1) & (bd > -depth)
    if np.count_nonzero(m) < 20:
        return None
    r, c = br[m], bc[m]
    c0, c1 = (int(v) for v in np.percentile(c, [1, 99]))
    r0, r1 = (int(v) for v in np.percentile(r, [1, 99]))
    c1, r1 = c1 + 1, r1 + 1
    if r0 <= Y0 + 3:
        r0 = Y0
    if c1 - c0 < min_w_px or r1 - r0 < min_h_px or (c1 - c0) * (r1 - r0) >= 0.95 * (X1 - X0) * (Y1 - Y0):
        return None
    return c0, c1, r0, r1



@dataclass(frozen=True, eq=False)
class SightLines:
    """What the seen-through test follows: a sample of the scan and the stations.

    sample : (x, y, z) float64 columns (every k-th point, at most SEEN_THROUGH_SAMPLE);
    stations : (k, 3) float64 scanner positions, the frame of the faces;
    through : whether a candidate without reveals is kept when seen through (``seen_through``);
    what is in sight of the stations (:meth:`in_sight`) is read either way.
    """

    sample: tuple
    stations: np.ndarray
    through: bool = True

    def share(self, o, u, v, n, rect: tuple, depth: float):
        """:func:`seen_through` of ``rect`` with ``extent``: ``(share, (a, b))``."""
        return seen_through(self.sample, self.stations, o, u, v, n, rect, depth, extent=True)

    def in_sight(self, o, u, v, n, rect: tuple):
        """:func:`in_sight` of ``rect``: the share some station has in sight, or None."""
        return in_sight(self.sample, self.stations, o, u, v, n, rect)
