"""Signals at the earliest moments of a run and while a Dask cluster starts.

Promises checked: once pcrecon's code runs (the top of ``pcrecon/__init__.py``,
the first module the command imports) a SIGINT or SIGTERM ends the command with exit
130/143 and one line, never Python's KeyboardInterrupt traceback; importing
pcrecon as a library changes no signal disposition; a Ctrl-C while facades'
local Dask cluster starts stops the run promptly (it used to be ignored for the
whole start), with one line, no output and no worker process left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from hostile_cases import ROOT, refusal_problems

PKG = str(ROOT / "pcrecon")
INIT = str(ROOT / "pcrecon" / "__init__.py")
#: the line of pcrecon/__init__.py after which the start-up handlers are installed
INSTALLED = next(i for i, ln in enumerate(open(INIT), 1) if "(startup handlers installed)" in ln)


def _before_handlers(frames: list[str]) -> bool:
    """Only frames outside pcrecon, or in pcrecon/__init__.py before its handlers are set."""
    import re

    for f in frames:
        if PKG not in f:
            continue
        m = re.search(r'"([^"]+)", line (\d+)', f)
        if not m or m.group(1) != INIT or int(m.group(2)) > INSTALLED:
            return False
    return True


def _frames(err: str) -> list[str]:
    return [ln.strip() for ln in err.splitlines() if ln.strip().startswith("File ")]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_first_milliseconds_never_gives_a_traceback_from_pcrecon_code(signum, tmp_path):
    # Moments from 0 to the length of a whole run cover the interpreter's own start
    # (site, .pth files: out of our reach, Python's default handling), the import of
    # pcrecon and the command's set-up.  A traceback with a frame in pcrecon's package means the
    # signal arrived after pcrecon's code started and was not handled.
    code = 143 if signum == signal.SIGTERM else 130
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    seen = {"handled": 0, "before python": 0, "before pcrecon": 0}
    bad = []
    argv = [sys.executable, "-m", "pcrecon.cli", "info", str(tmp_path / "none.laz")]
    t = time.perf_counter()
    subprocess.run(argv, capture_output=True, env=env, timeout=60)  # the whole run, unsignalled
    whole = time.perf_counter() - t  # (the moments follow the machine's load)
    for i in range(36):
        p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        time.sleep(i / 36 * 0.8 * whole)
        p.send_signal(signum)
        _, err = p.communicate(timeout=30)
        frames = _frames(err)
        if p.returncode == -signum and not err.strip():
            seen["before python"] += 1  # killed before the interpreter set up its handlers
        elif "Traceback" in err and _before_handlers(frames):
            seen["before pcrecon"] += 1  # in site / the import system, before pcrecon's handlers
        elif p.returncode == 2 and not refusal_problems(p.returncode, err, 0.0, ["none.laz"]):
            seen["handled"] += 1  # finished first: the refusal of the missing file
        elif not refusal_problems(p.returncode, err, 0.0, [], code):
            seen["handled"] += 1
        else:
            bad.append((round(i / 36 * 0.8 * whole, 3), p.returncode, err[-400:]))
    assert not bad, bad
    assert seen["handled"] >= 10, seen  # the sweep reached pcrecon's own start


def test_importing_pcrecon_as_a_library_changes_no_signal_disposition():
    code = ("import signal, sys; before = signal.getsignal(signal.SIGINT); import pcrecon, pcrecon.cli; "
            "sys.exit(0 if signal.getsignal(signal.SIGINT) is before and not pcrecon._started_as_command() else 1)")
    r = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0


def test_ctrl_c_while_the_dask_cluster_starts_stops_the_run_in_one_line(tmp_path):
    psutil = pytest.importorskip("psutil")
    pytest.importorskip("distributed")
    from pcrecon import synth

    cloud, gt = synth.scan(synth.georef_room(seed=0), seed=0, step_deg=1.0)
    room = tmp_path / "room.laz"
    synth.write_scan(room, cloud, gt)
    out = tmp_path / "f"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "pcrecon.cli", "facades", str(room), "-o", str(out),
                          "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    proc = psutil.Process(p.pid)
    kids = []
    t0 = time.monotonic()
    # the fork server is the cluster start's first child: the workers are starting now
    while p.poll() is None and time.monotonic() - t0 < 60:
        try:
            kids = proc.children(recursive=True)
            if any("forkserver" in " ".join(k.cmdline()) for k in kids):
                break
        except psutil.Error:
            pass
        time.sleep(0.01)
    if p.poll() is not None:
        pytest.fail(f"facades ended before its cluster started: {p.communicate()[1][-400:]}")
    time.sleep(0.3)
    os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    t1 = time.monotonic()
    _, err = p.communicate(timeout=60)
    dt = time.monotonic() - t1
    assert not refusal_problems(p.returncode, err, dt, [], 130), err
    assert dt < 10.0  # not after the whole run (it used to be ignored while the workers started)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["room.gt.json", "room.laz"]
    time.sleep(1.0)
    alive = [k.pid for k in kids if k.is_running() and k.status() != psutil.STATUS_ZOMBIE]
    assert not alive, alive


def test_a_signal_after_the_refusal_is_printed_adds_no_second_line(monkeypatch, capsys, tmp_path):
    # The race CI hit: the missing-file refusal was printed, then a SIGINT (one the
    # handler had deferred out of an import) arrived and "interrupted" followed it.
    from pcrecon import cli

    said = cli.error

    def refuse_then_get_signalled(message):
        rc = said(message)
        os.kill(os.getpid(), signal.SIGINT)  # handled at the next bytecode, still in here
        time.sleep(0.05)
        return rc

    monkeypatch.setattr(cli, "error", refuse_then_get_signalled)
    rc = cli.main(["info", str(tmp_path / "none.laz")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "none.laz" in err, err
    assert "interrupted" not in err
