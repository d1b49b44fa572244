"""The hull's angle is not taken over the histogram's for a long room (issue 18, held25).

A 54 m corridor of building seed 2004 was modelled 1 degree turned (footprint IoU 0.687): its
minimum-area rectangle, tilted by the reveals and the rooms seen through doorways just outside
its walls, was trusted because it was within 2 degrees of the histogram angle; over 25 m that
turn smears each wall over 0.45 m, far beyond the 5 cm band the refinement catches, so the
refinement never came back.  These tests build the virtual points of such a room (its walls at
a known angle, a few points within the hull margin outside opposite walls at opposite ends)
and check the angle the pose starts from against the walls' true angle.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from pcrecon.geometry.transforms import from_pose
from pcrecon.manhattan.orient import _hull_angle
from pcrecon.manhattan.pose import min_area_rectangle

TRUE = np.deg2rad(6.07)  # the walls' angle (building 2004's)


def _room(length: float, width: float, out: float, pivot_x: float):
    """Virtual points (local frame) of a box room with its walls at TRUE, and its extent in the pose frame.

    ``out``: points that far outside the +y wall at the far end and the -y wall at the near end
    (a doorway's reveal, a neighbour's floor seen through it), inside the hull margin."""
    s = np.arange(0.0, length, 0.05)
    t = np.arange(-width / 2, width / 2, 0.05)
    pts = [np.c_[s, np.full_like(s, -width / 2)], np.c_[s, np.full_like(s, width / 2)],
           np.c_[np.zeros_like(t), t], np.c_[np.full_like(t, length), t]]
    end = np.arange(0.0, 0.9, 0.05)
    pts += [np.c_[length - 0.2 - end, np.full_like(end, width / 2 + out)], np.c_[0.2 + end, np.full_like(end, -width / 2 - out)]]
    p = np.vstack(pts)
    pose = np.c_[p[:, 0] - pivot_x, p[:, 1], np.full(len(p), 1.0)]  # pose frame: pivot at the origin
    pivot = np.array([12.0, -3.0, 0.0])
    lo = np.array([-pivot_x, -width / 2, 0.0])
    hi = np.array([length - pivot_x, width / 2, 3.0])
    return from_pose(pose, TRUE, pivot), pivot, lo, hi


def test_long_corridor_starts_from_the_histogram_angle():
    # 25 m of corridor with the pivot (the region's median) beyond its near end, as seed 2004's
    vp, pivot, lo, hi = _room(24.5, 1.75, 0.28, -4.0)
    rect = min_area_rectangle(vp[:, :2])
    turn = abs(np.rad2deg(rect.angle - TRUE)) % 90
    assert 0.4 < min(turn, 90 - turn) < 2.0  # the hull is tilted, within the old 2-degree trust
    got = _hull_angle(SimpleNamespace(pivot=pivot), vp, TRUE, lo, hi)
    assert abs(np.rad2deg(got - TRUE)) < 1e-9  # the walls' angle, not the hull's


def test_short_room_keeps_the_hull_angle():
    # a 6 m room with the same reveals: its hull's turn moves its walls by a few cm, trusted as before
    vp, pivot, lo, hi = _room(6.0, 4.0, 0.05, 3.0)
    rect = min_area_rectangle(vp[:, :2])
    got = _hull_angle(SimpleNamespace(pivot=pivot), vp, TRUE + np.deg2rad(0.3), lo, hi)
    assert got == pytest.approx(rect.angle)
