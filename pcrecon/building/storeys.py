"""Storeys of a registered building scan: floor and ceiling levels, one storey per floor level.

The horizontal planes are the dense layers of the z histogram
(:func:`pcrecon.manhattan.extent.dominant_planes`).  Which of them are
floors and which ceilings is decided in plan: a floor has a ceiling over a good
share of it at room height (ground seen through a window, metres below, has
none), a slab is a ceiling with a floor right above it over the same area.
With scanner stations the floors are the planes the stations stand on
(:func:`pcrecon.manhattan.stations.station_levels`).

A floor at least ``min_storey_height`` above a storey's floor with a slab
under it starts a new storey; a floor closer than that (a split level, a
raised part) or without a slab under it stays in its storey, as do rooms with
their own ceiling heights.  The cloud is cut between storeys in the middle of
the slab (its seen underside and its top), else ``slab_cut`` below the floor.

Thresholds are in :data:`pcrecon.building.params.DEFAULTS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError

#: a scanner's head stands at most this high over its floor, m (tripods: 1.2-2 m)
MAX_HEAD_HEIGHT = 2.5
#: ... and at least this high (as :func:`pcrecon.manhattan.stations.station_levels`), m
MIN_HEAD_HEIGHT = 0.3
#: fewest points around a station to decide its floor
MIN_COLUMN_POINTS = 100
#: a plan cell shows a level when its points within the level's band outnumber this
#: many times those just above and below it (a wall crossing the level: about 1)
SURFACE_RATIO = 2.0


@dataclass(frozen=True)
class StoreyLevels:
    """Levels of one storey (local frame, metres).

    Parameters
    ----------
    index : int
        0 for the lowest storey.
    elevation : float
        Main floor (the floor level of the storey covering most plan area).
    floors, ceilings : tuple of float
        Every floor level (split levels) and ceiling level of the storey, ascending.
    z_lo, z_hi : float
        The storey's cloud is ``z_lo <= z < z_hi`` (-inf / +inf at the bottom / top).
    slab_below : float or None
        Underside of the slab under the storey's main floor (the lower storey's
        ceiling) where seen, else None.
    """

    index: int
    elevation: float
    floors: tuple
    ceilings: tuple
    z_lo: float
    z_hi: float
    slab_below: float | None = None


def _coverage(xy: np.ndarray, z: np.ndarray, planes, band: float, cell: float) -> list:
    """Plan cells (ids of a ``cell`` grid) where each plane is a horizontal surface.

    A cell counts when its points within ``band`` of the plane outnumber
    :data:`SURFACE_RATIO` times those in the shells ``band``-``2 band`` above and
    below it.  A wall crossing the plane's height puts as many points in the
    shells as in the band (it goes on in z), a floor or ceiling none: without
    this test every wall of the storey showed as a line of cells on every level,
    and those lines, shared by all levels, made ceilings of neighbouring rooms
    12 cm apart look like the two faces of a slab (how many depended on the
    sample: finer scans of the same building split it at a wrong storey).  A
    ratio of counts holds for any density.
    """
    ids = _cell_ids(xy, cell)
    return [_surface_cells(ids, np.abs(z - pl.position), band) for pl in planes]


def _cell_ids(xy: np.ndarray, cell: float) -> np.ndarray:
    # id of each point's plan cell on a ``cell`` grid from the points' lower corner
    c = np.floor((xy - xy.min(axis=0)) / cell).astype(np.int64)
    return c[:, 0] * (int(c[:, 1].max()) + 1) + c[:, 1]


def _surface_cells(ids: np.ndarray, d: np.ndarray, band: float) -> np.ndarray:
    # cell ids where the points within band (d: |z - level|) outnumber SURFACE_RATIO x the shells'
    near = d < 2 * band
    u, inv = np.unique(ids[near], return_inverse=True)
    n_band = np.bincount(inv, weights=(d[near] < band).astype(np.float64), minlength=len(u))
    n_shell = np.bincount(inv, minlength=len(u)) - n_band
    return u[(n_band > 0) & (n_band > SURFACE_RATIO * n_shell)]


def on_surfaces(xyz: np.ndarray, planes, band: float, cell: float, min_area: float) -> np.ndarray:
    """(n,) bool: points within ``band`` of one of the horizontal ``planes`` in the plan cells
    where that plane is a surface (the test of :func:`_coverage`), for the planes that are a
    surface over at least ``min_area`` m^2 (a room's lower ceiling part; a wall crossing the
    level is no surface and keeps its points)."""
    out = np.zeros(len(xyz), dtype=bool)
    if not len(xyz):
        return out
    ids = _cell_ids(xyz[:, :2], cell)
    for pl in planes:
        d = np.abs(xyz[:, 2] - pl.position)
        cells = _surface_cells(ids, d, band)
        if len(cells) * cell * cell >= min_area:
            out |= (d < band) & np.isin(ids, cells)
    return out


def _classify(pos: np.ndarray, cov: list, bp: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """floor-like, ceiling-like flags per plane, and slabs {upper plane: lower plane}."""
    n = len(pos)
    floor_like = np.zeros(n, dtype=bool)
    ceiling_like = np.zeros(n, dtype=bool)
    slabs: dict = {}
    above: list = [[] for _ in range(n)]  # cells of the levels at room height above / below each
    below: list = [[] for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            dz = pos[j] - pos[i]
            if bp["min_room_height"] <= dz <= bp["max_room_height"]:
                above[i].append(cov[j])
                below[j].append(cov[i])
            elif dz <= bp["max_slab"] and min(len(cov[i]), len(cov[j])) > 0 and (
                    len(np.intersect1d(cov[i], cov[j], assume_unique=True))
                    >= bp["level_overlap"] * min(len(cov[i]), len(cov[j]))):
                # (a level with no surface cell, only walls crossing it, is no slab face)
                slabs[j] = i  # (i ascending: the nearest underside below j is kept)

    def share(i: int, others: list) -> float:
        # share of level i's cells under (over) any of the others: a room's ceiling may be
        # in parts at two heights (and a ceiling over floors at two heights)
        if not others or not len(cov[i]):
            return 0.0
        return len(np.intersect1d(cov[i], np.unique(np.concatenate(others)), assume_unique=True)) / len(cov[i])

    for i in range(n):
        floor_like[i] = share(i, above[i]) >= bp["level_overlap"]
        ceiling_like[i] = share(i, below[i]) >= bp["level_overlap"]
    return floor_like, ceiling_like, slabs


def _slab_pairs(floor_like, ceiling_like, slabs) -> dict:
    # a slab: a ceiling (of a floor below) right under a floor (of a ceiling above)
    return {j: i for j, i in slabs.items() if floor_like[j] and ceiling_like[i]}


def find_storeys(xyz: np.ndarray, bp: dict, stations: np.ndarray | None = None) -> list[StoreyLevels]:
    """Storeys of a (sample of a) building scan.

    Parameters
    ----------
    xyz : (n, 3) float64, local metres, z up (a seeded sample is enough)
    bp : dict
        Building parameters (:func:`pcrecon.building.params.split`).
    stations : (k, 3) float64, optional
        Known scanner positions (local frame); their floors are the storeys' floors.

    Returns
    -------
    list of StoreyLevels, lowest first.

    Raises
    ------
    ReconstructionError
        No floor with a ceiling above it (a facade, a single wall, an open scan).
    """
    from pcrecon.manhattan.extent import dominant_planes

    planes = dominant_planes(xyz, 2, bp["level_bin"], min_coverage=bp["level_min_area"], cell=0.1)
    pos = np.array([pl.position for pl in planes])
    band = 2 * bp["level_bin"]
    cov = _coverage(xyz[:, :2], xyz[:, 2], planes, band, bp["level_cell"])
    floor_like, ceiling_like, slabs = _classify(pos, cov, bp)
    slab_of = _slab_pairs(floor_like, ceiling_like, slabs)
    floors = _floor_candidates(xyz, planes, pos, floor_like, ceiling_like, slab_of, band, stations)
    if not floors:
        raise ReconstructionError(
            f"no floor with a ceiling above it at room height ({bp['min_room_height']}-"
            f"{bp['max_room_height']} m) was found among {len(planes)} horizontal plane(s): "
            "the scan is not of a building interior (a facade, a single wall or an open scan?)")
    return _group(pos, cov, floors, ceiling_like, slab_of, bp)


def _floor_candidates(xyz, planes, pos, floor_like, ceiling_like, slab_of, band, stations) -> list[int]:
    """Plane indices of the floors: those the stations stand on, else floor-like planes not under a slab."""
    if stations is not None and len(stations):
        got = _station_floors(xyz, planes, pos, band, np.asarray(stations, dtype=np.float64))
        if got:
            return got
    # a floor: floor-like, not the underside of a slab, and the lowest one or over a slab
    under = set(slab_of.values())
    cand = [i for i in range(len(pos)) if floor_like[i] and i not in under]
    return cand[:1] + [i for i in cand[1:] if i in slab_of]


def _station_floors(xyz, planes, pos, band, stations) -> list[int]:
    """Plane indices the stations stand on.

    As :func:`pcrecon.manhattan.stations.station_levels` (its column radius, its
    share of the column's points), but the floor is the *highest* plane under the
    head holding that share, not the one holding most: in a building the column
    of an upper storey's station also holds the ceilings of the storeys below
    (scanned from their own stations), and the floor a scanner stands on hides
    everything under it.
    """
    from pcrecon.manhattan.stations import COLUMN_RADIUS, LEVEL_MIN_SHARE, _on_planes

    which, _ = _on_planes(xyz[:, 2], planes, band)
    got = set()
    for s in stations:
        near = (which >= 0) & (np.hypot(xyz[:, 0] - s[0], xyz[:, 1] - s[1]) < COLUMN_RADIUS)
        cnt = np.bincount(which[near], minlength=len(pos)).astype(np.float64)
        cnt[(pos >= s[2] - MIN_HEAD_HEIGHT) | (pos < s[2] - MAX_HEAD_HEIGHT)] = 0.0
        ok = np.flatnonzero(cnt >= LEVEL_MIN_SHARE * max(cnt.sum(), 1.0))
        if ok.size and cnt.sum() >= MIN_COLUMN_POINTS:
            got.add(int(ok[-1]))  # (pos ascending: the highest)
    return sorted(got)


def _group(pos, cov, floors, ceiling_like, slab_of, bp) -> list[StoreyLevels]:
    """Floors grouped into storeys; levels and cloud cuts of each."""
    groups: list = []
    for i in sorted(floors, key=lambda k: pos[k]):
        if groups:
            base = groups[-1][0]
            if pos[i] - pos[base] < bp["min_storey_height"]:
                groups[-1].append(i)
                continue
        groups.append([i])
    out = []
    for k, g in enumerate(groups):
        main = max(g, key=lambda i: (len(cov[i]), -pos[i]))
        below = slab_of.get(g[0])
        z_lo = -np.inf if k == 0 else (0.5 * (pos[below] + pos[g[0]]) if below is not None
                                       else pos[g[0]] - bp["slab_cut"])
        out.append([k, g, main, below, z_lo])
    storeys = []
    for k, (idx, g, main, below, z_lo) in enumerate(out):
        z_hi = out[k + 1][4] if k + 1 < len(out) else np.inf
        ceil = tuple(float(pos[j]) for j in range(len(pos)) if ceiling_like[j] and z_lo <= pos[j] < z_hi
                     and pos[j] - pos[main] >= bp["min_room_height"])
        storeys.append(StoreyLevels(idx, float(pos[main]), tuple(float(pos[i]) for i in g), ceil,
                                    float(z_lo), float(z_hi), None if below is None else float(pos[below])))
    return storeys


def split_by_storey(z: np.ndarray, storeys: list[StoreyLevels]) -> np.ndarray:
    """Storey index of each point, (n,) int64 (cut at each storey's ``z_lo``)."""
    cuts = np.array([s.z_lo for s in storeys[1:]], dtype=np.float64)
    return np.searchsorted(cuts, np.asarray(z), side="right").astype(np.int64)
