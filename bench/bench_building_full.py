"""Whole-building pipeline on generated buildings and on the survey scans of the real IFC models (issue 18).

    PYTHONPATH=. python bench/bench_building_full.py --seeds 0-9            # tuning
    PYTHONPATH=. python bench/bench_building_full.py --seeds held-out       # report only, never tune on them
    PYTHONPATH=. python bench/bench_building_full.py --ifc                  # FZK-Haus and the Duplex

:func:`pcrecon.building.reconstruct.reconstruct_building` (stations given), scored by
:func:`pcrecon.building.evaluate.score` (:func:`~pcrecon.building.evaluate_seeds.score_on_seeds`: scanned at
1.0 deg, scan seed 0).  One line per building: rooms found / true, merged, split, dropped, spurious,
min room IoU, wall volumetric IoU, partitions off by more than 1 cm, seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
IFC = ("AC20-FZK-Haus.ifc", "Ifc2x3_Duplex_Architecture.ifc")


def line(name, s, seconds) -> str:
    pe = np.abs(np.asarray(s.partition_thickness_errors, dtype=float))
    return (f"| {name} | {s.rooms_found}/{s.rooms_true} | {s.merged} | {s.split} | {s.dropped} | {s.spurious} | "
            f"{s.min_room_iou:.3f} | {s.wall_iou:.3f} | {int(np.sum(pe > 0.01))}/{len(pe)} | {seconds:.0f} |")


def main(argv=None) -> int:
    from pcrecon.building.evaluate import score
    from pcrecon.building.evaluate_seeds import score_on_seeds
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.synth.building import HELD_OUT_SEEDS, TUNING_SEEDS

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default=None, help="tuning, held-out, a range a-b or a comma list")
    ap.add_argument("--ifc", action="store_true")
    a = ap.parse_args(argv)
    print("| building | rooms | merged | split | dropped | spurious | min room IoU | wall IoU | "
          "partitions off > 1 cm | s |\n|---|---|---|---|---|---|---|---|---|---|", flush=True)
    if a.seeds:
        named = {"tuning": TUNING_SEEDS, "held-out": HELD_OUT_SEEDS}
        if a.seeds in named:
            seeds = list(named[a.seeds])
        elif "-" in a.seeds:
            lo, hi = map(int, a.seeds.split("-"))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(x) for x in a.seeds.split(",")]

        def method(cloud, st):
            return reconstruct_building(cloud, stations=st - np.asarray(cloud.offset))

        for seed in seeds:
            for row in score_on_seeds(method, [seed]):
                print(line(f"seed {seed}", row["score"], row["seconds"]) if "score" in row
                      else f"| seed {seed} | error: {row['error'][:80]} |", flush=True)
    if a.ifc:
        from pcrecon.synth.ifcscan import scan_ifc_building

        for name in IFC:
            cloud, _, truth = scan_ifc_building(ROOT.parent / "shared" / "data" / "ifc" / name, step_deg=1.0)
            t = time.perf_counter()
            b = reconstruct_building(cloud, stations=np.asarray(truth.stations))
            print(line(name, score(b, truth), time.perf_counter() - t), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
