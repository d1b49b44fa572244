"""Walls at any angle (issue 19): generated polygon rooms against their exact truth.

Coarse scans (1 degree steps) of the tuning seed 0 of every factory; the
figures asked by the issue: every corner found, none spurious, corner RMSE
<= 1 cm, surfaces complete and correct >= 0.98 at 5 cm, openings in the
slanted walls found with their kind (P = R = 1), wall angles within 0.1 degree.
A Manhattan scan is routed to the Manhattan method unchanged.
"""

import numpy as np
import pytest

from pcrecon.anyangle.detect import is_manhattan, scan_structure
from pcrecon.anyangle.evaluate import compare
from pcrecon.synth import office
from pcrecon.synth.polygon import POLYGON_SCENES, TUNING_SEEDS, pentagon, polygon_truth, wings
from pcrecon.synth.scanner import simulate

STEP = 0.6


def _angles(truth):
    return np.asarray(truth.wall_angles_deg)


def test_truth_of_the_pentagon_and_the_wings():
    t = polygon_truth(pentagon(0))
    assert len(t.footprint) == 5 and len(t.corners) == 10
    a = _angles(t)
    d = np.abs((a[:, None] - a[None, :] + 90) % 180 - 90)
    assert np.isclose(d, 30.0, atol=1e-6).any() and np.isclose(d, 90.0, atol=1e-6).any()
    w = polygon_truth(wings(0))
    dw = np.abs((_angles(w)[:, None] - _angles(w)[None, :] + 90) % 180 - 90)
    assert np.isclose(dw, 45.0, atol=1e-6).any()
    assert len(w.openings) == 3 and {o["kind"] for o in w.openings} == {"door", "window"}


def test_manhattan_test_of_directions():
    assert is_manhattan(np.array([10.0, 100.4]))
    assert not is_manhattan(np.array([10.0, 100.0, 40.0]))
    assert not is_manhattan(np.array([10.0, 102.0]))


def test_a_manhattan_scan_takes_the_manhattan_path():
    cloud = simulate(office(0), step_deg=1.0)
    st = scan_structure(cloud.xyz)
    assert st.manhattan
    from pcrecon.anyangle.dispatch import route

    assert route(cloud.xyz, cloud.offset, None, {}) is None


@pytest.mark.parametrize("name", sorted(POLYGON_SCENES))
def test_polygon_room_against_truth(name):
    from pcrecon.manhattan.reconstruct import reconstruct

    scene = POLYGON_SCENES[name](TUNING_SEEDS[0])
    truth = polygon_truth(scene)
    cloud = simulate(scene, step_deg=STEP)
    model = reconstruct(cloud)
    assert model.stats["method"] == "anyangle"
    r = compare(model, truth, spacing=0.04)
    assert r["corners_found"] == r["corners_true"], r
    assert r["corners_spurious"] == 0, r
    assert r["corner_rmse_m"] <= 0.01, r
    assert r["completeness"] >= 0.98 and r["correctness"] >= 0.98, r
    assert r["openings_precision"] == 1.0 and r["openings_recall"] == 1.0, r
    assert r["angle_err_deg"] <= 0.1, r
    # walls reported with measured and snapped angles
    walls = model.stats["anyangle"]["walls"]
    assert walls and all(abs((w["normal_measured_deg"] - w["normal_snapped_deg"] + 90) % 180 - 90) < 0.5
                         for w in walls)


def test_the_hook_leaves_a_manhattan_build_byte_identical(tmp_path, monkeypatch):
    # the office built with the any-angle hook and with the hook skipped
    # (route replaced by "not mine" without looking): the same bytes in every output
    from pcrecon.anyangle import dispatch
    from pcrecon.synth import write_scan
    from pcrecon.workflows.build import build

    cloud = simulate(office(0), step_deg=1.0)
    scan = write_scan(tmp_path / "office.las", cloud)
    assert dispatch.route(cloud.xyz, cloud.offset, None, {}) is None
    build(scan, tmp_path / "hook", processes=False)
    monkeypatch.setattr(dispatch, "route", lambda *a, **k: None)
    build(scan, tmp_path / "skip", processes=False)
    for name in ("model.ifc", "wireframe.dxf", "model.obj", "plan.png"):
        assert (tmp_path / "hook" / name).read_bytes() == (tmp_path / "skip" / name).read_bytes(), name
