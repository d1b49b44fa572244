"""The rooms stage alone (plan_building, no room model) scored against the generator's truth (issue 18).

    PYTHONPATH=. python bench/eval_rooms.py --seeds 0-9 [--no-stations] [--png DIR]
    PYTHONPATH=. python bench/eval_rooms.py --seeds held-out      # report only, never tune on them

Each storey's room regions (``region_outline`` of the free-space labels) stand for the rooms and
are scored by :func:`pcrecon.building.evaluate.score` (merged / split / dropped / spurious); the
scan settings are :func:`pcrecon.building.evaluate_seeds.score_on_seeds`' (1 degree step, scan seed 0).
Seconds per building; ``--png`` writes each storey's label image for inspection.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def plan_as_building(plan, offset):
    """A :class:`pcrecon.building.model.Building` whose rooms are the plan's regions (no models)."""
    from pcrecon.building.model import Building, Room, Storey
    from pcrecon.building.reconstruct import region_outline

    rooms, storeys = [], []
    for k, (s, sp) in enumerate(zip(plan.storeys, plan.splits)):
        ids = []
        top = max(s.ceilings, default=s.elevation + 2.5)
        for lab in range(1, sp.count + 1):
            fp = region_outline(sp, lab)
            if fp is None:
                continue
            ids.append(len(rooms))
            rooms.append(Room(len(rooms), f"{k:02d}.{lab:02d}", k, fp, float(s.elevation), float(top), None,
                              sp.stations[lab - 1], "partial" if sp.partial[lab - 1] else "full"))
        storeys.append(Storey(k, f"{k:02d}", float(s.elevation), float(top - s.elevation), tuple(ids)))
    return Building(tuple(storeys), tuple(rooms), (), (), (), (), np.asarray(offset, float), None, {}, {}, ())


def label_png(split, path):
    """The split's labels as a colour image (rooms coloured, free space grey, wall black)."""
    import cv2

    rng = np.random.default_rng(1)
    lut = rng.integers(60, 255, (split.labels.max() + 1, 3)).astype(np.uint8)
    img = lut[split.labels]
    img[split.labels == 0] = 0
    img[(split.labels == 0) & split.free] = 110
    for r in range(1, split.count + 1):
        ii, jj = np.nonzero(split.labels == r)
        cv2.putText(img, str(r), (int(jj.mean()), int(ii.mean())), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    for s in np.concatenate([x for x in split.stations if len(x)] or [np.zeros((0, 3))]):
        c = np.floor((s[:2] - split.grid.origin) / split.grid.cell).astype(int)
        cv2.circle(img, (int(c[1]), int(c[0])), 3, (255, 255, 255), -1)
    cv2.imwrite(str(path), img)


def run_seed(seed, with_stations, png=None, **opts):
    from pcrecon.building.evaluate import score
    from pcrecon.building.reconstruct import plan_building
    from pcrecon.synth.building import random_building, scan_building

    b = random_building(seed)
    cloud, st = scan_building(b, seed=0, step_deg=1.0, stations=with_stations)
    st_local = None if st is None else st - np.asarray(cloud.offset)
    t = time.perf_counter()
    plan = plan_building(cloud.xyz, opts or None, st_local)
    dt = time.perf_counter() - t
    s = score(plan_as_building(plan, cloud.offset), b.truth)
    if png:
        for k, sp in enumerate(plan.splits):
            label_png(sp, f"{png}/seed{seed}_{'st' if with_stations else 'nost'}_{k}.png")
    flags = s.observed_flag_errors
    return {"seed": seed, "points": len(cloud), "true": s.rooms_true, "found": s.rooms_found, "matched": s.rooms_matched,
            "merged": s.merged, "split": s.split, "dropped": s.dropped, "spurious": s.spurious,
            "min_iou": round(s.min_room_iou, 3), "flag_err": flags, "s": round(dt, 2),
            "unmatched": [r.name for r in s.rooms if r.found < 0]}


def main(argv=None) -> int:
    from pcrecon.synth.building import HELD_OUT_SEEDS, TUNING_SEEDS

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-9", help="tuning, held-out, a-b or a comma list")
    ap.add_argument("--no-stations", action="store_true")
    ap.add_argument("--png", default=None)
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--param", action="append", default=[], help="name=value (building parameter)")
    a = ap.parse_args(argv)
    if a.seeds in ("tuning", "held-out"):
        seeds = {"tuning": TUNING_SEEDS, "held-out": HELD_OUT_SEEDS}[a.seeds]
    elif "-" in a.seeds:
        lo, hi = (int(x) for x in a.seeds.split("-"))
        seeds = range(lo, hi + 1)
    else:
        seeds = [int(x) for x in a.seeds.split(",")]
    rows = []
    for seed in seeds:
        r = run_seed(seed, not a.no_stations, a.png, **{k: float(v) for k, v in (p.split("=") for p in a.param)})
        rows.append(r)
        if not a.quiet:
            print(json.dumps(r), flush=True)
    tot = {k: sum(r[k] for r in rows) for k in ("true", "found", "matched", "merged", "split", "dropped",
                                                  "spurious", "flag_err")}
    tot["min_iou"] = min(r["min_iou"] for r in rows)
    tot["s"] = round(sum(r["s"] for r in rows), 1)
    print("TOTAL", json.dumps(tot))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
