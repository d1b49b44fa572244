"""Point-cloud readers and writers for real scanner formats.

``read(path)`` picks the reader from the extension:

=================  =====================================================
LAS 1.2-1.4, LAZ   laspy + lazrs; integer coordinates kept exact via the header offset
E57                pye57; every scan in the file, each with its pose applied
PLY                ascii and binary (little/big endian), any vertex properties
PCD                ascii, binary and binary_compressed (LZF), any fields
XYZ/TXT/PTS/CSV    delimiter and header detected; PTS count line skipped
=================  =====================================================

``read_scan(path)`` gives the cloud with its scanner stations (E57 poses, PCD
VIEWPOINT, a stations file) and the station of each point (:mod:`pcrecon.io.scan`).
``write(path, cloud)`` writes LAS/LAZ (extra attributes as extra bytes) and PLY.
Every failure is a :class:`~pcrecon.errors.PcreconError` naming the file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile, InputFileNotFound, InvalidPointCloud, UnreadableInput, UnsupportedFormat

READ_FORMATS = {
    ".las": "las", ".laz": "las", ".e57": "e57", ".ply": "ply", ".pcd": "pcd",
    ".xyz": "text", ".txt": "text", ".pts": "text", ".csv": "text", ".asc": "text",
}
WRITE_FORMATS = {".las": "las", ".laz": "las", ".ply": "ply"}


def check_input(path: str | os.PathLike) -> Path:
    """Return ``path`` as a Path after checking it is an existing, non-empty file."""
    p = Path(path)
    if not p.exists():
        raise InputFileNotFound(f"{p}: no such file")
    if not p.is_file():
        raise InputFileNotFound(f"{p}: is not a regular file")
    if p.stat().st_size == 0:
        raise CorruptFile(f"{p}: file is empty (0 bytes)")
    if not os.access(p, os.R_OK):
        raise UnreadableInput(f"{p}: cannot read the file: permission denied")
    return p


def check_file(path: str | os.PathLike) -> Path:
    """:func:`check_input`, then the header checks of the format (LAS/LAZ, E57, IFC).

    Cheap (a few hundred bytes read): what every command runs on its inputs
    before it starts any work, so a lying header is refused before a process is
    forked or a library is loaded.
    """
    p = check_input(path)
    ext = p.suffix.lower()
    if ext in (".las", ".laz", ".e57", ".ifc"):
        from pcrecon.io import validate

        {".las": validate.las_header, ".laz": validate.las_header, ".e57": validate.e57_header,
         ".ifc": validate.ifc_file}[ext](p)
    return p


def _kind(path: Path, table: dict, verb: str) -> str:
    ext = path.suffix.lower()
    if ext not in table:
        known = ", ".join(sorted(table))
        raise UnsupportedFormat(
            f"{path}: cannot {verb} '{ext or '(no extension)'}' files; supported: {known}"
        )
    return table[ext]


def read(path: str | os.PathLike, *, allow_empty: bool = False, xyz_only: bool = False) -> PointCloud:
    """Read a point cloud file.

    Parameters
    ----------
    path : str or PathLike
        File to read; the format is chosen from the extension.
    allow_empty : bool
        Accept a file with zero points (otherwise :class:`InvalidPointCloud`).
    xyz_only : bool
        Coordinates only, no attributes.  For LAS/LAZ this is the fast path
        (memory-mapped LAS; LAZ decodes only the X, Y, Z layers on all cores).

    Returns
    -------
    PointCloud
        Local float64 coordinates with the file's offset; attributes present in the
        file ("intensity", "rgb", "classification", ... and any extra fields).
    """
    p = Path(path)
    kind = _kind(p, READ_FORMATS, "read")
    p = check_input(p)
    if kind == "las":
        from pcrecon.io import las as mod
    elif kind == "e57":
        from pcrecon.io import e57 as mod
    elif kind == "ply":
        from pcrecon.io import ply as mod
    elif kind == "pcd":
        from pcrecon.io import pcd as mod
    else:
        from pcrecon.io import text as mod
    if xyz_only and hasattr(mod, "read_xyz"):
        cloud = mod.read_xyz(p)
    else:
        cloud = mod.read(p)
        if xyz_only and cloud.attributes:
            cloud = PointCloud(cloud.xyz, cloud.offset, {}, cloud.crs, cloud.source)
    if len(cloud) == 0 and not allow_empty:
        raise InvalidPointCloud(f"{p}: the file holds no points")
    if kind != "las" and len(cloud):
        # (LAS: its integers times the checked scale, sampled by validate.las_header)
        from pcrecon.io.validate import check_coordinate_range

        check_coordinate_range(p, cloud)
    return cloud


def scan_stations(path: str | os.PathLike, cloud: PointCloud | None = None):
    """(k, 3) scanner positions stored in a scan file, global metres, or None.

    E57: each scan's pose (station ``i`` saw the points with ``scan_index == i``); PCD:
    the VIEWPOINT (PCL's default ``0 0 0 1 0 0 0`` only when the points show a scanner
    stood at the origin, :func:`pcrecon.io.pcd.stations`).  None for the other formats,
    which store no stations, and for a file whose header holds none;
    :class:`CorruptFile` for a file whose poses cannot be read.  ``cloud``: the file's
    points already read (a PCD's default viewpoint is then tested without reading it
    again).  Most callers want :func:`read_scan`, the cloud with its stations.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".e57":
        from pcrecon.io import e57

        return e57.stations(check_input(p))
    if ext == ".pcd":
        from pcrecon.io import pcd

        return pcd.stations(check_input(p), cloud)
    return None


def read_scan(scan, stations=None, *, station_index=None, xyz_only: bool = False):
    """A :class:`pcrecon.io.scan.Scan`: the cloud, its stations and the station of each point.

    See :func:`pcrecon.io.scan.read_scan`.
    """
    from pcrecon.io.scan import read_scan as _read_scan

    return _read_scan(scan, stations, station_index=station_index, xyz_only=xyz_only)


def write(path: str | os.PathLike, cloud: PointCloud, **options) -> Path:
    """Write ``cloud`` atomically as LAS/LAZ or PLY (chosen from the extension).

    Returns the path written.  Options are passed to the format's writer
    (e.g. ``scale`` for LAS, ``binary`` for PLY).
    """
    p = Path(path)
    kind = _kind(p, WRITE_FORMATS, "write")
    if kind == "las":
        from pcrecon.io import las as mod
    else:
        from pcrecon.io import ply as mod
    mod.write(p, cloud, **options)
    return p


def iter_chunks(path: str | os.PathLike, chunk_size: int = 2_000_000) -> Iterator[PointCloud]:
    """Iterate over a file in chunks of at most ``chunk_size`` points.

    LAS/LAZ are streamed (memory bounded by the chunk); other formats are read
    whole and then split, since their libraries offer no streaming.
    """
    p = Path(path)
    kind = _kind(p, READ_FORMATS, "read")
    p = check_input(p)
    if kind == "las":
        from pcrecon.io import las

        yield from las.iter_chunks(p, chunk_size)
        return
    cloud = read(p)
    for start in range(0, len(cloud), chunk_size):
        yield cloud.subset(slice(start, start + chunk_size))

