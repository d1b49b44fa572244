"""Tests of pcrecon.export.report: versioned, stable, round-trips the model."""

import json

import numpy as np
import pytest

from pcrecon.export.report import SCHEMA, build_report, write_report
from models import box_model as _box_model


TOP_KEYS = ["schema", "generator", "units", "frame", "parameters", "rotation", "extent", "bounds_local", "solid", "corners",
            "openings", "wall_faces", "levels", "cuboids", "counts", "timing_s", "point_counts", "stats", "extra"]


def test_report_is_versioned_with_a_stable_key_order(tmp_path):
    out = tmp_path / "report.json"
    write_report(out, _box_model(), extra={"input": "scan.las"})
    rep = json.loads(out.read_text())
    assert rep["schema"] == SCHEMA == "pcrecon.report/1"
    assert list(rep) == TOP_KEYS
    assert rep["extra"] == {"input": "scan.las"}
    first = out.read_bytes()
    write_report(out, _box_model(), extra={"input": "scan.las"})
    assert out.read_bytes() == first  # deterministic


def test_report_round_trips_corners_openings_walls_and_levels(tmp_path):
    model = _box_model()
    out = tmp_path / "report.json"
    write_report(out, model)
    rep = json.loads(out.read_text())
    np.testing.assert_allclose(rep["corners"], model.corners, atol=1e-6)
    assert [o["kind"] for o in rep["openings"]] == ["door", "window"]
    for got, op in zip(rep["openings"], model.openings):
        np.testing.assert_allclose(got["corners"], op.corners, atol=1e-6)
        assert got["wall_id"] == op.wall_id
        assert got["width"] == pytest.approx(op.width, abs=1e-6)
        assert got["height"] == pytest.approx(op.height, abs=1e-6)
    assert rep["openings"][0]["sill"] == 0.0 and rep["openings"][0]["width"] == pytest.approx(0.9, abs=1e-6)
    assert rep["openings"][1]["sill"] == pytest.approx(0.9, abs=1e-6)
    assert rep["openings"][1]["height"] == pytest.approx(1.2, abs=1e-6)
    assert len(rep["wall_faces"]) == 4
    for got, f in zip(rep["wall_faces"], model.wall_faces):
        np.testing.assert_allclose(got["corners"], f.corners, atol=1e-6)
        np.testing.assert_allclose(got["normal"], f.normal, atol=1e-6)
    assert [lv["kind"] for lv in rep["levels"]] == ["floor", "ceiling"]
    np.testing.assert_allclose(rep["levels"][0]["polygons"][0], model.levels[0].polygons[0], atol=1e-6)
    assert rep["counts"] == {"corners": 8, "wall_faces": 4, "doors": 1, "windows": 1, "levels": 2,
                             "wireframe_edges": 20}


def test_report_has_frame_rotation_extent_volume_timing_and_counts():
    model = _box_model(offset=(500000.0, 5400000.0, 120.0))
    rep = build_report(model)
    assert rep["frame"]["offset"] == [500000.0, 5400000.0, 120.0]
    assert rep["frame"]["crs"] == "EPSG:25832"
    assert rep["rotation"]["radians"] == pytest.approx(0.3, abs=1e-9)
    assert rep["rotation"]["degrees"] == pytest.approx(np.degrees(0.3), abs=1e-6)
    assert rep["solid"]["volume_m3"] == pytest.approx(60.0, abs=1e-6)
    np.testing.assert_allclose(rep["extent"]["size"], [5.0, 4.0, 3.0], atol=1e-6)  # pose frame
    np.testing.assert_allclose(rep["bounds_local"]["min"], np.min(model.solid.vertices, axis=0), atol=1e-6)
    assert rep["timing_s"] == {"pose": 0.0123457, "csg": 0.5}  # rounded to 6 significant digits
    assert rep["point_counts"] == {"input": 1234567, "virtual": 4567}
    assert rep["parameters"]["openings"] == {"grid": {"0": 0.0225}}
    assert list(rep["parameters"]) == sorted(rep["parameters"])


def test_non_finite_and_numpy_values_become_plain_json(tmp_path):
    from dataclasses import replace

    model = replace(_box_model(), parameters={"a": np.float32(0.5), "b": float("nan"), "c": np.int64(3),
                                               "d": np.array([1.0, np.inf]), "e": (1, 2)})
    out = tmp_path / "r.json"
    write_report(out, model)
    rep = json.loads(out.read_text())  # strict JSON: no NaN tokens
    assert rep["parameters"] == {"a": 0.5, "b": None, "c": 3, "d": [1.0, None], "e": [1, 2]}
    assert "NaN" not in out.read_text()
