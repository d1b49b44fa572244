"""Regenerate the bundled sample scans: ``python -m pcrecon.synth.samples samples``.

Writes ``<outdir>/<name>.laz`` and ``<outdir>/<name>.gt.json`` for each sample in
:data:`SAMPLES` (office, hallway, stairway, georef).  The samples are coarser than
the default scans (angular step 0.5-0.75 degrees, 1 mm coordinate
resolution, 8-bit colour) so that all of them together
stay at a few MB; the scene, seed and scanner settings are recorded in each
ground truth's ``scan`` entry.  Deterministic: the same command gives the same files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

#: name -> (scene factory name, angular step in degrees, seed)
SAMPLES = {
    "office": ("office", 0.6, 0),
    "hallway": ("hallway", 0.75, 0),
    "stairway": ("stairway", 0.6, 0),
    "georef": ("georef", 0.5, 0),
}

#: attributes kept in the sample files (``range`` is left out: it only costs space)
KEEP = ("intensity", "rgb", "scan_index", "object_id", "outlier")


def make_sample(name: str, outdir: str | Path) -> Path:
    """Generate one sample; returns the path of its LAZ file."""
    from pcrecon import synth

    factory, step, seed = SAMPLES[name]
    scene = synth.SCENES[factory](seed)
    # colour noise and 16-bit colour cost most of the file size; the samples keep
    # shaded 8-bit colour (what most scanners' cameras deliver) instead
    settings = synth.ScannerSettings(step_deg=step, rgb_noise=0.0)
    cloud, gt = synth.scan(scene, settings=settings, seed=seed)
    attrs = {k: cloud.attributes[k] for k in KEEP}
    attrs["rgb"] = np.round(attrs["rgb"] * 255.0) / 255.0
    cloud = type(cloud)(cloud.xyz, cloud.offset, attrs, cloud.crs, cloud.source)
    # 1 mm integers: well below the 2 mm range noise (adds 0.3 mm rms) and compress well
    return synth.write_scan(Path(outdir) / f"{name}.laz", cloud, gt, scale=0.001)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pcrecon.synth.samples", description=__doc__.splitlines()[0])
    ap.add_argument("outdir", nargs="?", default="samples", help="output folder (default: samples)")
    ap.add_argument("--only", nargs="*", choices=sorted(SAMPLES), help="generate only these samples")
    args = ap.parse_args(argv)
    for name in args.only or SAMPLES:
        p = make_sample(name, args.outdir)
        print(f"{p}  ({p.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
