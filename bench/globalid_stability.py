"""GlobalIds of a build across seeds and a thinned scan (issue 22): how many stay the same.

    python bench/globalid_stability.py [--scans office hallway ...]

For each scan: builds with ``--seed 0``, ``--seed 1`` (``--seed``) and of the scan thinned by half (``--thin``)
(every second point, seed 0); counts the elements (IfcElement and IfcSpace, by class)
of the seed-0 model whose GlobalId is also in the other model.  To tell an id scheme's
instability from the reconstruction's, every element of the seed-0 model is also
matched to the nearest element of the same class in the other model (bounding-box
centres): "moved" counts those whose nearest twin is more than ``--move`` away (or
that have none): the reconstruction itself differs there, and no id scheme that
follows position can keep their ids.  "kept / same place" is the share that matters.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SCANS = {"office": ROOT / "samples" / "office.laz", "hallway": ROOT / "samples" / "hallway.laz",
         "georef": ROOT / "samples" / "georef.laz", "stairway": ROOT / "samples" / "stairway.laz",
         "room_scan1": ROOT.parent / "shared" / "data" / "scans" / "room_scan1.pcd",
         "room_scan2": ROOT.parent / "shared" / "data" / "scans" / "room_scan2.pcd",
         "multiroom": ROOT.parent / "shared" / "data" / "scans" / "multiroom_floor_sample2.ply"}
#: scans run unless named (a whole storey: minutes)
OPTIONAL = ("multiroom",)


def elements(ifc_path: Path) -> dict:
    """{GlobalId: (class, bounding-box centre (3,))} of the model's elements and spaces."""
    import ifcopenshell
    import ifcopenshell.geom

    f = ifcopenshell.open(str(ifc_path))
    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    out = {}
    for e in f.by_type("IfcElement") + f.by_type("IfcSpace"):
        if e.is_a("IfcOpeningElement") or e.Representation is None:
            continue
        try:
            v = np.asarray(ifcopenshell.geom.create_shape(s, e).geometry.verts).reshape(-1, 3)
        except Exception:
            continue
        out[e.GlobalId] = (e.is_a(), 0.5 * (v.min(0) + v.max(0)))
    return out


def compare(a: dict, b: dict, move: float, verbose: bool = False) -> tuple[int, int, int, int]:
    """(elements of a, ids kept, elements that stayed within ``move``, ids kept among those)."""
    kept = sum(g in b for g in a)
    same_place = kept_same = 0
    for g, (cls, c) in a.items():
        twins = [np.linalg.norm(c - c2) for cls2, c2 in b.values() if cls2 == cls]
        near = min(twins) if twins else float("inf")
        if near <= move:
            same_place += 1
            kept_same += g in b
        if verbose and g not in b:
            print(f"    lost {cls} at {np.round(c, 3).tolist()}, nearest twin {near * 1000:.0f} mm away")
    return len(a), kept, same_place, kept_same


def thinned(src: Path, dst: Path, every: int = 2, start: int = 0) -> Path:
    from pcrecon import io

    c = io.read(src)
    keep = np.arange(len(c)) % every == start
    out = dst / (src.stem + f"_{every}_{start}.laz")
    io.write(out, c.subset(keep))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", nargs="*", default=[s for s in SCANS if s not in OPTIONAL])
    ap.add_argument("--seed", type=int, default=1, help="the other seed (held-out checks: 4, 5, ...)")
    ap.add_argument("--thin", type=int, default=2, help="keep every THIN-th point (held-out: 3)")
    ap.add_argument("--thin-start", type=int, default=0, help="... starting at this point")
    ap.add_argument("--verbose", action="store_true", help="list the elements whose id changed")
    ap.add_argument("--move", type=float, default=0.05, help="metres: an element further than this moved")
    a = ap.parse_args()
    from pcrecon.workflows.build import build

    work = Path(tempfile.mkdtemp(prefix="gid_"))
    print("| scan | elements | seed %d: ids kept | same place (<= %.0f mm) | ids kept there | thinned 1/%d: ids kept "
          "| same place | ids kept there |" % (a.seed, a.move * 1000, a.thin))
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    try:
        for name in a.scans:
            src = SCANS[name]
            if not src.is_file():
                print(f"| {name} | (missing) |")
                continue
            t = time.perf_counter()
            models = {}
            for tag, scan, seed in (("s0", src, 0), ("s1", src, a.seed), ("half", None, 0)):
                if scan is None:
                    scan = thinned(src, work, a.thin, a.thin_start)
                out = work / f"{name}_{tag}"
                try:
                    build(scan, out, params={"seed": seed})
                    models[tag] = elements(out / "model.ifc")
                except Exception as exc:  # a refusal is a result too
                    models[tag] = exc
            row = [name]
            if isinstance(models["s0"], Exception):
                print(f"| {name} | seed 0 refused: {str(models['s0'])[:80]} |")
                continue
            for tag in ("s1", "half"):
                if isinstance(models[tag], Exception):
                    row += [f"refused: {str(models[tag])[:40]}", "", ""]
                    continue
                n, kept, same, kept_same = compare(models["s0"], models[tag], a.move, a.verbose)
                row += [f"{kept}/{n}", f"{same}/{n}", f"{kept_same}/{same}"]
            print("| " + " | ".join([row[0], str(len(models["s0"]))] + row[1:]) + " |",
                  f"<!-- {time.perf_counter() - t:.0f} s -->", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
