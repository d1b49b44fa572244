"""Accuracy of the storey and room stages on generated buildings (issue 18).

    PYTHONPATH=. python bench/eval_building.py --seeds tuning [--step 1.0] [--no-stations]
    PYTHONPATH=. python bench/eval_building.py --seeds held-out      # report only, never tune on them

Per seed: storeys true/found and elevation errors, rooms true/found/merged/split/dropped/
spurious, min footprint IoU, max corner RMSE (pcrecon.building.evaluate.score), and time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def run_seed(seed: int, step: float, with_stations: bool, storeys=None) -> dict:
    from pcrecon.building.evaluate import score
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.synth.building import random_building, scan_building

    bs = random_building(seed, storeys=storeys)
    cloud, st = scan_building(bs, seed=seed, step_deg=step, stations=with_stations)
    st_local = None if st is None else st - np.asarray(cloud.offset)
    t = time.perf_counter()
    try:
        b = reconstruct_building(cloud, stations=st_local)
    except Exception as exc:  # report, keep going
        return {"seed": seed, "error": f"{type(exc).__name__}: {exc}"[:300], "points": len(cloud.xyz)}
    dt = time.perf_counter() - t
    s = score(b, bs.truth)
    return {"seed": seed, "points": len(cloud.xyz), "time_s": round(dt, 2),
            "storeys": f"{s.storeys_found}/{s.storeys_true}",
            "elev_err_cm": [round(100 * e, 2) for e in s.storey_elevation_errors],
            "rooms": f"{s.rooms_found}/{s.rooms_true}", "matched": s.rooms_matched, "merged": s.merged,
            "split": s.split, "dropped": s.dropped, "spurious": s.spurious,
            "min_iou": round(s.min_room_iou, 4), "max_corner_rmse_cm": round(100 * s.max_corner_rmse, 2),
            "rooms_found_plan": b.stats.get("rooms_found"), "rooms_modelled": b.stats.get("rooms_modelled"),
            "ious": [round(r.iou, 3) for r in s.rooms]}


def main(argv=None) -> int:
    from pcrecon.synth.building import HELD_OUT_SEEDS, TUNING_SEEDS

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="tuning", help="tuning, held-out, or a comma list")
    ap.add_argument("--step", type=float, default=1.0, help="scanner angular step, degrees")
    ap.add_argument("--no-stations", action="store_true")
    ap.add_argument("--storeys", type=int, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    seeds = {"tuning": TUNING_SEEDS, "held-out": HELD_OUT_SEEDS}.get(a.seeds) or [int(x) for x in a.seeds.split(",")]
    out = []
    for seed in seeds:
        r = run_seed(seed, a.step, not a.no_stations, a.storeys)
        out.append(r)
        print(json.dumps(r), flush=True)
    ok = [r for r in out if "error" not in r]
    if ok:
        tot = {k: sum(r[k] for r in ok) for k in ("merged", "split", "dropped", "spurious")}
        print(f"# {len(ok)}/{len(out)} ran; {tot}; min IoU {min(r['min_iou'] for r in ok):.4f}; "
              f"median of min IoU {np.median([r['min_iou'] for r in ok]):.4f}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
