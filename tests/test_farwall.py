"""The wall of a sparse far end is where the rays end (pcrecon.manhattan.farwall, issue 17).

Scans made here by a minimal ray caster (first hit of each ray among axis-aligned
rectangles), independent of pcrecon.synth: a room from x = -3 m, its end either a wall
8 m from the station (sampled at 1-2 degree steps: 15-30 cm apart, as the real PCL
scans' far ends) or open onto an outside whose ground lies 1 m lower and whose
facade (which stops rays too) stands at x = 12 m.
"""

import numpy as np
import pytest

from pcrecon.geometry.sight import sight_counts
from pcrecon.manhattan.farwall import wall_beyond

Y, Z = (-2.0, 2.0), (-1.5, 1.3)  # the room's width and floor/ceiling around the station


def _rect(axis, pos, lo, hi):
    # axis-aligned rectangle coord[axis] = pos, the other axes within lo..hi (3-vectors)
    lo, hi = np.array(lo, float), np.array(hi, float)
    lo[axis] = hi[axis] = pos
    return axis, pos, lo, hi


def _cast(rects, step_deg, seed=0):
    rng = np.random.default_rng(seed)
    az = np.deg2rad(np.arange(-180, 180, step_deg))
    el = np.deg2rad(np.arange(-80, 80, step_deg))
    A, E = np.meshgrid(az, el)
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1).reshape(-1, 3)
    best = np.full(len(d), np.inf)
    for axis, pos, lo, hi in rects:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = pos / d[:, axis]
            q = t[:, None] * d
        ok = (t > 0) & np.all((q >= lo - 1e-9) & (q <= hi + 1e-9), axis=1)
        best = np.where(ok & (t < best), t, best)
    hit = np.isfinite(best)
    return best[hit, None] * d[hit] + rng.normal(0, 0.005, (hit.sum(), 3))


def _room(end):
    x0 = -3.0
    r = [_rect(2, Z[0], (x0, Y[0], 0), (end, Y[1], 0)), _rect(2, Z[1], (x0, Y[0], 0), (end, Y[1], 0)),
         _rect(1, Y[0], (x0, 0, Z[0]), (end, 0, Z[1])), _rect(1, Y[1], (x0, 0, Z[0]), (end, 0, Z[1])),
         _rect(0, x0, (0, Y[0], Z[0]), (0, Y[1], Z[1]))]
    return r


@pytest.mark.parametrize("step", [1.0, 2.0])
def test_a_sparse_end_wall_8_m_away_is_found_where_the_rays_end(step):
    P = _cast(_room(8.0) + [_rect(0, 8.0, (0, Y[0], Z[0]), (0, Y[1], Z[1]))], step)
    # the footprint of the sparse ceiling ended at 4.5 m: the wall is searched beyond it
    x = wall_beyond(P, np.zeros((1, 3)), 0, "max", 4.5, Y, Z, inset=0.5)
    assert x is not None and abs(x - 8.0) < 0.02
    # a face at the footprint's edge lets the rays through to the wall
    c = np.array([[4.5, Y[1], Z[0]], [4.5, Y[0], Z[0]], [4.5, Y[0], Z[1]], [4.5, Y[1], Z[1]]])
    hits, _, beyond = sight_counts(P, np.zeros(3), c, np.array([-1.0, 0, 0]), 0.05, 0.15, 0.05)
    assert hits == 0 and beyond > 100


def test_an_end_open_onto_the_outside_has_no_wall_even_where_the_outside_stops_the_rays():
    # the room ends at x = 6 without a wall: beyond it the ground 1 m below the floor and a
    # facade at x = 12 (it stops every ray, but no ceiling of the room reaches it)
    outside = [_rect(2, Z[0] - 1.0, (6.0, -20, 0), (12.0, 20, 0)), _rect(0, 12.0, (0, -20, Z[0] - 1.0), (0, 20, 6.0))]
    P = _cast(_room(6.0) + outside, 1.0)
    assert wall_beyond(P, np.zeros((1, 3)), 0, "max", 5.9, Y, Z, inset=0.5) is None


def test_without_stations_no_far_wall_is_guessed():
    P = _cast(_room(8.0) + [_rect(0, 8.0, (0, Y[0], Z[0]), (0, Y[1], Z[1]))], 2.0)
    assert wall_beyond(P, None, 0, "max", 4.5, Y, Z, inset=0.5) is None
