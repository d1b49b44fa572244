"""Scaffold rows recognised by their standards (pcrecon.scaffold.planes.standards_in)."""

from __future__ import annotations

import numpy as np

from pcrecon.scaffold.planes import standards_in


def _column(u, z0, z1, rng, step=0.03):
    z = np.arange(z0, z1, step)
    return np.column_stack([u + rng.normal(0, 0.01, len(z)), rng.normal(0, 0.01, len(z)), z])


def _ledgers(levels, u1, rng):
    u = np.arange(0.0, u1, 0.03)
    return np.vstack([np.column_stack([u, np.zeros_like(u), np.full_like(u, z)]) for z in levels])


def test_standards_hidden_at_the_bottom_still_count():
    """Four standards 0.2-6.0 m of a row, seen only above 3.2 m (a van in front hides the
    lower lifts: independent scaffold seed 12): a row, not a wall's clutter."""
    rng = np.random.default_rng(1)
    pts = np.vstack([_column(u, 3.2, 6.0, rng) for u in (0.0, 2.1, 4.0, 6.2)]
                    + [_column(u, 0.2, 0.5, rng) for u in (0.0, 2.1)]  # feet seen under the van
                    + [_ledgers([2.0, 4.0, 4.5, 5.0], 6.2, rng)])
    assert standards_in(pts) == 4
    # the old rule alone (cover >= 60 % of the height) misses them
    assert standards_in(pts, min_run=1e9) == 0


def test_window_frames_are_no_standards():
    """Window frames 1.4 m high in a 4.4 m plane of sills and bands: no column spans a lift
    (the run rule adds nothing a frame can reach)."""
    rng = np.random.default_rng(2)
    cols = [_column(u, z, z + 1.4, rng) for u in (0.5, 1.7, 3.5, 4.7) for z in (0.9,)]
    sills = _ledgers([0.9, 2.3, 3.9, 5.3], 5.0, rng)
    top = _column(0.0, 5.9, 6.0, rng)
    assert standards_in(np.vstack(cols + [sills, top])) == 0


def test_door_frames_from_the_ground_are_no_standards():
    """Shop-door frames 2.4 m high (a lift's height and more) in a 6 m plane stop below its
    top: not standards seen from the top down (NUIST street facade: a false row before)."""
    rng = np.random.default_rng(3)
    frames = [_column(u, 0.0, 2.4, rng) for u in (0.5, 1.6, 3.0, 4.1)]
    bands = _ledgers([2.4, 3.0, 5.9], 5.0, rng)
    assert standards_in(np.vstack(frames + [bands])) == 0
    # the same columns moved to the plane's top are standards with their feet hidden
    moved = [f + [0, 0, 3.6] for f in frames]
    assert standards_in(np.vstack(moved + [_ledgers([0.0, 0.3], 5.0, rng)])) == 4
