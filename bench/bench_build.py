"""End-to-end speed of ``pcrecon-ifc build`` vs the paper's Table 5 (seed 001).

For each generated scene (default scanner step, LAZ written by pcrecon.synth), one
``pcrecon-ifc build`` process is timed from start to exit: reading the LAZ,
reconstruction, openings, and writing model.obj, wireframe.dxf, report.json,
plan.png and model.ifc.  Peak memory is the child's maximum resident set size.
Accuracy against the exact ground truth is reported alongside.

Run:  .venv/bin/python bench/bench_build.py [--scenes office=3.57,l_hallway=13.05,stairway=3.84,office,...]
      [--format las|laz] [--repeat 3]
      (scene:STEP scans the scene at that angular step in degrees; scene=M at the step that gives
      about M million points, e.g. the paper's sizes; a bare name uses the scene's default step)
Writes bench/results/build.md and prints the same table.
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
from run_all import cpu_model  # (bench/ is the script's directory, first on sys.path)

ROOT = Path(__file__).resolve().parents[1]
PAPER = {  # Table 5: points, total seconds (i9-12900F, 16 cores, MATLAB + Python)
    "office": (3_567_835, 3.554),
    "l_hallway": (13_052_382, 19.985),
    "stairway": (3_835_159, 3.732),
}


def _step_for(scene, million: float) -> float:
    # points scale with 1 / step^2 on the azimuth/elevation grid: probe coarsely
    from pcrecon import synth

    probe = 0.6
    cloud, _ = synth.scan(scene, seed=0, step_deg=probe)
    return round(probe * float(np.sqrt(len(cloud) / (million * 1e6))), 4)


_PROBE = np.ones(2_000_000)


def calibrate() -> float:
    """Seconds for a fixed single-thread workload: 1 M iterations of a Python loop and 20
    in-place passes over 2 M doubles (0.035 s on a quiet host, up to 0.25 s on a busy one).

    The machine is a VM whose speed changes with its host's load by up to 3x over minutes,
    which neither the load average nor the CPU time shows; timed just before each run, this
    says how fast the machine was at that moment.  (Until session 6 this was three numpy
    sorts of 5 M doubles: 0.13-0.25 s in sessions 3-5, 1.1-2.4 s on the AMD family 25 model 17
    host of sessions 6-7 whether it was busy or quiet, while the build ran at most ~3x slower:
    the sort said more about the host's CPU than about its load.)
    """
    t = time.perf_counter()
    s = 0
    for i in range(1_000_000):
        s += i
    for _ in range(20):
        np.multiply(_PROBE, 1.0, out=_PROBE)
    return time.perf_counter() - t


def run_scene(name: str, step: float | None, workdir: Path, fmt: str = "las", repeat: int = 3,
              baseline: Path | None = None, scan_dir: Path | None = None) -> dict:
    from pcrecon import synth
    from pcrecon.manhattan.evaluate import surface_scores

    label = name
    if ":" in name:  # "office:0.15" = scene at a given scanner step
        name, st = name.split(":")
        step = float(st)
    million = None
    if "=" in name:  # "office=3.57" = scene at about 3.57 M points
        name, mp = name.split("=")
        million = float(mp)
    scene = getattr(synth, name)(seed=0)
    if million is not None:
        steps = (scan_dir / "steps.json") if scan_dir is not None else None
        known = json.loads(steps.read_text()) if steps is not None and steps.exists() else {}
        step = known.get(label) or _step_for(scene, million)
        if steps is not None:
            steps.write_text(json.dumps(dict(known, **{label: step})))
    # The scans are deterministic (seed 0): with --scan-dir they are generated once and read
    # back, so a measurement takes a minute, not the ten it takes to generate them (the VM's
    # quiet spells can be that short).
    scan = (scan_dir or workdir) / f"{name}_{'default' if step is None else step}.{fmt}"
    if scan_dir is not None and scan.exists() and synth.gt_path(scan).exists():
        cloud, gt = synth.read_scan(scan)
    else:
        cloud, gt = synth.scan(scene, seed=0, step_deg=step)
        synth.write_scan(scan, cloud, gt)
    out = workdir / f"{name}_bim"
    # CPU = this process and its writer processes (joined before exit).  Peak memory is
    # VmHWM of the process: ru_maxrss survives execve on Linux, so it would report this
    # benchmark's own peak (the scan generator) instead of the child's.
    child = ("import resource, sys\nfrom pcrecon.cli import main\nrc = main(sys.argv[1:])\n"
             "ru = resource.getrusage(resource.RUSAGE_SELF)\n"
             "rc_ = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
             "hwm = next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM'))\n"
             "print('MAXRSS', hwm, ru.ru_utime + ru.ru_stime + rc_.ru_utime + rc_.ru_stime, "
             "file=sys.stderr)\n"
             "sys.exit(rc)\n")
    runs, base_runs = [], []

    def one(root: Path, outdir: Path) -> tuple:
        # (``python -c`` imports pcrecon from its working directory first: ROOT, or the baseline's checkout)
        cal = calibrate()
        cmd = [sys.executable, "-c", child, "build", str(scan), "-o", str(outdir), "--quiet"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=root)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"{name}: build failed ({root}): {proc.stderr.strip()}")
        rss_line = next(l.split() for l in proc.stderr.splitlines() if l.startswith("MAXRSS"))
        return wall, float(rss_line[1]), float(rss_line[2]), os.getloadavg()[0], cal

    for k in range(repeat):
        # with a baseline, the two versions alternate (which goes first, too): the VM's speed
        # drifts over minutes, and paired runs see the same drift
        if baseline is not None and k % 2 == 1:
            base_runs.append(one(baseline, workdir / f"{name}_baseline_bim"))
        runs.append(one(ROOT, out))
        if baseline is not None and k % 2 == 0:
            base_runs.append(one(baseline, workdir / f"{name}_baseline_bim"))
    paired = [r[0] - b[0] for r, b in zip(runs, base_runs)]
    # the median run by wall time (the machine is shared: the other runs say how much it varies)
    walls = [r[0] for r in runs]
    runs.sort()
    wall, peak_kib, cpu, load, cal = runs[len(runs) // 2]
    rep = json.loads((out / "report.json").read_text())
    corners = np.asarray(rep["corners"], dtype=float).reshape(-1, 3)
    m = gt.match_corners(corners)
    # surfaces and openings: the report carries the solid as counts only, so the
    # model is rebuilt in-process (same input, same parameters: same result)
    from pcrecon.manhattan.reconstruct import reconstruct

    model = reconstruct(cloud)
    s = surface_scores(model.solid, gt.surface_points(0.02), tol=0.05)
    ops = gt.match_openings(list(model.openings), tol=0.10)
    return {
        "scene": (f"{name} (paper's size, step {step} deg)" if million is not None
                  else label if step is None else f"{name} (step {step} deg)"),
        "points": len(cloud), "wall_s": wall,
        "wall_min": min(walls), "wall_max": max(walls), "s_per_mpts": wall / (len(cloud) / 1e6),
        "cpu_s": cpu, "cpu_per_mpts": cpu / (len(cloud) / 1e6), "load": load,
        "calib_s": cal,
        "peak_mib": peak_kib / 1024,
        "timing": rep.get("timing_s", {}), "corners_true": len(gt.corners), "corners_found": len(corners),
        "recall": m["recall"], "precision": m["precision"], "rmse_cm": 100 * m["rmse"],
        "completeness": s["completeness"], "correctness": s["correctness"],
        "open_p": ops["precision"], "open_r": ops["recall"],
        "rotation_err_deg": float(abs(((rep["rotation"]["degrees"] + np.rad2deg(gt.rotation)) + 45) % 90 - 45)),
        "baseline_wall_s": float(np.median([b[0] for b in base_runs])) if base_runs else None,
        "paired_diff_s": float(np.median(paired)) if paired else None,
        "paired_faster": int(sum(d < 0 for d in paired)), "paired_n": len(paired),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="office=3.57,l_hallway=13.05,stairway=3.84,office,l_hallway,stairway,"
                                        "georef_room")
    ap.add_argument("--step", type=float, default=None, help="scanner step, degrees (default: scene default)")
    ap.add_argument("--format", choices=["las", "laz"], default="las", help="scan file format (default las)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per scene; the median is reported")
    ap.add_argument("--scan-dir", type=Path, help="keep the generated scans here and reuse them (default: "
                                                  "generated in a temporary directory each run)")
    ap.add_argument("--baseline", help="a git revision whose build runs alternate with this one's on the same "
                                       "scans (paired: the VM's speed drifts)")
    args = ap.parse_args()
    if args.scan_dir is not None:
        args.scan_dir.mkdir(parents=True, exist_ok=True)
    import compileall

    # byte-compiled modules, as `make demo` leaves them (an editable install is not compiled)
    compileall.compile_dir(str(ROOT / "pcrecon"), quiet=1)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        baseline = None
        if args.baseline:
            baseline = Path(d) / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(baseline),
                            args.baseline], check=True)
            compileall.compile_dir(str(baseline / "pcrecon"), quiet=1)
        try:
            for name in args.scenes.split(","):
                print(f"... {name}", file=sys.stderr)
                rows.append(run_scene(name, args.step, Path(d), args.format, args.repeat, baseline, args.scan_dir))
                print(json.dumps({k: v for k, v in rows[-1].items() if k != "timing"}), file=sys.stderr)
        finally:
            if baseline is not None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(baseline)], check=False)
    base_arg = f" --baseline {args.baseline}" if args.baseline else ""
    if args.scan_dir is not None:
        base_arg += f" --scan-dir {args.scan_dir}"
    lines = [
        "## build: Manhattan interior reconstruction end to end (seed 001)", "",
        f"Command: `.venv/bin/python bench/bench_build.py --scenes {args.scenes} --format {args.format} "
        f"--repeat {args.repeat}{base_arg}`", "",
        f"One `pcrecon-ifc build scan.{args.format}` process per run, {args.repeat} runs per scene, the median "
        "run reported (`wall min-max` shows the spread).  Scans by pcrecon.synth (2-3 mm noise, clutter, mixed "
        "pixels, exterior seen through openings, rotation, offset); `scene=M` rows are scanned at the angular "
        "step that gives the paper's point count for that site (Table 5), the others at the scene's default "
        "step.  Wall time from process start to exit, including reading the scan and writing OBJ, DXF, "
        "report, plan.png and IFC; CPU = user + system time of the process and its writer processes; peak "
        "RSS of the main process; `load` is the 1-minute load average after the run (the machine has 2 "
        "cores); `calib s` is a fixed single-thread workload timed just before the run (a 1 M iteration "
        "Python loop and 20 passes over 2 M doubles; the VM's speed drifts with its host's load, which "
        "neither the load average nor the CPU time shows).  With `--baseline`, every run of "
        "this version is paired with a run of the baseline revision on the same scan, alternating which "
        "goes first: `baseline wall s` is the baseline's median and `paired diff s` the median of the "
        "paired differences (this minus baseline; how many of the pairs this version was faster), which "
        "holds whatever the VM's speed.  Stage columns come from report.json (`read` counts from the start of `build()`, so it "
        "includes starting the writer processes).  Accuracy against the generator's exact ground truth, "
        f"default parameters.  CPU: {cpu_model()}.", "",
        "| scene | points | wall s | wall min-max | s / M points | CPU s | CPU s / M points | load | calib s | peak MiB | read s "
        "| reconstruct s | openings s | write s "
        "| corners found/true | corner RMSE cm | completeness | correctness | openings P/R | rotation err deg |"
        + (" baseline wall s | paired diff s |" if args.baseline else ""),
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        + ("---|---|" if args.baseline else ""),
    ]
    for r in rows:
        t = r["timing"]
        rec = t.get("total", float("nan")) - t.get("openings", 0.0)
        lines.append(
            f"| {r['scene']} | {r['points']:,} | {r['wall_s']:.2f} | {r['wall_min']:.2f}-{r['wall_max']:.2f} "
            f"| {r['s_per_mpts']:.2f} | {r['cpu_s']:.2f} "
            f"| {r['cpu_per_mpts']:.2f} | {r['load']:.1f} | {r['calib_s']:.3f} | {r['peak_mib']:.0f} "
            f"| {t.get('read', float('nan')):.2f} | {rec:.2f} | {t.get('openings', float('nan')):.2f} "
            f"| {t.get('write', float('nan')):.2f} | {r['corners_found']}/{r['corners_true']} | {r['rmse_cm']:.3f} "
            f"| {r['completeness']:.4f} | {r['correctness']:.4f} | {r['open_p']:.2f}/{r['open_r']:.2f} "
            f"| {r['rotation_err_deg']:.4f} |"
            + (f" {r['baseline_wall_s']:.2f} | {r['paired_diff_s']:+.2f} ({r['paired_faster']}/{r['paired_n']} "
               "faster) |" if r.get("baseline_wall_s") is not None else ""))
    lines += ["", "Paper (Table 5, i9-12900F 16 cores, MATLAB + Python; outdoor points removed by hand; "
              "corner RMSE vs total station 3.0-3.4 cm):", "",
              "| site | points | total s | s / M points |", "|---|---|---|---|"]
    for k, (n, t) in PAPER.items():
        lines.append(f"| {k} | {n:,} | {t:.2f} | {t / (n / 1e6):.2f} |")
    lines += ["", "Goal: <= 0.3 s per million points on this 2-core machine.", ""]
    notes = ROOT / "bench" / "build_notes.md"  # the analysis, written by hand next to the numbers
    if notes.exists():
        lines += [notes.read_text().strip(), ""]
    text = "\n".join(lines)
    print(text)
    res = ROOT / "bench" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "build.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
