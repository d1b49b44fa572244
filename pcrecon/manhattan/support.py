"""Outlines regularised by the support of their faces (issue 17).

A boundary line of a projection is a face of the room: ``coord[axis] = rho``
over its span, across the room's extent in the missing axis.  It is *supported*
when the scan's points within a band of that plane cover a share of the face's
area (10 cm cells), as a wall, floor or ceiling does.  A surface crossing the
plane (the floor under a wall, a perpendicular wall) covers only a line of
cells there; an occlusion shadow or a gap in the projection image covers
nothing.  Lines that are not supported are dropped and the outline is rebuilt
from the arrangement of the supported lines (each cell of that grid is inside
when the silhouette fills most of it): the simplest outline that explains the
evidence, however much the silhouette was notched by furniture and shadows.

Thresholds (name: value, reason):

``SUPPORT_CELL`` 0.10 m
    cell of the face coverage (wider than the ring spacing of a far wall).
``SUPPORT_MIN_COVER`` 0.15
    a face is supported when its points cover this share of its cells: a wall
    half hidden behind a bookcase still shows its top and sides, a crossing
    surface covers one row of cells (under 10 % of a face 1 m or more across).
``SUPPORT_BAND`` max(3 sigma, 2 cm)
    half-width of the band around the plane (noise, and the wall's waviness).
``SUPPORT_WINDOW`` 0.10 m
    the face's plane is the densest slab of points within this of the line.
``CELL_INSIDE`` 0.5
    an arrangement cell is inside when the silhouette fills this share of it.
"""

from __future__ import annotations

import numpy as np

SUPPORT_CELL = 0.10
#: the face's plane is looked for this far from its traced line (the Douglas-
#: Peucker threshold's order: a short face's line may sit that far off)
SUPPORT_WINDOW = 0.10
SUPPORT_MIN_COVER = 0.15
CELL_INSIDE = 0.5


def face_cover(P, axis: int, rho: float, span: tuple, other: tuple, band: float,
               other_axis: int, span_axis: int) -> float:
    """Share of the face ``coord[axis] = rho`` (``span`` along ``span_axis``, ``other`` along
    ``other_axis``) whose 10 cm cells hold a point within ``band`` of the plane.

    Parameters
    ----------
    P : (n, 3) float64, pose frame, or its three columns (a tuple of contiguous (n,)
        arrays: one pass over the plane's column, then only its slab's points, rather
        than five passes over strided columns; :func:`line_support` passes them)
    """
    cols = P if isinstance(P, tuple) else tuple(np.ascontiguousarray(P[:, j]) for j in range(3))
    s0, s1 = sorted(span)
    o0, o1 = sorted(other)
    if s1 - s0 < SUPPORT_CELL or o1 - o0 < SUPPORT_CELL:
        return float("nan")  # a sliver: too small to decide on
    sel = np.flatnonzero(np.abs(cols[axis] - rho) < SUPPORT_WINDOW)
    sv, ov = cols[span_axis][sel], cols[other_axis][sel]
    inside = (sv > s0) & (sv < s1) & (ov > o0) & (ov < o1)
    sel, sv, ov = sel[inside], sv[inside], ov[inside]
    if sel.size:
        # the face's plane is the densest slab near the line (the traced line of a
        # short face can sit centimetres off its plane)
        v = cols[axis][sel]
        h = np.bincount(((v - rho + SUPPORT_WINDOW) / band).astype(np.int64))
        k = int(np.argmax(np.convolve(h, [1, 1], mode="full")[: len(h) + 1]))
        centre = rho - SUPPORT_WINDOW + k * band
        on = np.abs(v - centre) < band
        sv, ov = sv[on], ov[on]
    n_s = max(1, int((s1 - s0) / SUPPORT_CELL))
    n_o = max(1, int((o1 - o0) / SUPPORT_CELL))
    if not sv.size:
        return 0.0
    i = np.minimum(((sv - s0) / (s1 - s0) * n_s).astype(np.int64), n_s - 1)
    j = np.minimum(((ov - o0) / (o1 - o0) * n_o).astype(np.int64), n_o - 1)
    return float(np.count_nonzero(np.bincount(i * n_o + j, minlength=n_s * n_o))) / (n_s * n_o)


def line_support(P: np.ndarray, plane: tuple, lines: list, lo: np.ndarray, hi: np.ndarray,
                 band: float) -> np.ndarray:
    """Cover (see :func:`face_cover`) of every boundary line of one projection.

    Parameters
    ----------
    P : (n, 3) float64, pose frame (a sample of the points in the room's box)
    plane : (a, b, c) axes of the projection (:data:`pcrecon.manhattan.projection.PLANES`)
    lines : list of :class:`pcrecon.manhattan.boundary.Line`
    lo, hi : (3,) the room's extent (the missing axis spans it)
    band : float, metres

    Returns
    -------
    (len(lines),) float64 in [0, 1]; NaN for a line too short to decide on (it
    does not define the arrangement: the outline rebuilt without it shows
    whether the silhouette needs it)
    """
    a, b, c = plane
    out = np.zeros(len(lines))
    cols = tuple(np.ascontiguousarray(P[:, j]) for j in range(3))
    # stay a band off the ends: the perpendicular faces' points lie there
    for k, ln in enumerate(lines):
        ax, sax = (a, b) if ln.vertical else (b, a)
        s0, s1 = sorted((ln.start, ln.end))
        out[k] = face_cover(cols, ax, ln.rho, (s0 + 2 * band, s1 - 2 * band),
                            (lo[c] + 2 * band, hi[c] - 2 * band), band, c, sax)
    return out


#: a face without points is still a face when something stands between it and
#: every station: this many points within ``SIGHT_RADIUS`` of the sight line
SIGHT_POINTS = 5
SIGHT_RADIUS = 0.05


def face_centres(plane: tuple, lines: list, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(len(lines), 3) centre of each line's face (pose frame)."""
    a, b, c = plane
    out = np.zeros((len(lines), 3))
    for k, ln in enumerate(lines):
        ax, sax = (a, b) if ln.vertical else (b, a)
        out[k, ax] = ln.rho
        out[k, sax] = 0.5 * (ln.start + ln.end)
        out[k, c] = 0.5 * (lo[c] + hi[c])
    return out


def hidden(P: np.ndarray, stations: np.ndarray, centre: np.ndarray) -> bool:
    """Whether points block the sight line from every station to ``centre`` (pose frame).

    The last 10 cm before the face and the first 30 cm from the scanner are not
    looked at (the face's own neighbours, the tripod).
    """
    if stations is None or not len(stations):
        return False
    for s in np.asarray(stations, dtype=np.float64):
        d = centre - s
        L = float(np.linalg.norm(d))
        if L < 0.5:
            return False
        d /= L
        q = P - s
        along = q @ d
        m = (along > 0.3) & (along < L - 0.1)
        if not m.any():
            return False
        perp = np.linalg.norm(q[m] - along[m, None] * d[None, :], axis=1)
        if np.count_nonzero(perp < SIGHT_RADIUS) < SIGHT_POINTS:
            return False  # this station sees the face: no points there means no face
    return True


def regularised_image(img: np.ndarray, origin: np.ndarray, grid: float, lines: list,
                      keep: np.ndarray, walls: tuple = ((), ()), inside_img: np.ndarray | None = None
                      ) -> np.ndarray | None:
    """Silhouette rebuilt on the arrangement of the kept lines, or None if nothing changes.

    The outermost line of each orientation is always kept (it bounds the extent
    even where a side is open).  ``walls`` adds positions (first-axis values,
    second-axis values) of planes known to bound the room (the extent's walls,
    floor and ceiling).  A cell of the grid of kept positions is inside when the
    silhouette ``img`` fills at least ``CELL_INSIDE`` of it; then, where
    ``inside_img`` (what the scan saw at all) is given, a cell it fills joins an
    inside neighbour across an edge that no supported line holds: a supported
    wall bounds the room, an unsupported gap of the silhouette does not.  A cell
    nothing was seen in joins when inside cells hold it on two opposite sides across
    such edges: a slot (a shadow between two seen parts, such as the strip a short
    line kept as hidden cuts across the grid) whose two faces have no wall points.
    """
    keep = np.asarray(keep, dtype=bool).copy()
    if keep.all():
        return None
    supported = keep.copy()  # (before the outermost lines are forced in)
    h, w = img.shape
    for vert in (True, False):
        idx = [k for k, ln in enumerate(lines) if ln.vertical == vert]
        if not idx:
            continue
        rhos = np.array([lines[k].rho for k in idx])
        keep[idx[int(np.argmin(rhos))]] = True
        keep[idx[int(np.argmax(rhos))]] = True
    if keep.all():
        return None
    px = [lambda v: int(round((v - origin[0]) / grid)), lambda v: int(round((v - origin[1]) / grid))]
    # pixel edges of the kept positions (columns for vertical lines, rows for horizontal)
    cols = {px[0](ln.rho) for ln, k in zip(lines, keep) if k and ln.vertical}
    rows = {px[1](ln.rho) for ln, k in zip(lines, keep) if k and not ln.vertical}
    cols = sorted(min(max(c, 0), w) for c in cols | {px[0](v) for v in walls[0]})
    rows = sorted(min(max(r, 0), h) for r in rows | {px[1](v) for v in walls[1]})
    if len(cols) < 2 or len(rows) < 2:
        return None
    # supported segments: (vertical, pixel position, pixel span) of the supported lines
    segs = [(ln.vertical, px[0 if ln.vertical else 1](ln.rho),
             sorted(px[1 if ln.vertical else 0](v) for v in (ln.start, ln.end)))
            for ln, k in zip(lines, supported) if k]

    def held(vertical: bool, pos: int, a: int, b: int) -> bool:
        mid = 0.5 * (a + b)
        return any(v == vertical and abs(q - pos) <= 1 and sp[0] <= mid <= sp[1] for v, q, sp in segs)

    nI, nJ = len(cols) - 1, len(rows) - 1
    inside = np.zeros((nI, nJ), dtype=bool)
    seen = np.zeros((nI, nJ), dtype=bool)
    occ = img.astype(bool)
    for i in range(nI):
        for j in range(nJ):
            i0, i1, j0, j1 = cols[i], cols[i + 1], rows[j], rows[j + 1]
            if i1 <= i0 or j1 <= j0:
                continue
            inside[i, j] = occ[j0:j1, i0:i1].mean() >= CELL_INSIDE
            if inside_img is not None:
                seen[i, j] = inside_img[j0:j1, i0:i1].mean() >= CELL_INSIDE

    def joins(i: int, j: int, di: int, dj: int) -> bool:
        # whether cell (i, j) meets an inside neighbour across an edge no supported line holds
        a, b = i + di, j + dj
        if not (0 <= a < nI and 0 <= b < nJ and inside[a, b]):
            return False
        if di:  # across the column edge between i and a
            return not held(True, cols[max(i, a)], rows[j], rows[j + 1])
        return not held(False, rows[max(j, b)], cols[i], cols[i + 1])

    grow = True
    while grow and inside_img is not None:
        grow = False
        for i, j in zip(*np.nonzero(~inside)):
            # a seen cell joins an inside neighbour; an unseen one (a shadow) joins when
            # inside cells on two opposite sides hold it: a slot whose two faces have
            # no wall points is not a slot
            if (seen[i, j] and any(joins(i, j, di, dj) for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)))) or \
                    (joins(i, j, -1, 0) and joins(i, j, 1, 0)) or (joins(i, j, 0, -1) and joins(i, j, 0, 1)):
                inside[i, j] = grow = True
    out = np.zeros_like(img, dtype=bool)
    for i, j in zip(*np.nonzero(inside)):
        out[rows[j]:rows[j + 1], cols[i]:cols[i + 1]] = True
    if not out.any():
        return None
    return out
