"""The assignment stages of :func:`pcrecon.deviation.members.member_deviations`.

After the first fits: each point given to the member whose fitted surface explains it
(:func:`_reassign`), the points off it that are clutter left out (:func:`_drop_clutter`), the
members left too few points fitted again on the points no fit explains (:func:`_second_look`,
with the coverage of a member's faces where its fit puts its points, :func:`fitted_coverage`),
and the M3C2 distances measured again on that final assignment (:func:`_final_distances`).
Each is a function of the frozen :class:`~pcrecon.deviation.member_scene.MemberScene`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.deviation.extract import nearest_surface
from pcrecon.deviation.member_scene import (MemberScene, _fit_of, _member_distance, _scan_to_design, _tree_of,
                                            _within_outline)

#: scan neighbours of a point off its member's fitted surface whose PCA normal is its scanned
#: surface's, and the |cosine| to the design face that surface needs to be "parallel" (a bent
#: flange is, to a few degrees; a sheet behind the member, seen past its edges, is not)
CLUTTER_NORMAL_K = 12
CLUTTER_PARALLEL_COS = 0.8


def _reassign(sc: MemberScene, element, fits):
    """Each point to the member whose fitted surface it lies closest to; (element, that distance).

    Candidates come from the design *and* from the as-built (fitted) surfaces: a beam moved by
    30 mm onto a flat bar has its points next to the bar's design faces, and its own design
    samples may not be among their nearest; its fitted faces are.
    """
    from scipy.spatial import cKDTree

    # every face of each member, also those in contact (see _member_distance)
    s, scan = sc.outline, sc.scan
    built = s.xyz.copy()
    for e, f in fits.items():
        c = sc.design.elements[e].centroid()
        R, t = _scan_to_design(f, c)
        built[sc.ogroups[e]] = (s.xyz[sc.ogroups[e]] - c - t) @ R + c
    m = len(s.xyz)
    cands = [element[:, None]]
    for xyz in (s.xyz, built):
        _, ki = cKDTree(xyz).query(scan, k=8, distance_upper_bound=sc.reach)
        cands.append(np.where(ki < m, s.element[np.minimum(ki, m - 1)], -1))
    cand = np.concatenate(cands, axis=1)
    dist = np.full(cand.shape, np.inf)
    for e in np.unique(cand[cand >= 0]):
        rows, cols = np.nonzero(cand == e)
        first = np.unique(rows, return_index=True)[1]
        rows, cols = rows[first], cols[first]
        if len(sc.ogroups[e]):
            dist[rows, cols] = _member_distance(sc, e, fits.get(e), scan[rows], rows)
    best = np.argmin(dist, axis=1)
    # a point on two fitted surfaces to the noise (both within near_gate) goes to the member
    # whose fit more points carry: a member fitted onto a neighbour's points (an angle, or an
    # unbuilt one, whose first fit took the web strip of the channel moved into its place)
    # explains them as well as that neighbour does, whose fit its other points fix
    on = dist <= sc.near_gate
    tie = np.count_nonzero(on, axis=1) >= 2
    if tie.any():
        support = np.array([fits[e].n_used if e in fits else 0 for e in range(len(sc.sgroups))] + [-1])
        sup = np.where(on[tie], support[cand[tie]], -2)
        best[tie] = np.argmax(sup, axis=1)
    dbest = dist[np.arange(len(scan)), best]
    element = np.where(np.isfinite(dbest), cand[np.arange(len(scan)), best], element).astype(np.int64)
    return element, dbest


def took_points(first: np.ndarray, idx: np.ndarray) -> bool:
    """Whether the reassignment took points from a member: more than max(3, 1 %) of its first points are gone.

    Its first fit then saw points of another member (and tilted to take them in); points only
    added were given to it because that fit explains them.
    """
    return len(np.setdiff1d(first, idx)) > max(3, 0.01 * len(idx))


def fitted_coverage(sc: MemberScene, e, idx, fit, radius: float) -> float:
    """Share of member ``e``'s design samples with one of the points ``idx`` within ``radius``, where its fit puts them.

    Measured at the design position, the faces of a member moved by about ``radius`` or more look
    unscanned however many of its points there are (an angle moved 50 mm: 0.25 of its samples
    within 5 cm of its 69 points at the design pose, 0.64 of them once its fit takes them back).
    """
    from scipy.spatial import cKDTree

    sidx = sc.sgroups[e]
    if not len(idx) or not len(sidx):
        return 0.0
    q = sc.scan[idx]
    if fit is not None:
        c = sc.design.elements[e].centroid()
        R, t = _scan_to_design(fit, c)
        q = (q - c) @ R.T + c + t
    return float(np.isfinite(cKDTree(q).query(sc.sample.xyz[sidx], distance_upper_bound=radius)[0]).mean())


def _second_look(sc: MemberScene, element, dbest, fits, first_idx, min_points, min_coverage, radius):
    """(element, fits, first_idx) with the members left too few points refitted on the points no fit explains.

    A member moved into a neighbour's place has most of its points nearer the neighbour's
    design, and its first fit, on the neighbour's points it got instead (the channel's web
    strip an angle was bolted to), is wrong: the reassignment gives those back to the neighbour
    and leaves the member's own points on no fitted surface (example.ifc 103: an angle moved
    50 mm, 61 of its 403 points kept, 173 dropped as clutter, 169 more than ``near_gate`` off the
    channel's fit).  Such a member (fewer than ``min_points`` points, or less than
    ``min_coverage`` of its faces covered) is fitted again, from the start, on its points and
    the points within ``reach`` of its design that no fitted surface explains to the noise
    (farther than ``near_gate`` from it, or dropped).  The points the new fit puts on its
    surface (within ``near_gate``) become its own when there are ``min_points`` of them and they
    cover ``min_coverage`` of its faces where the fit puts them: points sitting consistently at
    an offset are the member.  A member not built gets points lying on its design faces that
    belong to another member (in line with that member's face): they cover a strip of it, not
    its faces (example.ifc 103: 0.09-0.10 against 0.64), and stay with the answer's foreign test.
    """
    free = (element < 0) | ~(dbest <= sc.near_gate)
    element, fits, first_idx = element.copy(), dict(fits), dict(first_idx)
    for e in range(len(sc.sgroups)):
        if not len(sc.ogroups[e]):
            continue
        idx = np.flatnonzero(element == e)
        # the first fit holds where the reassignment took (almost) nothing from it (see _member_answer)
        held = None if e in first_idx and took_points(first_idx[e], idx) else fits.get(e)
        if len(idx) >= min_points and fitted_coverage(sc, e, idx, held, radius) >= min_coverage:
            continue
        d, _ = _tree_of(sc, e, "outline").query(sc.scan, distance_upper_bound=sc.reach)
        cand = np.union1d(idx, np.flatnonzero(np.isfinite(d) & free))
        if len(cand) < min_points:
            continue
        fit = _fit_of(sc, element, e, cand)
        on = cand[_member_distance(sc, e, fit, sc.scan[cand], cand) <= sc.near_gate]
        if len(on) < min_points or fitted_coverage(sc, e, on, fit, radius) < min_coverage:
            continue
        element[on] = e
        free[on] = False
        fits[e], first_idx[e] = fit, on
    return element, fits, first_idx


def _drop_clutter(sc: MemberScene, element, dbest, fits):
    """``element`` with -1 for the points off their member's fitted surface that are clutter.

    A point on its member's fitted surface (within ``near_gate``, three noise sigmas) is that
    member's.  One farther off (up to the 3 cm gate), or that no fitted surface explains (it
    keeps its first member), is either the member bending away from its rigid fit or clutter
    beside it (a sheet 15 mm behind a beam, seen past the beam's edges, is "2 cm under the beam's
    bottom face").  It stays only if it lies well within the member's outline (half the offset:
    on a face a point is within a spacing of a sample, so about half of a bent member's far
    points stay) and the scanned surface there is parallel to the face (a bent flange is, to a
    few degrees; the sheet is not).
    """
    from pcrecon.geometry.neighbourhoods import neighbourhood_pca

    check = np.flatnonzero((element >= 0) & ~(dbest <= sc.near_gate))
    ok_all = np.zeros(len(check), bool)
    for e in np.unique(element[check]):
        sel = element[check] == e
        r = check[sel]
        sg = sc.sgroups[e]
        if not len(sg):
            continue
        q = sc.scan[r]
        if e in fits:
            c = sc.design.elements[e].centroid()
            R, t = _scan_to_design(fits[e], c)
            q = (q - c) @ R.T + c + t
        j, _ = nearest_surface(_tree_of(sc, e), sc.snrm[sg], q, sc.reach, k=8, origin=sc.origin_of(r),
                               stations=sc.stations)
        ok = j < len(sg)
        ok[ok] &= _within_outline(sc, e, q[ok], r[ok], 0.5 * sc.offset)
        if ok.any():
            # the scanned surface's normal: PCA of each point's 12 nearest scan points
            _, nb = sc.ptree.query(sc.scan[r[ok]], k=min(CLUTTER_NORMAL_K, len(sc.scan)))
            nrm = neighbourhood_pca(sc.scan, np.atleast_2d(nb))[1][:, :, 0]
            ok[ok] &= np.abs(np.einsum("ij,ij->i", nrm, sc.snrm[sg[j[ok]]])) >= CLUTTER_PARALLEL_COS
        ok_all[sel] = ok
    element = element.copy()
    element[check[~ok_all]] = -1
    return element


def _final_distances(sc: MemberScene, groups, si, distance):
    """M3C2 on the final assignment: (distance (n,), element of the face each was measured on (n,)).

    Each point is compared with the design face of the member it now belongs to.  Measured on
    the nearest-design labels instead, the points of a beam moved onto a flat bar count as the
    bar's (they are nearer its design face) and make the bar look 20 mm out.  Points of no member
    (clutter) are compared with nothing and sit in no member's cylinders.
    """
    m = len(sc.sample.xyz)
    si = si.copy()
    for e, idx in enumerate(groups):
        sidx = sc.sgroups[e]
        if not len(idx) or not len(sidx):
            continue
        j, _ = nearest_surface(_tree_of(sc, e), sc.snrm[sidx], sc.scan[idx], sc.reach, k=8,
                               origin=sc.origin_of(idx), stations=sc.stations)
        si[idx] = np.where(j < len(sidx), sidx[np.minimum(j, len(sidx) - 1)], m)
    distance = np.asarray(distance(si), dtype=np.float64)
    return distance, np.where(si < m, sc.sample.element[np.minimum(si, m - 1)], -1)
