"""Projections of the pose-normalised cloud and the robust room extent.

Two jobs (seed 001, sections 2.2.2 and 2.3.1):

* :func:`dominant_planes` / :func:`robust_extent` find the axis-aligned planes
  that carry many points over a large area (walls, floor, ceiling) from density
  histograms of the coordinates.  The room's extent is spanned by the outermost
  of those planes, so that points seen through open doors and windows (metres
  outside the room, sparse and spread over depth) and isolated outliers never
  enlarge it: the paper's plain AABB needed the outdoor points removed by hand.
* :func:`project` bins the points of one coordinate plane into a count image
  and :func:`occupancy` turns it into the binary image whose outer boundary is
  traced (a density threshold relative to the typical pixel count drops faint
  wisps of mixed pixels and exterior points; the largest 8-connected region is
  kept and its holes are filled, because only the outer boundary matters).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError

#: plane name -> (first axis, second axis, missing axis)
PLANES = {"XY": (0, 1, 2), "YZ": (1, 2, 0), "XZ": (0, 2, 1)}


@dataclass(frozen=True)
class Plane:
    """An axis-aligned dominant plane ``coord[axis] = position``.

    Parameters
    ----------
    axis : int (0, 1, 2)
    position : float, metres (pose frame)
    count : int
        Points within the peak (about +-2 noise sigma).
    coverage : float, square metres
        Area of the plane covered by those points (10 cm cells).
    """

    axis: int
    position: float
    count: int
    coverage: float


def _peaks(h: np.ndarray, min_sep: int) -> np.ndarray:
    # Local maxima of a 1-D histogram, at least min_sep bins apart (greedy by height).
    if len(h) < 3:
        return np.zeros(0, dtype=np.int64)
    left = np.r_[-np.inf, h[:-1]]
    right = np.r_[h[1:], -np.inf]
    cand = np.flatnonzero((h >= left) & (h > right) & (h > 0))
    cand = cand[np.argsort(-h[cand], kind="stable")]
    taken = np.zeros(len(h), dtype=bool)
    keep = []
    for c in cand:
        if taken[max(0, c - min_sep): c + min_sep + 1].any():
            continue
        keep.append(c)
        taken[c] = True
    return np.array(sorted(keep), dtype=np.int64)


def patch_area(uv: np.ndarray, cell: float) -> float:
    """Area (m^2) of the 2D patches a point set covers on a plane.

    Only cells with at least 6 of 8 occupied neighbours count: the slab of a
    histogram peak also cuts the floor, the ceiling and every other surface
    crossing it along a *line* of cells, which must not look like a wall.
    Evaluated at ``cell`` and ``3 cell`` (the larger of the two areas): a
    rotating multi-beam scanner samples a wall in rings 10-30 cm apart, which
    leave every other fine cell empty.
    """
    return max(_patch_area(uv, cell), _patch_area(uv, 3 * cell))


def _patch_area(uv: np.ndarray, cell: float) -> float:
    import cv2

    c = np.floor(uv / cell).astype(np.int64)
    c -= c.min(axis=0) - 1
    shape = tuple(int(v) + 2 for v in c.max(axis=0))
    if shape[0] * shape[1] > 50_000_000:
        return 0.0
    img = np.zeros(shape, dtype=np.uint8)
    img[c[:, 0], c[:, 1]] = 1
    # occupied cells with >= 6 of 8 occupied neighbours: the 3 x 3 sum of an
    # occupied cell counts itself too (integer box sums, ~2x faster than a
    # float filter2D of the same image)
    sums = cv2.boxFilter(img, cv2.CV_16U, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    return float(np.count_nonzero((img > 0) & (sums >= 7))) * cell * cell


def dominant_planes(xyz: np.ndarray, axis: int, bin_size: float, *, min_coverage: float = 0.5,
                    contrast: float = 4.0, max_candidates: int = 60,
                    cell: float = 0.1) -> list[Plane]:
    """Axis-aligned planes with many points over a large area.

    A plane perpendicular to ``axis`` puts all its points into one or two bins
    of the coordinate histogram; points spread in depth (clutter, exterior
    scenes, outliers) do not.  A peak counts when its mass exceeds ``contrast``
    times the local background and its points cover at least ``min_coverage``
    square metres of the plane.

    Parameters
    ----------
    xyz : (n, 3) float64, pose frame
    axis : int
    bin_size : float, metres
        Histogram bin (about 2 noise sigma, at least 5 mm).
    min_coverage : float, square metres
    contrast : float
    max_candidates : int
        Strongest peaks examined (coverage is computed for these only).
    cell : float, metres
        Cell size of the coverage grid.

    Returns
    -------
    list of Plane, sorted by position.
    """
    v = xyz[:, axis]
    lo, hi = np.percentile(v, [0.01, 99.99])
    lo -= 5 * bin_size
    hi += 5 * bin_size
    nb = int(np.ceil((hi - lo) / bin_size)) + 1
    if nb > 2_000_000:
        raise ReconstructionError(f"the cloud spans {hi - lo:.0f} m along axis {axis}; "
                                  "is it in metres? (pcrecon expects metres)")
    idx = np.floor((v - lo) / bin_size).astype(np.int64)
    ok = (idx >= 0) & (idx < nb)
    h = np.bincount(idx[ok], minlength=nb).astype(np.float64)
    # Mass within +-1 bin: a plane with noise ~ bin/2 lands in 2-3 bins.
    mass = np.convolve(h, np.ones(3), mode="same")
    sep = max(2, int(round(0.05 / bin_size)))
    peaks = _peaks(mass, sep)
    if len(peaks) == 0:
        return []
    # Local background: median mass in a +-0.5 m window around the peak, off-peak.
    w = max(10, int(round(0.5 / bin_size)))
    order = np.argsort(-mass[peaks], kind="stable")[:max_candidates]
    out = []
    others = [a for a in range(3) if a != axis]
    vi = np.where(ok, idx, -1)
    for p in peaks[order]:
        a, b = max(0, p - w), min(nb, p + w + 1)
        win = np.r_[mass[a:max(a, p - 3)], mass[min(b, p + 4):b]]
        bg = float(np.median(win)) if win.size else 0.0
        if mass[p] < contrast * max(bg, 1.0):
            continue
        # only the few peaks that pass the contrast test need their points
        # (cheaper than sorting all points by bin)
        sel = np.flatnonzero((vi >= p - 1) & (vi < p + 2))
        if len(sel) < 10:
            continue
        cov = patch_area(xyz[sel][:, others], cell)
        if cov < min_coverage:
            continue
        out.append(Plane(axis, float(np.mean(v[sel])), int(len(sel)), cov))
    out.sort(key=lambda pl: pl.position)
    return out


def _footprint(xy: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    # Bounding box of the largest connected region of occupied plan cells.
    import cv2

    o = xy.min(axis=0) - 2 * cell
    c = np.floor((xy - o) / cell).astype(np.int64)
    shape = tuple(int(v) + 3 for v in c.max(axis=0))
    img = np.zeros(shape, dtype=np.uint8)
    img[c[:, 0], c[:, 1]] = 1
    img = cv2.morphologyEx(img, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    n, lab, st, _ = cv2.connectedComponentsWithStats(img, connectivity=8)
    if n <= 1:
        return xy.min(axis=0), xy.max(axis=0)
    big = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    ii, jj = np.nonzero(lab == big)
    lo = o + np.array([ii.min(), jj.min()]) * cell
    hi = o + np.array([ii.max() + 1, jj.max() + 1]) * cell
    return lo, hi


#: a wall plane must pass this far from every station (a scanner head is never
#: closer than this to a wall it bounds: the tripod's legs)
STATION_CLEARANCE = 0.2
#: half-height of the band of ceiling points whose plan footprint is the room: a
#: real scanner is levelled to a fraction of a degree (0.5-1 degree seen on real
#: scans: 5-9 cm over 5 m), a band of the histogram's width would keep only the
#: ceiling around the station
CEILING_FOOTPRINT_BAND = 0.2
#: histogram bin of the second wall search when the first (at the noise's bin)
#: finds fewer than two walls on an axis
WALL_COARSE_BIN = 0.02


def _level_bounds(levels) -> tuple[float | None, float | None]:
    # lowest station floor and highest station ceiling (None where undecided)
    if levels is None:
        return None, None
    floors, ceilings = (np.asarray(a, dtype=np.float64) for a in levels)
    f = floors[np.isfinite(floors)]
    c = ceilings[np.isfinite(ceilings)]
    return (float(f.min()) if f.size else None), (float(c.max()) if c.size else None)


def robust_extent(xyz: np.ndarray, bin_size: float, *, min_coverage: float = 0.5,
                  rel_coverage: float = 0.1, cell: float = 0.1,
                  ceiling_range: float = 1.0,
                  min_floor_area: float = 0.15,
                  horizontal: list | None = None,
                  stations: np.ndarray | None = None,
                  levels: tuple | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Room extent in the pose frame, robust to points seen through openings.

    1. Horizontal dominant planes; the *ceiling planes* are the significant ones
       within ``ceiling_range`` of the highest.  Outdoors there is no ceiling,
       so the largest connected region of the ceiling points' plan footprint
       is the room (the ground and the facades seen through windows, and the
       next room's wedge seen through a door, are not part of it).
    2. Walls: for each side of the footprint, the dominant vertical plane
       nearest to the footprint's edge (the ceiling reaches the walls).  A side
       without one (a sparse far end: its ceiling rings too far apart for the
       footprint, its wall too sparse for a dominant plane) takes the plane
       where the stations' rays end, under a ceiling that continues up to it
       (:func:`pcrecon.manhattan.farwall.wall_beyond`); else it is open, bounded
       by the footprint (``planes["open_sides"]``; ``planes["far_walls"]`` lists
       the sides found from the rays).
    3. Floor: the lowest significant horizontal plane among the points inside
       the walls (the ground outside, below the floor, is excluded by then).

    Parameters
    ----------
    xyz : (n, 3) float64, pose frame
    bin_size : float, metres
    min_coverage : float, square metres
        Smallest 2D-patch area of a plane that can bound the room.
    rel_coverage : float
        A bounding plane must also cover this fraction of the largest plane of
        its kind (walls for x/y, floor/ceiling for z).
    cell : float, metres
        Cell of the coverage and footprint grids.
    min_floor_area : float, square metres
        Smallest 2D-patch area of the lowest floor / highest ceiling plane.
    ceiling_range : float, metres
        Ceilings lower than the highest one by more than this are not used for
        the footprint (they still bound cuboids later).
    horizontal : list of Plane, optional
        The horizontal dominant planes of the same points (``planes["horizontal"]``
        of an earlier call): a rotation about Z leaves their heights unchanged,
        so the pose search computes them once.
    stations : (k, 3) float64, optional, pose frame
        Scanner positions: a wall must have every station on its inner side.
    levels : (floors, ceilings), optional
        Elevations of the planes the stations stand on and under
        (:func:`pcrecon.manhattan.stations.station_levels`): the ceilings are then
        the planes within ``ceiling_range`` below the highest station ceiling (not
        the highest plane of the scan, which may be an outside world's), and the
        floor the lowest station floor (not the ground seen through a door).

    Returns
    -------
    lo, hi : (3,) float64
    planes : dict axis -> list of Plane (dominant planes of the final pass),
        and "ceilings" -> list of float (elevations of the ceiling planes)

    Raises
    ------
    ReconstructionError
        If no closed room is found (fewer than two walls per axis, no floor
        and ceiling).
    """
    # Only the ceiling(s) are needed from this pass; floors are decided below.
    # No test relative to the largest plane here: the ground outside, seen
    # through windows, can be far larger than the room's ceiling.  Exterior
    # horizontal planes lie below the room (ground) and rarely above it.
    zpl = (dominant_planes(xyz, 2, bin_size, min_coverage=min_coverage, cell=cell)
           if horizontal is None else list(horizontal))
    if len(zpl) < 1:
        _fail(2, len(zpl))
    band = max(2 * bin_size, 0.01)
    st_floor, st_ceiling = _level_bounds(levels)
    top = zpl[-1].position if st_ceiling is None else st_ceiling
    ceilings, flo, fhi = _ceiling_footprint(xyz, zpl, top, band, st_ceiling is not None, ceiling_range, cell)

    lo = np.zeros(3)
    hi = np.zeros(3)
    planes: dict = {}
    # Walls: points below the ceiling, within the footprint (+ a margin that
    # keeps the walls themselves).
    reach = 0.5
    walls, zband = _wall_planes(xyz, zpl, top, st_floor, flo, fhi, reach, bin_size, min_coverage, cell)
    ref = max([p.coverage for a in (0, 1) for p in walls[a]], default=0.0)
    good = {axis: [p for p in walls[axis] if p.coverage >= rel_coverage * ref] for axis in (0, 1)}
    n_walls = len(good[0]) + len(good[1])
    if n_walls < 2 or max(len(good[0]), len(good[1])) < 2:
        # A corridor whose ends were not scanned still has two parallel walls.
        _fail(0 if len(good[0]) < len(good[1]) else 1, max(len(good[0]), len(good[1])))
    st = None if stations is None or not len(stations) else np.asarray(stations, dtype=np.float64)
    for axis in (0, 1):
        planes[axis] = walls[axis]
    open_sides = _bounding_walls(good, flo, fhi, st, reach, lo, hi)
    # a side with no dense wall at its edge: the wall where the stations' rays end (a sparse far end)
    from pcrecon.manhattan.farwall import close_far_sides

    planes["far_walls"] = close_far_sides(xyz, st, open_sides, lo, hi, zband, reach, walls)
    planes["open_sides"] = open_sides
    inside = np.compress(np.all(xyz[:, :2] > lo[:2] - band, axis=1) & np.all(xyz[:, :2] < hi[:2] + band, axis=1),
                         xyz, axis=0)
    # Floors of a stairway are narrow treads and landings: no relative test
    # against the ceiling here, an absolute area only (the ground outside is
    # already excluded by the walls).
    zin = dominant_planes(inside, 2, bin_size, min_coverage=min_floor_area, cell=cell)
    if st_floor is not None:
        # below the lowest station floor / above the highest station ceiling
        # is what the scanner saw outside (the ground through a door)
        zin = [pl for pl in zin if st_floor - band <= pl.position <= top + band]
    if len(zin) < 2:
        _fail(2, len(zin))
    planes[2] = zin
    planes["ceilings"] = ceilings
    planes["horizontal"] = zpl
    lo[2] = zin[0].position
    hi[2] = zin[-1].position
    return lo, hi, planes


def _fail(axis: int, k: int):
    what = "walls" if axis < 2 else "a floor and a ceiling"
    raise ReconstructionError(
        f"found {k} dominant plane(s) perpendicular to {'xyz'[axis]} in the "
        f"pose-normalised scan, but a Manhattan room needs at least two ({what}); "
        "the input does not look like a closed Manhattan interior (single wall, "
        "too few points, or surfaces that are not axis-parallel)")


def _ceiling_footprint(xyz, zpl, top, band, station_ceiling: bool, ceiling_range, cell):
    # the ceiling planes and the plan box of their points' largest connected footprint
    on = np.zeros(len(xyz), dtype=bool)
    # (the wide band only where the stations decided the ceiling: without them
    # the highest plane may be anything, and a band of 20 cm under it anything too)
    fp_band = max(band, CEILING_FOOTPRINT_BAND) if station_ceiling else band
    ceilings = [pl.position for pl in zpl if top - ceiling_range <= pl.position <= top + band]
    for c in ceilings:
        on |= np.abs(xyz[:, 2] - c) < fp_band
    # (np.compress: row selections ~2x faster than boolean indexing of (n, 3) rows)
    flo, fhi = _footprint(np.compress(on, xyz[:, :2], axis=0), cell)
    return ceilings, flo, fhi


def _wall_planes(xyz, zpl, top, st_floor, flo, fhi, reach, bin_size, min_coverage, cell) -> tuple[dict, tuple]:
    # axis (0, 1) -> dominant vertical planes of the points below the ceiling, within the footprint,
    # and the height band (zl, zt) they were taken from
    # Below the ceiling: down to the lowest plane, or to the bottom of the
    # data when only the ceiling was found at this stage.
    zl = zpl[0].position if len(zpl) > 1 else float(np.percentile(xyz[:, 2], 0.5))
    if st_floor is not None:
        zl = st_floor
    # (If the highest plane is the floor, i.e. no ceiling was scanned, the
    # walls rise above it: keep their points so the error names the ceiling.)
    zt = top if top > zl + 0.5 else float(np.percentile(xyz[:, 2], 99.5))
    sub = np.compress((xyz[:, 2] > zl - 0.05) & (xyz[:, 2] < zt + 0.05)
                      & np.all(xyz[:, :2] > flo - reach, axis=1) & np.all(xyz[:, :2] < fhi + reach, axis=1),
                      xyz, axis=0)
    walls = {}
    for axis in (0, 1):
        walls[axis] = dominant_planes(sub, axis, bin_size, min_coverage=min_coverage, cell=cell)
        if len(walls[axis]) < 2 and bin_size < WALL_COARSE_BIN:
            # a real wall is flat to the scanner's calibration, not to its range
            # noise (a few centimetres over a 5 m wall): at the noise's bin its
            # points spread over several bins and fail the contrast test
            coarse = dominant_planes(sub, axis, WALL_COARSE_BIN, min_coverage=min_coverage, cell=cell)
            known = [pl.position for pl in walls[axis]]
            walls[axis] = sorted(walls[axis] + [pl for pl in coarse
                                                if all(abs(pl.position - k) > 2 * WALL_COARSE_BIN for k in known)],
                                 key=lambda pl: pl.position)
    return walls, (zl, zt)


def _bounding_walls(good: dict, flo, fhi, st, reach, lo: np.ndarray, hi: np.ndarray) -> list:
    # lo[:2], hi[:2] set to the walls that bound the footprint; returns the open sides
    open_sides = []
    for axis in (0, 1):
        pos = np.array([p.position for p in good[axis]])
        # The ceiling footprint ends at the wall surface (+- a cell); take the
        # plane nearest to each edge, else the edge itself (an open end).  A
        # plane bounds the room only with every station on its inner side.
        for target, out, side in ((flo[axis], lo, "min"), (fhi[axis], hi, "max")):
            d = np.abs(pos - target) if pos.size else np.zeros(0)
            near = d <= reach
            if st is not None and pos.size:
                near &= (pos < st[:, axis].min() - STATION_CLEARANCE) if side == "min" else \
                    (pos > st[:, axis].max() + STATION_CLEARANCE)
            if near.any():
                out[axis] = float(pos[near][np.argmin(d[near])])
            else:
                out[axis] = float(target)
                open_sides.append(f"{'xyz'[axis]}{side}")
        if hi[axis] - lo[axis] < 0.5:
            _fail(axis, 1)
    return open_sides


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
