"""Tests of pcrecon.export.report: versioned, stable, round-trips the model."""

import json

import numpy as np
import pytest

from pcrecon.export.report import SCHEMA, build_report, write_report


def _box_model(offset=(500000.0, 5400000.0, 120.0), with_openings=True, rotation=0.3):
    """A 5 x 4 x 3 m room (pose frame [0,5]x[0,4]x[0,3]) with a door and a window, by hand."""
    import trimesh

    from pcrecon.model import BuildingModel, Cuboid, Level, Mesh, Opening, Projection, WallFace

    pivot = np.array([2.0, -1.0, 0.0])
    c, s = np.cos(rotation), np.sin(rotation)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def local(p):  # pose-normalised -> local, inverse of R @ (p - pivot)
        return np.asarray(p, float) @ R + pivot

    box = trimesh.creation.box(bounds=[[0, 0, 0], [5, 4, 3]])
    solid = Mesh(local(box.vertices), np.asarray(box.faces, dtype=np.int64))
    corners = local([[x, y, z] for x in (0, 5) for y in (0, 4) for z in (0, 3)])
    # walls: south (y=0, normal +y, runs along -x), east, north, west
    walls = []
    for wid, (p0, p1, n) in enumerate([((5, 0), (0, 0), (0, 1, 0)), ((5, 4), (5, 0), (-1, 0, 0)),
                                        ((0, 4), (5, 4), (0, -1, 0)), ((0, 0), (0, 4), (1, 0, 0))]):
        q = [[*p0, 0], [*p1, 0], [*p1, 3], [*p0, 3]]
        walls.append(WallFace(wid, local(q), np.asarray(n, float) @ R))
    openings = []
    if with_openings:
        door = [[3.9, 0, 0], [3.0, 0, 0], [3.0, 0, 2.1], [3.9, 0, 2.1]]
        win = [[5, 1.0, 0.9], [5, 2.5, 0.9], [5, 2.5, 2.1], [5, 1.0, 2.1]]
        openings = [Opening("door", 0, local(door)), Opening("window", 1, local(win))]
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            pa, pb = corners[a], corners[b]
            qa, qb = (pa - pivot) @ R.T, (pb - pivot) @ R.T
            if np.sum(np.abs(qa - qb) > 1e-9) == 1:
                edges.append((pa, pb))
    kinds = ["room"] * len(edges)
    for op in openings:
        cc = np.asarray(op.corners)
        for k in range(4):
            edges.append((cc[k], cc[(k + 1) % 4]))
            kinds.append(op.kind)
    img = np.zeros((40, 50), bool)
    img[2:38, 2:48] = True
    projs = (
        Projection("XY", img, np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]]),
                   np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]])),
        Projection("XZ", img[:30], np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]]),
                   np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]])),
        Projection("YZ", img[:30, :40], np.array([-0.2, -0.2]), 0.11, np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]]),
                   np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]])),
    )
    return BuildingModel(
        solid=solid,
        cuboids=(Cuboid(np.zeros(3), np.array([5.0, 4.0, 3.0])),),
        rotation=rotation,
        pivot=pivot,
        corners=corners,
        wall_faces=tuple(walls),
        openings=tuple(openings),
        levels=(Level("floor", 0.0, (local([[0, 0, 0], [5, 0, 0], [5, 4, 0], [0, 4, 0]]),)),
                Level("ceiling", 3.0, (local([[0, 0, 3], [5, 0, 3], [5, 4, 3], [0, 4, 3]]),))),
        wireframe=np.array(edges, dtype=float),
        wireframe_kinds=np.array(kinds),
        offset=np.asarray(offset, float),
        crs="EPSG:25832",
        parameters={"grid_xy": 0.02, "wall_buffer": 0.2, "openings": {"grid": {0: 0.0225}}},
        stats={"timing": {"pose": 0.0123456789, "csg": 0.5}, "points": {"input": 1234567, "virtual": 4567}},
        projections=projs,
    )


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
