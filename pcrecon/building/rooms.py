"""Rooms of one storey: its free-space map split at doorways (issue 18).

On a plan grid of the storey:

* **seen**: cells where the floor or the ceiling was seen (points within
  ``floor_band`` of one of the storey's floor / ceiling levels), holes up to
  ``fill_gap`` closed: a doorway's head and a window's reveal are below the
  ceiling, so only the floor joins two rooms through a doorway;
* **wall**: cells with points in the ``wall_band`` (above desks, below door
  heads), widened by one cell;
* **free** = seen and not wall.  A doorway is free (nothing at mid height),
  a window's jambs are wall, and what is seen through it (ground metres below,
  neighbours) is neither floor nor ceiling, so free space runs from room to
  room only through doorways.

Rooms grow from the cores of the free space: the cells farther than half
``max_door_width`` from any non-free cell, which can only touch through necks
wider than a door, so each core is one room.  A core widened by that half width
is the free space a disk of the door's half width sweeps from it (it stops at
every doorway); the free cells left (corners, the doorways) are grown into cell
by cell, geodesically, so a doorway is split in its middle.  Known stations seed the
room they stand in (a station outside every core makes its own seed); with
stations known, a room without one is ``observed="partial"`` and stays a room
of its own; two regions that each hold a station stay apart across any door-sized piece
of the cut between them with a lintel over it (:func:`_door_piece`).  Nothing here
assumes walls along the axes: the map is a raster of evidence, any wall angle cuts it
the same way.

Each point then goes to the room of its cell; a wall point (outside every
room's free space) to the nearest room within ``max_exterior_wall`` beyond
the free space (plus the widening): a partition's two faces go to their two
rooms (each is nearest to its own), and a room keeps the reveals of its
exterior walls' openings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.building.free_space import WALL_WIDEN, PlanGrid, free_space
from pcrecon.errors import ReconstructionError
from pcrecon.geometry.grids import disk

#: cells a room grows into the dents of its walls' faces that closing the dotted walls filled
FACE_STEPS = 2
#: growth of the rooms' bodies into the free cells left, in door half widths: the corners
#: (0.4 r) and through a doorway; what lies farther beyond a doorway is a room of its own
GROW_STEPS = 2
#: cells of a cut next to a region's edge left out of its lintel share (the widened evidence of the walls)
CUT_MARGIN = 3
#: a cut keeps two regions apart only when raw evidence above the door heads or at mid height (a
#: lintel, a closed leaf) lies along at least this share of its length: the widened and closed
#: evidence reaches into a corridor's bend from its walls and from a sign or a soffit at one end
LINTEL_COVER = 0.45
#: bins of that share along the cut, cells (a lintel 10 cm spaced, seen on 5 cm cells, fills every other cell)
COVER_BIN = 2
#: share of a room's cells with floor or ceiling points of their own: the rest is closed gaps (rings far
#: from every station still leave >= 20 %); a region made of closed gaps only (a strip outside an
#: exterior wall's face, beside a stair flight) was never seen and is no room (those hold <= 3 %)
MIN_SEEN_SHARE = 0.08
#: cells around a region's box that hold its rim
RIM_PAD = 2
#: cells the raw evidence over a cut is widened by before it is taken for a line across the way
#: between two regions: a lintel's points lie on its face in scan rows a cell or so apart
OVER_WIDEN = 1


@dataclass(frozen=True)
class RoomSplit:
    """Rooms of one storey on its plan grid.

    Parameters
    ----------
    grid : PlanGrid
    labels : (h, w) int32
        Room label per cell, 1..k (0: no room).
    reach : (h, w) int32
        Room label each cell's points go to (labels, plus the wall cells near a room).
    free : (h, w) bool
    stations : tuple of (s, 3) float64 arrays
        Stations inside room ``k + 1`` (local frame).
    partial : tuple of bool
        Room ``k + 1`` has no station while stations are known.
    notes : tuple of str
    unseen : (h, w) bool or None
        Cells with no evidence at all: neither floor nor ceiling seen, nor any wall
        (between the rings of a far floor and ceiling, outside the building).
    slopes : tuple of :class:`pcrecon.manhattan.slopes.SlopedCeiling`
        The sloped ceilings the split took for the storey's ceiling (empty: its level ceilings).
    """

    grid: PlanGrid
    labels: np.ndarray
    reach: np.ndarray
    free: np.ndarray
    stations: tuple
    partial: tuple
    notes: tuple = ()
    unseen: np.ndarray | None = None
    slopes: tuple = ()

    @property
    def count(self) -> int:
        return len(self.stations)


def _seeds(free: np.ndarray, cell: float, bp: dict, st_cells: list) -> tuple[np.ndarray, int, np.ndarray]:
    """Marker image (1..k) of the room cores and of the stations outside every core."""
    import cv2

    dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5) * cell
    # (the free space stops a widened wall cell short of each face: a doorway's free
    # neck is that much narrower than the doorway)
    core = (dist > 0.5 * bp["max_door_width"] - (WALL_WIDEN + 0.5) * cell).astype(np.uint8)
    n, lab = cv2.connectedComponents(core, connectivity=8)
    lab = lab.astype(np.int32)
    for i, j in st_cells:
        if free[i, j] and lab[i, j] == 0:
            n += 1
            lab[max(0, i - 1): i + 2, max(0, j - 1): j + 2] = n - 1
    # components of free space with no core (a niche narrower than a door) get one
    # at their deepest cell, so no seen free space is left unlabelled
    m, comp = cv2.connectedComponents(free.astype(np.uint8), connectivity=8)
    have = np.zeros(m, dtype=bool)
    have[comp[lab > 0]] = True
    missing = [c for c in range(1, m) if not have[c]]
    if missing:
        from scipy import ndimage

        for i, j in ndimage.maximum_position(dist, comp, missing):
            lab[i, j] = n
            n += 1
    return lab, n - 1, dist


def _station_labels(labels: np.ndarray, st_cells: list, cell: float, bp: dict, keep_zero: bool = False) -> np.ndarray:
    """Label of the room each station stands in: its cell's, else the nearest room's within
    ``station_snap`` (the floor right under a scanner is not seen, and what stands beside it
    can be wall evidence).  0: none (left out unless ``keep_zero``)."""
    from scipy import ndimage

    if not st_cells:
        return np.zeros(0, dtype=np.int64)
    ii = np.array([c[0] for c in st_cells])
    jj = np.array([c[1] for c in st_cells])
    out = labels[ii, jj].astype(np.int64)
    if (out == 0).any() and (labels > 0).any():
        d, (ni, nj) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        snap = (out == 0) & (d[ii, jj] * cell <= bp["station_snap"])
        out[snap] = labels[ni[ii[snap], jj[snap]], nj[ii[snap], jj[snap]]]
    return out if keep_zero else out[out > 0]


def _bodies(free: np.ndarray, markers: np.ndarray, radius: float) -> np.ndarray:
    """Each seed widened by ``radius`` cells inside the free space (nearest seed wins).

    A core cell is farther than ``radius`` from anything not free, so the disk
    around it is free space: the widened cores are the free space a disk of a
    door's half width can sweep from the core, which stops at every doorway.
    """
    from scipy import ndimage

    d, (ii, jj) = ndimage.distance_transform_edt(markers == 0, return_indices=True)
    out = markers[ii, jj]
    out[(d > radius) | ~free] = 0
    return out.astype(np.int32)


def _grow(labels: np.ndarray, free: np.ndarray, steps: int) -> np.ndarray:
    """Labels grown cell by cell into the free cells left (room corners, the doorways themselves).

    Geodesic, not nearest-in-plan: a corner of one room never goes to the room
    behind its wall.  In a doorway both rooms grow towards its middle.
    """
    import cv2

    lab = labels.astype(np.uint16)
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(steps):
        todo = free & (lab == 0)
        if not todo.any():
            break
        grown = cv2.dilate(lab, kernel)
        todo &= grown > 0
        if not todo.any():
            break
        lab[todo] = grown[todo]
    return lab.astype(np.int32)


def _regions(free: np.ndarray, markers: np.ndarray, r: float, cell: float, bp: dict) -> tuple[np.ndarray, int]:
    """Seeds -> bodies -> grown a door width into the free cells left; what is still
    left (the part of a room seen through its doorway, with no core of its own)
    becomes regions of its own.  Returns (labels, number of small regions dropped)."""
    import cv2

    steps = int(np.ceil(GROW_STEPS * r))
    labels = _grow(_bodies(free, markers, r), free, steps)
    rest = free & (labels == 0)
    n, comp = cv2.connectedComponents(rest.astype(np.uint8), connectivity=4)
    if n > 1:
        labels = np.where(rest, comp + labels.max(), labels).astype(np.int32)
    labels, _, dropped = _relabel(labels, cell, bp["min_room_area"])
    # the cells of the small regions left out go to the rooms they open into
    return _grow(labels, free, steps), dropped


def _merge_open_necks(labels: np.ndarray, lintel: np.ndarray, free: np.ndarray, min_share: float, cell: float,
                      min_passage: float, scanned=None, door: float = np.inf, evidence=None,
                      max_partition: float = 0.2, over=None) -> np.ndarray:
    """Neighbour regions merged where the cut between them has no lintel over it.

    A doorway's cut lies inside its wall, under the lintel: the wall band above
    the door heads holds points there (a closed door's leaf, mid-height points).
    A neck made by furniture, or two regions of one corridor grown from two
    stations, has only ceiling above it.  The share is taken over the cut's
    cells away from the region's edges (``CUT_MARGIN``): the widened wall evidence
    reaches into the free space along every wall, and across a narrow corridor
    those ends would be half of its cut.  Regions touching over less than
    ``min_passage`` (corners of two grown regions) stay apart.  A room seen
    through its doorway (no station) is cut under the doorway's lintel; and with
    ``scanned`` (label -> holds a station) a region without a station joins one
    with a station only over a cut longer than ``door`` (the widest doorway, m):
    what is seen through a doorway stays a room of its own, a piece of a corridor
    between two stations joins it.  ``evidence`` (raw lintel-band and mid-height cells): a cut
    no longer than ``door`` with such evidence along less than ``LINTEL_COVER`` of its
    length (within half of ``max_partition`` of it) has no lintel over it, whatever the widened
    maps show.  ``over`` (raw evidence above the door heads and at mid height, the stations' own
    cells left out): a cut is open only when the two regions also meet round it without passing
    under such evidence (:func:`_lintel_between`): the two regions' growth meets where it meets,
    often a metre beyond a doorway into a far corridor, away from the lintel its room's stations
    saw, but the lintel still lies across the way from one region to the other.
    """
    import cv2

    inner = cv2.erode(free.astype(np.uint8), disk(CUT_MARGIN)).astype(bool)
    pairs: dict = {}
    n_lab = int(labels.max()) + 1
    cut_cells: dict = {}
    for a, b, ea, eb, ia, ib in ((labels[1:, :], labels[:-1, :], lintel[1:, :], lintel[:-1, :], inner[1:, :], inner[:-1, :]),
                                 (labels[:, 1:], labels[:, :-1], lintel[:, 1:], lintel[:, :-1], inner[:, 1:], inner[:, :-1])):
        m = (a > 0) & (b > 0) & (a != b)
        key = np.minimum(a[m], b[m]).astype(np.int64) * n_lab + np.maximum(a[m], b[m])
        mid = (ia[m] & ib[m]).astype(np.float64)
        hit = (ea[m] | eb[m]) * mid
        ii, jj = np.nonzero(m)
        for k_ in np.unique(key):
            sel = key == k_
            cut_cells.setdefault(int(k_), []).append(np.c_[ii[sel], jj[sel]])
        u, h, c = _group_sum(key, hit)
        _, c_in, _ = _group_sum(key, mid)
        for k_, h_, ci, ca in zip(u, h, c_in, c):
            tot = pairs.get(k_, (0.0, 0.0, 0))
            pairs[k_] = (tot[0] + h_, tot[1] + ci, tot[2] + ca)
    parent = np.arange(n_lab)
    has = np.zeros(n_lab, dtype=bool)
    if scanned is not None:
        has[np.asarray(scanned, dtype=np.int64)] = True

    def find(x):
        while parent[x] != x:
            x = parent[x]
        return x

    strip = int(np.ceil(0.5 * max_partition / cell)) + 1
    for k_ in sorted(pairs):
        h, c_in, c = pairs[k_]
        cut = np.vstack(cut_cells[int(k_)])
        # (a cut longer than a doorway under widened evidence is a wall seen sparsely: the cover
        # test is for doorway-sized cuts, whose widened evidence may be only the walls' at its ends)
        open_ = c_in > 0 and (h < min_share * c_in or (evidence is not None and _extent(cut) * cell <= door
                                                       and _cut_cover(cut, evidence, strip) < LINTEL_COVER))
        if open_ and over is not None:
            open_ = not _lintel_between(labels, *divmod(int(k_), n_lab), over)
        if open_ and _extent(cut) * cell >= min_passage:
            a, b = divmod(int(k_), n_lab)
            ra, rb = find(a), find(b)
            if ra == rb:
                continue
            if scanned is not None and has[ra] != has[rb] and _extent(np.vstack(cut_cells[int(k_)])) * cell <= door:
                continue
            # (two places a scanner stood in, a door-sized piece under a lintel between them: a doorway)
            if scanned is not None and has[ra] and has[rb] and _door_piece(cut, evidence, strip, cell,
                                                                           min_passage, door):
                continue
            parent[max(ra, rb)] = min(ra, rb)
            has[min(ra, rb)] |= has[max(ra, rb)]
    root = np.array([find(x) for x in range(len(parent))])
    return root[labels].astype(np.int32)


def _lintel_between(labels: np.ndarray, a: int, b: int, over: np.ndarray) -> bool:
    """Whether evidence above the door heads lies across every way from region ``a`` to region ``b``.

    The two regions' cells less the ``over`` evidence (widened by :data:`OVER_WIDEN`) fall into pieces; each region's home is the piece
    holding most of its cells.  Two homes: a line of evidence runs across the way between them
    from wall to wall, a doorway's lintel or a window's head, wherever the regions' growth met (a
    room's region reaches a metre through its doorway into a far corridor, away from the lintel the
    room's stations saw).  One home: a corridor's open neck (a sign or a soffit at one end of it).
    """
    import cv2

    both = (labels == a) | (labels == b)
    ii, jj = np.nonzero(both)
    sl = (slice(ii.min(), ii.max() + 1), slice(jj.min(), jj.max() + 1))
    lab = labels[sl]
    k = 2 * OVER_WIDEN + 1
    wall = cv2.dilate(over[sl].astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    way = both[sl] & ~wall
    n, comp = cv2.connectedComponents(way.astype(np.uint8), connectivity=4)
    home_a = np.bincount(comp[way & (lab == a)], minlength=n)[1:]
    home_b = np.bincount(comp[way & (lab == b)], minlength=n)[1:]
    return bool(home_a.any() and home_b.any() and np.argmax(home_a) != np.argmax(home_b))


def _cut_cover(ij: np.ndarray, evidence: np.ndarray, strip: int) -> float:
    """Share of a cut's length (in ``COVER_BIN`` bins along its main direction, any angle) with
    ``evidence`` cells within ``strip`` cells of it."""
    import cv2

    if len(ij) < 2:
        return 1.0
    lo = np.maximum(ij.min(axis=0) - strip, 0)
    hi = np.minimum(ij.max(axis=0) + strip + 1, evidence.shape)
    mask = np.zeros(tuple(hi - lo), np.uint8)
    mask[ij[:, 0] - lo[0], ij[:, 1] - lo[1]] = 1
    near = cv2.dilate(mask, disk(strip)).astype(bool) & evidence[lo[0]:hi[0], lo[1]:hi[1]]
    mean = ij.mean(axis=0)
    _, _, vt = np.linalg.svd((ij - mean).astype(np.float64), full_matrices=False)
    p = (ij - mean) @ vt[0]
    q = (np.argwhere(near) + lo - mean) @ vt[0]
    q = q[(q >= p.min()) & (q <= p.max())]
    n_bins = int((p.max() - p.min()) // COVER_BIN) + 1
    return float(len(np.unique(((q - p.min()) // COVER_BIN).astype(np.int64)))) / n_bins


def _extent(ij: np.ndarray) -> float:
    """Length (cells) of a cut: the span of its cells along their main direction (any angle)."""
    if len(ij) < 2:
        return float(len(ij))
    x = ij - ij.mean(axis=0)
    _, _, vt = np.linalg.svd(x.astype(np.float64), full_matrices=False)
    p = x @ vt[0]
    return float(p.max() - p.min() + 1.0)


def _group_sum(key: np.ndarray, val: np.ndarray):
    u, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    return u, np.bincount(inv, weights=val, minlength=len(u)), cnt


# --- two stationed regions kept apart across a doorway (corr26) -------------------------------------


def _door_piece(cut: np.ndarray, evidence: np.ndarray | None, strip: int, cell: float, narrowest: float,
                widest: float) -> bool:
    """Whether a cut between two regions that each hold a station has a doorway in it: a piece of
    the cut (its cells in touch, at most a cell apart) between ``narrowest`` and ``widest`` long
    (m) with raw evidence above the door heads along at least ``LINTEL_COVER`` of it.

    Why: each region holds a station, so each is a place a scanner stood in, and a door-sized gap
    under a lintel between two such places is a doorway, not a neck of one room.  The widened
    lintel share misses it when the lintel was seen on a few cells only (grazing, far from both
    stations), and a cut of several pieces (the door, and a partition's stretch hidden behind a
    bookcase from one side) is judged over its whole length.  Only door-sized pieces count: an
    open-plan room's wide opening and a corridor's neck without a lintel still join.
    """
    import cv2

    if evidence is None or len(cut) < 2:
        return False
    lo = cut.min(axis=0) - 1
    mask = np.zeros(tuple(cut.max(axis=0) - lo + 2), np.uint8)
    mask[cut[:, 0] - lo[0], cut[:, 1] - lo[1]] = 1
    n, comp = cv2.connectedComponents(cv2.dilate(mask, np.ones((3, 3), np.uint8)), connectivity=8)
    piece = comp[cut[:, 0] - lo[0], cut[:, 1] - lo[1]]
    for p in range(1, n):
        ij = cut[piece == p]
        if narrowest <= _extent(ij) * cell <= widest and _cut_cover(ij, evidence, strip) >= LINTEL_COVER:
            return True
    return False


def _enclosed(labels: np.ndarray, wall: np.ndarray, min_share: np.ndarray) -> np.ndarray:
    """Regions whose rim is mostly wall evidence or another room (doorways) kept; the rest
    (ground and roofs outside, seen through windows) dropped; ``min_share`` per label."""
    import cv2

    from scipy import ndimage

    out = labels.copy()
    h, w = labels.shape
    for r, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        win = (slice(max(0, sl[0].start - RIM_PAD), min(h, sl[0].stop + RIM_PAD)),
               slice(max(0, sl[1].start - RIM_PAD), min(w, sl[1].stop + RIM_PAD)))
        lab = labels[win]
        reg = lab == r
        rim = cv2.dilate(reg.astype(np.uint8), disk(1)).astype(bool) & ~reg
        closed = wall[win][rim] | (lab[rim] > 0)
        if closed.size and closed.mean() < min_share[r]:
            out[win][reg] = 0
    return out


def _thin_dropped(labels: np.ndarray, cell: float, min_width: float) -> np.ndarray:
    """Regions nowhere ``min_width`` wide dropped: strips along an exterior wall's outer face or
    in a reveal, seen past the wall; every room (and a corridor) is wider somewhere."""
    from scipy import ndimage

    if not (labels > 0).any():
        return labels
    out = labels.copy()
    for r, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        reg = np.pad(labels[sl] == r, 1)
        if 2.0 * ndimage.distance_transform_edt(reg).max() * cell < min_width:
            out[sl][labels[sl] == r] = 0
    return out


def _unseen_dropped(labels: np.ndarray, raw_seen: np.ndarray | None) -> np.ndarray:
    """Regions with floor or ceiling points in under ``MIN_SEEN_SHARE`` of their cells dropped."""
    if raw_seen is None or not (labels > 0).any():
        return labels
    n = int(labels.max()) + 1
    cells = np.bincount(labels.ravel(), minlength=n)
    seen = np.bincount(labels.ravel(), weights=raw_seen.ravel().astype(np.float64), minlength=n)
    keep = seen >= MIN_SEEN_SHARE * np.maximum(cells, 1)
    keep[0] = False
    return np.where(keep[labels], labels, 0).astype(np.int32)


def _relabel(labels: np.ndarray, cell: float, min_area: float) -> tuple[np.ndarray, int, int]:
    """Labels 1..k ordered by (lowest x row, lowest y column) of each room; small ones dropped."""
    ids, counts = np.unique(labels[labels > 0], return_counts=True)
    keep = ids[counts * cell * cell >= min_area]
    first = {}
    for r in keep:
        ii, jj = np.nonzero(labels == r)
        first[int(r)] = (float(ii.mean()), float(jj.mean()))
    order = sorted(first, key=lambda r: first[r])
    lut = np.zeros(int(labels.max()) + 1, dtype=np.int32)
    for k, r in enumerate(order):
        lut[r] = k + 1
    return lut[labels], len(order), len(ids) - len(keep)


def _reach(labels: np.ndarray, cell: float, bp: dict) -> np.ndarray:
    from scipy import ndimage

    if not (labels > 0).any():
        return labels
    d, (ii, jj) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    limit = max(0.5 * bp["max_partition"], bp["max_exterior_wall"]) / cell + WALL_WIDEN + 1
    out = labels[ii, jj]
    out[d > limit] = 0
    return out.astype(np.int32)


def split_rooms(xyz: np.ndarray, storey, bp: dict, cell: float, stations: np.ndarray | None = None,
                slopes: tuple = ()) -> RoomSplit:
    """Rooms of one storey (see the module doc).

    Parameters
    ----------
    xyz : (n, 3) float64, local metres: the storey's points (a seeded sample is enough)
    storey : :class:`pcrecon.building.storeys.StoreyLevels`
    bp : dict, building parameters
    cell : float, metres (plan cell)
    stations : (k, 3) float64, optional, local frame: the stations of this storey
    slopes : tuple of :class:`pcrecon.manhattan.slopes.SlopedCeiling`, optional
        The sloped ceilings of a storey with no level ceiling (see :func:`free_space`).

    Raises
    ------
    ReconstructionError
        No free space bounded by walls (no room) in the storey.
    """
    import cv2

    fs = free_space(xyz, storey, bp, cell, slopes)
    grid, free, wall, lintel = fs.grid, fs.free, fs.rim, fs.apart
    st = np.zeros((0, 3)) if stations is None else np.asarray(stations, dtype=np.float64).reshape(-1, 3)
    flat, ok = grid.index(st[:, :2])
    st_cells = [divmod(int(f), grid.shape[1]) for f, o in zip(flat, ok) if o]
    markers, n, _ = _seeds(free, cell, bp, st_cells)
    r = 0.5 * bp["max_door_width"] / cell
    labels, dropped = _regions(free, markers, r, cell, bp)
    if lintel is not None:
        # a station sees nothing of itself: evidence within station_clear of one is the
        # scanner's own tripod or operator, not a wall
        near_st = np.zeros(free.shape, np.uint8)
        for i, j in st_cells:
            near_st[i, j] = 1
        clear = cv2.dilate(near_st, disk(int(round(bp["station_clear"] / cell)))).astype(bool)
        lintel = lintel & ~clear
        with_station = np.unique(_station_labels(labels, st_cells, cell, bp))
        labels = _merge_open_necks(labels, lintel, free, bp["lintel_share"], cell, bp["min_passage"],
                                   with_station if st_cells else None, bp["max_door_width"], fs.evidence,
                                   bp["max_partition"], None if fs.evidence is None else fs.evidence & ~clear)
    n_open = int(labels.max())
    # a room seen only through its doorway (stations known, none inside) has an open
    # rim where it was not seen: a lower share closes it
    scanned = np.unique(_station_labels(labels, st_cells, cell, bp))
    need = np.full(int(labels.max()) + 1, bp["min_enclosure"] if not st_cells else bp["min_enclosure_partial"])
    need[scanned] = bp["min_enclosure"]
    labels, k, _ = _relabel(_unseen_dropped(_thin_dropped(_enclosed(labels, wall, need), cell, bp["min_room_width"]),
                                            fs.raw_seen), cell, bp["min_room_area"])
    if k < n_open:
        notes_open = [f"storey {storey.index}: {n_open - k} free region(s) with an open rim (outside, seen "
                      f"through openings), nowhere {bp['min_room_width']} m wide or barely seen (closed gaps) left out"]
    else:
        notes_open = []
    if k == 0:
        raise ReconstructionError(f"storey {storey.index} (floor {storey.elevation:.2f} m): no free space of "
                                  f"at least {bp['min_room_area']} m^2 bounded by walls: no room to model")
    notes = [f"storey {storey.index}: {dropped} free region(s) under {bp['min_room_area']} m^2 "
             "(niches, reveals) left out"] if dropped else []
    notes += notes_open
    room_of_station = np.zeros(len(st), dtype=np.int64)
    room_of_station[np.flatnonzero(ok)] = _station_labels(labels, st_cells, cell, bp, keep_zero=True)
    per_room = tuple(st[room_of_station == r + 1] for r in range(k))
    partial = tuple(bool(len(st)) and not len(s) for s in per_room)
    # (each room grown to its walls' faces, so a partition's two faces go to their two rooms)
    reach = _reach(_grow(labels, fs.to_face & ~free, FACE_STEPS), cell, bp)
    # (free is seen and not wall, and the rim holds every wall: what is neither is unseen)
    return RoomSplit(grid, labels, reach, free, per_room, partial, tuple(notes),
                     unseen=~free & ~wall, slopes=tuple(slopes))


def assign_points(xyz: np.ndarray, split: RoomSplit) -> np.ndarray:
    """Room label (1..k, 0: none) of every point, (n,) int32, from the split's reach map."""
    from pcrecon.parallel import map_chunks

    out = np.zeros(len(xyz), dtype=np.int32)

    def part(i: int, j: int) -> None:
        flat, ok = split.grid.index(xyz[i:j, :2])
        out[i:j] = np.where(ok, split.reach.ravel()[flat], 0)

    map_chunks(part, len(xyz))
    return out
