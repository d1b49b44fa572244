"""A scan: its points, where the scanner stood and which station saw each point (issue 20).

The one type the workflows take scanner stations from (build, edges, deviation; the
Blender add-on passes its scan file to them): :func:`read_scan` reads a scan file, or
takes a cloud, and resolves its stations once, in this order:

=========================  ==================================================================
where                      stations
=========================  ==================================================================
``stations`` given         a stations file (:func:`pcrecon.io.stations.read_stations`) or a
                           (k, 3) array, global metres; ``False``: none, whatever the file says
E57 file                   each scan's pose (:func:`pcrecon.io.e57.stations`)
PCD file                   the VIEWPOINT (:func:`pcrecon.io.pcd.stations`; PCL's default
                           ``0 0 0 1 0 0 0`` only when the points show a scanner there)
other files, a cloud       none (a method then estimates them or works without)
=========================  ==================================================================

The station of each point is the cloud's ``scan_index`` attribute (E57 files, the
samples' LAS extra bytes) or ``scan_id`` (3DTK's exports, the real corridor scan), or
an index given; -1 marks a point whose station is not known.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter

#: per-point attributes that say which station saw a point, first found wins:
#: ``scan_index`` (what our E57 reader and samples write), ``scan_id`` (3DTK's exports).
#: Not LAS ``point_source_id``: most writers leave it 0 (or a flight line), and read as a
#: station it would tie every point to station 0 of a stations file
STATION_INDEX_NAMES = ("scan_index", "scan_id")


@dataclass(frozen=True, eq=False)
class Scan:
    """A cloud with its scanner stations and the station of every point.

    Parameters
    ----------
    cloud : PointCloud
    stations : (k, 3) float64 or None, metres, the cloud's *local* frame
        (global = ``stations + cloud.offset``); None when none are known.
    station_index : (n,) int64 or None
        Station of each point (index into ``stations``; -1: not known); None when
        the scan does not say.  Never refers past ``stations`` when they are known.
    stations_from : str
        Where the stations came from: "given", "stations file", "e57 poses",
        "pcd viewpoint" or "none".
    """

    cloud: PointCloud
    stations: np.ndarray | None = None
    station_index: np.ndarray | None = None
    stations_from: str = "none"

    def global_stations(self) -> np.ndarray | None:
        """(k, 3) stations in the global frame (the file's coordinates), or None."""
        return None if self.stations is None else self.stations + self.cloud.offset

    def indexed_stations(self) -> np.ndarray | None:
        """``station_index`` when the stations are known too (what a method can use), else None."""
        return None if self.stations is None else self.station_index


def station_index_of(cloud: PointCloud) -> np.ndarray | None:
    """The cloud's per-point station attribute (:data:`STATION_INDEX_NAMES`) as (n,) int64, or None."""
    for name in STATION_INDEX_NAMES:
        if cloud.has(name):
            return np.asarray(cloud.attributes[name]).astype(np.int64).reshape(-1)
    return None


def read_scan(scan, stations=None, *, station_index=None, xyz_only: bool = False) -> Scan:
    """The :class:`Scan` of a file or a cloud, its stations resolved once.

    Parameters
    ----------
    scan : str, PathLike or PointCloud
        A scan file (any format :func:`pcrecon.io.read` reads) or a cloud in memory
        (which carries no stations of its own).
    stations : None, False, path or (k, 3) array-like, global metres
        None: the file's own (E57 poses, PCD VIEWPOINT), else none; False: none;
        a path: a stations file; an array: these.
    station_index : (n,) int, optional
        Station of each point (-1: unknown); default the cloud's attribute
        (:data:`STATION_INDEX_NAMES`).  Giving one without stations is an error.
    xyz_only : bool
        Read coordinates only (:func:`pcrecon.io.read`); the file's station index
        is then not read.

    Raises
    ------
    InvalidParameter
        A station index longer or shorter than the cloud, or one naming a station
        past those known (e.g. a stations file with fewer lines than the file has scans).
    """
    from pcrecon.io.stations import resolve_stations

    if isinstance(scan, PointCloud):
        cloud, path = scan, None
    else:
        from pcrecon import io

        cloud, path = io.read(scan, xyz_only=xyz_only), scan
    st = resolve_stations(stations, path, cloud=cloud)
    source = _source(stations, path) if st is not None else "none"
    if station_index is not None and st is None:
        raise InvalidParameter("station_index was given without the stations it indexes")
    idx = station_index_of(cloud) if station_index is None else np.asarray(station_index).astype(np.int64).reshape(-1)
    if idx is not None:
        if len(idx) != len(cloud):
            raise InvalidParameter(f"station_index has {len(idx)} entries for a scan of {len(cloud)} points")
        idx = np.where(idx >= 0, idx, -1)
        if st is not None and idx.max(initial=-1) >= len(st):
            what = "station_index" if station_index is not None else "the file's station index"
            raise InvalidParameter(f"{what} runs {int(idx.min())}..{int(idx.max())} but {len(st)} scanner "
                                   f"position(s) are known ({source}); give one per scan")
    local = None if st is None else st - np.asarray(cloud.offset, dtype=np.float64)
    return Scan(cloud, local, idx, source)


def _source(stations, path) -> str:
    if stations is not None:
        return "stations file" if isinstance(stations, (str, os.PathLike)) else "given"
    return {".e57": "e57 poses", ".pcd": "pcd viewpoint"}.get(Path(path).suffix.lower(), "file")
