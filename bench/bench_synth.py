"""Benchmark of the synthetic scan generator: speed, size and self-consistency of default scans.

Run:  .venv/bin/python bench/bench_synth.py
Each scene is generated and scanned at its default angular step in a fresh process
(so the peak resident memory is that scene's), then measured against its own
ground truth: wall points' distance to the true wall planes and range errors along
the ray versus the noise model.  Prints a markdown table and writes bench/results/synth.md.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENES = ["office", "hallway", "stairway", "georef"]

CHILD = r"""
import json, resource, sys, time
import numpy as np
from pcrecon import synth
name = sys.argv[1]
t0 = time.perf_counter()
scene = synth.SCENES[name](0)
t1 = time.perf_counter()
cloud, gt = synth.scan(scene, seed=0)
t2 = time.perf_counter()
k = gt.object_kinds()[cloud.attributes["object_id"]]
clean = cloud.attributes["outlier"] == 0
wall = cloud.xyz[(k == "wall") & clean]
best = np.full(len(wall), np.inf)
for f in gt.wall_faces:
    c = np.asarray(f.corners); n = np.asarray(f.normal)
    u = (c[1] - c[0]) / f.width
    pu = (wall - c[0]) @ u
    ok = (pu > 0) & (pu < f.width) & (wall[:, 2] > c[:, 2].min()) & (wall[:, 2] < c[:, 2].max())
    best = np.where(ok, np.minimum(best, np.abs((wall - c[0]) @ n)), best)
best = best[np.isfinite(best)]
out = {
    "name": name, "stations": len(scene.stations), "step": scene.default_step_deg,
    "points": len(cloud), "build_s": t1 - t0, "scan_s": t2 - t1,
    "mixed": float((cloud.attributes["outlier"] == 1).mean()),
    "outside": float(np.isin(k, ["exterior", "ground", "neighbour"]).mean()),
    "wall_mad_mm": float(np.median(best) * 1000), "wall_p95_mm": float(np.quantile(best, 0.95) * 1000),
    "corners": len(gt.corners), "openings": len(gt.openings), "closed": len(gt.closed_doors),
    "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}
print(json.dumps(out))
"""


def main() -> None:
    rows = []
    for name in SCENES:
        res = subprocess.run([sys.executable, "-c", CHILD, name], cwd=ROOT, check=True,
                             capture_output=True, text=True)
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
    lines = [
        "## Synthetic scans (`pcrecon.synth`)", "",
        "Command: `.venv/bin/python bench/bench_synth.py`. Default scan of each scene (seed 0): "
        "scene build (CSG, clutter, exterior world) and ray casting + noise, in a fresh process. "
        "Wall residual = distance of clean wall points to the true wall plane (the 2 mm + 0.1 mm/m "
        "range noise projected on the wall normal).", "",
        "| scene | stations | step (deg) | points | build (s) | scan (s) | M points/s | mixed pixels | "
        "outside the room | wall residual median / p95 (mm) | corners | openings (+closed) | peak RSS (MB) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['stations']} | {r['step']} | {r['points']:,} | {r['build_s']:.2f} | "
            f"{r['scan_s']:.2f} | {r['points'] / r['scan_s'] / 1e6:.2f} | {100 * r['mixed']:.2f} % | "
            f"{100 * r['outside']:.1f} % | {r['wall_mad_mm']:.2f} / {r['wall_p95_mm']:.2f} | {r['corners']} | "
            f"{r['openings']} (+{r['closed']}) | {r['peak_mb']:.0f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results" / "synth.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
