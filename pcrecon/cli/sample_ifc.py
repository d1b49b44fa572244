"""``pcrecon-ifc sample-ifc DESIGN.ifc -o design.ply``: IFC design -> as-designed cloud."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", help="design IFC file (IFC2X3, IFC4, IFC4X3)")
    p.add_argument("-o", "--output", required=True,
                   help="output cloud (.ply, .las, .laz); the element table goes to <output>.elements.json")
    p.add_argument("--spacing", type=float, default=0.02, help="grid spacing in metres (default 0.02)")
    p.add_argument("--classes", default=None,
                   help="comma-separated IFC classes (default IfcBeam,IfcColumn,IfcMember,IfcPlate)")


def run(args: argparse.Namespace) -> int:
    from pcrecon.progress import CliProgress
    from pcrecon.workflows.deviation import sample_ifc

    with CliProgress("sample-ifc") as bar:
        res = sample_ifc(args.design, args.output, spacing=args.spacing, classes=args.classes, progress=bar)
    print(f"{res.n_points} points from {res.n_elements} elements -> {res.output} "
          f"(element table {res.table})")
    return 0
