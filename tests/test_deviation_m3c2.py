"""Our M3C2 against known geometry and a brute-force loop over every point."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pcrecon.deviation.m3c2 import estimate_normals, m3c2
from pcrecon.errors import InvalidParameter


def _plane(rng, n, z, sigma=0.002, size=4.0):
    return np.c_[rng.uniform(0, size, n), rng.uniform(0, size, n), z + rng.normal(0, sigma, n)]


def test_plane_pair_with_known_offset_gives_that_distance_and_a_sane_lod(rng):
    a, b = _plane(rng, 60000, 0.0), _plane(rng, 60000, 0.025)
    core = a[rng.choice(len(a), 3000, replace=False)]
    core = core[np.all((core[:, :2] > 0.2) & (core[:, :2] < 3.8), axis=1)]
    # ~120 points per cylinder and cloud: the distance error is ~0.26 mm (1 sigma)
    r = m3c2(a, b, core, cyl_radius=0.1, max_distance=0.2, normal_radius=0.1)
    ok = np.abs(r.distance - 0.025) < 0.001
    assert ok.mean() >= 0.99
    # LoD ~ 1.96 * sqrt(2 sigma^2 / n)
    n = np.median(r.n1)
    assert abs(np.median(r.lod) - 1.96 * np.sqrt(2 * 0.002 ** 2 / n)) < 0.0005
    assert r.significant.mean() > 0.99
    assert np.allclose(np.abs(r.normals[:, 2]), 1, atol=0.01)


def test_sign_follows_the_normal_orientation(rng):
    a, b = _plane(rng, 20000, 0.0), _plane(rng, 20000, -0.01)
    core = np.array([[2.0, 2.0, 0.0]])
    up = m3c2(a, b, core, cyl_radius=0.1, max_distance=0.1, normals=np.array([[0, 0, 1.0]]))
    down = m3c2(a, b, core, cyl_radius=0.1, max_distance=0.1, normals=np.array([[0, 0, -1.0]]))
    assert abs(up.distance[0] + 0.01) < 0.001 and abs(down.distance[0] - 0.01) < 0.001


def test_face_labels_keep_the_parallel_face_behind_out_of_the_cylinder(rng):
    # a 10 mm plate: design faces at z=0 (label 0) and z=-0.01 (label 1); scan on the top face +3 mm
    top, bot = _plane(rng, 20000, 0.0, 0), _plane(rng, 20000, -0.01, 0)
    design = np.r_[top, bot]
    lab = np.r_[np.zeros(len(top), int), np.ones(len(bot), int)]
    scan = _plane(rng, 20000, 0.003)
    core = scan[:500]
    n = np.tile([0, 0, 1.0], (len(core), 1))
    mixed = m3c2(design, scan, core, cyl_radius=0.05, max_distance=0.05, normals=n)
    clean = m3c2(design, scan, core, cyl_radius=0.05, max_distance=0.05, normals=n,
                 labels1=lab, labels2=np.zeros(len(scan), int), core_labels=np.zeros(len(core), int))
    assert abs(np.nanmedian(mixed.distance) - 0.008) < 0.001  # biased by half the plate
    assert abs(np.nanmedian(clean.distance) - 0.003) < 0.0005


def _brute_cloud(cl, c, n, r, h, keep=None):
    """Axial coordinates of the points of ``cl`` in one closed cylinder, by testing every point."""
    d = cl - c
    a = d @ n
    rad2 = (d * d).sum(1) - a * a
    sel = (rad2 <= r * r) & (np.abs(a) <= h)
    if keep is not None:
        sel &= keep
    return a[sel]


def _brute(c1, c2, core, normals, r, h, keep1=None, keep2=None):
    """(distance, n1, n2, std1, std2) per core point from a plain loop; keep* (c, n) -> mask."""
    out = []
    for i, (c, n) in enumerate(zip(core, normals)):
        row = []
        for cl, keep in ((c1, keep1), (c2, keep2)):
            a = _brute_cloud(cl, c, n, r, h, None if keep is None else keep(i, n))
            row.append((a.mean() if len(a) else np.nan, len(a), a.std(ddof=1) if len(a) > 1 else np.nan))
        out.append((row[1][0] - row[0][0], row[0][1], row[1][1], row[0][2], row[1][2]))
    d, n1, n2, s1, s2 = map(np.array, zip(*out))
    return d, n1, n2, s1, s2


def _assert_same(r, ref, atol=1e-12):
    d, n1, n2, s1, s2 = ref
    assert np.array_equal(r.n1, n1) and np.array_equal(r.n2, n2)
    assert np.array_equal(np.isfinite(r.distance), np.isfinite(d))
    assert np.allclose(r.distance, d, atol=atol, equal_nan=True)
    assert np.allclose(r.std1, s1, atol=atol, equal_nan=True)
    assert np.allclose(r.std2, s2, atol=atol, equal_nan=True)


def test_vectorised_cylinders_match_a_brute_force_loop(rng):
    c1 = rng.normal(size=(3000, 3)) * [1, 1, 0.2]
    c2 = c1 + rng.normal(0, 0.02, c1.shape) + [0, 0, 0.05]
    core = c1[:200]
    nrm = rng.normal(size=(200, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    r = m3c2(c1, c2, core, cyl_radius=0.15, max_distance=0.7, normals=nrm)
    ref = _brute(c1, c2, core, nrm, 0.15, 0.7)
    assert np.isfinite(ref[0]).mean() > 0.5 and (ref[1] > 5).mean() > 0.5  # the test has teeth
    _assert_same(r, ref)
    lod = 1.96 * np.sqrt(ref[3] ** 2 / ref[1] + ref[4] ** 2 / ref[2])
    assert np.allclose(r.lod, lod, atol=1e-12, equal_nan=True)


@pytest.mark.parametrize("r, h", [(0.02, 0.3), (0.1, 0.1), (0.3, 0.05)])
def test_random_clouds_axis_aligned_and_oblique_normals_match_brute_force(rng, r, h):
    # mixed geometry: two planes, a tilted plane and scattered points; normals along the axes
    # (the steel case) and random, cylinders thin-and-long to short-and-wide
    n = 4000
    p = np.r_[_plane(rng, n, 0.0, 0.003, 2.0), _plane(rng, n, 0.05, 0.003, 2.0),
              rng.uniform(0, 2, (n, 3)) * [1, 1, 0.3]]
    q = p + rng.normal(0, 0.01, p.shape)
    core = np.r_[p[rng.choice(len(p), 150)], rng.uniform(-0.2, 2.2, (50, 3))]
    nrm = np.r_[np.eye(3)[rng.integers(0, 3, 100)] * rng.choice([-1, 1], (100, 1)), rng.normal(size=(100, 3))]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    res = m3c2(p, q, core, cyl_radius=r, max_distance=h, normals=nrm)
    ref = _brute(p, q, core, nrm, r, h)
    assert (ref[1] > 0).sum() > 80
    _assert_same(res, ref)


def test_points_exactly_on_the_cylinder_boundary_are_inside():
    # dyadic grid (exact in binary) and axis-aligned normals: rad^2 and |a| hit r^2 and h
    # exactly, and the closed cylinder counts them, as the brute-force loop does
    g = np.arange(-4, 5) * 0.25
    grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    core = np.array([[0.0, 0, 0], [0.25, -0.5, 0.25], [0.125, 0.125, 0.125]])
    for axis in range(3):
        nrm = np.tile(np.eye(3)[axis], (len(core), 1))
        res = m3c2(grid, grid, core, cyl_radius=0.5, max_distance=0.5, normals=nrm)
        ref = _brute(grid, grid, core, nrm, 0.5, 0.5)
        # at the origin: disc of radius 2 cells holds 13 grid nodes, 5 layers (|a| <= 2 cells)
        assert res.n1[0] == 13 * 5
        _assert_same(res, ref)
        assert np.all(res.distance == 0)


def test_normal_and_label_filters_match_a_filtered_brute_force(rng):
    n = 6000
    c1 = np.r_[_plane(rng, n, 0.0, 0.002, 1.0), _plane(rng, n, -0.012, 0.002, 1.0)]
    nrm1 = np.r_[np.tile([0, 0, 1.0], (n, 1)), np.tile([0, 0, -1.0], (n, 1))] + rng.normal(0, 0.3, (2 * n, 3))
    nrm1 /= np.linalg.norm(nrm1, axis=1, keepdims=True)
    lab1 = np.r_[np.zeros(n, int), np.ones(n, int)] + 2 * rng.integers(0, 2, 2 * n)  # 4 faces
    c2 = c1[::2] + [0, 0, 0.004]
    nrm2, lab2 = nrm1[::2], lab1[::2]
    core = c1[rng.choice(len(c1), 120, replace=False)]
    cn = np.tile([0, 0, 1.0], (len(core), 1))
    cl = lab1[rng.choice(len(c1), 120)]
    kw = dict(cyl_radius=0.05, max_distance=0.05, normals=cn)
    plain = m3c2(c1, c2, core, **kw)
    by_n = m3c2(c1, c2, core, normals1=nrm1, normals2=nrm2, normal_cos=0.9, **kw)
    by_l = m3c2(c1, c2, core, labels1=lab1, labels2=lab2, core_labels=cl, **kw)
    both = m3c2(c1, c2, core, normals1=nrm1, normals2=nrm2, normal_cos=0.9, labels1=lab1, labels2=lab2,
                core_labels=cl, **kw)
    only1 = m3c2(c1, c2, core, labels1=lab1, core_labels=cl, **kw)
    _assert_same(plain, _brute(c1, c2, core, cn, 0.05, 0.05))
    nk = (lambda nn: lambda i, u: nn @ u >= 0.9)
    lk = (lambda ll: lambda i, u: ll == cl[i])
    _assert_same(by_n, _brute(c1, c2, core, cn, 0.05, 0.05, nk(nrm1), nk(nrm2)))
    _assert_same(by_l, _brute(c1, c2, core, cn, 0.05, 0.05, lk(lab1), lk(lab2)))
    _assert_same(only1, _brute(c1, c2, core, cn, 0.05, 0.05, lk(lab1), None))
    _assert_same(both, _brute(c1, c2, core, cn, 0.05, 0.05, lambda i, u: nk(nrm1)(i, u) & lk(lab1)(i, u),
                              lambda i, u: nk(nrm2)(i, u) & lk(lab2)(i, u)))
    # the filters do remove points (else the test above would prove nothing)
    assert (by_n.n1 < plain.n1).mean() > 0.9 and (by_l.n1 < plain.n1).mean() > 0.9
    assert (both.n1 <= np.minimum(by_n.n1, by_l.n1)).all()
    # labels given labels1/labels2 but no core_labels: no label filter
    assert np.array_equal(m3c2(c1, c2, core, labels1=lab1, labels2=lab2, **kw).n1, plain.n1)
    # non-integer labels (e.g. face ids as strings) select the same points
    s = lambda a: np.char.add("face-", a.astype(str))  # noqa: E731
    by_s = m3c2(c1, c2, core, labels1=s(lab1), labels2=s(lab2), core_labels=s(cl), **kw)
    assert np.array_equal(by_s.n1, by_l.n1) and np.array_equal(by_s.n2, by_l.n2)


def test_empty_cylinders_nan_normals_and_empty_clouds_give_nan_not_garbage(rng):
    c1 = _plane(rng, 2000, 0.0, 0.001, 1.0)
    core = np.array([[0.5, 0.5, 0.0], [50.0, 50.0, 50.0], [0.5, 0.5, 0.5], [0.4, 0.4, 0.0], [0.6, 0.6, 0.0]])
    nrm = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0], [np.nan, np.nan, np.nan], [0, 0, 0]])
    r = m3c2(c1, c1 + [0, 0, 0.01], core, cyl_radius=0.05, max_distance=0.1, normals=nrm)
    assert r.n1[0] > 5 and abs(r.distance[0] - 0.01) < 1e-9
    assert (r.n1[1:] == 0).all() and (r.n2[1:] == 0).all() and np.isnan(r.distance[1:]).all()
    assert np.isnan(r.lod[1:]).all()
    # a cylinder with one point has a distance but no spread, hence no LoD
    one = m3c2(c1[:1], c1[:1], c1[:1], cyl_radius=0.05, max_distance=0.1, normals=nrm[:1])
    assert one.n1[0] == 1 and one.distance[0] == 0 and np.isnan(one.std1[0]) and np.isnan(one.lod[0])
    empty = m3c2(c1, np.empty((0, 3)), core[:1], cyl_radius=0.05, max_distance=0.1, normals=nrm[:1])
    assert empty.n2[0] == 0 and np.isnan(empty.distance[0]) and empty.n1[0] == r.n1[0]
    none = m3c2(c1, c1, np.empty((0, 3)), cyl_radius=0.05, max_distance=0.1, normals=np.empty((0, 3)))
    assert none.distance.shape == (0,) and none.n1.shape == (0,)
    # a NaN core point has empty cylinders and NaN points are in none, without disturbing the others
    dirty = np.r_[c1, [[np.nan, 0.5, 0.0], [0.5, 0.5, np.inf]]]
    lab = np.zeros(len(dirty), int)
    r2 = m3c2(dirty, dirty + [0, 0, 0.01], np.r_[core[:1], [[np.nan, 0, 0]]], cyl_radius=0.05, max_distance=0.1,
              normals=nrm[:2], normals1=np.tile([0, 0, 1.0], (len(dirty), 1)), labels1=lab, core_labels=[0, 0])
    assert r2.n1[0] == r.n1[0] and r2.distance[0] == r.distance[0] and r2.n1[1] == 0 and np.isnan(r2.distance[1])
    nn = estimate_normals(dirty, np.r_[core[:1], [[np.nan, 0, 0]]], 0.1)
    assert np.allclose(nn[0], [0, 0, 1], atol=0.05) and np.isnan(nn[1]).all()


def test_chunk_size_never_changes_a_result(rng):
    c1 = rng.normal(size=(3000, 3)) * [1, 1, 0.2]
    c2 = c1 + rng.normal(0, 0.02, c1.shape)
    core = c1[:257]
    nrm = rng.normal(size=(257, 3))
    lab = rng.integers(0, 3, len(c1))
    kw = dict(cyl_radius=0.2, max_distance=0.4, normals=nrm, labels1=lab, labels2=lab, core_labels=lab[:257])
    ref = m3c2(c1, c2, core, chunk=100000, **kw)
    for chunk in (1, 7, 256, 257):
        r = m3c2(c1, c2, core, chunk=chunk, **kw)
        assert np.array_equal(r.n1, ref.n1) and np.array_equal(r.n2, ref.n2)
        assert np.array_equal(r.distance, ref.distance, equal_nan=True)


def test_wide_sparse_cloud_with_a_tiny_radius_matches_brute_force(rng):
    # 1 km wide with a 5 mm cylinder: the grid is coarsened to keep memory O(n); same answer
    c1 = np.r_[rng.uniform(0, 1000, (3000, 3)) * [1, 1, 0.01], rng.normal(500, 0.003, (500, 3))]
    c2 = c1 + rng.normal(0, 0.001, c1.shape)
    core = np.r_[c1[-100:], c1[:20]]
    nrm = rng.normal(size=(len(core), 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    res = m3c2(c1, c2, core, cyl_radius=0.005, max_distance=0.01, normals=nrm)
    ref = _brute(c1, c2, core, nrm, 0.005, 0.01)
    assert (ref[1] > 2).sum() > 30
    _assert_same(res, ref)


def test_bad_parameters_are_refused(rng):
    c = _plane(rng, 100, 0.0)
    with pytest.raises(InvalidParameter):
        m3c2(c, c, c[:3], cyl_radius=0, max_distance=0.1, normals=np.tile([0, 0, 1.0], (3, 1)))
    with pytest.raises(InvalidParameter):
        m3c2(c, c, c[:3], cyl_radius=0.1, max_distance=0.1)
    # the compiled loop has no bounds checks: mis-sized arrays are refused before it
    up = np.tile([0, 0, 1.0], (3, 1))
    for bad in (dict(normals=up[:2]), dict(normals=up, normals1=up), dict(normals=up, normals2=up[:, :2]),
                dict(normals=up, labels1=np.zeros(99, int), core_labels=np.zeros(3, int)),
                dict(normals=up, labels2=np.zeros(100, int), core_labels=np.zeros(2, int))):
        with pytest.raises(InvalidParameter):
            m3c2(c, c, c[:3], cyl_radius=0.1, max_distance=0.1, **bad)


def test_estimated_normals_are_oriented_up(rng):
    a = _plane(rng, 5000, 0.0)
    n = estimate_normals(a, a[:100], 0.2)
    assert (n[:, 2] > 0.99).all()


def test_estimated_normals_equal_a_brute_force_pca_of_the_open_ball(rng):
    # a noisy tilted plane plus sparse outliers: every core point's normal is the smallest
    # eigenvector of the covariance of the points at distance < radius, oriented to +Z
    p = _plane(rng, 4000, 0.0, 0.01, 1.0)
    p[:, 2] += 0.3 * p[:, 0]
    p = np.r_[p, rng.uniform(-1, 2, (300, 3))]
    core = np.r_[p[rng.choice(len(p), 200)], rng.uniform(-1, 2, (50, 3))]
    rad = 0.08
    got = estimate_normals(p, core, rad)
    n_ok = 0
    for c, g in zip(core, got):
        nb = p[((p - c) ** 2).sum(1) < rad * rad]
        if len(nb) < 3:
            assert np.isnan(g).all()
            continue
        w, V = np.linalg.eigh(np.cov(nb.T))
        if w[1] - w[0] < 1e-3 * w[2]:  # ill-conditioned: the normal is not defined
            continue
        v = V[:, 0] * (1 if V[2, 0] >= 0 else -1)
        assert np.allclose(g, v, atol=1e-8)
        n_ok += 1
    assert n_ok > 150 and np.isnan(got[:, 0]).sum() > 5
    assert np.array_equal(estimate_normals(p, core, rad, chunk=7), got, equal_nan=True)
    assert np.isnan(estimate_normals(p, [[np.nan, 0, 0]], rad)).all()


def test_normal_neighbourhood_is_open_like_the_kd_tree_bound_it_replaced():
    # three points at exactly the radius (dyadic, no rounding) and two inside: 2 < 3 neighbours
    on = np.array([[0.5, 0, 0], [0, 0.5, 0], [-0.5, 0, 0]])
    inside = np.array([[0.25, 0, 0], [0, 0.25, 0]])
    assert np.isnan(estimate_normals(np.r_[on, inside], [[0.0, 0, 0]], 0.5)).all()
    n = estimate_normals(np.r_[on, inside], [[0.0, 0, 0]], 0.5 + 1e-9)
    assert np.allclose(n, [[0, 0, 1.0]])


def test_no_numba_warning_reaches_the_user_after_open3d_is_loaded():
    # Open3D bundles a libtbb older than numba accepts; numba warns at its first parallel call
    # (and falls back to OpenMP), which the deviation command would print on stderr
    code = ("import open3d, numpy as np\n"
            "from pcrecon.deviation.m3c2 import m3c2, estimate_normals\n"
            "a = np.random.default_rng(0).normal(size=(200, 3))\n"
            "estimate_normals(a, a[:5], 0.5)\n"
            "m3c2(a, a, a[:5], cyl_radius=0.5, max_distance=0.5, normals=np.tile([0, 0, 1.0], (5, 1)))\n")
    p = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1])
    assert p.returncode == 0 and "Warning" not in p.stderr, p.stderr[-2000:]
