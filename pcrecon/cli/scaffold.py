"""``pcrecon-ifc scaffold SCAN [-o OUTDIR]`` and ``pcrecon-ifc scaffold train``.

Detects the scaffold in front of a facade (seed 002): tubes (cylinders) and
toeboards (thin cuboids), written as JSON, IFC, OBJ and PNG, plus the scan split
into ``building_only.laz`` and a per-point ``labelled.laz``.  ``train``
regenerates the shipped random-forest model from generated scaffolds.
"""

from __future__ import annotations

import argparse
import math
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scan", metavar="SCAN",
                   help="point cloud of a scaffolded facade (LAS/LAZ/E57/PLY/PCD/XYZ/...), "
                        "or the word 'train' to rebuild the classifier model")
    p.add_argument("-o", "--output", metavar="OUTDIR", default=None,
                   help="output directory (default: scaffold_out); with train: the model file "
                        "(default: the shipped model inside the package)")
    p.add_argument("--voxel", type=float, default=0.04,
                   help="voxel size in metres; the shipped classifier was trained at the default "
                        "(default: %(default)s)")
    p.add_argument("--radius-prior", type=float, default=0.04,
                   help="tube radius prior in metres (default: %(default)s)")
    p.add_argument("--toeboard-thickness", type=float, default=0.03,
                   help="toeboard thickness in metres (default: %(default)s)")
    p.add_argument("--model", metavar="FILE", help="classifier model (.npz from 'scaffold train')")
    p.add_argument("--no-png", action="store_true", help="skip scaffold.png")
    p.add_argument("--features", choices=["fpfh", "geom", "fpfh+geom"], default=None,
                   help="train: feature set (default: the best measured, see BENCHMARKS.md)")
    p.add_argument("--trees", type=int, default=40, help="train: number of trees (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="train: random seed (default: %(default)s)")
    p.add_argument("--scenes", type=int, default=None,
                   help="train: use only the first N training scenes (default: all; the shipped "
                        "model uses all)")


def run(args: argparse.Namespace) -> int:
    from pcrecon.errors import InvalidParameter
    from pcrecon.progress import CliProgress

    if args.scan == "train":
        from pcrecon.workflows.scaffold import train

        from pcrecon.workflows.scaffold import TRAINING_SCENES

        if args.trees < 1:
            raise InvalidParameter(f"--trees must be >= 1, got {args.trees}")
        n = len(TRAINING_SCENES) if args.scenes is None else args.scenes
        if not 1 <= n <= len(TRAINING_SCENES):
            raise InvalidParameter(f"--scenes must be in 1..{len(TRAINING_SCENES)}, got {n}")
        with CliProgress("scaffold train") as bar:
            path, forest = train(args.output, args.features, TRAINING_SCENES[:n], n_trees=args.trees,
                                 seed=args.seed, progress=bar)
        print(f"model: {path} ({len(forest.roots)} trees, {len(forest.feature)} nodes, "
              f"features '{forest.feature_set}')")
        return 0

    from pcrecon.scaffold.pipeline import ScaffoldParams
    from pcrecon.workflows.scaffold import run_scaffold

    for name in ("voxel", "radius_prior", "toeboard_thickness"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise InvalidParameter(f"--{name.replace('_', '-')} must be a positive number of metres, got {v}")
    params = ScaffoldParams(voxel=args.voxel, radius_prior=args.radius_prior,
                            toeboard_thickness=args.toeboard_thickness)
    out = args.output or "scaffold_out"
    with CliProgress("scaffold") as bar:
        summary = run_scaffold(args.scan, out, params, args.model, bar, png=not args.no_png)
    roles = ", ".join(f"{n} {k}" for k, n in sorted(summary["roles"].items())) or "none"
    print(f"tubes: {summary['tubes']} ({roles}); toeboards: {summary['toeboards']}; "
          f"scaffold points: {summary['scaffold_points']:,} of {summary['points']:,}")
    print(f"outputs in {out}: " + ", ".join(p.rsplit('/', 1)[-1] for p in summary["outputs"]))
    for note in summary["stats"].get("notes", ()):
        print(f"note: {note}", file=sys.stderr)
    return 0
