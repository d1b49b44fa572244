"""A room face on a partition's far side, told by the scan's points (pcrecon.building.face_sheets).

Rooms by hand (tests/test_building_walls.py's helpers) with points sampled on the true wall faces:
two rooms A [0,4]x[0,3] and B [4.12,8]x[0,3], a 0.12 m partition with a doorway.
"""

import numpy as np
import pytest
from test_building_walls import _wall_between, _x_span, make_room, rect

from pcrecon.building.model import Storey
from pcrecon.building.walls import walls_between_rooms

T = 0.12


def _face_points(x, y0, y1, z0, z1, rng, step=0.04, hole=None):
    """Points on the plane x = const over y0..y1, z0..z1 (``hole``: (y0, y1, z1) a doorway left out)."""
    y, z = np.meshgrid(np.arange(y0, y1, step), np.arange(z0, z1, step))
    y, z = y.ravel(), z.ravel()
    if hole is not None:
        keep = ~((y > hole[0]) & (y < hole[1]) & (z < hole[2]))
        y, z = y[keep], z[keep]
    return np.c_[np.full(len(y), x), y, z] + rng.normal(0, 0.003, (len(y), 3))


def _scan(extra=()):
    """Both faces of the partition (a doorway at y 1.05..1.95, 2.0 m high) and A's west wall."""
    rng = np.random.default_rng(0)
    door = (1.05, 1.95, 2.0)
    parts = [_face_points(4.0, 0, 3, 0, 2.6, rng, hole=door), _face_points(4.0 + T, 0, 3, 0, 2.6, rng, hole=door),
             _face_points(0.0, 0, 3, 0, 2.6, rng)] + list(extra)
    return np.vstack(parts)


def _storey():
    return [Storey(0, "00", 0.0, 2.6, (0, 1))]


def test_a_room_face_on_the_partitions_far_face_goes_to_its_own_side_by_the_points():
    # A's model took B's face of the partition (x = 4.12, seen through the doorway) for its east face:
    # the two faces meet back to back, no station tells them apart.  Its own face (x = 4.0) is in the
    # points in front of it: the wall is 4.0..4.12, measured
    a = make_room(0, rect(0, 0, 4.0 + T, 3), 0.0, 2.6)
    b = make_room(1, rect(4.0 + T, 0, 8, 3), 0.0, 2.6)
    blind = _wall_between(walls_between_rooms([a, b], _storey()), 0, 1)
    assert len(blind) == 1 and abs(_x_span(blind[0])[0] - 4.0) > 0.02  # undecided without the points
    res = walls_between_rooms([a, b], _storey(), points=_scan())
    w = _wall_between(res, 0, 1)
    assert len(w) == 1 and w[0].thickness_source == "two faces"
    assert _x_span(w[0]) == pytest.approx((4.0, 4.0 + T), abs=0.02)
    assert any("near face in front of it in the points" in n for n in res.notes)
    # the same with the two rooms' roles swapped (B's face on A's side of the partition)
    a2 = make_room(0, rect(0, 0, 4.0, 3), 0.0, 2.6)
    b2 = make_room(1, rect(4.0, 0, 8, 3), 0.0, 2.6)
    w2 = _wall_between(walls_between_rooms([a2, b2], _storey(), points=_scan()), 0, 1)
    assert len(w2) == 1 and _x_span(w2[0]) == pytest.approx((4.0, 4.0 + T), abs=0.02)


def test_an_unpaired_face_on_the_far_face_is_moved_in_front_and_a_face_behind_furniture_is_kept():
    # B has no model face there (its west face not found): A's face on x = 4.12 pairs with nothing;
    # the points hold A's own face 0.12 m in front of it: the wall is 4.0..4.12, not behind 4.12
    from dataclasses import replace

    a = make_room(0, rect(0, 0, 4.0 + T, 3), 0.0, 2.6)
    b = make_room(1, rect(4.0 + T, 0, 8, 3), 0.0, 2.6)
    b = replace(b, model=replace(b.model, wall_faces=tuple(f for f in b.model.wall_faces if f.id != 3)))
    res = walls_between_rooms([a, b], _storey(), points=_scan())
    w = _wall_between(res, 0, 1)
    assert len(w) == 1 and _x_span(w[0]) == pytest.approx((4.0, 4.0 + T), abs=0.02)
    assert w[0].thickness == pytest.approx(T, abs=0.01) and w[0].thickness_source == "two faces"
    # A's west face (x = 0) with a 0.9 m high cabinet 0.25 m in front of it over 1.5 m: no sheet, kept
    rng = np.random.default_rng(1)
    cabinet = _face_points(0.25, 0.5, 2.0, 0.0, 0.9, rng)
    west = [x for x in walls_between_rooms([a, b], _storey(), points=_scan([cabinet])).walls
            if x.rooms[0] == 0 and abs(x.axis[0, 0] - x.axis[1, 0]) < 1e-6 and x.axis[0, 0] < 1.0]
    assert len(west) == 1 and west[0].axis[0, 0] + 0.5 * west[0].thickness == pytest.approx(0.0, abs=1e-6)


def test_plan_index_built_in_chunks_finds_every_point_of_a_box():
    from pcrecon.building import face_sheets

    rng = np.random.default_rng(3)
    xyz = rng.uniform([-7.3, 2.0, 0.0], [12.1, 9.5, 3.0], (50_000, 3))
    chunk, face_sheets.INDEX_CHUNK = face_sheets.INDEX_CHUNK, 4096  # several chunks
    try:
        ix = face_sheets.PlanIndex(xyz, 0.5)
    finally:
        face_sheets.INDEX_CHUNK = chunk
    assert ix.order.dtype == np.int32 and sorted(ix.order.tolist()) == list(range(len(xyz)))
    got = np.sort(ix.in_box(-1.2, 3.3, 4.9, 6.1))
    # every point whose 0.5 m cell meets the box, and no other
    c = np.floor(xyz[:, :2] / 0.5)
    want = np.flatnonzero((c[:, 0] >= np.floor(-1.2 / 0.5)) & (c[:, 0] <= np.floor(4.9 / 0.5))
                          & (c[:, 1] >= np.floor(3.3 / 0.5)) & (c[:, 1] <= np.floor(6.1 / 0.5)))
    assert np.array_equal(got, want)
