"""Signals at many moments of a build: each must end it with exit 130/143, one line, nothing left.

    python bench/signals_hostile.py --runs 40

SIGINT and SIGTERM alternate, sent to the whole process group (as a terminal's
Ctrl-C is) 0.15-1.75 s after the start of a ~334 k point generated room build:
the imports, the fork of the IFC writer, the read and the reconstruction.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    a = ap.parse_args()
    from pcrecon import synth

    d = Path(tempfile.mkdtemp(prefix="signals_hostile_"))
    try:
        cloud, gt = synth.scan(synth.georef_room(seed=1), seed=1, step_deg=0.4)
        synth.write_scan(d / "room.laz", cloud, gt)
        before = set(os.listdir(d))
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        res = Counter()
        for i in range(a.runs):
            delay = 0.15 + (i * 0.037) % 1.6
            shutil.rmtree(d / "o", ignore_errors=True)
            p = subprocess.Popen([sys.executable, "-m", "pcrecon.cli", "build", str(d / "room.laz"), "-o",
                                  str(d / "o"), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True, env=env, start_new_session=True)
            time.sleep(delay)
            os.killpg(p.pid, signal.SIGINT if i % 2 == 0 else signal.SIGTERM)
            try:
                _, err = p.communicate(timeout=40)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.communicate()
                res["hang"] += 1
                print(f"run {i}: HANG after a signal at {delay:.2f} s")
                continue
            lines = err.strip().splitlines()
            left = set(os.listdir(d)) - before - ({"o"} if p.returncode == 0 else set())
            ok = (p.returncode == 0 or p.returncode in (130, 143) and len(lines) == 1) and not left
            res["finished first (exit 0)" if p.returncode == 0 else "clean" if ok else "BAD"] += 1
            if not ok:
                print(f"run {i}: signal at {delay:.2f} s: exit {p.returncode}, left {sorted(left)}: {err[-300:]}")
        print(f"{a.runs} runs: " + ", ".join(f"{v} {k}" for k, v in res.items()))
        return 0 if set(res) <= {"clean", "finished first (exit 0)"} else 1
    finally:
        shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
