"""Which method models a scan: the Manhattan one (walls in one frame) or the any-angle one."""

from __future__ import annotations

import numpy as np


def route(xyz: np.ndarray, offset, crs, overrides: dict, progress=None, stations=None):
    """The any-angle model of the scan, or None when its walls follow one Manhattan frame.

    Called by :func:`pcrecon.manhattan.reconstruct.reconstruct` before anything
    else; on a Manhattan scan it returns None and nothing of the Manhattan run
    changes (its outputs stay byte-identical).
    """
    from pcrecon.anyangle.detect import quick_manhattan, scan_structure

    if quick_manhattan(xyz, int(overrides.get("seed", 0))):  # ~20-50 ms: the Manhattan scans stop here
        return None
    st = scan_structure(xyz, int(overrides.get("seed", 0)))
    if st.manhattan and not _curved(st, int(overrides.get("seed", 0))):
        return None
    from pcrecon.anyangle.reconstruct import reconstruct

    return reconstruct(xyz, st, offset, crs, overrides, progress, stations)


def _curved(st, seed: int) -> bool:
    """Whether a scan whose straight walls follow one frame has a curved wall (a circle the
    Manhattan method cannot model: it goes to the any-angle one)."""
    from pcrecon.anyangle.curved import with_arcs
    from pcrecon.anyangle.outline import wall_lines

    return bool(with_arcs(st, wall_lines(st), seed)[1])
