"""Junctions of wall drafts: corners, T and X joints closed without gaps or overlaps (issue 18).

Stage 4 of :mod:`pcrecon.building.walls` (see its module doc): wall ends closer than half
the sum of their thicknesses (plus ``join_tol``) meet at one node; at a node two collinear
walls run through and the others stop at their body; with no collinear pair (a corner) the
thicker wall reaches the outer side of the other.  A free end against another wall's side
(a T onto an unsplit wall) stops at its body.  A draft is a dict with ``axis`` (2, 2),
thickness ``t`` and ``band`` (storey); nothing assumes walls along the axes.
"""

from __future__ import annotations

import numpy as np

def _normal(axis: np.ndarray) -> np.ndarray:
    d = axis[1] - axis[0]
    d = d / np.linalg.norm(d)
    return np.array([-d[1], d[0]])


def _hit(p0: np.ndarray, v: np.ndarray, n: np.ndarray, k: float, sin_tol: float):
    """Parameter t of ``p0 + t v`` on the line ``n . x = k``; None when (nearly) parallel."""
    nv = float(n @ v)
    if abs(nv) < sin_tol:
        return None
    return (k - float(n @ p0)) / nv


def _nodes(drafts: list, p: dict) -> list:
    """Groups of wall ends ``[(wall, end)]`` that meet at one junction (single linkage on end distances)."""
    ends = [(w, e) for w in range(len(drafts)) for e in (0, 1)]
    if not ends:
        return []
    from scipy.spatial import cKDTree

    from pcrecon.geometry.graphs import components

    pts = np.array([drafts[w]["axis"][e] for w, e in ends])
    tmax = max(d["t"] for d in drafts)
    links = []
    for a, b in sorted(cKDTree(pts).query_pairs(tmax + p["join_tol"])):
        (wa, ea), (wb, eb) = ends[a], ends[b]
        if wa != wb and drafts[wa]["band"] == drafts[wb]["band"]:
            reach = 0.5 * (drafts[wa]["t"] + drafts[wb]["t"]) + p["join_tol"]
            if np.linalg.norm(drafts[wa]["axis"][ea] - drafts[wb]["axis"][eb]) <= reach:
                links.append((a, b))
    _, label = components(len(ends), np.array(links, dtype=np.int64).reshape(-1, 2))
    groups: dict = {}
    for k, e in enumerate(ends):  # (groups in the order of their first end, as before)
        groups.setdefault(int(label[k]), []).append(e)
    out = []
    for g in groups.values():
        ws = [w for w, _ in g]
        g = [e for e in g if ws.count(e[0]) == 1]  # a wall shorter than the junction is left as it is
        if len(g) >= 2:
            out.append(sorted(g))
    return sorted(out)


def _away(d: dict, e: int) -> np.ndarray:
    """Unit direction from end ``e`` into the wall."""
    v = d["axis"][1 - e] - d["axis"][e]
    return v / np.linalg.norm(v)


def _side_line(d: dict, towards: np.ndarray, sign: float = 1.0) -> tuple:
    """(n, k) of the body side of wall ``d`` facing the point ``towards`` (sign -1: the far side)."""
    n = _normal(d["axis"])
    k0 = float(n @ d["axis"][0])
    side = 1.0 if float(n @ towards) >= k0 else -1.0
    return n, k0 + sign * side * 0.5 * d["t"]


def _through_pair(drafts: list, node: list, p: dict):
    """The two collinear walls running through a node (the thickest such pair), or None."""
    cos_tol = np.cos(p["parallel_angle"])
    best = None
    for a in range(len(node)):
        for b in range(a + 1, len(node)):
            (wa, ea), (wb, eb) = node[a], node[b]
            da, db = drafts[wa], drafts[wb]
            if float(_away(da, ea) @ _away(db, eb)) > -cos_tol:
                continue
            lateral = abs(float(_normal(da["axis"]) @ (db["axis"][eb] - da["axis"][ea])))
            if lateral > 0.5 * (da["t"] + db["t"]):
                continue
            key = (-(da["t"] + db["t"]), a, b)
            if best is None or key < best[0]:
                best = (key, node[a], node[b])
    return None if best is None else best[1:]


def _resolve_node(drafts: list, node: list, p: dict) -> dict:
    """New end points {(wall, end): (2,)} of the walls meeting at one node."""
    sin_tol = np.sin(p["parallel_angle"])
    new: dict = {}
    through = _through_pair(drafts, node, p)
    if through is not None:
        stubs = [x for x in node if x not in through]
        for w, e in through:
            d = drafts[w]
            v, p0 = _away(d, e), d["axis"][e]
            ts = []
            for ws, es in stubs:
                n = _normal(drafts[ws]["axis"])
                t = _hit(p0, v, n, float(n @ drafts[ws]["axis"][0]), sin_tol)
                if t is not None:
                    ts.append(t)
            if not ts:  # two collinear walls meeting end to end: halfway
                other = [x for x in through if x != (w, e)][0]
                ts = [0.5 * float((drafts[other[0]]["axis"][other[1]] - p0) @ v)]
            new[(w, e)] = p0 + float(np.mean(ts)) * v
        for ws, es in stubs:
            d = drafts[ws]
            v, p0 = _away(d, es), d["axis"][es]
            far = d["axis"][1 - es]
            ts = [t for w, _ in through
                  for t in [_hit(p0, v, *_side_line(drafts[w], far), sin_tol)] if t is not None]
            if ts:
                new[(ws, es)] = p0 + max(ts) * v
        return new
    order = sorted(node, key=lambda x: (-drafts[x[0]]["t"], x))
    (wa, ea), rest = order[0], order[1:]
    da = drafts[wa]
    va, pa = _away(da, ea), da["axis"][ea]
    db = drafts[rest[0][0]]
    ta = _hit(pa, va, *_side_line(db, da["axis"][1 - ea], -1.0), sin_tol)
    if ta is not None:
        new[(wa, ea)] = pa + ta * va
    for wb, eb in rest:
        d = drafts[wb]
        v, p0 = _away(d, eb), d["axis"][eb]
        t = _hit(p0, v, *_side_line(da, d["axis"][1 - eb]), sin_tol)
        if t is not None:
            new[(wb, eb)] = p0 + t * v
    return new


def _end_on_body(drafts: list, w: int, e: int, p: dict):
    """The wall whose body a free end ``(w, e)`` stops against (a T onto an unsplit wall), or None."""
    d = drafts[w]
    q = d["axis"][e]
    cos_tol = np.cos(p["parallel_angle"])
    best = None
    for k, o in enumerate(drafts):
        if k == w or o["band"] != d["band"] or abs(float(_away(o, 0) @ _away(d, e))) > cos_tol:
            continue
        u = _away(o, 0)
        s = float((q - o["axis"][0]) @ u)
        if not 0.0 < s < _length(o):
            continue
        lat = abs(float(_normal(o["axis"]) @ (q - o["axis"][0])))
        if lat <= 0.5 * (o["t"] + d["t"]) + p["join_tol"] and (best is None or lat < best[0]):
            best = (lat, k)
    return None if best is None else best[1]


def _length(d: dict) -> float:
    return float(np.linalg.norm(d["axis"][1] - d["axis"][0]))


def join_walls(drafts: list, p: dict) -> list:
    """Drafts with their ends moved so that wall bodies meet at corners, T and X junctions."""
    sin_tol = np.sin(p["parallel_angle"])
    new: dict = {}
    nodes = _nodes(drafts, p)
    for node in nodes:
        new.update(_resolve_node(drafts, node, p))
    joined = {x for node in nodes for x in node}
    for w in range(len(drafts)):
        for e in (0, 1):
            if (w, e) in joined:
                continue
            k = _end_on_body(drafts, w, e, p)
            if k is not None:
                d = drafts[w]
                v, p0 = _away(d, e), d["axis"][e]
                t = _hit(p0, v, *_side_line(drafts[k], d["axis"][1 - e]), sin_tol)
                if t is not None:
                    new[(w, e)] = p0 + t * v
    out = []
    for w, d in enumerate(drafts):
        axis = np.array([new.get((w, e), d["axis"][e]) for e in (0, 1)])
        if float((axis[1] - axis[0]) @ (d["axis"][1] - d["axis"][0])) <= 0:
            continue  # trimmed away (a wall within a junction)
        out.append({**d, "axis": axis})
    return out
