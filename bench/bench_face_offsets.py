"""Wall faces of `reconstruct` on IFC single rooms against the model's wall surfaces (issue 17).

Run:  PYTHONPATH=. .venv/bin/python bench/bench_face_offsets.py duplex > d.jsonl   (or fzk, or duplex:A102 ...)
      PYTHONPATH=. .venv/bin/python bench/bench_face_offsets.py summary d.jsonl

The room is simulated as in ``bench_openings_independent.py ifc`` (one station per IfcSpace,
0.3 deg, doors and windows left out, a ground plane).  Per found wall face: the offset (m) of
its plane from the nearest surface of an IfcWall of that storey facing the same way whose run
overlaps the face (> 0: the face stands in front of the surface, in the room; < 0: behind it,
in or beyond the wall); None when no true wall surface lies within -0.6 .. +1.5 m (a face of a
neighbour's wall the outline took in, or a face too short to compare).
"""
from __future__ import annotations

import json
import sys

import numpy as np

from bench_openings_independent import ifc_spaces, space_scan

LOW, HIGH = -0.6, 1.5  # m, the offsets compared (beyond: another wall's surface)
TOL = 0.02


def _true_surfaces(truth, storey: int) -> list:
    out = []
    for w in truth.walls:
        if w.storey != storey:
            continue
        a = np.asarray(w.axis, float)
        d = a[1] - a[0]
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            continue
        d /= length
        n = np.array([-d[1], d[0]])
        for s in (1.0, -1.0):  # both faces: point on it, outward normal
            out.append((w.id, a[0] + s * n * w.thickness / 2, s * n, d, length, a[0]))
    return out


def face_offsets(model, truth, rid: int) -> list:
    surfaces = _true_surfaces(truth, truth.rooms[rid].storey)
    rows = []
    for f in model.wall_faces:
        c = np.asarray(f.corners, float)
        n = np.asarray(f.normal, float)[:2]
        n /= np.linalg.norm(n)
        p0, p1 = c[0, :2], c[1, :2]
        mid, length = 0.5 * (p0 + p1), float(np.linalg.norm(p1 - p0))
        best = None
        for wid, p, sn, d, wl, a0 in surfaces:
            if np.dot(sn, n) < 0.99:
                continue
            s0, s1 = sorted((np.dot(p0 - a0, d), np.dot(p1 - a0, d)))
            if min(s1, wl) - max(s0, 0.0) < min(0.3, 0.5 * length):
                continue
            off = float(np.dot(mid - p, n))
            if LOW <= off <= HIGH and (best is None or abs(off) < abs(best[0])):
                best = (off, wid)
        rows.append(dict(face=f.id, mid=mid.round(2).tolist(), normal=n.round(2).tolist(), length=round(length, 2),
                         offset=None if best is None else round(best[0], 3), wall=None if best is None else best[1]))
    return rows


def space_model(key: str, space: str, step: float = 0.3, chars: int = 160):
    """``(out, model or None, truth, room id)`` of one IfcSpace's survey (``space_scan``); a
    refusal's message (its first ``chars``) in ``out["FAIL"]``."""
    from pcrecon.manhattan.reconstruct import reconstruct

    out, cloud, truth, rid = space_scan(key, space, step)
    if cloud is None:
        return out, None, truth, rid
    try:
        return out, reconstruct(cloud), truth, rid
    except Exception as e:  # noqa: BLE001 - the refusal is the result
        out["FAIL"] = str(e)[:chars]
        return out, None, truth, rid


def room(key: str, space: str, step: float = 0.3) -> dict:
    out, m, truth, rid = space_model(key, space, step)
    if m is not None:
        out["faces"] = face_offsets(m, truth, rid)
    return out


def summary(lines: list) -> dict:
    rows = [json.loads(x) for x in lines if x.strip()]
    faces = [(r["space"], f) for r in rows if "faces" in r for f in r["faces"]]
    off = [(s, f["face"], f["length"], f["offset"]) for s, f in faces if f["offset"] is not None and abs(f["offset"]) > TOL]
    return dict(rooms=len(rows), refused=sum("FAIL" in r for r in rows), faces=len(faces),
                within_2cm=sum(f["offset"] is not None and abs(f["offset"]) <= TOL for _, f in faces),
                behind=[x for x in off if x[3] < 0], in_front=[x for x in off if x[3] > 0],
                no_true_wall=sum(f["offset"] is None for _, f in faces))


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    if mode == "summary":
        for a in items:
            print(a, json.dumps(summary(open(a).read().splitlines())))
        sys.exit(0)
    for a in [mode] + items:
        key, _, sp = a.partition(":")
        for name in ([sp] if sp else ifc_spaces(key)):
            print(json.dumps(room(key, name)), flush=True)
