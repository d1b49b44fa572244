"""``pcrecon-ifc info SCAN``: what a point-cloud file holds."""

from __future__ import annotations

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scan", help="point-cloud file (LAS/LAZ/E57/PLY/PCD/XYZ/TXT/PTS/CSV)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")


def describe(cloud) -> dict:
    """Facts about a cloud: count, bounds, spacing, density, attributes, offset, CRS."""
    import numpy as np

    from pcrecon.preprocess import estimate_spacing

    b = cloud.bounds()
    spacing = _spacing(np.asarray(cloud.xyz))
    size = b[1] - b[0]
    return {
        "file": cloud.source,
        "points": len(cloud),
        "bounds_min": (b[0] + cloud.offset).tolist(),
        "bounds_max": (b[1] + cloud.offset).tolist(),
        "size": size.tolist(),
        "spacing_m": spacing,
        # points per square metre of surface, the usual figure for a scan
        "density_per_m2": (1.0 / spacing**2) if spacing > 0 else None,
        "attributes": {k: list(np.shape(v)[1:]) and f"{np.asarray(v).dtype}{list(np.shape(v)[1:])}" or str(np.asarray(v).dtype)
                       for k, v in sorted(cloud.attributes.items())},
        "offset": cloud.offset.tolist(),
        "crs": cloud.crs,
    }


def _spacing(xyz) -> float:
    """Median distance to the nearest distinct point, metres (0 for a single place).

    A k-d tree over many copies of one point cannot split them (300 k identical
    points took 18-88 s): when a seeded sample shows that most points repeat,
    the tree is built on the distinct points only (the same answer: duplicates
    are skipped by the measure anyway).
    """
    import numpy as np

    from pcrecon.limits import limit
    from pcrecon.preprocess import estimate_spacing

    if len(xyz) < 2:
        return 0.0
    m = int(limit("max_spacing_queries"))
    rng = np.random.default_rng(0)
    sample = xyz if len(xyz) <= m else xyz[rng.choice(len(xyz), m, replace=False)]
    if len(np.unique(sample, axis=0)) < 0.9 * len(sample):
        xyz = np.unique(xyz, axis=0)
        if len(xyz) < 2:
            return 0.0
    return estimate_spacing(xyz, sample=m)


def run(args: argparse.Namespace) -> int:
    from pcrecon import io

    d = describe(io.read(args.scan))
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    lo, hi = d["bounds_min"], d["bounds_max"]
    print(f"file:        {d['file']}")
    print(f"points:      {d['points']:,}")
    print(f"bounds min:  {lo[0]:.3f} {lo[1]:.3f} {lo[2]:.3f}")
    print(f"bounds max:  {hi[0]:.3f} {hi[1]:.3f} {hi[2]:.3f}")
    print(f"size:        {d['size'][0]:.3f} x {d['size'][1]:.3f} x {d['size'][2]:.3f} m")
    dens = f", about {d['density_per_m2']:,.0f} points/m2" if d["density_per_m2"] else ""
    print(f"spacing:     {d['spacing_m'] * 1000:.1f} mm (median nearest-neighbour){dens}")
    attrs = ", ".join(f"{k} ({v})" for k, v in d["attributes"].items()) or "none"
    print(f"attributes:  {attrs}")
    print(f"offset:      {d['offset'][0]:.3f} {d['offset'][1]:.3f} {d['offset'][2]:.3f}")
    print(f"crs:         {d['crs'] or 'none in file'}")
    return 0
