"""Paired in-process timing of ``reconstruct`` against a baseline revision (issue 17 speed).

Run:  PYTHONPATH=. .venv/bin/python bench/bench_reconstruct_paired.py --baseline /tmp/wt-old [--rounds 3]
      [--scenes office,l_hallway,stairway,stairway:0.2032]
(``--baseline`` is a checkout of the baseline revision, e.g. ``git worktree add /tmp/wt-old 4ccd361``.)
Each scene is scanned once (pcrecon.synth, seed 0; ``scene:STEP`` at that angular step) and saved as
.npy; every round runs one process of this tree and one of the baseline (alternating which goes
first), each timing 3 ``reconstruct`` calls after a warm-up.  Printed per scene: the medians of wall
and CPU (process time, all threads) seconds and of the paired differences (this minus baseline):
on a shared VM whose speed drifts, only the paired differences and CPU time mean anything.
"""
from __future__ import annotations

import argparse
import json
import statistics as st
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHILD = """
import sys, time, json, numpy as np
from pcrecon.manhattan.reconstruct import reconstruct
xyz = np.load(sys.argv[1]); reconstruct(xyz)
ts, cs = [], []
for _ in range(3):
    t = time.perf_counter(); c = time.process_time(); m = reconstruct(xyz)
    ts.append(time.perf_counter() - t); cs.append(time.process_time() - c)
print(json.dumps({"t": float(np.median(ts)), "cpu": float(np.median(cs)), "corners": len(m.corners)}))
"""


def one(tree: Path, npy: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(npy)], cwd=tree, env={"PYTHONPATH": str(tree), "PATH": ""},
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    import numpy as np

    from pcrecon import synth

    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", required=True, help="path of a checkout of the baseline revision")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenes", default="office,l_hallway,stairway,stairway:0.2032")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for spec in a.scenes.split(","):
            name, _, step = spec.partition(":")
            cloud, _ = synth.scan(getattr(synth, name)(seed=0), seed=0, **({"step_deg": float(step)} if step else {}))
            npy = Path(d) / f"{name}.npy"
            np.save(npy, cloud.xyz)
            new, old = [], []
            for r in range(a.rounds):
                for tree, acc in ((ROOT, new), (Path(a.baseline), old))[:: 1 if r % 2 else -1]:
                    acc.append(one(tree, npy))
            dw = [x["t"] - y["t"] for x, y in zip(new, old)]
            dc = [x["cpu"] - y["cpu"] for x, y in zip(new, old)]
            print(f"| {spec} | {len(cloud.xyz):,} | {st.median(x['t'] for x in new):.2f} | "
                  f"{st.median(x['t'] for x in old):.2f} | {st.median(dw):+.2f} ({sum(v < 0 for v in dw)}/{len(dw)} faster) | "
                  f"{st.median(x['cpu'] for x in new):.2f} | {st.median(x['cpu'] for x in old):.2f} | "
                  f"{st.median(dc):+.2f} | {new[0]['corners']} / {old[0]['corners']} |", flush=True)


if __name__ == "__main__":
    main()
