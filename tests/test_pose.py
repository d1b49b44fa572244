"""Pose normalisation: exact minimum-area rectangle, angle folding, refinement."""

import numpy as np
import pytest

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan.pose import (convex_hull, fold_angle, from_pose, min_area_rectangle, refine_angle,
                                    sharpness_angle, to_pose)


def _rect_points(w, h, angle, centre=(3.0, -2.0), n=400, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.random((n, 2)) * [w, h] - [w / 2, h / 2]
    c, s = np.cos(angle), np.sin(angle)
    return p @ np.array([[c, s], [-s, c]]) + centre


def test_convex_hull_matches_scipy_on_random_points():
    from scipy.spatial import ConvexHull

    p = np.random.default_rng(1).normal(size=(500, 2))
    h = convex_hull(p)
    ref = p[ConvexHull(p).vertices]
    assert len(h) == len(ref)
    assert {tuple(np.round(x, 12)) for x in h} == {tuple(np.round(x, 12)) for x in ref}


@pytest.mark.parametrize("deg", [0.0, 7.3, 23.7, 44.0, -31.0, 61.3])
def test_min_area_rectangle_recovers_the_rotation_of_a_rotated_rectangle(deg):
    a = np.deg2rad(deg)
    corners = _rect_points(6.0, 4.0, a, n=0)
    # the four corners plus interior points: the hull is the rectangle itself
    c, s = np.cos(a), np.sin(a)
    box = np.array([[-3, -2], [3, -2], [3, 2], [-3, 2]]) @ np.array([[c, s], [-s, c]]) + [3.0, -2.0]
    pts = np.vstack([box, _rect_points(6.0, 4.0, a)]) if len(corners) == 0 else box
    r = min_area_rectangle(pts)
    # the rotation that aligns the scan is -deg, folded into (-45, 45]
    assert r.angle == pytest.approx(fold_angle(-a), abs=1e-9)
    assert r.area == pytest.approx(24.0, rel=1e-9)
    assert sorted(r.size) == pytest.approx([4.0, 6.0], rel=1e-9)
    assert r.centre == pytest.approx([3.0, -2.0], abs=1e-9)


def test_manhattan_ambiguity_is_resolved_to_the_smallest_absolute_angle():
    for deg in (10.0, 80.0, 100.0, -80.0, 190.0):
        assert abs(np.rad2deg(fold_angle(np.deg2rad(deg)))) == pytest.approx(10.0)
    assert np.rad2deg(fold_angle(np.deg2rad(45.0))) == pytest.approx(45.0)
    assert np.rad2deg(fold_angle(np.deg2rad(-45.0))) == pytest.approx(45.0)


def test_to_pose_and_from_pose_are_inverse():
    p = np.random.default_rng(2).normal(size=(50, 3)) * 10
    piv = np.array([1.0, 2.0, 0.0])
    assert from_pose(to_pose(p, 0.7, piv), 0.7, piv) == pytest.approx(p)


def test_collinear_plan_points_are_rejected_with_a_reconstruction_error():
    with pytest.raises(ReconstructionError):
        min_area_rectangle(np.c_[np.arange(10.0), np.zeros(10)])


def test_refine_angle_recovers_a_small_residual_tilt_from_wall_points():
    rng = np.random.default_rng(3)
    walls = []
    for x in (0.0, 6.0):
        y = rng.random(3000) * 4
        walls.append(np.c_[x + rng.normal(0, 0.003, 3000), y])
    for y in (0.0, 4.0):
        x = rng.random(4000) * 6
        walls.append(np.c_[x, y + rng.normal(0, 0.003, 4000)])
    xy = np.vstack(walls)
    tilt = np.deg2rad(0.3)
    c, s = np.cos(tilt), np.sin(tilt)
    xy_t = xy @ np.array([[c, s], [-s, c]])  # rotated by +0.3 deg
    d, used = refine_angle(xy_t, [0.0, 6.0], [0.0, 4.0], band=0.05)
    assert used == 4
    assert d == pytest.approx(-tilt, abs=np.deg2rad(0.01))


def test_sharpness_angle_ignores_points_seen_far_outside_the_room():
    rng = np.random.default_rng(4)
    room = []
    for x in (0.0, 5.0):
        room.append(np.c_[np.full(2000, x), rng.random(2000) * 4])
    for y in (0.0, 4.0):
        room.append(np.c_[rng.random(2500) * 5, np.full(2500, y)])
    room = np.vstack(room) + rng.normal(0, 0.003, (9000, 2))
    # a cone of exterior points through a window, 2-20 m away, in another direction
    r = 2 + rng.random(3000) * 18
    t = np.deg2rad(20) + rng.random(3000) * 0.3
    ext = np.c_[5 + r * np.cos(t), 2 + r * np.sin(t)]
    a = np.deg2rad(17.0)
    c, s = np.cos(a), np.sin(a)
    pts = np.vstack([room, ext]) @ np.array([[c, s], [-s, c]])
    assert sharpness_angle(pts) == pytest.approx(-a, abs=np.deg2rad(0.1))


def test_to_pose_equals_the_matrix_form_and_from_pose_inverts_it():
    from pcrecon.manhattan.pose import from_pose, rotation_matrix, to_pose

    rng = np.random.default_rng(3)
    p = rng.uniform(-30, 30, (400_001, 3))  # more than one chunk, odd length
    pivot = np.array([3.5, -2.0, 0.25])
    got = to_pose(p, 0.61, pivot)
    np.testing.assert_allclose(got, (p - pivot) @ rotation_matrix(0.61).T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(from_pose(got, 0.61, pivot), p, rtol=0, atol=1e-12)


def test_pose_columns_are_the_columns_of_to_pose():
    from pcrecon.manhattan.pose import to_pose, to_pose_columns

    p = np.random.default_rng(4).uniform(-10, 10, (300_007, 3))
    full = to_pose(p, -0.3, np.array([1.0, 2.0, 0.5]))
    for k, col in enumerate(to_pose_columns(p, -0.3, np.array([1.0, 2.0, 0.5]))):
        assert col.flags.c_contiguous
        np.testing.assert_array_equal(col, full[:, k])


def test_sharpness_angle_is_the_argmax_of_the_summed_squared_histograms(rng):
    # reference: the score written out with floor() (the function bins by truncation
    # of the shifted, non-negative coordinates, which must be the same)
    def reference(xy, bin_size=0.02, coarse=np.deg2rad(1.0), fine_step=np.deg2rad(0.1)):
        xy = xy - np.median(xy, axis=0)
        r = np.hypot(xy[:, 0], xy[:, 1])
        xy = xy[r <= np.percentile(r, 98)]

        def score(a):
            tot = 0.0
            for v in (np.cos(a) * xy[:, 0] - np.sin(a) * xy[:, 1], np.sin(a) * xy[:, 0] + np.cos(a) * xy[:, 1]):
                h = np.bincount(np.floor((v - v.min()) / bin_size).astype(np.int64)).astype(np.float64)
                tot += float(np.dot(h, h))
            return tot

        grid = np.arange(-np.pi / 4 + coarse, np.pi / 4 + 1e-12, coarse)
        a0 = grid[int(np.argmax([score(a) for a in grid]))]
        fine = np.arange(a0 - coarse, a0 + coarse + 1e-12, fine_step)
        return float(fold_angle(fine[int(np.argmax([score(a) for a in fine]))]))

    for _ in range(5):
        xy = rng.normal(size=(int(rng.integers(200, 3000)), 2)) * rng.uniform(0.5, 20) + rng.uniform(-50, 50, 2)
        assert sharpness_angle(xy) == reference(xy)
