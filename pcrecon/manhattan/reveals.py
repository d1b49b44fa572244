"""Reveal depth of the openings: how deep the jambs, sill and lintel reach (issue 17).

An opening cut through a wall of thickness T has reveals: planes across the
wall along its sides, from the room-side surface to T behind it.  Their points
lie on the side lines of the opening (in the wall's 2D frame) at depths 0..T
behind the face; what is seen *through* the opening lies metres deeper and
spreads over the whole hole.  So the reveal depth is the end of the run of
depth bins, starting at the face, that the points on the side lines fill
without a gap.  The depth of a window's reveal is also evidence of the wall's
thickness seen from inside only.

A side whose plane does not end at the wall's back face drags the run on to
``MAX_DEPTH``: a door's threshold (the floor runs on into the next room; FZK-Haus
doors came out 0.80 m deep in 0.24 m walls).  Such a plane crosses the wall plane,
so it has points *in front of* the face too: that side is left out of the pool,
unless its own run ends within two ``max_gap`` of the others' (a threshold over a
floor that stops at the wall's back face: synth.wild seed 101's door, 3 cm short
without it).
A door's jambs often run on into walls of the next room flush with them (FZK-Haus:
jamb points on to 0.40 m in 0.24 m walls); its lintel does not (the ceiling beyond is
higher), so a door's depth is its lintel's when the lintel was seen (``MIN_POINTS``)
and the pooled run goes on more than two ``max_gap`` beyond it (a lintel alone, thinly
sampled, ends a few cm short: 2.8 cm on synth.wild seed 0).
(Each side's own run, voted, was tried: a side alone is too sparse, its run ends at
its first gap, 2-27 cm short on synth.wild seeds 0-2.)

Thresholds (name: value, reason):

``SIDE_BAND`` 0.03 m
    half-width of the strip around a side line that holds its reveal points
    (range noise plus the side's location error, a few mm each).
``DEPTH_BIN`` 0.01 m
    depth resolution (the 2 cm target of the issue, halved).
``MAX_DEPTH`` 0.8 m
    deepest reveal looked for (thicker than any wall a room scan shows).
``max_gap`` 0.03 m (argument; the build passes max(3 cm, 2 spacings of the
    sparse parts))
    empty depth that ends the run (a far jamb is sampled every few mm in depth
    at usual densities; more than two spacings of nothing is the end of the
    reveal, or a frame's shadow).
``MIN_POINTS`` 20
    fewer reveal points: the depth is not reported (None).
``FRONT_DEPTH`` 0.15 m, ``FRONT_FILL`` 0.5
    a side whose line has points in at least half of the 1 cm bins 3-15 cm *in
    front of* the face lies on a plane that crosses the wall (a floor under a
    door): it is left out of the pool unless its own run ends with the others'.
    (Clutter exactly at a window's sill height is rarer than that fill.)
"""

from __future__ import annotations

import numpy as np

SIDE_BAND = 0.03
DEPTH_BIN = 0.01
MAX_DEPTH = 0.8
MIN_POINTS = 20
FRONT_DEPTH = 0.15
FRONT_FILL = 0.5


def _box(corners: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the bounding box of the opening's bottom edge swept MAX_DEPTH behind the face
    # (+ a band), over its height (+ a band): every point reveal_depth looks at, and
    # (for a face on the frame's axes) not the room in front nor the wall beside it
    c = np.asarray(corners, dtype=np.float64)
    nxy = np.asarray(normal, dtype=np.float64)[:2]
    back, front = -nxy * MAX_DEPTH, nxy * FRONT_DEPTH
    plan = np.stack([c[0, :2], c[1, :2], c[0, :2] + back, c[1, :2] + back, c[0, :2] + front, c[1, :2] + front])
    lo = np.r_[plan.min(axis=0) - SIDE_BAND, c[:, 2].min() - SIDE_BAND]
    hi = np.r_[plan.max(axis=0) + SIDE_BAND, c[:, 2].max() + SIDE_BAND]
    return lo, hi


def box_rows(columns: tuple, boxes: list) -> list:
    """Rows of the points inside each (lo, hi) box, for all boxes in one chunked pass.

    Each chunk of the three columns is read once for all boxes, while it is in
    cache (six passes over a 10 M point scan per opening cost more than the rest
    of the openings stage).
    """
    from pcrecon.parallel import map_chunks

    x, y, z = columns

    def part(i: int, j: int) -> list:
        xs, ys, zs = x[i:j], y[i:j], z[i:j]
        out = []
        for lo, hi in boxes:
            m = (xs > lo[0]) & (xs < hi[0])
            m &= ys > lo[1]
            m &= ys < hi[1]
            m &= zs > lo[2]
            m &= zs < hi[2]
            out.append(np.flatnonzero(m) + i)
        return out

    parts = map_chunks(part, len(x)) if len(x) else []
    return [np.concatenate([p[k] for p in parts]) if parts else np.zeros(0, dtype=np.intp)
            for k in range(len(boxes))]


def reveal_depths(columns: tuple, openings: list, max_gap: float = 0.03) -> list:
    """:func:`reveal_depth` of every ``(corners, normal)`` in ``openings``, the points of all
    their boxes selected in one pass (:func:`box_rows`)."""
    rows = box_rows(columns, [_box(c, n) for c, n in openings])
    return [reveal_depth(columns, c, n, max_gap, rows=r) for (c, n), r in zip(openings, rows)]


def reveal_depth(columns: tuple, corners: np.ndarray, normal: np.ndarray,
                 max_gap: float = 0.03, rows: np.ndarray | None = None) -> float | None:
    """Depth (metres) of an opening's reveals behind its wall face, or None if unseen.

    Parameters
    ----------
    columns : (x, y, z) 1-D arrays, the scan in the frame of ``corners``
    corners : (4, 3) float64, the opening's rectangle on the face (the order of
        :class:`pcrecon.model.Opening`: bottom edge first)
    normal : (3,) unit normal of the face, into the room
    rows : the rows of ``columns`` inside the opening's box, if already selected
        (:func:`box_rows`)
    """
    c = np.asarray(corners, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    u = c[1] - c[0]
    w = float(np.linalg.norm(u))
    if w <= 0:
        return None
    u /= w
    t0, t1 = float(c[:, 2].min()), float(c[:, 2].max())
    x, y, z = columns
    idx = box_rows(columns, [_box(c, n)])[0] if rows is None else rows
    if not len(idx):
        return None
    P = np.stack([x[idx], y[idx], z[idx]], axis=1).astype(np.float64) - c[0]
    d = -(P @ n)  # > 0 behind the face
    s = P @ u
    t = P[:, 2] + c[0, 2]
    inner_s = (s > SIDE_BAND) & (s < w - SIDE_BAND)
    inner_t = (t > t0 + SIDE_BAND) & (t < t1 - SIDE_BAND)
    sides = (
        (np.abs(s) < SIDE_BAND) & inner_t, (np.abs(s - w) < SIDE_BAND) & inner_t,
        (np.abs(t - t0) < SIDE_BAND) & inner_s, (np.abs(t - t1) < SIDE_BAND) & inner_s,
    )
    deep = (d > 0) & (d < MAX_DEPTH)
    front_bins = np.arange(int(round(SIDE_BAND / DEPTH_BIN)), int(round(FRONT_DEPTH / DEPTH_BIN)))
    crossing = []
    for m in sides:
        fr = np.unique((-d[m & (d < 0)] / DEPTH_BIN).astype(np.int64))
        crossing.append(bool(np.isin(front_bins, fr).mean() >= FRONT_FILL))
    keep = np.zeros(len(d), dtype=bool)
    for m, cross in zip(sides, crossing):
        if not cross:  # (a crossing plane: the floor under a door, not a reveal)
            keep |= m
    dd = d[deep & keep]
    if len(dd) < MIN_POINTS:
        return None
    end = _run_end(dd, max_gap)
    # a crossing side whose own run ends with the others' (a threshold over a floor that
    # does not run on: the ground lies lower outside) is the densest reveal of a door
    for m, cross in zip(sides, crossing):
        if cross and np.count_nonzero(deep & m) >= MIN_POINTS:
            e = _run_end(d[deep & m], max_gap)
            if e and e <= end + 2 * max_gap:
                keep |= m
    end = max(end, _run_end(d[deep & keep], max_gap))
    top = d[deep & sides[3]]
    if crossing[2] and not crossing[3] and len(top) >= MIN_POINTS:
        # a door (the floor runs through it): its lintel when the jambs run on well beyond
        # it (more than two gaps: not the lintel's own sampling), see the module notes
        lintel = _run_end(top, max_gap)
        if lintel and end - lintel > 2 * max_gap:
            end = lintel
    return float(end) if end else None


def _run_end(dd: np.ndarray, max_gap: float) -> float:
    """End (m) of the run of filled depth bins from the face, 0 if the first bins are empty too long."""
    h = np.bincount((dd / DEPTH_BIN).astype(np.int64), minlength=int(MAX_DEPTH / DEPTH_BIN) + 1)
    end, gap = 0, 0
    gap_bins = max(1, int(round(max_gap / DEPTH_BIN)))
    for k, v in enumerate(h):
        if v > 0:
            end, gap = k + 1, 0
        else:
            gap += 1
            if gap >= gap_bins and end > 0:
                break
    return end * DEPTH_BIN
