"""Benchmark of the wall-opening stage (pcrecon.manhattan.openings) on synth scenes.

Ground-truth wall faces and levels are given, so this measures the opening stage
alone: precision / recall with the right kind (door / window), opening corner
errors, and the time of the stage.  Prints a markdown table and writes
bench/results/openings.md.

    .venv/bin/python bench/bench_openings.py [--quick]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from pcrecon import synth
from pcrecon.manhattan.openings import detect_openings_detailed

CASES = [
    ("office", {}, None),
    ("hallway", {}, None),
    ("stairway", {}, None),
    ("georef", {}, None),
    ("office", {"frames": True}, None),
    ("hallway", {"frames": True, "rooms_behind": True}, None),
    ("office", {}, 0.6),
    ("hallway", {}, 0.6),
    ("office", {}, 1.0),
    ("hallway", {}, 1.0),
]


def run(seeds=(0, 1, 2)):
    rows = []
    for name, kw, step in CASES:
        for seed in seeds:
            scene = synth.SCENES[name](seed=seed, **kw)
            cloud, gt = synth.scan(scene, seed=seed, step_deg=step)
            t = time.perf_counter()
            res = detect_openings_detailed(cloud.xyz, gt.wall_faces, gt.levels)
            dt = time.perf_counter() - t
            m = gt.match_openings(res.openings, tol=0.10)
            err = np.concatenate([
                np.linalg.norm(np.asarray(res.openings[fj].corners) - np.asarray(gt.openings[ti].corners), axis=1)
                for ti, fj, _ in m["pairs"]]) if m["pairs"] else np.array([np.nan])
            closed_hit = sum(
                1 for o in res.openings for c in gt.closed_doors
                if np.linalg.norm(np.asarray(o.corners) - np.asarray(c.corners), axis=1).mean() < 0.1)
            rows.append({
                "scene": name + ("+" + "+".join(k for k in kw) if kw else ""),
                "step": step if step else scene.default_step_deg, "seed": seed, "points": len(cloud),
                "true": len(gt.openings), "found": len(res.openings), "precision": m["precision"],
                "recall": m["recall"], "kind_err": m["kind_errors"], "closed_found": closed_hit,
                "max_mm": float(np.nanmax(err)) * 1000, "rmse_mm": float(np.sqrt(np.nanmean(err**2))) * 1000,
                "time_s": dt,
            })
            r = rows[-1]
            print(f"{r['scene']:28s} step {r['step']:.2f} seed {seed} P {r['precision']:.2f} R {r['recall']:.2f} "
                  f"max {r['max_mm']:.1f} mm  {dt:.2f} s", file=sys.stderr, flush=True)
    return rows


def table(rows) -> str:
    head = ("| scene | step (deg) | seed | points | openings (true/found) | precision | recall | kind errors "
            "| closed doors found | corner max (mm) | corner RMSE (mm) | stage time (s) |")
    out = [head, "|" + "---|" * 12]
    for r in rows:
        out.append(f"| {r['scene']} | {r['step']:.2f} | {r['seed']} | {r['points']:,} | {r['true']}/{r['found']} | "
                   f"{r['precision']:.2f} | {r['recall']:.2f} | {r['kind_err']} | {r['closed_found']} | "
                   f"{r['max_mm']:.1f} | {r['rmse_mm']:.1f} | {r['time_s']:.2f} |")
    return "\n".join(out)


if __name__ == "__main__":
    rows = run(seeds=(0,) if "--quick" in sys.argv else (0, 1, 2))
    md = ("## Wall openings (stage alone, ground-truth wall faces)\n\n"
          "`.venv/bin/python bench/bench_openings.py` on the 2-core shared machine. Openings matched to the "
          "ground truth when the mean corner distance is <= 10 cm and the kind agrees; corner errors over all "
          "4 corners of every matched opening. Paper (seed 001): corner RMSE about 3 cm overall, larger at "
          "openings.\n\n" + table(rows) + "\n")
    print(md)
    out = Path(__file__).parent / "results" / "openings.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(md)
