"""Cost of the any-angle hook (issue 19) on Manhattan scans: reconstruct with the hook vs skipped.

In one process, on the scans bench_build.py keeps in --scan-dir (office, l_hallway, stairway at
their default steps): per repeat one reconstruction with the hook and one with
``pcrecon.anyangle.dispatch.route`` replaced by "not mine", alternating which goes first; the
medians of the paired wall and CPU differences, and the CPU time of route() alone (after the
sample the Manhattan run draws anyway).  CPU time says more than wall time on a loaded VM.

Run:  .venv/bin/python bench/bench_anyangle_route.py office,l_hallway,stairway 6 /tmp/angle-benchscans

import time, numpy as np, sys
from pcrecon import synth
from pcrecon.anyangle import dispatch
import pcrecon.manhattan.reconstruct as mr
orig = dispatch.route
res = {}
for scene in sys.argv[1].split(","):
    cloud, gt = synth.read_scan(f"{sys.argv[3]}/{scene}_default.las")
    mr.reconstruct(cloud)
    d_wall, d_cpu, route_cpu = [], [], []
    for k in range(int(sys.argv[2])):
        out = {}
        for mode in (("hook", "skip") if k % 2 == 0 else ("skip", "hook")):
            dispatch.route = orig if mode == "hook" else (lambda *a, **kw: None)
            mr._UNIFORM.clear()
            t, c = time.perf_counter(), time.process_time()
            mr.reconstruct(cloud)
            out[mode] = (time.perf_counter() - t, time.process_time() - c)
        d_wall.append(out["hook"][0] - out["skip"][0]); d_cpu.append(out["hook"][1] - out["skip"][1])
        dispatch.route = orig
        mr._UNIFORM.clear(); mr._sample(cloud.xyz, 120_000, 0)
        c = time.process_time(); assert orig(cloud.xyz, cloud.offset, None, {}) is None; route_cpu.append(time.process_time() - c)
    print(scene, len(cloud.xyz), "paired wall diff median %.3f s, cpu diff median %.3f s, route alone cpu median %.3f s (n=%d)" % (
        np.median(d_wall), np.median(d_cpu), np.median(route_cpu), len(d_wall)), np.round(d_wall, 3), np.round(route_cpu, 3), flush=True)
