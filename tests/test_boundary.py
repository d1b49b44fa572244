"""Boundary line modelling: tracing, Douglas-Peucker, grouping, Manhattan lines."""

import numpy as np
import pytest

from pcrecon.manhattan import boundary as bnd


def _outline_points(poly, n, rng, noise=0.002):
    """Points sampled along a closed polygon's edges (a wall seen edge-on) and inside it."""
    poly = np.asarray(poly, float)
    q = np.roll(poly, -1, axis=0)
    lens = np.linalg.norm(q - poly, axis=1)
    k = rng.multinomial(n, lens / lens.sum())
    out = []
    for a, b, m in zip(poly, q, k):
        t = rng.random(m)[:, None]
        p = a + t * (b - a)
        d = (b - a) / np.linalg.norm(b - a)
        p += np.c_[-d[1], d[0]] * rng.normal(0, noise, (m, 1))
        out.append(p)
    return np.vstack(out)


def _raster(poly, grid, origin, shape):
    from matplotlib.path import Path

    jj, ii = np.mgrid[0:shape[0], 0:shape[1]]
    c = np.c_[origin[0] + (ii.ravel() + 0.5) * grid, origin[1] + (jj.ravel() + 0.5) * grid]
    return Path(poly).contains_points(c).reshape(shape)


L_SHAPE = [(0, 0), (6, 0), (6, 2), (2, 2), (2, 5), (0, 5)]


def test_douglas_peucker_keeps_the_corners_of_a_square():
    t = np.linspace(0, 1, 50, endpoint=False)
    sq = np.vstack([np.c_[t, 0 * t], np.c_[1 + 0 * t, t], np.c_[1 - t, 1 + 0 * t], np.c_[0 * t, 1 - t]])
    v = bnd.douglas_peucker(sq, 0.01)
    assert {tuple(sq[i]) for i in v} == {(0, 0), (1, 0), (1, 1), (0, 1)}


def test_l_shaped_outline_gives_six_lines_at_the_original_point_positions():
    rng = np.random.default_rng(0)
    grid = 0.02
    origin = np.array([-0.2, -0.2])
    img = _raster(L_SHAPE, grid, origin, (280, 330))
    pts = _outline_points(L_SHAPE, 60000, rng)
    boundary, lines = bnd.model_boundary(img, origin, grid, pts, dp_threshold=0.06, sigma=0.002,
                                         merge_tol=0.04, min_depth=0.15)
    poly = bnd.clean_polygon(bnd.corners(lines))
    assert len(poly) == 6
    found = sorted(map(tuple, np.round(poly, 6)))
    expected = sorted(L_SHAPE)
    # pixels locate a line to a grid cell; the original points locate it to the noise
    assert np.abs(np.array(found) - np.array(expected, float)).max() < 0.002


def test_occluded_stair_riser_traced_as_a_slope_becomes_a_step_in_front_of_the_nosing():
    # boundary: tread at v=0 up to u=0.20 (the rest of it hidden), slope up to the
    # next nosing at (0.28, 0.175), next tread at v=0.175
    a = bnd.Line(False, 0.0, -1.0, 0.20, 100, span=(-1.0, 0.20))
    d = bnd.Line(True, float("nan"), 0, 0, 0, True, (0.20, 0.0), (0.28, 0.175))
    b = bnd.Line(False, 0.175, 0.28, 1.0, 100, span=(0.28, 1.0))
    # close the outline far away so the polygon is valid and interior is above the steps
    c = bnd.Line(True, 1.0, 0.175, 3.0, 100)
    top = bnd.Line(False, 3.0, 1.0, -1.0, 100)
    left = bnd.Line(True, -1.0, 3.0, 0.0, 100)
    out = bnd.resolve_diagonals([a, d, b, c, top, left])
    steps = [ln for ln in out if ln.vertical and 0 < ln.rho < 1]
    assert len(steps) == 1 and steps[0].rho == pytest.approx(0.28)
    assert not any(ln.diagonal for ln in out)


def test_shallow_notch_is_removed_but_a_stair_step_is_kept():
    lines = [bnd.Line(False, 0.0, 0, 1, 10), bnd.Line(True, 1.0, 0, 0.08, 10),
             bnd.Line(False, 0.08, 1, 1.2, 10), bnd.Line(True, 1.2, 0.08, 0, 10),
             bnd.Line(False, 0.0, 1.2, 3, 10), bnd.Line(True, 3.0, 0, 2, 10),
             bnd.Line(False, 2.0, 3, 0, 10), bnd.Line(True, 0.0, 2, 0, 10)]
    out = bnd.merge_collinear(bnd.remove_excursions(lines, 0.15, 0.02), 0.02)
    assert len(bnd.clean_polygon(bnd.corners(out))) == 4
    step = [bnd.Line(False, 0.0, 0, 1, 10), bnd.Line(True, 1.0, 0, 0.175, 10),
            bnd.Line(False, 0.175, 1, 3, 10), bnd.Line(True, 3.0, 0.175, 2, 10),
            bnd.Line(False, 2.0, 3, 0, 10), bnd.Line(True, 0.0, 2, 0, 10)]
    assert len(bnd.remove_excursions(step, 0.15, 0.02)) == 6


def test_consecutive_collinear_lines_are_merged_and_a_lost_step_is_reinserted():
    lines = [bnd.Line(False, 0.0, 0, 1, 10), bnd.Line(False, 0.01, 1, 3, 30), bnd.Line(True, 3.0, 0, 2, 10),
             bnd.Line(False, 2.0, 3, 0, 10), bnd.Line(True, 0.0, 2, 0, 10)]
    out = bnd.merge_collinear(lines, 0.02)
    assert len(out) == 4
    assert out[0].rho == pytest.approx(0.0075)
    stepped = [bnd.Line(False, 0.0, 0, 1, 10), bnd.Line(False, 0.5, 1, 3, 30), bnd.Line(True, 3.0, 0.5, 2, 10),
               bnd.Line(False, 2.0, 3, 0, 10), bnd.Line(True, 0.0, 2, 0, 10)]
    assert len(bnd.merge_collinear(stepped, 0.02)) == 6


def _stair_section(risers=12, rise=0.175, going=0.28):
    """Side view of a stairway: floor, ``risers`` steps, the upper landing, the ceiling."""
    poly = [(-1.5, 0.0), (0.0, 0.0)]
    for i in range(1, risers + 1):
        u = going * (i - 1)
        poly += [(u, rise * i), (u + going, rise * i)] if i < risers else [(u, rise * i), (4.8, rise * i)]
    return poly + [(4.8, 4.8), (-1.5, 4.8)]


@pytest.mark.parametrize("grid", [0.026, 0.0265, 0.039])
def test_every_stair_tread_is_a_line_whatever_the_grid(grid):
    # A chord from one tread's nosing to the back of the next lies within the Douglas-Peucker
    # threshold (half the smallest element) of the corners between them by less than a pixel of
    # quantisation: which treads survived depended on the grid, i.e. on the scan's spacing
    # (stairway sample: 13 treads at seed 0, 11 at seed 1, 10 thinned by half).  Without the step
    # test of douglas_peucker this loses 1-3 treads at each of these grids.
    poly = _stair_section()
    treads = sorted({round(v, 4) for _, v in poly if 0 < v < 3})
    origin = np.array([-1.6, -0.1])
    pts = _outline_points(poly, 200000, np.random.default_rng(1))
    for off in np.linspace(0, grid, 4, endpoint=False):  # where the pixel edges fall
        o = origin + off
        img = _raster(poly, grid, o, (int(5.0 / grid), int(6.5 / grid)))
        _, lines = bnd.model_boundary(img, o, grid, pts, dp_threshold=0.075, sigma=0.002, merge_tol=0.05,
                                      min_depth=0.1485)
        found = sorted(round(ln.rho, 3) for ln in lines if not ln.vertical and 0 < ln.rho < 3)
        assert len(found) == len(treads), (off, found)
        assert np.abs(np.array(found) - treads).max() < 0.005


def test_a_gentle_straight_slope_is_not_split_into_steps():
    # a ramp rising 0.3 m over 1.5 m (11 degrees) traced on a 2.5 cm grid: within a pixel of
    # its chord everywhere, so the step test adds no corner
    grid = 0.025
    poly = [(0, 0), (1.0, 0), (2.5, 0.3), (4.0, 0.3), (4.0, 3.0), (0, 3.0)]
    origin = np.array([-0.1, -0.1])
    img = _raster(poly, grid, origin, (int(3.3 / grid), int(4.3 / grid)))
    b = bnd.trace_boundary(img, origin, grid)
    assert len(bnd.douglas_peucker(b, 0.075, 0.15 - grid, grid)) == len(bnd.douglas_peucker(b, 0.075))
