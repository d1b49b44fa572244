"""Registration stages against known poses (simulated scans of the real IFC-staal design)."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.deviation import baselines, registration as reg
from pcrecon.geometry.fitting import se3
from pcrecon.synth.steel import random_pose, simulate_steel_scan


@pytest.fixture(scope="module")
def case(shared_data):
    from pcrecon.deviation.sample_ifc import load_design, sample_design

    d = load_design(shared_data / "ifc" / "IFC-staal.ifc")
    s = sample_design(d, 0.02)
    sim = simulate_steel_scan(d, seed=11, density=250)
    # centred copies, as register() works internally
    cs, cd = sim.xyz.mean(axis=0), s.xyz.mean(axis=0)
    Tin, Tout = np.eye(4), np.eye(4)
    Tin[:3, 3], Tout[:3, 3] = -cs, cd
    Tg = np.linalg.inv(Tout) @ sim.scan_to_design() @ np.linalg.inv(Tin)
    return {"S": sim.xyz - cs, "D": s.xyz - cd, "N": s.normals.astype(float), "Tg": Tg, "sim": sim,
            "good": sim.element >= 0, "element": s.element}


def _err(case, T):
    p = case["S"][case["good"]]
    return float(np.sqrt(np.mean(np.sum((reg.apply(T, p) - reg.apply(case["Tg"], p)) ** 2, axis=1))))


def test_kabsch_recovers_a_random_pose_exactly(rng):
    T = random_pose(rng)
    a = rng.normal(size=(50, 3))
    assert np.allclose(reg.kabsch(a, reg.apply(T, a)), T, atol=1e-9)


def test_4pcs_with_lcp_finds_the_pose_without_an_initial_guess(case):
    cv = 0.3
    Sc, Dc = reg._voxel_down(case["S"], cv), reg._voxel_down(case["D"], cv)
    Sc = Sc[~reg.dominant_plane_mask(Sc, cv)]  # the simulated site's ground
    T, f = baselines.coarse_4pcs(Sc, Dc, delta=cv, seed=0)
    # the paper's coarse stage: 0.261 m and 0.068 m; we ask for better than 0.3 m
    assert _err(case, T) < 0.3 and f > 0.8


def test_ndt_coarse_to_fine_converges_from_a_decimetre_offset(case):
    T0 = se3(np.radians([0.5, -0.3, 1.0]), np.array([0.15, -0.1, 0.08])) @ case["Tg"]
    S = reg._voxel_down(case["S"], 0.1)
    T = baselines.fine_ndt(S, reg._voxel_down(case["D"], 0.03), T0, cell_sizes=(1.0, 0.5, 0.25))
    assert _err(case, T0) > 0.15 and _err(case, T) < 0.01


def test_point_to_plane_icp_with_member_consensus_reaches_sub_millimetre(case):
    T0 = se3(np.radians([0.3, 0.2, -0.5]), np.array([0.05, 0.04, -0.03])) @ case["Tg"]
    r = reg.register(case["S"], case["D"], case["N"], coarse="none", initial=T0,
                     design_element=case["element"])
    assert _err(case, r.transform) < 0.001 and r.fitness > 0.5


def test_unknown_methods_are_rejected(case):
    from pcrecon.errors import InvalidParameter

    for kw in ({"coarse": "magic"}, {"coarse": "4pcs"}, {"fine": "ndt"}):  # the baselines are off the product path
        with pytest.raises(InvalidParameter):
            reg.register(case["S"][:500], case["D"][:500], case["N"][:500], **kw)


def test_scanner_stations_keep_the_fine_stage_off_the_other_flange_faces():
    """Generated frame, sparse scan: plain ICP settles one flange thickness (13.5 mm) off.

    With the stations (and the station of every point) each point only matches design faces
    turned towards its scanner, and the flange's far face is out of reach.
    """
    from pcrecon.deviation.sample_ifc import sample_design
    from pcrecon.synth.steel import steel_frame

    d = steel_frame()
    s = sample_design(d, 0.02)
    sim = simulate_steel_scan(d, seed=4, density=250)
    r = reg.register(sim.xyz, s.xyz, s.normals, seed=4, design_element=s.element,
                     stations=sim.scan_stations, station_index=sim.station_index)
    p = sim.xyz[sim.element >= 0]
    err = np.sqrt(np.mean(np.sum((reg.apply(r.transform, p) - reg.apply(sim.scan_to_design(), p)) ** 2, axis=1)))
    assert err <= 0.001, err
