"""Line-frame workflow (seed 000): scan file -> 3D edge segments as DXF/JSON/PLY/PNG.

:func:`run_edges` reads the scan, optionally crops it, runs
:func:`pcrecon.edges.pipeline.extract_edges` and writes every output into one
directory atomically (all files appear together or none).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pcrecon.edges.pipeline import EdgeParams, EdgeResult, extract_edges
from pcrecon.io.atomic import owns_outputs
from pcrecon.io import scan_stations as e57_stations  # noqa: F401 (the name this module's callers know)
from pcrecon.progress import Progress, report

OUTPUTS = ("edges.dxf", "edge_points.ply", "segments.json", "edges.png")


@dataclass(frozen=True, eq=False)
class EdgesRun:
    """Result of :func:`run_edges`: the method's result and the files written."""

    result: EdgeResult
    offset: np.ndarray
    files: tuple


@owns_outputs("outdir", ("scan",), OUTPUTS)
def run_edges(
    scan: str | os.PathLike,
    outdir: str | os.PathLike,
    params: EdgeParams = EdgeParams(),
    *,
    stations=None,
    crop: np.ndarray | None = None,
    png: bool = True,
    progress: Progress | None = None,
) -> EdgesRun:
    """Line frame of a scan file, written to ``outdir``.

    Parameters
    ----------
    scan : path
        Any format :func:`pcrecon.io.read` reads.
    outdir : path
        Receives ``edges.dxf``, ``edge_points.ply``, ``segments.json`` and ``edges.png``.
    params : EdgeParams
    stations : (s, 3) float64, path of a stations file, False or None; metres, *global* coordinates
        Scanner positions (the file's ``scan_index`` / ``scan_id``, when present,
        says which station saw each point); None: the file's own (E57 poses, PCD
        VIEWPOINT, :func:`pcrecon.io.read_scan`); False: none.
    crop : (2, 3) float64 or None, metres, *global* coordinates
        Box to keep; its faces are not reported as edges.
    png : bool
        Also render ``edges.png``.
    progress : callable(stage, fraction) or None
    """
    from pcrecon.io.atomic import atomic_dir
    from pcrecon.export.edges import (segments_payload, write_dxf, write_edge_points, write_png,
                                      write_segments_json)
    from pcrecon.io.scan import read_scan

    from pcrecon.limits import check_neighbours

    check_neighbours(params.k, None)
    report(progress, "reading", 0.0)
    # the stations (given, a stations file, E57 poses, PCD VIEWPOINT) and the station of
    # each point (the file's scan_index / scan_id) come with the scan, in its frame
    sc = read_scan(scan, stations)
    cloud = sc.cloud
    check_neighbours(params.k, len(cloud))
    off = np.asarray(cloud.offset, float)
    local_stations = sc.stations
    local_crop = None
    if crop is not None:
        c = np.asarray(crop, float).reshape(2, 3)
        local_crop = c - off
    sidx = sc.indexed_stations()

    def sub(stage: str, f: float) -> None:
        report(progress, stage, 0.05 + 0.85 * f)

    result = extract_edges(np.asarray(cloud.xyz), params, stations=local_stations,
                           scan_index=sidx, crop=local_crop, progress=sub)
    report(progress, "writing", 0.9)
    outdir = Path(outdir)
    pdict = {k: v for k, v in dataclasses.asdict(params).items()}
    payload = segments_payload(result, off, cloud.source, pdict)
    if local_stations is not None:
        payload["stations"] = (local_stations + off).tolist()
    if local_crop is not None:
        payload["crop"] = (local_crop + off).tolist()
    with atomic_dir(outdir) as tmp:
        write_dxf(tmp / "edges.dxf", result.segments, off)
        write_edge_points(tmp / "edge_points.ply", result, off, cloud.crs)
        write_segments_json(tmp / "segments.json", payload)
        if png:
            write_png(tmp / "edges.png", result)
    files = tuple(str(outdir / n) for n in OUTPUTS if png or n != "edges.png")
    report(progress, "done", 1.0)
    return EdgesRun(result, off, files)
