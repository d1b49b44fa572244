"""Openings on sparse walls (issues 22, 17): the wall image's closing fills the gaps between
the wall surface's samples at the wall's measured point spacing (points off the surface, in
the band, by 3x3 as on a dense wall), and a hole too small to be told from the gaps between
the samples of its wall is not reported (the wall is named in ``too_sparse``; a hole that
survives the closing but is still under four spacings is rejected as "wall too sparse"), not
reported as an opening that a re-survey would split, merge or move.

Scenes are ray cast with the helpers of test_openings: one room, one station, a window
of 1.5 x 1.2 m and a 0.3 x 0.3 m hole (or a door) in the south wall; and the real PCL
room_scan2 and room_scan1 (the same room from another station), full and thinned by half.
"""

import numpy as np
import pytest

from pcrecon.manhattan.openings import detect_openings_detailed
from pcrecon.manhattan.openings.image import closing_pixels, resolvable_side
from pcrecon.model import Level
from test_openings import _room_faces, _scan_boxes, _swap_xy, _wall_x

L, W, H, T = 6.0, 4.0, 3.0, 0.2
WINDOW = (3.0, 4.5, 0.9, 2.1)
SMALL = (1.0, 1.3, 1.2, 1.5)


def _room(step_deg, seed=0, noise=0.002, south=(WINDOW, SMALL), extra=()):
    boxes = [((-6, -6, -T), (12, 10, 0.0)), ((-T, -T, H), (L + T, W + T, H + T))]
    boxes += _wall_x(-T, L + T, -T, 0.0, 0.0, H, list(south))
    boxes += _wall_x(-T, L + T, W, W + T, 0.0, H, [])
    boxes += _swap_xy(_wall_x(-T, W + T, -T, 0.0, 0.0, H, []))
    boxes += _swap_xy(_wall_x(-T, W + T, L, L + T, 0.0, H, []))
    boxes += [((-6, -3.2, 0.0), (12, -3.0, 3.0))]  # something seen through the holes
    boxes += list(extra)
    pts = _scan_boxes(boxes, (3.0, 2.0, 1.5), step_deg, np.random.default_rng(seed), noise, max_range=60)
    faces = _room_faces(L, W, H)
    return pts, faces, (Level("floor", 0.0, ()), Level("ceiling", H, ()))


def _sides(o):
    c = np.asarray(o.corners)
    return c[:, 0].min(), c[:, 0].max(), c[:, 2].min(), c[:, 2].max()


def test_closing_and_resolvable_side_follow_the_spacing():
    # an uncapped pixel (two spacings) keeps the 3x3 closing; a 5 cm pixel on a 10 cm wall fills 40 cm runs
    for s in (0.005, 0.01, 0.02, 0.025):
        assert closing_pixels(s, float(np.clip(2 * s, 0.015, 0.05))) == 3
    assert closing_pixels(0.0267, 0.05) == 3  # (just above the cap: rounded, still 3x3)
    assert closing_pixels(0.0707, 0.05) == 7 and closing_pixels(0.10, 0.05) == 9  # runs of 30 and 40 cm
    assert resolvable_side(0.10) == pytest.approx(0.40)


@pytest.mark.parametrize("step_deg", [0.3, 2.0])
def test_the_window_is_found_dense_or_sparse_and_a_small_hole_only_where_the_wall_resolves_it(step_deg):
    pts, faces, levels = _room(step_deg)
    res = detect_openings_detailed(pts, faces, levels)
    south = [o for o in res.openings if o.wall_id == 0]
    win = [o for o in south if abs(0.5 * sum(_sides(o)[:2]) - 3.75) < 0.2]
    assert len(win) == 1 and win[0].kind == "window"
    tol = 0.02 if step_deg < 1 else 0.06  # (sides to about half a spacing where no reveal was seen)
    assert np.allclose(_sides(win[0]), WINDOW, atol=tol), _sides(win[0])
    small = [o for o in south if abs(0.5 * sum(_sides(o)[:2]) - 1.15) < 0.2]
    if step_deg < 1:  # ~1.6 cm spacing: the 0.3 m hole is an opening
        # (seen at 60 degrees from the station, its far jamb hides the edge: ~4 cm)
        assert len(small) == 1 and np.allclose(_sides(small[0]), SMALL, atol=0.05), [_sides(o) for o in small]
        assert 0 not in res.parameters["too_sparse"]
    else:  # ~10 cm spacing: 0.3 m is three samples; the hole is not reported and the wall says why
        assert small == []
        # (the face runs from x = L to 0: s = L - x): no candidate there is accepted
        near = [c for c in res.candidates if c.wall_id == 0 and abs(0.5 * sum(c.s) - (L - 1.15)) < 0.2
                and abs(0.5 * sum(c.t) - 1.35) < 0.2]
        assert not any(c.accepted for c in near)
        assert res.parameters["too_sparse"][0] > 0.3


def _openings_of(model):
    out = []
    for o in model.openings:
        c = np.asarray(o.corners)
        out.append((o.kind, o.wall_id, c.mean(axis=0), o.width, o.height))
    return sorted(out, key=lambda r: (r[1], r[2][0], r[2][1]))


def _lean(cloud, model, s_range, heights):
    # median depth (m, + into the room) of the points on wall 0 over s_range (along the face),
    # per 0.2 m of height above the floor from each of heights
    f = model.wall_faces[0]
    c, n = np.asarray(f.corners), np.asarray(f.normal)
    u = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    X = np.asarray(cloud.xyz, float) - c[0]
    s, h, dr = X @ u, X[:, 2] + c[0, 2] - model.levels[0].elevation, X @ n
    strip = (s > s_range[0]) & (s < s_range[1]) & (dr > -0.15) & (dr < 0.03)
    return np.array([np.median(dr[strip & (h > z) & (h < z + 0.2)]) for z in heights])


@pytest.mark.parametrize("scan", ["room_scan2", "room_scan1"])
def test_real_sparse_wall_keeps_its_openings_when_every_second_point_is_dropped(shared_data, scan):
    # the PCL room (real; two stations): the end wall is sampled at 7 cm (10 cm thinned), its
    # image pixel capped at 5 cm.  With the 3x3 closing room_scan2's thinned wall read as porous
    # and its openings merged and moved.  The wall holds a panel 1.1 m wide (s 1.75-2.85 m on
    # both stations' face) sampled as densely as the wall, leaning back from its surface: the
    # depth grows smoothly with height (no step: no sill, no reveal) to 5-6 cm, beyond the 4 cm
    # surface tolerance; read at the wall's spacing, its top came out a 0.3-0.45 m high
    # "window" at another place per station and per thinning (room_scan1: 0.45 x 0.30 m full,
    # 1.25 x 0.40 m thinned, its GlobalId lost)
    from pcrecon import io
    from pcrecon.manhattan.reconstruct import reconstruct

    cloud = io.read(shared_data / "scans" / f"{scan}.pcd")
    model = reconstruct(cloud)
    full = _openings_of(model)
    half = _openings_of(reconstruct(cloud.subset(np.arange(len(cloud)) % 2 == 0)))
    assert [(k, w) for k, w, *_ in full] == [(k, w) for k, w, *_ in half]
    for a, b in zip(full, half):
        assert np.linalg.norm(a[2] - b[2]) < 0.05 and abs(a[3] - b[3]) < 0.05 and abs(a[4] - b[4]) < 0.06
    depth = _lean(cloud, model, (1.75, 2.85), np.arange(1.2, 2.5, 0.2))
    # (the evidence: a smooth lean of 3-6 cm per m, its top beyond the tolerance)
    steps = np.diff(depth)
    assert depth[-1] - depth[0] < -0.04 and np.all(np.abs(steps) < 0.02), np.round(depth, 3)
    assert depth[-1] < -0.045, np.round(depth, 3)
    assert not [o for o in model.openings if o.wall_id == 0], [(o.kind, o.width, o.height) for o in model.openings]


DOOR = (1.0, 1.9, 0.0, 2.0)
# a gate across the door's foot, 8 cm in front of the wall: 0.5 m bars 15 cm apart, whose
# points lie in the wall's band but off its surface
GATE = [((x, 0.08, 0.0), (x + 0.04, 0.10, 0.5)) for x in (1.05, 1.2, 1.35, 1.5, 1.65)]


@pytest.mark.parametrize("gate", [False, True])
def test_a_door_on_a_sparse_wall_keeps_its_foot_whatever_stands_in_front_of_it(gate):
    # ~10 cm spacing (a 9x9 closing of the wall's samples): the bars' points are no samples
    # of the wall; closed with the wall's square they made a 0.5 m sill (the door a window),
    # as a few points in a corridor door's foot did on the generated building of
    # test_building_walls
    pts, faces, levels = _room(2.0, south=(DOOR, WINDOW), extra=GATE if gate else ())
    res = detect_openings_detailed(pts, faces, levels)
    assert res.parameters["too_sparse"].get(0, 0) > 0.3  # (the wall is read at its sparse spacing)
    door = [o for o in res.openings if o.wall_id == 0 and abs(0.5 * sum(_sides(o)[:2]) - 1.45) < 0.2]
    assert len(door) == 1 and door[0].kind == "door", [(o.kind, _sides(o)) for o in door]
    assert np.allclose(_sides(door[0]), DOOR, atol=0.06), _sides(door[0])
