"""Benchmark of ``pcrecon-ifc scaffold`` on generated scaffolded facades (seed 002).

Prints a markdown report and writes it to bench/results/scaffold.md:

* seed 002's counts (reconstructed = found and matched) and quality classes
  (well: >= 75 % rebuilt, parameter errors < 25 %) for tubes and toeboards,
  against the paper's 63 % / 57 % and 87 % / 40 %;
* point classification per class;
* the classifier with each feature set (FPFH as in the paper, covariance +
  facade context, both), trained on the same scenes;
* run time and peak memory per scene.

Usage: .venv/bin/python bench/bench_scaffold.py [--quick] [--laser] [--previous REV]

``--laser`` adds laser scans at 0.5, 1.0 and 1.5 cm range noise (issue 21): the
generator's laser mode with random settings (tuning seeds and held-out seeds,
:func:`pcrecon.synth.scaffold.random_laser_settings`) and an independently
parametrised scaffold scanned by the ray-casting scanner
(``tests/scaffold_models.py``), scored on the elements the scan shows
(:func:`pcrecon.scaffold.evaluate.seen`).  ``--previous REV`` also runs the
detection of git revision REV on the same clouds in the same run (a subprocess
on an exported copy) for the figures and times beside today's.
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
from pcrecon.synth.scaffold import make_scaffold_scene  # noqa: E402
from pcrecon.synth.scaffold_parts import CLASSES  # noqa: E402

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
        res = detect_scaffold(sc.cloud, ScaffoldParams(), model=model)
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


LEVELS = (0.005, 0.01, 0.015)

_PREV_RUNNER = r"""
import sys, time, numpy as np
from pcrecon.cloud import PointCloud
from pcrecon.scaffold.pipeline import detect_scaffold
z = np.load(sys.argv[1])
cloud = PointCloud(z["xyz"], z["offset"])
t = time.perf_counter()
res = detect_scaffold(cloud)
dt = time.perf_counter() - t
np.savez(sys.argv[2], dt=dt,
         ts=np.array([t.start for t in res.tubes]).reshape(-1, 3), te=np.array([t.end for t in res.tubes]).reshape(-1, 3),
         tr=np.array([t.radius for t in res.tubes]), role=np.array([t.role for t in res.tubes], dtype="U10"),
         bc=np.array([b.centre for b in res.toeboards]).reshape(-1, 3),
         ba=np.array([b.axes for b in res.toeboards]).reshape(-1, 3, 3),
         bs=np.array([b.size for b in res.toeboards]).reshape(-1, 3))
"""


class _T:  # a tube / toeboard as the evaluation reads it
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _previous(rev_dir, cloud):
    """Run the previous revision's detection on ``cloud`` in a subprocess."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, xyz=cloud.xyz, offset=np.asarray(cloud.offset, float))
        env = dict(__import__("os").environ, PYTHONPATH=str(rev_dir))
        subprocess.run([sys.executable, "-c", _PREV_RUNNER, str(src), str(dst)], check=True, env=env,
                       cwd=tmp)
        z = np.load(dst)
        tubes = [_T(start=a, end=b, radius=float(r), role=str(ro)) for a, b, r, ro in zip(z["ts"], z["te"], z["tr"], z["role"])]
        boards = [_T(centre=c, axes=a, size=sz) for c, a, sz in zip(z["bc"], z["ba"], z["bs"])]
        return tubes, boards, float(z["dt"])


def _export(rev: str) -> Path:
    import subprocess
    import tempfile

    d = Path(tempfile.mkdtemp(prefix="pcrecon-prev-"))
    arc = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(d)], input=arc, check=True)
    return d


def laser_cases(level: float, groups=None):
    """(group, seed, cloud, tubes, toeboards, element) of every laser case at one noise level
    (of the named ``groups`` only, when given)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from scaffold_models import independent_scaffold

    from pcrecon.synth.scaffold import HELD_OUT_SEEDS, TUNING_SEEDS, random_laser_settings

    for group, seeds in (("tuning", TUNING_SEEDS[:4]), ("held-out", HELD_OUT_SEEDS)):
        if groups and group not in groups:
            continue
        for sd in seeds:
            sc = make_scaffold_scene(**random_laser_settings(sd, level))
            yield group, sd, sc.cloud, sc.tubes, sc.toeboards, sc.cloud.attributes["gt_element"]
    for group, seeds in (("independent", INDEPENDENT_TUNING), ("independent held-out", INDEPENDENT_HELD_OUT)):
        if groups and group not in groups:
            continue
        for sd in seeds:
            sc = independent_scaffold(sd, level)
            yield group, sd, sc.cloud, sc.tubes, sc.toeboards, sc.element


#: seeds of ``tests/scaffold_models.py``: 1-7 were used to diagnose failures (sessions 8
#: and 10), 11-13 and 21-23 were held out until their tables (sessions 10 and 11) showed
#: them and are tuning data since session 12; 31-35 are held out (session 12: run only
#: for the final table, never diagnosed)
INDEPENDENT_TUNING = (1, 2, 3, 4, 5, 6, 7, 11, 12, 13, 21, 22, 23)
INDEPENDENT_HELD_OUT = (31, 32, 33, 34, 35)


def run_laser(prev_dir=None, groups=None):
    from pcrecon.scaffold.evaluate import seen

    rows = []
    for level in LEVELS:
        for group, sd, cloud, tubes, boards, element in laser_cases(level, groups):
            st, sb = seen(tubes, boards, cloud.xyz, element)
            tv = [t for t, k in zip(tubes, st) if k]
            bv = [b for b, k in zip(boards, sb) if k]
            t = time.perf_counter()
            res = detect_scaffold(cloud)
            dt = time.perf_counter() - t
            row = dict(level=level, group=group, seed=sd, points=len(cloud), time=dt,
                       tubes=evaluate_tubes(res.tubes, tv), boards=evaluate_toeboards(res.toeboards, bv),
                       n_tubes=len(tubes), n_boards=len(boards),
                       sources=sum(t.radius_source == "catalogue" for t in res.tubes), n_found=len(res.tubes))
            if prev_dir is not None and (group.startswith("independent") or sd in _PREV_HELD_OUT):
                pt, pb, pdt = _previous(prev_dir, cloud)
                row.update(prev_time=pdt, prev_tubes=evaluate_tubes(pt, tv), prev_boards=evaluate_toeboards(pb, bv))
            print(f"  {level} {group} {sd}: {len(cloud)} pts {dt:.1f} s, tubes {row['tubes'].reconstructed}/"
                  f"{row['tubes'].well} of {row['tubes'].n_true}, boards {row['boards'].reconstructed}/"
                  f"{row['boards'].well} of {row['boards'].n_true}", flush=True)
            rows.append(row)
    return rows


#: held-out seeds the previous revision also runs on (time)
_PREV_HELD_OUT = (9031, 9032)


def _rate(evals):
    n = sum(e.n_true for e in evals)
    return n, sum(e.reconstructed for e in evals), sum(e.well for e in evals)


def laser_table(rows) -> list[str]:
    lines = ["### Laser scans at 0.5-1.5 cm range noise (issue 21)", "",
             "Scored on the elements the scan shows (>= 8 points covering half the length; "
             "`pcrecon.scaffold.evaluate.seen`).  *generator*: `make_scaffold_scene(acquisition='laser')` "
             "with `random_laser_settings` (2-5 bays of 1.6-3.1 m, 1-4 lifts, 1-3 stations 20-30 m away, "
             "400-2500 pts/m2 at 25 m, 1-3 mm angular noise, 0-15 % mixed pixels, half with unequal bays, "
             "half with transoms resting on the ledgers), tuning seeds 3000-3003 "
             "and held-out seeds 9031-9035 (never looked at while tuning); *independent*: "
             "`tests/scaffold_models.py` tuning seeds 1-7, 11-13, 21-23 (diagnosed or seen) and *independent "
             "held-out* seeds 31-35 (unequal bays and lifts, transoms on the ledgers, 42.4 mm top rails, "
             "timber decks and boards) scanned by the ray-casting scanner `pcrecon.synth.scanner` "
             "(regular 0.075 deg ray grid, 2 stations 21-28 m away, mixed pixels).", "",
             "| noise | scenes | tubes rec / well | toeboards rec / well | time (s, total) | previous: tubes rec / well | previous: toeboards rec / well | previous time (s) |",
             "|---|---|---|---|---:|---|---|---:|"]
    for level in LEVELS:
        for group in ("tuning", "held-out", "independent", "independent held-out"):
            rs = [r for r in rows if r["level"] == level and r["group"] == group]
            if not rs:
                continue
            n, rec, well = _rate([r["tubes"] for r in rs])
            bn, brec, bwell = _rate([r["boards"] for r in rs])
            cells = [f"{100 * level:.1f} cm", f"{group} ({len(rs)})",
                     f"{100 * rec / max(n, 1):.1f} / {100 * well / max(n, 1):.1f} % of {n}",
                     f"{100 * brec / max(bn, 1):.1f} / {100 * bwell / max(bn, 1):.1f} % of {bn}",
                     f"{sum(r['time'] for r in rs):.0f}"]
            pr = [r for r in rs if "prev_tubes" in r]
            if pr:
                pn, prec, pwell = _rate([r["prev_tubes"] for r in pr])
                qn, qrec, qwell = _rate([r["prev_boards"] for r in pr])
                cells += [f"{100 * prec / max(pn, 1):.1f} / {100 * pwell / max(pn, 1):.1f} % of {pn}",
                          f"{100 * qrec / max(qn, 1):.1f} / {100 * qwell / max(qn, 1):.1f} % of {qn}",
                          f"{sum(r['prev_time'] for r in pr):.0f} (today on them: {sum(r['time'] for r in pr):.0f})"]
            else:
                cells += ["", "", ""]
            lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="two scenes, no feature comparison")
    ap.add_argument("--laser", action="store_true", help="laser scans at 0.5-1.5 cm range noise")
    ap.add_argument("--previous", default=None, help="git revision to run beside today's")
    ap.add_argument("--laser-only", action="store_true", help="only the laser cases (no photogrammetric scenes)")
    ap.add_argument("--groups", nargs="*", default=None,
                    help="laser groups to run (tuning, held-out, independent, 'independent held-out')")
    args = ap.parse_args(argv)
    prev_dir = _export(args.previous) if args.previous else None
    if args.laser_only:
        text = "\n".join(laser_table(run_laser(prev_dir, args.groups))) + "\n"
        print(text)
        (ROOT / "bench" / "results").mkdir(parents=True, exist_ok=True)
        (ROOT / "bench" / "results" / "scaffold_laser.md").write_text(text)
        return 0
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
    if prev_dir is not None:
        lines += ["", f"Previous revision `{args.previous}` on the same clouds:", "",
                  "| scene | tubes rec/well | toeboards rec/well | time (s) | today (s) |", "|---|---|---|---:|---:|"]
        for kw, npts, dt, rss, et, eb, pa in rows:
            sc = make_scaffold_scene(**kw)
            pt, pb, pdt = _previous(prev_dir, sc.cloud)
            e1, e2 = evaluate_tubes(pt, sc.tubes), evaluate_toeboards(pb, sc.toeboards)
            lines.append(f"| seed {kw['seed']} | {e1.reconstructed}/{e1.well} of {e1.n_true} | "
                         f"{e2.reconstructed}/{e2.well} of {e2.n_true} | {pdt:.1f} | {dt:.1f} |")
    if args.laser:
        lines += [""] + laser_table(run_laser(prev_dir))
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results" / "scaffold.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
