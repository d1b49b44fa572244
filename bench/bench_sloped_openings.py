"""Openings in the walls of rooms under sloped ceilings (issue 19): gable, knee-wall and door openings.

Run:  PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py attic 0 1 2 ...
      PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py fzk
      PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py summary out.jsonl ...
One JSON line per room: true / found openings, strict precision and recall (right kind, width and
height within 2 cm: bench_openings_independent._score), per true opening its errors or "missed",
and whether ``build``'s IFC (in memory) voids its walls: IfcOpeningElements, IfcRelVoidsElement on
a clipped wall (representation "Clipping"), doors / windows filling them.

* attic: :func:`pcrecon.synth.attic.scan_attic` with ``openings=True`` (gable windows, the first
  with its head above the eaves, knee-wall windows, doors; 0.2 m walls: reveal truth 0.2 m).
  Seeds 0-19 were looked at while tuning; 300-319 are held out (declared before tuning, run once).
* fzk: AC20-FZK-Haus's Galerie (IfcSpace "7": two 1.0 x 1.0 m windows in its gable walls, heads
  1.8 m above its floor, above the 0.67 m eaves), surveyed from its own station at 0.5 deg
  (bench_openings_independent.ifc_room: doors and windows left out, a ground plane; truth = the
  IfcWindows / IfcDoors of its walls).
"""
from __future__ import annotations

import json
import sys

import numpy as np

from bench_openings_independent import _found, _score, ifc_room


def ifc_voids(model) -> dict:
    """What build's IFC writes for the openings: elements, voids of clipped walls, fillings."""
    from pcrecon.export.ifc import build_ifc

    f = build_ifc(model)
    clipped = {w.id() for w in f.by_type("IfcWall")
               if any(r.RepresentationType == "Clipping" for r in w.Representation.Representations)}
    voids = f.by_type("IfcRelVoidsElement")
    return dict(ifc_openings=len(f.by_type("IfcOpeningElement")), voids_of_clipped=sum(
        v.RelatingBuildingElement.id() in clipped for v in voids),
        fillings=len(f.by_type("IfcRelFillsElement")))


def attic(seed: int) -> dict:
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(seed, openings=True)
    out = dict(seed=seed, slopes=truth.spec["slopes"], knee=truth.spec["knee"], collar=truth.spec["collar"])
    true = []
    for o, d in zip(truth.openings, truth.spec["openings"]):
        c = np.asarray(o.corners, float)
        true.append(dict(kind=o.kind, centre=c[:, :2].mean(0), z0=float(c[:, 2].min()), z1=float(c[:, 2].max()),
                         width=float(np.linalg.norm(c[1] - c[0])), height=float(np.ptp(c[:, 2])), depth=0.2))
    out["above_eaves"] = sum(d["above_eaves"] and d["wall"] in (2, 3) for d in truth.spec["openings"])
    try:
        m = reconstruct(cloud, stations=st)
    except Exception as e:  # noqa: BLE001 - the refusal is the result
        out["FAIL"] = str(e)[:150]
        return out
    out["sloped"] = bool(m.stats.get("slopes"))
    out.update(_score(true, _found(m), 0.0))
    out.update(ifc_voids(m))
    return out


def fzk() -> dict:
    return ifc_room("fzk", "7", 0.5)


def summary(lines: list) -> dict:
    from bench_openings_independent import summary as s

    return s(lines)


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "summary":
        print(json.dumps(summary([x for p in items for x in open(p)])))
    elif mode == "fzk":
        print(json.dumps(fzk(), default=float), flush=True)
    else:
        for a in items:
            print(json.dumps(attic(int(a)), default=float), flush=True)
