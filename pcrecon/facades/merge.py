"""The primitives of one chunk joined and grown (called by :func:`pcrecon.facades.recognize.recognize_chunk`).

After the segments are fitted: planes among the points region growing left out
(:func:`vertical_pass`), coplanar (co-cylindrical) neighbours merged (:func:`merge_primitives`),
runs of vertical planes that are facets of one cylinder replaced by it
(:func:`merge_into_cylinders`), and the unsegmented points near a primitive's surface given to
it (:func:`absorb`).  ``fits`` are ``(kind, fit, member indices)`` in the chunk's frame.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.facades.hough import hough_cylinder, hough_plane
from pcrecon.geometry.graphs import components


def _surface_distance(kind: str, fit, P: np.ndarray) -> np.ndarray:
    return np.abs(fit.distance(P))


def merge_primitives(fits, P, N, tol, prm):
    """Union coplanar / co-cylindrical primitives whose points are close to each other."""
    if len(fits) < 2:
        return fits
    from scipy.spatial import cKDTree

    n = len(fits)
    boxes = [(P[m].min(axis=0), P[m].max(axis=0)) for _, _, m in fits]
    trees = {}
    pairs = []
    for a in range(n):
        ka, fa, ma = fits[a]
        for b in range(a + 1, n):
            kb, fb, mb = fits[b]
            if ka != kb:
                continue
            gap = np.maximum(0, np.maximum(boxes[a][0] - boxes[b][1], boxes[b][0] - boxes[a][1]))
            if np.linalg.norm(gap) > 3.0:
                continue
            if ka == "plane":
                if abs(fa.normal @ fb.normal) < np.cos(np.radians(3)):
                    continue
                # each primitive's points close to the other's plane
                if np.median(np.abs(fb.distance(P[ma]))) > tol or \
                        np.median(np.abs(fa.distance(P[mb]))) > tol:
                    continue
            else:
                lim = max(3 * tol, 0.05 * max(fa.radius, fb.radius))
                if abs(fa.radius - fb.radius) > lim or \
                        np.linalg.norm((fa.centre - fb.centre)[:2]) > lim:
                    continue
            # close in space: nearest points within 3 m
            if b not in trees:
                trees[b] = cKDTree(P[mb])
            dd, _ = trees[b].query(P[ma][:: max(1, len(ma) // 500)], k=1)
            if dd.min() <= 3.0:
                pairs.append((a, b))
    # groups in order of their lowest member (components numbers them so)
    _, label = components(n, np.array(pairs, dtype=np.int64).reshape(-1, 2))
    groups: dict[int, list[int]] = {}
    for i, c in enumerate(label.tolist()):
        groups.setdefault(c, []).append(i)
    out = []
    for mem in groups.values():
        if len(mem) == 1:
            out.append(fits[mem[0]])
            continue
        members = np.sort(np.concatenate([fits[i][2] for i in mem]))
        kind = fits[mem[0]][0]  # one kind per group: only primitives of one kind are paired
        # Refit the merged set (a larger support gives a better primitive).
        if kind == "plane":
            fit = hough_plane(P[members], N[members], tol=tol, seed=prm.seed)
            if fit.inliers.mean() < 0.8:
                out.extend(fits[i] for i in mem)
                continue
        else:
            fit = fits[max(mem, key=lambda i: len(fits[i][2]))][1]
        out.append((kind, fit, members))
    return out


def vertical_pass(P, N, fits, tree, tol, prm):
    """Planes among the points region growing left out whose normals are near horizontal.

    Sparse walls (airborne scans hit them at grazing angles) have too few points for
    smooth region growing: their normals are noisy and their curvature high.  Here the
    left-over points with near-horizontal normals are clustered by proximity alone and
    planes are extracted from each cluster by repeated Hough transforms (best plane, then
    the best of the rest), so they still reach the facade test.
    """
    used = np.zeros(len(P), bool)
    for _, _, m in fits:
        used[m] = True
    cand = np.flatnonzero(~used & (np.abs(N[:, 2]) < np.sin(np.radians(30))))
    if len(cand) < prm.min_points:
        return []
    from scipy.spatial import cKDTree

    # Proximity graph: k nearest neighbours within max_link (bounded work on dense data).
    kk = min(9, len(cand))
    dd, jj = cKDTree(P[cand]).query(P[cand], k=kk, distance_upper_bound=prm.max_link)
    ii = np.repeat(np.arange(len(cand)), kk)
    ok = np.isfinite(dd.ravel())
    ncomp, lab = components(len(cand), ii[ok], jj.ravel()[ok])
    out = []
    sizes = np.bincount(lab, minlength=ncomp)
    for c in np.argsort(-sizes, kind="stable"):
        if sizes[c] < prm.min_points:
            break
        idx = cand[lab == c]
        for k in range(6):
            if len(idx) < prm.min_points:
                break
            f = hough_plane(P[idx], N[idx], tol=tol, seed=prm.seed + k)
            if f.inliers.sum() < prm.min_points:
                break
            out.append(("plane", f, idx[f.inliers]))
            idx = idx[~f.inliers]
    return out


def _is_vertical(kind, fit, eps):
    if kind == "plane":
        return fit.inclination > np.pi / 2 - eps
    return fit.tilt < eps


def merge_into_cylinders(fits, P, N, tol, prm):
    """Replace chains of vertical facets by one vertical cylinder when it explains them.

    A sparsely sampled curved wall (airborne) grows into narrow segments that each look
    planar; neighbouring vertical facets whose normals turn by 1-40 degrees are grouped
    and the vertical-cylinder Hough transform is run on the group.  The group becomes a
    cylinder when >= 90 % of its points are inliers and the radius is in range; else the
    worst-fitting member is dropped and the rest tried again.
    """
    from scipy.spatial import cKDTree

    vert = [i for i, (k, f, m) in enumerate(fits) if _is_vertical(k, f, prm.vertical_eps)]
    if len(vert) < 2:
        return fits
    trees = {i: cKDTree(P[fits[i][2]]) for i in vert}
    hdir = {}
    for i in vert:
        k, f, m = fits[i]
        if k == "plane":
            n = f.normal[:2] / max(np.linalg.norm(f.normal[:2]), 1e-12)
        else:
            n = None
        hdir[i] = n
    pairs = []  # positions in vert of facets that may belong to one cylinder
    for x in range(len(vert)):
        for y in range(x + 1, len(vert)):
            a, b = vert[x], vert[y]
            if hdir[a] is not None and hdir[b] is not None:
                ang = np.degrees(np.arccos(np.clip(abs(hdir[a] @ hdir[b]), 0, 1)))
                if not 1.0 <= ang <= 40.0:
                    continue
            ma = fits[a][2]
            d, _ = trees[b].query(P[ma[:: max(1, len(ma) // 300)]], k=1)
            if d.min() <= prm.max_link:
                pairs.append((x, y))
    # groups in order of their lowest member, members ascending (components numbers them so)
    _, label = components(len(vert), np.array(pairs, dtype=np.int64).reshape(-1, 2))
    groups: dict[int, list[int]] = {}
    for x, c in enumerate(label.tolist()):
        groups.setdefault(c, []).append(vert[x])
    replaced, new = set(), []
    zaxis = np.array([0, 0, 1.0])
    for mem in groups.values():
        while len(mem) >= 2:
            idx = np.concatenate([fits[i][2] for i in mem])
            try:
                c = hough_cylinder(P[idx], N[idx], tol=tol, axis=zaxis, seed=prm.seed)
            except (InvalidParameter, np.linalg.LinAlgError, ValueError):
                break
            ok_r = prm.min_radius <= c.radius <= prm.max_radius and abs(c.r1 - c.r2) <= 0.1 * c.radius
            if ok_r and c.inliers.mean() >= 0.9:
                replaced.update(mem)
                new.append(("cylinder", c, np.sort(idx[c.inliers])))
                break
            # drop the member worst explained by the cylinder and retry
            frac = [np.abs(c.distance(P[fits[i][2]])).__le__(tol).mean() for i in mem]
            mem.pop(int(np.argmin(frac)))
    if not new:
        return fits
    # Facets left out of a group but lying on a new cylinder join it.
    for i in vert:
        if i in replaced:
            continue
        m = fits[i][2]
        for j, (k, c, cm) in enumerate(new):
            if np.mean(np.abs(c.distance(P[m])) <= 1.5 * tol) >= 0.85 and \
                    cKDTree(P[cm]).query(P[m[:: max(1, len(m) // 100)]], k=1)[0].min() <= prm.max_link:
                new[j] = (k, c, np.union1d(cm, m))
                replaced.add(i)
                break
    return [f for i, f in enumerate(fits) if i not in replaced] + new


def absorb(fits, P, prim, tree, tol, prm, rounds: int = 3, k: int = 8):
    """Grow primitives over unassigned points that lie on their surface.

    Edge points (wall/ground, wall/roof junctions) have blurred normals and high
    curvature, so region growing leaves them out.  Each unassigned point looks at its
    ``k`` nearest assigned neighbours (within ``max_link``), nearest first, and joins the
    first neighbour's primitive whose surface it lies on (within ``tol``).  A few rounds
    let the growth propagate along an edge.
    """
    from scipy.spatial import cKDTree

    for _ in range(rounds):
        free = np.flatnonzero(prim < 0)
        done = np.flatnonzero(prim >= 0)
        if len(free) == 0 or len(done) == 0:
            return
        kk = min(k, len(done))
        dd, jj = cKDTree(P[done]).query(P[free], k=kk, distance_upper_bound=prm.max_link)
        dd, jj = dd.reshape(len(free), kk), jj.reshape(len(free), kk)
        new = np.full(len(free), -1, np.int64)
        for c in range(kk):
            open_ = np.flatnonzero((new < 0) & np.isfinite(dd[:, c]))
            if len(open_) == 0:
                break
            cand = prim[done[jj[open_, c]]]
            for pid in np.unique(cand):
                kind, fit, _ = fits[pid]
                sel = open_[cand == pid]
                sel = sel[_surface_distance(kind, fit, P[free[sel]]) <= tol]
                new[sel] = pid
        hit = new >= 0
        if not hit.any():
            break
        prim[free[hit]] = new[hit]
    # Then vertical primitives reach out to points within max_link of any of their points
    # (sparse walls: the nearest assigned neighbours are often ground or roof points).
    for pid, (kind, fit, _) in enumerate(fits):
        if not _is_vertical(kind, fit, prm.vertical_eps):
            continue
        free = np.flatnonzero(prim < 0)
        members = np.flatnonzero(prim == pid)
        if len(free) == 0:
            return
        if len(members) == 0:
            continue
        Q = P[members]
        lo, hi = Q.min(axis=0) - prm.max_link, Q.max(axis=0) + prm.max_link
        Pf = P[free]
        cand = free[np.all((Pf >= lo) & (Pf <= hi), axis=1)]
        cand = cand[_surface_distance(kind, fit, P[cand]) <= tol] if len(cand) else cand
        if len(cand) == 0:
            continue
        d1, _ = cKDTree(Q).query(P[cand], k=1, distance_upper_bound=prm.max_link)
        prim[cand[np.isfinite(d1)]] = pid
