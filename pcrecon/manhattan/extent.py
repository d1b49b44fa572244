"""Dominant planes and the robust room extent (seed 001, section 2.2.2).

:func:`dominant_planes` / :func:`robust_extent` find the axis-aligned planes
that carry many points over a large area (walls, floor, ceiling) from density
histograms of the coordinates.  The room's extent is spanned by the outermost
of those planes, so that points seen through open doors and windows (metres
outside the room, sparse and spread over depth) and isolated outliers never
enlarge it: the paper's plain AABB needed the outdoor points removed by hand.
The count images of the extent are :mod:`pcrecon.manhattan.projection`'s.

From the stations (issue 17): the room's ceiling footprint is the connected region the
stations stand under, not the largest one (a hallway or a utility room sees a larger room's
ceiling through its door); a plane below the stations' floor
that covers more of the room is the floor (counter tops around an estimated station); points
seen below the floor inside the walls are a void in it (a stairwell: refused by name, as a
room with no floor inside its walls).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError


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


def _footprint(xy: np.ndarray, cell: float, stations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    # Bounding box of the connected region of occupied plan cells the stations stand under (the
    # most of them; on a tie the first station's, the densest of estimated ones; the largest
    # region with no station under any): the next room's ceiling seen through a door can be
    # larger than the room's own (a hallway, a utility room).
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
    if stations is not None and len(stations):
        under, first = _regions_under(lab, np.floor((stations[:, :2] - o) / cell).astype(np.int64), n, cell)
        if under.max() > 0:
            big = int(np.lexsort((-st[:, cv2.CC_STAT_AREA], first, -under))[0])
    ii, jj = np.nonzero(lab == big)
    lo = o + np.array([ii.min(), jj.min()]) * cell
    hi = o + np.array([ii.max() + 1, jj.max() + 1]) * cell
    return lo, hi


def _stations_under(st: np.ndarray | None, flo: np.ndarray, fhi: np.ndarray) -> np.ndarray | None:
    # A station outside the box of the ceiling the room's stations stand under is not the room's
    # (an estimated one where the next room's floor and ceiling are seen through a door): it does
    # not decide which side of a wall is inside.  (None, or all of them when none is under it.)
    if st is None:
        return None
    under = np.all((st[:, :2] >= flo) & (st[:, :2] <= fhi), axis=1)
    return st[under] if under.any() else st


def _regions_under(lab: np.ndarray, cells: np.ndarray, n: int, cell: float) -> tuple:
    # ((n,) stations per labelled region (0 = background) of the plan image ``lab``, (n,) the
    # index of its first station or len(cells)): a station's region is its cell's, or that of
    # the occupied cell nearest to it within STATION_REGION_REACH (a station under a skylight
    # or a ceiling light has no ceiling point straight above it)
    out = np.zeros(n, dtype=np.int64)
    first = np.full(n, len(cells), dtype=np.int64)
    r = int(np.ceil(STATION_REGION_REACH / cell))
    for s, (i, j) in enumerate(cells):
        a, b = max(0, i - r), max(0, j - r)
        win = lab[a: i + r + 1, b: j + r + 1]
        ii, jj = np.nonzero(win)
        if not len(ii):
            continue
        k = int(np.argmin((ii + a - i) ** 2 + (jj + b - j) ** 2))
        g = win[ii[k], jj[k]]
        out[g] += 1
        first[g] = min(first[g], s)
    return out, first


#: a wall plane must pass this far from every station (a scanner head is never
#: closer than this to a wall it bounds: the tripod's legs)
STATION_CLEARANCE = 0.2
#: half-height of the band of ceiling points whose plan footprint is the room: a
#: real scanner is levelled to a fraction of a degree (0.5-1 degree seen on real
#: scans: 5-9 cm over 5 m), a band of the histogram's width would keep only the
#: ceiling around the station
CEILING_FOOTPRINT_BAND = 0.2
#: how far from a station the ceiling region it stands under may begin (m): a skylight or a
#: light fitting above the head leaves a hole in the ceiling's plan image, never a metre
STATION_REGION_REACH = 1.0
#: a floor void (stairwell): points this far below the floor (m) inside the walls; a threshold
#: or a door's sill is a few cm, the storey below or a stair flight a metre or more
FLOOR_VOID_DEPTH = 0.3
#: ... farther than this inside the walls' planes (m): points just beyond a wall seen through
#: a door's foot, and the wall's own noise, are not inside
FLOOR_VOID_MARGIN = 0.15
#: ... in plan cells holding at least this many of the (sampled) points: a stray mixed pixel or
#: an outlier is one point
FLOOR_VOID_CELL_POINTS = 2
#: ... over at least this area (m^2) of one connected region: a stair opening is 0.8 x 2 m or
#: more (a station sees part of it), a floor drain or a duct's grille under 0.1 m^2
FLOOR_VOID_AREA = 0.5
#: ... and making at least this share of the walkable floor (the floor plane's cells plus the
#: void's): a hallway over a stairwell is a large share open (Duplex A201 / B201 from their
#: stations: 2.0 of 5.3 m^2 seen, 38 %; the 2.4 x 5 m test hallway 1.1 of 7.9 m^2, 14 %), a
#: stair opening in a room's floor a small one (FZK-Haus Galerie: 0.9 of 84 m^2, 1.1 %).
#: Under it the box's floor misses a small share and the model carries a note; over it a box
#: would take a large part of the room's floor from the void
FLOOR_VOID_SHARE = 0.05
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
    st = None if stations is None or not len(stations) else np.asarray(stations, dtype=np.float64)
    ceilings, flo, fhi = _ceiling_footprint(xyz, zpl, top, band, st_ceiling is not None, ceiling_range, cell, st)
    st = _stations_under(st, flo, fhi)

    lo = np.zeros(3)
    hi = np.zeros(3)
    planes: dict = {}
    # Walls: points below the ceiling, within the footprint (+ a margin that
    # keeps the walls themselves).
    reach = 0.5
    walls, zband = _wall_planes(xyz, zpl, top, st_floor, flo, fhi, reach, bin_size, min_coverage, cell)
    good = _good_walls(walls, rel_coverage)
    for axis in (0, 1):
        planes[axis] = walls[axis]
    open_sides = _bounding_walls(good, flo, fhi, st, reach, lo, hi)
    # a side with no dense wall at its edge: the wall where the stations' rays end (a sparse far end)
    from pcrecon.manhattan.farwall import close_far_sides

    planes["far_walls"] = close_far_sides(xyz, st, open_sides, lo, hi, zband, reach, walls)
    planes["open_sides"] = open_sides
    zin = _floor_planes(xyz, lo, hi, band, bin_size, min_floor_area, cell, st_floor, top)
    planes["floor_void"] = _refuse_floor_void(xyz, lo, hi, zin[0], cell)
    # (a floor seen only through a door, beyond a partition: the stations' room has none)
    from pcrecon.manhattan.station_floor import refuse_floor_beyond_partition

    refuse_floor_beyond_partition(xyz, lo, hi, zin, st, good)
    planes[2] = zin
    planes["ceilings"] = ceilings
    planes["horizontal"] = zpl
    lo[2] = zin[0].position
    hi[2] = zin[-1].position
    return lo, hi, planes


def _good_walls(walls: dict, rel_coverage: float) -> dict:
    """Axis -> the wall planes covering ``rel_coverage`` of the largest wall; fails with fewer than two walls."""
    ref = max([p.coverage for a in (0, 1) for p in walls[a]], default=0.0)
    good = {axis: [p for p in walls[axis] if p.coverage >= rel_coverage * ref] for axis in (0, 1)}
    n_walls = len(good[0]) + len(good[1])
    if n_walls < 2 or max(len(good[0]), len(good[1])) < 2:
        # A corridor whose ends were not scanned still has two parallel walls.
        _fail(0 if len(good[0]) < len(good[1]) else 1, max(len(good[0]), len(good[1])))
    return good


def _floor_planes(xyz, lo, hi, band, bin_size, min_floor_area, cell, st_floor, top) -> list:
    """Horizontal dominant planes of the points inside the walls ``lo``..``hi`` (step 3), lowest first.

    Fails with fewer than two (a floor and a ceiling).
    """
    inside = np.compress(np.all(xyz[:, :2] > lo[:2] - band, axis=1) & np.all(xyz[:, :2] < hi[:2] + band, axis=1),
                         xyz, axis=0)
    # Floors of a stairway are narrow treads and landings: no relative test
    # against the ceiling here, an absolute area only (the ground outside is
    # already excluded by the walls).
    zin = dominant_planes(inside, 2, bin_size, min_coverage=min_floor_area, cell=cell)
    if st_floor is not None:
        # a plane below the stations' floor covering more of the room than it is the floor: the
        # stations' "floor" was the tops of counters and tables around an estimated station (the
        # storey below seen down a stairwell covers less than the floor around it)
        at = max([pl.coverage for pl in zin if abs(pl.position - st_floor) <= band], default=0.0)
        lower = [pl for pl in zin if pl.position < st_floor - band and pl.coverage > at]
        if lower:
            st_floor = max(lower, key=lambda pl: pl.coverage).position
        # below the lowest station floor / above the highest station ceiling
        # is what the scanner saw outside (the ground through a door)
        zin = [pl for pl in zin if st_floor - band <= pl.position <= top + band]
    if len(zin) == 1 and st_floor is not None and zin[0].position > st_floor + 0.5:
        # (the stations' floor was that of the room next door, seen through a door under a shared ceiling)
        raise ReconstructionError(
            f"no floor inside the walls: the only horizontal plane there is the ceiling at {zin[0].position:.2f} m "
            "(pose frame); the scanner saw no floor under it (not scanned, or missing from the scene), so the room "
            "cannot be closed")
    if len(zin) < 2:
        _fail(2, len(zin))
    return zin


def _refuse_floor_void(xyz, lo, hi, floor_plane, cell: float):
    """Refuse a room whose floor has a hole the scanner saw down through (a stairwell).

    Inside the walls, points lie below the floor only where the floor is open: nothing seen
    through a door or a window lies inside the walls.  A box would take the void for floor.
    A void under ``FLOOR_VOID_SHARE`` of the walkable floor (a stair opening in a room's floor)
    is kept: returns ``(area m^2, (size x, size y) m)`` for a note, else None.
    """
    import cv2

    floor = floor_plane.position

    inside = np.all((xyz[:, :2] > lo[:2] + FLOOR_VOID_MARGIN) & (xyz[:, :2] < hi[:2] - FLOOR_VOID_MARGIN), axis=1)
    below = np.compress(inside & (xyz[:, 2] < floor - FLOOR_VOID_DEPTH), xyz, axis=0)
    if len(below) < FLOOR_VOID_CELL_POINTS * FLOOR_VOID_AREA / cell ** 2:
        return None
    c = np.floor((below[:, :2] - lo[:2]) / cell).astype(np.int64)
    shape = tuple(int(v) + 1 for v in c.max(axis=0))
    img = np.zeros(shape, dtype=np.int32)
    np.add.at(img, (c[:, 0], c[:, 1]), 1)
    occ = cv2.morphologyEx((img >= FLOOR_VOID_CELL_POINTS).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, lab, st, _ = cv2.connectedComponentsWithStats(occ, connectivity=8)
    if n <= 1:
        return None
    k = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    area = float(st[k, cv2.CC_STAT_AREA]) * cell ** 2
    if area < FLOOR_VOID_AREA:
        return None
    ii, jj = np.nonzero(lab == k)
    size = float((np.ptp(ii) + 1) * cell), float((np.ptp(jj) + 1) * cell)
    if area < FLOOR_VOID_SHARE * (floor_plane.coverage + area):
        return area, size
    depth = floor - float(np.percentile(below[:, 2], 5))
    raise ReconstructionError(
        f"the floor inside the walls is open: over about {area:.1f} m^2 ({size[0]:.1f} x {size[1]:.1f} m in the "
        f"pose frame) the scanner saw down through it, up to {depth:.1f} m below the floor (a stairwell or an "
        "opening in the floor): the room is open to the storey below, not a closed interior, and a box model "
        "would take the void for floor")


class TooFewPlanes(ReconstructionError):
    """The extent search found fewer dominant planes than a closed room needs (its generic refusal;
    :func:`pcrecon.manhattan.levelling.refuse_tilted` names a tilt behind it)."""


def _fail(axis: int, k: int):
    what = "walls" if axis < 2 else "a floor and a ceiling"
    raise TooFewPlanes(
        f"found {k} dominant plane(s) perpendicular to {'xyz'[axis]} in the "
        f"pose-normalised scan, but a Manhattan room needs at least two ({what}); "
        "the input does not look like a closed Manhattan interior (single wall, "
        "too few points, or surfaces that are not axis-parallel)")


def _ceiling_footprint(xyz, zpl, top, band, station_ceiling: bool, ceiling_range, cell, stations=None):
    # the ceiling planes and the plan box of their points' largest connected footprint
    on = np.zeros(len(xyz), dtype=bool)
    # (the wide band only where the stations decided the ceiling: without them
    # the highest plane may be anything, and a band of 20 cm under it anything too)
    fp_band = max(band, CEILING_FOOTPRINT_BAND) if station_ceiling else band
    ceilings = [pl.position for pl in zpl if top - ceiling_range <= pl.position <= top + band]
    for c in ceilings:
        on |= np.abs(xyz[:, 2] - c) < fp_band
    # (np.compress: row selections ~2x faster than boolean indexing of (n, 3) rows)
    flo, fhi = _footprint(np.compress(on, xyz[:, :2], axis=0), cell, stations)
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
