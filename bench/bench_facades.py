"""Facade recognition benchmark (seed 004): F1 vs the paper, real data, Dask speed-up.

Run:  .venv/bin/python bench/bench_facades.py [--points 10e6] [--quick]
Prints markdown tables and writes bench/results/facades.md.

* Generated city blocks (pcrecon.synth.facades): 2 x 3 lots with box / L / tower /
  curved-front buildings, gabled and flat roofs, balconies, trees, cars, garden walls;
  footprints displaced by up to 1 m, rotated up to 1 deg, simplified by 0.3 m.
  Airborne (flight lines, +-25 deg swath) and street (terrestrial stations) scans.
  Point-level facade precision / recall / F1 (the paper's definitions).
* Real data: NUIST street facades (terrestrial, every point labelled wall / window /
  door; facade = wall) and the AHN tile with BAG footprints (airborne; precision against
  the building class, and precision / recall against a wall proxy, see
  pcrecon.facades.metrics.airborne_wall_proxy).
* Scale: a generated street scan of about ``--points`` points, serial vs a local Dask
  cluster of 2 worker processes; results compared bit for bit.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data" / "facades"
PAPER = {"precision": 0.551, "recall": 0.944, "f1": 0.696, "prior_f1": 0.617}


def _load():
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def generated(quick: bool):
    from pcrecon.facades.metrics import point_scores
    from pcrecon.synth.facades import city_block, scan_block
    from pcrecon.workflows.facades import recognize_facades

    rows, radius_rows = [], []
    seeds = (0,) if quick else (0, 1, 2)
    for seed in seeds:
        block = city_block(seed=seed)
        for mode, kw in (("airborne", {"spacing": 0.4}), ("street", {"step_deg": 1.0 if quick else 0.7})):
            cloud = scan_block(block, mode, seed=seed, **kw)
            t = time.perf_counter()
            res = recognize_facades(cloud, block.footprints, executor="serial")
            dt = time.perf_counter() - t
            s = point_scores(res.facade, cloud.attributes["gt_facade"])
            rows.append((seed, mode, len(cloud), int(cloud.attributes["gt_facade"].sum()), s, dt,
                         len(res.facades), sum(f.kind == "cylinder" for f in res.facades)))
            for cyl in block.cylinders:
                cands = [f for f in res.facades if f.kind == "cylinder" and
                         np.linalg.norm(f.surface.centre[:2] - cyl["centre"]) < 0.15 * cyl["radius"]]
                if cands:
                    best = max(cands, key=lambda f: f.n_points)
                    err = abs(best.surface.radius - cyl["radius"]) / cyl["radius"]
                    radius_rows.append((seed, mode, cyl["building"], cyl["radius"], best.surface.radius, err))
                else:
                    radius_rows.append((seed, mode, cyl["building"], cyl["radius"], float("nan"), float("nan")))
            print(f"  generated seed {seed} {mode}: {s}", flush=True)
    return rows, radius_rows


def real():
    from pcrecon import io
    from pcrecon.facades.footprints import read_footprints
    from pcrecon.facades.metrics import airborne_wall_proxy, point_scores
    from pcrecon.workflows.facades import recognize_facades

    out = []
    for b in (1, 2):
        c = io.read(DATA / f"building_{b}_facade_1_labelled.ply")
        t = time.perf_counter()
        res = recognize_facades(c, None, executor="serial")
        dt = time.perf_counter() - t
        lab = c.attributes["label"]
        out.append((f"NUIST building {b} (terrestrial)", len(c), "label == wall",
                    point_scores(res.facade, lab == 0), dt, len(res.facades)))
    c = io.read(DATA / "ahn_2386_9702.laz")
    fs = read_footprints(DATA / "bag_buildings_demo.csv")
    t = time.perf_counter()
    res = recognize_facades(c, fs, executor="serial")
    dt = time.perf_counter() - t
    cls = c.attributes["classification"]
    proxy = airborne_wall_proxy(c.xyz, cls, [f.polygon for f in res.footprints.footprints])
    out.append(("AHN 2386_9702 + BAG (airborne)", len(c), "wall proxy",
                point_scores(res.facade, proxy), dt, len(res.facades)))
    bprec = float((cls[res.facade] == 6).mean()) if res.facade.any() else 0.0
    return out, bprec, len(res.regions)


def openings(seeds) -> list[str]:
    """Wall-point scores with and without the openings stage: NUIST facades and generated
    street facades (settings drawn from pcrecon.synth.facades.STREET_FACADE_RANGES)."""
    from pcrecon import io
    from pcrecon.facades.metrics import point_scores
    from pcrecon.facades.recognize import FacadeParams
    from pcrecon.synth.facades import scan_street_facade, street_facade
    from pcrecon.workflows.facades import recognize_facades

    cases = [(f"NUIST building {b}", lambda b=b: io.read(DATA / f"building_{b}_facade_1_labelled.ply"))
             for b in (1, 2)]
    cases += [(f"generated street facade, seed {s}", lambda s=s: scan_street_facade(street_facade(s), seed=s))
              for s in seeds]
    lines = ["### Windows and doors kept out of the facade class (openings stage)", "",
             "Wall points (label 0) against everything else; 'plane only' is the recognizer without "
             "the openings stage (`FacadeParams(openings=False)`). Window / door kept out: share of "
             "those points not labelled facade.", "",
             "| data | points | plane only P / R / F1 | openings P / R / F1 | window kept out | "
             "door kept out | time (s) |", "|---|---|---|---|---|---|---|"]
    for name, load in cases:
        c = load()
        lab = c.attributes["label"]
        s0 = point_scores(recognize_facades(c, None, executor="serial",
                                            params=FacadeParams(openings=False)).facade, lab == 0)
        t = time.perf_counter()
        res = recognize_facades(c, None, executor="serial")
        dt = time.perf_counter() - t
        s = point_scores(res.facade, lab == 0)
        kept = [1 - res.facade[lab == k].mean() if (lab == k).any() else float("nan") for k in (1, 2)]
        lines.append(f"| {name} | {len(c):,} | {s0.precision:.3f} / {s0.recall:.3f} / {s0.f1:.3f} | "
                     f"{s.precision:.3f} / {s.recall:.3f} / **{s.f1:.3f}** | {kept[0]:.3f} | "
                     f"{kept[1]:.3f} | {dt:.1f} |")
        print(lines[-1], flush=True)
    return lines + [""]


def scale(points: float):
    from pcrecon.synth.facades import city_block, scan_block
    from pcrecon.workflows.facades import recognize_facades

    block = city_block(seed=0)
    # 0.5 deg over all stations gives ~5.2 M points; the count scales with 1/step^2.
    step = float(np.clip(0.5 * np.sqrt(5.2e6 / points), 0.2, 3.0))
    t = time.perf_counter()
    cloud = scan_block(block, "street", step_deg=step, seed=0)
    gen = time.perf_counter() - t
    print(f"  scale: {len(cloud):,} points generated in {gen:.0f} s (step {step:.2f} deg)", flush=True)
    runs = {}
    for name, kw in (("serial", {"executor": "serial"}),
                     ("Dask local cluster, 2 worker processes", {"executor": "local", "workers": 2,
                                                                 "processes": True}),
                     ("Dask local cluster, 2 worker threads", {"executor": "local", "workers": 2,
                                                               "processes": False})):
        load = _load()
        t = time.perf_counter()
        res = recognize_facades(cloud, block.footprints, resample="none", **kw)
        dt = time.perf_counter() - t
        runs[name] = (res, dt, load, _load())
        print(f"  scale: {name}: {dt:.1f} s", flush=True)
    r0 = next(iter(runs.values()))[0]
    same = all(np.array_equal(r0.facade, r.facade) and np.array_equal(r0.primitive, r.primitive)
               and repr([f.params for f in r0.facades]) == repr([f.params for f in r.facades])
               for r, *_ in runs.values())
    return len(cloud), len(r0.regions), runs, same


def _scale_lines(points: float) -> list[str]:
    print("scale ...", flush=True)
    n, nroi, runs, same = scale(points)
    lines = [f"### Scale: {n:,}-point generated street scan, {nroi} RoIs", "",
             f"Command: `.venv/bin/python bench/bench_facades.py --scale-only"
             f"{'' if points == 10e6 else f' --points {points:g}'}`.", "",
             "| executor | time (s) | points / s | speed-up | load avg before / after |",
             "|---|---|---|---|---|"]
    t0 = next(iter(runs.values()))[1]
    for name, (res, dt, l0, l1) in runs.items():
        lines.append(f"| {name} | {dt:.1f} | {n / dt:,.0f} | {t0 / dt:.2f} x | {l0:.1f} / {l1:.1f} |")
    lines += ["", f"Results identical to the serial run: **{'yes' if same else 'NO'}** "
              "(per-point labels, primitive ids and every fitted parameter, all executors). The machine "
              "has 2 cores shared with other jobs (the load averages above are far above 2), so these "
              "speed-ups say little about an idle machine or a real cluster.", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=float, default=10e6, help="size of the scaling scene")
    ap.add_argument("--quick", action="store_true", help="one seed, coarser street scans")
    ap.add_argument("--skip-scale", action="store_true")
    ap.add_argument("--scale-only", action="store_true",
                    help="rerun only the scale section and replace it in bench/results/facades.md")
    ap.add_argument("--openings-only", action="store_true",
                    help="only the openings section (NUIST + generated street facades, seeds 10-15 "
                         "never used while tuning), written to bench/results/facades_openings.md")
    args = ap.parse_args()
    out = ROOT / "bench" / "results" / "facades.md"
    if args.openings_only:
        text = "\n".join(["Command: `.venv/bin/python bench/bench_facades.py --openings-only`", ""]
                         + openings(range(10, 16))) + "\n"
        (ROOT / "bench" / "results" / "facades_openings.md").write_text(text)
        print(text)
        return
    if args.scale_only:
        old = out.read_text() if out.exists() else ""
        head = old.split("### Scale:")[0].rstrip() + "\n\n" if old else ""
        text = head + "\n".join(_scale_lines(args.points)) + "\n"
        print(text)
        out.write_text(text)
        return

    lines = ["## Facade recognition (seed 004)", "",
             f"Command: `.venv/bin/python bench/bench_facades.py{' --quick' if args.quick else ''}"
             f"{'' if args.points == 10e6 else f' --points {args.points:g}'}`. "
             "Point-level facade precision / recall / F1 as in the paper (eqs. 1-3). "
             f"Paper on H3D: precision {PAPER['precision']}, recall {PAPER['recall']}, "
             f"F1 {PAPER['f1']} (prior method F1 {PAPER['prior_f1']}).", ""]
    print("generated scenes ...", flush=True)
    rows, rad = generated(args.quick)
    lines += ["### Generated city blocks (2 x 3 buildings; footprints displaced <= 1 m, simplified)", "",
              "| seed | scan | points | facade points (truth) | precision | recall | F1 | F1 vs paper | facades (cyl.) | time (s) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for seed, mode, n, ng, s, dt, nf, nc in rows:
        lines.append(f"| {seed} | {mode} | {n:,} | {ng:,} | {s.precision:.3f} | {s.recall:.3f} | "
                     f"**{s.f1:.3f}** | {s.f1 - PAPER['f1']:+.3f} | {nf} ({nc}) | {dt:.1f} |")
    tp = sum(r[4].tp for r in rows)
    fp = sum(r[4].fp for r in rows)
    fn = sum(r[4].fn for r in rows)
    P, R = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    lines += [f"| all | pooled | | | {P:.3f} | {R:.3f} | **{2 * P * R / (P + R):.3f}** | "
              f"{2 * P * R / (P + R) - PAPER['f1']:+.3f} | | |", ""]
    lines += ["Curved facades (cylinders): fitted radius vs true radius.", "",
              "| seed | scan | building | true r (m) | fitted r (m) | error |", "|---|---|---|---|---|---|"]
    for seed, mode, b, rt, rf, e in rad:
        lines.append(f"| {seed} | {mode} | {b} | {rt:.2f} | {rf:.2f} | {100 * e:.1f} % |")
    lines.append("")
    print("real data ...", flush=True)
    real_rows, bprec, nroi = real()
    lines += ["### Real data", "",
              "| data | points | reference | precision | recall | F1 | facades | time (s) |",
              "|---|---|---|---|---|---|---|---|"]
    for name, n, ref, s, dt, nf in real_rows:
        lines.append(f"| {name} | {n:,} | {ref} | {s.precision:.3f} | {s.recall:.3f} | {s.f1:.3f} | {nf} | {dt:.1f} |")
    lines += ["", f"AHN: {bprec:.1%} of the facade points are ASPRS class 6 (building); {nroi} RoIs from "
              "the BAG footprints near the tile. The AHN tile has no facade label: the wall proxy is class-6 "
              "points within 1.5 m of a BAG outline inside a vertical stack (points 0.5 m above and below "
              "within 0.5 m); it keeps some roof-edge points under parapets and misses the top and bottom "
              "half metre of walls, so both figures against it are pessimistic. NUIST: the recognizer's facade is the structural wall plane; windows, doors and "
              "shop fronts in it are found as openings (pcrecon.facades.openings) and kept out.", ""]
    lines += openings(range(10, 12) if args.quick else range(10, 20))
    if not args.skip_scale:
        lines += _scale_lines(args.points)
    text = "\n".join(lines) + "\n"
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
