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
``CELL_INSIDE`` 0.5
    an arrangement cell is inside when the silhouette fills this share of it.
"""

from __future__ import annotations

import numpy as np

SUPPORT_CELL = 0.10
SUPPORT_MIN_COVER = 0.15
CELL_INSIDE = 0.5


def face_cover(P: np.ndarray, axis: int, rho: float, span: tuple, other: tuple, band: float,
               other_axis: int, span_axis: int) -> float:
    """Share of the face ``coord[axis] = rho`` (``span`` along ``span_axis``, ``other`` along
    ``other_axis``) whose 10 cm cells hold a point within ``band`` of the plane.

    Parameters
    ----------
    P : (n, 3) float64, pose frame
    """
    s0, s1 = sorted(span)
    o0, o1 = sorted(other)
    if s1 - s0 < SUPPORT_CELL or o1 - o0 < SUPPORT_CELL:
        return float("nan")  # a sliver: too small to decide on
    m = np.abs(P[:, axis] - rho) < band
    m &= (P[:, span_axis] > s0) & (P[:, span_axis] < s1) & (P[:, other_axis] > o0) & (P[:, other_axis] < o1)
    n_s = max(1, int((s1 - s0) / SUPPORT_CELL))
    n_o = max(1, int((o1 - o0) / SUPPORT_CELL))
    if not m.any():
        return 0.0
    i = np.minimum(((P[m, span_axis] - s0) / (s1 - s0) * n_s).astype(np.int64), n_s - 1)
    j = np.minimum(((P[m, other_axis] - o0) / (o1 - o0) * n_o).astype(np.int64), n_o - 1)
    return float(len(np.unique(i * n_o + j))) / (n_s * n_o)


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
    # stay a band off the ends: the perpendicular faces' points lie there
    for k, ln in enumerate(lines):
        ax, sax = (a, b) if ln.vertical else (b, a)
        s0, s1 = sorted((ln.start, ln.end))
        out[k] = face_cover(P, ax, ln.rho, (s0 + 2 * band, s1 - 2 * band),
                            (lo[c] + 2 * band, hi[c] - 2 * band), band, c, sax)
    return out


def regularised_image(img: np.ndarray, origin: np.ndarray, grid: float, lines: list,
                      keep: np.ndarray, walls: tuple = ((), ()), inside_img: np.ndarray | None = None
                      ) -> np.ndarray | None:
    """Silhouette rebuilt on the arrangement of the kept lines, or None if nothing changes.

    The outermost line of each orientation is always kept (it bounds the extent
    even where a side is open).  ``walls`` adds positions (first-axis values,
    second-axis values) of planes known to bound the room (the extent's walls,
    floor and ceiling).  Each cell of the grid of kept positions is inside when
    ``inside_img`` (default the silhouette ``img``) fills at least
    ``CELL_INSIDE`` of it.
    """
    keep = np.asarray(keep, dtype=bool).copy()
    if keep.all():
        return None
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
    # pixel edges of the kept positions (columns for vertical lines, rows for horizontal)
    cols = {int(round((ln.rho - origin[0]) / grid)) for ln, k in zip(lines, keep) if k and ln.vertical}
    rows = {int(round((ln.rho - origin[1]) / grid)) for ln, k in zip(lines, keep) if k and not ln.vertical}
    cols = sorted(cols | {int(round((v - origin[0]) / grid)) for v in walls[0]})
    rows = sorted(rows | {int(round((v - origin[1]) / grid)) for v in walls[1]})
    if len(cols) < 2 or len(rows) < 2:
        return None
    cols = [min(max(c, 0), w) for c in cols]
    rows = [min(max(r, 0), h) for r in rows]
    out = np.zeros_like(img, dtype=bool)
    occ = (img if inside_img is None else inside_img).astype(bool)
    for i0, i1 in zip(cols[:-1], cols[1:]):
        for j0, j1 in zip(rows[:-1], rows[1:]):
            if i1 <= i0 or j1 <= j0:
                continue
            if occ[j0:j1, i0:i1].mean() >= CELL_INSIDE:
                out[j0:j1, i0:i1] = True
    if not out.any():
        return None
    return out
