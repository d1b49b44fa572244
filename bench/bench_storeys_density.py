"""Storeys of generated buildings found at several scan densities (issue 17, "Unevenly dense and sparse scans").

Run:  .venv/bin/python bench/bench_storeys_density.py [--seeds 20 31] [--steps 1.0 0.5]

For each seed a ``random_building(seed, storeys=2 + seed % 2)`` is scanned at each angular
step; the storey stage (:func:`pcrecon.building.storeys.find_storeys`, on the sample
``plan_building`` draws) is right when it finds the true storeys, each main floor within
2 cm, and every storey's cloud reaches above its highest true ceiling (else the rooms
under that ceiling lose it and are not modelled).  Prints the wrong cases and the count.
Run it on two trees (``PYTHONPATH=...``) to compare them.
"""

from __future__ import annotations

import argparse


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=[20, 31], help="first and last seed")
    ap.add_argument("--steps", type=float, nargs="+", default=[1.0, 0.5])
    args = ap.parse_args(argv)
    from pcrecon.building import params as bprm
    from pcrecon.building.reconstruct import _sample
    from pcrecon.building.storeys import find_storeys
    from pcrecon.errors import ReconstructionError
    from pcrecon.synth.building import random_building, scan_building

    bp, _ = bprm.split(None)
    right = total = 0
    for seed in range(args.seeds[0], args.seeds[1] + 1):
        b = random_building(seed, storeys=2 + seed % 2)
        truth = [(s.elevation, s.ceiling) for s in b.truth.storeys]
        for step in args.steps:
            cloud, _ = scan_building(b, seed=0, step_deg=step)
            S = _sample(_sample(cloud.xyz, int(bp["sample"]), bp["seed"]), int(bp["storey_sample"]), bp["seed"])
            try:
                got = find_storeys(S, bp)
            except ReconstructionError:
                got = []
            ok = len(got) == len(truth) and all(abs(s.elevation - t[0]) < 0.02 and s.z_hi > t[1]
                                                for s, t in zip(got, truth))
            right += ok
            total += 1
            if not ok:
                print(f"seed {seed} step {step:g}: truth (floor, ceiling) {[(round(a, 3), round(c, 3)) for a, c in truth]}, "
                      f"found (floor, cut above) {[(round(s.elevation, 3), round(s.z_hi, 3)) for s in got]}", flush=True)
    print(f"storeys right: {right} of {total}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
