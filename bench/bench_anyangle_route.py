"""Cost of the any-angle hook (issue 19) on Manhattan scans: reconstruct with the hook vs skipped.

In one process, on the scans bench_build.py keeps in --scan-dir (office, l_hallway, stairway at
their default steps): per repeat one reconstruction with the hook and one with
``pcrecon.anyangle.dispatch.route`` replaced by "not mine", alternating which goes first; the
medians of the paired wall and CPU differences, and the CPU time of route() alone (after the
sample the Manhattan run draws anyway).  CPU time says more than wall time on a loaded VM.

Run:  .venv/bin/python bench/bench_anyangle_route.py office,l_hallway,stairway 6 /tmp/angle-benchscans
"""

from __future__ import annotations

import sys
import time

import numpy as np


def main(scenes: str, repeat: int, scan_dir: str) -> None:
    import pcrecon.manhattan.reconstruct as mr
    import pcrecon.manhattan.sampling as ms
    from pcrecon import synth
    from pcrecon.anyangle import dispatch

    orig = dispatch.route
    for scene in scenes.split(","):
        cloud, _ = synth.read_scan(f"{scan_dir}/{scene}_default.las")
        mr.reconstruct(cloud)  # warm-up (first calls into OpenCV, page faults)
        d_wall, d_cpu, route_cpu = [], [], []
        for k in range(repeat):
            out = {}
            for mode in (("hook", "skip") if k % 2 == 0 else ("skip", "hook")):
                dispatch.route = orig if mode == "hook" else (lambda *a, **kw: None)
                ms._UNIFORM.clear()  # each run draws its own sample, as a fresh process does
                t, c = time.perf_counter(), time.process_time()
                mr.reconstruct(cloud)
                out[mode] = (time.perf_counter() - t, time.process_time() - c)
            d_wall.append(out["hook"][0] - out["skip"][0])
            d_cpu.append(out["hook"][1] - out["skip"][1])
            dispatch.route = orig
            ms._UNIFORM.clear()
            ms.sample(cloud.xyz, 120_000, 0)  # the draw the Manhattan run makes anyway
            c = time.process_time()
            assert orig(cloud.xyz, cloud.offset, None, {}) is None
            route_cpu.append(time.process_time() - c)
        print(f"{scene} {len(cloud.xyz)} points: paired wall diff median {np.median(d_wall):.3f} s, "
              f"CPU diff median {np.median(d_cpu):.3f} s, route() alone CPU median {np.median(route_cpu):.3f} s "
              f"(n={len(d_wall)}); wall diffs {np.round(d_wall, 3).tolist()}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
