"""Scanner stations: where the scanner stood, from a scan file or a stations file.

Every method that uses stations (build's floor/ceiling decision, deviation's facing
faces and rays, edges) resolves the same ``stations`` argument here:
``None`` the scan's own (E57 scan poses, PCD VIEWPOINT), ``False`` none, a path a stations file,
or an array.  Positions are in the scan's global frame (metres); :func:`pcrecon.io.read_scan`
gives them with the cloud, in its frame.  :func:`seen_from` tells whether a cloud is one
scan taken from a given point (how a PCD's default VIEWPOINT is judged).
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


#: direction bins of :func:`seen_from`, degrees: about the angular step of a coarse
#: terrestrial scan (0.5-1 deg), so a bin holds a few returns of one surface
SEEN_BIN_DEG = 1.0
#: a point lies behind its bin's nearest return when farther by this share of that range
#: plus :data:`SEEN_BEHIND_M` (range noise, mixed pixels at a depth jump stay in front)
SEEN_BEHIND_SHARE = 0.10
SEEN_BEHIND_M = 0.10
#: plan sectors around the viewpoint (a terrestrial scanner sees all around itself)
SEEN_SECTORS = 8
#: points :func:`seen_from` looks at (a deterministic stride sample of larger clouds)
SEEN_SAMPLE = 400_000


def seen_from(xyz: np.ndarray, origin: np.ndarray) -> tuple[float, float]:
    """How well the points look like one scan taken from ``origin``: (behind share, thinnest sector).

    A scanner records the first surface along each ray, so in a single scan seen from
    its own station almost no point lies behind another in the same direction; a
    cloud merged from several stations (or seen from a place where no scanner stood)
    has points hidden behind walls and furniture from there.  The directions from
    ``origin`` are binned (:data:`SEEN_BIN_DEG` in azimuth and elevation); a point is
    *behind* when its range exceeds its bin's nearest by :data:`SEEN_BEHIND_SHARE`
    of it plus :data:`SEEN_BEHIND_M`.

    Measured on real scans (issue 20): PCL's room_scan1/2 seen from their origin
    0.3 % / 0.2 % behind; the same seen from 3 m away 9.9 %; the two merged 16 %;
    the first station alone of the synthetic samples 0.2-0.8 %, all stations merged
    5.8-38 % (held-out numbers: BENCHMARKS.md, issue 20; ``bench/viewpoint_stations.py``).

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    origin : (3,) float64, the candidate viewpoint (same frame)

    Returns
    -------
    behind : float in [0, 1], the share of points behind their bin's nearest return
    sector : float in [0, 1], the smallest share of the points in one of
        :data:`SEEN_SECTORS` plan sectors around ``origin`` (1 / SEEN_SECTORS when
        the points surround it evenly, 0 when the origin lies outside them)
    """
    P = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    P = P[:: max(1, len(P) // SEEN_SAMPLE)]
    d = P - np.asarray(origin, dtype=np.float64).reshape(3)
    r = np.linalg.norm(d, axis=1)
    d, r = d[r > 1e-9], r[r > 1e-9]
    if not len(r):
        return 1.0, 0.0
    n_az, n_el = int(round(360 / SEEN_BIN_DEG)), int(round(180 / SEEN_BIN_DEG))
    az = (np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi)
    el = (np.arcsin(np.clip(d[:, 2] / r, -1.0, 1.0)) + np.pi / 2) / np.pi
    ia = np.minimum((az * n_az).astype(np.int64), n_az - 1)
    key = ia * n_el + np.minimum((el * n_el).astype(np.int64), n_el - 1)
    nearest = np.full(n_az * n_el, np.inf)
    np.minimum.at(nearest, key, r)
    behind = float(np.mean(r > nearest[key] * (1 + SEEN_BEHIND_SHARE) + SEEN_BEHIND_M))
    sectors = np.bincount(ia * SEEN_SECTORS // n_az, minlength=SEEN_SECTORS)
    return behind, float(sectors.min() / len(r))
