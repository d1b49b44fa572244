"""Stairs between storeys: the stair well through a slab and the flight under it (issue 18, point 6).

A stair connecting storey k to storey k+1 leaves a hole in the slab between them:
over the hole the upper floor is not seen, while under it the scan holds a flight
of treads, horizontal surfaces one riser apart, climbing from the lower floor
towards the upper one.  Found from the points, not from the room split (which
cuts a stair room where its steps stand in the wall band):

1. *Well*: on a plan grid reaching ``margin`` beyond the building, the cells
   where the upper floor is not seen (its seen-mask closed over ``fill_gap``:
   far from a station floors are seen in rings) and no wall stands (points at
   the upper storey's wall heights: over a well there is only air, and its
   walls close it off from the outside, which is unseen as well), opened by
   ``well_open``; components of at least ``min_well_area`` off the box border.
   A component with no flight under it (a scanner's tripod shadow, a room
   nobody scanned, a double-height hall) is no stair; it gets a note only when
   the slab's underside is not seen under it either (a hole, but no stair).
2. *Treads*: the highest point of each plan cell under the well, between the
   floors, is a tread there (the well above is open); their z histogram's sharp
   peaks are the treads.  The riser count is the storey-to-storey rise over the
   peaks' median spacing; the stair is taken when at least ``min_tread_share``
   of the treads it implies are seen at their heights (within ``tread_band``).
3. *Outline*: the well's cells without those under a seen slab underside (a
   landing under a tripod's shadow), as a rectangle along the building's walls
   (the pose angle of its largest room), each side at its percentile of the
   cells and moved onto the densest line of the points on its face inside the
   slab's thickness (cm-accurate where the grid is 5 cm); the side at the top
   of the flight onto the landing's edge face (:func:`_landing_edge`).
4. *Flight*: the tread points inside the outline projected on its axes: the
   axis their height climbs along is the walking line; the going is the slope
   of the treads' middles against their index, the first and last risers the
   fitted ends, the width the treads' extent across (a side within
   ``wall_snap`` of a well wall runs along it).

:func:`pcrecon.building.stair_wells.with_stairs` adds them to a :class:`~pcrecon.building.model.Building`:
each well becomes a hole of its upper floor slab; the rooms holding the flight
and above the well are named on the stair.  The room of the lower storey that holds
the flight reaches up through the well to the upper storey's ceiling (its solid
grown over the well, so the space spans both storeys); where no room holds it, the
well becomes a stair space of its own, from the lower floor to that ceiling.

Only straight flights in a rectangular well are looked for; a well whose flight
cannot be decided gives a note, never a guessed stair.

Thresholds (name: default, reason) in :data:`STAIR_PARAMS`.  Frames: local
metres of the cloud, z up.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pcrecon.building.model import Stair, polygon_area
from pcrecon.geometry.grids import disk

STAIR_PARAMS: dict = {
    "stair_cell": (0.05, "plan cell of the well maps, m (two cells across the thinnest partition)"),
    "level_band": (0.03, "points within this of the upper floor / slab underside show them, m (a floor's noise "
                         "band is ~1 cm, a tread is at least 12 cm from them)"),
    "min_level_points": (1, "points a cell needs to show the upper floor (2 cut the wells short: a floor seen at "
                            "grazing incidence holds single points per cell)"),
    "fill_gap": (0.6, "holes in the seen floor / underside up to this size are closed, m (far from a station "
                      "they are seen in rings tens of cm apart), as the room split's"),
    "wall_band": ((0.3, 2.0), "heights above the upper floor whose points are walls (or furniture) closing a "
                              "well off, m: over the well there is only air"),
    "well_open": (0.35, "the well mask is opened by this radius, m: slivers along walls go, a stair well "
                        "(a flight is at least 0.8 m wide) stays"),
    "min_well_area": (1.5, "smallest stair well, m^2 (a 0.8 m flight of 2 m going)"),
    "min_riser": (0.12, "lowest stair riser, m (building codes: 0.12-0.22)"),
    "max_riser": (0.23, "highest stair riser, m"),
    "tread_bin": (0.005, "z histogram bin of the tread search, m"),
    "tread_band": (0.015, "points within this of a tread's height are on the tread, m (noise ~2-5 mm)"),
    "min_tread_share": (0.6, "share of a flight's treads that must be seen at their heights (the top and "
                             "bottom ones can be hidden from both stations)"),
    "min_tread_cells": (6, "plan cells whose top surface a tread must be to count as seen (a 1 x 0.25 m "
                            "tread covers 100 cells of 5 cm; a sparse scan sees it in rings)"),
    "edge_reach": (0.15, "points this far either side of a well side are its face's evidence, m"),
    "wall_clear": (0.03, "tread points are taken this far inside the well's measured outline, m (off its "
                         "walls' faces, their noise and mixed pixels)"),
    "wall_snap": (0.2, "a flight side this near a side of the well runs along that wall, m (its treads are "
                        "seen to within ~10 cm of it: the erosion off the walls, grazing incidence)"),
    "min_edge_points": (6, "points of the landing's edge face (within 1.5 cm of one line) that move the "
                           "well's side at the top of the flight onto it: its part over the top tread is "
                           "seen at grazing incidence, a few points only"),
    "margin": (1.5, "the well search box reaches this far beyond the building's outline, m (so that "
                     "the outside touches its border)"),
    "stair_sample": (2_000_000, "points sampled for the stair search (a tread holds thousands of them)"),
}


def stair_params(params: dict | None = None) -> dict:
    p = {k: v[0] for k, v in STAIR_PARAMS.items()}
    for k, v in (params or {}).items():
        if k in p and v is not None:
            p[k] = v
    return p


def _grid(xy, lo, cell, shape) -> tuple[np.ndarray, np.ndarray]:
    ij = np.floor((xy - lo) / cell).astype(np.int64)
    ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < shape[0]) & (ij[:, 1] < shape[1])
    return ij, ok


def _seen(xyz, z, band, lo, cell, shape, min_points: int = 1) -> np.ndarray:
    """(nx, ny) bool: cells holding at least ``min_points`` points within ``band`` of height ``z``."""
    sel = np.abs(xyz[:, 2] - z) < band
    ij, ok = _grid(xyz[sel, :2], lo, cell, shape)
    n = np.zeros(int(shape[0]) * int(shape[1]), np.int64)
    np.add.at(n, ij[ok, 0] * shape[1] + ij[ok, 1], 1)
    return (n >= min_points).reshape(shape)


def well_masks(xyz: np.ndarray, lo: np.ndarray, hi: np.ndarray, floor_z: float, p: dict):
    """(labels (nx, ny) int32, count, grid origin (2,)) of the candidate wells in the plan box lo..hi.

    The box must reach beyond the building: the outside (no floor either) is the part touching the
    box's border, and is left out; a well is closed off from it and from the wall bodies by its
    walls' faces (points at wall heights over the upper floor).
    """
    import cv2

    cell = p["stair_cell"]
    lo = np.asarray(lo, float)
    shape = tuple(np.ceil((np.asarray(hi, float) - lo) / cell).astype(int) + 1)
    close = disk(round(0.5 * p["fill_gap"] / cell))
    # (the underside is no evidence here: a tread can lie at its height, and the closing would join
    # that tread to the landing's underside; what is under the floor's gaps is decided by the treads)
    seen = _seen(xyz, floor_z, p["level_band"], lo, cell, shape, p["min_level_points"]).astype(np.uint8)
    seen = cv2.morphologyEx(seen, cv2.MORPH_CLOSE, close)
    # walls: cells with points at the upper storey's wall heights; over an open well there is only
    # air, so its walls' faces close it off from the wall bodies and the outside (unseen as well)
    zb = xyz[:, 2]
    wall = (zb > floor_z + p["wall_band"][0]) & (zb < floor_z + p["wall_band"][1])
    barrier = np.zeros(shape, np.uint8)
    ij, ok = _grid(xyz[wall, :2], lo, cell, shape)
    barrier[ij[ok, 0], ij[ok, 1]] = 1
    barrier = cv2.dilate(barrier, disk(1))
    hole = ((seen == 0) & (barrier == 0)).astype(np.uint8)
    hole = cv2.morphologyEx(hole, cv2.MORPH_OPEN, disk(round(p["well_open"] / cell)))
    n, lab = cv2.connectedComponents(hole, connectivity=4)
    areas = np.bincount(lab.ravel(), minlength=n) * cell * cell
    keep = areas >= p["min_well_area"]
    keep[0] = False
    border = np.unique(np.r_[lab[0], lab[-1], lab[:, 0], lab[:, -1]])
    keep[border] = False
    # renumber the kept components 1..m in label order (deterministic)
    new = np.zeros(n, np.int32)
    new[np.flatnonzero(keep)] = np.arange(1, int(keep.sum()) + 1)
    return new[lab], int(keep.sum()), lo


def _cell_tops(q: np.ndarray, lo, cell, shape) -> np.ndarray:
    """Highest z of the points ``q`` (m, 3) in each plan cell they fall in: over a flight, its treads
    (the well above is open; risers and the flight's side face reach no higher than their tread)."""
    ij, ok = _grid(q[:, :2], lo, cell, shape)
    key = ij[ok, 0] * shape[1] + ij[ok, 1]
    z = q[ok, 2]
    order = np.lexsort((z, key))
    k = key[order]
    last = np.r_[k[1:] != k[:-1], True] if len(k) else np.zeros(0, bool)
    return z[order][last]


def _on_top(q: np.ndarray, lo, cell, shape, band: float) -> np.ndarray:
    """The points of ``q`` within ``band`` of the highest point of their plan cell."""
    ij, ok = _grid(q[:, :2], lo, cell, shape)
    q, ij = q[ok], ij[ok]
    key = ij[:, 0] * shape[1] + ij[:, 1]
    top = np.full(int(shape[0]) * int(shape[1]), -np.inf)
    np.maximum.at(top, key, q[:, 2])
    return q[q[:, 2] > top[key] - band]


def _peaks(z: np.ndarray, z0: float, z1: float, p: dict, refine: np.ndarray) -> np.ndarray:
    """Heights (ascending) of the sharp peaks of the z histogram of ``z`` (cell tops) in (z0, z1): the
    treads, each refined to the median of the ``refine`` heights (all points) near it."""
    b = p["tread_bin"]
    edges = np.arange(z0, z1 + b, b)
    h, _ = np.histogram(z, edges)
    if not h.any():
        return np.zeros(0)
    s = np.convolve(h, np.ones(3), "same")
    base = max(float(np.median(s)), 1.0)
    w = max(int(round(0.5 * p["min_riser"] / b)), 1)  # two treads are at least a riser apart
    out = []
    for i in np.argsort(-s, kind="stable"):
        if s[i] < max(4.0 * base, p["min_tread_cells"]):
            break
        if all(abs(i - j) > w for j in out):
            out.append(int(i))
    centres = []
    for i in sorted(out):
        c = edges[i] + 0.5 * b
        near = refine[np.abs(refine - c) < p["tread_band"]]
        centres.append(float(np.median(near)) if len(near) else float(c))
    return np.asarray(centres)


def _risers(peaks: np.ndarray, f0: float, f1: float, p: dict):
    """(riser count, riser height, matched (tread index, peak z) pairs) or None."""
    if len(peaks) < 3:
        return None
    d = np.diff(peaks)
    d = d[(d >= p["min_riser"]) & (d <= p["max_riser"])]
    if not len(d):
        return None
    n = int(round((f1 - f0) / float(np.median(d))))
    if n < 3:
        return None
    r = (f1 - f0) / n
    if not p["min_riser"] <= r <= p["max_riser"]:
        return None
    idx = np.rint((peaks - f0) / r).astype(int)
    ok = (idx >= 1) & (idx <= n - 1) & (np.abs(peaks - (f0 + idx * r)) < p["tread_band"])
    pairs = sorted({int(i): float(z) for i, z in zip(idx[ok], peaks[ok])}.items())
    if len(pairs) < max(3, p["min_tread_share"] * (n - 1)):
        return None
    return n, float(r), pairs


def _axes(angle: float) -> np.ndarray:
    """(2, 2) rows: the unit axes of a rectangle turned so ``rotate(p, angle)`` aligns it."""
    c, s = np.cos(-angle), np.sin(-angle)
    return np.array([[c, s], [-s, c]])


def _flight(q: np.ndarray, pairs, axes, p: dict):
    """Walking line of the flight: (axis (2,), across (2,), lo[i], hi[i], across extents) or None.

    ``q``: the top-surface points under the well (a riser's or the flight's side face's points at a
    tread's height are not on the tread)."""
    tread_pts = [q[np.abs(q[:, 2] - z) < p["tread_band"], :2] for _, z in pairs]
    keep = [(i, t) for (i, _), t in zip(pairs, tread_pts) if len(t) >= p["min_tread_cells"]]
    if len(keep) < 3:
        return None
    idx = np.array([i for i, _ in keep], float)
    best = None
    for a in range(2):
        for sign in (1.0, -1.0):
            u = sign * axes[a]
            mid = np.array([np.median(t @ u) for _, t in keep])
            slope = np.polyfit(idx, mid, 1)[0]
            if best is None or slope > best[0]:
                best = (slope, u, axes[1 - a])
    slope, u, v = best
    if slope <= 0:
        return None
    mid = np.array([np.median(t @ u) for _, t in keep])
    return u, v, idx, mid, _extent(np.concatenate([t @ v for _, t in keep]))


def _extent(x: np.ndarray, b: float = 0.02, share: float = 0.2) -> tuple:
    """(low, high) of the run of ``b``-bins around the median of ``x`` each holding at least ``share``
    of the median bin's count: the treads' extent across the walking line, without the stray points
    (noise and mixed pixels off the well's walls) a percentile would reach."""
    m = float(np.median(x))
    edges = np.arange(x.min() - b, x.max() + 2 * b, b)
    h, _ = np.histogram(x, edges)
    ok = h >= share * np.median(h[h > 0])
    i0 = i1 = int(np.clip(np.searchsorted(edges, m) - 1, 0, len(h) - 1))
    while i0 > 0 and ok[i0 - 1]:
        i0 -= 1
    while i1 < len(h) - 1 and ok[i1 + 1]:
        i1 += 1
    x = x[(x >= edges[i0]) & (x <= edges[i1 + 1])]
    return float(np.percentile(x, 0.5)), float(np.percentile(x, 99.5))


def _refine_side(pts: np.ndarray, origin: np.ndarray, normal: np.ndarray, reach: float, b: float = 0.005) -> float:
    """Offset along ``normal`` of the densest line of ``pts`` within ``reach`` of ``origin``'s line (0: none)."""
    d = (pts - origin) @ normal
    d = d[np.abs(d) < reach]
    if len(d) < 20:
        return 0.0
    h, e = np.histogram(d, np.arange(-reach, reach + b, b))
    i = int(np.argmax(np.convolve(h, np.ones(3), "same")))
    c = e[i] + 0.5 * b
    near = d[np.abs(d - c) < 1.5 * b]
    return float(np.median(near)) if len(near) else float(c)


def _outline(cells_xy: np.ndarray, band_pts: np.ndarray, p: dict, angle: float | None = None) -> np.ndarray:
    """(4, 2) CCW rectangle of a well, turned by ``angle`` (the building's walls; default: the
    min-area rectangle of its cells), each side on its face's points."""
    from pcrecon.geometry.polygons import min_area_rectangle

    ax = _axes(min_area_rectangle(cells_xy).angle if angle is None else angle)
    ext = []
    for a in range(2):
        # (percentiles, not the extremes: a bump of the mask where the floor by the edge was not seen
        # would move a side; cell centres: the mask reaches half a cell beyond them)
        t = cells_xy @ ax[a]
        for sign, q in ((-1.0, 1.0), (1.0, 99.0)):
            side = sign * (np.percentile(t, q) + sign * 0.5 * p["stair_cell"])
            o = ax[a] * sign * side
            ext.append(side + _refine_side(band_pts, o, sign * ax[a], p["edge_reach"]))
    (um, up_), (vm, vp) = (-ext[0], ext[1]), (-ext[2], ext[3])
    u, v = ax[0], ax[1]
    ring = np.array([um * u + vm * v, up_ * u + vm * v, up_ * u + vp * v, um * u + vp * v])
    return ring if polygon_area(ring) > 0 else ring[::-1].copy()


def find_stairs(xyz: np.ndarray, levels: Sequence, extent: np.ndarray, params: dict | None = None,
                seed: int = 0, angle: float | None = None) -> tuple[tuple, list]:
    """Stairs between consecutive storeys of a building scan.

    Parameters
    ----------
    xyz : (n, 3) float64, local metres (the whole building; a seeded sample is taken)
    levels : sequence of :class:`pcrecon.building.storeys.StoreyLevels`, lowest first
    extent : (m, 2) float64, plan points the building lies among (its storeys' outlines, rooms);
        the search box reaches ``margin`` beyond them
    params : overrides of :data:`STAIR_PARAMS`
    seed : sampling seed
    angle : radians, optional
        Plan angle of the building's walls (``rotate(p, angle)`` puts them along the axes, as
        :attr:`pcrecon.model.BuildingModel.rotation`): the wells' sides follow it.  Default: each
        well's own minimum-area rectangle (its cells are 5 cm: a degree or so off).

    Returns
    -------
    (stairs, notes): tuple of :class:`pcrecon.building.model.Stair` (ids in storey, then plan order),
    list of str (wells whose flight could not be decided).
    """
    p = stair_params(params)
    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) > p["stair_sample"]:
        from pcrecon.building.memory import seeded_sample

        xyz = seeded_sample(xyz, p["stair_sample"], seed)  # (in chunks: no draw of the scan's size)
    stairs, notes = [], []
    for k in range(len(levels) - 1):
        lower, upper = levels[k], levels[k + 1]
        f0, f1 = float(lower.elevation), float(upper.elevation)
        under = upper.slab_below
        if under is None:
            continue  # (no slab underside seen: no slab to find a hole in)
        band = xyz[(xyz[:, 2] > f0 - 0.05) & (xyz[:, 2] < f1 + p["wall_band"][1])]
        ext = np.asarray(extent, float).reshape(-1, 2)
        lab, n, lo = well_masks(band, ext.min(axis=0) - p["margin"], ext.max(axis=0) + p["margin"], f1, p)
        for w in range(1, n + 1):
            st, note = _stair_in_well(band, lab == w, lo, lower, upper, float(under), p, len(stairs), angle)
            if st is not None:
                stairs.append(st)
            elif note:
                notes.append(note)
    return tuple(stairs), notes


def _off_underside(pts, mask, lo, under, treads, p) -> np.ndarray:
    """The well mask cut where the slab's underside is seen (a floor hidden under a scanner's tripod on
    the landing is no hole), its largest part.  Underside points at a tread's height are no evidence
    (that tread may lie at the underside's height).  (The slab's edge face is no cut: the top tread's
    nosing shows a line of mixed pixels above it; see :func:`_landing_edge`.)"""
    import cv2

    cell = p["stair_cell"]
    if any(abs(under - t) < p["tread_band"] + p["level_band"] for t in treads):
        return mask
    # (not closed: mixed pixels over the top tread's nosing fall in the underside's band here and there,
    # and a closing would join them to the landing's underside, cutting the top tread off; the opening
    # below removes what the underside's rings leave of a tripod's shadow)
    m = cv2.dilate(_seen(pts, under, p["level_band"], lo, cell, mask.shape).astype(np.uint8), disk(1))
    out = (mask & (m == 0)).astype(np.uint8)
    out = cv2.morphologyEx(out, cv2.MORPH_OPEN, disk(round(p["well_open"] / cell)))
    n, lab = cv2.connectedComponents(out, connectivity=4)
    if n < 2:
        return mask
    big = 1 + int(np.argmax(np.bincount(lab.ravel(), minlength=n)[1:]))
    return lab == big


def _landing_edge(ring: np.ndarray, u: np.ndarray, last: float, going: float, edge_pts: np.ndarray,
                  p: dict) -> np.ndarray:
    """The well's side at the top of the flight on the landing's edge.

    Between the top tread and the upper floor only the last riser and the slab's edge stand in a
    well: the densest line of those points across the walking line, from half a going before the
    fitted last riser on (the top tread's nosing shows a line of mixed pixels one going short of it),
    is the edge.  The floor mask misses it both ways: a landing hidden under a scanner's tripod and
    seen from below only at grazing incidence runs it on, mixed pixels at the floor's height over the
    top tread cut it short.  Without such a line, a side short of the last riser goes to it."""
    v = np.array([-u[1], u[0]])
    rv, ru = ring @ v, ring @ u
    far = float(ru.max())
    # (off the well's side walls, whose faces reach these heights all along the well)
    inner = (edge_pts @ v > rv.min() + p["edge_reach"]) & (edge_pts @ v < rv.max() - p["edge_reach"])
    t = edge_pts[inner] @ u
    lo_t, hi_t = last - 0.5 * going, max(far, last) + p["edge_reach"]
    t = t[(t > lo_t) & (t < hi_t)]
    edge = None
    if len(t) >= p["min_edge_points"]:
        b = 0.01
        h, e = np.histogram(t, np.arange(lo_t, hi_t + b, b))
        i = int(np.argmax(np.convolve(h, np.ones(3), "same")))
        if h[max(i - 1, 0): i + 2].sum() >= p["min_edge_points"]:
            c = e[i] + 0.5 * b
            edge = float(np.median(t[np.abs(t - c) < 1.5 * b]))
    if edge is None:
        if far >= lo_t:
            return ring
        edge = last
    out = ring.copy()
    top = ru > 0.5 * (far + float(ru.min()))
    out[top] += np.outer(edge - ru[top], u)
    return out


def _stair_in_well(pts, mask, lo, lower, upper, under, p, sid, angle=None):
    """The stair under one well mask, or (None, note)."""
    import cv2

    cell = p["stair_cell"]
    f0, f1 = float(lower.elevation), float(upper.elevation)
    ii, jj = np.nonzero(mask)
    cells_xy = np.c_[lo[0] + (ii + 0.5) * cell, lo[1] + (jj + 0.5) * cell]
    inner = cv2.erode(mask.astype(np.uint8), disk(1)).astype(bool)  # (off the well's walls)
    ij, ok = _grid(pts[:, :2], lo, cell, mask.shape)
    sel = np.zeros(len(pts), bool)
    sel[ok] = inner[ij[ok, 0], ij[ok, 1]]
    q = pts[sel & (pts[:, 2] > f0 + 0.5 * p["min_riser"]) & (pts[:, 2] < f1 - 0.5 * p["min_riser"])]
    where = f"storeys {lower.index}-{upper.index}: a {mask.sum() * cell * cell:.1f} m^2 hole in the slab at " \
            f"({cells_xy[:, 0].mean():.2f}, {cells_xy[:, 1].mean():.2f})"
    got = _risers(_peaks(_cell_tops(q, lo, cell, mask.shape), f0, f1, p, q[:, 2]), f0, f1, p)
    if got is None:
        # the slab's underside seen under most of it: the floor was only hidden from above (a scanner's
        # tripod, furniture), no hole in the slab; else say so
        u = _seen(pts, under, p["level_band"], lo, cell, mask.shape).astype(np.uint8)
        u = cv2.morphologyEx(u, cv2.MORPH_CLOSE, disk(round(0.5 * p["fill_gap"] / cell)))
        if u[mask].mean() > 0.5:
            return None, None
        return None, f"{where} has no stair flight under it that could be measured (not modelled as a stair)"
    n, r, pairs = got
    mask = _off_underside(pts, mask, lo, under, [f0 + i * r for i in range(1, n)], p)
    ii, jj = np.nonzero(mask)
    cells_xy = np.c_[lo[0] + (ii + 0.5) * cell, lo[1] + (jj + 0.5) * cell]
    ij, ok = _grid(pts[:, :2], lo, cell, mask.shape)
    # the well's outline: faces inside the slab's thickness, off the tread heights
    near = np.zeros(len(pts), bool)
    dil = cv2.dilate(mask.astype(np.uint8), disk(round(p["edge_reach"] / cell) + 1)).astype(bool)
    near[ok] = dil[ij[ok, 0], ij[ok, 1]]
    zb = pts[:, 2]
    in_slab = near & (zb > under + p["level_band"]) & (zb < f1 - p["level_band"])
    for _, z in pairs:
        in_slab &= np.abs(zb - z) > p["tread_band"]
    ring = _outline(cells_xy, pts[in_slab, :2], p, angle)
    from pcrecon.geometry.polygons import min_area_rectangle

    axes = _axes(min_area_rectangle(ring).angle)
    # the treads inside the measured well (off its walls by a few cm): the mask's erosion and its cut
    # at the walls' evidence lose a strip along them
    from shapely.geometry import Polygon

    from pcrecon.geometry.polygons import points_in_polygon

    zq = pts[:, 2]
    q2 = pts[(zq > f0 + 0.5 * p["min_riser"]) & (zq < f1 - 0.5 * p["min_riser"])]
    q2 = q2[points_in_polygon(q2[:, :2], Polygon(ring).buffer(-p["wall_clear"], join_style=2))]
    fl = _flight(_on_top(q2, lo, cell, mask.shape, p["tread_band"]), pairs, axes, p)
    if fl is None:
        return None, f"{where}: treads found, but no walking line climbs through them (not modelled as a stair)"
    u, v, idx, mid, (a0, a1) = fl
    # tread i spans first + (i - 1) * going .. first + i * going: its middle climbs one going per
    # tread (medians: a tread seen sparsely or in part still has its middle in place)
    going, c = np.polyfit(idx - 0.5, mid, 1)
    first, last = c, c + (n - 1) * going
    ring = _landing_edge(ring, u, last, going, pts[near & (zb > f1 - r + p["tread_band"]) & (zb < f1 - p["level_band"]), :2],
                         p)
    # a flight against a wall of the well reaches it (its treads' last cells by the wall are lost to
    # the well's erosion and to grazing incidence)
    wv = ring @ v
    a0 = float(wv.min()) if a0 - wv.min() < p["wall_snap"] else float(a0)
    a1 = float(wv.max()) if wv.max() - a1 < p["wall_snap"] else float(a1)
    width, mid = a1 - a0, 0.5 * (a0 + a1)
    return Stair(id=sid, storey_from=lower.index, storey_to=upper.index, well=ring,
                 start=u * first + v * mid, end=u * last + v * mid, width=float(width), risers=int(n),
                 riser=float(r), going=float(going), bottom=f0, top=f1,
                 treads_seen=len(pairs)), None
