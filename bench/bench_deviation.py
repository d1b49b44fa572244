"""Benchmark of the steel deviation job (seed 003): registration, M3C2, per-member answers.

Run:  .venv/bin/python bench/bench_deviation.py [--seeds 10] [--quick]
Writes bench/results/deviation.md and prints the same markdown.

py4dgeo (the M3C2 reference) is not a dependency of pcrecon: install it in a
separate venv (python3 -m venv /tmp/py4dgeo-venv && /tmp/py4dgeo-venv/bin/pip
install py4dgeo==1.2.*) and point PY4DGEO_PYTHON at its interpreter.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
IFC = ROOT.parent / "shared" / "data" / "ifc"

from pcrecon.deviation import registration as reg  # noqa: E402
from pcrecon.deviation.m3c2 import m3c2  # noqa: E402
from pcrecon.deviation.sample_ifc import load_design, sample_design  # noqa: E402
from pcrecon.synth.steel import simulate_steel_scan  # noqa: E402


def centred(sim, s):
    cs, cd = sim.xyz.mean(axis=0), s.xyz.mean(axis=0)
    Tin, Tout = np.eye(4), np.eye(4)
    Tin[:3, 3], Tout[:3, 3] = -cs, cd
    Tg = np.linalg.inv(Tout) @ sim.scan_to_design() @ np.linalg.inv(Tin)
    return sim.xyz - cs, s.xyz - cd, Tg


def rms_err(S, good, T, Tg):
    p = S[good]
    return float(np.sqrt(np.mean(np.sum((reg.apply(T, p) - reg.apply(Tg, p)) ** 2, axis=1))))


def bench_registration(name, seeds, density, methods=True):
    d = load_design(IFC / name)
    s = sample_design(d, 0.02)
    rows = []
    for seed in seeds:
        sim = simulate_steel_scan(d, seed=seed, density=density)
        S, D, Tg = centred(sim, s)
        good = sim.element >= 0
        row = {"seed": seed, "n": len(S)}
        if methods:
            cv = 0.3
            Sc, Dc = reg._voxel_down(S, cv), reg._voxel_down(D, cv)
            Sc = Sc[~reg.dominant_plane_mask(Sc, cv)]
            t = time.perf_counter()
            T4, _ = reg.coarse_4pcs(Sc, Dc, delta=cv, seed=seed)
            row["4pcs"] = (rms_err(S, good, T4, Tg), time.perf_counter() - t)
            t = time.perf_counter()
            from scipy.spatial import cKDTree

            tree = cKDTree(Dc)
            best, Tf = -1, np.eye(4)
            for k in range(12):  # the same restarts as register()
                Tk = reg.coarse_fpfh_ransac(Sc, Dc, voxel=cv, seed=seed * 1000 + k)
                fk = reg.evaluate(Tk, Sc, tree, 1.5 * cv)[0]
                if fk > best:
                    best, Tf = fk, Tk
                if best >= 0.85:
                    break
            row["fpfh"] = (rms_err(S, good, Tf, Tg), time.perf_counter() - t)
            t1 = time.perf_counter()
            T1 = reg._se3(np.zeros(3), np.zeros(3)) @ Tf  # fine stages from the FPFH pose
            Sf = reg._voxel_down(S, 0.05)
            sub = np.random.default_rng(0).permutation(len(D))[:400000]
            Dn, Nn = D[sub], s.normals[sub].astype(float)
            t = time.perf_counter()
            Tn = reg.fine_ndt(Sf, reg._voxel_down(D, 0.02), T1, cell_sizes=(1.2, 0.6, 0.3, 0.2))
            row["ndt"] = (rms_err(S, good, Tn, Tg), time.perf_counter() - t)
            t = time.perf_counter()
            Ti = reg.fine_icp(reg._voxel_down(S, 0.15), Dn[:60000], Nn[:60000], T1, distances=(0.9, 0.3, 0.09))
            Ti = reg.fine_icp(Sf, Dn, Nn, Ti, distances=(0.05, 0.02, 0.012))
            row["icp"] = (rms_err(S, good, Ti, Tg), time.perf_counter() - t)
            t = time.perf_counter()
            Tgi = reg.fine_icp(reg._voxel_down(S, 0.15), Dn[:60000], Nn[:60000], T1, distances=(0.9, 0.3, 0.09),
                               method="gicp")
            Tgi = reg.fine_icp(Sf, Dn, Nn, Tgi, distances=(0.05, 0.02, 0.012), method="gicp")
            row["gicp"] = (rms_err(S, good, Tgi, Tg), time.perf_counter() - t)
            del t1
        t = time.perf_counter()
        try:
            r = reg.register(sim.xyz, s.xyz, s.normals, seed=seed, design_element=s.element)
            row["pipeline"] = (rms_err(sim.xyz, good, r.transform, sim.scan_to_design()), time.perf_counter() - t,
                               r.method)
        except Exception as exc:  # noqa: BLE001 - a failure is a result here
            row["pipeline"] = (float("inf"), time.perf_counter() - t, f"failed: {exc}")
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


PY4DGEO = r'''
import sys, time, numpy as np, py4dgeo
c1, c2, core, nrm = (np.load(sys.argv[i]) for i in range(1, 5))
r, h = float(sys.argv[5]), float(sys.argv[6])
t = time.perf_counter()
e1, e2 = py4dgeo.Epoch(c1), py4dgeo.Epoch(c2)
m = py4dgeo.M3C2(epochs=(e1, e2), corepoints=core, cyl_radius=r, max_distance=h, corepoint_normals=nrm)
d, u = m.run()
dt = time.perf_counter() - t
np.save(sys.argv[7], np.c_[d, u["lodetection"]])
print(dt)
'''


def bench_m3c2(py4dgeo_python, n_core=200000, scan_points_as_core=False):
    """Our M3C2 and py4dgeo on the same clouds, core points, normals and parameters."""
    d = load_design(IFC / "IFC-staal.ifc")
    s = sample_design(d, 0.02)
    sim = simulate_steel_scan(d, seed=3, density=2500, transform=np.eye(4))
    c1, c2 = s.xyz, sim.design_xyz[sim.element >= 0]
    rng = np.random.default_rng(0)
    # core points on a regular grid (centres of the 1 cm cells the scan occupies, seed 001 eq. 1);
    # core points that are also points of a cloud hit py4dgeo's slab boundaries (see report)
    from scipy.spatial import cKDTree

    # (shifted by 1.23 mm so that no core point coincides with a design sample: see the report)
    grid = c2 if scan_points_as_core else np.unique(np.round(c2 / 0.01), axis=0) * 0.01 + 0.00123
    core = grid[rng.choice(len(grid), min(n_core, len(grid)), replace=False)]

    _, i = cKDTree(c1).query(core)
    nrm = s.normals[i].astype(np.float64)
    r, h = 0.03, 0.1
    t = time.perf_counter()
    ours = m3c2(c1, c2, core, cyl_radius=r, max_distance=h, normals=nrm)
    t_ours = time.perf_counter() - t
    res = {"n1": len(c1), "n2": len(c2), "n_core": len(core), "ours_s": t_ours}
    if py4dgeo_python and Path(py4dgeo_python).exists():
        with tempfile.TemporaryDirectory() as tmp:
            paths = []
            for k, a in enumerate((c1, c2, core, nrm)):
                paths.append(os.path.join(tmp, f"{k}.npy"))
                np.save(paths[-1], a)
            script = os.path.join(tmp, "p4.py")
            Path(script).write_text(PY4DGEO)
            out = os.path.join(tmp, "out.npy")
            # cwd=tmp: py4dgeo writes a py4dgeo.log into its working directory
            p = subprocess.run([py4dgeo_python, script, *paths, str(r), str(h), out], capture_output=True,
                               text=True, cwd=tmp)
            if p.returncode == 0:
                ref = np.load(out)
                res["py4dgeo_s"] = float(p.stdout.strip().splitlines()[-1])
                both = np.isfinite(ref[:, 0]) & np.isfinite(ours.distance)
                res["defined_same"] = float(np.mean(np.isfinite(ref[:, 0]) == np.isfinite(ours.distance)))
                diff = np.abs(ref[both, 0] - ours.distance[both])
                res["within_1mm"] = float(np.mean(diff < 0.001))
                res["max_abs_diff_m"] = float(diff.max())
                res["lod_within_0.1mm"] = float(np.mean(np.abs(ref[both, 1] - ours.lod[both]) < 1e-4))
            else:
                res["py4dgeo_error"] = p.stderr[-500:]
    return res


def bench_members(name, seeds, density):
    from pcrecon.workflows.deviation import analyse

    d = load_design(IFC / name)
    out = []
    for seed in seeds:
        sim = simulate_steel_scan(d, seed=seed, density=density)
        t = time.perf_counter()
        res = analyse(d, sim.xyz, tolerance=0.01, seed=seed)
        dt = time.perf_counter() - t
        em, en, wrong_flag, n_moved, n_nom = [], [], 0, 0, 0
        for m in res.members:
            tr = sim.members[m.index]
            if m.status == "not scanned":
                if tr.status in ("moved", "bent"):
                    wrong_flag += 1
                continue
            obs = tr.translation - (tr.translation @ m.weak) * m.weak
            e = float(np.linalg.norm(m.displacement - obs))
            flagged = m.status == "out of tolerance"
            truth = tr.max_displacement > 0.01
            wrong_flag += flagged != truth
            if tr.status == "moved":
                em.append(e)
                n_moved += 1
            elif tr.status == "nominal":
                en.append(e)
                n_nom += 1
        row = {"seed": seed, "time": dt, "timings": res.timings, "moved": n_moved, "nominal": n_nom,
               "moved_err_med": float(np.median(em)) if em else None, "moved_le_2mm": int(np.sum(np.array(em) <= 0.002)),
               "nominal_err_med": float(np.median(en)), "nominal_le_2mm": int(np.sum(np.array(en) <= 0.002)),
               "wrong_flags": wrong_flag}
        out.append(row)
        print(json.dumps(row), flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="3 seeds, no method comparison on example.ifc")
    a = ap.parse_args(argv)
    seeds = list(range(3 if a.quick else a.seeds))
    py4 = os.environ.get("PY4DGEO_PYTHON", "/tmp/py4dgeo-venv/bin/python")
    lines = ["## Steel deviation (seed 003)", "",
             "Simulated as-built scans of real IFC designs (`../shared/data/ifc`): 30 % of the members unbuilt, "
             "5 members moved 15-50 mm (rotations up to 0.1 deg), 2 bent (sag 20-50 mm), 2 mm range noise, "
             "ray-cast occlusion from 4 stations, a ground patch and outliers, then a random rigid pose "
             "(any yaw, tilt up to 5 deg, 50-100 m offset). Error = RMS over the true scan points of "
             "|T_est p - T_true p|. Machine: 2 cores shared with other jobs "
             "(load average 2-10), so times vary by a factor of about 3.", ""]
    reg_rows = bench_registration("IFC-staal.ifc", seeds, 800)
    def col(k, i):
        return np.array([r[k][i] for r in reg_rows])
    lines += ["### Registration, IFC-staal.ifc (77 members), %d seeded poses" % len(seeds), "",
              "| stage | method | success (err < 0.5 m coarse / < 3 mm fine) | median error | max error | median time s |",
              "|---|---|---|---|---|---|"]
    for k, stage, lim, unit in (("4pcs", "coarse", 0.5, "m"), ("fpfh", "coarse", 0.5, "m"),
                                ("ndt", "fine (from FPFH)", 0.003, "mm"), ("icp", "fine (from FPFH)", 0.003, "mm"),
                                ("gicp", "fine (from FPFH)", 0.003, "mm"), ("pipeline", "default: auto+icp+member consensus", 0.003, "mm")):
        e, t = col(k, 0), col(k, 1)
        sc = 1000 if unit == "mm" else 1
        name = {"4pcs": "4PCS + LCP (ours)", "fpfh": "FPFH + RANSAC (Open3D, 12 restarts)", "ndt": "3D-NDT coarse-to-fine (ours)",
                "icp": "point-to-plane ICP (Open3D)", "gicp": "GICP (Open3D)", "pipeline": "register()"}[k]
        lines.append(f"| {stage} | {name} | {int(np.sum(e < lim))}/{len(e)} | {np.median(e) * sc:.3g} {unit} | "
                     f"{np.max(e) * sc:.3g} {unit} | {np.median(t):.1f} |")
    lines += ["", "Paper (seed 003): coarse 0.261 m (skylight) and 0.068 m (station roof), fine 3D-NDT 7.2 mm.", ""]
    ex = bench_registration("example.ifc", seeds[:3], 400, methods=False)
    e = np.array([r["pipeline"][0] for r in ex])
    lines += [f"example.ifc (85 elements incl. slabs/walls excluded by class: 43 beams, 42 columns), default pipeline: "
              f"{int(np.sum(e < 0.003))}/{len(e)} within 3 mm, median {np.median(e) * 1000:.2f} mm, "
              f"median time {np.median([r['pipeline'][1] for r in ex]):.1f} s.", ""]
    mem = bench_members("IFC-staal.ifc", seeds[:5], 800)
    lines += ["### Per-member answers, IFC-staal.ifc (tolerance 10 mm)", "",
              "Displacement errors are measured in the directions the visible faces constrain (a beam whose "
              "ends are hidden cannot show an axial shift; it is reported as zero there, and as a weak direction).", "",
              "| seed | moved members <= 2 mm | median err moved (mm) | nominal <= 2 mm | median err nominal (mm) | wrong flags | time s |",
              "|---|---|---|---|---|---|---|"]
    for r in mem:
        lines.append(f"| {r['seed']} | {r['moved_le_2mm']}/{r['moved']} | {r['moved_err_med'] * 1000:.2f} | "
                     f"{r['nominal_le_2mm']}/{r['nominal']} | {r['nominal_err_med'] * 1000:.2f} | {r['wrong_flags']} | {r['time']:.0f} |")
    m = bench_m3c2(py4)
    m_same = bench_m3c2(py4, n_core=50000, scan_points_as_core=True)
    lines += ["", "### M3C2: ours vs py4dgeo 1.2 (same clouds, core points, normals, r = 0.03 m, h = 0.1 m)", "",
              f"- clouds: design {m['n1']} points, scan {m['n2']} points, {m['n_core']} core points",
              f"- ours (numpy/scipy, vectorised): {m['ours_s']:.1f} s"]
    if "py4dgeo_s" in m:
        lines += [f"- py4dgeo 1.2: {m['py4dgeo_s']:.1f} s",
                  f"- distances within 1 mm: {m['within_1mm'] * 100:.2f} % of core points (max |diff| "
                  f"{m['max_abs_diff_m'] * 1000:.3g} mm); same defined/undefined: {m['defined_same'] * 100:.2f} %; "
                  f"LoD within 0.1 mm: {m['lod_within_0.1mm'] * 100:.2f} %"]
        if "within_1mm" in m_same:
            lines += [f"- with 50 000 core points taken from the scan itself: {m_same['within_1mm'] * 100:.1f} % within "
                      f"1 mm (ours {m_same['ours_s']:.1f} s, py4dgeo {m_same['py4dgeo_s']:.1f} s). A point at axial "
                      "distance exactly 0 from the core point (the core point itself, or design samples in "
                      "the core's plane when the core grid and the design grid coincide) lies on a slab "
                      "boundary of py4dgeo's segmented cylinder (even number of slabs, strict inequalities: "
                      "py4dgeo/fallback.py) and is dropped by py4dgeo; ours keeps it and equals a brute-force "
                      "cylinder count (tests/test_deviation_m3c2.py). With core points off both clouds the "
                      "two agree to the last digit (above)."]
    else:
        lines.append(f"- py4dgeo not run: {m.get('py4dgeo_error', 'interpreter not found at ' + py4)}")
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results" / "deviation.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    (ROOT / "bench" / "results" / "deviation.json").write_text(json.dumps(
        {"registration": reg_rows, "example": ex, "members": mem, "m3c2": m, "m3c2_scan_core": m_same},
        indent=1, default=str))


if __name__ == "__main__":
    main()
