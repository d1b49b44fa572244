"""IFC export on every generated scene: scan -> build -> model.ifc, checked against report.json.

Run:  .venv/bin/python bench/bench_ifc.py [--step 0.5] [--scenes office,l_hallway,stairway,georef_room]

For each scene of the reconstruction issue (pcrecon.synth), a scan is reconstructed with
``pcrecon.workflows.build.build`` (which calls ``pcrecon.export.ifc.write_ifc``), and the IFC4
and IFC2X3 files are checked: ifcopenshell.validate (express rules on IFC4), the pcrecon IDS,
the wall volumes after the openings' cuts (ifcopenshell.geom) against the model, the round trip
of report.json's corners and openings through IfcMapConversion, and web-ifc's counts.
Prints a markdown table and writes bench/results/ifc.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=float, default=0.5, help="scanner angular step, degrees")
    ap.add_argument("--scenes", default="office,l_hallway,stairway,georef_room")
    args = ap.parse_args()

    import ifcopenshell
    import ifcopenshell.validate
    from ifctester import ids
    from test_export_ifc import _geom, _matrix, _net_volume_expected, _to_map, _volume, _walls

    from pcrecon import synth
    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.ifc_layout import plan_layout
    from pcrecon.workflows.build import build

    spec = ids.open(str(ROOT / "ifc" / "pcrecon.ids"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        files = []
        for name in args.scenes.split(","):
            cloud, _ = synth.scan(getattr(synth, name)(seed=0), seed=0, step_deg=args.step)
            out = tmp / name
            model = build(cloud, outdir=out)
            report = json.loads((out / "report.json").read_text())
            offset = np.asarray(report["frame"]["offset"], float)
            for schema in ("IFC4", "IFC2X3"):
                path = out / f"model_{schema}.ifc"
                t0 = time.perf_counter()
                write_ifc(path, model, schema=schema)
                t_write = time.perf_counter() - t0
                files.append((name, schema, model, path))
                ifc = ifcopenshell.open(str(path))
                log = ifcopenshell.validate.json_logger()
                ifcopenshell.validate.validate(ifc, log, express_rules=schema == "IFC4")
                spec.validate(ifc, should_filter_version=True)
                ids_failed = [s.name for s in spec.specifications if s.status is False]
                plans = {f"Wall {w.face_id}": w for w in plan_layout(model).walls}
                cut_err = max(abs(_volume(*_geom(w)) / _net_volume_expected(model, w, plans[w.Name]) - 1)
                              for w in _walls(ifc))
                v, _ = _geom(ifc.by_type("IfcSpace")[0])
                got = _to_map(ifc, v)
                corners = np.asarray(report["corners"], float) + offset
                corner_err = float(np.linalg.norm(got[:, None] - corners[None], axis=2).min(0).max())
                els = ifc.by_type("IfcDoor") + ifc.by_type("IfcWindow")
                op_err = 0.0
                for o in report["openings"]:
                    want = np.asarray(o["corners"], float) + offset
                    best = np.inf
                    for el in els:
                        if el.is_a()[3:].lower() != o["kind"]:
                            continue
                        m = _matrix(el)
                        x, z, org = m[:3, 0], m[:3, 2], m[:3, 3]
                        loc = np.array([org, org + x * el.OverallWidth, org + x * el.OverallWidth + z * el.OverallHeight,
                                        org + z * el.OverallHeight])
                        best = min(best, float(np.linalg.norm(_to_map(ifc, loc) - want, axis=1).max()))
                    op_err = max(op_err, best)
                rows.append(dict(scene=name, schema=schema, points=len(cloud), faces=len(model.wall_faces),
                                 walls=len(_walls(ifc)), doors=len(ifc.by_type("IfcDoor")),
                                 windows=len(ifc.by_type("IfcWindow")), stairs=len(ifc.by_type("IfcStairFlight")),
                                 entities=len(list(ifc)), write=t_write, errors=len(log.statements),
                                 ids="pass" if not ids_failed else "FAIL " + ", ".join(ids_failed),
                                 cut=cut_err, corner=corner_err * 1000, opening=op_err * 1000,
                                 n_openings=len(report["openings"])))
        web = {}
        check = ROOT / "tests" / "webifc" / "check.mjs"
        if (ROOT / "tests" / "webifc" / "node_modules" / "web-ifc").is_dir():
            proc = subprocess.run(["node", str(check)] + [str(p) for *_, p in files], capture_output=True, text=True,
                                  check=True)
            for (name, schema, model, _), line in zip(files, proc.stdout.splitlines()):
                r = json.loads(line)
                c = r["counts"]
                wk = "IfcWallStandardCase" if schema == "IFC2X3" else "IfcWall"
                geo = all(e["has_geometry"] for k in (wk, "IfcDoor", "IfcWindow", "IfcSpace") for e in r["elements"][k])
                web[name, schema] = f"{c[wk]}/{c['IfcDoor']}/{c['IfcWindow']}/{c['IfcSpace']}" + ("" if geo else " (no geometry!)")
    lines = [
        "## IFC export (pcrecon.export.ifc)", "",
        f"`.venv/bin/python bench/bench_ifc.py --step {args.step}`: synthetic scan -> `build` -> model.ifc in both "
        "schemas. *errors*: ifcopenshell.validate statements (express rules on IFC4); *cut*: largest relative "
        "error of a wall's tessellated volume vs gross minus openings; *corners*/*openings*: largest distance "
        "(mm) of report.json's corners / opening corners to the IFC's, after IfcMapConversion; *web-ifc*: "
        "walls/doors/windows/spaces found by web-ifc.", "",
        "| scene | schema | points | faces | walls | doors | windows | flights | entities | write s | errors | IDS "
        "| cut | corners mm | openings mm | web-ifc |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['schema']} | {r['points']} | {r['faces']} | {r['walls']} | {r['doors']} | "
            f"{r['windows']} | {r['stairs']} | {r['entities']} | {r['write']:.2f} | {r['errors']} | {r['ids']} | "
            f"{r['cut']:.1e} | {r['corner']:.4f} | {r['opening']:.4f} | {web.get((r['scene'], r['schema']), '-')} |")
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "ifc.md").write_text(text)


if __name__ == "__main__":
    main()
