"""The deviation test protocol (issue 21) on real steel designs, against ground truth.

Site scans simulated by :func:`pcrecon.synth.steel.simulate_site_scan`: 10-30 % of the
members unbuilt, built parts not in the design, 10 members moved 10-60 mm, stations around and
inside (or on one side, showing half the structure), any yaw, tilt up to 5 deg, offsets up to
1 km.  The fast version here runs a few poses on small scans; the 10-pose runs and the 500+
member design are in ``bench/bench_deviation.py`` (seeds 100-109 held out from tuning there).
"""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.deviation import coarse, registration as reg
from pcrecon.errors import ReconstructionError
from pcrecon.synth.steel import array_design, random_pose, rotation_matrix, simulate_site_scan, simulate_steel_scan


def _design(shared_data, name):
    from pcrecon.deviation.sample_ifc import load_design, sample_design

    d = load_design(shared_data / "ifc" / name)
    return d, sample_design(d, 0.02)


def _err(sim, T):
    p = sim.xyz[sim.element >= 0]
    return float(np.sqrt(np.mean(np.sum((reg.apply(T, p) - reg.apply(sim.scan_to_design(), p)) ** 2, axis=1))))


def test_vertical_from_normals_of_a_tilted_frame(rng):
    """Flange (vertical) and web (horizontal) normals turned 4 deg: the vertical within 0.2 deg."""
    R = rotation_matrix([0.6, 0.8, 0], np.deg2rad(4.0)) @ rotation_matrix([0, 0, 1.0], 0.7)
    a = rng.uniform(0, 2 * np.pi, 3000)
    n = np.concatenate([np.stack([np.cos(a), np.sin(a), 0 * a], 1), np.tile([0, 0, 1.0], (1500, 1)),
                        rng.normal(size=(1500, 3))])  # a third of noise (edges, clutter)
    n = (n + rng.normal(0, 0.05, n.shape)) @ R.T
    n /= np.linalg.norm(n, axis=1)[:, None]
    u, sv, sh = coarse.estimate_vertical(n)
    assert np.degrees(np.arccos(u @ R[:, 2])) < 0.2 and sv > 0.03 and sh > 0.03


@pytest.mark.parametrize("name,seed", [("IFC-staal.ifc", 0), ("IFC-staal.ifc", 2), ("example.ifc", 1)])
def test_site_scan_registers_within_3_mm_with_evidence(shared_data, name, seed):
    """Protocol poses (seed 2: one side only, half the structure): <= 3 mm, evidence, and a
    per-axis sigma that covers the error."""
    d, s = _design(shared_data, name)
    sim = simulate_site_scan(d, seed, density=150)
    r = reg.register(sim.xyz, s.xyz, s.normals, seed=seed, design_element=s.element,
                     design_triangles=[e.triangles() for e in d.elements])
    assert _err(sim, r.transform) <= 0.003, (_err(sim, r.transform), r.stages)
    m = r.evidence["members"]
    assert m["members_agreeing"] >= 0.5 * m["members_seen"] > 0
    sig = np.array(r.sigma["translation_m"] + r.sigma["rotation_rad"])
    assert np.all(np.isfinite(sig)) and np.all(sig > 0) and np.all(np.array(r.sigma["translation_m"]) < 0.003)
    # the per-axis sigma covers the error: at the centroid it refers to, within 4 sigma
    c = np.asarray(r.sigma["centroid"]) + s.xyz.mean(axis=0)
    err = reg.apply(r.transform, reg.apply(np.linalg.inv(sim.scan_to_design()), c[None]))[0] - c
    assert np.all(np.abs(err) <= 4 * np.asarray(r.sigma["translation_m"])), (err, r.sigma)
    js = r.as_dict()
    assert set(js["uncertainty"]) >= {"translation_m", "rotation_rad"} and "inlier_fraction" in js["evidence"]


def test_a_scan_of_another_structure_is_refused_with_evidence(shared_data):
    """example.ifc's scan against IFC-staal's design: an error, never a silent pose."""
    d1, _ = _design(shared_data, "example.ifc")
    _, s2 = _design(shared_data, "IFC-staal.ifc")
    sim = simulate_site_scan(d1, 3, density=150)
    with pytest.raises(ReconstructionError, match="overlap|trustworthy"):
        reg.register(sim.xyz, s2.xyz, s2.normals, seed=0, design_element=s2.element, fpfh_restarts=2)


def test_one_of_identical_bays_is_ambiguous_not_a_guess(shared_data):
    """Three identical copies of IFC-staal in a row, the scan showing only the middle one: the
    poses one copy apart explain it equally, and register says so."""
    from pcrecon.deviation.sample_ifc import sample_design

    d0, _ = _design(shared_data, "IFC-staal.ifc")
    lo, hi = d0.bounds()
    w = (hi - lo)[0] + 2.0
    d = array_design(d0, [[k * w, 0, 0] for k in range(3)])
    s = sample_design(d, 0.03)
    mid = (np.array([lo[0] + w - 0.5, lo[1] - 5, lo[2] - 5]), np.array([hi[0] + w + 0.5, hi[1] + 5, hi[2] + 5]))
    c = (lo + hi) / 2 + [w, 0, 0]
    st = np.array([[c[0] + 9, c[1] + 9, lo[2] + 1.6], [c[0] - 9, c[1] + 9, lo[2] + 1.6],
                   [c[0] + 9, c[1] - 9, lo[2] + 1.6], [c[0] - 9, c[1] - 9, lo[2] + 1.6]])
    sim = simulate_steel_scan(d, seed=5, density=150, unbuilt_fraction=0.0, n_moved=0, n_bent=0, stations=st,
                              region=mid, transform=random_pose(np.random.default_rng(5), 3.0, (100, 200)))
    try:
        r = reg.register(sim.xyz, s.xyz, s.normals, seed=0, design_element=s.element)
    except ReconstructionError as exc:
        assert "trustworthy" in str(exc) and "apart" in str(exc)
    else:  # only acceptable when it found the right copy
        assert _err(sim, r.transform) < 0.003


def test_site_scan_member_answers_against_truth(shared_data):
    """Protocol pose of IFC-staal (seed 101, a partial scan from one side: 18 of 77 members
    unbuilt, 10 moved 10-60 mm, extra parts, a bare cloud without stations; looked at while
    tuning): every moved member that is measured is within 2 mm of its move along the
    directions its faces constrain, and flagged when that part of the move exceeds the
    tolerance; every unbuilt one is "not scanned"; no member that did not move is flagged."""
    from pcrecon.workflows.deviation import analyse

    tol = 0.01
    d, _ = _design(shared_data, "IFC-staal.ifc")
    sim = simulate_site_scan(d, 101, density=400)
    res = analyse(d, sim.xyz, tolerance=tol, seed=101, spacing=0.02)
    measured, wrong = 0, []
    for m in res.members:
        tr = sim.members[m.index]
        if tr.status == "unbuilt":
            if m.status != "not scanned":
                wrong.append(f"{m.index} unbuilt: {m.status}")
        elif tr.status == "moved" and m.status != "not scanned":
            W = m.weak_directions
            obs = tr.translation - W.T @ (W @ tr.translation)
            err = np.linalg.norm(m.displacement - obs)
            measured += 1
            if err > 0.002 or (np.linalg.norm(obs) > tol + 0.002 and m.status != "out of tolerance"):
                wrong.append(f"{m.index} moved: {m.status}, error {err * 1000:.1f} mm")
        elif tr.status == "nominal" and m.status == "out of tolerance":
            wrong.append(f"{m.index} nominal flagged by {m.flagged_by}")
    assert not wrong and measured >= 5, (wrong, measured)
