"""What the stations have in sight on a wall (issue 17): an occlusion shadow is hidden from every
station by the object in front of it, a hole is in sight of the station that saw through it.

The geometry of :func:`pcrecon.manhattan.openings.evidence.in_sight` on a wall with a panel in
front of it, and `build` on a generated room where an open leaf's shadow beside its door was
taken for a second door (its reveal support was the real door's jamb, 10 cm away).
"""

import numpy as np
import pytest


def in_sight(*args):
    from pcrecon.manhattan.openings.evidence import in_sight as f

    return f(*args)

# the wall x = 0, its normal +x into the room; s along +y, t along +z from the origin
O = np.zeros(3)
U, V, N = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])


def _panel(x, y0, y1, z0, z1, step=0.02):
    """Columns of a dense panel parallel to the wall at distance x."""
    y, z = np.meshgrid(np.arange(y0, y1, step), np.arange(z0, z1, step))
    return np.full(y.size, float(x)), y.ravel(), z.ravel()


@pytest.fixture(scope="module")
def scene():
    # a 1 x 1.5 m panel 1 m in front of the wall, a station 3 m in front: its shadow on the wall
    # is the panel scaled by 3 / 2 about the station's foot: y in [-0.75, 0.75], z in [0.75, 3.0]
    px, py, pz = _panel(1.0, -0.5, 0.5, 0.5, 2.0)
    return (px, py, pz), np.array([[3.0, 0.0, 1.5]])


def test_a_panels_shadow_is_hidden_from_the_station_and_the_wall_beside_it_is_in_sight(scene):
    sample, st = scene
    assert in_sight(sample, st, O, U, V, N, (-0.5, 0.5, 1.0, 2.0)) == 0.0
    assert in_sight(sample, st, O, U, V, N, (1.0, 1.8, 0.8, 2.0)) == 1.0
    # half of this rectangle lies in the shadow (y < 0.75); a cell whose 3x3 neighbourhood holds
    # the shadow's projections is hidden, so the shadow reads one 10 cm cell wider (y < 0.85)
    assert in_sight(sample, st, O, U, V, N, (0.3, 1.2, 1.0, 2.0)) == pytest.approx(0.35 / 0.9, abs=0.06)


def test_a_second_station_beside_the_panel_sees_behind_it(scene):
    sample, st = scene
    both = np.vstack([st, [[3.0, 3.5, 1.5]]])
    assert in_sight(sample, both, O, U, V, N, (-0.5, 0.5, 1.0, 2.0)) > 0.6


def test_a_lone_point_in_front_hides_nothing_and_a_station_behind_the_wall_sees_nothing(scene):
    _, st = scene
    lone = (np.array([1.5]), np.array([0.0]), np.array([1.5]))  # a mixed pixel
    assert in_sight(lone, st, O, U, V, N, (-0.5, 0.5, 1.0, 2.0)) == 1.0
    assert in_sight(lone, np.array([[-2.0, 0.0, 1.5]]), O, U, V, N, (-0.5, 0.5, 1.0, 2.0)) is None


def test_a_wall_seen_at_a_grazing_angle_is_not_counted_in_sight(scene):
    # a station 0.8 m in front of the wall and 6 m along it sees the rectangle about 82 deg
    # off the normal: its samples there lie 7x farther apart than face-on, the wall looks
    # empty where it is not, so that view is no evidence of a hole
    sample, _ = scene
    graze = np.array([[0.8, -6.0, 1.5]])
    assert in_sight(sample, graze, O, U, V, N, (1.0, 1.8, 0.8, 2.0)) == 0.0


def test_an_open_leafs_shadow_beside_its_door_is_no_second_door():
    # synth.wild seed 1: before, a 0.72 m "door" beside the real one: the leaf's shadow,
    # bounded by the leaf's foot, its reveal support (0.39) the real door's jamb 10 cm away.
    # No station has any of it in sight (0.00): rejected; the five true openings stay.
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.wild import scan_wild

    cloud, gt, _ = scan_wild(1)
    model = reconstruct(cloud)
    m = gt.match_openings(model.openings, tol=0.10)
    assert m["precision"] == 1.0 and m["kind_errors"] == 0
    assert len(model.openings) == len(m["pairs"]) == 5
    assert len(gt.openings) == 6  # (the sixth: a window merged with a 4.3 m furniture shadow)


def _true_match(seed, width):
    """(true opening, its found stats) of synth.wild ``seed``'s opening ``width`` m wide, or None."""
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.wild import scan_wild

    cloud, gt, _ = scan_wild(seed)
    model = reconstruct(cloud)
    m = gt.match_openings(model.openings, tol=0.10)
    assert m["precision"] == 1.0 and m["kind_errors"] == 0
    for ti, fj, _ in m["pairs"]:
        tc = np.asarray(gt.openings[ti].corners)
        if abs(np.linalg.norm(tc[1] - tc[0]) - width) < 1e-6:
            return tc, model.stats["openings"][fj]
    return None


def test_a_window_seen_through_past_its_deep_reveal_keeps_its_width():
    # synth.wild seed 6: a 1.55 m window in a 0.37 m wall, its reveals thinly seen (support
    # 0.17).  Seen through, its sides were trimmed to the span of the sight lines' crossings
    # on the wall surface, which stops 0.3 m short of the jamb the station looks past at a
    # slant (before: missed by default, 1.25 m with seen_through).  That strip is in sight:
    # the side stays on its jamb.
    found = _true_match(6, 1.55)
    assert found is not None
    tc, st = found
    assert abs(st["width"] - np.linalg.norm(tc[1] - tc[0])) < 0.02
    assert abs(st["height"] - np.ptp(tc[:, 2])) < 0.02

