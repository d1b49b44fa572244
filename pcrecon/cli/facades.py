"""``pcrecon-ifc facades CLOUD [--footprints FILE] [-o OUTDIR] [--scheduler ADDRESS]``."""

from __future__ import annotations

import argparse
import math


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("cloud", help="point cloud (LAS/LAZ/E57/PLY/PCD/XYZ/...), city block or one building")
    p.add_argument("--footprints", metavar="FILE",
                   help="building footprints (.geojson, .csv with a 'polygon' or 'wkt' column, .shp "
                        "with pyshp) in the cloud's CRS; without: the whole cloud is one region")
    p.add_argument("--boundary", metavar="FILE", help="area boundary polygon (same formats)")
    p.add_argument("-o", "--output", metavar="OUTDIR", default="facades_out",
                   help="output directory (default: %(default)s)")
    p.add_argument("--crs", metavar="CRS",
                   help="coordinate reference system of cloud and footprints when the cloud file "
                        "does not say (e.g. EPSG:28992 for AHN/BAG); written to the outputs")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address (tcp://host:8786): run the chunks on that cluster")
    p.add_argument("--workers", type=int, default=2, help="local Dask workers (default: %(default)s)")
    p.add_argument("--serial", action="store_true", help="no Dask: process chunks in this process")
    p.add_argument("--threads", action="store_true",
                   help="local cluster of threads instead of processes (quicker start-up)")
    p.add_argument("--tolerance", type=float, default=0.08,
                   help="primitive inlier distance in metres (default: %(default)s)")
    p.add_argument("--vertical-deg", type=float, default=5.0,
                   help="a facade is vertical within this many degrees (default: %(default)s = pi/36)")
    p.add_argument("--min-height", type=float, default=2.5,
                   help="minimum facade height in metres (default: %(default)s)")
    p.add_argument("--min-width", type=float, default=1.5,
                   help="minimum facade width in metres (default: %(default)s)")
    p.add_argument("--max-footprint-distance", type=float, default=4.0,
                   help="facades farther than this (m) from any footprint outline are rejected; "
                        "negative disables (default: %(default)s)")
    p.add_argument("--resample", choices=["auto", "fill", "thin", "none"], default="auto",
                   help="parametric resampling of facades (default: %(default)s)")
    p.add_argument("--resample-step", type=float, default=0.25,
                   help="resampling grid step in metres (default: %(default)s)")


def run(args: argparse.Namespace) -> int:
    from pcrecon.errors import InvalidParameter
    from pcrecon.facades.recognize import FacadeParams
    from pcrecon.progress import CliProgress
    from pcrecon.workflows.facades import run_facades

    for name in ("tolerance", "resample_step"):
        v = getattr(args, name)
        if not (v > 0 and math.isfinite(v)):
            raise InvalidParameter(f"--{name.replace('_', '-')} must be a positive number of metres, got {v}")
    if not 0 < args.vertical_deg < 45:
        raise InvalidParameter(f"--vertical-deg must be in (0, 45) degrees, got {args.vertical_deg}")
    if args.workers < 1:
        raise InvalidParameter(f"--workers must be >= 1, got {args.workers}")
    prm = FacadeParams(tol=args.tolerance, vertical_eps=math.radians(args.vertical_deg),
                       min_height=args.min_height, min_width=args.min_width,
                       max_footprint_distance=None if args.max_footprint_distance < 0
                       else args.max_footprint_distance)
    with CliProgress("facades") as bar:
        res = run_facades(args.cloud, args.output, args.footprints, args.boundary, prm,
                          executor="serial" if args.serial else "local", scheduler=args.scheduler,
                          workers=args.workers, processes=not args.threads,
                          resample=args.resample, resample_step=args.resample_step,
                          crs=args.crs, progress=bar)
    n = len(res.cloud)
    print(f"{n:,} points, {len(res.regions)} regions of influence, {len(res.facades)} facades "
          f"({sum(f.kind == 'cylinder' for f in res.facades)} cylindrical), "
          f"{int(res.facade.sum()):,} facade points; {len(res.lod1)} LOD1 solids")
    for p in res.problems[:10]:
        print(f"note: {p}")
    if len(res.problems) > 10:
        print(f"note: ... {len(res.problems) - 10} more in facades.json")
    print(f"outputs in {args.output}")
    return 0
