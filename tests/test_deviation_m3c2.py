"""Our vectorised M3C2 against known geometry and a brute-force loop."""

from __future__ import annotations

import numpy as np

from pcrecon.deviation.m3c2 import estimate_normals, m3c2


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


def _brute(c1, c2, core, normals, r, h):
    out = []
    for c, n in zip(core, normals):
        ms = []
        for cl in (c1, c2):
            d = cl - c
            a = d @ n
            rad2 = (d * d).sum(1) - a * a
            sel = (rad2 <= r * r) & (np.abs(a) <= h)
            ms.append(a[sel].mean() if sel.any() else np.nan)
        out.append(ms[1] - ms[0])
    return np.array(out)


def test_vectorised_cylinders_match_a_brute_force_loop(rng):
    c1 = rng.normal(size=(3000, 3)) * [1, 1, 0.2]
    c2 = c1 + rng.normal(0, 0.02, c1.shape) + [0, 0, 0.05]
    core = c1[:200]
    nrm = rng.normal(size=(200, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    r = m3c2(c1, c2, core, cyl_radius=0.15, max_distance=0.7, normals=nrm)
    ref = _brute(c1, c2, core, nrm, 0.15, 0.7)
    both = np.isfinite(ref)
    assert np.array_equal(np.isfinite(r.distance), both)
    assert np.allclose(r.distance[both], ref[both], atol=1e-12)


def test_estimated_normals_are_oriented_up(rng):
    a = _plane(rng, 5000, 0.0)
    n = estimate_normals(a, a[:100], 0.2)
    assert (n[:, 2] > 0.99).all()
