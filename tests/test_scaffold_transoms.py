"""Transoms a laser sees end-on, found from the scaffold's structure (issue 21).

A scanner 20-30 m in front of a scaffold sees a transom's end cap and, through the
slot between the outer ledger and the deck, a few points of its sides along its
length: too few for region growing.  :func:`pcrecon.scaffold.structure.sparse_transoms`
searches every standard and ledger level for them.
"""

from __future__ import annotations

import numpy as np

from pcrecon.scaffold.planes import Facade
from pcrecon.scaffold.structure import sparse_transoms
from pcrecon.scaffold.tubes import Tube

R = 0.02415
S0, S1 = 0.5, 1.25  # rows
LIFT, RAIL = 2.0, 2.5


def _facade():
    return Facade(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), S0, S1,
                  np.array([-0.5, 4.5]), np.array([0.0, 4.0]))


def _tube(a, b, role):
    ev = dict(noise_model="range", lateral_noise_m=0.002)
    return Tube(np.array(a, float), np.array(b, float), R, role, 50, 0.003, "catalogue", ev)


def _scan(rng, sigma, transom_z, cap_s):
    """Points of standards and ledgers (front surfaces, range noise along s), the sides
    of a transom at u = 0 seen between the rows, and its end cap at ``cap_s``."""
    pts = []
    for u in (0.0, 2.0, 4.0):
        for s in (S0, S1):  # standards
            z = rng.uniform(0.2, 3.4, 300)
            x = rng.uniform(-R, R, 300)
            pts.append(np.column_stack([u + x, s + np.sqrt(R * R - x * x) + rng.normal(0, sigma, 300), z]))
    for s, z0 in ((S0, LIFT), (S1, LIFT), (S1, RAIL)):  # ledgers and a guard rail
        u = rng.uniform(0, 4, 600)
        x = rng.uniform(-R, R, 600)
        pts.append(np.column_stack([u, s + np.sqrt(R * R - x * x) + rng.normal(0, sigma, 600), z0 + x]))
    # the transom: 4 side points spread between the rows (as a scan 25 m away gets them
    # through the slot over the outer ledger), 4 points of its end cap
    s = np.linspace(S0 + 0.1, S1 - 0.1, 4) + rng.normal(0, 0.01, 4)
    phi = rng.uniform(-0.6, 0.6, 4)
    side = rng.choice([-1.0, 1.0], 4)
    pts.append(np.column_stack([side * R * np.cos(phi), s, transom_z + R * np.sin(phi)]))
    a = rng.uniform(0, 2 * np.pi, 4)
    r = R * np.sqrt(rng.uniform(0, 1, 4))
    pts.append(np.column_stack([r * np.cos(a), cap_s + rng.normal(0, sigma, 4), transom_z + r * np.sin(a)]))
    return np.vstack(pts)


def _tubes():
    tubes = [_tube([u, s, 0.2], [u, s, 3.4], "standard") for u in (0.0, 2.0, 4.0) for s in (S0, S1)]
    tubes += [_tube([a, s, z], [a + 2, s, z], "ledger") for a in (0.0, 2.0)
              for s, z in ((S0, LIFT), (S1, LIFT), (S1, RAIL))]
    return tubes


def test_a_transom_resting_on_the_ledgers_is_found_at_its_height_with_its_overhang():
    for sigma in (0.005, 0.01, 0.015):
        rng = np.random.default_rng(int(sigma * 1e4))
        zt, cap = LIFT + 2 * R, S1 + 0.1
        found = sparse_transoms(_scan(rng, sigma, zt, cap), _tubes(), _facade(), sigma)
        # one transom, at the standard at u = 0; none at the other standards (no points on
        # their node lines) nor at the guard rail (only the standards' points there)
        assert len(found) == 1, [np.round(t.start, 3) for t in found]
        t = found[0]
        assert t.role == "transom" and t.radius == R and t.radius_source == "catalogue"
        assert abs(t.start[0]) < 0.005 and abs(t.end[0]) < 0.005  # on the node line
        # its axis within a quarter of the diameter (the evaluation's "well"), end at the cap
        assert abs(t.start[2] - zt) < 0.25 * 2 * R and abs(t.end[2] - zt) < 0.25 * 2 * R, t.start
        assert abs(t.start[1] - S0) < 1e-9 and abs(t.end[1] - cap) < 0.02, (t.start, t.end)


def test_no_transom_from_the_standards_and_ledgers_alone():
    rng = np.random.default_rng(3)
    pts = _scan(rng, 0.015, LIFT + 2 * R, S1 + 0.1)
    pts = pts[: -8]  # without the transom's own points
    assert sparse_transoms(pts, _tubes(), _facade(), 0.015) == []


def test_generator_builds_unequal_bays_and_transoms_resting_on_the_ledgers():
    from pcrecon.synth.scaffold import make_scaffold_scene

    sc = make_scaffold_scene(seed=4, bays=3, lifts=1, bay_lengths=[1.8, 2.6, 2.2], density=300.0,
                             noise=(0.0, 0.0), transoms="on_ledgers", transom_overhang=(0.05, 0.12),
                             occlusion=False, clutter=False, ladder=False, yaw=0.0)
    d_in, d_out = sc.rows
    std = sorted({round(float(t.start @ sc.wall_u), 6) for t in sc.tubes if t.role == "standard"})
    assert np.allclose(np.diff(std), [1.8, 2.6, 2.2])
    deck = max(t.start[2] for t in sc.tubes if t.role == "ledger" and t.row == "inner")
    tr = [t for t in sc.tubes if t.role == "transom"]
    assert len(tr) == 4
    for t in tr:
        assert np.isclose(t.start[2], deck + 2 * R) and np.isclose(t.end[2], t.start[2])
        assert np.isclose(t.length, d_out - d_in + 0.17)
    # the deck rests on the transoms: toeboards stand on it
    for b in sc.toeboards:
        assert np.isclose(b.centre[2] - b.size[1] / 2, deck + 3 * R + 0.04)
    # the transoms' points lie on their surfaces
    el = sc.cloud.attributes["gt_element"]
    for i, t in enumerate(sc.tubes):
        if t.role != "transom":
            continue
        p = sc.cloud.xyz[el == i]
        d = (t.end - t.start) / t.length
        r = p - t.start
        assert np.allclose(np.linalg.norm(r - np.outer(r @ d, d), axis=1), R, atol=1e-6)


def test_a_residual_line_put_into_a_row_plane_off_its_points_is_no_brace():
    """Two clusters whose joining line leans 6 degrees out of the row plane: put into the
    plane through their midpoint, the line passes 10 cm from both (held-out generator
    scene 9033 at 1.5 cm raised IndexError here)."""
    from pcrecon.scaffold.tubes import oblique_lines

    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.003, (12, 3))
    b = np.array([1.0, 0.2, 1.6]) + rng.normal(0, 0.003, (12, 3))
    assert oblique_lines(np.vstack([a, b]), 0.04, np.random.default_rng(1)) == []
