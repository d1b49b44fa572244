"""Benchmark of ``pcrecon-ifc scaffold`` on generated scaffolded facades (seed 002).

Prints a markdown report and writes it to bench/results/scaffold.md:

* seed 002's counts (reconstructed = found and matched) and quality classes
  (well: >= 75 % rebuilt, parameter errors < 25 %) for tubes and toeboards,
  against the paper's 63 % / 57 % and 87 % / 40 %;
* point classification per class;
* the classifier with each feature set (FPFH as in the paper, covariance +
  facade context, both), trained on the same scenes;
* run time and peak memory per scene.

Usage: .venv/bin/python bench/bench_scaffold.py [--quick]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pcrecon.scaffold.evaluate import evaluate_toeboards, evaluate_tubes, point_accuracy  # noqa: E402
from pcrecon.scaffold.pipeline import ScaffoldParams, detect_scaffold  # noqa: E402
from pcrecon.synth.scaffold import CLASSES, make_scaffold_scene  # noqa: E402

#: evaluation scenes (seeds never used for training)
SCENES = [
    dict(seed=2001, bays=4, lifts=3, density=2500.0),
    dict(seed=2002, bays=5, lifts=4, density=2000.0),
    dict(seed=2003, bays=3, lifts=3, density=3000.0, noise=(0.015, 0.02)),
    dict(seed=2004, bays=4, lifts=2, density=1200.0),
]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_scenes(scenes, model=None):
    rows, tubes_all, boards_all, pts = [], [], [], []
    for kw in scenes:
        sc = make_scaffold_scene(**kw)
        t = time.perf_counter()
        res = detect_scaffold(sc.cloud, ScaffoldParams(), model)
        dt = time.perf_counter() - t
        et = evaluate_tubes(res.tubes, sc.tubes)
        eb = evaluate_toeboards(res.toeboards, sc.toeboards)
        pa = point_accuracy(res.seed_class, sc.cloud.attributes["gt_class"])
        tubes_all.append(et)
        boards_all.append(eb)
        pts.append(pa)
        rows.append((kw, len(sc.cloud), dt, _rss_mb(), et, eb, pa))
    return rows, tubes_all, boards_all, pts


def _pool(evals):
    n = sum(e.n_true for e in evals)
    rec = sum(e.reconstructed for e in evals)
    well = sum(e.well for e in evals)
    badly = sum(e.badly for e in evals)
    failed = sum(e.failed for e in evals)
    fp = sum(e.false_positives for e in evals)
    found = sum(e.n_found for e in evals)
    return n, rec, well, badly, failed, fp, found


def _pool_points(pts):
    cm = sum(p["confusion"] for p in pts)
    tp = np.diag(cm).astype(float)
    return dict(accuracy=tp.sum() / cm.sum(), recall=tp / cm.sum(1), precision=tp / cm.sum(0),
                iou=tp / (cm.sum(0) + cm.sum(1) - tp))


def feature_comparison(train_scenes, eval_scenes):
    """Train one forest per feature set on the same scenes; point accuracy and
    end results on the evaluation scenes."""
    from pcrecon.scaffold import classify
    from pcrecon.scaffold.features import FEATURE_SETS
    from pcrecon.scaffold.pipeline import training_data
    from pcrecon.workflows.scaffold import training_scenes

    out = []
    scenes = list(training_scenes(train_scenes))
    for fs in FEATURE_SETS:
        t = time.perf_counter()
        Xs, ys = [], []
        for k, sc in enumerate(scenes):
            X, y = training_data([sc], fs, seed=k)
            Xs.append(X)
            ys.append(y)
        f = classify.fit(np.vstack(Xs), np.concatenate(ys), fs, n_trees=40, max_leaf_nodes=600)
        t_train = time.perf_counter() - t
        rows, tubes, boards, pts = run_scenes(eval_scenes, f)
        out.append((fs, t_train, _pool(tubes), _pool(boards), _pool_points(pts),
                    float(np.mean([r[2] for r in rows]))))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="two scenes, no feature comparison")
    args = ap.parse_args(argv)
    scenes = SCENES[:2] if args.quick else SCENES
    rows, tubes, boards, pts = run_scenes(scenes)
    lines = ["## Scaffolding tubes and toeboards (seed 002)", ""]
    lines += ["Generated scaffolded facades (`pcrecon.synth.scaffold`): wall with windows, inner row "
              "0.3-0.6 m and outer row 1.1-1.4 m from it, standards, ledgers, transoms, diagonal "
              "braces, planks, toeboards, a ladder, ground clutter; photogrammetric noise 1-2 cm "
              "varying over the scene, density varying x3, back faces thinned, missing-coverage "
              "patches.  Shipped model (`pcrecon/scaffold/data/scaffold_forest.npz`, trained on "
              "seeds 1-10), evaluation seeds 2001+.", ""]
    n, rec, well, badly, failed, fp, found = _pool(tubes)
    bn, brec, bwell, bbadly, bfailed, bfp, bfound = _pool(boards)
    lines += ["| element | true | reconstructed | well | badly | failed | false positives | paper reconstructed / well |",
              "|---|---:|---:|---:|---:|---:|---:|---|",
              f"| tubes | {n} | {rec} ({100 * rec / n:.1f} %) | {well} ({100 * well / n:.1f} %) | {badly} | {failed} | {fp} of {found} | 63 % / 57 % |",
              f"| toeboards | {bn} | {brec} ({100 * brec / bn:.1f} %) | {bwell} ({100 * bwell / bn:.1f} %) | {bbadly} | {bfailed} | {bfp} of {bfound} | 87 % / 40 % |",
              "", "Goal: >= 95 % reconstructed and >= 85 % well.  Well/badly/failed are shares of all "
              "true elements (the paper's Table 2 divides by the reconstructed ones; by that "
              f"convention tubes are {100 * well / max(rec, 1):.1f} % well, toeboards "
              f"{100 * bwell / max(brec, 1):.1f} %).", ""]
    # by role
    lines += ["| tube role | true | reconstructed | well |", "|---|---:|---:|---:|"]
    for role in ("standard", "ledger", "transom", "brace"):
        d = [r for e in tubes for r in e.details if r["role"] == role]
        if d:
            lines.append(f"| {role} | {len(d)} | {sum(r['grade'] != 'missed' for r in d)} | "
                         f"{sum(r['grade'] == 'well' for r in d)} |")
    lines.append("")
    pp = _pool_points(pts)
    lines += [f"Point classes (voxel classes on the input points inside the facades), overall accuracy "
              f"{100 * pp['accuracy']:.1f} %:", "",
              "| class | recall | precision | IoU |", "|---|---:|---:|---:|"]
    for k, c in enumerate(CLASSES):
        lines.append(f"| {c} | {100 * pp['recall'][k]:.1f} % | {100 * pp['precision'][k]:.1f} % | {100 * pp['iou'][k]:.1f} % |")
    lines += ["", "| scene | points | time (s) | peak RSS (MB) | tubes rec/well | toeboards rec/well |",
              "|---|---:|---:|---:|---|---|"]
    for kw, npts, dt, rss, et, eb, pa in rows:
        desc = f"seed {kw['seed']}: {kw['bays']} bays x {kw['lifts']} lifts, {kw['density']:.0f} pts/m2"
        lines.append(f"| {desc} | {npts:,} | {dt:.1f} | {rss:.0f} | {et.reconstructed}/{et.well} of {et.n_true} "
                     f"| {eb.reconstructed}/{eb.well} of {eb.n_true} |")
    if not args.quick:
        from pcrecon.workflows.scaffold import TRAINING_SCENES

        comp = feature_comparison(TRAINING_SCENES[:5], SCENES[:2])
        lines += ["", "Feature sets (forests of 40 trees trained on training seeds 1-5, evaluated on "
                  "seeds 2001-2002):", "",
                  "| features | train (s) | point accuracy | toeboard IoU | tube IoU | tubes rec/well | toeboards rec/well | detect (s/scene) |",
                  "|---|---:|---:|---:|---:|---|---|---:|"]
        for fs, tt, tp, bp, pp2, dt in comp:
            lines.append(f"| {fs} | {tt:.0f} | {100 * pp2['accuracy']:.1f} % | {100 * pp2['iou'][2]:.1f} % | "
                         f"{100 * pp2['iou'][3]:.1f} % | {100 * tp[1] / tp[0]:.1f} / {100 * tp[2] / tp[0]:.1f} % | "
                         f"{100 * bp[1] / bp[0]:.1f} / {100 * bp[2] / bp[0]:.1f} % | {dt:.1f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results" / "scaffold.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
