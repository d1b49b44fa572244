"""Windows and doors kept out of the facade class: real NUIST facades and generated ones."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.facades.metrics import point_scores
from pcrecon.workflows.facades import recognize_facades


@pytest.mark.parametrize("building", [1, 2])
def test_nuist_wall_f1_and_openings_kept_out(shared_data, building):
    """Against the data's own labels (0 wall, 1 window, 2 door), nobody here drew them."""
    from pcrecon import io

    c = io.read(shared_data / "facades" / f"building_{building}_facade_1_labelled.ply")
    res = recognize_facades(c, None, executor="serial")
    lab = c.attributes["label"]
    s = point_scores(res.facade, lab == 0)
    assert s.f1 >= 0.90 and s.precision >= 0.97, str(s)
    for k in (1, 2):  # window and door points almost never taken as wall
        assert res.facade[lab == k].mean() <= 0.03
    assert (res.opening & res.facade).sum() == 0
    assert res.opening[lab > 0].mean() >= 0.95  # found as openings, not merely dropped


@pytest.mark.parametrize("seed", [0, 5])
def test_generated_street_facade_wall_f1(seed):
    """Settings drawn from wide ranges (recess 5-30 cm, frames, glass returns, interiors)."""
    from pcrecon.synth.facades import scan_street_facade, street_facade

    fac = street_facade(seed)
    c = scan_street_facade(fac, seed=seed)
    lab = c.attributes["label"]
    res = recognize_facades(c, None, executor="serial")
    s = point_scores(res.facade, c.attributes["gt_facade"])
    assert s.f1 >= 0.90, str(s)
    assert res.facade[lab == 2].mean() <= 0.2  # doors
    assert res.facade[lab == 1].mean() <= 0.3  # windows (protruding frames stay wall-like)
    # the wall plane alone, without the openings stage, is far worse: the stage does the work
    from pcrecon.facades.recognize import FacadeParams

    plain = recognize_facades(c, None, executor="serial", params=FacadeParams(openings=False))
    assert point_scores(plain.facade, c.attributes["gt_facade"]).precision < s.precision - 0.1


def test_narrow_piece_of_the_wall_plane_joins_the_facade():
    """A pier beyond a door gap, too narrow and low to pass the size filters alone and
    turned 4 degrees (so the recognizer keeps it a primitive of its own), lies in the wall
    plane's noise band: its points are wall (NUIST: piers and strips between openings)."""
    from pcrecon.facades.recognize import recognize_chunk

    rng = np.random.default_rng(0)

    def grid(u0, u1, z0, z1, s=0.06):
        u, z = np.meshgrid(np.arange(u0, u1, s), np.arange(z0, z1, s))
        return u.ravel(), z.ravel()

    u, z = grid(0.0, 4.0, 0.0, 3.0)
    wall = np.column_stack([u, np.zeros_like(u), z])
    pu, pz = grid(-0.45, 0.45, 0.0, 2.2)
    a = np.radians(4.0)
    pier = np.column_stack([-0.75 + pu * np.cos(a), pu * np.sin(a), pz])
    xyz = np.vstack([wall, pier]) + rng.normal(0, 0.003, (len(wall) + len(pier), 3))
    r = recognize_chunk(xyz)
    n = len(wall)
    assert r.facade[:n].mean() > 0.98
    assert r.facade[n:].mean() > 0.95
    # a piece off the plane (a free-standing board 0.3 m in front) is not merged
    xyz2 = xyz.copy()
    xyz2[n:, 1] += 0.3
    r2 = recognize_chunk(xyz2)
    assert r2.facade[n:].mean() < 0.05
