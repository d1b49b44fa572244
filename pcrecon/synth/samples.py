"""Regenerate the bundled sample scans: ``python -m pcrecon.synth.samples samples``.

Also writes one custom scan (for benchmarks and experiments)::

    python -m pcrecon.synth.samples --scan office --step 0.15 -o /tmp/office_big.laz
    python -m pcrecon.synth.samples --scan hallway --rooms-behind --glass --frames -o h.laz
    python -m pcrecon.synth.samples --scan random --seed 7 -o r7.e57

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
    "stairway": ("stairway", 0.7, 0),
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


def make_scan(scene_name: str, out: str | Path, *, step: float | None = None, seed: int = 0,
              rooms_behind: bool = False, frames: bool = False, glass: bool = False) -> Path:
    """Scan one scene (``office``, ``hallway``, ``stairway``, ``georef`` or ``random``) to ``out``.

    ``out`` may be .las, .laz, .ply or .e57; ``<stem>.gt.json`` is written beside it.
    """
    from pcrecon import synth
    from pcrecon.errors import InvalidParameter

    opts = {}
    if frames:
        opts["frames"] = True
    if glass:
        opts["glass"] = True
    if rooms_behind:
        if scene_name != "hallway":
            raise InvalidParameter("--rooms-behind is only available for the hallway scene")
        opts["rooms_behind"] = True
    if scene_name == "random":
        if opts.get("frames") or opts.get("glass"):
            raise InvalidParameter("--frames/--glass are not available for the random scene")
        scene = synth.random_room(seed)
    elif scene_name in synth.SCENES:
        if scene_name == "stairway" and opts:
            raise InvalidParameter("--frames/--glass are not available for the stairway scene")
        scene = synth.SCENES[scene_name](seed, **opts)
    else:
        raise InvalidParameter(f"unknown scene {scene_name!r}; choose one of {sorted(synth.SCENES) + ['random']}")
    cloud, gt = synth.scan(scene, seed=seed, step_deg=step)
    return synth.write_scan(out, cloud, gt)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pcrecon.synth.samples", description=__doc__.splitlines()[0])
    ap.add_argument("outdir", nargs="?", default="samples", help="output folder (default: samples)")
    ap.add_argument("--only", nargs="*", choices=sorted(SAMPLES), help="generate only these samples")
    ap.add_argument("--scan", metavar="SCENE", help="write one custom scan of SCENE instead (office, hallway, "
                    "stairway, georef, random) to -o")
    ap.add_argument("-o", "--out", help="output file of --scan (.las/.laz/.ply/.e57)")
    ap.add_argument("--step", type=float, default=None, help="angular step in degrees (default: the scene's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rooms-behind", action="store_true", help="hallway: offices behind the doors")
    ap.add_argument("--frames", action="store_true", help="door and window frames")
    ap.add_argument("--glass", action="store_true", help="window panes")
    args = ap.parse_args(argv)
    if args.scan:
        from pcrecon.errors import PcreconError

        if not args.out:
            ap.error("--scan needs -o/--out")
        try:
            p = make_scan(args.scan, args.out, step=args.step, seed=args.seed, rooms_behind=args.rooms_behind,
                          frames=args.frames, glass=args.glass)
        except PcreconError as exc:
            print(f"pcrecon.synth.samples: error: {exc}", file=sys.stderr)
            return 2
        print(f"{p}  ({p.stat().st_size / 1e6:.2f} MB)")
        return 0
    for name in args.only or SAMPLES:
        p = make_sample(name, args.outdir)
        print(f"{p}  ({p.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
