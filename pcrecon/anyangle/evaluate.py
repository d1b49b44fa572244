"""Figures of issue 19 ("How it is measured") of a model against a polygon-room truth.

Corners found / spurious and their RMSE, surface completeness and correctness
at 5 cm (:func:`pcrecon.manhattan.evaluate.surface_scores`), openings
precision/recall with kinds, and the worst wall angle error.
"""

from __future__ import annotations

import numpy as np

#: a model corner within this of a true corner is that corner (metres): well above
#: the 1 cm accuracy asked, well below the shortest wall (40 cm)
CORNER_MATCH = 0.10
#: an opening whose centre lies within this of a true one's (metres) is that opening
OPENING_MATCH = 0.30


def match_points(model: np.ndarray, truth: np.ndarray, tol: float) -> list[tuple[int, int, float]]:
    """Greedy one-to-one nearest pairs (model index, truth index, distance) within ``tol``."""
    if len(model) == 0 or len(truth) == 0:
        return []
    d = np.linalg.norm(np.asarray(model)[:, None, :] - np.asarray(truth)[None, :, :], axis=2)
    pairs, used_m, used_t = [], set(), set()
    for flat in np.argsort(d, axis=None, kind="stable"):
        i, j = divmod(int(flat), d.shape[1])
        if d[i, j] > tol:
            break
        if i in used_m or j in used_t:
            continue
        used_m.add(i)
        used_t.add(j)
        pairs.append((i, j, float(d[i, j])))
    return pairs


def _angle_err(model_deg: np.ndarray, truth_deg: np.ndarray) -> float:
    if len(model_deg) == 0 or len(truth_deg) == 0:
        return float("inf")
    d = np.abs((model_deg[:, None] - truth_deg[None, :] + 90.0) % 180.0 - 90.0)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


#: a model circle whose centre lies within this of a true one's (metres) is that curved wall
ARC_MATCH = 0.5


def _arc_figures(model_arcs: list, truth_arcs) -> dict:
    """Curved walls found / true / spurious, worst radius and centre error of the matched ones."""
    mc = np.array([a["centre_xy_m"] for a in model_arcs], float).reshape(-1, 2)
    tc = np.array([a["centre"] for a in truth_arcs], float).reshape(-1, 2)
    pairs = [(i, j) for i, j, _ in match_points(mc, tc, ARC_MATCH)
             if abs(model_arcs[i]["radius_m"] - truth_arcs[j]["radius"]) < ARC_MATCH]
    return {"arcs_true": len(tc), "arcs_found": len(pairs), "arcs_spurious": len(mc) - len(pairs),
            "radius_err_m": max([abs(model_arcs[i]["radius_m"] - truth_arcs[j]["radius"]) for i, j in pairs],
                                default=0.0),
            "arc_centre_err_m": max([float(np.linalg.norm(mc[i] - tc[j])) for i, j in pairs], default=0.0)}


def compare(model, truth, surface: bool = True, spacing: float = 0.02) -> dict:
    """Issue 19's figures of ``model`` (BuildingModel) against ``truth`` (PolygonTruth), local frame."""
    from pcrecon.manhattan.evaluate import surface_scores

    mc, tc = np.asarray(model.corners), np.asarray(truth.corners)
    pairs = match_points(mc, tc, CORNER_MATCH)
    rmse = float(np.sqrt(np.mean([d ** 2 for *_, d in pairs]))) if pairs else float("inf")
    out = {"corners_true": len(tc), "corners_found": len(pairs), "corners_spurious": len(mc) - len(pairs),
           "corner_rmse_m": rmse}
    if surface:
        s = surface_scores(model.solid, truth.surface_points(spacing), tol=0.05, spacing=spacing)
        out.update(completeness=s["completeness"], correctness=s["correctness"])
    centres = np.array([np.asarray(o.corners).mean(axis=0) for o in model.openings]).reshape(-1, 3)
    tcent = np.array([o["corners"].mean(axis=0) for o in truth.openings]).reshape(-1, 3)
    op = match_points(centres, tcent, OPENING_MATCH)
    good = [(i, j) for i, j, _ in op if model.openings[i].kind == truth.openings[j]["kind"]]
    out["openings_precision"] = len(good) / len(model.openings) if model.openings else float(not truth.openings)
    out["openings_recall"] = len(good) / len(truth.openings) if truth.openings else 1.0
    out["opening_size_err_m"] = max([max(abs(model.openings[i].width - truth.openings[j]["width"]),
                                         abs(model.openings[i].height - truth.openings[j]["height"]))
                                     for i, j in good], default=0.0)
    marcs = (model.stats or {}).get("anyangle", {}).get("curved_walls", [])
    out.update(_arc_figures(marcs, getattr(truth, "arcs", ())))
    arc_faces = {i for a in marcs for i in a["faces"]}
    fa = []
    for f in model.wall_faces:
        if f.id in arc_faces:
            continue  # (facets of a curved wall: no wall direction)
        e = np.asarray(f.corners)[1] - np.asarray(f.corners)[0]
        fa.append(np.rad2deg(np.arctan2(e[1], e[0])) % 180.0)
    out["angle_err_deg"] = _angle_err(np.array(fa), np.asarray(truth.wall_angles_deg))
    return out
