"""Holes near the wall outline (issue 17, the Duplex model): a window 5 cm from a room
corner and 9 cm below the ceiling, and one set flush with the corner (its jamb continues
the perpendicular wall), are openings; a shadow reaching a corner is not.

The outline test rests on the points of the strip between the hole and the outline (this
wall's surface, or a jamb that ends inside the wall), not on a fixed margin of 3 pixels.
"""

import numpy as np
import pytest

from pcrecon.manhattan.openings import detect_openings_detailed
from pcrecon.model import Level
from test_openings import _room_faces, _scan_boxes, _match, _swap_xy, _truth_corners, _wall_x

L, W, H, T = 4.0, 3.0, 2.6, 0.40  # room (m) and a thick south wall, as the Duplex's 0.417 m
NEAR = (0.05, 0.85, 1.00, 2.51)  # 5 cm from the west corner, 9 cm below the ceiling
FLUSH = (3.20, 4.00, 1.00, 2.00)  # its east jamb is the east wall's plane run on


def _scan(seed=0, step_deg=0.3, noise=0.002, station=(2.0, 1.6, 1.4)):
    boxes = [((-8, -8, -T), (12, 12, 0.0)),                                 # floor + ground
             ((-T, -T, H), (L + T, W + T, H + T))]                          # ceiling
    boxes += _wall_x(-T, L + T, -T, 0.0, 0.0, H, [NEAR, FLUSH])             # south wall
    boxes += _wall_x(-0.2, L + 0.2, W, W + 0.2, 0.0, H, [])                 # north wall
    boxes += _swap_xy(_wall_x(-T, W + 0.2, -0.2, 0.0, 0.0, H, []))          # west wall
    boxes += _swap_xy(_wall_x(-T, W + 0.2, L, L + 0.2, 0.0, H, []))         # east wall
    boxes += [((3.0, 2.3, 0.0), (3.7, 2.7, 2.2))]                           # cupboard: its shadow
    boxes += [((-8, -6.0, 0.0), (12, -5.8, 6.0))]                           # building outside
    pts = _scan_boxes(boxes, station, step_deg, np.random.default_rng(seed), noise, 40)
    faces = _room_faces(L, W, H)
    levels = (Level("floor", 0.0, ()), Level("ceiling", H, ()))
    return pts, tuple(faces), levels


@pytest.fixture(scope="module")
def near_corner():
    pts, faces, levels = _scan()
    return faces, detect_openings_detailed(pts, faces, levels)


def test_windows_at_the_corner_and_below_the_ceiling_are_found_within_two_centimetres(near_corner):
    faces, res = near_corner
    truth = _truth_corners(faces, [("window", 0, NEAR), ("window", 0, FLUSH)])
    pairs = _match(res.openings, truth, tol=0.10)
    assert len(pairs) == 2, [(c.s, c.t, c.reason) for c in res.candidates if c.wall_id == 0]
    for o, kind, tc in pairs:
        assert o.kind == kind
        assert np.abs(np.asarray(o.corners) - tc).max() < 0.02


def test_the_shadow_reaching_the_corner_is_no_opening(near_corner):
    faces, res = near_corner
    # the cupboard's shadow on the north wall runs to the east corner: nothing but the two
    # windows is an opening
    assert len(res.openings) == 2
    assert all(o.wall_id == 0 for o in res.openings)
