"""Hostile output locations, options, signals and concurrent runs.

Promises checked: an input is never among the files a run replaces; the output
location is checked before any work (one line, exit 2); a full disk or an
unwritable folder is one line, exit 2, nothing left; SIGTERM/SIGINT end a run with
exit 143/130, one line, no traceback and no temporary file or folder; a run owns its
output folder (a second concurrent run is refused, the previous output set is
replaced as a whole); options that would allocate without bound are refused with
the limit in the message.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hostile_cases import ROOT, SHARED_DATA, digest, listing, refusal_problems, run_cli
from pcrecon import synth
from pcrecon.cli import main

IFC = SHARED_DATA / "ifc" / "IFC-staal.ifc"


def _room_scan(folder, seed: int, step_deg: float):
    cloud, gt = synth.scan(synth.georef_room(seed=seed), seed=seed, step_deg=step_deg)
    path = folder / "room.laz"
    synth.write_scan(path, cloud, gt)
    return path


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    return _room_scan(tmp_path_factory.mktemp("room"), 0, 1.0)


@pytest.fixture(scope="module")
def medium_room(tmp_path_factory):
    return _room_scan(tmp_path_factory.mktemp("medium"), 1, 0.4)


def _check(argv, capsys, names, expect=2):
    t = time.perf_counter()
    rc = main([str(a) for a in argv])
    dt = time.perf_counter() - t
    err = capsys.readouterr().err
    return refusal_problems(rc, err, dt, names, expect), err


def _mount_tmpfs(path, options):
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    return r.returncode == 0


# ------------------------------------------------------------------ output locations
def test_an_output_folder_that_is_a_file_is_refused_by_every_command_before_work(room, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    cmds = [["build", room, "-o", afile], ["edges", room, "-o", afile], ["facades", room, "-o", afile],
            ["scaffold", room, "-o", afile], ["sample-ifc", IFC, "-o", tmp_path]]
    if IFC.is_file():
        cmds.append(["deviation", IFC, room, "-o", afile])
    problems = {}
    for argv in cmds:
        p, err = _check(argv, capsys, [afile.name if argv[0] != "sample-ifc" else tmp_path.name])
        if p:
            problems[argv[0]] = p
    assert not problems, problems
    assert afile.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_an_unwritable_output_folder_is_refused_before_work(room, tmp_path, capsys, monkeypatch):
    # (root may write anywhere: the permission the check asks for is simulated)
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if str(p) == str(locked) and mode & os.W_OK
                        else real(p, mode, **kw))
    t = time.perf_counter()
    p, err = _check(["build", room, "-o", locked / "out", "--quiet"], capsys, ["locked"])
    assert not p, p
    assert "no write permission" in err and time.perf_counter() - t < 2.0  # before reading the scan
    assert not list(locked.iterdir())


def test_a_read_only_file_system_is_one_line_and_nothing_written(room, tmp_path, capsys):
    ro = tmp_path / "ro"
    if not _mount_tmpfs(ro, "ro,size=1m"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        for argv in (["build", room, "-o", ro / "o", "--quiet"], ["edges", room, "-o", ro / "e", "--no-png"]):
            p, err = _check(argv, capsys, [str(ro)])
            assert not p, (argv[0], p)
        assert not os.listdir(ro)
    finally:
        subprocess.run(["umount", str(ro)])


def test_a_full_disk_is_one_line_and_leaves_nothing(room, tmp_path, capsys):
    full = tmp_path / "full"
    if not _mount_tmpfs(full, "size=64k"):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        cmds = [["build", room, "-o", full / "o", "--quiet"], ["edges", room, "-o", full / "e"]]
        if IFC.is_file():
            cmds.append(["sample-ifc", IFC, "-o", full / "design.ply"])
        for argv in cmds:
            p, err = _check(argv, capsys, [str(full)])
            assert not p, (argv[0], p)
            assert "no space left" in err
            assert not os.listdir(full), os.listdir(full)
    finally:
        subprocess.run(["umount", str(full)])


def test_a_full_disk_while_writing_is_one_line_and_leaves_nothing_anywhere(room, tmp_path, capsys, monkeypatch):
    # the portable twin of the tmpfs test: the OBJ writer meets ENOSPC
    import pcrecon.export.obj as obj

    def full(path, model):
        with open(path, "wb") as fh:
            fh.write(b"v 0 0 0\n")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(obj, "write_obj", full)
    out = tmp_path / "o"
    p, err = _check(["build", room, "-o", out, "--quiet"], capsys, [out.name])
    assert not p, p
    assert "no space left" in err and ".tmp" not in err  # the real folder is named, not the temporary one
    assert not list(tmp_path.iterdir())


def test_sample_ifc_writes_its_output_pair_together_or_not_at_all(tmp_path, capsys, monkeypatch):
    if not IFC.is_file():
        pytest.skip("no shared IFC data")
    import pcrecon.io as pio

    out = tmp_path / "design.ply"
    assert main(["sample-ifc", str(IFC), "-o", str(out), "--spacing", "0.05"]) == 0
    capsys.readouterr()
    before = {p.name: digest(p) for p in tmp_path.iterdir()}
    assert set(before) == {"design.ply", "design.elements.json"}

    def full(path, cloud):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(pio, "write", full)
    p, err = _check(["sample-ifc", IFC, "-o", out, "--spacing", "0.04"], capsys, [out.name])
    assert not p, p
    # the table was complete before the cloud failed; neither replaced the old pair
    assert {p.name: digest(p) for p in tmp_path.iterdir()} == before


# ------------------------------------------------------------------ inputs among outputs
def test_an_input_among_the_files_a_run_replaces_is_refused_and_kept(room, tmp_path, capsys):
    d1 = tmp_path / "d1"
    assert main(["edges", str(room), "-o", str(d1), "--no-png"]) == 0
    capsys.readouterr()
    own = d1 / "edge_points.ply"
    before = digest(own)
    p, err = _check(["edges", own, "-o", d1, "--no-png"], capsys, ["edge_points.ply"])
    assert not p, p
    assert "one of the files the run would replace" in err
    assert digest(own) == before
    # a file the run does not replace may live in the output folder
    keep = d1 / "scan.laz"
    keep.write_bytes(room.read_bytes())
    assert main(["edges", str(keep), "-o", str(d1), "--no-png"]) == 0
    assert keep.read_bytes() == room.read_bytes()


def test_a_second_build_replaces_the_whole_previous_output_set(room, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["build", str(room), "-o", str(out), "--quiet"]) == 0
    assert (out / "model.ifc").is_file()
    (out / "notes.txt").write_text("the user's own file")
    assert main(["build", str(room), "-o", str(out), "--quiet", "--no-ifc"]) == 0
    assert not (out / "model.ifc").exists()  # not the earlier run's model beside this one
    assert sorted(p.name for p in out.iterdir()) == ["model.obj", "notes.txt", "plan.png", "report.json",
                                                     "wireframe.dxf"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no lock file, no temporaries


def test_a_run_into_a_folder_another_run_owns_is_refused(room, tmp_path, capsys):
    from pcrecon.io.atomic import claim_outputs

    out = tmp_path / "o"
    # the other run: a process holding the lock (flock is per open file, so a child)
    code = ("import sys, time; from pcrecon.io.atomic import claim_outputs\n"
            f"with claim_outputs({str(out)!r}):\n    print('held', flush=True); time.sleep(30)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env)
    try:
        assert holder.stdout.readline().strip() == b"held"
        p, err = _check(["build", room, "-o", out, "--quiet"], capsys, [out.name])
        assert not p, p
        assert "another pcrecon run" in err
    finally:
        holder.terminate()
        holder.wait()
    with claim_outputs(out):  # released with its owner
        pass
    assert main(["build", str(room), "-o", str(out), "--quiet"]) == 0


def test_two_concurrent_builds_into_one_folder_do_not_both_succeed(medium_room, tmp_path):
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = [sys.executable, "-m", "pcrecon.cli", "build", str(medium_room), "-o", str(out), "--quiet"]
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    results = [(p.wait(timeout=60), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in results)
    assert codes == [0, 2], results
    refused = next(err for rc, err in results if rc == 2)
    assert "another pcrecon run" in refused and len(refused.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["model.ifc", "model.obj", "plan.png", "report.json",
                                                     "wireframe.dxf"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


# ------------------------------------------------------------------ signals
def test_sigterm_while_writing_removes_the_temporaries_and_exits_143(room, tmp_path, capsys, monkeypatch):
    import pcrecon.export.dxf as dxf

    real = dxf.write_dxf

    def interrupted(path, model):
        real(path, model)
        os.kill(os.getpid(), signal.SIGTERM)  # delivered to the main thread right here
        time.sleep(1)

    monkeypatch.setattr(dxf, "write_dxf", interrupted)
    out = tmp_path / "o"
    p, err = _check(["build", room, "-o", out, "--quiet"], capsys, [], expect=143)
    assert not p, p
    assert "SIGTERM" in err
    assert not list(tmp_path.iterdir())
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the CLI restored the handler


# (the early ones land in the imports and the fork of the writer: a signal raised inside an
# import or a fork handler must neither be lost nor turn into an ImportError traceback)
@pytest.mark.parametrize("sig,delay", [("SIGINT", 0.2), ("SIGTERM", 0.3), ("SIGINT", 0.4), ("SIGTERM", 0.5),
                                       ("SIGINT", 1.0), ("SIGTERM", 1.5), ("SIGINT", 2.2), ("SIGTERM", 2.8)])
def test_a_signal_at_any_time_ends_the_run_cleanly(medium_room, tmp_path, sig, delay):
    before = digest(medium_room)
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "pcrecon.cli", "build", str(medium_room), "-o", str(out),
                          "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    time.sleep(delay)
    os.killpg(p.pid, getattr(signal, sig))  # the whole group, like Ctrl-C in a terminal
    _, err = p.communicate(timeout=30)
    expect = 143 if sig == "SIGTERM" else 130
    if p.returncode == 0:  # finished before the signal: a complete output set
        assert (out / "report.json").is_file()
        return
    problems = refusal_problems(p.returncode, err, 0.0, [], expect)
    assert not problems, (problems, err)
    assert not out.exists() and not list(tmp_path.iterdir())
    assert digest(medium_room) == before


# ------------------------------------------------------------------ hostile options
def test_options_that_would_allocate_without_bound_are_refused_with_the_limit(room, tmp_path, capsys):
    cases = [(["edges", room, "-k", "100000", "-o", tmp_path / "e"], "limit of 200"),
             (["facades", room, "--resample-step", "1e-5", "-o", tmp_path / "f", "--serial"], "limit of 0.005"),
             (["build", room, "--seed", "-1", "-o", tmp_path / "b"], "--seed"),
             (["edges", room, "--seed", "-1", "-o", tmp_path / "e"], "--seed")]
    if IFC.is_file():
        cases += [(["sample-ifc", IFC, "--spacing", "0.001", "-o", tmp_path / "s.ply"], "limit of 50,000,000"),
                  (["deviation", IFC, room, "--spacing", "1e-6", "-o", tmp_path / "d"], "between 0.001 and 1"),
                  (["deviation", IFC, room, "--seed", "-1", "-o", tmp_path / "d"], "--seed")]
    problems = {}
    for argv, said in cases:
        p, err = _check(argv, capsys, [])
        if said not in err:
            p.append(f"message does not say {said!r}: {err.strip()[:150]}")
        if p:
            problems[" ".join(map(str, argv[:3]))] = p
    assert not problems, problems
    assert not list(tmp_path.iterdir())


def test_the_python_api_raises_typed_errors_for_hostile_options_and_outputs(room, tmp_path):
    from pcrecon.errors import OutputError, PcreconError, ResourceLimit
    from pcrecon.edges.pipeline import EdgeParams
    from pcrecon.workflows.build import build
    from pcrecon.workflows.edges import run_edges

    with pytest.raises(ResourceLimit):
        run_edges(room, tmp_path / "e", EdgeParams(k=100000))
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError) as exc:
        build(room, tmp_path / "f")
    assert isinstance(exc.value, OSError) and isinstance(exc.value, PcreconError)
    with pytest.raises(PcreconError) as exc:
        build(tmp_path / "missing.laz", tmp_path / "o")
    assert isinstance(exc.value, FileNotFoundError)
    from pcrecon.errors import InvalidParameter

    with pytest.raises(InvalidParameter, match="seed"):
        build(room, tmp_path / "o", params={"seed": -1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


def test_ctrl_c_during_a_dask_facades_run_prints_one_line_and_no_worker_traceback(medium_room, tmp_path):
    out = tmp_path / "f"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "pcrecon.cli", "facades", str(medium_room), "-o", str(out),
                          "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    time.sleep(15.0)  # the local cluster is up, chunks running (a Ctrl-C while it starts: test_hostile_signals)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    if p.returncode == 0:
        pytest.skip("the run finished before the signal")
    assert not refusal_problems(p.returncode, err, 0.0, [], 130), err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_a_flat_scan_is_refused_by_deviation_in_our_words(tmp_path, capsys):
    if not IFC.is_file():
        pytest.skip("no shared IFC data")
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    rng = np.random.default_rng(0)
    scan = io.write(tmp_path / "plane.laz", PointCloud(np.c_[rng.uniform(0, 10, (20000, 2)), np.zeros(20000)]))
    t0 = time.perf_counter()
    p, err = _check(["deviation", IFC, scan, "-o", tmp_path / "d"], capsys, ["plane.laz"])
    assert not p, p
    assert "\x1b[" not in err and "cannot be registered" in err and "plane" in err
    assert time.perf_counter() - t0 < 10.0  # refused before registration (it took ~50 s)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["plane.laz"]


def test_a_refused_run_leaves_no_folder_it_made_on_the_way(tmp_path, capsys):
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    small = io.write(tmp_path / "small.ply", PointCloud(np.random.default_rng(0).random((200, 3))))
    for argv in (["build", small, "-o", tmp_path / "a" / "b" / "out", "--quiet"],
                 ["edges", small, "-o", tmp_path / "c" / "d" / "out", "--no-png", "-k", "300"]):
        p, _ = _check(argv, capsys, ["small.ply"])
        assert not p, p
    assert sorted(x.name for x in tmp_path.iterdir()) == ["small.ply"]
