"""Which side of a plate a member's points lie on: the fit shifted by the plate's thickness.

A face seen from one side only (the top of an angle's leg, the outer wall of a hollow section)
and the face behind it (the leg's underside, the wall's inner face) are parallel, a plate
thickness apart.  Where the station of each point is not known (stations estimated from the
cloud), both faces face *some* station and a rigid fit explains the points on either: the
offset across that face is then locked one plate thickness off with a tiny standard error
(example.ifc 103's angle 7, 9.3 mm for its 9.5 mm legs; an SHS's 6 mm wall).  Here the fit is
compared with the same fit shifted by the thickness across each such face, by what the points
can have been seen on: a face with a line of sight, within its outward hemisphere, that neither
the member's own solid (a hollow section's inner faces are never seen) nor, near the point, a
neighbour's solid at its fit blocks, from any direction (the estimated stations are what locked
the fit).  A candidate that puts a larger share of its points where no line of sight reaches is
ruled out.  Where the shares agree and one reading is the design pose, that one is taken (a
member built as designed is likelier than one moved by exactly a plate thickness across that
plate); between two moved readings the shift is reported as ambiguous (direction times
thickness), not decided.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pcrecon.deviation.extract import nearest_surface
from pcrecon.deviation.member_scene import MemberScene, _fit_of, _member_distance, _scan_to_design, _tree_of
from pcrecon.errors import require

#: matched design normals within ~11 degrees are one face direction (rolled sections have fillets:
#: wider groups mix a leg with the fillet and the heel)
SIDE_NORMAL_COS = 0.98
#: the face behind a seen face: normals opposite within ~25 degrees (tapered flanges, coarse
#: tessellations of rolled profiles)
SIDE_BACK_COS = 0.9
#: the plate behind a seen face is there when this many of its points (or half) find the back
#: face straight behind them (a leg's inner face ends at the fillet: a narrow strip of samples)
SIDE_MIN_BACK = 5
#: a face direction needs this many points to be a seen face that could be on the wrong side
SIDE_MIN_POINTS = 10
#: the opposite direction counts as seen (the plate is seen from both sides, its offset fixed)
#: with this share of the first direction's points
SIDE_OPPOSITE_SHARE = 0.1
#: plates up to this thick are looked for behind a seen face (rolled sections: 3-25 mm walls)
SIDE_MAX_THICKNESS = 0.03
#: a reading wins over the other when it puts this share of the tested points more on its
#: surface and where a line of sight reaches (edge pixels and fillets make a few percent either
#: way, on a correct fit too); within it the two tie
SIDE_MARGIN = 0.05
#: ... and by this many binomial standard deviations of one reading's seen share (p of n tested
#: points: sqrt(p (1 - p) / n)), where that is more: on a member of a few dozen points 5 % is two
#: points, which edge pixels make either way (example.ifc 104's channel column 84: its correct
#: reading 34 of 38 seen, the one a web thickness off 36, 1.2 sigma, was decided for the wrong
#: one; now a tie, declared).  Tuned between that and the smallest correct win on the tuning poses
#: (101's channel column 73, 83 against 78 of 88, 1.9 sigma); above ~150 points the 5 % rules
SIDE_MARGIN_SIGMAS = 1.5
#: a ray starts this far off its point's face, along the face normal, before the member's solid
#: is tested (2 mm noise: the point's own face is not an obstacle)
SIDE_RAY_CLEARANCE = 0.004
#: design samples are looked up this far from a point (they are 2 cm apart: the point-to-plane
#: distance, within the near gate, decides)
SIDE_SAMPLE_REACH = 0.03
#: lines of sight tried per point (evenly over the sphere; those within ~84 degrees of its
#: face normal, ``SIDE_MIN_COS``)
SIDE_DIRECTIONS = 48
SIDE_MIN_COS = 0.1
#: metres along a line of sight within which another member's solid blocks it: a scanner
#: stands at least about this far from what it scans, and a far member (the next floor's
#: beams) only narrows the view a station had, it does not close it
SIDE_NEIGHBOUR_REACH = 1.0
#: metres: a fit (or its shifted twin) this close to the design pose is the member built as
#: designed (members built so fit within 0.5 mm in the protocol; 2 mm is the accuracy asked)
SIDE_AT_DESIGN = 0.002
#: at most this many points (evenly strided, deterministic) are tested per member
SIDE_MAX_POINTS = 300


@dataclass(frozen=True)
class SideCheck:
    """Outcome of the thickness check of one member's fit (design frame, metres).

    ``shift`` (3,) added to the fit's displacement (the other side won; zeros otherwise);
    ``ambiguous`` (w, 3) shifts that explain the points as well as the reported displacement
    (direction times plate thickness): the displacement is known only up to them;
    ``seen`` (candidates,) points explained as seen under the fit and each tried shift.
    """

    shift: np.ndarray
    ambiguous: np.ndarray
    seen: tuple = ()


def _segments_blocked(P: np.ndarray, S: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(n,) whether the segment from ``S`` (n, 3) to ``P`` (n, 3) crosses a triangle of ``tri`` (f, 3, 3)."""
    d = P - S  # Moller-Trumbore with the segment parameter in (0, 1)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(d[:, None, :], e2[None])
    a = np.einsum("fj,nfj->nf", e1, h)
    ok = np.abs(a) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
    s = S[:, None, :] - tri[None, :, 0]
    u = np.einsum("nfj,nfj->nf", s, h) * inv
    qv = np.cross(s, e1[None])
    v = np.einsum("nj,nfj->nf", d, qv) * inv
    t = np.einsum("fj,nfj->nf", e2, qv) * inv
    return (ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)).any(axis=1)


def _neighbour_scene(sc: MemberScene, fits: dict, element: np.ndarray):
    """The solids of the members found in the scan at their fitted poses (scan frame), as one ray-casting scene.

    (scene, centre, owner): ``owner`` (g,) the member of each geometry id.  A member counts with
    a fit and ``SIDE_MIN_POINTS`` points in the final assignment (a member not built has neither:
    it blocks nothing).  Built once per scene and cached.
    """
    key = ("sides", "scene")
    if key not in sc.cache:
        o3d = require("open3d", "pcrecon[deviation]")

        n_el = len(sc.design.elements)
        counts = np.bincount(element[element >= 0], minlength=n_el)
        centre = 0.5 * (sc.scan.min(axis=0) + sc.scan.max(axis=0))
        scene, owner = o3d.t.geometry.RaycastingScene(), []
        for k in sorted(fits):
            el = sc.design.elements[k]
            tri = el.triangles().reshape(-1, 3).astype(np.float64)
            if counts[k] < SIDE_MIN_POINTS or not len(tri):
                continue
            c = el.centroid()
            R, t = _scan_to_design(fits[k], c)
            V = (tri - c - t) @ R + c - centre  # design -> scan frame: R^T (d - c - t) + c
            scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)),
                                o3d.core.Tensor(np.arange(len(V), dtype=np.uint32).reshape(-1, 3)))
            owner.append(k)
        sc.cache[key] = (scene, centre, np.asarray(owner, np.int64))
    return sc.cache[key]


def _blocked_by_others(scene_info, e, P: np.ndarray, U: np.ndarray, reach: float) -> np.ndarray:
    """(n,) whether the ray from ``P`` (n, 3) along ``U`` (n, 3, unit; scan frame) meets another member's solid than ``e`` within ``reach``."""
    o3d = require("open3d", "pcrecon[deviation]")

    scene, centre, owner = scene_info
    if not len(P) or not len(owner):
        return np.zeros(len(P), bool)
    rays = np.concatenate([P - centre, U], axis=1).astype(np.float32)
    hit = scene.list_intersections(o3d.core.Tensor(rays))
    split = hit["ray_splits"].numpy().astype(np.int64)
    ray = np.repeat(np.arange(len(P)), np.diff(split))
    t, g = hit["t_hit"].numpy(), hit["geometry_ids"].numpy().astype(np.int64)
    block = (t > 0) & (t < reach) & (owner[np.minimum(g, len(owner) - 1)] != e)
    out = np.zeros(len(P), bool)
    out[ray[block]] = True
    return out


def _directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (Fibonacci)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (3 - np.sqrt(5)) * k
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _seen(sc: MemberScene, e, fit, q, rows, tri, scene_info) -> tuple[int, int]:
    """(on, seen): points of ``q`` (scan frame) on member ``e``'s surface at ``fit``, and of them on a face some scanner could see.

    A point counts when its matched face looks towards at least one of ``SIDE_DIRECTIONS``
    directions along which neither the member's own solid at ``fit`` (a hollow section's inner
    wall, a leg's underside through the leg) nor, within ``SIDE_NEIGHBOUR_REACH``, another
    member's solid at its fit (the flange of the channel an angle is bolted under) blocks the
    line of sight.  Any direction: the stations are estimated (the guess of each point's
    station, made at the design pose, is what locked the fit; the estimated set can miss the
    high stations that saw the top faces).
    """
    on = _member_distance(sc, e, fit, q, rows) <= sc.near_gate
    if not on.any():
        return 0, 0
    c = sc.design.elements[e].centroid()
    R, t = _scan_to_design(fit, c)
    qd = (q[on] - c) @ R.T + c + t
    sidx = sc.sgroups[e]
    j, h = nearest_surface(_tree_of(sc, e), sc.snrm[sidx], qd, SIDE_SAMPLE_REACH, k=8)
    hit = (j < len(sidx)) & (np.abs(h) <= sc.near_gate)
    qd, m = qd[hit], sc.snrm[sidx][j[hit]]
    reach = 2.0 * float(np.linalg.norm(np.ptp(sc.design.elements[e].vertices, axis=0))) + 0.1
    seen = np.zeros(len(qd), bool)
    # the ray leaves from just off the point's face (noise and grazing rays would cross it)
    start = qd + SIDE_RAY_CLEARANCE * m
    start_scan = (start - c - t) @ R + c  # the same start in the scan frame (neighbours' solids)
    for u in _directions(SIDE_DIRECTIONS):
        test = (m @ u > SIDE_MIN_COS) & ~seen
        if test.any():
            ii = np.flatnonzero(test)
            ii = ii[~_segments_blocked(start[ii], start[ii] + reach * u, tri)]
            us = np.broadcast_to(u @ R, (len(ii), 3))  # the direction in the scan frame
            seen[ii[~_blocked_by_others(scene_info, e, start_scan[ii], us, SIDE_NEIGHBOUR_REACH)]] = True
    return int(np.count_nonzero(on)), int(np.count_nonzero(seen))


def _one_sided_faces(sc: MemberScene, e, fit, q) -> list:
    """[(m, thickness)]: face directions ``m`` the fit puts points on, unseen from the other side, with the plate behind them."""
    c = sc.design.elements[e].centroid()
    R, t = _scan_to_design(fit, c)
    qd = (q - c) @ R.T + c + t
    sidx = sc.sgroups[e]
    j, h = nearest_surface(_tree_of(sc, e), sc.snrm[sidx], qd, SIDE_SAMPLE_REACH, k=8, stations=sc.stations)
    hit = (j < len(sidx)) & (np.abs(h) <= sc.near_gate)
    nrm, xyz = sc.snrm[sidx], sc.sample.xyz[sidx]
    left, out = np.flatnonzero(hit), []
    while len(left) >= SIDE_MIN_POINTS:
        # the face direction most points share, then their mean normal
        nl = nrm[j[left]]
        near = nl @ nl.T > SIDE_NORMAL_COS
        m = nl[near[int(np.argmax(near.sum(axis=1)))]].sum(axis=0)
        m /= max(np.linalg.norm(m), 1e-12)
        same = nl @ m > SIDE_NORMAL_COS
        grp, left = left[same], left[~same]
        if not len(grp):
            break
        if len(grp) < SIDE_MIN_POINTS:
            continue
        if np.count_nonzero(nrm[j[hit]] @ m < -SIDE_NORMAL_COS) >= SIDE_OPPOSITE_SHARE * len(grp):
            continue
        back = np.flatnonzero(nrm @ m < -SIDE_BACK_COS)
        if not len(back):
            continue
        # depth of the opposite face straight behind each matched sample
        dv = xyz[j[grp]][:, None, :] - xyz[back][None]
        depth = dv @ m
        lat = np.einsum("nkj,nkj->nk", dv, dv) - depth ** 2
        ok = (depth > 1e-3) & (depth <= SIDE_MAX_THICKNESS) & (lat <= (1.5 * sc.sample.spacing) ** 2)
        dmin = np.where(ok, depth, np.inf).min(axis=1)
        if np.count_nonzero(np.isfinite(dmin)) >= min(0.5 * len(grp), SIDE_MIN_BACK):
            out.append((m, float(np.median(dmin[np.isfinite(dmin)]))))
    return out


def _whole(fit):
    """``fit`` with its unreported shift along its weak directions in the displacement (where its points are put)."""
    W = fit.weak_directions
    if not len(W):
        return fit
    return replace(fit, displacement=fit.displacement + W.T @ fit.weak_shift, weak_directions=np.zeros((0, 3)),
                   weak_shift=np.zeros(0))


def side_check(sc: MemberScene, e, idx, fit, fits: dict, element: np.ndarray) -> SideCheck:
    """Compare member ``e``'s ``fit`` with its refit from a plate thickness across each one-sided face.

    Only with stations estimated (or given without the station of each point).  ``fits`` the
    members' fits and ``element`` the final assignment (the neighbours' solids); at most
    ``SIDE_MAX_POINTS`` of the member's points ``idx`` are tested and refitted.
    """
    none = SideCheck(np.zeros(3), np.zeros((0, 3)))
    if fit is None or sc.stations is None or len(idx) < SIDE_MIN_POINTS or (
            sc.origin is not None and not sc.stations_estimated):
        return none  # a station given per point decides the side already (front_facing)
    # the estimated stations are what locked the fit: no reading is judged by them (the other
    # one may face none of them: the high stations that saw a top face were not found)
    sc = replace(sc, origin=None, stations=None)
    W = fit.weak_directions
    rows = idx[:: max(1, int(np.ceil(len(idx) / SIDE_MAX_POINTS)))]
    q = sc.scan[rows]
    el = sc.design.elements[e]
    tri = el.triangles().astype(np.float64)
    faces = _one_sided_faces(sc, e, fit, q)
    if not faces:
        return none
    scene_info = _neighbour_scene(sc, fits, element)
    on0, seen0 = _seen(sc, e, _whole(fit), q, rows, tri, scene_info)
    shift, amb, seen = np.zeros(3), [], [(on0, seen0)]
    for m, th in faces:
        if len(fit.weak_directions) and np.linalg.norm(fit.weak_directions @ m) > 0.7:
            continue  # not measured across this face anyway
        # the fit started a plate thickness across: its points on the plate's other face
        alt = _whole(_fit_of(sc, element, e, rows, start=_whole(fit).displacement + th * m))
        step = alt.displacement - _whole(fit).displacement
        step = step - W.T @ (W @ step)  # in the directions the fit reports
        if float(step @ m) < 0.5 * th:
            continue  # the points pull it back: not a second reading
        on1, seen1 = _seen(sc, e, alt, q, rows, tri, scene_info)
        seen.append((on1, seen1))
        # points explained and seen: more points on the surface, or fewer where no line of
        # sight reaches, both count
        gain, margin = (seen1 - seen0) / len(rows), _margin(seen0 + seen1, 2 * len(rows))
        if gain > margin:
            shift = step  # the other side explains more (a second winner would only tie with it)
        elif gain >= -margin:
            amb.append(step)
    return _at_design(fit, shift, amb, tuple(seen))


def _margin(seen: int, tested: int) -> float:
    """The share of the tested points by which one reading must beat the other: ``SIDE_MARGIN``, or
    ``SIDE_MARGIN_SIGMAS`` binomial standard deviations of one reading's seen share (``seen`` of
    ``tested`` points, both readings pooled) where that is more."""
    n = tested / 2
    p = seen / max(tested, 1)
    return max(SIDE_MARGIN, SIDE_MARGIN_SIGMAS * float(np.sqrt(p * (1 - p) / max(n, 1))))


def _at_design(fit, shift: np.ndarray, amb: list, seen: tuple) -> SideCheck:
    """The tie between the fit and a shift its points cannot decide, settled where one of them is the design pose.

    The points explain both equally; a member built where it was designed (most of them) is the
    likelier reading than a move of exactly a plate thickness across that plate, so a candidate
    within ``SIDE_AT_DESIGN`` of the design wins the tie (the fit when it is there: no ambiguity
    reported; the shift when that is: taken).  Between two moved readings nothing decides: both
    are reported.
    """
    d = fit.displacement + shift
    if amb and np.linalg.norm(d) > SIDE_AT_DESIGN:
        home = [a for a in amb if np.linalg.norm(d + a) <= SIDE_AT_DESIGN]
        if len(home) == 1:
            shift, amb = shift + home[0], []
    elif np.linalg.norm(d) <= SIDE_AT_DESIGN:
        amb = []
    return SideCheck(shift, np.asarray(amb, float).reshape(-1, 3), seen)
