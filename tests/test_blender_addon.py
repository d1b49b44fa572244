"""The Blender add-on, driven headless in the bpy module (Blender 5.0.1 as a Python module).

The extension zip is built with Blender's own blender_ext.py (validate + build),
installed like a user would (extensions.package_install_files), enabled, and every
operator run on a bundled sample; then it is disabled.  bpy runs in a subprocess
with its own user-resource folder so nothing leaks into the test process or $HOME.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "blender_addon"))

from core import jobs as core_jobs  # noqa: E402  (pure Python, no bpy)
from core import model as core_model  # noqa: E402
from core import scan as core_scan  # noqa: E402


# ------------------------------------------------------------ pure core, no Blender
def test_display_decimation_respects_the_budget_and_is_deterministic():
    a = core_scan.decimate(1_000_000, 20_000, seed=3)
    assert len(a) == 20_000 and np.all(np.diff(a) > 0)
    np.testing.assert_array_equal(a, core_scan.decimate(1_000_000, 20_000, seed=3))
    np.testing.assert_array_equal(core_scan.decimate(500, 20_000), np.arange(500))


def test_diverging_colours_are_blue_white_red():
    c = core_scan.diverging(np.array([-1.0, 0.0, 1.0, np.nan]), 0.5)
    np.testing.assert_allclose(c[0, :3], [0, 0, 1])
    np.testing.assert_allclose(c[1, :3], [1, 1, 1])
    np.testing.assert_allclose(c[2, :3], [1, 0, 0])
    np.testing.assert_allclose(c[3, :3], [0.5, 0.5, 0.5])


def test_job_progress_can_cancel_a_workflow_between_stages():
    def workflow(progress=None):
        for i in range(100):
            progress(f"stage {i}", i / 100)
        return "finished"

    job = core_jobs.Job(workflow)
    job.cancel()
    job.start().wait(10)
    assert job.done and job.cancelled and job.result is None
    assert core_jobs.Job(workflow).run() == "finished"


def test_job_errors_become_one_line_messages():
    from pcrecon.errors import ReconstructionError

    def workflow(progress=None):
        raise ReconstructionError("nothing Manhattan in scan.laz")

    job = core_jobs.Job(workflow)
    job.start().wait(10)
    assert core_jobs.error_message(job.error) == "nothing Manhattan in scan.laz"


def test_model_meshes_have_walls_outside_the_room_and_one_object_per_opening():
    from pcrecon.workflows.build import build

    from pcrecon import io

    cloud = io.read(ROOT / "samples" / "office.laz")
    model = build(cloud, write=False)
    specs = core_model.meshes_from_model(model, 0.2)
    roles = [s.role for s in specs]
    assert roles.count("wall") == len(model.wall_faces)
    assert roles.count("door") + roles.count("window") == len(model.openings)
    for spec, wf in zip([s for s in specs if s.role == "wall"], model.wall_faces):
        # the outer face is 0.2 m behind the interior face, against the inward normal
        d = (spec.vertices[4:] - spec.vertices[:4]) @ np.asarray(wf.normal)
        np.testing.assert_allclose(d, -0.2, atol=1e-9)


def test_the_bundled_wheels_follow_the_target_platforms_markers():
    # pykdtree has no macOS wheels: the extension for macOS must not ask for one (build on Linux)
    import build_extension

    names = {plat: {n for n, _ in build_extension.closure(plat, "3.13")} for plat in build_extension.PLATFORMS}
    assert "pykdtree" in names["linux-x64"] and "pykdtree" in names["windows-x64"]
    assert "pykdtree" not in names["macos-arm64"] and "pykdtree" not in names["macos-x64"]
    assert names["macos-arm64"] == names["linux-x64"] - {"pykdtree"}


def test_a_missing_open3d_is_explained_not_dumped():
    msg = core_jobs.error_message(ModuleNotFoundError("No module named 'open3d'"))
    assert "needs Open3D" in msg and "Blender 4.2-5.0" in msg


# ------------------------------------------------------------ in Blender
@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory):
    pytest.importorskip("bpy")  # bpy==5.0.1 is a test dependency: installed by make test
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, str(ROOT / "blender_addon" / "build_extension.py"), "--lite", "-o", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return Path(r.stdout.strip().splitlines()[-1])


STAAL = ROOT.parent / "shared" / "data" / "ifc" / "IFC-staal.ifc"


@pytest.fixture(scope="module")
def steel_scan(tmp_path_factory):
    """A simulated as-built scan of the real IFC-staal design (moved/bent/unbuilt members)."""
    from pcrecon import io
    from pcrecon.deviation.sample_ifc import load_design
    from pcrecon.synth.steel import simulate_steel_scan

    if not STAAL.exists():
        pytest.skip(f"{STAAL} not present")
    sim = simulate_steel_scan(load_design(str(STAAL)), seed=1, density=400)
    path = tmp_path_factory.mktemp("steel") / "staal_scan.laz"
    io.write(path, sim.cloud())
    return path


@pytest.fixture(scope="module")
def tool_scans(tmp_path_factory, shared_data):
    """Small scans for the edges, scaffold and facade tools (generated; one real facade)."""
    from pcrecon import io
    from pcrecon.synth.edges import case_a, scan
    from pcrecon.synth.scaffold import make_scaffold_scene

    d = tmp_path_factory.mktemp("tools")
    edges = io.write(d / "edges_case_a.laz", scan(case_a(), 50_000, seed=1))
    scene = make_scaffold_scene(1002, bays=2, lifts=1, density=1200.0)
    scaffold = io.write(d / "scaffold.laz", scene.cloud)
    facade = shared_data / "facades" / "building_1_facade_1_labelled.ply"
    return edges, scaffold, facade, scene


@pytest.fixture(scope="module")
def session(addon_zip, steel_scan, tool_scans, tmp_path_factory):
    work = tmp_path_factory.mktemp("blender")
    result = work / "result.json"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(work / "user"))
    r = subprocess.run([sys.executable, str(ROOT / "tests" / "blender_session.py"), str(addon_zip),
                        str(ROOT / "samples" / "office.laz"), str(work / "out"), str(result), str(STAAL),
                        str(steel_scan), *map(str, tool_scans[:3])],
                       capture_output=True, text=True, timeout=900, env=env, cwd=str(work))
    assert result.exists(), (r.stdout[-2000:], r.stderr[-2000:])
    res = json.loads(result.read_text())
    assert "fatal" not in res, res["fatal"]
    res["work"] = work
    return res


def test_the_extension_installs_from_the_zip_and_enables(session):
    assert session["install"] == ["FINISHED"] and session["enabled"]


def test_imported_scan_is_a_coloured_point_object_within_the_display_budget(session):
    from pcrecon import io

    cloud = io.read(ROOT / "samples" / "office.laz")
    o = session["scan_object"]
    assert o["total"] == len(cloud)
    assert o["vertices"] == min(50_000, len(cloud))
    assert o["has_color"] and "NODES" in o["modifiers"]
    np.testing.assert_allclose(o["offset"], cloud.offset)


def test_build_creates_named_objects_matching_the_report(session):
    report = json.loads((session["work"] / "out" / "report.json").read_text())
    objs = session["objects"]
    roles = [o[1] for o in objs]
    assert roles.count("interior") == 1 and roles.count("wireframe") == 1
    assert roles.count("wall") == len(report["wall_faces"])
    kinds = [op["kind"] for op in report["openings"]]
    assert roles.count("door") == kinds.count("door") and roles.count("window") == kinds.count("window")
    interior = next(o for o in objs if o[1] == "interior")
    # the interior object sits exactly where the report's local bounds say (scan frame)
    b = report["bounds_local"]
    np.testing.assert_allclose(interior[5], np.subtract(b["max"], b["min"]), atol=1e-3)


def test_panel_exports_ifc_dxf_and_obj_with_the_cli_writers(session):
    import ezdxf
    import ifcopenshell

    out = session["work"] / "out"
    assert session["export"] == {"IFC": ["FINISHED"], "DXF": ["FINISHED"], "OBJ": ["FINISHED"]}
    panel, cli = ifcopenshell.open(str(out / "panel.ifc")), ifcopenshell.open(str(out / "model.ifc"))
    for cls in ("IfcWall", "IfcDoor", "IfcWindow", "IfcSpace", "IfcOpeningElement"):
        assert len(panel.by_type(cls)) == len(cli.by_type(cls)), cls
    assert len(panel.by_type("IfcWall")) >= 4
    assert ezdxf.readfile(str(out / "panel.dxf")).audit().has_errors is False
    assert (out / "panel.obj").stat().st_size > 0


def test_deviation_colours_the_scan_and_lists_members_out_of_tolerance(session):
    import ifcopenshell

    assert session["deviation"] == ["FINISHED"], session["deviation_status"]
    design = ifcopenshell.open(str(STAAL))
    # one object per design member (beams and columns of IFC-staal) plus the coloured points
    n_members = len(design.by_type("IfcBeam")) + len(design.by_type("IfcColumn"))
    names = session["deviation_objects"]
    assert "Deviation" in names and len([n for n in names if n.startswith(("IfcBeam", "IfcColumn"))]) >= n_members
    assert session["deviation_points"] > 1000
    members = session["members"]
    # the simulator moved 5 members by 15-50 mm and bent 2: they must be listed
    assert 5 <= len(members) <= 20
    assert all(m[2] >= 0.0 and m[3] in names for m in members)
    assert "blue" in session["legend"] and "red" in session["legend"]


def test_clicking_a_member_selects_and_frames_its_object(session):
    members = session["members"]
    assert session["selected_after_click"] == members[min(1, len(members) - 1)][3]
    assert session["select_op"] == ["FINISHED"] and session["selected_after_op"] == members[0][3]


def test_edges_tool_shows_the_line_frame_as_edge_meshes(session):
    t = session["tools"]["pcrecon edges"]
    assert t["op"] == ["FINISHED"]
    n_edges = sum(o[3] for o in t["objects"])
    assert n_edges >= 10 and all(o[1] == "edges" and o[4] == 0 for o in t["objects"])
    assert f"{n_edges} edge segments" == t["status"]


def test_scaffold_tool_shows_one_object_per_tube_and_toeboard(session, tool_scans):
    t = session["tools"]["pcrecon scaffold"]
    assert t["op"] == ["FINISHED"]
    roles = [o[1] for o in t["objects"]]
    # exactly what the CLI writer wrote for the same run (accuracy is tests/test_scaffold*.py's job)
    written = json.loads((session["work"] / "out" / "scaffold_scaffold" / "scaffold.json").read_text())
    assert roles.count("tube") == len(written["tubes"]) and roles.count("toeboard") == len(written["toeboards"])
    assert roles.count("tube") >= 0.9 * len(tool_scans[3].tubes)
    assert all(o[2] == 16 and o[4] == 10 for o in t["objects"] if o[1] == "tube")  # 8-sided closed prisms


def test_facades_tool_shows_facade_border_polygons(session):
    t = session["tools"]["pcrecon facades"]
    assert t["op"] == ["FINISHED"]
    facades = [o for o in t["objects"] if o[1] == "facade"]
    assert len(facades) >= 1 and all(o[4] == 1 and o[2] >= 3 for o in facades)


def test_operator_errors_are_reported_not_raised(session):
    assert "nope.laz" in session["errors"]["missing_scan"]
    assert "nope.laz" in session["errors"]["build_missing"]
    assert "Traceback" not in session["errors"]["missing_scan"]
    assert "nodesign.ifc" in session["errors"]["deviation_missing"]


def test_a_render_of_the_result_is_kept_for_people_to_look_at(session):
    import shutil

    assert "render_error" not in session, session.get("render_error")
    png = Path(session["render"])
    assert png.stat().st_size > 10_000
    art = ROOT / "build" / "test-artifacts"
    art.mkdir(parents=True, exist_ok=True)
    shutil.copy(png, art / "blender_build_office.png")


def test_the_addon_disables_cleanly(session):
    assert session["disabled_clean"] and session["ops_gone"]


def test_build_workflow_runs_without_open3d_as_in_blender_5_1(tmp_path):
    # Blender 5.1+ embeds Python 3.13, for which Open3D has no wheels: build must not need it.
    code = ("import sys; sys.modules['open3d'] = None\n"
            "from pcrecon.workflows.build import build\n"
            f"m = build({str(ROOT / 'samples' / 'office.laz')!r}, outdir={str(tmp_path / 'out')!r})\n"
            "print(len(m.wall_faces), len(m.openings))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    walls, openings = map(int, r.stdout.split())
    assert walls >= 4 and openings >= 3
    assert (tmp_path / "out" / "model.ifc").exists()
