"""Benchmark of our M3C2 (pcrecon.deviation.m3c2) against py4dgeo 1.2, side by side.

Run:  PY4DGEO_PYTHON=/tmp/py4dgeo-venv/bin/python .venv/bin/python bench/bench_m3c2.py
Writes bench/results/m3c2.md and prints the same markdown.

Same clouds, core points, normals and parameters for both (IFC-staal.ifc sampled at 2 cm
as the design cloud, the seed-3 simulated scan's true surface points as the compared cloud,
design normals at the core points, r = 0.03 m, h = 0.1 m), in two setups:

- ``grid``: up to 200 000 core points on the 1 cm grid the scan occupies (shifted by 1.23 mm
  so that no core point coincides with a design sample);
- ``scan``: 50 000 core points taken from the scan itself.

Each implementation runs in a fresh subprocess of its own interpreter (py4dgeo is not a
dependency of pcrecon: python3 -m venv /tmp/py4dgeo-venv && /tmp/py4dgeo-venv/bin/pip install
'py4dgeo==1.2.*'), three times in a row on the same inputs: the first call is reported as
"cold" (for ours it imports numba and loads the compiled loop from numba's disk cache; a
warm-up process run before fills that cache, and its time is reported as the one-off
compile time), the median of all three as "median". Wall and CPU time (user + system of the
process, all threads) are given, so a busy machine shows as wall >> CPU / threads; the load
average is recorded before and after. Peak memory is the process's maximum resident set
size, before the first call (interpreter, imports, inputs) and after the last.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
IFC = ROOT.parent / "shared" / "data" / "ifc"
R, H = 0.03, 0.1

# both runners: load the inputs, call the implementation `reps` times, report times, CPU and RSS
_COMMON = r'''
import json, os, sys, time
import numpy as np
c1, c2, core, nrm = (np.load(os.path.join(sys.argv[1], f"{k}.npy")) for k in ("c1", "c2", "core", "nrm"))
r, h, reps = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])


def hwm_mb():
    # VmHWM, not ru_maxrss: on Linux the latter is inherited from the (big) parent at fork
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmHWM")) / 1024


rss0 = hwm_mb()
wall, cpu = [], []
for _ in range(reps):
    t, c = time.perf_counter(), time.process_time()
    d, lod, n1, n2 = run()
    wall.append(time.perf_counter() - t)
    cpu.append(time.process_time() - c)
np.save(os.path.join(sys.argv[1], NAME + ".npy"), np.c_[d, lod, n1, n2])
print(json.dumps({"wall": wall, "cpu": cpu, "rss_before_mb": rss0, "rss_peak_mb": hwm_mb(), "threads": THREADS}))
'''

OURS = r'''
import sys
sys.path.insert(0, sys.argv[5])
from pcrecon.deviation.m3c2 import m3c2
NAME = "ours"
THREADS = None  # numba's, known after the first call


def run():
    global THREADS
    res = m3c2(c1, c2, core, cyl_radius=r, max_distance=h, normals=nrm)
    import numba
    THREADS = f"{numba.get_num_threads()} ({numba.threading_layer()})"
    return res.distance, res.lod, res.n1, res.n2
''' + _COMMON

PY4 = r'''
import py4dgeo
NAME = "py4dgeo"
THREADS = str(py4dgeo.get_num_threads())


def run():
    # the KD-trees are built inside py4dgeo's timed call too (ours builds its grid inside m3c2)
    m = py4dgeo.M3C2(epochs=(py4dgeo.Epoch(c1), py4dgeo.Epoch(c2)), corepoints=core, cyl_radius=r,
                     max_distance=h, corepoint_normals=nrm)
    d, u = m.run()
    return d, u["lodetection"], u["num_samples1"], u["num_samples2"]
''' + _COMMON

WARMUP = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
t = time.perf_counter()
from pcrecon.deviation.m3c2 import m3c2
a = np.random.default_rng(0).normal(size=(100, 3))
m3c2(a, a, a[:5], cyl_radius=0.5, max_distance=0.5, normals=np.tile([0, 0, 1.0], (5, 1)))
print(time.perf_counter() - t)
'''


def inputs():
    """(design cloud, scan cloud, design normals), as bench_deviation.py builds them."""
    from pcrecon.deviation.sample_ifc import load_design, sample_design
    from pcrecon.synth.steel import simulate_steel_scan

    d = load_design(IFC / "IFC-staal.ifc")
    s = sample_design(d, 0.02)
    sim = simulate_steel_scan(d, seed=3, density=2500, transform=np.eye(4))
    return s.xyz, sim.design_xyz[sim.element >= 0], s.normals


def core_points(c1, c2, n1, n_core, scan_points_as_core):
    """Core points and their design normals (normal of the nearest design sample)."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(0)
    grid = c2 if scan_points_as_core else np.unique(np.round(c2 / 0.01), axis=0) * 0.01 + 0.00123
    core = grid[rng.choice(len(grid), min(n_core, len(grid)), replace=False)]
    _, i = cKDTree(c1).query(core)
    return core, n1[i].astype(np.float64)


def _run(python, script, tmp, reps, cwd):
    path = os.path.join(tmp, "runner.py")
    Path(path).write_text(script)
    load0 = os.getloadavg()[0]
    p = subprocess.run([python, path, tmp, str(R), str(H), str(reps), str(ROOT)], capture_output=True, text=True,
                       cwd=cwd)
    if p.returncode != 0:
        return {"error": p.stderr[-800:]}
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["load"] = (load0, os.getloadavg()[0])
    return out


def axial_zero_counts(cloud, core, nrm):
    """Points of ``cloud`` in each cylinder at axial distance exactly 0 (same arithmetic as ours)."""
    from scipy.spatial import cKDTree

    out = np.zeros(len(core), np.int64)
    for i, nb in enumerate(cKDTree(cloud).query_ball_point(core, R * (1 + 1e-9), workers=-1)):
        d = cloud[nb] - core[i]
        u = nrm[i] / np.linalg.norm(nrm[i])
        a = d[:, 0] * u[0] + d[:, 1] * u[1] + d[:, 2] * u[2]
        out[i] = np.sum((a == 0) & (np.sum(d * d, axis=1) - a * a <= R * R))
    return out


def compare(ours, ref, zeros=None):
    """Agreement of our (distance, lod, n1, n2) rows with py4dgeo's.

    ``zeros``: (z1, z2) counts of points at axial distance exactly 0 (by our arithmetic), to test
    that these are the whole difference between the two counts: such a point lies on the
    boundary between two of py4dgeo's slabs, each of which excludes it or not depending on
    how its own arithmetic rounds, so py4dgeo counts it 0, 1 or 2 times (ours: once).
    """
    fo, fr = np.isfinite(ours[:, 0]), np.isfinite(ref[:, 0])
    both = fo & fr
    diff = np.abs(ref[both, 0] - ours[both, 0])
    lod_bad = ~(np.abs(ref[both, 1] - ours[both, 1]) < 1e-4)
    single = np.minimum(ours[both, 2], ours[both, 3]) < 2
    out = {"defined_same": float(np.mean(fo == fr)), "within_1mm": float(np.mean(diff < 0.001)),
           "max_abs_diff_m": float(diff.max()) if len(diff) else float("nan"),
           "lod_within_0.1mm": float(np.mean(~lod_bad)),
           "lod_mismatch_single_point": float(np.mean(single[lod_bad])) if lod_bad.any() else float("nan"),
           "counts_same": float(np.mean((ours[:, 2] == ref[:, 2]) & (ours[:, 3] == ref[:, 3])))}
    if zeros is not None:
        ok = np.ones(len(ours), bool)
        for col, z in ((2, zeros[0]), (3, zeros[1])):
            ok &= np.abs(ours[:, col] - ref[:, col]) <= z
        out["diff_only_axial_zero"] = float(np.mean(ok))
    return out


def bench(c1, c2, n1, n_core, scan_points_as_core, py4, reps):
    core, nrm = core_points(c1, c2, n1, n_core, scan_points_as_core)
    res = {"n1": len(c1), "n2": len(c2), "n_core": len(core)}
    with tempfile.TemporaryDirectory() as tmp:
        for k, a in (("c1", c1), ("c2", c2), ("core", core), ("nrm", nrm)):
            np.save(os.path.join(tmp, f"{k}.npy"), a)
        res["ours"] = _run(sys.executable, OURS, tmp, reps, str(ROOT))
        if py4 and Path(py4).exists():
            # cwd=tmp: py4dgeo writes a py4dgeo.log into its working directory
            res["py4dgeo"] = _run(py4, PY4, tmp, reps, tmp)
            if "error" not in res["py4dgeo"] and "error" not in res["ours"]:
                zeros = (axial_zero_counts(c1, core, nrm), axial_zero_counts(c2, core, nrm)) if scan_points_as_core else None
                res["agreement"] = compare(np.load(os.path.join(tmp, "ours.npy")),
                                           np.load(os.path.join(tmp, "py4dgeo.npy")), zeros)
        else:
            res["py4dgeo"] = {"error": f"interpreter not found at {py4!r} (set PY4DGEO_PYTHON)"}
    return res


def _row(name, m):
    if "error" in m:
        return f"| {name} | failed: {m['error'].splitlines()[-1] if m['error'] else '?'} | | | | | |"
    w, c = np.array(m["wall"]), np.array(m["cpu"])
    return (f"| {name} | {w[0]:.2f} | {np.median(w):.2f} | {c[0]:.2f} | {np.median(c):.2f} | {m['threads']} | "
            f"{m['rss_before_mb']:.0f} -> {m['rss_peak_mb']:.0f} | {m['load'][0]:.2f} / {m['load'][1]:.2f} |")


def report(setups, compile_s, cmd):
    lines = ["# M3C2: ours vs py4dgeo 1.2", "", "```sh", cmd, "```", "",
             f"Same clouds, core points, design normals and parameters (r = {R} m, h = {H} m). "
             f"Machine: {os.cpu_count()} cores. Times in seconds, each implementation in its own fresh process, "
             "3 calls in a row: cold = first call, median of the 3. CPU = user + system time of all threads. "
             "Load = 1-minute load average before / after the process (other jobs share the machine).", "",
             f"Ours, first call of a fresh process on tiny inputs (import of the module and of numba, loading the "
             f"compiled loop from numba's disk cache): {compile_s:.2f} s; this overhead is part of 'cold' below. "
             "Without a cache (first run of a fresh installation) the loop is compiled instead: about 2 s once "
             "(1.4 s more for the normal estimation's loop when it is first used).", ""]
    for title, m in setups:
        lines += [f"## {title}", "",
                  f"design {m['n1']} points, scan {m['n2']} points, {m['n_core']} core points", "",
                  "| implementation | wall cold | wall median | CPU cold | CPU median | threads | peak RSS MB (before -> after) | load |",
                  "|---|---|---|---|---|---|---|---|",
                  _row("ours (pcrecon, numba)", m["ours"]), _row("py4dgeo 1.2", m["py4dgeo"]), ""]
        a = m.get("agreement")
        if a:
            lines += [f"- distances within 1 mm: {a['within_1mm'] * 100:.2f} % of core points defined in both "
                      f"(max |diff| {a['max_abs_diff_m'] * 1000:.3g} mm); same defined/undefined: "
                      f"{a['defined_same'] * 100:.2f} %; same point counts n1 and n2: {a['counts_same'] * 100:.2f} %; "
                      f"LoD within 0.1 mm: {a['lod_within_0.1mm'] * 100:.2f} % (of the others, "
                      f"{a['lod_mismatch_single_point'] * 100:.0f} % have a cylinder with a single point)"]
            if "diff_only_axial_zero" in a:
                lines.append(f"- the point counts differ by at most the number of points at axial distance exactly 0 "
                             f"(and in nothing else) at {a['diff_only_axial_zero'] * 100:.2f} % of core points")
            lines.append("")
    lines += ["Notes:", "",
              "- Core points taken from the scan: a point at axial distance exactly 0 from the core point "
              "(the core point itself, or design samples in the core's plane) lies on the boundary between "
              "two slabs of py4dgeo's segmented cylinder (an even number of slabs, each with a strict "
              "inequality computed from its own midpoint: py4dgeo/fallback.py), so py4dgeo counts it 0, 1 "
              "or 2 times depending on rounding; ours counts it once (closed cylinder, equal to a "
              "brute-force count over all points, tests/test_deviation_m3c2.py). That is the whole "
              "difference (line above), hence the lower agreement in that setup only.",
              "- LoD where a cylinder holds a single point of a cloud: ours gives none (NaN, no spread "
              "from one point), py4dgeo a number; such rows count as LoD disagreements above.",
              "- Peak RSS of ours includes numba/llvmlite (loaded at the first call); 'before' is the "
              "interpreter with numpy, the implementation's module and the inputs loaded."]
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--py4dgeo", default=os.environ.get("PY4DGEO_PYTHON", "/tmp/py4dgeo-venv/bin/python"))
    args = ap.parse_args()
    p = subprocess.run([sys.executable, "-c", WARMUP, str(ROOT)], capture_output=True, text=True, check=True)
    compile_s = float(p.stdout.strip().splitlines()[-1])
    c1, c2, n1 = inputs()
    setups = [("Core points on the 1 cm scan grid", bench(c1, c2, n1, 200000, False, args.py4dgeo, args.reps)),
              ("50 000 core points taken from the scan", bench(c1, c2, n1, 50000, True, args.py4dgeo, args.reps))]
    cmd = f"PY4DGEO_PYTHON={args.py4dgeo} .venv/bin/python bench/bench_m3c2.py" + (
        f" --reps {args.reps}" if args.reps != 3 else "")
    text = report(setups, compile_s, cmd)
    print(text)
    out = ROOT / "bench" / "results" / "m3c2.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(json.dumps([s for _, s in setups], default=str), file=sys.stderr)


if __name__ == "__main__":
    main()
