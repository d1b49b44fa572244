"""Cost of the writers of ``pcrecon-ifc build``: import, write, file size, per output.

Run:  .venv/bin/python bench/bench_writers.py [--scan samples/office.laz] [--big /tmp/speed/office.las]
                                               [--repeat 3] [--out bench/results/writers.md]

The writers depend only on the BuildingModel, not on the number of points; the bench
reconstructs each scan once (``build(..., write=False)``), pickles the model, and then, for
every writer, starts a fresh interpreter (numpy and pcrecon.model loaded, as in a build) that
measures

* ``import``: importing the writer's library (ifcopenshell, OpenCV; OBJ, DXF and report
  need none; the DXF row "via ezdxf" is the same file written with ezdxf's document
  model).  In a build OpenCV is already loaded by the reconstruction, so plan.png pays
  nothing there;
* ``first write``: the first call, including any lazy imports and first-call set-up;
* ``warm write``: the best of five further calls;
* the size of the file.

Each subprocess is run ``--repeat`` times and the median is reported.  A last row runs all
five writers one after the other in one fresh interpreter with OpenCV preloaded, which is
what the write stage of ``build`` costs.  ``--big`` defaults to a 6 M point synthetic office
scan (``synth.scan(synth.office(seed=0), seed=0, step_deg=0.13)``) when the file is missing.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WRITERS = {  # name: (module, function, file, third-party library it imports)
    "model.obj": ("pcrecon.export.obj", "write_obj", "model.obj", None),
    "wireframe.dxf": ("pcrecon.export.dxf", "write_dxf", "wireframe.dxf", None),
    "plan.png": ("pcrecon.export.plan", "write_plan", "plan.png", "cv2"),
    "model.ifc": ("pcrecon.export.ifc", "write_ifc", "model.ifc", "ifcopenshell"),
    "report.json": ("pcrecon.export.report", "write_report", "report.json", None),
    # the peer: the same DXF bytes through ezdxf's document model (build does not use it)
    "wireframe.dxf via ezdxf": ("pcrecon.export.dxf", "write_dxf_ezdxf", "wireframe_ezdxf.dxf", "ezdxf"),
}
#: what build writes (the last row of each model)
BUILD_WRITERS = ("model.obj", "wireframe.dxf", "plan.png", "model.ifc", "report.json")


def _child(writer: str, model_pkl: str, outdir: str) -> None:
    """One writer in this fresh interpreter; prints a JSON line."""
    import importlib

    import numpy  # noqa: F401  (loaded in any build)

    import pcrecon.model  # noqa: F401

    with open(model_pkl, "rb") as fh:
        model = pickle.load(fh)
    module, func, name, lib = WRITERS[writer]
    fn = getattr(importlib.import_module(module), func)
    t, c = time.perf_counter(), time.process_time()
    if lib:
        importlib.import_module(lib)
    t_import, c_import = time.perf_counter() - t, time.process_time() - c
    path = Path(outdir) / name
    t, c = time.perf_counter(), time.process_time()
    fn(path, model)
    t_first, c_first = time.perf_counter() - t, time.process_time() - c
    warm = []
    for _ in range(5):
        t = time.perf_counter()
        fn(path, model)
        warm.append(time.perf_counter() - t)
    print(json.dumps({"import": t_import, "import_cpu": c_import, "first": t_first, "first_cpu": c_first,
                      "warm": min(warm), "size": path.stat().st_size}))


def _child_all(model_pkl: str, outdir: str) -> None:
    """All writers once, as build's write stage does (OpenCV already loaded by the reconstruction)."""
    import importlib

    import cv2  # noqa: F401
    import numpy  # noqa: F401

    with open(model_pkl, "rb") as fh:
        model = pickle.load(fh)
    t, c = time.perf_counter(), time.process_time()
    for writer in BUILD_WRITERS:
        module, func, name, _ = WRITERS[writer]
        fn = getattr(importlib.import_module(module), func)
        fn(Path(outdir) / name, model)
    print(json.dumps({"all": time.perf_counter() - t, "all_cpu": time.process_time() - c}))


def _run(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, *args], check=True, capture_output=True, text=True,
                         cwd=ROOT).stdout
    return json.loads(out.strip().splitlines()[-1])


def _model(path: str):
    from pcrecon.workflows.build import build

    if not Path(path).exists():
        from pcrecon import synth

        cloud, _ = synth.scan(synth.office(seed=0), seed=0, step_deg=0.13)
        return build(cloud, write=False), len(cloud), "synth.office(seed=0) scanned at 0.13 deg"
    m = build(path, write=False)
    return m, int(m.stats["points"]["input"]), path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scan", default="samples/office.laz")
    ap.add_argument("--big", default="/tmp/speed/office.las")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "writers.md"))
    ap.add_argument("--before", help="a writers.md of an earlier version, appended as the 'before' table")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    ap.add_argument("--child-all", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return _child(*args.child)
    if args.child_all:
        return _child_all(*args.child_all)

    cmd = "  ".join([".venv/bin/python bench/bench_writers.py", *sys.argv[1:]])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, src in (("office sample", args.scan), ("6 M point scan", args.big)):
            model, n_points, desc = _model(src)
            pkl = os.path.join(tmp, "model.pkl")
            with open(pkl, "wb") as fh:
                pickle.dump(model, fh)
            total = 0.0
            for writer in WRITERS:
                runs = [_run(["--child", writer, pkl, tmp]) for _ in range(args.repeat)]
                med = {k: statistics.median(r[k] for r in runs) for k in runs[0] if k != "size"}
                size = runs[-1]["size"]
                rows.append((label, desc, n_points, writer, med["import"], med["import_cpu"], med["first"],
                             med["first_cpu"], med["warm"], size))
                print(f"{label:15s} {writer:14s} import {med['import']:.3f} s (cpu {med['import_cpu']:.3f})  "
                      f"first {med['first']:.3f} s (cpu {med['first_cpu']:.3f})  warm {med['warm']:.3f} s  "
                      f"{size} B", flush=True)
            alls = [_run(["--child-all", pkl, tmp]) for _ in range(args.repeat)]
            wall = statistics.median(r["all"] for r in alls)
            cpu = statistics.median(r["all_cpu"] for r in alls)
            rows.append((label, desc, n_points, "**all five, one process**", None, None, wall, cpu, None, None))
            print(f"{label:15s} all writers, one process: {wall:.3f} s (cpu {cpu:.3f})", flush=True)

    load = os.getloadavg()[0]
    lines = [
        "## Writers of `pcrecon-ifc build`: import and write cost",
        "",
        "```sh",
        cmd,
        "```",
        "",
        f"{os.cpu_count()} cores, load average {load:.2f} while measuring (medians of {args.repeat} fresh "
        "interpreters; times in seconds). `import`: the writer's library (in a build OpenCV is already "
        "loaded by the reconstruction); `first`: the first call, lazy imports included; `warm`: best "
        "of five further calls; `cpu`: process CPU time of the same (less disturbed by other load "
        "than wall time). The last row of each model: all five writers once in one fresh "
        "interpreter with OpenCV loaded, i.e. the write stage of `build`.",
        "",
        "| model | points | output | import s | import cpu s | first write s | first write cpu s "
        "| warm write s | size B |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for label, desc, n, writer, imp, imp_c, first, first_c, warm, size in rows:
        f = lambda v: "" if v is None else f"{v:.3f}"  # noqa: E731
        lines.append(f"| {label} | {n:,} | {writer} | {f(imp)} | {f(imp_c)} | {f(first)} | {f(first_c)} "
                     f"| {f(warm)} | {'' if size is None else f'{size:,}'} |")
    lines += ["", "Models: " + "; ".join(sorted({f"{r[0]}: `{r[1]}`" for r in rows})), ""]
    if args.before:
        old = Path(args.before).read_text().splitlines()
        lines += ["### Before (the same bench on the earlier writers)", ""]
        lines += [ln for ln in old[1:] if not ln.startswith(("## Before", "### Before"))]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("wrote", args.out)


if __name__ == "__main__":
    main()
