"""Rectangles along vertical lines and cuboids by extrusion."""

import numpy as np
import pytest

from pcrecon.manhattan.primitives import extrude, polygon_to_rectangles


def _area(poly):
    x, y = np.asarray(poly, float).T
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def test_a_rectangle_stays_one_rectangle():
    assert polygon_to_rectangles([(0, 0), (4, 0), (4, 3), (0, 3)]) == [(0, 4, 0, 3)]


def test_l_shape_splits_into_two_rectangles_along_its_vertical_line():
    rects = polygon_to_rectangles([(0, 0), (6, 0), (6, 2), (2, 2), (2, 5), (0, 5)])
    assert rects == [(0, 2, 0, 5), (2, 6, 0, 2)]


def test_staircase_rectangles_tile_the_polygon_exactly():
    # a 5-step stair profile (u along the run, v up), interior above the steps
    pts = [(0.0, 0.0)]
    for i in range(5):
        pts += [(0.28 * (i + 1), 0.175 * i), (0.28 * (i + 1), 0.175 * (i + 1))]
    pts += [(2.0, 0.875), (2.0, 3.0), (0.0, 3.0)]
    rects = polygon_to_rectangles(pts)
    assert len(rects) == 6
    assert sum((u1 - u0) * (v1 - v0) for u0, u1, v0, v1 in rects) == pytest.approx(_area(pts))
    for u0, u1, v0, v1 in rects:
        assert v1 == pytest.approx(3.0)


def test_a_polygon_with_a_u_notch_gives_two_intervals_in_one_slab():
    # U shape: the middle slab has the bottom part only
    u = [(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)]
    rects = polygon_to_rectangles(u)
    assert sum((a1 - a0) * (b1 - b0) for a0, a1, b0, b1 in rects) == pytest.approx(_area(u))
    assert (1, 2, 0, 1) in rects


@pytest.mark.parametrize("plane,axes", [("XY", (0, 1, 2)), ("YZ", (1, 2, 0)), ("XZ", (0, 2, 1))])
def test_extrusion_puts_the_rectangle_on_the_plane_axes_and_the_extent_on_the_missing_one(plane, axes):
    (c,) = extrude([(1.0, 2.0, 3.0, 4.0)], plane, -5.0, 5.0)
    a, b, m = axes
    assert (c.lo[a], c.hi[a], c.lo[b], c.hi[b], c.lo[m], c.hi[m]) == (1, 2, 3, 4, -5, 5)
    assert c.volume == pytest.approx(10.0)
