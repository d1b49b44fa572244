"""Partition thickness from the scan's points where the rooms' models do not measure it (issue 18).

Rooms by hand (tests/test_building_walls.py's helpers) and points sampled on the true wall faces
(tests/test_building_far_faces.py's ``_face_points``): A [0,4]x[0,3] and B east of a partition whose
true faces are x = 4.0 and x = 4.0 + t, a doorway at y 1.05..1.95 up to 2.0 m.  Each case is scored
against the true wall: thickness within 1 cm (issue 18's criterion) and the plan IoU of the wall body.
"""

from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import box
from test_building_far_faces import _face_points
from test_building_walls import _wall_between, _x_span, make_room, rect

from pcrecon.building.model import Storey
from pcrecon.building.walls import walls_between_rooms

DOOR = (1.05, 1.95, 2.0)


def _points(t, seed=0):
    """Both true faces of the partition (with the doorway) and A's west wall."""
    rng = np.random.default_rng(seed)
    return np.vstack([_face_points(4.0, 0, 3, 0, 2.6, rng, hole=DOOR), _face_points(4.0 + t, 0, 3, 0, 2.6, rng, hole=DOOR),
                      _face_points(0.0, 0, 3, 0, 2.6, rng)])


def _rooms(b_face_x, t):
    a = make_room(0, rect(0, 0, 4.0, 3), 0.0, 2.6, [("door", 1, 1.05, 1.95, 0.0, 2.0, t + 0.005)])
    b = make_room(1, rect(b_face_x, 0, 8, 3), 0.0, 2.6, [("door", 3, 1.05, 1.95, 0.0, 2.0, t + 0.005)])
    return a, b


def _plan_iou(w, t):
    """Plan IoU of the found partition's body against the true one, 4.0..4.0+t over y 0..3."""
    x0, x1 = _x_span(w)
    ys = sorted(float(y) for y in w.axis[:, 1])
    found, true = box(x0, ys[0], x1, ys[1]), box(4.0, 0.0, 4.0 + t, 3.0)
    return found.intersection(true).area / found.union(true).area


def test_a_partition_whose_far_face_no_model_found_gets_its_thickness_from_the_points():
    # B's model has no face on the partition (its west face not found): A's face pairs with nothing and
    # the wall was given the storey's median partition (here none measured: the 0.2 m default); the far
    # face is in the points, seen from B: the wall is 4.0..4.145, measured
    t = 0.145
    a, b = _rooms(4.0 + t, t)
    b = replace(b, model=replace(b.model, wall_faces=tuple(f for f in b.model.wall_faces if f.id != 3)))
    storeys = [Storey(0, "00", 0.0, 2.6, (0, 1))]
    blind = _wall_between(walls_between_rooms([a, b], storeys), 0, 1)
    assert len(blind) == 1 and abs(blind[0].thickness - t) > 0.01  # not measured without the points
    res = walls_between_rooms([a, b], storeys, points=_points(t))
    w = _wall_between(res, 0, 1)
    assert len(w) == 1 and w[0].thickness_source == "two faces"
    assert w[0].thickness == pytest.approx(t, abs=0.01)
    assert _plan_iou(w[0], t) >= 0.95
    assert any("behind them in the points" in n for n in res.notes)


def test_a_face_fitted_off_its_points_is_moved_onto_them_and_the_thickness_follows():
    # B's model face lies 2.5 cm behind its true surface (a long corridor face fitted a fraction of a
    # degree turned is that far off at one room): the two faces measure 0.145 m for a 0.12 m partition;
    # B's own points on the face put it back: 0.12 within 1 cm
    t = 0.12
    a, b = _rooms(4.0 + t + 0.025, t)
    storeys = [Storey(0, "00", 0.0, 2.6, (0, 1))]
    blind = _wall_between(walls_between_rooms([a, b], storeys), 0, 1)
    assert len(blind) == 1 and blind[0].thickness == pytest.approx(t + 0.025, abs=1e-6)
    res = walls_between_rooms([a, b], storeys, points=_points(t))
    w = _wall_between(res, 0, 1)
    assert len(w) == 1 and w[0].thickness_source == "two faces"
    assert w[0].thickness == pytest.approx(t, abs=0.01)
    assert _x_span(w[0]) == pytest.approx((4.0, 4.0 + t), abs=0.01)
    assert _plan_iou(w[0], t) >= 0.90
    # a face within 5 mm of its points is left as fitted (no churn of measured walls)
    a2, b2 = _rooms(4.0 + t + 0.003, t)
    w2 = _wall_between(walls_between_rooms([a2, b2], storeys, points=_points(t)), 0, 1)
    assert len(w2) == 1 and w2[0].thickness == pytest.approx(t + 0.003, abs=1e-6)


def test_a_face_on_a_bookcase_front_is_moved_onto_the_wall_face_seen_above_it():
    # B's model took the front of a 2.0 m high bookcase standing against the partition (0.37 m deep with its
    # gap) for its west face: the pair measures 0.49 m for a 0.12 m partition.  Under B's ceiling the front
    # has no points and the partition's face is seen above the bookcase: the wall is 4.0..4.12
    t, front = 0.12, 0.37
    a = make_room(0, rect(0, 0, 4.0, 3), 0.0, 2.6)
    b = make_room(1, rect(4.0 + t + front, 0, 8, 3), 0.0, 2.6)
    storeys = [Storey(0, "00", 0.0, 2.6, (0, 1))]
    blind = _wall_between(walls_between_rooms([a, b], storeys), 0, 1)
    assert len(blind) == 1 and blind[0].thickness == pytest.approx(t + front, abs=1e-6)
    rng = np.random.default_rng(2)
    pts = np.vstack([_face_points(4.0, 0, 3, 0, 2.6, rng), _face_points(4.0 + t + front, 0, 3, 0, 2.0, rng),
                     _face_points(4.0 + t, 0, 3, 2.0, 2.6, rng), _face_points(0.0, 0, 3, 0, 2.6, rng)])
    res = walls_between_rooms([a, b], storeys, points=pts)
    w = _wall_between(res, 0, 1)
    assert len(w) == 1 and w[0].thickness == pytest.approx(t, abs=0.01)
    assert _x_span(w[0]) == pytest.approx((4.0, 4.0 + t), abs=0.01)
    assert _plan_iou(w[0], t) >= 0.90
    assert any("furniture" in n for n in res.notes)
