"""A reveal's depth edge where the jamb's rows next to the head are crease candidates
(edges.corners.JOIN_EDGE_FACE_COS), on generated office 12 (walls 0.33 m thick)."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.edges.evaluate import covered_fraction
from pcrecon.synth.edges import box_union_edges

from edge_offices import office_edges


def _matched(a: np.ndarray, b: np.ndarray, tol: float = 0.05) -> bool:
    """The scoring's match: half of each within ``tol`` of the other."""
    return covered_fraction(a, b, tol) >= 0.5 and covered_fraction(b, a, tol) >= 0.5


@pytest.fixture(scope="module")
def office12():
    return office_edges(12)


def test_the_head_depth_edge_of_the_first_window_is_found(office12):
    # the first window's jamb (x = 0.627, facing +x) meets its head (z = 2.051) across the
    # wall (y 5.92-6.25); the head is seen at 82-85 degrees, and the jamb's voxels within
    # 2-3 voxels of it are crease candidates: main counted 4 bins of jamb points of the 4.4
    # the join needs and left the edge out
    sc, gt, res = office12
    W = sc.room[1, 1]
    truth = [g for g in gt if abs(g[0, 0] - 0.627) < 0.01 and abs(g[0, 2] - 2.051) < 0.01
             and abs(g[1, 1] - g[0, 1]) > 0.25]
    assert len(truth) == 1 and truth[0][:, 1].min() >= W - 0.01  # the truth has it, in the wall
    hits = [s for s in res.segment_array() if _matched(s, truth[0])]
    assert hits
    # placed on the crease: within 2 cm of the jamb and the head
    s = hits[0]
    assert np.all(np.abs(s[:, 0] - 0.627) < 0.02) and np.all(np.abs(s[:, 2] - 2.051) < 0.02)


def test_every_joined_edge_lies_on_an_edge_of_the_boxes(office12):
    # more face evidence must not draw joins across flat faces or through free space
    sc, _, res = office12
    boxes = box_union_edges(sc.boxes)
    joined = [np.array([s.p0, s.p1]) for s in res.segments if s.cluster == -1]
    assert joined
    for j in joined:
        assert any(covered_fraction(j, e, 0.05) >= 0.9 for e in boxes), j.round(3).tolist()
