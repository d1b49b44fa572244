"""The shared state of :func:`pcrecon.deviation.members.member_deviations` and its per-member queries.

:class:`MemberScene` (design frame, metres) holds the scan, the design samples and their
per-member groups, the scanner positions and the k-d trees built on demand.  The queries on
it: a member's design tree and outline, whether points lie on its faces or on another
member's (:func:`_within_outline`, :func:`_foreign_of`, :func:`_overhang_of`), its rigid fit
(:func:`_fit_of`, the first stage of :func:`~pcrecon.deviation.members.member_deviations`),
and the distance of points to its fitted surface (:func:`_member_distance`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.deviation.extract import front_facing, nearest_surface
from pcrecon.deviation.member_fit import MemberFit, _extent, fit_member
from pcrecon.deviation.member_outline import MemberOutline, member_outline


def _scan_to_design(fit: MemberFit, centroid: np.ndarray, weak: bool = False):
    """(R, t) of the fitted member: design-frame point of a scan point q is R (q - c) + c + t.

    ``weak``: with the fit's unreported shift along its weak directions too.
    """
    from scipy.spatial.transform import Rotation

    Rb = Rotation.from_rotvec(fit.rotation).as_matrix()
    R = Rb.T
    disp = fit.displacement + fit.weak_directions.T @ fit.weak_shift if weak else fit.displacement
    return R, -R @ disp


def _on_faces(q: np.ndarray, xyz: np.ndarray, nrm: np.ndarray, gate: float, offset: float) -> np.ndarray:
    """(n, k) whether points ``q`` (n, 3) lie on the faces of their candidate samples ``xyz``/``nrm`` (n, k, 3).

    Within ``gate`` of the sample's plane and within ``offset`` of it along the plane.
    """
    dv = q[:, None, :] - xyz
    h = np.einsum("nkj,nkj->nk", dv, nrm)
    return (np.abs(h) <= gate) & (np.einsum("nkj,nkj->nk", dv, dv) - h * h <= offset ** 2)


@dataclass(frozen=True, eq=False)
class MemberScene:
    """What the stages of :func:`member_deviations` share (design frame, metres).

    ``scan`` (n, 3) the points, ``sample`` the design samples compared with and ``outline`` all
    of them (also the faces in contact); ``sgroups`` / ``ogroups`` the samples of each element in
    either; ``snrm`` / ``onrm`` their normals (float64); ``pn`` (n, 3) the normal of each point's
    nearest design surface; ``ptree`` a k-d tree of ``scan``; ``origin`` / ``stations`` the scanner
    positions (see :func:`member_deviations`); ``rng`` the seeded generator of the fits' point
    subsets (drawn in element order); ``cache`` the k-d trees and outlines built on demand;
    ``stations_estimated`` the stations (and each point's ``origin``) are guesses, not given.
    """

    scan: np.ndarray
    sample: object
    outline: object
    design: object
    sgroups: list
    ogroups: list
    snrm: np.ndarray
    onrm: np.ndarray
    pn: np.ndarray
    ptree: object
    origin: np.ndarray | None
    stations: np.ndarray | None
    rng: np.random.Generator
    reach: float
    offset: float
    near_gate: float
    view_radius: float
    max_fit_points: int
    cache: dict = field(default_factory=dict)
    stations_estimated: bool = False

    def origin_of(self, rows):
        return None if self.origin is None else self.origin[rows]


def _tree_of(sc: MemberScene, e: int, which: str = "sample"):
    """k-d tree of member ``e``'s design samples (``which``: "sample" or "outline")."""
    key = (which, e)
    if key not in sc.cache:
        from scipy.spatial import cKDTree

        src, groups = (sc.sample, sc.sgroups) if which == "sample" else (sc.outline, sc.ogroups)
        sc.cache[key] = cKDTree(src.xyz[groups[e]])
    return sc.cache[key]


def _outline_of(sc: MemberScene, e: int) -> MemberOutline:
    if ("outline", e, "mesh") not in sc.cache:
        sidx = sc.sgroups[e]
        sc.cache[("outline", e, "mesh")] = member_outline(sc.design.elements[e].triangles(), sc.sample.xyz[sidx],
                                                          sc.snrm[sidx])
    return sc.cache[("outline", e, "mesh")]


def _within_outline(sc: MemberScene, e, q, rows, limit):
    """(len(q),) whether points ``q`` (frame of member ``e``'s design) lie on a face of ``e``.

    The outline test uses every design sample of the member, also those on faces in contact with
    another member (left out of ``sample``): where a flat bar touches a flange, the flange's own
    points near that edge are otherwise "beyond its outline".
    """
    og = sc.ogroups[e]
    if not len(og):
        return np.zeros(len(q), bool)
    j, _ = nearest_surface(_tree_of(sc, e, "outline"), sc.onrm[og], q, sc.reach, k=8, origin=sc.origin_of(rows),
                           stations=sc.stations, max_offset=limit)
    return j < len(og)


def _foreign_of(sc: MemberScene, e, rows):
    """(len(rows),) whether another member's design face explains ``scan[rows]`` too.

    Within ``near_gate`` of the face's plane, within a sample spacing of one of its samples
    and (stations known) facing the point's scanner: the flange of a beam in line with a
    flat bar's underside, next to the bar's edge, lies "beyond the bar's outline" but is no
    evidence that the bar moved.
    """
    ol = sc.outline
    if ("all",) not in sc.cache:
        from scipy.spatial import cKDTree

        sc.cache[("all",)] = cKDTree(ol.xyz)
    q = sc.scan[rows]
    d, i = sc.cache[("all",)].query(q, k=8, distance_upper_bound=max(sc.reach, 2 * ol.spacing))
    ok = np.isfinite(d)
    ic = np.minimum(i, len(ol.xyz) - 1)
    ok &= ol.element[ic] != e
    if sc.origin is not None or sc.stations is not None:
        ok &= front_facing(sc.onrm[ic], q, sc.origin_of(rows), sc.stations)
    ok &= _on_faces(q, ol.xyz[ic], sc.onrm[ic], sc.near_gate, ol.spacing)
    return ok.any(axis=1)


def _overhang_of(sc: MemberScene, fits: dict, e, rows):
    """(len(rows),) whether another member's fit, with its unreported shift along its weak directions, explains ``scan[rows]``.

    A member moved along a direction its fit reports as weak (a beam's axis, its far end
    hidden) still carries the shift the fit found there: its points beyond its design end,
    inside the design of the member it should meet, are its own.  Within ``near_gate`` of a
    face of member k so placed and within ``offset`` of one of its samples along it.
    """
    q0 = sc.scan[rows]
    res = np.zeros(len(rows), bool)
    lo, hi = q0.min(axis=0) - sc.reach, q0.max(axis=0) + sc.reach
    for k in sorted(fits):
        f = fits[k]
        W = f.weak_directions
        if k == e or not len(W) or not len(sc.sgroups[k]) or not np.all(np.isfinite(f.weak_shift)):
            continue
        V = sc.design.elements[k].vertices
        if np.any(V.min(axis=0) > hi) or np.any(V.max(axis=0) < lo):
            continue
        c = sc.design.elements[k].centroid()
        R, t = _scan_to_design(f, c, weak=True)
        q = (q0 - c) @ R.T + c + t
        dd, j = _tree_of(sc, k).query(q, k=8, distance_upper_bound=max(sc.reach, 2 * sc.offset))
        ok = np.isfinite(dd)
        if not ok.any():
            continue
        sid = sc.sgroups[k][np.minimum(j, len(sc.sgroups[k]) - 1)]
        res |= (ok & _on_faces(q, sc.sample.xyz[sid], sc.snrm[sid], sc.near_gate, sc.offset)).any(axis=1)
    return res


def _fit_of(sc: MemberScene, element, e, idx, start: np.ndarray | None = None) -> MemberFit:
    """The rigid fit of member ``e`` on the points ``idx`` (at most ``max_fit_points`` of them).

    ``start`` (3,): the fit refines the member displaced by it (see ``fit_member``).
    """
    el = sc.design.elements[e]
    sidx = sc.sgroups[e]
    pick = idx if len(idx) <= sc.max_fit_points else sc.rng.choice(idx, sc.max_fit_points, replace=False)
    # point-to-surface terms: a point beyond the outline of its design face pulls in the
    # face's plane (see fit_member), unless another member's face explains it
    kw = {"outline": _outline_of(sc, e), "foreign": _foreign_of(sc, e, pick)}
    args = (sc.scan[pick], sc.sample.xyz[sidx], sc.snrm[sidx], el.vertices, el.centroid())
    if start is not None:
        # refined from the start with no facing test: the reading of the points on a plate's
        # other face is one no estimated station may face (the side check of member_sides)
        return fit_member(*args, start=start, **kw)
    if sc.origin is not None or sc.stations is not None:
        return fit_member(*args, origin=sc.origin_of(pick), stations=sc.stations, **kw)
    # no scanner known: the faces seen on the neighbouring members say roughly where it stood
    near = np.asarray(sc.ptree.query_ball_point(el.centroid(), sc.view_radius + 0.5 * _extent(el.vertices)))
    near = near[element[near] != e] if len(near) else near
    view = None
    if len(near) >= 50:
        v = sc.pn[near].mean(axis=0)
        view = v / np.linalg.norm(v) if np.linalg.norm(v) > 0.2 else None
    return fit_member(*args, view=view, **kw)


def _member_distance(sc: MemberScene, e, fit, q, rows, gate: float = 0.03):
    """(len(q),) distance of points ``q`` to member ``e``'s fitted surface (inf: off it or beyond its outline).

    The fitted surface is the whole member, its faces in contact with another member included
    (``outline``): a member moved off a contact shows that face (a channel moved 30 mm sideways
    shows the web strip an angle was bolted to), and without it those points go to the
    neighbour whose design face lies parallel within the gate (the angle, 20 mm "out", or an
    unbuilt angle "scanned").  Where the members still touch nothing is scanned.
    """
    c = sc.design.elements[e].centroid()
    if fit is not None:
        R, t = _scan_to_design(fit, c)
        q = (q - c) @ R.T + c + t
    sidx = sc.ogroups[e]
    _, dpl = nearest_surface(_tree_of(sc, e, "outline"), sc.onrm[sidx], q, gate, k=8, origin=sc.origin_of(rows),
                             stations=sc.stations)
    f = np.isfinite(dpl)
    dpl[f] = np.where(_within_outline(sc, e, q[f], rows[f], sc.offset), dpl[f], np.inf)
    return dpl


def _nearer_another(sc: MemberScene, fits: dict, e, rows, dist) -> np.ndarray:
    """(len(rows),) whether another member's fitted surface is nearer ``scan[rows]`` than ``dist`` (their distance to ``e``'s).

    The members tried are those with a design sample within ``reach`` of a point (each with its
    fit in ``fits``, else at its design position), their distance as in :func:`_member_distance`.
    """
    res = np.zeros(len(rows), bool)
    if not len(rows):
        return res
    ol = sc.outline
    if ("all",) not in sc.cache:
        from scipy.spatial import cKDTree

        sc.cache[("all",)] = cKDTree(ol.xyz)
    q = sc.scan[rows]
    _, i = sc.cache[("all",)].query(q, k=8, distance_upper_bound=sc.reach)
    near = np.unique(ol.element[i[i < len(ol.xyz)]])
    for k in near[near != e]:
        if len(sc.ogroups[k]):
            res |= _member_distance(sc, int(k), fits.get(int(k)), q, rows) < dist
    return res
