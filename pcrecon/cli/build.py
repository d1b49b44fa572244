"""``pcrecon-ifc build SCAN``: Manhattan interior -> OBJ, DXF, report, plan, IFC."""

from __future__ import annotations

import argparse

#: CLI flag -> reconstruction parameter (float-valued)
_FLOAT_FLAGS = {
    "grid_xy": "XY image pixel, m", "grid_yz": "YZ image pixel, m", "grid_xz": "XZ image pixel, m",
    "dp_xy": "Douglas-Peucker threshold on XY, m", "dp_yz": "Douglas-Peucker threshold on YZ, m",
    "dp_xz": "Douglas-Peucker threshold on XZ, m", "pose_voxel": "virtual point size for the pose, m",
    "min_element": "smallest structural element to model, m", "merge_angle": "segment merge angle, degrees",
    "density_frac": "pixel occupancy threshold (fraction of the median count)",
    "plane_bin": "plane histogram bin, m", "min_wall_area": "smallest bounding plane area, m^2",
    "rel_wall_area": "bounding plane area relative to the largest", "snap": "line snapping tolerance, m",
    "plan_band": "ceiling-level band for the XY outline, m", "plan_cell": "pixel of the ceiling-level XY mask, m",
    "wall_buffer": "buffer around wall faces for openings, m", "opening_grid": "wall image pixel for openings, m",
    "noise": "range noise sigma, m (default: measured)", "spacing": "point spacing, m (default: measured)",
    "spacing_far": "spacing of the sparse parts of the scan, m (default: measured)",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scan", metavar="SCAN", help="point cloud (LAS/LAZ/E57/PLY/PCD/XYZ/TXT/PTS/CSV)")
    parser.add_argument("-o", "--outdir", help="output directory (default: <scan stem>_bim next to the scan)")
    parser.add_argument("--schema", choices=["IFC4", "IFC2X3"], default="IFC4", help="IFC schema (default IFC4)")
    parser.add_argument("--wall-thickness", type=float, default=0.2, help="IFC wall thickness, m (default 0.2)")
    parser.add_argument("--no-ifc", action="store_true", help="do not write model.ifc")
    parser.add_argument("--no-openings", action="store_true", help="do not detect doors and windows")
    parser.add_argument("--no-refine-pose", action="store_true", help="keep the hull angle (no wall refinement)")
    parser.add_argument("--no-fill-columns", action="store_true",
                        help="side views: do not fill columns floor to ceiling (rooms with overhangs)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the sampled measurements (default 0)")
    g = parser.add_argument_group("reconstruction parameters (default: automatic from spacing and noise)")
    for name, helptext in _FLOAT_FLAGS.items():
        g.add_argument("--" + name.replace("_", "-"), dest=name, type=float, default=None, metavar="X",
                       help=helptext)
    parser.add_argument("--quiet", action="store_true", help="no progress bar, only the final lines")
    # IFC georeferencing and datum (issue 22)
    parser.add_argument("--crs", default=None, metavar="EPSG:CODE",
                        help="CRS of the scan's coordinates, e.g. EPSG:25832 (default: the scan's own; "
                             "without one the IFC is a local engineering frame)")
    parser.add_argument("--datum", type=float, default=0.0, metavar="M",
                        help="IFC elevation of the lowest floor on the project datum, m (default 0.00)")
    # scanner positions decide the room's floor and ceiling (issue 17)
    # whole buildings (issue 18): a scan of several rooms or storeys is split into them
    parser.add_argument("--single-room", action="store_true",
                        help="model the scan as one room, as before whole buildings were found (an open-plan "
                             "room whose free-standing partitions look like walls; skips the storey and room split)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="Dask scheduler address (tcp://host:8786): run a building's room jobs on that "
                             "cluster, same outputs (needs pcrecon[cluster]; default: threads of this process)")
    parser.add_argument("--stations", default=None, metavar="FILE",
                        help="scanner positions, one 'x y z' per line in the scan's coordinates "
                             "(default: the file's own, E57 scan poses or PCD VIEWPOINT, else estimated from the scan)")


def params_from_args(args: argparse.Namespace) -> dict:
    """Reconstruction parameters set on the command line (others stay automatic)."""
    p = {k: getattr(args, k) for k in _FLOAT_FLAGS if getattr(args, k, None) is not None}
    if args.no_openings:
        p["openings"] = False
    if args.no_refine_pose:
        p["refine_pose"] = False
    if args.no_fill_columns:
        p["fill_columns"] = False
    if args.seed is not None:
        p["seed"] = args.seed
    return p


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pcrecon.progress import CliProgress
    from pcrecon.workflows.build import build, default_outdir

    outdir = Path(args.outdir) if args.outdir else default_outdir(args.scan)
    ifc_options = _ifc_options(args)
    with CliProgress("build", disable=True if args.quiet else None) as bar:
        model = build(args.scan, outdir, params=params_from_args(args), progress=bar,
                      ifc=not args.no_ifc, schema=args.schema, wall_thickness=args.wall_thickness,
                      processes=True, ifc_options=ifc_options, stations=args.stations,
                      single_room=True if getattr(args, "single_room", False) else None,
                      scheduler=getattr(args, "scheduler", None))
    st = model.stats
    if "extent_pose" not in st:  # a whole building (pcrecon.building.model.Building)
        _print_building(model)
        print(f"outputs in {outdir.resolve()}: {', '.join(st['outputs'])}")
        return 0
    size = st["extent_pose"]["size"]
    kinds = [o.kind for o in model.openings]
    print(f"room {size[0]:.2f} x {size[1]:.2f} x {size[2]:.2f} m, rotation {st['rotation_deg']:.3f} deg, "
          f"{len(model.corners)} corners, {len(model.wall_faces)} wall faces, "
          f"{kinds.count('door')} doors, {kinds.count('window')} windows "
          f"({st['points']['input']:,} points, {st['timing']['end_to_end']:.1f} s)")
    print(f"outputs in {outdir.resolve()}: {', '.join(st['outputs'])}")
    return 0


def _print_building(b) -> None:
    """One line per storey: its rooms, walls, doors and windows."""
    st = b.stats
    print(f"{len(b.storeys)} storey(s), {len(b.rooms)} room(s) ({st['rooms_found']} found), {len(b.walls)} walls, "
          f"{len(b.openings)} openings ({st['points']['input']:,} points, "
          f"{st['timing'].get('end_to_end', st['timing']['total']):.1f} s)")
    for s in b.storeys:
        rooms = b.rooms_of(s.index)
        part = sum(r.observed == "partial" for r in rooms)
        print(f"  storey {s.name} at {s.elevation:.2f} m: {len(rooms)} room(s)"
              + (f", {part} partially observed" if part else ""))


def _ifc_options(args: argparse.Namespace) -> dict:
    """--crs / --datum, checked before the scan is read (a bad value exits 2 at once)."""
    from pcrecon.errors import InvalidParameter
    from pcrecon.export.ifc import check_crs

    datum = getattr(args, "datum", 0.0)
    if not (abs(datum) < 10000.0):
        raise InvalidParameter(f"--datum must be an elevation in metres, got {datum}")
    return {"crs": check_crs(getattr(args, "crs", None)), "datum": datum}
