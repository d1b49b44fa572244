"""A wall that is mostly openings (issue 17, the Duplex model's window walls): its face lies on
the wall's surface, not on the reveals' outer ends.

A 0.42 m exterior wall holds a 4.8 m window (8 cm sill, head 8 cm below the ceiling) and a
door whose head is 18 cm below it: both heads lie in the ceiling-level band that keeps
ordinary doors' reveals out of the plan outline, so the silhouette runs along the reveals'
outer ends.  The wall's own surface (the pier, the heads, the strip under the window) is the
plane that explains its points.  A wall with a long low cabinet in front of it keeps its face
on the wall, not on the cabinet's front, and so does the wall above a wardrobe that hides
nearly all of it (few points, but a surface of its own).
"""

import numpy as np
import pytest

from pcrecon.geometry.transforms import from_pose
from pcrecon.manhattan.reconstruct import reconstruct
from test_openings import _scan_boxes, _swap_xy, _wall_x

L, W, H, T = 5.8, 4.8, 2.6, 0.42
WINDOW = (0.0, 4.8, 0.08, 2.52)   # from the west corner
DOOR = (4.92, 5.72, 0.0, 2.42)
CABINET = ((0.5, W - 0.6, 0.0), (4.5, W, 0.85))  # along the north wall, 0.6 m deep
WARDROBE = ((L - 0.55, 0.3, 0.0), (L, W, 2.0))  # along the east wall, 0.6 m below the ceiling


def _scan(seed=0, step_deg=0.4, noise=0.002, station=(2.9, 2.2, 1.5)):
    boxes = [((-8, -8, -T), (12, 12, 0.0)),                                  # floor + ground
             ((-T, -T, H), (L + T, W + T, H + T))]                           # ceiling
    boxes += _wall_x(-T, L + T, -T, 0.0, 0.0, H, [WINDOW, DOOR])              # south wall
    boxes += _wall_x(-0.2, L + 0.2, W, W + 0.2, 0.0, H, [])                  # north wall
    boxes += _swap_xy(_wall_x(-T, W + 0.2, -0.2, 0.0, 0.0, H, []))           # west wall
    boxes += _swap_xy(_wall_x(-T, W + 0.2, L, L + 0.2, 0.0, H, []))          # east wall
    boxes += [CABINET, WARDROBE]
    return _scan_boxes(boxes, station, step_deg, np.random.default_rng(seed), noise, 40)


@pytest.fixture(scope="module")
def model():
    return reconstruct(_scan())


def _faces(model, normal):
    # corners of the faces facing ``normal`` (the side view may split a face at a step)
    fs = [np.asarray(f.corners) for f in model.wall_faces if np.asarray(f.normal)[:2] @ normal > 0.99]
    assert fs, [(np.round(f.corners[0], 2), np.round(f.normal, 2)) for f in model.wall_faces]
    return np.concatenate(fs)


def test_the_window_wall_face_lies_on_the_wall_surface(model):
    c = _faces(model, np.array([0.0, 1.0]))
    assert np.abs(c[:, 1]).max() < 0.02, c


def test_the_wall_behind_a_low_cabinet_keeps_its_face(model):
    c = _faces(model, np.array([0.0, -1.0]))
    assert np.abs(c[:, 1] - W).max() < 0.02, c


def _plan(model):
    # the plan outline (pose frame: p_pose = R(rotation) (p - pivot)) in the scan's frame
    poly = [pr.polygon for pr in model.projections if pr.plane == "XY"][0]
    return from_pose(np.c_[poly, np.zeros(len(poly))], model.rotation, model.pivot)[:, :2]


def test_the_wall_above_a_tall_wardrobe_keeps_its_plan_line(model):
    # (the side view XZ models the wardrobe's shadow as a step, as before: the plan's line,
    # which the surface search moves, stays on the wall)
    x = _plan(model)[:, 0]
    assert abs(x.max() - L) < 0.02, x


def test_the_west_face_stays_on_its_wall(model):
    assert np.abs(_faces(model, np.array([1.0, 0.0]))[:, 0]).max() < 0.02
    assert abs(_plan(model)[:, 1].max() - W) < 0.02
