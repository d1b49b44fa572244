"""``pcrecon-ifc build``: outputs, options, errors (in-process through the dispatcher)."""

import json
import sys

import numpy as np
import pytest

from pcrecon import synth
from pcrecon.cli import main


@pytest.fixture(scope="module")
def scan_path(tmp_path_factory):
    d = tmp_path_factory.mktemp("scan")
    cloud, gt = synth.scan(synth.georef_room(seed=0), seed=0, step_deg=1.0)
    path = d / "room.laz"
    synth.write_scan(path, cloud, gt)
    return path, gt


def test_build_writes_every_output_into_the_default_outdir(scan_path, capsys):
    path, gt = scan_path
    rc = main(["build", str(path), "--quiet"])
    assert rc == 0
    out = path.with_name("room_bim")
    for name in ("model.obj", "wireframe.dxf", "report.json", "plan.png", "model.ifc"):
        assert (out / name).stat().st_size > 0, name
    printed = capsys.readouterr().out
    assert str(out.resolve()) in printed and "8 corners" in printed
    rep = json.loads((out / "report.json").read_text())
    assert rep["extra"]["skipped"] == []
    corners = np.asarray(rep["corners"])
    assert gt.match_corners(corners)["recall"] == 1.0
    assert rep["parameters"]["grid_xy"] > 0 and rep["parameters"]["wall_buffer"] == 0.2
    assert rep["counts"]["doors"] + rep["counts"]["windows"] == len(gt.openings)
    # the model is in the scan's own coordinates: global = local + offset
    assert np.allclose(rep["frame"]["offset"], gt.offset)


def test_options_are_applied_and_recorded(scan_path, tmp_path):
    path, gt = scan_path
    out = tmp_path / "o"
    rc = main(["build", str(path), "-o", str(out), "--grid-xy", "0.03", "--dp-xz", "0.05", "--no-openings",
               "--no-ifc", "--quiet"])
    assert rc == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["parameters"]["grid_xy"] == 0.03 and rep["parameters"]["dp_xz"] == 0.05
    assert rep["parameters"]["openings"] is False and rep["counts"]["doors"] == 0
    assert not (out / "model.ifc").exists()


def test_ifc2x3_schema_is_passed_to_the_ifc_writer(scan_path, tmp_path):
    path, _ = scan_path
    out = tmp_path / "x3"
    assert main(["build", str(path), "-o", str(out), "--schema", "IFC2X3", "--wall-thickness", "0.3",
                 "--no-openings", "--quiet"]) == 0
    head = (out / "model.ifc").read_text()[:2000]
    assert "IFC2X3" in head


def test_input_that_cannot_be_modelled_exits_2_without_traceback_or_outdir(tmp_path, capsys):
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    p = tmp_path / "tiny.ply"
    io.write(p, PointCloud(np.random.default_rng(0).random((100, 3))))
    out = tmp_path / "tiny_out"
    rc = main(["build", str(p), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("pcrecon-ifc: error:") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()
    assert [x.name for x in tmp_path.iterdir()] == ["tiny.ply"]  # no temporary leftovers


def test_missing_file_and_bad_option_values_exit_2(tmp_path, capsys):
    assert main(["build", str(tmp_path / "nope.laz")]) == 2
    assert main(["build", str(tmp_path / "nope.laz"), "--grid-xy", "abc"]) == 2
    capsys.readouterr()


def test_a_failed_run_leaves_an_existing_good_outdir_untouched(scan_path, tmp_path):
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    path, _ = scan_path
    out = tmp_path / "keep"
    assert main(["build", str(path), "-o", str(out), "--no-ifc", "--no-openings", "--quiet"]) == 0
    before = (out / "report.json").read_bytes()
    bad = tmp_path / "wall.ply"
    rng = np.random.default_rng(1)
    io.write(bad, PointCloud(np.c_[rng.random(20000) * 5, rng.normal(0, 0.002, 20000), rng.random(20000) * 3]))
    assert main(["build", str(bad), "-o", str(out), "--quiet"]) == 2
    assert (out / "report.json").read_bytes() == before


def test_workflow_reports_progress_and_notes_a_missing_exporter(scan_path, tmp_path, monkeypatch):
    from pcrecon.workflows import build as wb

    path, gt = scan_path
    monkeypatch.setitem(wb.OUTPUTS, "extra.xyz", ("pcrecon.export.not_written_yet", "write_xyz"))
    seen = []
    model = wb.build(path, tmp_path / "p", params={"openings": False}, ifc=False,
                     progress=lambda stage, f: seen.append((stage, f)))
    fr = [f for _, f in seen]
    assert fr == sorted(fr) and fr[0] == 0.0 and fr[-1] == 1.0
    rep = json.loads((tmp_path / "p" / "report.json").read_text())
    assert any("extra.xyz" in s for s in rep["extra"]["skipped"])
    assert "extra.xyz" not in model.stats["outputs"]
    assert gt.match_corners(model.corners)["recall"] == 1.0


def test_build_of_an_in_memory_cloud_without_outdir_only_reconstructs(scan_path):
    from pcrecon import io
    from pcrecon.workflows.build import build

    path, gt = scan_path
    model = build(io.read(path), write=False)
    assert gt.match_corners(model.corners)["precision"] == 1.0
    assert "outputs" not in model.stats


def test_writer_processes_write_the_same_files_as_in_process_writing(scan_path, tmp_path):
    from pcrecon.workflows.build import build

    path, _ = scan_path
    build(path, tmp_path / "a", processes=False)
    build(path, tmp_path / "b", processes=True)
    for name in ("model.ifc", "wireframe.dxf", "model.obj", "plan.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_a_writer_failing_in_its_process_exits_2_and_leaves_no_outdir(scan_path, tmp_path, monkeypatch, capsys):
    import pcrecon.export.ifc as ifc
    from pcrecon.errors import IfcError

    def broken(*args, **kwargs):
        raise IfcError("simulated writer failure")

    monkeypatch.setattr(ifc, "write_ifc", broken)  # inherited by the forked writer
    path, _ = scan_path
    out = tmp_path / "never"
    assert main(["build", str(path), "-o", str(out), "--quiet"]) == 2
    assert "simulated writer failure" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.iterdir())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="writer processes are Linux only")
def test_no_writer_process_is_started_when_no_ifc_is_asked_for():
    from pcrecon.workflows.build import _Writers

    # (a process importing ifcopenshell, ~0.3 s of CPU, would compete with the build for nothing)
    w = _Writers(["model.obj", "wireframe.dxf", "plan.png"])
    try:
        assert w.pools == []
    finally:
        w.close()
    w = _Writers(["model.obj", "model.ifc"])
    try:
        assert [outs for outs, _ in w.pools] == [("model.ifc",)]
    finally:
        w.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="writer processes are Linux only")
def test_writer_processes_end_when_the_build_process_is_killed():
    import os
    import signal
    import subprocess
    import time

    # a build process with its writer processes started, killed as the OOM killer would
    code = ("import sys, time\nfrom pcrecon.workflows.build import _Writers\nw = _Writers(['model.ifc'])\n"
            "print(' '.join(str(p) for _, pool in w.pools for p in pool._processes), flush=True)\n"
            "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    kids = [int(p) for p in proc.stdout.readline().split()]
    assert len(kids) == 1  # the IFC writer (the other outputs are written by the build process)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()

    def alive(pid):
        try:
            with open(f"/proc/{pid}/stat") as fh:
                return fh.read().split(")")[-1].split()[0] != "Z"
        except FileNotFoundError:
            return False

    deadline = time.monotonic() + 10
    while any(alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(k) for k in kids)


def test_a_stations_file_sets_the_scanner_positions_and_a_bad_one_exits_2(scan_path, tmp_path, capsys):
    path, gt = scan_path
    st_file = tmp_path / "stations.txt"
    st_file.write_text("".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in gt.stations + gt.offset))
    out = tmp_path / "st"
    assert main(["build", str(path), "-o", str(out), "--stations", str(st_file), "--no-ifc", "--quiet"]) == 0
    rep = json.loads((out / "report.json").read_text())
    used = rep["stats"]["stations"] if "stats" in rep else rep["stations"]
    assert used["estimated"] is False
    assert np.allclose(np.asarray(used["positions"]), gt.stations, atol=1e-3)
    assert gt.match_corners(np.asarray(rep["corners"]))["recall"] == 1.0
    capsys.readouterr()
    st_file.write_text("1 2\n")
    assert main(["build", str(path), "-o", str(tmp_path / "bad"), "--stations", str(st_file), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(st_file) in err[0]
    assert not (tmp_path / "bad").exists()
