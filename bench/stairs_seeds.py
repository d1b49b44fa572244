"""Stairs between storeys on generated buildings (issue 18, point 6): found vs truth per seed.

    PYTHONPATH=. python bench/stairs_seeds.py tuning|held-out [--step 1.0] [--rooms 4] [--no-stair] [--no-stations]

Buildings: ``random_building(seed, rooms=ROOMS)`` for the seeds whose building has a stair; scanned
at ``--step`` degrees with stations; reconstructed with :func:`pcrecon.building.reconstruct.reconstruct_building`.
Prints one JSON line per seed: stair score, storey-elevation and slab-thickness errors.  ``--no-stair``:
the same seeds' buildings drawn without a stair (every stair found is a false positive).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from pcrecon.building.evaluate import score
from pcrecon.building.evaluate_stairs import score_stairs
from pcrecon.building.reconstruct import reconstruct_building
from pcrecon.synth.building import HELD_OUT_SEEDS, TUNING_SEEDS, random_building, scan_building


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("seeds", choices=("tuning", "held-out"))
    ap.add_argument("--step", type=float, default=1.0)
    ap.add_argument("--rooms", type=int, default=4, help="rooms per storey (0: drawn, 4-15)")
    ap.add_argument("--no-stations", action="store_true", help="scan without station positions")
    ap.add_argument("--limit", type=int, default=100)
    ap.add_argument("--no-stair", action="store_true",
                    help="the same seeds' buildings drawn without their stair (false positives)")
    a = ap.parse_args()
    seeds = TUNING_SEEDS if a.seeds == "tuning" else HELD_OUT_SEEDS
    done = 0
    for seed in seeds:
        rooms = a.rooms if a.rooms > 0 else None
        b = random_building(seed, rooms=rooms)
        if not b.truth.stairs or done >= a.limit:
            continue
        if a.no_stair:
            b = random_building(seed, rooms=rooms, stair=False)
        done += 1
        cloud, st = scan_building(b, seed=0, step_deg=a.step, stations=not a.no_stations)
        t0 = time.perf_counter()
        res = reconstruct_building(cloud, stations=None if st is None else st - cloud.offset)
        s, ss = score(res, b.truth), score_stairs(res, b.truth)
        slab = [e for e, t in zip(s.slab_thickness_errors, b.truth.slabs) if t.kind == "floor" and t.storey > 0]
        print(json.dumps({"seed": seed, "storeys": len(b.truth.storeys), "points": len(cloud),
                          "seconds": round(time.perf_counter() - t0, 1), "stairs": ss.as_dict(),
                          "storey_elevation_errors": [round(e, 4) for e in s.storey_elevation_errors],
                          "inner_slab_thickness_errors": [round(e, 4) for e in slab],
                          "truth": [dict(risers=t.risers, riser=round(t.riser, 4), going=round(t.tread, 4),
                                         width=t.width) for t in b.truth.stairs]}), flush=True)


if __name__ == "__main__":
    main()
