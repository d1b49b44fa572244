"""Plan outline of `reconstruct` on IFC single rooms against the IfcSpace (issue 17).

Run:  PYTHONPATH=. .venv/bin/python bench/bench_space_outlines.py duplex:all fzk:all > s.jsonl   (or duplex:A201 ...)

The room is simulated as in ``bench_openings_independent.py ifc`` (``space_scan``: one station
per IfcSpace, 0.3 deg, doors and windows left out, a ground plane).  Per space, in plan: the
IfcSpace footprint's corners matched by a model corner within 10 cm (``within`` of
``true_corners``), model corners farther than 10 cm from every true one (``spurious``), their
RMSE (a missed corner counts 1 m), the footprint's edges and the model's wall faces sampled
every 2 cm and compared at 5 cm (``comp`` / ``corr``), the floor's error against the
IfcSpace's, and the wall faces behind / in front of the model's wall surfaces by > 2 cm
(``bench_face_offsets.face_offsets``); refused: the message.  (The IfcSpace's top is the slab
above where a suspended ceiling hangs lower: the ceiling is listed, not scored.)
"""
from __future__ import annotations

import json
import sys

import numpy as np
from scipy.spatial import cKDTree

from bench_face_offsets import face_offsets, space_model
from bench_openings_independent import ifc_spaces


def _samples(segs, s=0.02):
    out = [a + np.linspace(0, 1, max(2, int(np.ceil(np.linalg.norm(b - a) / s)) + 1))[:, None] * (b - a) for a, b in segs]
    return np.vstack(out) if out else np.zeros((0, 2))


def space(key: str, name: str) -> dict:
    out, m, truth, rid = space_model(key, name, 0.3, chars=200)
    if m is None:
        return out
    room = truth.rooms[rid]
    fp = np.asarray(room.footprint, float)
    found = np.unique(np.round(np.asarray(m.corners)[:, :2], 3), axis=0)
    d_true = cKDTree(found).query(fp)[0]
    d_found = cKDTree(fp).query(found)[0]
    ts = _samples([(fp[i], fp[(i + 1) % len(fp)]) for i in range(len(fp))])
    ms = _samples([(np.asarray(f.corners)[0, :2], np.asarray(f.corners)[1, :2]) for f in m.wall_faces])
    offs = [f["offset"] for f in face_offsets(m, truth, rid)]
    out.update(true_corners=len(fp), corners=len(found), within=int((d_true <= 0.1).sum()),
               spurious=int((d_found > 0.1).sum()), rmse=round(float(np.sqrt(np.mean(np.minimum(d_true, 1.0) ** 2))), 4),
               comp=round(float((cKDTree(ms).query(ts)[0] <= 0.05).mean()), 3),
               corr=round(float((cKDTree(ts).query(ms)[0] <= 0.05).mean()), 3),
               floor_err=round(min(lv.elevation for lv in m.levels) - room.floor, 3),
               ceiling=round(max(lv.elevation for lv in m.levels), 3), ifc_top=round(room.ceiling, 3), faces=len(offs),
               behind=[o for o in offs if o is not None and o < -0.02], front=[o for o in offs if o is not None and o > 0.02])
    return out


if __name__ == "__main__":
    for a in sys.argv[1:]:
        key, name = a.split(":")
        for s in (ifc_spaces(key) if name == "all" else [name]):
            print(json.dumps(space(key, s)), flush=True)
