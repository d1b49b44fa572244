"""Low sills and stacked windows (issue 17, the Duplex model's window walls): a window whose
sill stands 8 cm above the floor is a window (the wall runs on below it), not a door; three
windows stacked above each other with 6.6 cm bands of wall between them are three windows;
and all of that when the model's face lies 25 cm inside the wall, behind its surface (the
Duplex outline put its window walls 22-29 cm behind their surfaces).

The door / window decision rests on the points under the hole: a door's floor runs through
the wall, a window's wall surface runs on below its sill.
"""

import numpy as np
import pytest

from pcrecon.manhattan.openings import detect_openings_detailed
from pcrecon.model import Level
from test_openings import _room_faces, _scan_boxes, _match, _swap_xy, _truth_corners, _wall_x

L, W, H, T = 5.0, 3.5, 2.6, 0.42  # room (m), a thick south wall as the Duplex's 0.417 m
DOOR = (0.40, 1.26, 0.0, 2.03)
LOW = (1.70, 3.10, 0.08, 2.49)  # sill 8 cm: below a 5 cm pixel's door tolerance (15 cm)
STACK = [(3.60, 4.42, 0.08, 0.84), (3.60, 4.42, 0.906, 1.665), (3.60, 4.42, 1.732, 2.49)]


def _scan(seed=0, step_deg=0.25, noise=0.002, station=(2.5, 1.9, 1.5)):
    boxes = [((-8, -8, -T), (12, 12, 0.0)),                                 # floor + ground
             ((-T, -T, H), (L + T, W + T, H + T))]                          # ceiling
    boxes += _wall_x(-T, L + T, -T, 0.0, 0.0, H, [DOOR, LOW] + STACK)       # south wall
    boxes += _wall_x(-0.2, L + 0.2, W, W + 0.2, 0.0, H, [])                 # north wall
    boxes += _swap_xy(_wall_x(-T, W + 0.2, -0.2, 0.0, 0.0, H, []))          # west wall
    boxes += _swap_xy(_wall_x(-T, W + 0.2, L, L + 0.2, 0.0, H, []))         # east wall
    boxes += [((-8, -6.0, 0.0), (12, -5.8, 6.0))]                           # building outside
    return _scan_boxes(boxes, station, step_deg, np.random.default_rng(seed), noise, 40)


def _faces(south_y=0.0):
    # south_y < 0: the model's south face lies inside the wall, behind its surface
    return _room_faces(L, W, H, south_y)


LEVELS = (Level("floor", 0.0, ()), Level("ceiling", H, ()))
TRUTH = [("door", 0, DOOR), ("window", 0, LOW)] + [("window", 0, w) for w in STACK]


@pytest.fixture(scope="module")
def points():
    return _scan()


@pytest.mark.parametrize("south_y", [0.0, -0.25])
def test_low_sill_window_door_and_stacked_windows_have_their_kinds_and_sizes(points, south_y):
    faces = _faces(south_y)
    # a 5 cm pixel (a far, sparse wall): the door tolerance is 15 cm, above the 8 cm sill
    res = detect_openings_detailed(points, faces, LEVELS, {"grid": 0.05})
    truth = _truth_corners(faces, TRUTH)
    pairs = _match(res.openings, truth, tol=0.10)
    assert len(pairs) == len(TRUTH), [(c.s, c.t, c.kind, c.reason) for c in res.candidates if c.wall_id == 0]
    assert len(res.openings) == len(TRUTH)
    for o, kind, tc in pairs:
        assert o.kind == kind
        c = np.asarray(o.corners)
        # widths along the wall and heights within 2 cm of the truth
        assert abs(np.linalg.norm(c[1] - c[0]) - np.linalg.norm(tc[1] - tc[0])) < 0.02
        assert abs(np.ptp(c[:, 2]) - np.ptp(tc[:, 2])) < 0.02
        assert abs(c[:, 2].min() - tc[:, 2].min()) < 0.02


def test_the_surface_is_measured_in_front_of_a_face_set_inside_the_wall(points):
    res = detect_openings_detailed(points, _faces(-0.25), LEVELS, {"grid": 0.05})
    assert res.parameters["surface_offset"][0] == pytest.approx(0.25, abs=0.005)
    assert res.parameters["noise_sigma"][0] < 0.004


# A door with a low shadow at its foot (a fixture beside it, between the door and the
# station: the Duplex A104 bathroom): the component is the door and the shadow's wedge, not
# a rectangle, and only one jamb is seen (the other faces away from the station), so the
# reveals do not box the hole; its tall columns do.
DOOR2 = (1.20, 1.96, 0.0, 2.02)


def _door_with_shadow(seed=0, step_deg=0.25, noise=0.002, station=(3.0, 1.6, 1.5), hole=DOOR2, fixture_x0=2.0,
                      fixture_top=0.45):
    Lr, Wr, Hr, Tr = 4.0, 3.0, 2.6, 0.124
    boxes = [((-8, -8, -0.3), (12, 12, 0.0)),                               # floor + ground
             ((-0.2, -Tr, Hr), (Lr + 0.2, Wr + 0.2, Hr + 0.2))]             # ceiling
    boxes += _wall_x(-0.2, Lr + 0.2, -Tr, 0.0, 0.0, Hr, [hole])             # south wall
    boxes += _wall_x(-0.2, Lr + 0.2, Wr, Wr + 0.2, 0.0, Hr, [])             # north wall
    boxes += _swap_xy(_wall_x(-Tr, Wr + 0.2, -0.2, 0.0, 0.0, Hr, []))       # west wall
    boxes += _swap_xy(_wall_x(-Tr, Wr + 0.2, Lr, Lr + 0.2, 0.0, Hr, []))    # east wall
    boxes += [((fixture_x0, 0.3, 0.0), (2.8, 0.6, fixture_top))]            # the fixture
    boxes += [((-8, -4.0, 0.0), (12, -3.8, 3.0))]                           # next room's far wall
    pts = _scan_boxes(boxes, station, step_deg, np.random.default_rng(seed), noise, 40)
    faces = _room_faces(Lr, Wr, Hr)
    return pts, tuple(faces), (Level("floor", 0.0, ()), Level("ceiling", Hr, ()))


def test_a_door_merged_with_a_low_shadow_at_its_foot_is_found_by_its_tall_columns():
    pts, faces, levels = _door_with_shadow()
    res = detect_openings_detailed(pts, faces, levels)
    truth = _truth_corners(faces, [("door", 0, DOOR2)])
    pairs = _match(res.openings, truth, tol=0.10)
    assert len(pairs) == 1, [(c.s, c.t, c.kind, c.reason) for c in res.candidates if c.wall_id == 0]
    assert len(res.openings) == 1  # the shadow itself is no opening
    o, kind, tc = pairs[0]
    assert o.kind == "door"
    assert np.abs(np.asarray(o.corners) - tc).max() < 0.02


def test_a_window_whose_sill_lies_in_a_shadow_is_not_reported_as_a_door():
    # a fixture across the whole width of a low-sill window hides its foot and merges its
    # shadow with the hole: neither the wall below the sill nor a floor running through is
    # seen, so it is no door (not decidable: left out, with the reason)
    win = (1.20, 1.96, 0.08, 2.02)
    pts, faces, levels = _door_with_shadow(hole=win, fixture_x0=1.3, fixture_top=0.8)
    res = detect_openings_detailed(pts, faces, levels)
    assert not [o for o in res.openings if o.kind == "door"]
    assert any("cannot be told" in c.reason for c in res.candidates if c.wall_id == 0)
