"""Benchmark of the building generator (issue 18): size, speed and self-consistency of its scans,
and what today's single-room ``build`` scores on them (the baseline the issue starts from).

Run:  .venv/bin/python bench/bench_building_synth.py [--quick]
Part 1: every tuning and held-out seed, default building, scanned at 1.0 deg (--quick: 2.0):
truth counts, points, times, share of points outside (ground and neighbours through the
windows), and the 99th percentile of the distance of clean wall/floor/ceiling/reveal points
(100 000 drawn at random) to the true room surfaces.  Part 2: a 7-room storey at the default step (the issue's size and
time budget).  Part 3: today's ``build`` (stations given) on one-storey 7-room buildings of
three tuning and three held-out seeds, scored with :func:`pcrecon.building.evaluate.score`.
Part 4 (alone: ``--ifc``): survey scans of AC20-FZK-Haus and the Duplex with their IfcSpace
truth, space areas against the model's own quantities.  Prints markdown and writes bench/results/building_synth.md.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pcrecon.building.evaluate import score  # noqa: E402
from pcrecon.building.evaluate_truth import single_room_building  # noqa: E402
from pcrecon.synth.building import (HELD_OUT_SEEDS, TUNING_SEEDS, random_building, scan_building,  # noqa: E402
                                    truth_surface_distance)

SHELL = ["wall", "floor", "ceiling", "reveal"]
SAMPLE = 100_000  # shell points per building measured against the truth surfaces


def part1(step: float) -> list[str]:
    rows = ["| set | seed | storeys | rooms | walls | doors (closed) | windows | stair | stations | points | "
            "gen s | scan s | outside % | p99 dist mm |",
            "|---|---:|---:|---:|---:|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for name, seeds in (("tuning", TUNING_SEEDS), ("held-out", HELD_OUT_SEEDS)):
        for seed in seeds:
            t0 = time.perf_counter()
            b = random_building(seed)
            t1 = time.perf_counter()
            cloud, _ = scan_building(b, seed=0, step_deg=step)
            t2 = time.perf_counter()
            k = b.scene.kinds()[cloud.attributes["object_id"]]
            sel = np.flatnonzero(np.isin(k, SHELL) & (cloud.attributes["outlier"] == 0))
            sel = np.random.default_rng(0).choice(sel, min(len(sel), SAMPLE), replace=False)
            d = truth_surface_distance(b.truth, cloud.xyz[sel])
            s = b.truth.summary()
            rows.append(f"| {name} | {seed} | {s['storeys']} | {s['rooms']} | {s['walls']} | {s['doors']} "
                        f"({s['closed_doors']}) | {s['windows']} | {'yes' if s['stairs'] else 'no'} | "
                        f"{s['stations']} | "
                        f"{len(cloud)} | {t1 - t0:.2f} | {t2 - t1:.1f} | "
                        f"{100 * np.isin(k, ['ground', 'exterior']).mean():.2f} | {1000 * np.quantile(d, 0.99):.1f} |")
            print(rows[-1], flush=True)
    return rows


def part2() -> list[str]:
    rows = ["| building | points | gen s | scan s |", "|---|---:|---:|---:|"]
    for seed in (3, 1001):
        t0 = time.perf_counter()
        b = random_building(seed, storeys=1, rooms=7)
        t1 = time.perf_counter()
        cloud, _ = scan_building(b, seed=0)
        t2 = time.perf_counter()
        rows.append(f"| seed {seed}, 1 storey, 7 rooms + corridor, default step | {len(cloud)} | {t1 - t0:.2f} | "
                    f"{t2 - t1:.1f} |")
        print(rows[-1], flush=True)
    return rows


def part3(step: float) -> list[str]:
    from pcrecon.workflows.build import build

    rows = ["| set | seed | true rooms | found | merged | dropped | min IoU | walls IoU | openings found / true | "
            "recall by position | adjacency | build s |", "|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---|---:|"]
    for name, seeds in (("tuning", TUNING_SEEDS[:3]), ("held-out", HELD_OUT_SEEDS[:3])):
        for seed in seeds:
            b = random_building(seed, storeys=1, rooms=7)
            cloud, st = scan_building(b, seed=0, step_deg=step)
            t0 = time.perf_counter()
            try:
                m = build(cloud, write=False, stations=st)
            except Exception as exc:  # today's build may refuse a building scan
                rows.append(f"| {name} | {seed} | {len(b.truth.rooms)} | refused: {type(exc).__name__} |||||||||")
                continue
            dt = time.perf_counter() - t0
            sc = score(single_room_building(m), b.truth)
            rows.append(f"| {name} | {seed} | {sc.rooms_true} | {sc.rooms_found} | {sc.merged} | {sc.dropped} | "
                        f"{sc.min_room_iou:.2f} | {sc.wall_iou:.2f} | {sc.openings_found} / {sc.openings_true} | "
                        f"{sc.opening_recall_position:.2f} | {sc.adjacency_correct} / {sc.adjacency_true} | {dt:.1f} |")
            print(rows[-1], flush=True)
    return rows


def part4(step: float) -> list[str]:
    """Survey scans of the architects' models, their IfcSpace truth, areas against the model's own."""
    import ifcopenshell
    import ifcopenshell.util.element as ue

    from pcrecon.synth.ifcscan import scan_ifc_building

    rows = ["| model | storeys | spaces | stations | walls | doors | windows | slabs | points | time s | "
            "space area: section / model's own (min..max) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for name, pset, prop in (("AC20-FZK-Haus.ifc", "BaseQuantities", "GrossFloorArea"),
                             ("Ifc2x3_Duplex_Architecture.ifc", "PSet_Revit_Dimensions", "Area")):
        path = ROOT.parent / "shared" / "data" / "ifc" / name
        t0 = time.perf_counter()
        cloud, info, t = scan_ifc_building(path, seed=0, step_deg=step)
        dt = time.perf_counter() - t0
        f = ifcopenshell.open(str(path))
        own = {str(sp.Name): ue.get_psets(sp).get(pset, {}).get(prop) for sp in f.by_type("IfcSpace")}
        ratios = [r.area / own[r.name] for r in t.rooms if own.get(r.name)]
        s = t.summary()
        rows.append(f"| {name} | {s['storeys']} | {s['rooms']} | {s['stations']} | {s['walls']} | {s['doors']} | "
                    f"{s['windows']} | {s['slabs']} | {len(cloud)} | {dt:.0f} | {min(ratios):.4f}..{max(ratios):.4f} "
                    f"({pset}.{prop}) |")
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    quick = "--quick" in sys.argv
    step = 2.0 if quick else 1.0
    if "--ifc" in sys.argv:
        print("\n".join(part4(step)))
        return
    out = ["# Building generator (issue 18)", "", f"Part 1: default buildings, {step} deg", ""]
    out += part1(step)
    out += ["", "Part 2: the issue's 7-room storey at the default step", ""] + part2()
    out += ["", f"Part 3: today's single-room build on 7-room storeys ({step} deg), scored", ""] + part3(step)
    out += ["", f"Part 4: survey scans of the architects' models ({step} deg)", ""] + part4(step)
    text = "\n".join(out) + "\n"
    res = ROOT / "bench" / "results"
    res.mkdir(exist_ok=True)
    (res / "building_synth.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
