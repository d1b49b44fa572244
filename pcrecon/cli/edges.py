"""``pcrecon-ifc edges SCAN [-o OUTDIR] [options]``: line frame of a scan as 3D CAD lines."""

from __future__ import annotations

import argparse
import math


def _floats(text: str, n: int, what: str) -> list[float]:
    from pcrecon.errors import InvalidParameter

    try:
        vals = [float(v) for v in text.replace(";", ",").split(",")]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InvalidParameter(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return vals


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scan", help="point cloud (LAS/LAZ/E57/PLY/PCD/XYZ/...)")
    p.add_argument("-o", "--output", metavar="OUTDIR", default="edges_out",
                   help="output directory: edges.dxf, edge_points.ply, segments.json, edges.png "
                        "(default: %(default)s)")
    p.add_argument("--voxel", type=float, default=None,
                   help="voxel size in metres (default: 0.03, the paper's best, or twice the "
                        "measured spacing of a sparser scan)")
    p.add_argument("-k", "--neighbours", type=int, default=10,
                   help="neighbours of the PCA features (default: %(default)s)")
    p.add_argument("--thresholds", choices=["adaptive", "mean"], default="adaptive",
                   help="edge candidates: 'mean' = the paper's mean curvature/anisotropy cuts, "
                        "'adaptive' = robust median + z MAD curvature cut (default: %(default)s)")
    p.add_argument("--z", type=float, default=6.0,
                   help="robust deviations of the adaptive cut (default: %(default)s)")
    p.add_argument("--eps", type=float, default=None,
                   help="DBSCAN radius in metres (default: 2 voxels)")
    p.add_argument("--min-samples", type=int, default=4, help="DBSCAN min samples (default: %(default)s)")
    p.add_argument("--alpha", type=float, default=0.08,
                   help="alpha-shape radius in metres (default: %(default)s)")
    p.add_argument("--refine", choices=["fast", "alpha", "ball-pivoting", "none"], default="fast",
                   help="cluster refinement (default: %(default)s)")
    p.add_argument("--min-length", type=float, default=0.3,
                   help="shortest segment reported, metres (default: %(default)s)")
    p.add_argument("--no-snap", action="store_true",
                   help="do not snap directions to the scan's dominant (Manhattan) directions")
    p.add_argument("--boundaries", choices=["auto", "on", "off"], default="auto",
                   help="also find edges where a surface ends in free space (auto: when "
                        "scanner positions are known: --scanner, --stations, E57 poses, PCD VIEWPOINT) "
                        "(default: %(default)s)")
    p.add_argument("--scanner", action="append", metavar="X,Y,Z", default=[],
                   help="scanner position in the file's coordinates; repeat per station, in "
                        "the order of the file's scan_index (default: the file's own, E57 poses or PCD VIEWPOINT)")
    p.add_argument("--stations", default=None, metavar="FILE",
                   help="scanner positions, one 'x y z' per line in the file's coordinates (as build "
                        "and deviation read them); instead of --scanner")
    p.add_argument("--crop", metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
                   help="keep only this box (file coordinates); its faces are not edges")
    p.add_argument("--no-png", action="store_true", help="skip edges.png")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pcrecon.edges.pipeline import EdgeParams
    from pcrecon.errors import InvalidParameter
    from pcrecon.progress import CliProgress
    from pcrecon.workflows.edges import run_edges

    for name in ("voxel", "eps"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InvalidParameter(f"--{name} must be a positive number of metres, got {v}")
    if not (math.isfinite(args.alpha) and args.alpha > 0):
        raise InvalidParameter(f"--alpha must be a positive number of metres, got {args.alpha}")
    if not (math.isfinite(args.min_length) and args.min_length >= 0):
        raise InvalidParameter(f"--min-length must be >= 0 metres, got {args.min_length}")
    if args.neighbours < 4:
        raise InvalidParameter(f"-k/--neighbours must be at least 4, got {args.neighbours}")
    if not (math.isfinite(args.z) and args.z > 0):
        raise InvalidParameter(f"--z must be a positive number, got {args.z}")
    stations = args.stations
    if args.scanner:
        if args.stations:
            raise InvalidParameter("--scanner and --stations exclude each other")
        stations = np.array([_floats(s, 3, "--scanner") for s in args.scanner], float)
    crop = None
    if args.crop:
        c = np.array(_floats(args.crop, 6, "--crop"), float).reshape(2, 3)
        if not (c[1] > c[0]).all():
            raise InvalidParameter(f"--crop needs XMIN < XMAX, YMIN < YMAX, ZMIN < ZMAX, got {args.crop}")
        crop = c
    prm = EdgeParams(voxel=args.voxel, k=args.neighbours, mode=args.thresholds, z=args.z,
                     eps=args.eps, min_samples=args.min_samples, alpha=args.alpha,
                     refine=args.refine, min_length=args.min_length, snap=not args.no_snap,
                     boundaries=args.boundaries, seed=args.seed)
    with CliProgress("edges") as bar:
        run_ = run_edges(args.scan, args.output, prm, stations=stations, crop=crop,
                         png=not args.no_png, progress=bar)
    r = run_.result
    kinds = {}
    for s in r.segments:
        kinds[s.kind] = kinds.get(s.kind, 0) + 1
    detail = ", ".join(f"{v} {k}" for k, v in sorted(kinds.items())) or "none"
    print(f"{r.n_input:,} points, {len(r.points):,} voxels of {r.voxel:.3f} m, "
          f"{int(r.candidate.sum()):,} edge points ({int(r.boundary.sum()):,} boundary), "
          f"{len(r.segments)} segments ({detail}) in {r.timings.get('total', 0):.2f} s")
    print(f"outputs in {args.output}")
    return 0
