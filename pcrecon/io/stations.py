"""Scanner stations: where the scanner stood, from a scan file or a stations file.

Every method that uses stations (build's floor/ceiling decision, deviation's facing
faces and rays, edges) resolves the same ``stations`` argument here:
``None`` the scan's own (E57 scan poses, PCD VIEWPOINT), ``False`` none, a path a stations file,
or an array.  Positions are in the scan's global frame (metres).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pcrecon.errors import InputFileNotFound, InvalidParameter


def read_stations(path: str | os.PathLike) -> np.ndarray:
    """Scanner positions from a text file: one station per line, ``x y z`` (or ``x,y,z``), metres.

    Coordinates are in the scan's frame (the same global coordinates as the scan file);
    ``#`` starts a comment.  A JSON file holding ``[[x, y, z], ...]`` (or
    ``{"stations": [...]}``) is read too.  Line ``i`` is station ``i`` of a scan whose
    points carry a ``scan_index`` attribute.

    Returns
    -------
    (k, 3) float64
    """
    import json

    p = Path(path)
    if not p.is_file():
        raise InputFileNotFound(f"{p}: stations file not found")
    text = p.read_text(errors="replace")
    rows = None
    if text.lstrip().startswith(("[", "{")):
        try:
            obj = json.loads(text)
            rows = obj["stations"] if isinstance(obj, dict) else obj
        except (ValueError, KeyError, TypeError):
            rows = None
    else:
        rows = []
        for line in text.splitlines():
            line = line.split("#", 1)[0].replace(",", " ").split()
            if line:
                rows.append(line)
    try:
        st = np.asarray(rows, dtype=np.float64)
    except (ValueError, TypeError):
        st = np.zeros((0, 0))
    if st.ndim != 2 or st.shape[1] != 3 or not len(st) or not np.isfinite(st).all():
        raise InvalidParameter(f"{p}: expected one scanner station per line as 'x y z' (finite metres)")
    return st


def resolve_stations(stations, scan=None, *, cloud=None) -> np.ndarray | None:
    """(k, 3) float64 global scanner positions, or None when there are none.

    ``stations``: None (the scan file's own, :func:`pcrecon.io.scan_stations`: E57
    poses, PCD VIEWPOINT; an in-memory scan has none), False (ignore any), a path
    (:func:`read_stations`) or an array-like of (k, 3) finite positions.  ``cloud``:
    the scan file's points when already read.  :func:`pcrecon.io.read_scan` gives them
    with the cloud, in its frame.
    """
    if stations is False:
        return None
    if stations is None:
        if isinstance(scan, (str, os.PathLike)):
            from pcrecon.io import scan_stations

            return scan_stations(scan, cloud)
        return None
    if isinstance(stations, (str, os.PathLike)):
        return read_stations(stations)
    st = np.asarray(stations, dtype=np.float64)
    if st.ndim != 2 or st.shape[1] != 3 or not len(st) or not np.isfinite(st).all():
        raise InvalidParameter(f"stations must be a (k, 3) array of finite scanner positions, got shape {st.shape}")
    return st
