"""Doors and windows in the walls of a room under sloped ceilings (issue 19): gables and knee walls.

Attic seed 3 with openings (tuning seed): a gable of two slopes, knee walls 1.27 m; a window in one
gable wall whose head (1.90 m) is above the eaves, a door in the other gable, a window in a knee wall.
Before, openings were not looked for under sloped ceilings (none found, none written).
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from pcrecon.manhattan.reconstruct import reconstruct
from test_export_ifc import WEBIFC


@pytest.fixture(scope="module")
def attic():
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(3, openings=True)
    return cloud, truth, st, reconstruct(cloud, stations=st)


@pytest.fixture(scope="module")
def written(attic, tmp_path_factory):
    from pcrecon.export.ifc import write_ifc

    out = {}
    for schema in ("IFC4", "IFC2X3"):
        p = tmp_path_factory.mktemp("sloped_openings") / f"{schema}.ifc"
        write_ifc(p, attic[3], schema=schema, timestamp=0)
        out[schema] = p
    return out


def _match(truth, model):
    # each true opening with the found one nearest its centre (kind, width, height)
    pairs = []
    for t in truth.openings:
        tc = np.asarray(t.corners).mean(axis=0)
        d = [np.linalg.norm(np.asarray(o.corners).mean(axis=0) - tc) for o in model.openings]
        pairs.append((t, model.openings[int(np.argmin(d))], float(min(d))) if d else (t, None, np.inf))
    return pairs


def test_gable_knee_wall_and_door_openings_are_found_to_2_cm(attic):
    _, truth, _, model = attic
    spec = truth.spec["openings"]
    assert sorted(o["kind"] for o in spec) == ["door", "window", "window"]
    assert any(o["wall"] in (2, 3) and o["kind"] == "window" and o["z1"] > truth.spec["knee"] + 0.5 for o in spec)
    assert len(model.openings) == len(truth.openings)  # (precision = recall = 1)
    for t, o, d in _match(truth, model):
        assert d < 0.05
        assert o.kind == t.kind
        tc, oc = np.asarray(t.corners), np.asarray(o.corners)
        assert np.linalg.norm(oc[1] - oc[0]) == pytest.approx(np.linalg.norm(tc[1] - tc[0]), abs=0.02)
        assert np.ptp(oc[:, 2]) == pytest.approx(np.ptp(tc[:, 2]), abs=0.02)
        assert oc[:, 2].min() == pytest.approx(tc[:, 2].min(), abs=0.02)
    rows = model.stats["openings"]
    assert len(rows) == 3 and {r["kind"] for r in rows} == {"door", "window"}


def test_the_gable_window_above_the_eaves_lies_in_the_gable_triangle(attic):
    """Its head is above the knee walls' top: on a face cut at the eaves it could not exist."""
    _, truth, _, model = attic
    floor = min(lv.elevation for lv in model.levels if lv.kind == "floor")
    knee = truth.spec["knee"]
    heads = [float(np.asarray(o.corners)[:, 2].max()) - floor for o in model.openings if o.kind == "window"]
    assert max(heads) > knee + 0.5


@pytest.mark.parametrize("schema", ["IFC4", "IFC2X3"])
def test_the_openings_void_the_clipped_walls_and_the_file_validates(written, schema):
    import ifcopenshell

    from test_export_building import _problems

    f = ifcopenshell.open(str(written[schema]))
    ops = f.by_type("IfcOpeningElement")
    assert len(ops) == 3
    clipped = 0
    for o in ops:
        (rel,) = o.VoidsElements
        wall = rel.RelatingBuildingElement
        clipped += any(r.RepresentationType == "Clipping" for r in wall.Representation.Representations)
        assert len(o.HasFillings) == 1
    assert clipped >= 2  # (the gable walls are clipped under both slopes)
    assert sorted(e.is_a() for e in f.by_type("IfcDoor") + f.by_type("IfcWindow")) == ["IfcDoor", "IfcWindow",
                                                                                         "IfcWindow"]
    assert _problems(f) == ([], [])


def test_web_ifc_reads_the_voided_clipped_walls(written):
    if shutil.which("node") is None or not (WEBIFC / "node_modules" / "web-ifc").exists():
        pytest.skip("node or web-ifc not installed (npm install --prefix tests/webifc)")
    proc = subprocess.run(["node", str(WEBIFC / "check.mjs"), str(written["IFC4"]), str(written["IFC2X3"])],
                          capture_output=True, text=True, timeout=300, check=True)
    for line in proc.stdout.splitlines():
        r = json.loads(line)
        assert "error" not in r
        walls = r["elements"].get("IfcWall") or r["elements"].get("IfcWallStandardCase")
        assert walls and all(e["has_geometry"] for e in walls)


def test_the_report_lists_the_openings(attic, tmp_path):
    from pcrecon.export.report import write_report

    rep = write_report(tmp_path / "report.json", attic[3])
    assert sorted(o["kind"] for o in rep["openings"]) == ["door", "window", "window"]
    assert json.loads((tmp_path / "report.json").read_text())["openings"] == json.loads(json.dumps(rep["openings"]))


def test_a_sloped_room_without_openings_gets_none():
    """Attic seed 0 (no openings drawn): the walls above the slopes are filled, not read as holes."""
    from pcrecon.synth.attic import scan_attic

    cloud, _, st = scan_attic(0, step_deg=0.6)
    model = reconstruct(cloud, stations=st)
    assert model.stats["slopes"] and model.openings == ()


def test_a_gable_face_is_filled_above_the_slopes_only():
    from pcrecon.manhattan.openings.under_slopes import _fill
    from pcrecon.model import WallFace

    # a 6 m gable face (x = 0, y 0..6, z 0..5) under two 45-degree slopes from knee walls of 1 m
    face = WallFace(0, np.array([[0, 0, 0], [0, 6, 0], [0, 6, 5], [0, 0, 5]], float), np.array([1.0, 0, 0]))
    s = np.sqrt(0.5)
    planes = [(np.array([0, -s, s]), s * 1.0), (np.array([0, s, s]), s * 7.0)]
    rng = np.random.default_rng(0)
    wall = np.column_stack([np.zeros(4000), rng.uniform(0, 6, 4000), rng.uniform(0, 1, 4000)])
    cut, pts, poly = _fill(wall, face, planes)
    assert np.asarray(cut.corners)[:, 2].max() == pytest.approx(4.0)  # (the ridge: 1 + 3 m)
    ridge_line = 1.0 + np.minimum(pts[:, 1], 6 - pts[:, 1])
    assert len(pts) > 1000 and np.all(pts[:, 2] >= ridge_line - 1e-9) and np.all(pts[:, 0] == 0)


def _wall_with_hole(inside, rng, n=60000):
    # a 3 x 3 m wall surface at x = 0 (room at x > 0, face normal +x), points off the hole, and the
    # hole's reveal through a 0.3 m wall (points behind the surface on the hole's edge)
    yz = rng.uniform(-1.5, 1.5, (n, 2))
    surf = yz[~inside(yz)]
    pts = [np.column_stack([rng.normal(0, 0.002, len(surf)), surf])]
    edge = rng.uniform(-0.6, 0.6, (20 * n, 2))
    edge = edge[inside(edge) & ~inside(edge * 1.02)][:400]
    pts.append(np.column_stack([-rng.uniform(0.03, 0.28, len(edge)), edge]))
    return np.concatenate(pts)


def _face_and_window(w, h):
    from pcrecon.model import Opening, WallFace

    face = WallFace(0, np.array([[0, 1.5, -1.5], [0, -1.5, -1.5], [0, -1.5, 1.5], [0, 1.5, 1.5]], float),
                    np.array([1.0, 0, 0]))
    # (the face runs along -y: its frame's u is -y; an opening fitted inside the hole, as the stage gives it)
    o = Opening("window", 0, np.array([[0, w / 2, -h / 2], [0, -w / 2, -h / 2], [0, -w / 2, h / 2],
                                       [0, w / 2, h / 2]], float))
    return face, o


def test_a_round_window_is_fitted_by_its_reveal_and_a_square_one_is_not_round():
    from pcrecon.manhattan.openings.round import as_square, round_shape

    rng = np.random.default_rng(1)
    P = _wall_with_hole(lambda q: np.hypot(q[:, 0] - 0.1, q[:, 1] + 0.05) < 0.5, rng)
    face, o = _face_and_window(0.80, 0.94)  # (what the rectangle fit gives for FZK's 1.0 m oculus)
    fit = round_shape(o, face, P, 0.0, 0.6)
    assert fit is not None and fit.source == "reveal"
    assert 2 * fit.radius == pytest.approx(1.0, abs=0.01)
    sq = np.asarray(as_square(o, face, fit).corners)
    assert np.ptp(sq[:, 1]) == pytest.approx(1.0, abs=0.01) and np.ptp(sq[:, 2]) == pytest.approx(1.0, abs=0.01)
    assert sq[:, 1].mean() == pytest.approx(0.1, abs=0.01) and sq[:, 2].mean() == pytest.approx(-0.05, abs=0.01)
    square = _wall_with_hole(lambda q: np.all(np.abs(q) < 0.45, axis=1), rng)
    assert round_shape(_face_and_window(0.9, 0.9)[1], face, square, 0.0, 0.6) is None


def test_a_round_window_gets_a_round_void_and_the_file_validates(attic, tmp_path):
    """The writer's side: an opening the stats call round is voided by a circle inscribed in its square."""
    import dataclasses

    import ifcopenshell

    from pcrecon.export.ifc import write_ifc
    from test_export_building import _problems

    model = attic[3]
    rows = [dict(r) for r in model.stats["openings"]]
    i = next(k for k, o in enumerate(model.openings) if o.kind == "window")
    rows[i]["shape"] = "round"
    c = np.asarray(model.openings[i].corners, float)  # (made square: its width)
    c[2:, 2] = c[0, 2] + np.linalg.norm(c[1] - c[0])
    ops = list(model.openings)
    ops[i] = dataclasses.replace(ops[i], corners=c)
    m = dataclasses.replace(model, openings=tuple(ops), stats={**model.stats, "openings": rows})
    for schema in ("IFC4", "IFC2X3"):
        write_ifc(tmp_path / f"{schema}.ifc", m, schema=schema, timestamp=0)
        f = ifcopenshell.open(str(tmp_path / f"{schema}.ifc"))
        prof = [o.Representation.Representations[0].Items[0].SweptArea for o in f.by_type("IfcOpeningElement")]
        assert sorted(p.is_a() for p in prof).count("IfcArbitraryClosedProfileDef") == 1
        assert _problems(f) == ([], [])
