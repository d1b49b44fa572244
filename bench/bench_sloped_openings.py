"""Openings in the walls of rooms under sloped ceilings (issue 19): gable, knee-wall and door openings.

Run:  PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py attic 0 1 2 ...
      PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py fzk
      PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py summary out.jsonl ...
      PYTHONPATH=.:bench .venv/bin/python bench/bench_sloped_openings.py building fzk:0.5 300 301 ...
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
* building: the whole-building path (``reconstruct_building`` + the building IFC writer, in memory):
  ``fzk:<step>`` FZK-Haus scanned whole (a station per IfcSpace, as bench_sloped_build's building
  mode) scored on the top storey's openings (truth: the IFC's windows / doors of that storey's
  walls), an attic seed (``openings=True``) as a one-room building.  Each found opening says its
  shape and diameter; the IFC's round voids are counted (a circle profile: IfcArbitraryClosedProfileDef).
  Held out for the building path (helper round26, declared before its first run): attic seeds 320-322.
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


def _building_found(b, storey) -> list:
    # the building's openings in walls of ``storey`` as bench_openings_independent._found rows
    walls = {w.id: w for w in b.walls}
    return [dict(kind=o.kind, centre=np.asarray(o.centre, float), z0=o.sill, z1=o.sill + o.height, width=o.width,
                 height=o.height, reveal=o.depth, shape=getattr(o, "shape", "rectangle"),
                 diameter=getattr(o, "diameter", None))
            for o in b.openings if walls[o.wall].storey == storey]


def building(what: str) -> dict:
    """One whole-building run (see the module doc): true / found openings of its top storey, strict P / R,
    and the round windows found (diameter) and voided in the building IFC."""
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.export.ifc import build_ifc

    if what.startswith("fzk"):
        from bench_slopes import FZK
        from pcrecon.synth.ifcscan import scan_ifc_building

        step = float(what.split(":")[1]) if ":" in what else 1.0
        cloud, _, truth = scan_ifc_building(FZK, step_deg=step)
        st, out = np.asarray(truth.stations), dict(ifc="FZK", step=step)
        top = max(s.index for s in truth.storeys)
        walls = {w.id: w for w in truth.walls}
        true = [dict(kind=o.kind, centre=np.asarray(o.centre, float), z0=o.sill, z1=o.sill + o.height,
                     width=float(o.width), height=float(o.height), depth=float(walls[o.wall].thickness))
                for o in truth.openings if o.wall in walls and walls[o.wall].storey == top]
    else:
        from pcrecon.synth.attic import scan_attic

        cloud, truth, st = scan_attic(int(what), openings=True)
        out = dict(seed=int(what), slopes=truth.spec["slopes"], collar=truth.spec["collar"])
        true = []
        for o in truth.openings:
            c = np.asarray(o.corners, float)
            true.append(dict(kind=o.kind, centre=c[:, :2].mean(0), z0=float(c[:, 2].min()), z1=float(c[:, 2].max()),
                             width=float(np.linalg.norm(c[1] - c[0])), height=float(np.ptp(c[:, 2])), depth=0.2))
    try:
        b = reconstruct_building(cloud, stations=st)
    except Exception as e:  # noqa: BLE001 - the refusal is the result
        return {**out, "FAIL": str(e)[:150]}
    k = max(s.index for s in b.storeys)
    found = _building_found(b, k)
    # (a building opening's centre is on its wall's axis, a room face's half a wall in front of it)
    out.update(_score(true, found, 0.15))
    out["round"] = [round(f["diameter"], 4) for f in found if f["shape"] == "round"]
    out["rectangles"] = [(round(f["width"], 3), round(f["height"], 3)) for f in found if f["shape"] != "round"
                         and f["kind"] == "window"]
    f = build_ifc(b)
    prof = [op.Representation.Representations[0].Items[0].SweptArea for op in f.by_type("IfcOpeningElement")
            if op.Name.startswith("Opening for")]
    out.update(ifc_openings=len(prof), ifc_round_voids=sum(p.is_a("IfcArbitraryClosedProfileDef") for p in prof))
    return out


def summary(lines: list) -> dict:
    from bench_openings_independent import summary as s

    return s(lines)


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "summary":
        print(json.dumps(summary([x for p in items for x in open(p)])))
    elif mode == "fzk":
        print(json.dumps(fzk(), default=float), flush=True)
    elif mode == "building":
        for a in items:
            print(json.dumps(building(a), default=float), flush=True)
    else:
        for a in items:
            print(json.dumps(attic(int(a)), default=float), flush=True)
