"""Walls between rooms (pcrecon.building.walls) on generated buildings, against a per-room baseline.

Each building (pcrecon.synth.building.random_building(seed)) is scanned, every
true room's points are cut and reconstructed by the single-room method with its
station (tests/building_rooms.py), and the rooms' models go to

* ``walls``: :func:`pcrecon.building.walls.walls_between_rooms`;
* ``per-room``: what one model per room gives today: every room face its own
  wall of the default thickness (0.2 m) outside it, doors and windows one per
  room view, no slab thickness measured.

Both are scored by :func:`pcrecon.building.evaluate.score`.  Tuning and held-out
seeds are reported apart (the held-out ones were never looked at while tuning).

Command: ``PYTHONPATH=. .venv/bin/python bench/bench_building_walls.py --seeds 2 10 14 15 --held-out 1002 1005``
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))


def rooms_of(seed: int, step: float, cache: str | None):
    from building_rooms import reconstructed_rooms

    from pcrecon.synth.building import random_building, scan_building

    path = os.path.join(cache, f"rooms_{seed}.pkl") if cache else None
    if path and os.path.exists(path):
        with open(path, "rb") as f:
            return pickle.load(f)
    bs = random_building(seed)
    cloud, _ = scan_building(bs, seed=seed, step_deg=step)
    rooms, storeys = reconstructed_rooms(cloud, bs.truth)
    out = (rooms, storeys, bs.truth, cloud.offset)
    if path:
        with open(path, "wb") as f:
            pickle.dump(out, f)
    return out


def per_room(rooms, storeys, thickness: float = 0.2):
    """The baseline: each room face a wall of ``thickness`` outside it; each room view of an opening its own."""
    from pcrecon.building.model import OUTSIDE, BuildingOpening, Slab, Wall
    from pcrecon.building.walls import WallsResult

    walls, ops = [], []
    for r in rooms:
        for f in r.model.wall_faces:
            c = np.asarray(f.corners, dtype=np.float64)
            n = np.asarray(f.normal, dtype=np.float64)[:2]
            axis = np.array([c[1, :2], c[0, :2]]) - n * thickness / 2
            walls.append(Wall(len(walls), r.storey, axis, thickness, float(c[:, 2].min()), float(c[:, 2].max()),
                              (r.id, OUTSIDE), "default", ((r.id, f.id),)))
            for o in r.model.openings:
                if o.wall_id == f.id:
                    oc = np.asarray(o.corners, dtype=np.float64)
                    ops.append(BuildingOpening(len(ops), o.kind, walls[-1].id, (r.id, OUTSIDE),
                                               oc[:, :2].mean(axis=0) - n * thickness / 2, o.width,
                                               o.height, o.sill))
    slabs = tuple(Slab(k, s.index, "floor", np.zeros((0, 2)), s.elevation - 0.3, s.elevation, False)
                  for k, s in enumerate(storeys))
    adj = tuple((o.rooms[0], o.id, OUTSIDE) for o in ops if o.kind == "door")
    return WallsResult(tuple(walls), tuple(ops), adj, slabs, (), {})


def row(label: str, seed: int, sc, t: float) -> str:
    pe = np.abs(sc.partition_thickness_errors)
    ee = np.abs(sc.exterior_thickness_errors)
    slabs = [e for e in sc.slab_thickness_errors]
    return (f"| {seed} | {label} | {sc.rooms_true} | {sc.walls_matched}/{sc.walls_true} | "
            f"{(pe.max() if len(pe) else float('nan')):.3f} | {(np.mean(pe <= 0.01) if len(pe) else float('nan')):.2f} | "
            f"{(np.median(ee) if len(ee) else float('nan')):.3f} | {sc.wall_iou:.3f} | "
            f"{sc.opening_precision_kind:.3f} / {sc.opening_recall_kind:.3f} | {sc.adjacency_correct}/{sc.adjacency_true} | "
            f"{' '.join(f'{e:+.3f}' for e in slabs)} | {t:.2f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=[2, 10, 14, 15])
    ap.add_argument("--held-out", type=int, nargs="*", default=[])
    ap.add_argument("--step", type=float, default=0.5, help="scan step, degrees")
    ap.add_argument("--cache", default=None, help="folder caching the reconstructed rooms per seed")
    a = ap.parse_args(argv)
    from building_rooms import as_building

    from pcrecon.building.evaluate import score
    from pcrecon.building.walls import walls_between_rooms

    print("| seed | method | rooms | walls matched | partition max abs err m | partitions within 1 cm | "
          "exterior median abs err m | wall IoU | openings P / R (kind) | door adjacency | slab errors m "
          "(ground, between, roof) | seconds |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for group, seeds in (("tuning", a.seeds), ("held-out", a.held_out)):
        for seed in seeds:
            rooms, storeys, truth, offset = rooms_of(seed, a.step, a.cache)
            t = time.perf_counter()
            res = walls_between_rooms(rooms, storeys)
            t1 = time.perf_counter() - t
            print(row(f"walls ({group})", seed, score(as_building(rooms, storeys, res, offset), truth), t1))
            t = time.perf_counter()
            base = per_room(rooms, storeys)
            t2 = time.perf_counter() - t
            print(row(f"per-room ({group})", seed, score(as_building(rooms, storeys, base, offset), truth), t2))
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
