"""Benchmark of the line-frame method (seed 000) against the paper's Tables 2 and 3.

Synthetic cases A, B, C with the paper's point counts (224,423 / 297,172 /
193,267; Table 1) and a full room: time of the whole method (outlier removal to
vector lines, no file I/O; median of 3 runs) vs the paper's 241 s / 437 s /
139 s, and segment-level precision / recall / F1 vs the paper's 0.79 / 0.79 /
0.93.  Also the paper's own recipe on the same data (mean thresholds, no
boundary edges, Open3D alpha shapes) and the real scans in ../shared/data:
run time and segment counts, and on the NUIST facades how many labelled
openings have all four sides outlined within 5 cm.

Prints a markdown table and writes bench/results/edges.md.
Run:  .venv/bin/python bench/bench_edges.py [--quick]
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

from pcrecon.edges.evaluate import covered_fraction, segment_scores  # noqa: E402
from pcrecon.edges.pipeline import EdgeParams, extract_edges  # noqa: E402
from pcrecon.synth.edges import CASES, ground_truth, scan  # noqa: E402

PAPER = {  # points, seconds (Table 2: pre-processing + detection + refinement), P, R, F1 (Table 3)
    "A": (224_423, 0.08 + 63.44 + 177.55, 0.81, 0.772, 0.791),
    "B": (297_172, 0.11 + 80.77 + 356.29, 0.875, 0.724, 0.792),
    "C": (193_267, 0.11 + 45.20 + 93.24, 0.914, 0.941, 0.927),
}
SHARED = ROOT.parent / "shared" / "data"


def synth_case(name: str, n: int, seed: int = 0):
    sc = CASES[name]()
    cloud = scan(sc, int(n * 1.04), seed=seed)
    if len(cloud) > n:  # exactly the paper's count: a uniform random subset
        idx = np.sort(np.random.default_rng(seed).choice(len(cloud), n, replace=False))
        cloud = cloud.subset(idx)
    return sc, cloud, ground_truth(sc, cloud)


def timed(xyz, params, repeats=3, **kw):
    """Result, median wall seconds, median CPU seconds (all threads of this process)."""
    times, cpus, res = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        res = extract_edges(xyz, params, **kw)
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return res, float(np.median(times)), float(np.median(cpus))


def facade_openings(path: Path, tol: float = 0.05) -> tuple[int, int, int, float]:
    """(#openings, #with all 4 sides found, #segments, seconds) on a labelled NUIST facade."""
    from pcrecon.io import read

    cloud = read(path)
    xyz = np.asarray(cloud.xyz)
    t = time.perf_counter()
    res = extract_edges(xyz, EdgeParams(boundaries="on"))
    dt = time.perf_counter() - t
    axes = res.axes if res.axes is not None else np.eye(3)
    label = np.asarray(cloud.attributes["label"])
    inst = np.asarray(cloud.attributes["instance"])
    # frame axis along the facade: the horizontal axis the wall points spread along
    loc = xyz @ axes.T
    wall = label == 0
    spread = loc[wall].std(axis=0)
    ua = int(np.argmax(spread[:2]))
    segs2 = []
    for s in res.segments:
        p = np.array([s.p0, s.p1]) @ axes.T
        segs2.append(np.column_stack([p[:, ua], p[:, 2], np.zeros(2)]))
    n_open, n_full = 0, 0
    for i in np.unique(inst):
        m = inst == i
        if label[m][0] == 0 or m.sum() < 50:
            continue
        n_open += 1
        q = loc[m]
        u0, u1 = np.percentile(q[:, ua], [0.5, 99.5])
        z0, z1 = np.percentile(q[:, 2], [0.5, 99.5])
        sides = [((u0, z0), (u1, z0)), ((u0, z1), (u1, z1)), ((u0, z0), (u0, z1)), ((u1, z0), (u1, z1))]
        ok = 0
        for a, b in sides:
            g = np.array([[a[0], a[1], 0.0], [b[0], b[1], 0.0]])
            if any(covered_fraction(g, s, tol) >= 0.5 for s in segs2):
                ok += 1
        n_full += ok == 4
    return n_open, n_full, len(res.segments), dt


def office_rows(seeds, reps: int = 1) -> list[str]:
    """Offices with deep reveals and the outside world seen through the windows (issue 21)."""
    from pcrecon.synth.edges import office

    lines = ["| office seed | points | wall thickness (m) | wall (s) | CPU (s) | P | R | F1 | GT edges | segments |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for seed in seeds:
        sc = office(seed)
        cloud = scan(sc, 400_000, seed=seed)
        gt = ground_truth(sc, cloud)
        res, t, cpu = timed(np.asarray(cloud.xyz), EdgeParams(), reps, stations=sc.scanners,
                            scan_index=cloud.attributes["scan_index"])
        s = segment_scores(res.segment_array(), gt)
        thick = float(sc.room[0, 2] - sc.boxes[0, 0, 2])
        lines.append(f"| {seed} | {len(cloud):,} | {thick:.2f} | {t:.2f} | {cpu:.2f} | {s.precision:.3f} | "
                     f"{s.recall:.3f} | **{s.f1:.3f}** | {len(gt)} | {len(res.segments)} |")
        print(lines[-1], flush=True)
    return lines


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one run per case, no paper recipe")
    ap.add_argument("--office-only", action="store_true",
                    help="only the offices with reveals and the outside world (seeds 0-3), "
                         "written to bench/results/edges_office.md")
    ap.add_argument("--office-seeds", default="0,1,2,3",
                    help="office seeds (0-3 were looked at while tuning; 10-13 held out)")
    args = ap.parse_args()
    if args.office_only:
        seeds = [int(v) for v in args.office_seeds.split(",")]
        text = "\n".join([f"Command: `.venv/bin/python bench/bench_edges.py --office-only --office-seeds {args.office_seeds}`", "",
                          "Paper (Table 2/3): 139-437 s for 193-297 k points, F1 0.79-0.93.", ""]
                         + office_rows(seeds)) + "\n"
        out = ROOT / "bench" / "results" / "edges_office.md"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        print(text)
        return 0
    reps = 1 if args.quick else 3
    rows = []
    load = os.getloadavg()[0]
    lines = ["# Line frames from edges (seed 000)", "",
             f"Machine: {os.cpu_count()} cores shared with other jobs (load average {load:.1f} at the "
             f"start); times are the median of {reps} run(s) of the whole method (outlier removal "
             "to vector lines, no file I/O).  'wall' is elapsed time under that load, 'CPU' the "
             "processor time this process used (all its threads): on an otherwise idle machine "
             "the elapsed time is at most the CPU time.", ""]
    lines += ["| case | points | wall (s) | CPU (s) | paper (s) | CPU / paper | P | R | F1 | paper F1 | GT edges | segments |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    base_rows = []
    for name in ("A", "B", "C", "room"):
        n = PAPER[name][0] if name in PAPER else 400_000
        sc, cloud, gt = synth_case(name, n)
        kw = dict(stations=sc.scanners, scan_index=cloud.attributes["scan_index"], crop=sc.crop)
        res, t, cpu = timed(np.asarray(cloud.xyz), EdgeParams(), reps, **kw)
        s = segment_scores(res.segment_array(), gt)
        if name in PAPER:
            pt, pf = PAPER[name][1], PAPER[name][4]
            rows.append((name, len(cloud), t, pt, s))
            lines.append(f"| {name} | {len(cloud):,} | {t:.2f} | {cpu:.2f} | {pt:.0f} | {100 * cpu / pt:.2f} % | "
                         f"{s.precision:.3f} | {s.recall:.3f} | {s.f1:.3f} | {pf:.3f} | {len(gt)} | "
                         f"{len(res.segments)} |")
        else:
            lines.append(f"| full room | {len(cloud):,} | {t:.2f} | {cpu:.2f} | - | - | {s.precision:.3f} | "
                         f"{s.recall:.3f} | {s.f1:.3f} | - | {len(gt)} | {len(res.segments)} |")
        stages = ", ".join(f"{k} {v:.2f}/{res.timings.get('cpu_' + k, float('nan')):.2f}"
                           for k, v in res.timings.items() if k != "total" and not k.startswith("cpu"))
        lines.append(f"|  | stages (wall/CPU s): {stages} | | | | | | | | | | |")
        if not args.quick and name in PAPER:
            paper = EdgeParams(mode="mean", boundaries="off", refine="alpha")
            pres, ptime, pcpu = timed(np.asarray(cloud.xyz), paper, 1, crop=sc.crop)
            ps = segment_scores(pres.segment_array(), gt)
            base_rows.append(f"| {name} | {ptime:.2f} | {pcpu:.2f} | {ps.precision:.3f} | {ps.recall:.3f} | "
                             f"{ps.f1:.3f} | {len(pres.segments)} |")
        print(lines[-2], flush=True)
    lines += ["", "Offices with deep reveals (walls 0.3-0.45 m) and the outside world seen through "
              "the windows (pcrecon.synth.edges.office; the outside is not ground truth):", ""]
    lines += office_rows(range(2) if args.quick else range(4), reps)
    if base_rows:
        lines += ["", "The paper's recipe on the same scans (mean curvature/anisotropy thresholds, "
                  "creases only, Open3D alpha shapes, then the same line fitting):", "",
                  "| case | wall (s) | CPU (s) | P | R | F1 | segments |", "|---|---|---|---|---|---|---|"] + base_rows
    # real data
    real = []
    for rel in ("scans/room_scan1.pcd", "scans/room_scan2.pcd", "scans/scan000_m_zup.xyz",
                "scans/pumpAVisualReferenceImage.e57"):
        p = SHARED / rel
        if not p.exists():
            continue
        from pcrecon.io import read

        c = read(p)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            r = extract_edges(np.asarray(c.xyz), EdgeParams())
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            real.append(f"| {rel} | {len(c):,} | {r.voxel:.3f} | {dt:.2f} | {dc:.2f} | {len(r.segments)} | "
                        f"{int(r.candidate.sum()):,} |")
        except Exception as exc:  # report, do not hide
            real.append(f"| {rel} | {len(c):,} | - | - | - | error: {exc} | - |")
    if real:
        lines += ["", "Real scans (no ground truth; creases only, no stations known):", "",
                  "| file | points | voxel (m) | wall (s) | CPU (s) | segments | edge points |",
                  "|---|---|---|---|---|---|---|"] + real
    fac = []
    for name in ("building_1_facade_1_labelled.ply", "building_2_facade_1_labelled.ply"):
        p = SHARED / "facades" / name
        if p.exists():
            n_open, n_full, nseg, dt = facade_openings(p)
            fac.append(f"| {name} | {n_open} | {n_full} | {nseg} | {dt:.2f} |")
    if fac:
        lines += ["", "NUIST facades: labelled openings (windows, doors) whose four sides each have a "
                  "segment within 5 cm over half the side (in the facade plane; boundaries on, no "
                  "stations):", "", "| facade | openings | all 4 sides | segments | time (s) |",
                  "|---|---|---|---|---|"] + fac
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results" / "edges.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
