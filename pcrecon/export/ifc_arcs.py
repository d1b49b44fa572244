"""Curved walls in the IFC layout: the facet walls of one arc become one IfcWall on an arc axis.

The any-angle method (:mod:`pcrecon.anyangle.curved`) approximates a curved wall by
plane facets within a few millimetres of its circle, and reports the circle in
``model.stats["anyangle"]["curved_walls"]`` with the ids of its facets.  The layout
first gives every facet a mitred wall like any other face (so the chain joins its
straight neighbours without gaps or overlaps); :func:`merge_arc_walls` then replaces
each run of a circle's facet walls by one :class:`~pcrecon.export.ifc_plans.WallPlan`
whose body is the union of their plan profiles and whose ``arc`` is the room face's
circle (the IfcWall's Axis: an arc, not a polyline).  The facets' space boundaries go
to that wall through ``contained_in``; joins inside the run are dropped, the run's
end joins re-pointed to it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

#: two facet walls of one circle are neighbours when their ends meet within this (metres)
CHAIN_TOL = 0.01
#: metres the facet bodies are grown by for their union (and shrunk after): their mitres
#: meet to ~1e-7 m, so the union would otherwise be several pieces
GLUE = 1e-6


def _plan_polygon(wp) -> np.ndarray:
    prof = np.asarray(wp.profile if wp.profile is not None else
                      [(0, 0), (0, wp.thickness), (wp.length, wp.thickness), (wp.length, 0)], float)
    return wp.origin[:2] + prof[:, :1] * wp.xdir[:2] + prof[:, 1:] * wp.ydir[:2]


def _ends(w) -> tuple[np.ndarray, np.ndarray]:
    """Plan start and end of a wall's room face."""
    return (w.origin[:2] + w.xdir[:2] * w.start_adjust, w.origin[:2] + w.xdir[:2] * (w.length - w.end_adjust))


def _follows(a, b) -> bool:
    return (np.linalg.norm(_ends(a)[1] - _ends(b)[0]) <= CHAIN_TOL and abs(a.height - b.height) < 1e-6
            and abs(a.origin[2] - b.origin[2]) < 1e-6)


def _chain(facets: list) -> list:
    """The facet walls in order along the wall (each one's end the next one's start), from a
    facet no other one leads to (the first by face id on a closed circle)."""
    left = sorted(facets, key=lambda w: w.face_id)
    heads = [w for w in left if not any(_follows(o, w) for o in left if o is not w)]
    out = []
    while left:
        cur = next((h for h in heads if h in left), left[0])
        while cur is not None:
            out.append(cur)
            left.remove(cur)
            cur = next((o for o in left if _follows(cur, o)), None)
    return out


def _runs(chain: list) -> list:
    """Split the ordered facet walls into runs whose consecutive ends meet."""
    runs = [[chain[0]]]
    for a, b in zip(chain, chain[1:]):
        if _follows(a, b):
            runs[-1].append(b)
        else:
            runs.append([b])
    return runs


def _merged(run: list, centre: np.ndarray, radius: float):
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    first, last = run[0], run[-1]
    # (the facets' mitres meet to ~1e-7 m: closed by a micrometre before the union, opened after)
    g = GLUE
    u = unary_union([Polygon(_plan_polygon(w)).buffer(g, join_style=2) for w in run]).buffer(-g, join_style=2)
    u = u.simplify(1e-7)
    if u.geom_type != "Polygon":
        return None
    ring = np.asarray(u.exterior.coords)[:-1]
    o, x, y = first.origin[:2], first.xdir[:2], first.ydir[:2]
    local = lambda p: np.column_stack([(np.asarray(p) - o) @ x, (np.asarray(p) - o) @ y])  # noqa: E731
    prof = local(ring)
    # the axis: the room face's circle from the run's first face start to its last face end
    p0, p1 = _ends(first)[0], _ends(last)[1]
    a0, a1 = (np.arctan2(*(p - centre)[::-1]) for p in (p0, p1))
    da = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
    am = a0 + 0.5 * da
    mid = centre + radius * np.array([np.cos(am), np.sin(am)])
    ends = [centre + radius * np.array([np.cos(a), np.sin(a)]) for a in (a0, a0 + da)]
    axis = local(np.array([ends[0], mid, ends[1]]))
    face_len = float(sum(w.face_length for w in run))
    length = float(abs(da) * radius)
    return replace(first, length=length, face_length=face_len, start_adjust=first.start_adjust,
                   end_adjust=last.end_adjust, profile=tuple(map(tuple, prof)),
                   arc=(tuple(local(centre[None])[0]), float(radius), tuple(map(tuple, axis))))


def merge_arc_walls(model, walls: list, joins: list, contained_in: dict) -> tuple[list, list, dict]:
    """(walls, joins, contained_in) with each curved wall's facet walls merged (see the module doc)."""
    arcs = ((model.stats or {}).get("anyangle") or {}).get("curved_walls") or []
    if not arcs:
        return walls, joins, contained_in
    contained_in = dict(contained_in or {})
    by_face = {w.face_id: w for w in walls}
    remap: dict[int, int] = {}
    for a in arcs:
        c, r = np.asarray(a["centre_xy_m"], float), float(a["radius_m"])
        facets = [by_face[i] for i in a["faces"] if i in by_face]
        if len(facets) < 2:
            continue
        chain = _chain(facets)
        for run in _runs(chain):
            if len(run) < 2:
                continue
            m = _merged(run, c, r)
            if m is None:
                continue
            for w in run[1:]:
                remap[w.face_id] = run[0].face_id
                contained_in[w.face_id] = run[0].face_id
            by_face[run[0].face_id] = m
            for w in run[1:]:
                by_face.pop(w.face_id, None)
    if not remap:
        return walls, joins, contained_in
    out_w = [by_face[w.face_id] for w in walls if w.face_id in by_face]
    out_j, seen = [], {}
    for j in joins:
        e, s = remap.get(j.end_face, j.end_face), remap.get(j.start_face, j.start_face)
        if e == s:
            continue  # (a join inside the run)
        if (e, s) in seen:
            # two facets of a run both meet the same wall (a short end facet beside the last
            # mitred one): one IfcRelConnectsPathElements, the adjusted join's
            k = seen[(e, s)]
            if out_j[k].adjusted == "none" and j.adjusted != "none":
                out_j[k] = replace(j, end_face=e, start_face=s)
            continue
        seen[(e, s)] = len(out_j)
        out_j.append(replace(j, end_face=e, start_face=s))
    return out_w, out_j, contained_in
