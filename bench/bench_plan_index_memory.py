"""Extra peak memory of the walls stage's plan index (``building.face_sheets.PlanIndex``) on N uniform points.

Run:  .venv/bin/python bench/bench_plan_index_memory.py [N] [--code /path/to/other/checkout]

Prints the rise of the process's peak RSS while the index is built, in MB and bytes per point
(one process per checkout: run it once for each code to compare).
"""

from __future__ import annotations

import argparse
import resource
import sys
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("n", nargs="?", type=float, default=2e7)
    ap.add_argument("--code", default=str(Path(__file__).resolve().parents[1]))
    a = ap.parse_args(argv)
    sys.path.insert(0, a.code)
    from pcrecon.building.face_sheets import PlanIndex

    n = int(a.n)
    xyz = np.random.default_rng(1).uniform([-30, -20, 0], [40, 25, 6], (n, 3))
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    PlanIndex(xyz, 0.5)
    extra = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) * 1024  # ru_maxrss: KiB on Linux
    print(f"{a.code}: {n} points, index peak +{extra / 2**20:.0f} MB, {extra / n:.1f} B/pt")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
