"""``pcrecon-ifc deviation DESIGN.ifc SCAN -o OUTDIR``: per-member as-built deviations."""

from __future__ import annotations

import argparse


def _box(text: str):
    from pcrecon.errors import InvalidParameter

    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 6 or any(a >= b for a, b in zip(v[:3], v[3:])):
        raise InvalidParameter(f"--crop expects xmin,ymin,zmin,xmax,ymax,zmax with min < max, got {text!r}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", help="design IFC file (IFC2X3, IFC4, IFC4X3)")
    p.add_argument("scan", help="as-built scan (LAS/LAZ/E57/PLY/PCD/XYZ/...)")
    p.add_argument("-o", "--output", default="deviation", help="output directory (default ./deviation)")
    p.add_argument("--tolerance", type=float, default=0.01, help="member tolerance in metres (default 0.01)")
    p.add_argument("--classes", default=None,
                   help="comma-separated IFC classes (default IfcBeam,IfcColumn,IfcMember,IfcPlate)")
    p.add_argument("--spacing", type=float, default=0.02, help="design sampling spacing in metres (default 0.02)")
    p.add_argument("--crop", default=None, help="pass-through box in scan coordinates: xmin,ymin,zmin,xmax,ymax,zmax")
    p.add_argument("--coarse", default="auto", choices=("auto", "level", "fpfh"),
                   help="coarse registration (default auto: vertical from the normals + yaw/translation "
                        "search for frames within 10 deg of level, FPFH+RANSAC when that explains little)")
    p.add_argument("--fine", default="icp", choices=("icp", "gicp"),
                   help="fine registration (default icp: point-to-plane)")
    p.add_argument("--stations", default=None,
                   help="scanner positions, one 'x y z' per line in the scan's coordinates (line i = the "
                        "points with scan_index / scan_id i, when the scan has that attribute); default: the "
                        "scan file's own, E57 scan poses or PCD VIEWPOINT. A point lies on a design face turned towards its scanner, "
                        "which tells the two faces of a plate apart and rejects clutter behind members")
    p.add_argument("--no-stations", action="store_true",
                   help="ignore scanner positions, also those of the scan file (E57 poses, PCD VIEWPOINT), and do not estimate them "
                        "(by default a scan without them gets stations estimated from where a scanner "
                        "could have seen its points)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def run(args: argparse.Namespace) -> int:
    from pcrecon.deviation.members import STATUS_MISSING, STATUS_OUT
    from pcrecon.progress import CliProgress
    from pcrecon.workflows.deviation import check_engines, deviation

    from pcrecon.errors import InvalidParameter

    check_engines()  # first: without them the job would fail only after reading and sampling

    crop = _box(args.crop) if args.crop else None
    if args.stations and args.no_stations:
        raise InvalidParameter("--stations and --no-stations exclude each other")
    stations = False if args.no_stations else args.stations
    with CliProgress("deviation") as bar:
        res, files = deviation(args.design, args.scan, args.output, tolerance=args.tolerance,
                               classes=args.classes, spacing=args.spacing, crop=crop, coarse=args.coarse,
                               fine=args.fine, seed=args.seed, stations=stations, progress=bar)
    out = sum(m.status == STATUS_OUT for m in res.members)
    miss = sum(m.status == STATUS_MISSING for m in res.members)
    r = res.registration
    print(f"registration {r.method}: fitness {r.fitness:.3f}, RMS {r.rms * 1000:.1f} mm, {r.time:.1f} s")
    if res.stations is not None:
        known = res.station_index is not None and bool((res.station_index >= 0).any())
        print(f"{len(res.stations)} scanner stations" + (" (station of every point known)" if known else "")
              + (" (estimated from the scan)" if res.stations_estimated else ""))
    print(f"{len(res.members)} members: {out} out of tolerance ({args.tolerance * 1000:.0f} mm), "
          f"{miss} not scanned -> {args.output}")
    return 0
