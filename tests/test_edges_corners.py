"""Short edges between the corners of longer ones: a window reveal's depth on a generated office."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.edges.corners import join_corners
from pcrecon.edges.evaluate import covered_fraction
from pcrecon.synth.edges import box_union_edges

from edge_offices import office_edges


def _matched(a: np.ndarray, b: np.ndarray, tol: float = 0.05) -> bool:
    """The scoring's match: half of each within ``tol`` of the other."""
    return covered_fraction(a, b, tol) >= 0.5 and covered_fraction(b, a, tol) >= 0.5


@pytest.fixture(scope="module")
def office0():
    return office_edges(0)  # walls 0.30 m thick: every reveal is 0.30 m deep


def _depth_edges(sc, edges):
    """Edges across a wall's thickness: shorter than 0.5 m, along x or y, inside a wall."""
    L, W = sc.room[1, 0], sc.room[1, 1]
    out = []
    for e in edges:
        d = np.abs(e[1] - e[0])
        mid = e.mean(axis=0)
        in_wall = mid[1] < 0 or mid[1] > W or mid[0] < 0 or mid[0] > L
        if d.max() < 0.5 and d[2] < 1e-6 and in_wall:
            out.append(e)
    return out


def test_the_reveal_depth_edges_an_office_scan_shows_are_found(office0):
    sc, gt, res = office0
    truth = _depth_edges(sc, gt)
    assert len(truth) >= 3  # the window's sill and head depth, the door head's
    segs = res.segment_array()
    found = [g for g in truth if any(_matched(s, g) for s in segs)]
    assert len(found) == len(truth), (len(found), len(truth))


def test_every_joined_edge_lies_on_an_edge_of_the_boxes(office0):
    sc, _, res = office0
    boxes = box_union_edges(sc.boxes)
    joined = [np.array([s.p0, s.p1]) for s in res.segments if s.cluster == -1]
    assert joined
    for j in joined:  # on a real crease (the truth may leave it out as seen too thinly)
        assert any(covered_fraction(j, e, 0.05) >= 0.9 for e in boxes), j


def test_every_segment_lies_on_an_edge_of_the_boxes(office0):
    # main left 4 lines 10-15 cm off the room's corners (on the ceiling, on a wall) whose
    # evidence window was empty or whose face ran on under the corner's candidates
    sc, _, res = office0
    boxes = box_union_edges(np.concatenate([sc.boxes, sc.outside]))
    for s in res.segment_array():
        assert any(covered_fraction(s, e, 0.05) >= 0.5 for e in boxes), s.round(2).tolist()


def test_no_edge_is_joined_without_stations_or_across_a_flat_face():
    # two parallel 1 m creases 0.35 m apart on a flat, densely sampled floor: the line
    # between their ends crosses the floor (points on both sides), no face ends there
    g = np.arange(-0.5, 1.5, 0.03)
    x, y = np.meshgrid(g, g)
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    normals = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    planar = np.ones(len(pts), bool)
    from pcrecon.edges.lines import Segment

    segs = [Segment(np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 40, 0.0, 0, "horizontal", True),
            Segment(np.array([0.0, 0.35, 0.0]), np.array([1.0, 0.35, 0.0]), 40, 0.0, 1, "horizontal", True)]
    st = np.array([[0.5, 0.2, 1.5]])
    out = join_corners(segs, pts, normals, planar, np.eye(3), 0.03, tol=0.03, min_length=0.3, stations=st)
    assert len(out) == 2
    # the same floor ending at y = 0.35 beyond x = 0 (an L-shaped step): the join at x = 0 is
    # where the floor ends and is found; without stations nothing is joined
    keep = ~((pts[:, 0] < -0.01) & (pts[:, 1] > -0.01))
    out = join_corners(segs, pts[keep], normals[keep], planar[keep], np.eye(3), 0.03, tol=0.03,
                       min_length=0.3, stations=st)
    assert len(out) == 3
    h = np.array([out[2].p0, out[2].p1])
    assert _matched(h, np.array([[0.0, 0.0, 0.0], [0.0, 0.35, 0.0]]), 0.02)
    assert len(join_corners(segs, pts[keep], normals[keep], planar[keep], np.eye(3), 0.03, tol=0.03,
                            min_length=0.3, stations=None)) == 2
