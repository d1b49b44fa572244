"""Benchmark of the wall-opening stage (pcrecon.manhattan.openings) on synth scenes.

Ground-truth wall faces and levels are given, so this measures the opening stage
alone: precision / recall with the right kind (door / window), opening corner
errors, and the time of the stage.  Two parts:

* accuracy on the default-density scenes (several seeds, frames, rooms behind the
  doors, coarse scans), in the scan's own (rotated) frame;
* speed on big scans (about 6 M points), in the pose-normalised frame the
  reconstruction passes (walls axis-parallel): time per million points and fixed
  cost (a line fitted through 1/4, 1/2 and all of the points), with the cloud given
  as x, y, z columns and as an (n, 3) array, on all CPUs and on one thread;
  ``--baseline REV`` also times the stage as it was at git revision REV.

Prints markdown and writes bench/results/openings.md.

    .venv/bin/python bench/bench_openings.py [--quick] [--baseline REV]
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pcrecon import synth
from pcrecon.manhattan.openings import index as openings_index
from pcrecon.manhattan.openings import detect_openings_detailed
from pcrecon.model import Level, Opening, WallFace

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

#: big scans for the speed part: (scene, scan step in degrees) -> about 6 M points
BIG = [("office", 0.13), ("hallway", 0.19), ("stairway", 0.16)]


def _errors(gt, found):
    m = gt.match_openings(found, tol=0.10)
    err = np.concatenate([
        np.linalg.norm(np.asarray(found[fj].corners) - np.asarray(gt.openings[ti].corners), axis=1)
        for ti, fj, _ in m["pairs"]]) if m["pairs"] else np.array([np.nan])
    closed = sum(1 for o in found for c in gt.closed_doors
                 if np.linalg.norm(np.asarray(o.corners) - np.asarray(c.corners), axis=1).mean() < 0.1)
    return m, err, closed


def run(seeds=(0, 1, 2)):
    rows = []
    for name, kw, step in CASES:
        for seed in seeds:
            scene = synth.SCENES[name](seed=seed, **kw)
            cloud, gt = synth.scan(scene, seed=seed, step_deg=step)
            t = time.perf_counter()
            res = detect_openings_detailed(cloud.xyz, gt.wall_faces, gt.levels)
            dt = time.perf_counter() - t
            m, err, closed_hit = _errors(gt, res.openings)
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


# --------------------------------------------------------------------------- speed on big scans


def _pose(cloud, gt):
    """Points (x, y, z columns), faces and levels in a frame where the walls are axis-parallel."""
    n = np.asarray(gt.wall_faces[0].normal, dtype=np.float64)
    ang = float(np.arctan2(n[1], n[0]))
    ang = (ang + np.pi / 4) % (np.pi / 2) - np.pi / 4
    c, s = np.cos(-ang), np.sin(-ang)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    xyz = np.asarray(cloud.xyz)
    pivot = xyz[:: max(1, len(xyz) // 100000)].mean(axis=0)
    fwd = lambda a: (np.asarray(a, dtype=np.float64) - pivot) @ R.T  # noqa: E731
    back = lambda a: np.asarray(a) @ R + pivot  # noqa: E731
    cols = [None, None, None]
    dx, dy = xyz[:, 0] - pivot[0], xyz[:, 1] - pivot[1]
    cols[0] = c * dx - s * dy
    cols[1] = s * dx + c * dy
    cols[2] = xyz[:, 2] - pivot[2]
    faces = []
    for f in gt.wall_faces:
        nn = R @ np.asarray(f.normal, dtype=np.float64)
        nn = np.where(np.abs(nn) < 1e-9, 0.0, np.round(nn))  # exactly axis-parallel, as the reconstruction gives
        faces.append(WallFace(f.id, fwd(f.corners), nn))
    levels = tuple(Level(lv.kind, lv.elevation - pivot[2], ()) for lv in gt.levels)
    return tuple(cols), tuple(faces), levels, back


def _load_baseline(rev: str):
    # (a single-module baseline: revisions before the stage became the package
    # pcrecon/manhattan/openings/; time a later one from its own worktree instead)
    got = subprocess.run(["git", "show", f"{rev}:pcrecon/manhattan/openings.py"], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1])
    if got.returncode != 0:
        raise SystemExit(f"--baseline {rev}: no single-module pcrecon/manhattan/openings.py there "
                         "(the package split came later); run this benchmark in a worktree of that revision")
    src = got.stdout
    path = Path(tempfile.mkdtemp()) / "openings_baseline.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("openings_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["openings_baseline"] = mod
    spec.loader.exec_module(mod)
    return mod


def _best(fn, reps=3):
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def speed(big=BIG, baseline=None, reps=3):
    base = _load_baseline(baseline) if baseline else None
    rows = []
    for name, step in big:
        cloud, gt = synth.scan(synth.SCENES[name](seed=0), seed=0, step_deg=step)
        cols, faces, levels, back = _pose(cloud, gt)
        n = len(cols[0])
        # accuracy of the run that is timed (back in the scan frame)
        res = detect_openings_detailed(None, faces, levels, columns=cols)
        found = tuple(Opening(o.kind, o.wall_id, back(o.corners)) for o in res.openings)
        m, err, closed = _errors(gt, found)
        # time per million points and fixed cost: a line through 1/4, 1/2, 1 of the points
        sizes, times = [], []
        for k in (4, 2, 1):
            sub = tuple(np.ascontiguousarray(c[::k]) for c in cols)
            times.append(_best(lambda: detect_openings_detailed(None, faces, levels, columns=sub), reps))
            sizes.append(len(sub[0]) / 1e6)
        slope, fixed = np.polyfit(sizes, times, 1)
        P = np.ascontiguousarray(np.stack(cols, axis=1))
        t_n3 = _best(lambda: detect_openings_detailed(P, faces, levels), reps)
        nw = openings_index.workers
        try:
            openings_index.workers = lambda: 1
            c0 = time.process_time()
            detect_openings_detailed(None, faces, levels, columns=cols)
            t_cpu1 = time.process_time() - c0
        finally:
            openings_index.workers = nw
        t_base = _best(lambda: base.detect_openings_detailed(P, faces, levels), reps) if base else None
        rows.append({"scene": name, "step": step, "points": n, "true": len(gt.openings), "found": len(found),
                     "precision": m["precision"], "recall": m["recall"], "kind_err": m["kind_errors"],
                     "closed_found": closed, "max_mm": float(np.nanmax(err)) * 1000,
                     "t_cols": times[-1], "t_n3": t_n3, "t_cpu1": t_cpu1, "slope": slope, "fixed": fixed,
                     "t_base": t_base})
        r = rows[-1]
        print(f"{name} {n:,} points: columns {r['t_cols']:.3f} s, (n,3) {t_n3:.3f} s, 1 thread cpu {t_cpu1:.3f} s, "
              f"{slope:.3f} s/M + {fixed * 1000:.0f} ms" + (f", baseline {t_base:.3f} s" if base else ""),
              file=sys.stderr, flush=True)
    return rows


def speed_table(rows, baseline=None) -> str:
    head = ("| scene | step (deg) | points | openings (true/found) | P / R | kind errors | closed doors found "
            "| corner max (mm) | columns (s) | (n, 3) array (s) | 1 thread, CPU (s) | per M points (s) | fixed (ms) |")
    ncol = 13
    if baseline:
        head += f" baseline {baseline} (s) |"
        ncol += 1
    out = [head, "|" + "---|" * ncol]
    for r in rows:
        line = (f"| {r['scene']} | {r['step']:.2f} | {r['points']:,} | {r['true']}/{r['found']} | "
                f"{r['precision']:.2f} / {r['recall']:.2f} | {r['kind_err']} | {r['closed_found']} | {r['max_mm']:.1f} | "
                f"{r['t_cols']:.3f} | {r['t_n3']:.3f} | {r['t_cpu1']:.3f} | {r['slope']:.3f} | {r['fixed'] * 1000:.0f} |")
        if baseline:
            line += f" {r['t_base']:.3f} |"
        out.append(line)
    return "\n".join(out)


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    baseline = sys.argv[sys.argv.index("--baseline") + 1] if "--baseline" in sys.argv else None
    srows = speed(BIG[:1] if quick else BIG, baseline)
    rows = run(seeds=(0,) if quick else (0, 1, 2))
    md = ("## Wall openings (stage alone, ground-truth wall faces)\n\n"
          "`.venv/bin/python bench/bench_openings.py` on the 2-core shared machine (other jobs running: times "
          "are the best of 3).\n\n"
          "### Speed on big scans (pose frame, as the reconstruction calls it)\n\n"
          "The scan rotated so that the walls are axis-parallel (what `reconstruct` passes), the whole cloud given "
          "(the stage selects the points near each wall itself). *columns*: `detect_openings(None, faces, levels, "
          "columns=(x, y, z))` with contiguous float64 columns; *(n, 3) array*: `detect_openings(P, ...)`; "
          "per M points and fixed cost: a line through the times on 1/4, 1/2 and all of the points (columns)."
          + (f" *baseline*: the stage at git revision `{baseline}`, (n, 3) array." if baseline else "") + "\n\n"
          + speed_table(srows, baseline) + "\n\n"
          "### Accuracy (scan frame, default densities)\n\n"
          "Openings matched to the ground truth when the mean corner distance is <= 10 cm and the kind agrees; "
          "corner errors over all 4 corners of every matched opening. Paper (seed 001): corner RMSE about 3 cm "
          "overall, larger at openings. Stage time here includes walls off the axes (scan frame).\n\n"
          + table(rows) + "\n")
    print(md)
    out = Path(__file__).parent / "results" / "openings.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(md)
