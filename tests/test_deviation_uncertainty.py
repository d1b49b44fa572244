"""The registration's per-axis sigma against the error it makes (Monte Carlo truth).

Members are built a little off their design (fabrication, a move below the trim): every
point of a member shares its offset, so the points are not independent observations of the
pose.  The sigma :func:`pcrecon.deviation.registration.register` reports must cover the
error that causes, not only the scanner noise.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pcrecon.deviation import registration as reg
from pcrecon.geometry.fitting import point_to_plane_system, se3, solve_damped


def _members(rng, k=30, n=300):
    """``k`` flat 0.4 m plates with axis normals scattered over a 12 x 8 x 6 m box: design
    points, normals and element ids (n points each)."""
    pts, nrm, el = [], [], []
    for e in range(k):
        a = e % 3
        u, v = [b for b in range(3) if b != a]
        p = np.zeros((n, 3))
        p[:, [u, v]] = rng.uniform(-0.2, 0.2, (n, 2))
        nv = np.zeros(3)
        nv[a] = rng.choice([-1.0, 1.0])
        pts.append(p + rng.uniform([-6, -4, -3], [6, 4, 3]))
        nrm.append(np.tile(nv, (n, 1)))
        el.append(np.full(n, e))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(el)


def _fit(scan, tree, N, iterations=3):
    """Point-to-plane Gauss-Newton from the true pose (the identity), about the scan centroid."""
    T = np.eye(4)
    for _ in range(iterations):
        q = reg.apply(T, scan)
        _, i = tree.query(q)
        r = np.einsum("ij,ij->i", tree.data[i] - q, N[i])
        c = q.mean(axis=0)
        x = solve_damped(*point_to_plane_system(q - c, N[i], r))
        C, Ci = np.eye(4), np.eye(4)
        C[:3, 3], Ci[:3, 3] = c, -c
        T = C @ se3(x[:3], x[3:]) @ Ci @ T
    return T


def test_sigma_covers_the_error_of_members_built_off_their_design():
    """30 members each built 1 mm (1 sigma) off along its normal, 0.3 mm noise: over 40 scans
    the translation error at the centroid is 0.6-2 reported sigmas (RMS per axis; 1.0-1.8 over
    three such designs), and the rotation error 0.5-2; the sigma that takes the points as
    independent is more than 5x too small (17-24x)."""
    rng = np.random.default_rng(7)
    D, N, E = _members(rng)
    tree = cKDTree(D)
    zt, zr, zt_ind = [], [], []
    for _ in range(40):
        off = rng.normal(0, 0.001, E.max() + 1)[E]  # one offset per member
        scan = D + rng.uniform(-0.005, 0.005, D.shape) * (1 - np.abs(N)) + N * (off + rng.normal(0, 3e-4, len(D)))[:, None]
        T = _fit(scan, tree, N)
        s = reg.pose_uncertainty(T, scan, tree, N, 0.02, element=E)
        assert s["cluster_members"] == 30
        c = np.asarray(s["centroid"])
        p = reg.apply(np.linalg.inv(T), c[None])[0]  # the scan point the pose puts at the centroid
        zt.append((c - p) / np.asarray(s["translation_m"]))  # the truth is the identity
        zt_ind.append((c - p) / np.asarray(s["translation_m_independent"]))
        w = np.array([T[2, 1] - T[1, 2], T[0, 2] - T[2, 0], T[1, 0] - T[0, 1]]) / 2
        zr.append(w / np.asarray(s["rotation_rad"]))
    rms_t, rms_r = np.sqrt(np.mean(np.square(zt), axis=0)), np.sqrt(np.mean(np.square(zr), axis=0))
    assert np.all((rms_t > 0.6) & (rms_t < 2.0)), rms_t
    assert np.all((rms_r > 0.5) & (rms_r < 2.0)), rms_r
    assert np.all(np.sqrt(np.mean(np.square(zt_ind), axis=0)) > 5)


def test_sigma_without_elements_or_with_few_members_is_the_independent_one():
    """No element ids, or fewer than MIN_CLUSTER_MEMBERS members: the points-as-independent
    sigma alone (the cluster term is rank-deficient with a handful of members)."""
    rng = np.random.default_rng(3)
    D, N, E = _members(rng, k=6)
    tree = cKDTree(D)
    scan = D + N * rng.normal(0, 3e-4, len(D))[:, None]
    for element in (None, E):
        s = reg.pose_uncertainty(np.eye(4), scan, tree, N, 0.02, element=element)
        assert s["cluster_members"] == 0 and s["translation_m"] == s["translation_m_independent"]
        assert np.all(np.array(s["translation_m"]) < 1e-4) and s["n"] == len(D)
