"""Walls of the IFC layout (:func:`pcrecon.export.ifc_layout.plan_layout`): thickness, joins, boxes.

Each wall face gets a wall of the given thickness outside it (half the gap where two faces of
the room face each other closer); walls meeting at a corner are extended (convex) or shortened
(concave) by the partner's thickness, or mitred when they meet at another angle than 90
degrees; a wall whose box lies inside another's is left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import IfcError
from pcrecon.export.ifc_plans import Join, WallPlan
from pcrecon.geometry.polygons import line_meet


#: walls whose directions are closer than this (|cos|) continue each other: no corner, no mitre (2.6 degrees)
MITRE_MAX_COS = 0.999
#: a mitre's outer point farther than this many wall thicknesses from the room corner (an acute
#: angle) is not drawn: the join is "none" (as the multi-room layout's MITRE_LIMIT)
MITRE_LIMIT = 4.0


def _covers(interval, others, tol) -> bool:
    """True when the union of ``others`` (list of (lo, hi)) covers ``interval``."""
    lo, hi = interval
    reach = lo
    for a, b in sorted(others):
        if a > reach + tol:
            break
        reach = max(reach, b)
    return reach >= hi - tol


@dataclass(frozen=True, eq=False)
class _CornerPairs:
    # walls meeting at their ends: all pairs at once
    ends: dict  # wall -> walls starting where it ends (perpendicular, overlapping in height)
    starts: dict  # wall -> walls ending where it starts
    X: np.ndarray  # (w, 3) wall directions
    E: np.ndarray  # (w, 2) plan points where the walls end
    near: np.ndarray  # (w, w) end of a at start of b
    perpendicular: np.ndarray
    overlap: np.ndarray  # in height


def _thicknesses(frames, wall_ids, t, tol) -> dict:
    """Wall id -> thickness: thin partitions and columns between two parts of the room.

    Two wall faces facing each other closer than twice the thickness enclose a thin solid
    element; each wall takes half of the gap so that neither enters the room on the other side."""
    thick = {i: t for i in wall_ids}
    for i in wall_ids:
        si, xi, yi, li, zbi, zti = frames[i]
        for j in wall_ids:
            sj, xj, yj, lj, zbj, ztj = frames[j]
            if j == i or float(yi @ yj) > -0.999:
                continue
            d = float((sj - si) @ yi)
            if not (tol < d < 2.0 * t - tol):
                continue
            uj = sorted((float((sj - si) @ xi), float((sj + xj * lj - si) @ xi)))
            if min(li, uj[1]) - max(0.0, uj[0]) <= tol or min(zti, ztj) - max(zbi, zbj) <= tol:
                continue
            thick[i] = min(thick[i], 0.5 * d)
    return thick


def _corner_pairs(frames, wall_ids, tol, join_tol) -> _CornerPairs:
    # wall -> walls starting where it ends (perpendicular, overlapping in height); all pairs at once
    ends: dict[int, list[int]] = {i: [] for i in wall_ids}
    X = E = near = perpendicular = overlap = None
    if wall_ids:
        S = np.array([frames[i][0][:2] for i in wall_ids])
        X = np.array([frames[i][1] for i in wall_ids])
        E = S + X[:, :2] * np.array([frames[i][3] for i in wall_ids])[:, None]
        ZB = np.array([frames[i][4] for i in wall_ids])
        ZT = np.array([frames[i][5] for i in wall_ids])
        near = np.linalg.norm(E[:, None, :] - S[None, :, :], axis=2) <= join_tol
        perpendicular = np.abs(X @ X.T) <= 0.1  # not a coplanar continuation nor opposite
        overlap = np.minimum(ZT[:, None], ZT[None, :]) - np.maximum(ZB[:, None], ZB[None, :]) > tol
        np.fill_diagonal(near, False)
        for a, b in zip(*np.nonzero(near & perpendicular & overlap)):
            ends[wall_ids[a]].append(wall_ids[b])
    starts: dict[int, list[int]] = {j: [] for j in wall_ids}
    for i in wall_ids:
        for j in ends[i]:
            starts[j].append(i)
    return _CornerPairs(ends, starts, X, E, near, perpendicular, overlap)


def _corner_joins(frames, wall_ids, thick, pairs: _CornerPairs, tol, min_length) -> tuple[dict, list]:
    """Right-angled corner joins: (wall -> [start, end] adjustment, joins).

    Convex corners first (extensions never fail), then concave ones: the wall that ends at the
    corner is shortened unless that would use up its length (a jog shorter than the wall
    thickness, common in real reconstructions), in which case its partner is."""
    ends, starts = pairs.ends, pairs.starts
    adjust = {i: [0.0, 0.0] for i in wall_ids}  # [start, end]
    joins = []
    done_start: set[int] = set()
    done_end: set[int] = set()

    def zr(w):
        return frames[w][4], frames[w][5]

    def remaining(w, delta):
        return frames[w][3] + adjust[w][0] + adjust[w][1] + delta

    corners = []
    for i in wall_ids:
        if ends[i]:
            # convex when the partner runs into the room side of wall i (against its ydir)
            kind = "convex" if float(frames[ends[i][0]][1] @ frames[i][2]) < 0 else "concave"
            corners.append((kind != "convex", wall_ids.index(i), i, kind))

    def step(partners, kind):
        # the corner square is as deep as the partners' walls are thick
        th = [thick[p] for p in partners]
        return max(th) if kind == "convex" else -min(th)

    for _, _, i, kind in sorted(corners):
        if i in done_end:
            continue
        delta = step(ends[i], kind)
        if _covers(zr(i), [zr(j) for j in ends[i]], tol) and remaining(i, delta) >= min_length:
            adjust[i][1] += delta
            done_end.add(i)
            for j in ends[i]:
                joins.append(Join(i, j, kind, "end"))
                done_start.add(j)
            continue
        for j in ends[i]:
            if j in done_start:
                continue
            ks = starts[j]
            delta_j = step(ks, kind)
            if _covers(zr(j), [zr(k) for k in ks], tol) and remaining(j, delta_j) >= min_length:
                adjust[j][0] += delta_j
                done_start.add(j)
                done_end.update(ks)
                for k in ks:
                    joins.append(Join(k, j, kind, "start"))
            else:
                joins.append(Join(i, j, kind, "none"))
    return adjust, joins


def _mitres(frames, wall_ids, thick, pairs: _CornerPairs, adjust, joins: list, tol) -> dict:
    """Mitres at corners that are not right angles (issue 19); appends their joins.

    Both walls are cut along the line from the room corner to the point where their outer
    faces meet: the two bodies share that cut, so they neither leave a gap nor overlap.
    (Right-angled corners keep the extend/shorten joins: Manhattan rooms unchanged.)
    Returns wall -> [u of the mitred start's outer corner, of the end's] (from the face start)."""
    outer_end = {i: [None, None] for i in wall_ids}
    if not wall_ids:
        return outer_end
    X, E = pairs.X, pairs.E
    cosines = np.abs(X @ X.T)
    slanted = pairs.near & ~pairs.perpendicular & (cosines < MITRE_MAX_COS) & pairs.overlap
    for a, b in zip(*np.nonzero(slanted)):
        i, j = wall_ids[a], wall_ids[b]
        kind = "convex" if float(frames[j][1] @ frames[i][2]) < 0 else "concave"
        si, xi, yi, li = frames[i][:4]
        sj, xj, yj = frames[j][:3]
        pi, pj = si[:2] + yi[:2] * thick[i], sj[:2] + yj[:2] * thick[j]
        s_i = line_meet(pi, xi[:2], pj, xj[:2])
        mitre_ok = (s_i is not None and abs(frames[i][4] - frames[j][4]) <= tol
                    and abs(frames[i][5] - frames[j][5]) <= tol
                    and outer_end[i][1] is None and outer_end[j][0] is None and adjust[i][1] == 0.0
                    and adjust[j][0] == 0.0)
        if mitre_ok:
            out = pi + s_i * xi[:2]
            s_j = float((out - pj) @ xj[:2])
            mitre_ok = np.linalg.norm(out - E[a]) <= MITRE_LIMIT * max(thick[i], thick[j])
        if not mitre_ok:  # unequal heights, a very acute angle: no join is claimed
            joins.append(Join(i, j, kind, "none"))
            continue
        outer_end[i][1], outer_end[j][0] = s_i, s_j
        joins.append(Join(i, j, kind, "mitre"))
    return outer_end


def _wall_plans(frames, wall_ids, thick, adjust, outer_end, tol) -> list:
    # one WallPlan per wall face, its corner adjustments and mitred profile applied
    walls = []
    for i in wall_ids:
        start, xdir, ydir, length, zb, zt = frames[i]
        a0, a1 = adjust[i]
        total = length + a0 + a1
        if total <= tol:
            raise IfcError(f"wall face {i}: shorter ({length:.3f} m) than the corner joins need; use a thinner wall")
        profile = None
        o0, o1 = outer_end[i]
        if o0 is not None or o1 is not None:
            x_out0 = 0.0 if o0 is None else o0 + a0
            x_out1 = total if o1 is None else o1 + a0
            if x_out1 - x_out0 <= tol:
                raise IfcError(f"wall face {i}: its mitres cross ({length:.3f} m between two concave corners); "
                               "use a thinner wall")
            profile = ((0.0, 0.0), (x_out0, thick[i]), (x_out1, thick[i]), (total, 0.0))
        walls.append(WallPlan(i, start - xdir * a0, xdir, ydir, float(total), float(zt - zb), thick[i], a0, a1,
                              length, profile))
    return walls


def _drop_contained(walls: list, tol: float) -> tuple[list, dict]:
    """Drop walls whose box lies inside another wall's box.

    This happens at a concave corner next to a wall face shorter than the wall thickness (a
    reconstruction artefact): the short wall cannot be shortened, but the partner's body
    already holds all of it, so leaving it out removes the double volume and changes nothing
    else.  Returns the kept walls and {dropped face id: face id of the wall that holds it}.
    """
    unit = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    kept = list(walls)
    contained_in: dict[int, int] = {}
    for a in sorted(walls, key=lambda w: (w.gross_volume, w.face_id)):
        pts = (a.origin + unit[:, :1] * a.length * a.xdir + unit[:, 1:2] * a.thickness * a.ydir
               + unit[:, 2:] * [0.0, 0.0, a.height])
        for b in kept:
            if b is a:
                continue
            q = b.to_wall(pts)
            inside = ((q[:, 0] >= -tol) & (q[:, 0] <= b.length + tol) & (q[:, 1] >= -tol)
                      & (q[:, 1] <= b.thickness + tol) & (q[:, 2] >= -tol) & (q[:, 2] <= b.height + tol))
            if inside.all():
                kept.remove(a)
                contained_in[a.face_id] = b.face_id
                break
    return kept, contained_in
