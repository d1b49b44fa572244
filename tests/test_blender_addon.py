"""The Blender add-on, driven headless in the bpy module (Blender 5.0.1 as a Python module).

The extension zip is built with Blender's own blender_ext.py (validate + build),
installed like a user would (extensions.package_install_files), enabled, and every
operator run on a bundled sample; then it is disabled.  bpy runs in a subprocess
with its own user-resource folder so nothing leaks into the test process or $HOME.
"""

from __future__ import annotations

import json
import os
import re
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


def test_deviation_points_have_the_clis_colours():
    from types import SimpleNamespace

    from pcrecon.deviation.report import RAMP, deviation_colors

    from core import deviation as core_dev

    d = np.array([-0.05, -0.01, 0.0, 0.01, 0.05, np.nan])
    res = SimpleNamespace(xyz=np.zeros((6, 3)), distance=d, tolerance=0.01)
    xyz, rgba, limit = core_dev.deviation_points(res, np.zeros(3))
    assert limit == RAMP * 0.01
    # what the viewport shows (linear -> sRGB) is what deviation.ply and heatmap.png show
    srgb = np.where(rgba[:, :3] <= 0.0031308, 12.92 * rgba[:, :3], 1.055 * rgba[:, :3] ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(srgb, deviation_colors(d, limit), atol=1e-4)
    assert srgb[0, 2] > srgb[0, 0] and srgb[4, 0] > srgb[4, 2]  # blue below, red above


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


def _stuck_in_c(outdir, progress=None):
    """A workflow inside a long C call when cancelled (SIGTERM never reaches its Python), with its
    temporary output folder and lock open, as pcrecon.io.atomic makes them."""
    import signal
    import time

    from pcrecon.io.atomic import atomic_dir, claim_outputs

    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    with claim_outputs(outdir, outputs=["a.txt"]), atomic_dir(outdir) as tmp:
        (tmp / "a.txt").write_text("half")
        progress("writing", 0.5)
        time.sleep(60)


def _wait_for_stage(job, stage, timeout=60.0):
    import time

    t = time.perf_counter()
    while job.stage != stage and not job.done and time.perf_counter() - t < timeout:
        time.sleep(0.01)
    assert job.stage == stage, (job.stage, job.error)


def test_a_worker_process_is_ended_at_once_inside_a_stage_and_its_temporaries_removed(tmp_path):
    import time

    outdir = tmp_path / "out"
    job = core_jobs.ProcessJob(_stuck_in_c, str(outdir), watch=[outdir]).start()
    _wait_for_stage(job, "writing")
    leftovers = sorted(p.name for p in tmp_path.iterdir())
    assert any(n.endswith(".tmp") for n in leftovers) and any(n.endswith(".pcrecon-lock") for n in leftovers)
    t = time.perf_counter()
    job.cancel()
    dt = time.perf_counter() - t
    # SIGTERM ignored: killed after the grace period, and the parent removes what it left
    assert dt < core_jobs.TERM_GRACE_S + 0.6, dt
    assert job.done and job.cancelled and not job.alive and job.proc.returncode < 0
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no temporary folder, no lock, no outdir


def test_a_cancelled_build_worker_stops_within_a_second_and_writes_nothing(tmp_path):
    import time

    from pcrecon.workflows.build import build

    outdir = tmp_path / "out"
    job = core_jobs.ProcessJob(build, str(ROOT / "samples" / "office.laz"), outdir=str(outdir), watch=[outdir])
    job.start()
    _wait_for_stage(job, "pose normalisation")  # inside the reconstruction, seconds from a stage end
    t = time.perf_counter()
    job.cancel()
    dt = time.perf_counter() - t
    assert dt < 1.0 and job.cancelled and not job.alive and job.result is None, dt
    assert job.proc.returncode == 143  # it ended on SIGTERM itself: its finally blocks ran
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    # the same job run to its end: a result the parent can use, the outputs written
    model = core_jobs.ProcessJob(build, str(ROOT / "samples" / "office.laz"), outdir=str(outdir)).run()
    assert len(model.wall_faces) >= 4 and (outdir / "model.ifc").exists()


def test_jobs_run_in_a_process_where_blender_has_a_python_and_in_a_thread_where_not(monkeypatch):
    from pcrecon.workflows.edges import run_edges

    assert isinstance(core_jobs.make(run_edges, "a.laz", "out"), core_jobs.ProcessJob)  # this Python
    monkeypatch.setattr(sys, "executable", "/opt/blender-5.0/blender")  # an embedded Python only
    job = core_jobs.make(run_edges, "a.laz", "out")
    assert type(job) is core_jobs.Job  # cancelled at the workflow's next progress report


def test_a_worker_error_reaches_the_user_as_one_line(tmp_path):
    from pcrecon.workflows.edges import run_edges

    job = core_jobs.ProcessJob(run_edges, str(tmp_path / "nope.laz"), str(tmp_path / "out"))
    with pytest.raises(Exception) as info:
        job.run()
    assert "nope.laz" in core_jobs.error_message(info.value) and "\n" not in core_jobs.error_message(info.value)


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
    # Linux gets Open3D's CPU build (105 MB, not the 400 MB CUDA one), others the only one there is
    assert "open3d-cpu" in names["linux-x64"] and "open3d" in names["windows-x64"] | names["macos-arm64"]
    assert names["macos-arm64"] - {"open3d"} == names["linux-x64"] - {"pykdtree", "open3d-cpu"}


def test_the_zips_bundle_what_the_tools_need_and_nothing_blender_ships_or_no_tool_uses():
    import build_extension

    for py in ("3.11", "3.13"):
        names = {n for n, _ in build_extension.closure("linux-x64", py)}
        assert {"lazrs", "laspy", "open3d-cpu", "numba", "llvmlite", "ifcopenshell", "scipy"} <= names
        assert not names & {"numpy", "requests", "trimesh", "scikit-learn", "dask", "distributed", "bpy"}
        # open3d's web-visualizer requirements are not what `import open3d` needs
        assert not names & {"flask", "nbformat", "ipywidgets", "configargparse"}


def test_each_python_gets_its_own_blender_range():
    import tomllib

    import build_extension

    m311 = tomllib.loads(build_extension.manifest_text("linux-x64", "3.11", ["./a.whl"]))
    m313 = tomllib.loads(build_extension.manifest_text("linux-x64", "3.13", ["./a.whl"]))
    assert (m311["blender_version_min"], m311["blender_version_max"]) == ("4.2.0", "5.1.0")
    assert m313["blender_version_min"] == "5.1.0" and "blender_version_max" not in m313
    assert m311["platforms"] == ["linux-x64"]
    assert build_extension.zip_name("linux-x64", "3.11") != build_extension.zip_name("linux-x64", "3.13")


def test_an_import_error_names_the_missing_package():
    msg = core_jobs.error_message(ModuleNotFoundError("No module named 'open3d'", name="open3d"))
    assert "needs open3d" in msg and "bundle.json" in msg


def test_a_tool_whose_module_is_missing_is_disabled_with_the_reason(monkeypatch):
    from core import capabilities

    monkeypatch.setattr(capabilities, "_importable", lambda m: m != "lazrs")
    monkeypatch.setattr(capabilities, "_bundle", lambda: {"platform": "linux-x64", "python": "3.13",
                                                          "missing": {"lazrs": "no wheel of lazrs==0.8.2"}})
    assert capabilities.missing("build") is None and capabilities.missing("import", "a.las") is None
    assert "no wheel of lazrs" in capabilities.missing("import", "a.laz")
    assert "lazrs" in capabilities.missing("scaffold") and "lazrs" in capabilities.missing("facades")


def test_the_stored_model_round_trips_and_scene_moves_reach_the_model():
    from pcrecon.workflows.build import build

    from core import model_store

    model = build(str(ROOT / "samples" / "office.laz"), write=False)
    back = model_store.from_json(model_store.to_json(model))
    for a, b in zip(model.wall_faces, back.wall_faces):
        np.testing.assert_array_equal(a.corners, b.corners)
    assert [o.kind for o in back.openings] == [o.kind for o in model.openings]
    keys = model_store.keys(model)
    specs = core_model.meshes_from_model(model, 0.2)
    assert set(keys) == {s.name for s in specs}  # every object Build makes has its key
    m = np.eye(4)
    m[:3, 3] = [0.3, 0.0, 0.0]
    objs = [model_store.SceneObject(n, k, m if k == "wall:0" else np.eye(4)) for n, k in keys.items()
            if k != "opening:0"]
    moved, notes = model_store.model_from_scene(model, objs)
    np.testing.assert_allclose(moved.wall_faces[0].corners, np.asarray(model.wall_faces[0].corners) + [0.3, 0, 0])
    np.testing.assert_array_equal(moved.wall_faces[1].corners, model.wall_faces[1].corners)
    assert len(moved.openings) == len(model.openings) - 1
    assert any("wireframe" in n for n in notes)


def test_walls_close_their_outer_corners():
    from pcrecon.workflows.build import build

    model = build(str(ROOT / "samples" / "office.laz"), write=False)
    walls = [s for s in core_model.meshes_from_model(model, 0.2) if s.role == "wall"]
    convex = core_model._convex_ends(model.wall_faces)
    outer = {s.name: s.vertices[4:6] for s in walls}  # outer face, bottom-left and bottom-right
    met = 0
    for s, wf in zip(walls, model.wall_faces):
        for end, is_convex in enumerate(convex[wf.id]):
            if not is_convex:
                continue
            p = outer[s.name][end]
            others = np.array([v for n, vs in outer.items() if n != s.name for v in vs])
            # at an outer corner the two slabs' outer faces meet in one edge: no slit
            assert np.linalg.norm(others - p, axis=1).min() < 1e-6, (s.name, end)
            met += 1
    assert met >= 4  # a room has at least four outer corners


def test_points_are_drawn_as_coloured_tetrahedra():
    xyz = np.random.default_rng(0).uniform(0, 1, (100, 3))
    rgba = np.tile([1, 0, 0, 1], (100, 1))
    v, f, c, r = core_scan.tetrahedra(xyz, rgba)
    assert v.shape == (400, 3) and f.shape == (400, 3) and c.shape == (400, 4) and f.max() == 399
    np.testing.assert_allclose(v.reshape(100, 4, 3).mean(axis=1), xyz, atol=1e-6)
    assert 0.003 <= r <= 0.05


# ------------------------------------------------------------ in Blender
#: what Blender ships in its own site-packages (the isolated "Blender" gets these and bpy only)
BLENDER_SITE = ("bpy", "numpy", "numpy.libs", "requests", "certifi", "charset_normalizer", "idna", "urllib3",
                "zstandard", "cython", "Cython")


def _cached_zip(platform: str, python: str, lite: bool) -> Path:
    """The zip for (platform, python), built once per content (build/blender-zips/<key>/)."""
    import build_extension

    key = build_extension.source_key(platform, python, lite)
    out = ROOT / "build" / "blender-zips" / key
    z = out / build_extension.zip_name(platform, python, lite)
    if not z.exists():
        r = subprocess.run([sys.executable, str(ROOT / "blender_addon" / "build_extension.py"), "--platform", platform,
                            "--python", python, *(["--lite"] if lite else []), "-o", str(out)],
                           capture_output=True, text=True, timeout=1800)
        assert r.returncode == 0, r.stderr[-3000:]
    return z


@pytest.fixture(scope="module")
def addon_zip():
    pytest.importorskip("bpy")  # bpy==5.0.1 is a test dependency: installed by make test
    return _cached_zip("linux-x64", f"{sys.version_info.major}.{sys.version_info.minor}", False)


@pytest.fixture(scope="module")
def blender_site():
    """A folder with only bpy and the packages Blender ships (symlinks into the venv, made once)."""
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None:
        pytest.skip("bpy not installed")
    sp = Path(spec.origin).parent.parent
    site = ROOT / "build" / "blender-site" / sp.name
    site.mkdir(parents=True, exist_ok=True)
    for entry in sorted(sp.iterdir()):
        base = re.split(r"-\d", entry.name)[0] if entry.name.endswith(".dist-info") else entry.name.split(".py")[0]
        if base in BLENDER_SITE or (base == "numpy.libs" and entry.name == "numpy.libs"):
            link = site / entry.name
            if not link.is_symlink():
                link.symlink_to(entry)
    return site


STAAL = ROOT.parent / "shared" / "data" / "ifc" / "IFC-staal.ifc"
REAL_SCAN = ROOT.parent / "shared" / "data" / "scans" / "room_scan1.pcd"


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
def session(addon_zip, blender_site, steel_scan, tool_scans, tmp_path_factory):
    work = tmp_path_factory.mktemp("blender")
    (work / "out").mkdir()
    cfg = {"blender_site": str(blender_site), "zip": str(addon_zip), "office": str(ROOT / "samples" / "office.laz"),
           "real_scan": str(REAL_SCAN), "outdir": str(work / "out"), "result": str(work / "result.json"),
           "design": str(STAAL), "steel_scan": str(steel_scan), "edges_scan": str(tool_scans[0]),
           "scaffold_scan": str(tool_scans[1]), "facade_scan": str(tool_scans[2]),
           "zip_py313": str(_cached_zip("linux-x64", "3.13", True))}
    (work / "config.json").write_text(json.dumps(cfg))
    # no PYTHON* variables (-I ignores them anyway), user resources in the test folder
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(BLENDER_USER_RESOURCES=str(work / "user"), HOME=str(work / "home"))
    base = Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    r = subprocess.run([str(base), "-I", "-S", str(ROOT / "tests" / "blender_session.py"), str(work / "config.json")],
                       capture_output=True, text=True, timeout=1500, env=env, cwd=str(work))
    result = work / "result.json"
    assert result.exists(), (r.stdout[-3000:], r.stderr[-3000:])
    res = json.loads(result.read_text())
    (work / "session.log").write_text(r.stdout + r.stderr)
    assert "fatal" not in res, (res["fatal"], r.stdout[-3000:])
    res["work"] = work
    return res


def test_the_blender_interpreter_has_nothing_of_the_project_until_the_zip_is_installed(session):
    assert not any(session["before"].values()), session["before"]
    assert not any(p.startswith(str(ROOT)) and "blender-site" not in p for p in session["sys_path_before"])
    assert not any("site-packages" in p and "blender-site" not in p for p in session["sys_path_before"])
    assert session["install"] == ["FINISHED"] and session["enabled"]
    user = str(session["work"] / "user")
    # pcrecon, lazrs and Open3D now come from the extension's own wheels
    assert all(f.startswith(user) for f in session["after"].values()), session["after"]


def test_install_size_and_enable_time_are_within_budget(session):
    import build_extension

    mb = sum(session["installed_bytes"].values()) / 1e6
    assert mb <= build_extension.BUDGET_INSTALLED_MB, mb
    st = session["startup"]
    assert all(r[1] == "True" for r in st["with"]) and all(r[1] == "False" for r in st["without"]), st
    cost = min(float(r[0]) for r in st["with"]) - min(float(r[0]) for r in st["without"])
    assert cost < 2.0, st  # what the extension adds to every Blender start


def test_imported_laz_scan_is_a_coloured_point_object_within_the_display_budget(session):
    from pcrecon import io

    cloud = io.read(ROOT / "samples" / "office.laz")
    o = session["scan_object"]
    assert session["import"] == ["FINISHED"]
    assert o["total"] == len(cloud) and o["shown"] == min(50_000, len(cloud))
    assert o["vertices"] == 4 * o["shown"] and o["has_color"]
    np.testing.assert_allclose(o["offset"], cloud.offset)


def test_build_creates_class_collections_and_objects_matching_the_report(session):
    report = json.loads((session["work"] / "out" / "report.json").read_text())
    objs = session["objects"]
    roles = [o[1] for o in objs]
    assert roles.count("interior") == 1 and roles.count("wireframe") == 1
    assert roles.count("wall") == len(report["wall_faces"])
    kinds = [op["kind"] for op in report["openings"]]
    assert roles.count("door") == kinds.count("door") and roles.count("window") == kinds.count("window")
    interior = next(o for o in objs if o[1] == "interior")
    b = report["bounds_local"]  # the interior sits where the report's local bounds say (scan frame)
    np.testing.assert_allclose(interior[5], np.subtract(b["max"], b["min"]), atol=1e-3)
    assert {"pcrecon Walls", "pcrecon Floors", "pcrecon Ceilings"} <= set(session["model_collections"])
    for o in objs:
        assert o[6] == {"wall": "pcrecon Walls", "door": "pcrecon Doors", "window": "pcrecon Windows",
                        "floor": "pcrecon Floors", "ceiling": "pcrecon Ceilings", "interior": "pcrecon Space",
                        "wireframe": "pcrecon Wireframe"}[o[1]]
        assert o[8] == (o[1] in ("ceiling", "interior"))  # hidden in renders: ceiling, room volume
        if o[1] in ("door", "window"):
            assert o[9].startswith("Wall ")  # openings move with their wall


def test_a_workbench_render_of_the_build_shows_the_element_colours(session):
    px = session["build_pixels"]
    assert px["wall"] > 0.02 * px["total"], px
    assert px["floor"] > 0.01 * px["total"], px
    assert px["door"] + px["window"] > 200, px
    assert px["ceiling"] < 0.01 * px["total"], px  # hidden


def test_panel_exports_ifc_dxf_and_obj_with_the_cli_writers(session):
    import ezdxf
    import ifcopenshell

    out = session["work"] / "out"
    assert session["export_poll_before_build"] is False
    assert session["export"] == {"IFC": ["FINISHED"], "DXF": ["FINISHED"], "OBJ": ["FINISHED"]}
    panel, cli = ifcopenshell.open(str(out / "panel.ifc")), ifcopenshell.open(str(out / "model.ifc"))
    for cls in ("IfcWall", "IfcDoor", "IfcWindow", "IfcSpace", "IfcOpeningElement"):
        assert len(panel.by_type(cls)) == len(cli.by_type(cls)), cls
    assert len(panel.by_type("IfcWall")) >= 4
    # dated like the CLI's: the scan file's time, not the 2000-01-01 fallback
    assert panel.header.file_name.time_stamp == cli.header.file_name.time_stamp
    assert not panel.header.file_name.time_stamp.startswith("2000-01-01")
    assert ezdxf.readfile(str(out / "panel.dxf")).audit().has_errors is False
    assert (out / "panel.obj").stat().st_size > 0


def _wall_origins(path):
    import ifcopenshell
    import ifcopenshell.util.placement as pl

    f = ifcopenshell.open(str(path))
    return f, np.array(sorted(pl.get_local_placement(w.ObjectPlacement)[:3, 3].round(4).tolist()
                              for w in f.by_type("IfcWall")))


def test_a_reopened_file_exports_what_it_shows_moved_wall_deleted_door_and_the_edit_it_cannot_carry(session):
    out = session["work"] / "out"
    assert session["export_reloaded"] == ["FINISHED"] and session["export_moved"] == ["FINISHED"]
    built, a = _wall_origins(out / "panel.ifc")
    reloaded, b = _wall_origins(out / "reloaded.ifc")
    np.testing.assert_allclose(a, b, atol=1e-4)  # save + reload (and a renamed scene) export the same
    moved, c = _wall_origins(out / "moved.ifc")
    assert len(c) == len(a)
    # exactly one wall moved, by the 0.3 m the test moved it outwards
    d = [np.linalg.norm(c - p, axis=1).min() for p in a]
    assert sum(x > 1e-3 for x in d) == 1, d
    assert abs(max(d) - 0.3) < 2e-3, d
    n_doors = len(built.by_type("IfcDoor"))
    assert len(moved.by_type("IfcDoor")) == n_doors - (1 if session["deleted_door"] else 0)
    assert "mesh edits are not exported" in session["export_notes"]


def test_a_real_scan_builds_and_exports_in_the_isolated_blender(session):
    import ifcopenshell

    assert session["real_import"] == ["FINISHED"] and session["real_build"] == ["FINISHED"], session["real_status"]
    assert session["real_export"] == ["FINISHED"]
    assert len(ifcopenshell.open(str(session["work"] / "out" / "real" / "panel.ifc")).by_type("IfcWall")) >= 4


def test_deviation_colours_the_scan_and_lists_members_as_the_cli_does(session):
    import ifcopenshell

    assert session["deviation"] == ["FINISHED"], session["deviation_status"]
    design = ifcopenshell.open(str(STAAL))
    n_members = len(design.by_type("IfcBeam")) + len(design.by_type("IfcColumn"))
    names = session["deviation_objects"]
    assert "Deviation" in names and len([n for n in names if n.startswith(("IfcBeam", "IfcColumn"))]) >= n_members
    assert session["deviation_points"] > 1000
    members = session["members"]
    # the simulator moved 5 members by 15-50 mm and bent 2: they must be listed
    assert 5 <= len(members) <= 20
    assert all(m[2] > 0.01 and m[3] in names for m in members)  # never "0 mm" for a flagged member
    # the same members as the CLI's deviation.json says are out of tolerance
    written = json.loads(next((session["work"] / "out").glob("*_deviation/members.json")).read_text())
    cli = {m["guid"] for m in written["members"] if m["status"] == "out of tolerance"}
    assert {m[0] for m in members} == cli
    assert "blue" in session["legend"] and "red" in session["legend"]
    assert session["scan_registered"] and session["scan_vs_deviation_centre_m"] < 0.5
    assert session["report_poll"] is True


def test_a_workbench_render_of_the_deviation_shows_the_heat_map(session):
    px = session["deviation_pixels"]
    # both signs present in the overview: this scan's deviations are mostly positive (members
    # moved off their design faces; about 5 000 points beyond +5 mm, 140 beyond -5 mm since the
    # per-station side of each plate is known), so blue is a small share of red
    assert px["red"] > 50 and px["blue"] > 10, px
    close = session["deviation_closeup_pixels"]  # the worst member, framed: it reads red or blue
    assert close["red"] + close["blue"] > 0.01 * close["total"], close


def test_clicking_a_member_selects_and_frames_its_object(session):
    members = session["members"]
    assert session["selected_after_click"] == members[min(1, len(members) - 1)][3]
    assert session["select_op"] == ["FINISHED"] and session["selected_after_op"] == members[0][3]


def test_edges_tool_shows_the_line_frame_as_edge_meshes(session):
    t = session["tools"]["pcrecon edges"]
    assert t["op"] == ["FINISHED"], t
    n_edges = sum(o[3] for o in t["objects"])
    assert n_edges >= 10 and all(o[1] == "edges" and o[4] == 0 for o in t["objects"])
    assert f"{n_edges} edge segments" == t["status"]


def test_a_tool_run_from_the_ui_shows_its_progress_and_applies_its_result_on_the_last_tick(session):
    shown = session["modal_statuses"]["pcrecon.edges"]  # (the edges tool above ran this way)
    progress = [st for st in shown if st.startswith("pcrecon: ") and st.endswith("%) - Esc to cancel")]
    assert len(progress) >= 2 and len(set(progress)) >= 2, shown  # the line moves
    assert shown[-1].endswith("edge segments"), shown


def test_scaffold_tool_shows_one_object_per_tube_and_toeboard(session, tool_scans):
    t = session["tools"]["pcrecon scaffold"]
    assert t["op"] == ["FINISHED"], t
    roles = [o[1] for o in t["objects"]]
    written = json.loads((session["work"] / "out" / "scaffold_scaffold" / "scaffold.json").read_text())
    assert roles.count("tube") == len(written["tubes"]) and roles.count("toeboard") == len(written["toeboards"])
    assert roles.count("tube") >= 0.9 * len(tool_scans[3].tubes)
    assert all(o[2] == 16 and o[4] == 10 for o in t["objects"] if o[1] == "tube")  # 8-sided closed prisms
    assert (session["work"] / "out" / "scaffold_scaffold" / "building_only.laz").exists()  # lazrs wrote it


def test_facades_tool_shows_facade_border_polygons(session):
    t = session["tools"]["pcrecon facades"]
    assert t["op"] == ["FINISHED"], t
    facades = [o for o in t["objects"] if o[1] == "facade"]
    assert len(facades) >= 1 and all(o[4] == 1 and o[2] >= 3 for o in facades)


def test_undo_takes_the_build_back_and_redo_brings_it_again(session):
    u = session["undo"]
    assert session["real_build"] == ["FINISHED"] and u["undo"] == ["FINISHED"]
    built, imported = u["built"], u["imported"]
    # the build added the model (objects, collections, the stored model text) and hid the scan
    assert len(built["objects"]) > len(imported["objects"]) + 4
    assert "pcrecon model.json" in built["texts"] and "pcrecon model.json" not in imported["texts"]
    assert built["hidden"] and not imported["hidden"]
    assert u["after_undo"] == imported  # one undo: exactly the imported scan, nothing of the build
    assert u["export_poll_after_undo"] is False
    assert "no model in this file: run Build Model first" in u["export_message_after_undo"]
    assert u["after_second_undo"]["objects"] == u["empty"]["objects"] == []  # and the import is undone too
    assert u["redo"] == ["FINISHED", "FINISHED"] and u["after_redo"] == built
    assert session["real_export"] == ["FINISHED"]  # the redone model exports


def test_poll_says_why_a_tool_cannot_run(session):
    # shown by Blender as the button's tooltip; a script's call raises with it
    assert "Build Model is running (Esc cancels it)" in session["poll_message_while_busy"]
    assert "poll()" in session["poll_message_while_busy"]


@pytest.mark.parametrize("tool", ["build", "deviation", "edges", "scaffold", "facades"])
def test_esc_ends_each_tool_within_a_second_and_leaves_the_scene_and_folder_as_they_were(session, tool):
    c = session["cancel"][tool]
    assert c["kind"] == "ProcessJob" and c["alive_before"], c  # a real worker, inside its work
    assert c["stage"] not in ("starting", "done", "cancelled", "failed"), c
    assert c["answer"] == ["CANCELLED"] and c["reports"] == [f"{c['reports'][0].split(' cancelled')[0]} cancelled"]
    # operator returned and worker gone within a second (1.5 s: a loaded 2-core machine)
    assert c["seconds"] < 1.5 and c["worker_gone"] and c["returncode"] is not None, c
    assert c["returncode"] in (143, -9), c  # ended on SIGTERM, or killed after the grace period
    assert c["busy_after"] is None  # the next job can start at once
    assert c["scene_unchanged"] and c["files_added"] == [] and c["around_added"] == [], c


def test_operators_undo_poll_one_job_and_menus(session):
    assert all(session["undo_flags"][k] for k in ("pcrecon.import_scan", "pcrecon.build_model", "pcrecon.deviation",
                                                   "pcrecon.edges", "pcrecon.scaffold", "pcrecon.facades"))
    assert session["menus"] == {"import": True, "export": True}
    assert session["poll_while_busy"] is False and session["poll_after_busy"] is True
    esc = session["esc"]
    assert esc["answer"] == ["CANCELLED"] and esc["seconds"] < 1.0 and esc["worker_still_running"], esc
    assert "still stopping" in esc["busy_message"] and esc["busy_after_worker_stopped"] is None


def test_operator_errors_are_reported_not_raised_and_nothing_is_written_into_the_extension(session):
    assert "nope.laz" in session["errors"]["missing_scan"]
    assert "nope.laz" in session["errors"]["build_missing"]
    assert "Traceback" not in session["errors"]["missing_scan"]
    assert "nodesign.ifc" in session["errors"]["deviation_missing"]
    assert "inside the extension directory" in session["errors"]["output_in_extension"]
    assert session["ext_files_unchanged"], session["ext_files_added"]


def test_renders_are_kept_for_people_to_look_at(session):
    import shutil

    art = ROOT / "build" / "test-artifacts"
    art.mkdir(parents=True, exist_ok=True)
    for name in ("render_build.png", "render_deviation.png", "render_deviation_member.png"):
        png = session["work"] / "out" / name
        assert png.stat().st_size > 5_000
        shutil.copy(png, art / f"blender_{name}")


def test_the_addon_disables_cleanly(session):
    assert session["disabled_clean"] and session["ops_gone"]


def test_the_python_3_13_zip_does_not_install_into_a_python_3_11_blender(session):
    # Blender refuses it (blender_version_min 5.1.0): the installed 3.11 extension stays
    assert session["manifest_after_py313"] == "4.2.0", session["py313_install"]
    assert session["enabled_after_py313"]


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


def test_the_panel_ifc_loads_as_bonsai_loads_a_project(session):
    """Bonsai (the IFC add-on) is not on PyPI ('bonsai' there is an LDAP client), so it cannot be
    installed here: check what its importer needs of a file, with the ifcopenshell it is built on.
    One IfcProject with SI length units, a 3D 'Model' context with a 'Body' subcontext, every
    element in a storey of the Project > Site > Building > Storey tree, unique GlobalIds, and
    geometry for every wall, door, window and slab from ifcopenshell.geom (Bonsai's loader)."""
    import ifcopenshell
    import ifcopenshell.geom
    import ifcopenshell.util.element as ue
    import ifcopenshell.util.representation as ur
    import ifcopenshell.util.unit as uu

    f = ifcopenshell.open(str(session["work"] / "out" / "moved.ifc"))
    assert len(f.by_type("IfcProject")) == 1
    assert uu.calculate_unit_scale(f) == 1.0
    assert ur.get_context(f, "Model", "Body", "MODEL_VIEW") is not None
    gids = [e.GlobalId for e in f.by_type("IfcRoot")]
    assert len(gids) == len(set(gids))
    elements = f.by_type("IfcWall") + f.by_type("IfcDoor") + f.by_type("IfcWindow") + f.by_type("IfcSlab")
    for e in elements:
        storey = ue.get_container(e) or ue.get_container(ue.get_aggregate(e) or e)
        if storey is None and e.is_a("IfcDoor") or e.is_a("IfcWindow"):
            storey = ue.get_container(e) or storey
        assert storey is not None and storey.is_a("IfcBuildingStorey"), e
        assert ue.get_aggregate(ue.get_aggregate(storey)).is_a("IfcSite")
    settings = ifcopenshell.geom.settings()
    shaped = set()
    it = ifcopenshell.geom.iterator(settings, f, 1, include=elements)
    assert it.initialize()
    while True:
        shaped.add(it.get().id)
        if not it.next():
            break
    assert shaped == {e.id() for e in elements}
