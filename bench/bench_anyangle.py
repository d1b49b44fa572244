"""Walls at any angle (issue 19): every polygon-room factory, tuning and held-out seeds, against truth.

Scans by :func:`pcrecon.synth.scanner.simulate` at ``--step`` degrees (the tests' 0.6), modelled by
``pcrecon.manhattan.reconstruct.reconstruct`` (which routes them to pcrecon.anyangle); the figures
of issue 19 by :func:`pcrecon.anyangle.evaluate.compare`.  A scene passes when every figure holds:
all corners, none spurious, RMSE <= 1 cm, completeness and correctness >= 0.98 at 5 cm, openings
P = R = 1 with their kind, wall angles within 0.1 degree.

Then the curved-wall scenes (``synth.polygon.CURVED_SCENES``): circles found, radius and centre
errors against the generator's circles (radius within 1 cm asked), and the same room figures.

Then the openings in curved walls (``synth.polygon.ARC_OPENING_SCENES``, radial jambs).

Run:  .venv/bin/python bench/bench_anyangle.py [--step 0.6] [--curved-only] [--arc-openings-only]
"""

from __future__ import annotations

import argparse
import time


def _passes(r: dict) -> bool:
    return (r["corners_found"] == r["corners_true"] and r["corners_spurious"] == 0 and r["corner_rmse_m"] <= 0.01
            and r["completeness"] >= 0.98 and r["correctness"] >= 0.98 and r["openings_precision"] == 1.0
            and r["openings_recall"] == 1.0 and r["angle_err_deg"] <= 0.1)


def _curved(step: float) -> None:
    """Curved walls (issue 19, beyond): circles found, radius and centre errors, and the room figures."""
    from pcrecon.anyangle.evaluate import compare
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.polygon import CURVED_SCENES, HELD_OUT_SEEDS, TUNING_SEEDS, polygon_truth
    from pcrecon.synth.scanner import simulate

    print("\n| scene | seed | set | true radii m | arcs found/true | spurious | radius err mm | centre err mm | "
          "corners | spurious | RMSE mm | compl. | corr. | openings P/R | pass |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for seed in TUNING_SEEDS + HELD_OUT_SEEDS:
        which = "tuning" if seed in TUNING_SEEDS else "held-out"
        for name in sorted(CURVED_SCENES):
            scene = CURVED_SCENES[name](seed)
            truth = polygon_truth(scene)
            r = compare(reconstruct(simulate(scene, step_deg=step)), truth, spacing=0.04)
            ok = _passes(r) and r["arcs_found"] == r["arcs_true"] and not r["arcs_spurious"] and r["radius_err_m"] <= 0.01
            radii = "/".join(f"{a['radius']:.2f}" for a in truth.arcs)
            print(f"| {name} | {seed} | {which} | {radii} | {r['arcs_found']}/{r['arcs_true']} | {r['arcs_spurious']} | "
                  f"{1000 * r['radius_err_m']:.2f} | {1000 * r['arc_centre_err_m']:.2f} | {r['corners_found']}/"
                  f"{r['corners_true']} | {r['corners_spurious']} | {1000 * r['corner_rmse_m']:.1f} | "
                  f"{r['completeness']:.4f} | {r['correctness']:.4f} | {r['openings_precision']:.2f}/"
                  f"{r['openings_recall']:.2f} | {'yes' if ok else 'NO'} |", flush=True)


def _arc_openings(step: float) -> None:
    """Openings in curved walls (synth.polygon.ARC_OPENING_SCENES): found with their kind, sizes,
    reveal depths (walls 0.2 m thick), and the holes the method left undecided (notes)."""
    from pcrecon.anyangle.evaluate import compare
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.polygon import ARC_OPENING_SCENES, HELD_OUT_SEEDS, TUNING_SEEDS, polygon_truth
    from pcrecon.synth.scanner import simulate

    print("\n| scene | seed | set | openings P/R | in curved walls found/true | size err mm | reveal depths m "
          "(curved walls) | undecided holes noted | corners | compl. | corr. |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for seed in TUNING_SEEDS + HELD_OUT_SEEDS:
        which = "tuning" if seed in TUNING_SEEDS else "held-out"
        for name in sorted(ARC_OPENING_SCENES):
            scene = ARC_OPENING_SCENES[name](seed)
            truth = polygon_truth(scene)
            m = reconstruct(simulate(scene, step_deg=step))
            r = compare(m, truth, spacing=0.04)
            arc = [o for o in m.stats["openings"] if o["curved_wall"] is not None]
            n_true = sum(1 for o in scene.spec.openings if hasattr(o, "cut"))
            depths = ", ".join(f"{o['kind'][0]} {o['reveal_depth']}" for o in arc)
            und = sum("is not modelled: its reveals were not seen" in n for n in m.stats["notes"])
            print(f"| {name} | {seed} | {which} | {r['openings_precision']:.2f}/{r['openings_recall']:.2f} | "
                  f"{len(arc)}/{n_true} | {1000 * r['opening_size_err_m']:.0f} | "
                  f"{depths} | {und} | "
                  f"{r['corners_found']}/{r['corners_true']} | {r['completeness']:.4f} | {r['correctness']:.4f} |",
                  flush=True)


def main() -> None:
    from pcrecon.anyangle.evaluate import compare
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.polygon import HELD_OUT_SEEDS, POLYGON_SCENES, TUNING_SEEDS, polygon_truth
    from pcrecon.synth.scanner import simulate

    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=float, default=0.6, help="scanner step, degrees")
    ap.add_argument("--curved-only", action="store_true", help="only the curved-wall scenes")
    ap.add_argument("--arc-openings-only", action="store_true", help="only the openings in curved walls")
    args = ap.parse_args()
    if args.arc_openings_only:
        _arc_openings(args.step)
        return
    if args.curved_only:
        _curved(args.step)
        _arc_openings(args.step)
        return
    print("| scene | seed | set | method | corners found/true | spurious | RMSE mm | compl. | corr. | "
          "openings P/R | angle err deg | window reveal err mm | s | pass |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    tally = {"tuning": [0, 0], "held-out": [0, 0]}
    for seed in TUNING_SEEDS + HELD_OUT_SEEDS:
        which = "tuning" if seed in TUNING_SEEDS else "held-out"
        for name in sorted(POLYGON_SCENES):
            scene = POLYGON_SCENES[name](seed)
            cloud = simulate(scene, step_deg=args.step)
            t = time.perf_counter()
            model = reconstruct(cloud)
            dt = time.perf_counter() - t
            r = compare(model, polygon_truth(scene), spacing=0.04)
            ok = _passes(r)
            # (reveal depth of the windows against the wall thickness; doors' reveals run on along the floor)
            rev = [abs(o["reveal_depth"] - scene.spec.wall_thickness) if o["reveal_depth"] is not None else float("inf")
                   for o in model.stats.get("openings", []) if o["kind"] == "window"]
            tally[which][0] += ok
            tally[which][1] += 1
            print(f"| {name} | {seed} | {which} | {model.stats.get('method', 'manhattan')} | "
                  f"{r['corners_found']}/{r['corners_true']} | {r['corners_spurious']} | {1000 * r['corner_rmse_m']:.1f} | "
                  f"{r['completeness']:.4f} | {r['correctness']:.4f} | {r['openings_precision']:.2f}/"
                  f"{r['openings_recall']:.2f} | {r['angle_err_deg']:.4f} | {1000 * max(rev, default=0.0):.0f} | {dt:.1f} | "
                  f"{'yes' if ok else 'NO'} |",
                  flush=True)
    _curved(args.step)
    _arc_openings(args.step)
    for k, (a, b) in tally.items():
        print(f"\n{k}: {a}/{b} scenes meet every figure")


if __name__ == "__main__":
    main()
