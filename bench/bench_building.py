"""Speed of the whole-building path vs the single-room path (issue 18), side by side in one run.

    PYTHONPATH=. python bench/bench_building.py [--seed 3] [--rooms 7] [--storeys 1] [--step 0.5] [--repeat 2]
        [--clock wall|cpu]

Times, in one process on the same machine:

* ``room``: :func:`pcrecon.manhattan.reconstruct.reconstruct` (today's single-room path) on the
  cloud of each room of the generated building alone (its points as the room stage assigns them);
* ``building``: :func:`pcrecon.building.reconstruct.reconstruct_building` on the whole storey(s),
  split into its stages (storeys, rooms, assignment, room models, walls);
* ``office``: ``build``'s decision stage (plan_building) on the bundled single-room office sample,
  i.e. what a one-room scan pays before it goes today's path, next to today's reconstruct.

Cost per point = seconds / points; the ratio building / room is the issue's measure (target <= 1.5).
A building scan has points no room is given (outside seen through windows, wall tops): the building's
cost is per input point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


#: the clock of :func:`_best`: wall (``perf_counter``) or CPU of the whole process (``process_time``, all
#: threads: under another job's load the wall times of two stages measured minutes apart are not comparable)
_CLOCK = [time.perf_counter]


def _best(fn, repeat: int):
    out, best = None, np.inf
    clock = _CLOCK[0]
    for _ in range(repeat):
        t = clock()
        out = fn()
        best = min(best, clock() - t)
    return out, best


def main(argv=None) -> int:
    from pcrecon import io
    from pcrecon.building.reconstruct import plan_building, reconstruct_building
    from pcrecon.cloud import PointCloud
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.building import random_building, scan_building

    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--rooms", type=int, default=7)
    ap.add_argument("--storeys", type=int, default=1)
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="cpu: process CPU time (user + system, all threads), for a loaded machine")
    a = ap.parse_args(argv)
    _CLOCK[0] = time.process_time if a.clock == "cpu" else time.perf_counter
    b = random_building(a.seed, storeys=a.storeys, rooms=a.rooms)
    cloud, st = scan_building(b, seed=0, step_deg=a.step)
    st = st - cloud.offset
    res, t_b = _best(lambda: reconstruct_building(cloud, stations=st), a.repeat)
    n = len(cloud.xyz)
    plan = plan_building(cloud.xyz, None, st)
    t_rooms, n_rooms = 0.0, 0
    for r in range(plan.n_rooms):
        idx = np.flatnonzero(plan.room_of == r)
        sub = PointCloud(cloud.xyz[idx], offset=cloud.offset)
        inside = [s for s in st if np.any(np.linalg.norm(cloud.xyz[idx][::50, :2] - s[:2], axis=1) < 0.5)]
        try:
            _, t = _best(lambda: reconstruct(sub, stations=np.asarray(inside) if inside else None), a.repeat)
        except Exception:  # a room the method refuses is not timed
            continue
        t_rooms += t
        n_rooms += len(idx)
    office = io.read(ROOT / "samples" / "office.laz", xyz_only=True)
    _, t_plan = _best(lambda: plan_building(office.xyz), a.repeat)
    _, t_off = _best(lambda: reconstruct(office), a.repeat)
    tm = res.stats["timing"]
    print(f"building seed {a.seed}: {a.storeys} storey(s), {len(res.rooms)} rooms modelled of "
          f"{len(b.truth.rooms)} true, {n:,} points, step {a.step} deg")
    print(f"| path | points | {a.clock} time (s) | us / point | ratio |")
    print("|---|---:|---:|---:|---:|")
    per_room = 1e6 * t_rooms / max(n_rooms, 1)
    per_b = 1e6 * t_b / n
    print(f"| single room x {plan.n_rooms} (reconstruct per room cloud) | {n_rooms:,} | {t_rooms:.2f} | {per_room:.2f} | 1.00 |")
    print(f"| building (reconstruct_building) | {n:,} | {t_b:.2f} | {per_b:.2f} | {per_b / per_room:.2f} |")
    print(f"| office sample: today's reconstruct | {len(office.xyz):,} | {t_off:.2f} | {1e6 * t_off / len(office.xyz):.2f} | |")
    print(f"| office sample: decision stage (plan_building) | {len(office.xyz):,} | {t_plan:.2f} | "
          f"{1e6 * t_plan / len(office.xyz):.2f} | +{t_plan / t_off:.0%} |")
    print("building stages (s): " + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
