"""Hough transforms, region growing and the parametric use of facades (seed 004, 4.2)."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.errors import InvalidParameter
from pcrecon.facades.hough import angles_to_normal, hough_cylinder, hough_plane
from pcrecon.facades.parametric import Surface, border_polygon, fill_gaps, thin
from pcrecon.facades.recognize import FacadeParams, recognize_chunk
from pcrecon.facades.segment import estimate_normals, grow_regions


def _plane(rng, n, theta, phi, rho, size=(10, 6), noise=0.02):
    nrm = angles_to_normal(theta, phi)
    e1 = np.cross(nrm, [0, 0, 1.0]) if abs(nrm[2]) < 0.99 else np.array([1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    u = rng.uniform(0, size[0], n)
    v = rng.uniform(0, size[1], n)
    return rho * nrm + u[:, None] * e1 + v[:, None] * e2 + rng.normal(0, noise, (n, 1)) * nrm, nrm


def test_plane_hough_recovers_theta_phi_rho_despite_outliers(rng):
    P, n = _plane(rng, 4000, theta=2.0, phi=np.radians(88.0), rho=12.0)
    P = np.vstack([P, rng.uniform(-20, 20, (1500, 3))])
    N = np.vstack([np.tile(n, (4000, 1)), rng.normal(size=(1500, 3))])
    N += rng.normal(0, 0.03, N.shape)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    for normals in (N, None):  # normal-voted start and the coarse full transform
        f = hough_plane(P, normals, tol=0.06)
        assert f.theta == pytest.approx(2.0, abs=np.radians(0.5))
        assert f.phi == pytest.approx(np.radians(88.0), abs=np.radians(0.5))
        assert f.rho == pytest.approx(12.0, abs=0.02)
        assert f.inliers[:4000].mean() > 0.95 and f.inliers[4000:].mean() < 0.1
        assert f.inclination == pytest.approx(np.radians(88.0), abs=np.radians(0.5))


def test_vertical_cylinder_hough_recovers_radius_on_a_partial_arc(rng):
    a = rng.uniform(0.3, 2.2, 5000)  # 108 degree arc
    r = 8.5 + rng.normal(0, 0.02, 5000)
    P = np.c_[3 + r * np.cos(a), -4 + r * np.sin(a), rng.uniform(0, 12, 5000)]
    N = np.c_[np.cos(a), np.sin(a), np.zeros(5000)] + rng.normal(0, 0.03, (5000, 3))
    f = hough_cylinder(P, N, tol=0.06)
    assert f.radius == pytest.approx(8.5, rel=0.01)
    assert np.allclose(f.centre[:2], [3, -4], atol=0.1)
    assert f.tilt < np.radians(1)
    assert f.arc == pytest.approx(1.9, abs=0.1)
    assert f.inliers.mean() > 0.95


def test_elliptic_cylinder_gives_two_semi_axes(rng):
    u = rng.uniform(0, 2 * np.pi, 6000)
    P = np.c_[6 * np.cos(u), 4 * np.sin(u), rng.uniform(0, 5, 6000)] + rng.normal(0, 0.01, (6000, 3))
    N = np.c_[np.cos(u) / 6, np.sin(u) / 4, np.zeros(6000)]
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    f = hough_cylinder(P, N, tol=0.05, rel_window=0.5)
    assert sorted([f.r1, f.r2]) == pytest.approx([4.0, 6.0], abs=0.15)


def test_hough_rejects_too_few_points():
    with pytest.raises(InvalidParameter):
        hough_plane(np.zeros((2, 3)))
    with pytest.raises(InvalidParameter):
        hough_cylinder(np.zeros((3, 3)), np.ones((3, 3)))


def test_region_growing_separates_a_wall_from_the_ground(rng):
    g = np.c_[rng.uniform(0, 10, 6000), rng.uniform(0, 10, 6000), rng.normal(0, 0.005, 6000)]
    w = np.c_[rng.uniform(0, 10, 4000), rng.normal(10, 0.005, 4000), rng.uniform(0, 6, 4000)]
    P = np.vstack([g, w])
    nrm = estimate_normals(P, k=16)
    lab = grow_regions(P, nrm.normals, nrm.curvature, dist=0.05, max_link=1.0)
    big = np.bincount(lab[lab >= 0])
    assert len(big) >= 2
    # the two largest segments are pure
    for s in (0, 1):
        members = lab == s
        frac_ground = members[:6000].sum() / members.sum()
        assert frac_ground > 0.99 or frac_ground < 0.01


def test_chunk_recognition_keeps_walls_and_rejects_small_and_tilted_planes(rng):
    wall, _ = _plane(rng, 6000, 0.0, np.pi / 2, 5.0, size=(12, 8), noise=0.01)
    roof, _ = _plane(rng, 4000, 0.0, np.radians(40), 3.0, size=(12, 6), noise=0.01)
    car, _ = _plane(rng, 1500, np.pi / 2, np.pi / 2, 20.0, size=(4.5, 1.2), noise=0.01)
    wall[:, 2] += 8.0  # wall from z 0 to 8, standing on the ground
    roof[:, 0] += 15.0  # a tilted roof plane elsewhere
    ground = np.c_[rng.uniform(-10, 20, 8000), rng.uniform(-10, 30, 8000), rng.normal(0, 0.01, 8000)]
    P = np.vstack([wall, roof, car, ground])
    r = recognize_chunk(P, params=FacadeParams(tol=0.05, max_footprint_distance=None))
    truth = np.zeros(len(P), bool)
    truth[:6000] = True
    tp = (r.facade & truth).sum()
    assert tp / truth.sum() > 0.95
    assert tp / r.facade.sum() > 0.98
    reasons = " ".join(p.reason for p in r.primitives)
    assert "not vertical" in reasons and "height" in reasons


def test_gap_filling_adds_points_on_the_surface_only_where_missing(rng):
    s = Surface("plane", normal=np.array([0, 1.0, 0]), rho=4.0)
    # sparse wall: points only in the top half, from x 0..10, z 5..10
    P = np.c_[rng.uniform(0, 10, 300), np.full(300, 4.0), rng.uniform(5, 10, 300)]
    new = fill_gaps(s, P, step=0.5, ground_z=0.0)
    assert np.allclose(new[:, 1], 4.0)
    assert new[:, 2].min() == pytest.approx(0.0, abs=0.01)
    assert new[:, 2].max() <= 10.0 + 1e-6
    assert 0 - 1e-6 <= new[:, 0].min() and new[:, 0].max() <= 10 + 1e-6
    low = (new[:, 2] < 4.5).sum()
    assert low >= 0.9 * (10 / 0.5) * (4.5 / 0.5)  # the unseen lower half is filled


def test_thinning_keeps_one_point_per_cell_on_a_cylinder(rng):
    s = Surface("cylinder", centre=np.array([1.0, 2.0, 0]), radius=6.0)
    a = rng.uniform(0, 1.5, 50000)
    P = np.c_[1 + 6.01 * np.cos(a), 2 + 6.01 * np.sin(a), rng.uniform(0, 5, 50000)]
    T = thin(s, P, step=0.25)
    cells = (1.5 * 6 / 0.25) * (5 / 0.25)
    assert 0.9 * cells <= len(T) <= 1.1 * cells
    assert np.allclose(np.linalg.norm(T[:, :2] - [1, 2], axis=1), 6.0, atol=1e-9)


def test_border_polygon_of_a_gable_wall_has_its_area(rng):
    s = Surface("plane", normal=np.array([1.0, 0, 0]), rho=0.0)
    y = rng.uniform(0, 10, 20000)
    z = rng.uniform(0, 9, 20000)
    keep = z <= 6 + 3 * (1 - np.abs(y - 5) / 5)  # wall with a gable
    P = np.c_[np.zeros(keep.sum()), y[keep], z[keep]]
    B = border_polygon(s, P)
    from shapely.geometry import Polygon

    area = Polygon(B[:, 1:]).area
    assert area == pytest.approx(10 * 6 + 0.5 * 10 * 3, rel=0.05)
    assert np.allclose(B[:, 0], 0.0)
