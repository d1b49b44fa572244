"""Free-space map of one storey: where the floor or ceiling was seen and no wall stands (issue 18).

The first stage of :mod:`pcrecon.building.rooms`, on a plan grid of the storey:

* **seen**: cells where the floor or the ceiling was seen (points within
  ``floor_band`` of one of the storey's floor / ceiling levels), holes up to
  ``fill_gap`` closed: a doorway's head and a window's reveal are below the
  ceiling, so only the floor joins two rooms through a doorway;
* **wall**: cells with points in the ``wall_band`` (above desks, below door
  heads), widened by one cell, dotted lines closed at any angle;
* **free** = seen and not wall.  A doorway is free (nothing at mid height),
  a window's jambs are wall, and what is seen through it (ground metres below,
  neighbours) is neither floor nor ceiling, so free space runs from room to
  room only through doorways.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.geometry.grids import disk

#: directions a dotted wall's gaps are closed along (every 7.5 degrees: any wall angle)
LINE_ANGLES = 24
#: cells a wall mask is widened by (a partition seen at grazing incidence has gaps)
WALL_WIDEN = 1
#: thinnest band above the door heads that can show lintels, m
MIN_LINTEL_BAND = 0.04
#: margin of the plan grid around the seen ceiling, m
GRID_MARGIN = 0.5
#: peak-to-background ratio of a horizontal surface inside the lintel band: the band is
#: mostly walls, whose points fill every z bin (a 4.4 m^2 soffit: 2.5x the background; the
#: storey levels' 4 misses it), the surface test per cell then keeps the walls' points
SOFFIT_CONTRAST = 2.0

#: raster (m) the seen ceiling's connected body is traced on: it bridges the partitions and the
#: exterior walls (<= 0.5 m) and the rings of a far ceiling along a corridor (< 0.5 m apart where
#: they run across it), not the metres to a neighbour seen through a window
BODY_CELL = 0.5


@dataclass(frozen=True)
class PlanGrid:
    """A plan raster: cell (i, j) covers ``origin + [i, i+1) x [j, j+1) * cell`` (x rows, y columns)."""

    origin: np.ndarray
    cell: float
    shape: tuple

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(flat cell index, inside mask) of (n, 2) plan points."""
        c = np.floor((np.asarray(xy) - self.origin) / self.cell).astype(np.int64)
        ok = (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < self.shape[0]) & (c[:, 1] < self.shape[1])
        flat = np.where(ok, c[:, 0] * self.shape[1] + c[:, 1], 0)
        return flat, ok


def plan_grid(xy: np.ndarray, cell: float, max_cells: float) -> PlanGrid:
    """Grid around the seen ceiling's plan points: their bulk (0.1-99.9 percentiles) grown to the
    ceiling connected to it (:func:`ceiling_body`), with :data:`GRID_MARGIN` around."""
    lo, hi = np.percentile(xy, 0.1, axis=0) - GRID_MARGIN, np.percentile(xy, 99.9, axis=0) + GRID_MARGIN
    b_lo, b_hi = ceiling_body(xy, lo + GRID_MARGIN, hi - GRID_MARGIN)
    if (b_lo < lo).any() or (b_hi > hi).any():
        # connected ceiling off the map: the margin kept around every ceiling point (a room's
        # exterior wall and its rim lie beyond its last one), the grid grown by whole cells so the
        # cells already on it keep their places; a map that holds the whole body stays as it was
        lo = lo - np.ceil(np.maximum(lo - (b_lo - GRID_MARGIN), 0.0) / cell) * cell
        hi = np.maximum(hi, b_hi + GRID_MARGIN)
    shape = tuple(int(v) for v in np.ceil((hi - lo) / cell).astype(int) + 1)
    if shape[0] * shape[1] > max_cells:
        raise ReconstructionError(f"the storey spans {hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m in plan: too "
                                  f"large for a free-space map at {100 * cell:.0f} cm (is it in metres?)")
    return PlanGrid(lo.astype(np.float64), float(cell), shape)


def ceiling_body(xy: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the box ``lo``-``hi`` (the ceiling's bulk) grown to the ceiling points connected to it.

    The percentiles leave out stray returns, and also the sparse far end of a long corridor seen
    from stations 20-30 m away (its last metres hold < 0.1 % of the ceiling points): a room there
    fell off the map.  A far ceiling is seen in rings, each a line of points across the room; on a
    :data:`BODY_CELL` raster they stay connected to the rest of the ceiling (8-neighbours), while a
    neighbour's facade seen through a window, or a stray return a kilometre off, is a piece of its
    own and leaves the box as it is.  The raster is sparse (occupied cells only): far points cost
    nothing and cannot blow the map up.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    xy = np.asarray(xy, dtype=np.float64)
    cells, inv = np.unique(np.floor(xy / BODY_CELL).astype(np.int64), axis=0, return_inverse=True)
    base = cells.min(axis=0) - 1
    width = int(cells[:, 1].max() - base[1]) + 2
    key = (cells[:, 0] - base[0]) * width + (cells[:, 1] - base[1])  # (sorted: unique sorts the rows)
    rows, cols = [], []
    for di, dj in ((0, 1), (1, -1), (1, 0), (1, 1)):
        nb = key + di * width + dj
        pos = np.minimum(np.searchsorted(key, nb), len(key) - 1)
        rows.append(np.flatnonzero(key[pos] == nb))
        cols.append(pos[key[pos] == nb])
    r, c = np.concatenate(rows), np.concatenate(cols)
    _, comp = connected_components(coo_matrix((np.ones(len(r)), (r, c)), shape=(len(key),) * 2), directed=False)
    centre = (cells + 0.5) * BODY_CELL
    bulk = np.zeros(comp.max() + 1, dtype=bool)
    bulk[comp[((centre >= lo) & (centre <= hi)).all(axis=1)]] = True
    keep = bulk[comp[inv.ravel()]]
    if not keep.any():
        return lo, hi
    return np.minimum(lo, xy[keep].min(axis=0)), np.maximum(hi, xy[keep].max(axis=0))


def _count(grid: PlanGrid, xy: np.ndarray) -> np.ndarray:
    flat, ok = grid.index(xy)
    return np.bincount(flat[ok], minlength=grid.shape[0] * grid.shape[1]).reshape(grid.shape)


def _wall_map(grid: PlanGrid, xy: np.ndarray, cell: float, bp: dict, both: bool = False):
    """Wall evidence of plan points, its dotted lines closed (and, ``both``: also not closed)."""
    import cv2

    # widened first: a wall seen sparsely (far, at grazing incidence) is a dotted
    # line of cells, whose dots would each be a speck
    wall = cv2.dilate((_count(grid, xy) >= bp["min_wall_points"]).astype(np.uint8), disk(WALL_WIDEN))
    closed = _drop_specks(_close_along_lines(wall, int(round(bp["max_wall_gap"] / cell))).astype(bool),
                          cell, bp["min_wall_piece"])
    return (closed, _drop_specks(wall.astype(bool), cell, bp["min_wall_piece"])) if both else closed


def _close_along_lines(wall: np.ndarray, length: int) -> np.ndarray:
    """Gaps shorter than ``length`` cells along a line of wall evidence closed, at any angle.

    A cell is filled when every ``length``-cell segment through it in one of
    ``LINE_ANGLES`` directions meets evidence: the gaps of a dotted wall (seen at
    grazing incidence, or sampled) are, a doorway (wider) and a room (no segment
    across it meets evidence) are not.
    """
    import cv2

    if length < 3:
        return wall
    out = wall.copy()
    r = 0.5 * (length - 1)
    for a in np.linspace(0.0, np.pi, LINE_ANGLES, endpoint=False):
        k = np.zeros((length, length), np.uint8)
        c, s_ = np.cos(a) * r, np.sin(a) * r
        cv2.line(k, (int(round(r - s_)), int(round(r - c))), (int(round(r + s_)), int(round(r + c))), 1, thickness=2)
        out |= cv2.morphologyEx(wall, cv2.MORPH_CLOSE, k)
    return out


def _near_levels(z: np.ndarray, levels, band: float) -> np.ndarray:
    """Points within ``band`` of any of the levels."""
    lv = np.sort(np.asarray(levels, dtype=np.float64))
    if not lv.size:
        return np.zeros(len(z), dtype=bool)
    j = np.clip(np.searchsorted(lv, z), 1, max(lv.size - 1, 1))
    d = np.minimum(np.abs(z - lv[j - 1]), np.abs(z - lv[np.minimum(j, lv.size - 1)]))
    return d < band


@dataclass(frozen=True)
class FreeSpace:
    """Plan maps of one storey, (h, w) bool each on ``grid``.

    ``free``: seen floor or ceiling, no wall at mid height (dotted walls closed).
    ``rim``: wall evidence at any height below the ceiling (the wall band, below
    the sills, above the door heads): what closes a room's outline.
    ``apart``: what keeps two regions apart: wall evidence in ``lintel_band`` above
    the highest door head, below the lowest ceiling (walls and the lintels over
    doorways, not the furniture below it), or at mid height (a closed door's leaf);
    None when the ceilings leave no such band.
    ``to_face``: ``free`` with the walls' dotted lines left open: a room's cells
    reach its walls' faces (closing a ragged face's dents thickens it).
    """

    grid: PlanGrid
    free: np.ndarray
    rim: np.ndarray
    apart: np.ndarray | None
    to_face: np.ndarray
    evidence: np.ndarray | None = None
    raw_seen: np.ndarray | None = None


def on_slopes(xyz: np.ndarray, slopes, band: float) -> np.ndarray:
    """Points within ``band`` of any of the sloped ceiling planes (:class:`pcrecon.manhattan.slopes.SlopedCeiling`)."""
    out = np.zeros(len(xyz), dtype=bool)
    for s in slopes:
        out |= np.abs(xyz @ np.asarray(s.normal, float) - float(s.offset)) < band
    return out


def free_space(xyz: np.ndarray, storey, bp: dict, cell: float, slopes: tuple = ()) -> FreeSpace:
    """:class:`FreeSpace` maps of one storey's points (a sample is enough).

    ``slopes``: the sloped ceilings of a storey with no level ceiling (an attic under a pitched
    roof): their points are its ceiling seen, and no wall evidence (a 30-degree slope crosses the
    wall band in a strip a metre wide along the eaves).
    """
    import cv2

    z, floor = xyz[:, 2], storey.elevation
    top = _near_levels(z, storey.ceilings, bp["floor_band"]) & (z >= floor + bp["top_band"])
    roof = None
    if slopes:
        roof = on_slopes(xyz, slopes, bp["floor_band"]) & (z > floor + bp["floor_band"])
        top |= roof
    if np.count_nonzero(top) < 3:
        raise ReconstructionError(f"storey {storey.index}: no ceiling points above {floor + bp['top_band']:.2f} m: "
                                  "not a building interior")
    grid = plan_grid(xyz[top, :2], cell, bp["max_plan_cells"])
    near_floor = _near_levels(z, storey.floors, bp["floor_band"])
    raw_seen = ((_count(grid, xyz[top, :2]) + _count(grid, xyz[near_floor, :2])) > 0).astype(np.uint8)
    k = int(np.ceil(bp["fill_gap"] / (2 * cell)))
    seen = cv2.morphologyEx(raw_seen, cv2.MORPH_CLOSE, disk(k)).astype(bool)
    if roof is not None:
        xyz, z = xyz[~roof], z[~roof]  # (the roof's points are no wall evidence)
    lo_b, hi_b = bp["wall_band"]
    wall, dotted = _wall_map(grid, xyz[(z >= floor + lo_b) & (z <= floor + hi_b), :2], cell, bp, both=True)
    mid = wall.copy()
    lintel = evidence = None
    l_lo = floor + bp["door_head"]
    l_hi = min(l_lo + bp["lintel_band"], (min(storey.ceilings) if storey.ceilings else np.inf) - 0.5 * bp["floor_band"])
    if l_hi - l_lo >= MIN_LINTEL_BAND:
        lintel_xy = _lintel_points(xyz[(z >= l_lo) & (z <= l_hi)], bp)
        lintel = _wall_map(grid, lintel_xy, cell, bp)
        # raw (not widened, not closed) evidence above the door heads and at mid height: what a
        # doorway's lintel or a closed leaf shows along the whole cut, a corridor's bend only at its ends
        evidence = (_count(grid, lintel_xy) > 0) | (_count(grid, xyz[(z >= floor + lo_b) & (z <= floor + hi_b), :2]) > 0)
        # mid-height evidence is a wall where the wall goes on above the door
        # heads: furniture (a cabinet, a bookcase) does not, and does not cut the free space
        # (within lintel_reach: the band is thin and seen at grazing incidence, a dotted line)
        near = cv2.dilate(lintel.astype(np.uint8), disk(int(round(bp["lintel_reach"] / cell)))).astype(bool)
        wall &= near
        dotted &= near
    # the rim of a room: also the wall under the windows' sills
    low = _wall_map(grid, xyz[(z >= floor + bp["sill_band"]) & (z <= floor + lo_b), :2], cell, bp)
    rim = wall | low | (lintel if lintel is not None else False)
    seen |= _far_gaps(raw_seen, seen, rim, int(np.ceil(bp["far_fill_gap"] / (2 * cell))))
    seen |= _enclosed_holes(seen, rim, cell, bp["max_unseen_hole"])
    # what keeps two regions apart: a lintel, or a wall or closed door leaf at mid height
    return FreeSpace(grid, seen & ~wall, rim, (lintel | mid if lintel is not None else None), seen & ~dotted,
                     evidence, raw_seen.astype(bool))


def _lintel_points(band_xyz: np.ndarray, bp: dict) -> np.ndarray:
    """Plan points of the lintel band that are wall evidence: its points less those of a
    horizontal surface inside it.

    The band ends under the storey's lowest ceiling level, but a room's lower ceiling part
    (a soffit over half a room, 2.998 m in a storey whose levels start at 3.083) is no level
    of the storey: its z peak stands on the walls' points in every bin (contrast under 4).
    As lintel evidence it made the whole part "wall above the door heads", so a cabinet's
    top at mid height half a metre from the wall became wall too and the dotted-wall closing
    joined it to the partition: the room stopped short of its wall face, and the face's points
    went to the room behind (tuning building 0, room 6).  Found as a peak of the band's z
    histogram at a lower contrast and kept only in the cells where it is a surface (walls
    crossing it keep their points).
    """
    from pcrecon.building.storeys import on_surfaces
    from pcrecon.manhattan.extent import dominant_planes

    if len(band_xyz) < 10:
        return band_xyz[:, :2]
    planes = dominant_planes(band_xyz, 2, bp["level_bin"], min_coverage=bp["level_min_area"],
                             contrast=SOFFIT_CONTRAST, cell=0.1)
    flat = on_surfaces(band_xyz, planes, 2 * bp["level_bin"], bp["level_cell"], bp["level_min_area"])
    return band_xyz[~flat, :2]


def _far_gaps(raw_seen: np.ndarray, seen: np.ndarray, rim: np.ndarray, k: int) -> np.ndarray:
    """The wider gaps of the seen floor / ceiling (rings far from every station) that
    open onto the seen space itself, not only onto walls.

    A closing over ``k`` cells also fills the outside of a plan's inner corner (seen
    on both arms, across the walls); that piece meets the seen space only across
    wall evidence, and is left out.
    """
    import cv2

    wide = cv2.morphologyEx(raw_seen, cv2.MORPH_CLOSE, disk(k)).astype(bool)
    add = (wide & ~seen & ~rim).astype(np.uint8)
    n, lab = cv2.connectedComponents(add, connectivity=4)
    touch = cv2.dilate(seen.astype(np.uint8), np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)).astype(bool)
    keep = np.zeros(n, dtype=bool)
    keep[np.unique(lab[touch & (lab > 0)])] = True
    keep[0] = False
    return keep[lab]


def _enclosed_holes(seen: np.ndarray, rim: np.ndarray, cell: float, max_area: float) -> np.ndarray:
    """Unseen cells enclosed by seen cells and wall evidence, in pieces up to ``max_area``.

    Far from every station the floor and ceiling are seen as rings a metre and
    more apart (a long corridor scanned from its ends): the gaps are inside a room,
    walled on every side.  A piece that reaches the grid's border, or is larger,
    is outside (or open to it through an unseen wall) and stays unseen.
    """
    import cv2

    # (a cell short of the walls: the unseen core of a partition, between its two
    # faces' evidence, is not a hole of either room)
    near_rim = cv2.dilate(rim.astype(np.uint8), disk(1)).astype(bool)
    hole = (~seen & ~near_rim).astype(np.uint8)
    n, lab, st, _ = cv2.connectedComponentsWithStats(hole, connectivity=4)
    h, w = seen.shape
    x0, y0 = st[:, cv2.CC_STAT_LEFT], st[:, cv2.CC_STAT_TOP]
    border = (x0 == 0) | (y0 == 0) | (x0 + st[:, cv2.CC_STAT_WIDTH] == w) | (y0 + st[:, cv2.CC_STAT_HEIGHT] == h)
    keep = ~border & (st[:, cv2.CC_STAT_AREA] * cell * cell <= max_area)
    keep[0] = False
    return keep[lab]


def _drop_specks(wall: np.ndarray, cell: float, min_piece: float) -> np.ndarray:
    # wall evidence pieces shorter than min_piece (stray returns, mixed pixels, a chair back) dropped
    import cv2

    n, lab, st, _ = cv2.connectedComponentsWithStats(wall.astype(np.uint8), connectivity=8)
    size = np.maximum(st[:, cv2.CC_STAT_WIDTH], st[:, cv2.CC_STAT_HEIGHT]) * cell
    keep = size >= min_piece
    keep[0] = False
    return keep[lab]
