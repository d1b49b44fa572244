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


def _wall_from(S, step_deg, y0, y1, z0, z1, keep=lambda y, z: np.ones(y.shape, bool)):
    """Columns of the wall x = 0 (y in [y0, y1], z in [z0, z1]) as a station at S scanning at an
    angular step samples it: its rays' hits, less where ``keep`` is False (a hole, a shadow)."""
    d = np.radians(step_deg)
    az, el = np.meshgrid(np.arange(np.pi / 2 + d / 2, 3 * np.pi / 2, d), np.arange(-np.pi / 2 + d / 2, np.pi / 2, d))
    ray = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1).reshape(-1, 3)
    lam = -S[0] / ray[:, 0]
    y, z = S[1] + lam * ray[:, 1], S[2] + lam * ray[:, 2]
    m = (y >= y0) & (y <= y1) & (z >= z0) & (z <= z1)
    y, z = y[m], z[m]
    k = keep(y, z)
    return np.zeros(int(k.sum())), y[k], z[k]


def _cat(*cols):
    return tuple(np.concatenate([c[j] for c in cols]) for j in range(3))


@pytest.fixture(scope="module")
def scene():
    # a 1 x 1.5 m panel 1 m in front of the wall, a station 3 m in front: its shadow on the wall
    # is the panel scaled by 3 / 2 about the station's foot: y in [-0.75, 0.75], z in [0.75, 3.0];
    # the wall is sampled by that station at 0.3 deg but in that shadow, the panel 2 m from it
    # at 1 cm (the same angular step)
    S = np.array([3.0, 0.0, 1.5])
    wall = _wall_from(S, 0.3, -4.0, 4.0, 0.0, 3.2, lambda y, z: ~((np.abs(y) < 0.75) & (z > 0.75) & (z < 3.0)))
    return _cat(_panel(1.0, -0.5, 0.5, 0.5, 2.0, 0.01), wall), S[None, :]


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
    # a second station 0.8 m in front of the wall and 6 m along it sees the panel's shadow about
    # 82 deg off the normal: it would sample the wall there at about 0.03 of the density the wall
    # around is sampled, so a solid wall would look empty from it: that view is no evidence
    sample, st = scene
    graze = np.vstack([st, [[0.8, -6.0, 1.5]]])
    assert in_sight(sample, graze, O, U, V, N, (-0.5, 0.5, 1.0, 2.0)) == 0.0


def test_stray_points_in_a_long_sight_cone_do_not_hide_a_window():
    # a window 1.4 x 1.4 m in a wall 9.5 m in front of the one station (0.25 deg), the room 3 m
    # wide, and 600 mixed pixels spread through the room's volume (0.1 % of a 600 000 point
    # sample): about 2.3 fall in the sight cone of each 3x3 neighbourhood.  Before, 2 hid a
    # cell (0.3 of the window in sight, under the seen-through test's 0.5); a solid surface
    # there would give about 50: the stray points hide nothing
    rng = np.random.default_rng(5)
    S = np.array([9.5, 0.0, 1.3])
    hole = lambda y, z: ~((np.abs(y) < 0.7) & (z > 0.9) & (z < 2.3))
    wall = _wall_from(S, 0.25, -1.5, 1.5, 0.0, 2.6, hole)
    stray = tuple(rng.uniform(lo, hi, 600) for lo, hi in ((0.0, 9.5), (-1.5, 1.5), (0.0, 2.6)))
    assert in_sight(_cat(wall, stray), S[None, :], O, U, V, N, (-0.7, 0.7, 0.9, 2.3)) == 1.0


def test_a_wall_the_stations_do_not_explain_has_no_in_sight_evidence(scene):
    # the stations given stand behind a 3 m wide partition 1.5 m in front of the wall: the wall's
    # points were scanned by a station not among them (an estimate missed it): what is hidden
    # from those given says nothing (synth.wild 605's window in the far wing of an L)
    sample, _ = scene
    part = _panel(1.5, -2.5, 2.5, 0.0, 3.2, 0.01)
    assert in_sight(_cat(sample, part), np.array([[3.0, 0.0, 1.5]]), O, U, V, N, (1.0, 1.8, 0.8, 2.0)) is None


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


def _assert_within_2cm(seed, width):
    # synth.wild ``seed``'s opening ``width`` m wide is found, its width and height within 2 cm
    found = _true_match(seed, width)
    assert found is not None
    tc, st = found
    assert abs(st["width"] - np.linalg.norm(tc[1] - tc[0])) < 0.02
    assert abs(st["height"] - np.ptp(tc[:, 2])) < 0.02


def test_a_window_seen_through_past_its_deep_reveal_keeps_its_width():
    # synth.wild seed 6: a 1.55 m window in a 0.37 m wall, its reveals thinly seen (support
    # 0.17).  Seen through, its sides were trimmed to the span of the sight lines' crossings
    # on the wall surface, which stops 0.3 m short of the jamb the station looks past at a
    # slant (before: missed by default, 1.25 m with seen_through).  That strip is in sight:
    # the side stays on its jamb.
    _assert_within_2cm(6, 1.55)


def test_a_window_seen_from_a_station_the_estimate_missed_is_kept():
    # synth.wild seed 605 (an L): a 1.4 x 1.5 m window in the far wing, its reveals seen (support
    # 0.79) by the one of three stations the estimate missed; from the two estimated, a wall of
    # the L stands in front of it (10 000 points in one's sight cone): 0.00 in sight, rejected.
    # The wall's own points around it are hidden from them too: those stations do not explain it
    _assert_within_2cm(605, 1.4)


def test_a_strip_the_stations_have_no_say_on_is_not_trimmed_off(scene):
    # the seen-through trim cuts a strip beyond the sight lines' crossings only when it is hidden
    # from the stations.  Behind a partition the given stations do not explain the wall (no say:
    # None): unknown is not hidden, the strip stays; the panel's shadow, seen from the station
    # that explains the wall, is hidden and is cut
    from types import SimpleNamespace

    from pcrecon.manhattan.openings.image import _hidden

    sample, st = scene
    G = SimpleNamespace(o=O, u=U, v=V, n=N)
    part = _cat(sample, _panel(1.5, -2.5, 2.5, 0.0, 3.2, 0.01))
    behind = np.array([[3.0, 0.0, 1.5]])
    rect = (1.0, 1.8, 0.8, 2.0)
    assert in_sight(part, behind, O, U, V, N, rect) is None
    assert _hidden(G, lambda *a: in_sight(part, behind, *a), rect) is False
    assert _hidden(G, lambda *a: in_sight(sample, st, *a), (-0.5, 0.5, 1.0, 2.0)) is True
    assert _hidden(G, lambda *a: in_sight(sample, st, *a), rect) is False


def test_a_door_trimmed_off_its_leafs_shadow_keeps_its_hinge_jamb():
    # synth.wild seed 709: a 0.95 m door merged with its open leaf's shadow (2.13 m region, support
    # 0.19), kept as seen through; the shadow strip is hidden and was cut to the crossings' span,
    # which stops 0.15 m short of the hinge jamb (the leaf hides the wedge next to it): 0.79 m.
    # The jamb was seen into (18 points 5.5 cm behind the surface over the door's height): the
    # side stops there
    _assert_within_2cm(709, 0.95)
