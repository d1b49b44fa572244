"""Peak memory of ``build`` on generated building LAZ scans of growing size (issue 18, "Speed and scale").

Run:  .venv/bin/python bench/bench_build_memory.py [--steps 0.75 0.375 0.25] [-o /tmp/buildmem]
      [--laz SCAN.laz ...] [--code /path/to/other/checkout]

For each angular step a 2-storey, 5-rooms-a-storey building (``random_building(5)``) is
scanned (finer step: more points), written as LAZ, and ``pcrecon-ifc build`` is run on it in
a child process while this one samples, every 50 ms, the child's ``VmHWM`` (peak resident
set of the build process itself) and the sum of ``VmRSS`` over its process tree (the writer
processes are forked before the scan is read; the sum over-counts their shared pages).
Prints one line per size and the slope, MB per million points, between the smallest and the
largest.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def _status(pid: int, key: str) -> int:
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith(key):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def _tree(pid: int) -> list[int]:
    out = [pid]
    try:
        for t in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{t}/children") as f:
                out += [q for c in f.read().split() for q in _tree(int(c))]
    except OSError:
        pass
    return out


def peak_rss(cmd: list[str], env: dict | None = None, cwd: str | None = None) -> dict:
    """Run ``cmd``; its wall time, exit code and peak memory (MB)."""
    t0 = time.time()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, env=env, cwd=cwd)
    main = tree = 0
    while p.poll() is None:
        main = max(main, _status(p.pid, "VmHWM:"))
        tree = max(tree, sum(_status(q, "VmRSS:") for q in _tree(p.pid)))
        time.sleep(0.05)
    return {"rc": p.returncode, "wall_s": round(time.time() - t0, 1),
            "peak_main_mb": round(main / 1024, 1), "peak_tree_sum_mb": round(tree / 1024, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, nargs="+", default=[0.75, 0.375, 0.25])
    ap.add_argument("-o", "--out", default="/tmp/buildmem")
    ap.add_argument("--laz", nargs="+", help="existing scans to build instead of generating them (any size)")
    ap.add_argument("--code", help="a pcrecon checkout to run the build of (PYTHONPATH): the 'before' of a change")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from pcrecon import io
    from pcrecon.synth.building import random_building, scan_building

    rows = []
    env = None
    if args.code:
        env = {**os.environ, "PYTHONPATH": str(Path(args.code).resolve())}
    for step in (args.laz or args.steps):
        if args.laz:
            laz, tag = Path(step), Path(step).stem
        else:
            laz, tag = out / f"b{step:g}.laz", f"{step:g}"
        if not laz.exists():
            cloud, _ = scan_building(random_building(5, storeys=2, rooms=5), seed=0, step_deg=step)
            io.write(laz, cloud)
            del cloud
        r = peak_rss([sys.executable, "-m", "pcrecon.cli", "build", str(laz), "-o", str(out / f"o{tag}"),
                      "--quiet"], env, args.code)  # (cwd: python -m puts it first on the path)
        rep = json.loads((out / f"o{tag}" / "report.json").read_text()) if r["rc"] == 0 else {}
        r.update(scan=str(laz), points=rep.get("stats", {}).get("points", {}).get("input"),
                 rooms=f"{rep.get('stats', {}).get('rooms_modelled')} of {rep.get('stats', {}).get('rooms_found')}")
        rows.append(r)
        print(json.dumps(r), flush=True)
    if len(rows) > 1 and rows[0]["points"] and rows[-1]["points"]:
        a, b = rows[0], rows[-1]
        slope = (b["peak_main_mb"] - a["peak_main_mb"]) / ((b["points"] - a["points"]) / 1e6)
        print(f"peak RSS slope: {slope:.1f} MB per million points "
              f"(100 M points: ~{a['peak_main_mb'] + slope * (100 - a['points'] / 1e6):.0f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
