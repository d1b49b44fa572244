"""Projections of the pose-normalised cloud (seed 001, section 2.3.1).

:func:`project` bins the points of one coordinate plane into a count image
and :func:`occupancy` turns it into the binary image whose outer boundary is
traced (a density threshold relative to the typical pixel count drops faint
wisps of mixed pixels and exterior points; the largest 8-connected region is
kept and its holes are filled, because only the outer boundary matters).
The extent the images span is :func:`pcrecon.manhattan.extent.robust_extent`'s.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import ReconstructionError

#: plane name -> (first axis, second axis, missing axis)
PLANES = {"XY": (0, 1, 2), "YZ": (1, 2, 0), "XZ": (0, 2, 1)}


def project(xyz: np.ndarray, plane: str, grid: float, lo: np.ndarray, hi: np.ndarray,
            pad: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Count image of the points projected onto a coordinate plane.

    Parameters
    ----------
    xyz : (n, 3) float64, pose frame
    plane : {"XY", "YZ", "XZ"}
    grid : float, metres (pixel size)
    lo, hi : (3,) float64
        Region to image (points outside are ignored).
    pad : int
        Empty pixels around the region, so the boundary never touches the edge.

    Returns
    -------
    counts : (h, w) int32
        Row ``r`` covers second coordinate ``origin[1] + r * grid`` (row 0 lowest).
    origin : (2,) float64
        Plane coordinates of the lower-left corner of pixel (0, 0).
    """
    a, b, _ = PLANES[plane]
    origin = np.array([lo[a], lo[b]]) - pad * grid
    w = int(np.ceil((hi[a] - lo[a]) / grid)) + 2 * pad + 1
    h = int(np.ceil((hi[b] - lo[b]) / grid)) + 2 * pad + 1
    if w * h > 60_000_000:
        raise ReconstructionError(f"the {plane} image would have {w}x{h} pixels at grid {grid} m; "
                                  "use a larger grid (e.g. --grid-{plane.lower()} 0.05)")
    i = np.floor((xyz[:, a] - origin[0]) / grid).astype(np.int64)
    j = np.floor((xyz[:, b] - origin[1]) / grid).astype(np.int64)
    ok = (i >= 0) & (i < w) & (j >= 0) & (j < h)
    counts = np.bincount(j[ok] * w + i[ok], minlength=w * h).reshape(h, w).astype(np.int32)
    return counts, origin


def project_many(P: np.ndarray, requests: list[dict]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Several :func:`project` count images in one chunked, threaded pass over ``P``.

    Parameters
    ----------
    P : (n, 3) float64, pose frame, or a tuple of three (n,) columns x, y, z
    requests : list of dict
        Each with ``plane``, ``grid``, ``lo``, ``hi`` (the imaged region, as for
        :func:`project`), optional ``pad`` (3), ``box_lo`` / ``box_hi`` (points
        outside this 3D box are ignored; default ``lo`` / ``hi``) and ``zmin``
        (only points with z > zmin).

    Returns
    -------
    list of (counts, origin)
        Exactly what :func:`project` returns for ``P`` filtered by each box, but
        without the (n, 3) copies of the filtered points: on a 10 M point scan
        the copies and masks of separate calls cost more than the counting.
    """
    specs = []
    for rq in requests:
        a, b, _ = PLANES[rq["plane"]]
        g = float(rq["grid"])
        lo, hi = np.asarray(rq["lo"], dtype=np.float64), np.asarray(rq["hi"], dtype=np.float64)
        pad = int(rq.get("pad", 3))
        origin = np.array([lo[a], lo[b]]) - pad * g
        w = int(np.ceil((hi[a] - lo[a]) / g)) + 2 * pad + 1
        h = int(np.ceil((hi[b] - lo[b]) / g)) + 2 * pad + 1
        if w * h > 60_000_000:
            raise ReconstructionError(f"the {rq['plane']} image would have {w}x{h} pixels at grid {g} m; "
                                      f"use a larger grid (e.g. --grid-{rq['plane'].lower()} 0.05)")
        blo = np.asarray(rq.get("box_lo", lo), dtype=np.float64)
        bhi = np.asarray(rq.get("box_hi", hi), dtype=np.float64)
        # the image keeps what lies in both the box and the imaged region
        blo = blo.copy()
        bhi = bhi.copy()
        for ax, o, m in ((a, origin[0], w), (b, origin[1], h)):
            blo[ax] = max(blo[ax], o)
            bhi[ax] = min(bhi[ax], o + m * g)
        specs.append((a, b, g, origin, w, h, blo, bhi, rq.get("zmin")))

    columns = tuple(P) if isinstance(P, (tuple, list)) else None
    n = len(columns[0]) if columns is not None else len(P)
    # Ranges of ~1 M points on all threads; within a range, cache-sized
    # chunks write the pixel index of every point (or the overflow bin w*h)
    # into a per-thread buffer, then one bincount per image and range.  The
    # buffers are reused, so a 10 M point scan costs no 100 MB temporaries
    # (fresh memory is page-faulted in, which is slow on some kernels), and a
    # range is long enough that adding its counts to the image is cheap.
    import threading

    from pcrecon.parallel import CHUNK, chunks, map_chunks

    local = threading.local()
    span = 16 * CHUNK

    def chunk_index(i: int, j: int, lins: list) -> None:
        if columns is not None:
            cols = [c[i:j] for c in columns]
        else:
            C = P[i:j]
            cols = [np.ascontiguousarray(C[:, k]) for k in range(3)]
        # requests of one pass share boxes and pixel axes (XY and its ceiling
        # band; YZ and XZ share z): each mask and index is computed once
        boxes: dict = {}
        axes: dict = {}
        for (a, b, g, origin, w, h, blo, bhi, zmin), lin in zip(specs, lins):
            key = (tuple(blo), tuple(bhi))
            if key not in boxes:
                ok = np.ones(j - i, dtype=bool)
                for ax in range(3):
                    ok &= cols[ax] >= blo[ax]
                    ok &= cols[ax] <= bhi[ax]
                boxes[key] = ok
            ok = boxes[key]
            if zmin is not None:
                ok = ok & (cols[2] > zmin)
            idx = []
            for ax, o, m in ((a, origin[0], w), (b, origin[1], h)):
                if (ax, o, g, m) not in axes:
                    # floor((v - o) / g) of the kept points, as project() computes
                    # it; the box keeps v >= o, where truncation is the floor
                    v = ((cols[ax] - o) / g).astype(np.intp)
                    axes[(ax, o, g, m)] = (v, v < m)
                idx.append(axes[(ax, o, g, m)])
            (ia, oka), (ib, okb) = idx
            np.multiply(ib, w, out=lin)
            lin += ia
            lin[~(ok & oka & okb)] = w * h  # one overflow bin instead of a masked copy

    def part(i: int, j: int) -> list:
        bufs = getattr(local, "bufs", None)
        if bufs is None or len(bufs) != len(specs):
            bufs = local.bufs = [np.empty(span, dtype=np.intp) for _ in specs]
        for s0, s1 in chunks(j - i):
            chunk_index(i + s0, i + s1, [b[s0:s1] for b in bufs])
        return [np.bincount(b[:j - i], minlength=sp[4] * sp[5] + 1) for b, sp in zip(bufs, specs)]

    parts = map_chunks(part, n, chunk=span)
    counts = []
    for k, sp in enumerate(specs):
        tot = parts[0][k]
        for pr in parts[1:]:
            tot += pr[k]
        counts.append(tot[:-1].reshape(sp[5], sp[4]).astype(np.int32))
    return [(c, sp[3]) for c, sp in zip(counts, specs)]


def column_fill(img: np.ndarray) -> np.ndarray:
    """Fill every column between its lowest and highest occupied pixel.

    In a side projection (YZ, XZ) of a room without overhangs, the interior of
    each column is one interval, floor to ceiling: what is empty inside it is
    missing data (a far wall sampled sparsely, the side wall in front of an
    occluded stair riser), not space outside the room.
    """
    occ = img.astype(bool)
    has = occ.any(axis=0)
    rows = np.arange(occ.shape[0])[:, None]
    first = np.where(has, occ.argmax(axis=0), occ.shape[0])
    last = np.where(has, occ.shape[0] - 1 - occ[::-1].argmax(axis=0), -1)
    return (rows >= first[None, :]) & (rows <= last[None, :])


def occupancy(counts: np.ndarray, density_frac: float = 0.05, min_count: int = 1,
              close_max: int = 1, min_fill: float = 0.75, close: bool = True,
              fill_columns: bool = False) -> np.ndarray:
    """Binary image of the room's silhouette from a count image.

    Pixels with at least ``max(min_count, density_frac * median occupied count)``
    points are occupied; a 3x3 closing bridges single-pixel gaps, then isolated
    pixels and spurs are removed (``fill_columns``: then each column is filled
    between its lowest and highest pixel, see :func:`column_fill`); the largest
    8-connected region is kept and its holes are filled.

    Sparse projections (a rotating multi-beam scanner leaves rings 10-30 cm
    apart) are closed with growing square kernels, up to ``close_max`` pixels,
    until at least ``min_fill`` of the silhouette is occupied.  A square
    closing keeps axis-parallel outlines exact; it only fills notches narrower
    than the kernel (pass about the smallest structural element).

    Returns
    -------
    (h, w) bool
    """
    import cv2

    occ = counts[counts > 0]
    if occ.size == 0:
        raise ReconstructionError("no points fall into the room's extent")
    t = max(int(min_count), int(np.floor(density_frac * np.median(occ))))
    img = (counts >= max(t, 1)).astype(np.uint8)
    k3 = np.ones((3, 3), np.uint8)
    # The closing bridges single-pixel gaps (scan lines of a far surface seen
    # edge-on land in every other pixel row); then isolated pixels and spurs
    # (at most one occupied neighbour: mixed pixels, stray outliers) are
    # removed.  A morphological opening would instead cut the one-pixel-thin
    # ceiling line of a sparse projection.
    if close:
        img = cv2.morphologyEx(img, cv2.MORPH_CLOSE, k3)
    for _ in range(2):
        nb = cv2.filter2D(img, -1, k3, borderType=cv2.BORDER_CONSTANT) - img
        img = (img.astype(bool) & (nb >= 2)).astype(np.uint8)
    if fill_columns:
        img = column_fill(img).astype(np.uint8)
    base = img
    k = 1
    while True:
        cur = base if k == 1 else cv2.morphologyEx(base, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
        n, lab, stats, _ = cv2.connectedComponentsWithStats(cur, connectivity=8)
        if n <= 1:
            raise ReconstructionError("the projected image is empty after the density threshold")
        big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        part = (lab == big).astype(np.uint8)
        contours, _ = cv2.findContours(part, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        filled = np.zeros_like(part)
        cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
        fill = part.sum() / max(filled.sum(), 1)
        if fill >= min_fill or k >= close_max:
            return filled.astype(bool)
        k = min(close_max, 2 * k + 1)


def plan_occupancy(counts: np.ndarray, counts_high: np.ndarray, density_frac: float = 0.05,
                   coarse: int = 2, close_max: int = 1) -> tuple[np.ndarray, bool]:
    """XY silhouette without the notches of open doors.

    Below the door tops the reveals of open doors (and what is seen through
    them) stick out of the room's outline; near the ceiling the walls are
    continuous (door headers).  The ceiling-level image ``counts_high`` is
    binned ``coarse`` x ``coarse`` (so the sparse wall tops of far walls seen
    at grazing incidence still close the outline), thresholded without any
    closing (it would bridge the wall thickness to the next room's ceiling
    seen through a door), reduced to its largest region,
    hole-filled, and then used to mask the all-points silhouette.  What is
    left of a reveal (less than one coarse pixel) is shallower than the
    smallest element and is removed with the other small excursions.

    Returns
    -------
    image : (h, w) bool
    used_high : bool
        False if the ceiling-level image was too sparse to use (plain silhouette).
    """
    full = occupancy(counts, density_frac, close_max=close_max)
    if counts_high.sum() == 0:
        return full, False
    h, w = counts_high.shape
    k = max(1, int(coarse))
    H, W = -(-h // k), -(-w // k)
    padded = np.zeros((H * k, W * k), dtype=np.int64)
    padded[:h, :w] = counts_high
    binned = padded.reshape(H, k, W, k).sum(axis=(1, 3))
    try:
        high = occupancy(binned, density_frac, close=False)
    except ReconstructionError:
        return full, False
    mask = np.repeat(np.repeat(high, k, axis=0), k, axis=1)[:h, :w]
    if mask.sum() < 0.5 * full.sum():
        return full, False
    both = (full & mask).astype(np.int32)
    if not both.any():
        # the ceiling-level image's largest piece lies beside the silhouette's (a 60 m corridor whose far
        # ceiling is rings apart): no mask to use, the plain silhouette (was: "no points fall into ...")
        return full, False
    return occupancy(both, 0.0), True
