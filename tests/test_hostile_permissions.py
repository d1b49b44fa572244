"""Permissions for real: unreadable inputs and unwritable folders, run as an unprivileged user.

Everything else in the suite runs as root here, for whom every file is readable and
every folder writable, so the other permission tests can only simulate the check.
These run the commands as user ``nobody`` (uid 65534, through ``setpriv``) on
files and folders owned by root: an input with mode 0600, an input inside a folder
nobody may enter, an output folder nobody may write into, an earlier output set
nobody may replace.  Each must end with exit 2 and one line naming the file or
folder, nothing written, every input unchanged.  Skipped (with the reason) when the
suite does not run as root or ``setpriv`` is missing.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from hostile_cases import ROOT, SHARED_DATA, digest, listing, refusal_problems, valid_files

NOBODY = 65534

if os.geteuid() != 0:
    pytest.skip("needs root to make files that an unprivileged user cannot read (runs as uid "
                f"{os.geteuid()}; the simulated checks in test_hostile_outputs.py still run)",
                allow_module_level=True)
if shutil.which("setpriv") is None:
    pytest.skip("setpriv (util-linux) is needed to run the commands as an unprivileged user",
                allow_module_level=True)

# The unprivileged side: one interpreter runs every case in-process (pcrecon.cli.main),
# capturing stderr per case, and prints the results as JSON.
DRIVER = r"""
import io, json, sys, time, contextlib
from pcrecon.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except BaseException as exc:  # an escaping exception is a finding, reported as such
            import traceback
            rc, _ = 1, err.write("Traceback (most recent call last):\n" + traceback.format_exc())
    out.append({"argv": argv, "rc": rc, "err": err.getvalue(), "s": time.perf_counter() - t})
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def area():
    """A folder under /tmp every user may enter (pytest's own are 0700)."""
    d = Path(tempfile.mkdtemp(prefix="pcrecon_perms_", dir="/tmp"))
    os.chmod(d, 0o755)
    home = d / "home"  # HOME and caches of the unprivileged user (numba, matplotlib)
    home.mkdir()
    os.chown(home, NOBODY, NOBODY)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _as_nobody(area: Path, cases: list[list]) -> list[dict]:
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(area / "home"),
           "PYTHONPATH": str(ROOT), "MPLCONFIGDIR": str(area / "home"), "NUMBA_CACHE_DIR": str(area / "home"),
           "OPENBLAS_NUM_THREADS": "1"}
    argv = [[str(a) for a in c] for c in cases]
    p = subprocess.run(["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups",
                        sys.executable, "-c", DRIVER, json.dumps(argv)],
                       capture_output=True, text=True, env=env, cwd=str(area / "home"), timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def _problems(results: list[dict], names: dict) -> dict:
    bad = {}
    for r in results:
        key = " ".join(r["argv"][:2])
        p = refusal_problems(r["rc"], r["err"], r["s"], [names[key]])
        if p:
            bad[key] = (p, r["err"][-300:])
    return bad


def test_unreadable_inputs_of_every_format_are_one_line_as_an_unprivileged_user(area):
    d = area / "in"
    files = valid_files(d, np.random.default_rng(3))
    ifc = SHARED_DATA / "ifc" / "IFC-staal.ifc"
    if ifc.is_file():
        files["ifc"] = Path(shutil.copy(ifc, d / "design.ifc"))
    for f in files.values():
        os.chmod(f, 0o600)  # root's: nobody may not read them
    hidden = d / "private"
    hidden.mkdir(mode=0o700)
    shutil.copy(files["laz"], hidden / "scan.laz")
    os.chmod(d, 0o755)
    before = {p: digest(p) for p in d.rglob("*") if p.is_file()}
    out = area / "outs"
    out.mkdir(mode=0o777)
    os.chmod(out, 0o777)  # writable by nobody: only the input is the problem
    cases, names = [], {}
    for kind, f in files.items():
        if kind == "ifc":
            cases += [["sample-ifc", f, "-o", out / "design.ply"]]
            names[f"sample-ifc {f}"] = f.name
            cases += [["deviation", f, files["laz"], "-o", out / "dev"]]  # both unreadable: one is named
            names[f"deviation {f}"] = f.name
            continue
        cases += [["info", f], ["build", f, "-o", out / f"b_{kind}", "--quiet"]]
        names[f"info {f}"] = names[f"build {f}"] = f.name
    for cmd in (["info"], ["edges"]):
        argv = cmd + [hidden / "scan.laz"] + (["-o", out / "e", "--no-png"] if cmd == ["edges"] else [])
        cases.append(argv)
        names[f"{cmd[0]} {hidden / 'scan.laz'}"] = "scan.laz"
    names[f"deviation {files.get('ifc')}"] = files.get("ifc", Path("-")).name
    results = _as_nobody(area, cases)
    bad = _problems(results, names)
    # the deviation case may name either unreadable input
    dev = [r for r in results if r["argv"][0] == "deviation"]
    for r in dev:
        if not refusal_problems(r["rc"], r["err"], r["s"], ["v.laz"]):
            bad.pop(" ".join(r["argv"][:2]), None)
    assert not bad, bad
    for r in results:
        if r["argv"][0] != "deviation":
            assert "permission" in r["err"].lower(), r["err"]
    assert os.listdir(out) == []
    assert {p: digest(p) for p in d.rglob("*") if p.is_file()} == before


def test_unwritable_output_folders_are_refused_before_work_as_an_unprivileged_user(area):
    d = area / "w"
    d.mkdir()
    files = valid_files(d / "in", np.random.default_rng(4))
    for p in [d, d / "in", *files.values()]:
        os.chmod(p, 0o755 if p.is_dir() else 0o644)  # readable by all, writable by root only
    locked = d / "locked"
    locked.mkdir(mode=0o755)
    earlier = d / "earlier"  # an earlier output set, root's: nobody can neither replace nor remove it
    earlier.mkdir(mode=0o755)
    (earlier / "model.ifc").write_text("ISO-10303-21;\n")
    os.chmod(earlier / "model.ifc", 0o644)
    room = files["laz"]
    before = listing(d)
    hashes = {p: digest(p) for p in d.rglob("*") if p.is_file()}
    cases = [["build", room, "-o", locked / "out", "--quiet"],
             ["edges", room, "-o", locked / "e", "--no-png"],
             ["facades", room, "-o", locked / "f", "--serial"],
             ["scaffold", room, "-o", locked / "s"],
             ["build", room, "-o", earlier, "--quiet"]]
    results = _as_nobody(area, cases)
    bad = {}
    for r in results:
        target = r["argv"][r["argv"].index("-o") + 1]
        p = refusal_problems(r["rc"], r["err"], r["s"], [Path(target).parent.name if "locked" in target
                                                          else Path(target).name])
        if r["s"] > 5.0:
            p.append(f"took {r['s']:.1f} s: refused after the work, not before")
        if p:
            bad[" ".join(r["argv"][:1] + r["argv"][-4:])] = (p, r["err"][-300:])
    assert not bad, bad
    assert listing(d) == before
    assert {p: digest(p) for p in d.rglob("*") if p.is_file()} == hashes
    assert stat.S_IMODE(os.stat(locked).st_mode) == 0o755
