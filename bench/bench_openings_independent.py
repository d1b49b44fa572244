"""Openings of `reconstruct` on rooms nobody here designed (issue 17): per opening, against the truth.

Run:  PYTHONPATH=. .venv/bin/python bench/bench_openings_independent.py wild 0 1 2 ...
      PYTHONPATH=. .venv/bin/python bench/bench_openings_independent.py stage 0 1 2 ...  (true walls)
      PYTHONPATH=. .venv/bin/python bench/bench_openings_independent.py ifc fzk:Wohnen duplex:A102 ...
      (``ifc fzk`` / ``ifc duplex`` alone: every space of the model)
      PYTHONPATH=. .venv/bin/python bench/bench_openings_independent.py summary out1.jsonl ...

One JSON line per room: true / found openings, strict precision and recall (the right kind and
width and height within 2 cm), and per true opening its kind, width / height / reveal-depth
errors (m) or why it was not matched ("missed"; a found one farther than MATCH from every true
one is "spurious").

* wild: :func:`pcrecon.synth.wild.scan_wild` (reveal truth = the drawn wall thickness).
  Tuning seeds 0-11 and 100-119; held out 300-309 (run only at the end).
* ifc: a single room simulated from a real architect's model: one station in one IfcSpace
  (:func:`pcrecon.synth.ifcscan.ifc_space_stations`), doors and windows left out (their
  openings are holes), a ground plane; truth = the IfcDoors / IfcWindows of the walls around
  that space (:func:`pcrecon.synth.ifcscan.ifc_building_truth`: width along the wall, sill,
  height, reveal = the host wall's thickness).
"""
from __future__ import annotations

import json
import sys

import numpy as np

FILES = {"fzk": "../shared/data/ifc/AC20-FZK-Haus.ifc", "duplex": "../shared/data/ifc/Ifc2x3_Duplex_Architecture.ifc"}
#: a found opening is compared with the true one whose centre is within this (plan, on the
#: wall's faces) and whose z range it overlaps: loose, so that a door found 12 cm narrow is
#: reported as a width error, not as one missed and one spurious opening
MATCH = 0.35
TOL = 0.02  # m, the width / height / reveal target


def _found(model):
    out = []
    for o, st in zip(model.openings, model.stats.get("openings", [])):
        c = np.asarray(o.corners, float)
        out.append(dict(kind=o.kind, centre=c[:, :2].mean(0), z0=float(c[:, 2].min()), z1=float(c[:, 2].max()),
                        width=st["width"], height=st["height"], reveal=st.get("reveal_depth")))
    return out


def _score(true: list, found: list, wall_tol: float) -> dict:
    """true/found: dicts with kind, centre (2,), z0, z1, width, height, (reveal / depth)."""
    cand = []
    for i, t in enumerate(true):
        for j, f in enumerate(found):
            d = float(np.linalg.norm(t["centre"] - f["centre"]))
            ov = min(t["z1"], f["z1"]) - max(t["z0"], f["z0"])
            if d <= MATCH + wall_tol and ov > 0:
                cand.append((d + abs(t["width"] - f["width"]) + abs(t["height"] - f["height"]), i, j))
    used_t, used_f, rows = set(), set(), []
    for _, i, j in sorted(cand):
        if i in used_t or j in used_f:
            continue
        used_t.add(i)
        used_f.add(j)
        t, f = true[i], found[j]
        rev = None if f["reveal"] is None else round(f["reveal"] - t["depth"], 3)
        rows.append(dict(kind=t["kind"], found_kind=f["kind"], w=round(t["width"], 3),
                         dw=round(f["width"] - t["width"], 3), dh=round(f["height"] - t["height"], 3),
                         depth=round(t["depth"], 3), drev=rev))
    for i, t in enumerate(true):
        if i not in used_t:
            rows.append(dict(kind=t["kind"], missed=True, w=round(t["width"], 3), h=round(t["height"], 3),
                             depth=round(t["depth"], 3)))
    spurious = [dict(kind=f["kind"], width=f["width"], height=f["height"]) for j, f in enumerate(found)
                if j not in used_f]
    good = [r for r in rows if not r.get("missed") and r["found_kind"] == r["kind"]
            and abs(r["dw"]) <= TOL and abs(r["dh"]) <= TOL]
    rev_ok = [r for r in good if r["drev"] is not None and abs(r["drev"]) <= TOL]
    return dict(true=len(true), found=len(found), recall=round(len(good) / len(true), 3) if true else 1.0,
                precision=round(len(good) / len(found), 3) if found else (1.0 if not true else 0.0),
                reveal_ok=f"{len(rev_ok)}/{len(good)}", rows=rows, spurious=spurious)


def _stage(cloud, faces, levels) -> list:
    """The opening stage alone on the TRUE walls (what the stage can do when the outline is right)."""
    from pcrecon.manhattan.openings import detect_openings
    from pcrecon.manhattan.params import resolve
    from pcrecon.manhattan.reconstruct import _measure
    from pcrecon.manhattan.stages import opening_stats

    spacing, noise, far, _ = _measure(cloud.xyz, 0)
    p = resolve({}, spacing, noise, far)
    ops = detect_openings(cloud.xyz, tuple(faces), tuple(levels), {"buffer": p["wall_buffer"]})
    cols = tuple(np.ascontiguousarray(cloud.xyz[:, k]) for k in range(3))
    stats = opening_stats(ops, faces, cols, p)

    from types import SimpleNamespace

    return _found(SimpleNamespace(openings=ops, stats={"openings": stats}))


def wild(seed: int, stage: bool = False) -> dict:
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.wild import scan_wild

    cloud, gt, st = scan_wild(seed)
    out = dict(seed=seed, n=len(cloud.xyz), step=round(st["step_deg"], 2), wall=st["wall_thickness"])
    true = []
    for o in gt.openings:
        c = np.asarray(o.corners, float)
        true.append(dict(kind=o.kind, centre=c[:, :2].mean(0), z0=float(c[:, 2].min()), z1=float(c[:, 2].max()),
                         width=float(np.linalg.norm(c[1] - c[0])), height=float(np.ptp(c[:, 2])),
                         depth=st["wall_thickness"]))
    if stage:
        out.update(_score(true, _stage(cloud, gt.wall_faces, gt.levels), 0.0))
        return out
    try:
        m = reconstruct(cloud)
    except Exception as e:  # noqa: BLE001 - the refusal is the result
        out["FAIL"] = str(e)[:150]
        return out
    out.update(_score(true, _found(m), 0.0))
    return out


def space_scan(key: str, space: str, step: float = 0.3):
    """The survey of one IfcSpace of model ``key``: ``(out, cloud, truth, room id)``.

    One station per IfcSpace, ``step`` degrees, doors and windows left out, a ground
    plane; ``out`` starts the result row; ``cloud`` is None (and ``out["FAIL"]`` set)
    when the space has no station.
    """
    from pcrecon.synth.ifcscan import _ifc_spaces, _open, _survey_classes, ifc_building_truth, ifc_space_stations, scan_ifc

    path = FILES[key]
    stations, guids = ifc_space_stations(path)
    names = {r.name: r.id for r in ifc_building_truth(path, np.zeros((0, 3)), np.zeros(3)).rooms}
    guid = [sp.guid for sp in _ifc_spaces(_open(path)) if sp.name == space][0]
    st = stations[[g == guid for g in guids]][:1]
    out = dict(ifc=key, space=space)
    if not len(st):
        out["FAIL"] = "no station"
        return out, None, None, names[space]
    cloud, _ = scan_ifc(path, st, step_deg=step, classes=_survey_classes(path), ground=True)
    return out, cloud, ifc_building_truth(path, st, cloud.offset), names[space]


def ifc_room(key: str, space: str, step: float = 0.3) -> dict:
    from pcrecon.manhattan.reconstruct import reconstruct

    out, cloud, truth, rid = space_scan(key, space, step)
    if cloud is None:
        return out
    room = truth.rooms[rid]
    out.update(n=len(cloud.xyz), floor=round(room.floor, 2), ceiling=round(room.ceiling, 2))
    walls = {w.id: w for w in truth.walls}
    true = []
    for o in truth.openings:
        if rid not in o.rooms:
            continue
        w = walls[o.wall]
        z0 = max(o.sill, room.floor)
        z1 = min(o.sill + o.height, room.ceiling)
        if z1 - z0 < 0.25:
            continue  # (a window of the storey above / below in a wall that spans both)
        true.append(dict(kind=o.kind, centre=np.asarray(o.centre, float), z0=z0, z1=z1, width=float(o.width),
                         height=z1 - z0, depth=float(w.thickness)))
    try:
        m = reconstruct(cloud)
    except Exception as e:  # noqa: BLE001
        out["FAIL"] = str(e)[:160]
        return out
    found = _found(m)
    # the found opening lies on the room-side face, half a wall from the truth's axis
    tol = max((t["depth"] for t in true), default=0.0) / 2
    out.update(_score(true, found, tol))
    return out


def ifc_spaces(key: str) -> list:
    from pcrecon.synth.ifcscan import ifc_building_truth

    t = ifc_building_truth(FILES[key], np.zeros((0, 3)), np.zeros(3))
    return [r.name for r in t.rooms]


def summary(lines: list) -> dict:
    """Totals over rooms (JSON lines of this script): strict P / R, errors of the matched ones."""
    rows = [json.loads(x) for x in lines if x.strip()]
    ok = [r for r in rows if "FAIL" not in r]
    t = sum(r["true"] for r in ok)
    f = sum(r["found"] for r in ok)
    g = sum(round(r["recall"] * r["true"]) for r in ok)
    m = [x for r in ok for x in r["rows"] if not x.get("missed") and x["found_kind"] == x["kind"]]
    dw = np.abs([x["dw"] for x in m]) if m else np.zeros(0)
    dh = np.abs([x["dh"] for x in m]) if m else np.zeros(0)
    dr = np.array([abs(x["drev"]) for x in m if x["drev"] is not None])
    doors = np.array([x["dw"] for x in m if x["kind"] == "door"])
    return dict(rooms=len(rows), refused=len(rows) - len(ok), true=t, found=f, strict=g,
                precision=round(g / f, 3) if f else None, recall=round(g / t, 3) if t else None,
                matched=len(m), missed=sum(1 for r in ok for x in r["rows"] if x.get("missed")),
                spurious=sum(len(r["spurious"]) for r in ok),
                wh_within_2cm=int(np.sum((dw <= TOL) & (dh <= TOL))),
                reveal_within_2cm=f"{int(np.sum(dr <= TOL))}/{len(dr)} (None: {len(m) - len(dr)})",
                reveal_median=round(float(np.median(dr)), 3) if len(dr) else None,
                door_dw=[round(float(v), 3) for v in sorted(doors)])


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "summary":
        for a in items:
            print(a, json.dumps(summary(open(a).read().splitlines())))
        sys.exit(0)
    for a in items:
        if mode in ("wild", "stage"):
            print(json.dumps(wild(int(a), stage=mode == "stage")), flush=True)
        else:
            key, _, sp = a.partition(":")
            for name in ([sp] if sp else ifc_spaces(key)):
                print(json.dumps(ifc_room(key, name)), flush=True)
