"""Outputs of the sample commands of two source trees, compared file by file (issue 20).

Run:  .venv/bin/python bench/compare_outputs.py BEFORE_TREE AFTER_TREE [-o /tmp/cmp]

e.g. with ``git worktree add /tmp/before <rev>`` (or ``git archive <rev> | tar -x -C /tmp/before``)
for the tree before a refactoring and ``.`` for this one.  Each tree runs, in its own
process with ``PYTHONPATH`` set to it: ``build`` on every samples/*.laz and on the real
scans ../shared/data/scans/room_scan1.pcd and room_scan2.pcd (when present), ``scaffold`` on a generated facade (seed 1002) and ``facades`` on a
generated airborne block (seed 1).  Files must be byte-identical, except JSON reports
(compared without their timings and input and output paths) and IFC files (without the header's and
owner history's time stamps).  Exit 1 when anything else differs.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

RUN = r"""
import sys
from pathlib import Path
import numpy as np
from pcrecon import io
from pcrecon.cli import main
out = Path(sys.argv[1]); out.mkdir(parents=True, exist_ok=True)
scans = sorted(Path("samples").glob("*.laz"))
scans += [p for p in (Path(sys.argv[2]) / "scans" / f"room_scan{k}.pcd" for k in (1, 2)) if p.is_file()]
for s in scans:
    assert main(["build", str(s), "-o", str(out / s.stem), "--quiet"]) == 0
from pcrecon.synth.scaffold import make_scaffold_scene
scene = make_scaffold_scene(1002, bays=2, lifts=1, density=1200.0, origin=(691000.0, 5335000.0, 510.0))
io.write(out / "facade.laz", scene.cloud)
assert main(["scaffold", str(out / "facade.laz"), "-o", str(out / "scaffold")]) == 0
from pcrecon.synth.facades import city_block, scan_block
from pcrecon.facades.footprints import write_geojson
block = city_block(seed=1, rows=1, cols=3, types=("tower", "curved", "L"), trees=4, cars=4)
cloud = scan_block(block, "airborne", spacing=0.5, seed=2)
io.write(out / "block.laz", cloud.subset(np.arange(len(cloud))))
write_geojson(out / "fp.geojson", block.footprints)
assert main(["facades", str(out / "block.laz"), "--footprints", str(out / "fp.geojson"),
             "-o", str(out / "facades"), "--threads", "--workers", "2"]) == 0
"""

_VOLATILE = re.compile(r"(^|_)(time|times|timing|timings|seconds|source|outdir|end_to_end)$|_s$")
_IFC_STAMPS = [re.compile(rb"FILE_NAME\('([^']*)','[^']*'"), re.compile(rb"IFCOWNERHISTORY\((.*?),\d+,(.*?),\d+\)")]


#: keys that hold a path in one report and a count in another ("input": the build report's input
#: file, the reconstruction statistics' number of input points): dropped only when they hold text
_PATHS = re.compile(r"(^|_)input$")


def _volatile(key, value) -> bool:
    return bool(_VOLATILE.search(str(key)) or (isinstance(value, str) and _PATHS.search(str(key))))


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not _volatile(k, v)}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _same(a: Path, b: Path) -> bool:
    x, y = a.read_bytes(), b.read_bytes()
    if x == y:
        return True
    if a.suffix == ".json":
        return _strip(json.loads(x)) == _strip(json.loads(y))
    if a.suffix == ".ifc":
        for pat in _IFC_STAMPS:
            x, y = pat.sub(rb"\1", x), pat.sub(rb"\1", y)
        return x == y
    return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("-o", "--out", default="/tmp/pcrecon-compare")
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "data"),
                    help="the shared data folder (real scans); default ../shared/data")
    args = ap.parse_args(argv)
    outs = []
    for name, tree in (("before", args.before), ("after", args.after)):
        tree = Path(tree).resolve()
        out = Path(args.out) / name
        subprocess.run([sys.executable, "-c", RUN, str(out), str(Path(args.data).resolve())], cwd=tree, check=True,
                       env={**os.environ, "PYTHONPATH": str(tree)}, stdout=subprocess.DEVNULL)
        outs.append(out)
    bad = 0
    for f in sorted(p for p in outs[0].rglob("*") if p.is_file()):
        rel = f.relative_to(outs[0])
        g = outs[1] / rel
        ok = g.is_file() and _same(f, g)
        bad += not ok
        print(("same     " if ok else "DIFFERS  ") + str(rel))
    print(f"{bad} file(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
