"""Build on rooms nobody here designed (issue 17): generated 'wild' rooms and IFC spaces.

Run:  PYTHONPATH=. .venv/bin/python bench/bench_independent.py wild 100 101 ...   (synth.wild seeds)
      PYTHONPATH=. .venv/bin/python bench/bench_independent.py ifc fzk:2 duplex:A102 ...
One JSON line per room: corners found / recall / precision / RMSE against the truth,
completeness and correctness at 5 cm, openings recall/precision (wild only).
Seeds 100-119 were looked at while tuning; 500-519 are held out.
IFC rooms: one station 1.5 m above the space's floor near its centre, doors and windows not
scanned (left open), a ground plane; truth = the IfcSpace's bounding box (rectangular spaces).
"""
import json
import sys

import numpy as np
from scipy.spatial import cKDTree

from pcrecon.manhattan.evaluate import surface_scores
from pcrecon.manhattan.reconstruct import reconstruct

FILES = {"fzk": "../shared/data/ifc/AC20-FZK-Haus.ifc", "duplex": "../shared/data/ifc/Ifc2x3_Duplex_Architecture.ifc"}


def wild(seed: int) -> dict:
    from pcrecon.synth.wild import scan_wild

    cloud, gt, st = scan_wild(seed)
    out = dict(seed=seed, n=len(cloud.xyz), step=round(st["step_deg"], 2), wall=st["wall_thickness"],
               drop=round(st["ground_drop"], 2), top=round(st["world_top"], 2), true_corners=len(gt.corners))
    try:
        m = reconstruct(cloud)
    except Exception as e:  # noqa: BLE001 - the refusal is the result
        out["FAIL"] = str(e)[:150]
        return out
    r = gt.match_corners(m.corners, tol=0.10)
    s = surface_scores(m.solid, gt.surface_points(0.02), tol=0.05)
    o = gt.match_openings(m.openings, tol=0.10)
    errs = []
    for ti, fj, _ in o["pairs"]:
        tc = np.asarray(gt.openings[ti].corners)
        so = m.stats.get("openings", [{}] * len(m.openings))[fj]
        rd = so.get("reveal_depth")
        errs.append((abs(so.get("width", np.nan) - np.linalg.norm(tc[1] - tc[0])),
                     abs(so.get("height", np.nan) - np.ptp(tc[:, 2])),
                     abs(rd - st["wall_thickness"]) if rd is not None else np.inf))
    e = np.array(errs).reshape(-1, 3)
    out.update(corners=len(m.corners), c_rec=round(r["recall"], 3), c_prec=round(r["precision"], 3),
               rmse=round(r["rmse"], 4), comp=round(s["completeness"], 3), corr=round(s["correctness"], 3),
               o_rec=round(o["recall"], 2), o_prec=round(o["precision"], 2), o_kind_err=o["kind_errors"],
               o_wh_max=round(float(e[:, :2].max()), 3) if len(e) else None,
               o_reveal_max=round(float(e[:, 2].max()), 3) if len(e) else None, faces=len(m.wall_faces))
    return out


def _box_surface(lo, hi, s=0.02):
    pts = []
    for ax in range(3):
        u, w = [a for a in range(3) if a != ax]
        U, W = np.meshgrid(np.arange(lo[u], hi[u], s), np.arange(lo[w], hi[w], s))
        for c in (lo[ax], hi[ax]):
            p = np.zeros((U.size, 3))
            p[:, ax], p[:, u], p[:, w] = c, U.ravel(), W.ravel()
            pts.append(p)
    return np.vstack(pts)


def ifc(key: str, space: str, step: float = 0.5) -> dict:
    from pcrecon.synth.ifcscan import scan_ifc, tessellate_ifc

    t = tessellate_ifc(FILES[key])
    v = dict(t.spaces)[space]
    lo, hi = v.min(0), v.max(0)
    st = np.array([[0.5 * (lo[0] + hi[0]) + 0.3, 0.5 * (lo[1] + hi[1]) - 0.2, lo[2] + 1.5]])
    classes = sorted({c for c in t.classes if not c.startswith(("IfcDoor", "IfcWindow"))})
    cloud, _ = scan_ifc(FILES[key], st, step_deg=step, classes=classes, ground=True)
    lo_l, hi_l = lo - cloud.offset, hi - cloud.offset
    out = dict(ifc=key, space=space, n=len(cloud.xyz), size=(hi - lo).round(2).tolist())
    try:
        m = reconstruct(cloud)
    except Exception as e:  # noqa: BLE001
        out["FAIL"] = str(e)[:160]
        return out
    true = np.array([[x, y, z] for x in (lo_l[0], hi_l[0]) for y in (lo_l[1], hi_l[1]) for z in (lo_l[2], hi_l[2])])
    c = np.asarray(m.corners)
    d_t = cKDTree(c).query(true)[0]
    d_f = cKDTree(true).query(c)[0]
    s = surface_scores(m.solid, _box_surface(lo_l, hi_l), tol=0.05)
    out.update(corners=len(c), recall=float((d_t <= 0.1).mean()), spurious=int((d_f > 0.1).sum()),
               comp=round(s["completeness"], 3), corr=round(s["correctness"], 3), faces=len(m.wall_faces),
               openings=[o.kind for o in m.openings])
    return out


if __name__ == "__main__":
    mode, items = sys.argv[1], sys.argv[2:]
    for a in items:
        print(json.dumps(wild(int(a)) if mode == "wild" else ifc(*a.split(":"))), flush=True)
