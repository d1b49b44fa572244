"""Paper baselines of the registration (seed 003, section 2.2), kept for the benchmark.

Not on the product path (:func:`pcrecon.deviation.registration.register` does not use them;
``bench/bench_deviation.py`` compares them with it):

- :func:`coarse_4pcs`: 4-point congruent sets (Aiger et al. 2008): coplanar wide bases drawn
  from the scan, affine-invariant ratios r1, r2, pair distances d1, d2 and the angle between
  the pairs as constraints, the congruent sets searched in the design, every candidate scored by
  the largest common point set (LCP).
- :func:`fine_ndt`: 3D-NDT (Magnusson) with coarse-to-fine cell sizes, each stage starting from
  the previous result; our own vectorised code.
"""

from __future__ import annotations

import time

import numpy as np

from pcrecon.deviation.registration import evaluate, kabsch
from pcrecon.geometry.fitting import apply, se3

# ------------------------------------------------------------------- 4PCS
def _select_base(P: np.ndarray, rng, diam: float, delta: float, tries: int = 200):
    """Four approximately coplanar, widely spread scan points whose diagonals cross."""
    n = len(P)
    for _ in range(tries):
        a = P[rng.integers(n)]
        d = np.linalg.norm(P - a, axis=1)
        far = np.flatnonzero((d > 0.35 * diam) & (d < 0.9 * diam))
        if len(far) < 3:
            continue
        b = P[rng.choice(far)]
        ab = b - a
        # c: far from the line ab
        cand = P[rng.choice(n, size=min(n, 400), replace=False)]
        h = np.linalg.norm(np.cross(cand - a, ab), axis=1) / np.linalg.norm(ab)
        if h.max() < 0.2 * diam:
            continue
        c = cand[np.argmax(h * (rng.random(len(h)) * 0.3 + 0.7))]
        nrm = np.cross(ab, c - a)
        nrm /= np.linalg.norm(nrm)
        # d: near the plane abc, on the other side of line ab... chosen so that ab and cd cross
        off = np.abs((P - a) @ nrm)
        near = np.flatnonzero(off < delta)
        if len(near) < 4:
            continue
        Q = P[near]
        # in-plane 2D coordinates
        e1 = ab / np.linalg.norm(ab)
        e2 = np.cross(nrm, e1)
        A2, B2, C2 = np.zeros(2), np.array([ab @ e1, 0.0]), np.array([(c - a) @ e1, (c - a) @ e2])
        Q2 = np.stack([(Q - a) @ e1, (Q - a) @ e2], axis=1)
        # segment ab (x axis from 0 to |ab|) and segment c-q must cross: c and q on opposite
        # sides of the x axis, and the crossing x inside (0, |ab|) with margins
        opp = np.sign(Q2[:, 1]) == -np.sign(C2[1])
        tq = C2[1] / (C2[1] - Q2[:, 1] + 1e-300)
        xc = C2[0] + tq * (Q2[:, 0] - C2[0])
        r1 = xc / B2[0]
        ok = opp & (r1 > 0.15) & (r1 < 0.85) & (tq > 0.15) & (tq < 0.85)
        if not ok.any():
            continue
        score = np.where(ok, np.linalg.norm(Q2 - C2, axis=1), -1)
        j = int(np.argmax(score))
        dpt = Q[j]
        return np.stack([a, b, c, dpt]), float(r1[j]), float(tq[j])
    return None


def coarse_4pcs(scan: np.ndarray, design: np.ndarray, *, delta: float, n_bases: int = 40,
                sample: int = 400, seed: int = 0, time_limit: float = 30.0,
                max_tilt_deg: float | None = None, target_fitness: float = 0.95,
                max_design: int = 1500, max_pairs: int = 30000) -> tuple[np.ndarray, float]:
    """4-point congruent sets with LCP scoring (seed 003, 2.2 a-d).

    Parameters
    ----------
    scan : (n, 3) down-sampled scan points (the bases are drawn from these)
    design : (m, 3) down-sampled design points (the congruent sets are searched here)
    delta : float, metres: tolerance of distances and of the LCP test (about the voxel size)
    n_bases : number of bases tried (the loop also stops at ``time_limit`` or ``target_fitness``)
    sample : number of scan points used in the LCP score
    max_tilt_deg : optional prior: reject candidates that tilt the vertical by more than this
        (terrestrial scanners are levelled); ``None`` = any rotation

    Returns
    -------
    T : (4, 4) scan -> design, and its LCP fitness on ``sample`` points
    """
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    tree = cKDTree(design)
    diam = float(np.linalg.norm(scan.max(axis=0) - scan.min(axis=0)))
    S = scan[rng.choice(len(scan), size=min(sample, len(scan)), replace=False)]
    S_small = S[:60]
    if len(design) > max_design:
        design = design[rng.choice(len(design), max_design, replace=False)]
    # all design pairs sorted by length: the pairs of a given length d +- eps are then one
    # contiguous slice (the O(n) pair extraction of Super4PCS, here by a sorted index)
    iu, ju = np.triu_indices(len(design), 1)
    plen = np.linalg.norm(design[iu] - design[ju], axis=1)
    o = np.argsort(plen)
    iu, ju, plen = iu[o], ju[o], plen[o]
    eps = delta
    best_T, best_f = np.eye(4), -1.0
    cos_tilt = None if max_tilt_deg is None else np.cos(np.deg2rad(max_tilt_deg))

    def pairs(d):
        a, b = np.searchsorted(plen, [d - eps, d + eps])
        i, j = iu[a:b], ju[a:b]
        if len(i) > max_pairs:  # bound the cost of one base; other bases cover the rest
            k = rng.choice(len(i), max_pairs, replace=False)
            i, j = i[k], j[k]
        return np.concatenate([i, j]), np.concatenate([j, i])  # both directions

    tried = 0
    since = 0  # bases since the last improvement: the LCP saturates once the right pose is found
    for _ in range(n_bases):
        if time.perf_counter() - t0 > time_limit or best_f >= target_fitness:
            break
        if best_f >= 0.5 and since >= 8:
            break
        if best_f < 0.25 and tried >= 10:  # nothing of the scan fits anywhere: give up early
            break
        tried += 1
        since += 1
        base = _select_base(scan, rng, diam, delta)
        if base is None:
            continue
        B, r1, r2 = base
        d1 = np.linalg.norm(B[1] - B[0])
        d2 = np.linalg.norm(B[3] - B[2])
        u1 = (B[1] - B[0]) / d1
        u2 = (B[3] - B[2]) / d2
        cang = float(u1 @ u2)
        i1, j1 = pairs(d1)
        i2, j2 = pairs(d2)
        if not len(i1) or not len(i2):
            continue
        e1 = design[i1] + r1 * (design[j1] - design[i1])
        e2 = design[i2] + r2 * (design[j2] - design[i2])
        m = cKDTree(e1).sparse_distance_matrix(cKDTree(e2), eps, output_type="ndarray")
        if not len(m):
            continue
        p1, p2 = m["i"].astype(np.int64), m["j"].astype(np.int64)
        v1 = design[j1[p1]] - design[i1[p1]]
        v2 = design[j2[p2]] - design[i2[p2]]
        ca = np.einsum("ij,ij->i", v1, v2) / (np.linalg.norm(v1, axis=1) * np.linalg.norm(v2, axis=1))
        ok = np.abs(ca - cang) < 0.1
        p1, p2 = p1[ok], p2[ok]
        if not len(p1):
            continue
        if len(p1) > 20000:
            keep = rng.choice(len(p1), 20000, replace=False)
            p1, p2 = p1[keep], p2[keep]
        quads = np.stack([design[i1[p1]], design[j1[p1]], design[i2[p2]], design[j2[p2]]], axis=1)
        Ts = kabsch(np.broadcast_to(B, quads.shape), quads)
        res = np.linalg.norm(np.einsum("kij,mj->kmi", Ts[:, :3, :3], B) + Ts[:, None, :3, 3] - quads, axis=2)
        good = res.max(axis=1) < 2 * eps
        if cos_tilt is not None:
            good &= Ts[:, 2, 2] > cos_tilt
        Ts = Ts[good]
        if not len(Ts):
            continue
        # staged LCP: a few points for every candidate, all sample points for the best ones
        q = np.einsum("kij,mj->kmi", Ts[:, :3, :3], S_small) + Ts[:, None, :3, 3]
        d, _ = tree.query(q.reshape(-1, 3), distance_upper_bound=delta)
        f_small = np.isfinite(d).reshape(len(Ts), -1).mean(axis=1)
        top = np.argsort(-f_small)[:10]
        for k in top:
            f, _ = evaluate(Ts[k], S, tree, delta)
            if f > best_f + 1e-9:
                if f > best_f + 0.01:
                    since = 0
                best_f, best_T = f, Ts[k]
    return best_T, best_f


# -------------------------------------------------------------------- NDT
def _ndt_cells(tgt: np.ndarray, cs: float, shift: float, min_pts: int, floor_sd: float):
    k = np.floor((tgt + shift) / cs).astype(np.int64)
    k -= k.min(axis=0)
    dims = k.max(axis=0) + 1
    key = (k[:, 0] * dims[1] + k[:, 1]) * dims[2] + k[:, 2]
    uk, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    m = len(uk)
    mu = np.stack([np.bincount(inv, tgt[:, i], m) for i in range(3)], axis=1) / cnt[:, None]
    dx = tgt - mu[inv]
    C = np.empty((m, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            C[:, i, j] = C[:, j, i] = np.bincount(inv, dx[:, i] * dx[:, j], m) / cnt
    w, V = np.linalg.eigh(C)
    # regularise thin (planar / linear) cells as in Magnusson 2009: no eigenvalue below 1 % of the largest
    w = np.maximum(w, np.maximum(0.01 * w[:, 2:3], floor_sd ** 2))
    icov = np.einsum("kij,kj,klj->kil", V, 1.0 / w, V)
    ok = cnt >= min_pts
    origin = np.floor((tgt + shift) / cs).astype(np.int64).min(axis=0)
    return {"keys": uk[ok], "mu": mu[ok], "icov": icov[ok], "dims": dims, "origin": origin, "shift": shift}


def _ndt_lookup(cells, p: np.ndarray, cs: float):
    k = np.floor((p + cells["shift"]) / cs).astype(np.int64) - cells["origin"]
    dims = cells["dims"]
    inside = np.all((k >= 0) & (k < dims), axis=1)
    key = (k[:, 0] * dims[1] + k[:, 1]) * dims[2] + k[:, 2]
    pos = np.searchsorted(cells["keys"], key)
    pos = np.minimum(pos, len(cells["keys"]) - 1)
    hit = inside & (cells["keys"][pos] == key)
    return np.flatnonzero(hit), pos[hit]


def fine_ndt(scan: np.ndarray, design: np.ndarray, T0: np.ndarray, *,
             cell_sizes=(2.0, 1.0, 0.5, 0.25), iterations: int = 30, floor_sd: float = 0.002) -> np.ndarray:
    """3D-NDT point-to-distribution registration, coarse-to-fine cell sizes (seed 003, 2.2 e).

    Every stage models the design as Gaussians in two grids of cells (the second
    shifted by half a cell, as in Biber & Strasser) and maximises the NDT score
    by Gauss-Newton on the weighted Mahalanobis residuals, weight
    ``exp(-m^2 / 2)``; the result of one cell size initialises the next.

    Returns
    -------
    (4, 4) scan -> design
    """
    T = np.asarray(T0, dtype=np.float64).copy()
    for cs in cell_sizes:
        grids = [_ndt_cells(design, cs, s, 5, floor_sd) for s in (0.0, cs / 2)]
        for _ in range(iterations):
            p = apply(T, scan)
            H = np.zeros((6, 6))
            g = np.zeros(6)
            for cells in grids:
                ip, ic = _ndt_lookup(cells, p, cs)
                if not len(ip):
                    continue
                q = p[ip]
                x = q - cells["mu"][ic]
                Ci = cells["icov"][ic]
                Cx = np.einsum("kij,kj->ki", Ci, x)
                m2 = np.einsum("ki,ki->k", x, Cx)
                w = np.exp(-0.5 * m2)
                # J = d x / d(omega, t) = [-[q]x, I]
                J = np.zeros((len(q), 3, 6))
                J[:, 0, 1], J[:, 0, 2] = q[:, 2], -q[:, 1]
                J[:, 1, 0], J[:, 1, 2] = -q[:, 2], q[:, 0]
                J[:, 2, 0], J[:, 2, 1] = q[:, 1], -q[:, 0]
                J[:, :, 3:] = np.eye(3)
                CJ = np.einsum("kij,kjl->kil", Ci, J)
                H += np.einsum("k,kia,kib->ab", w, J, CJ)
                g += np.einsum("k,kia,ki->a", w, J, Cx)
            if not np.any(H):
                break
            delta = -np.linalg.solve(H + 1e-9 * np.eye(6), g)
            T = se3(delta[:3], delta[3:]) @ T
            if np.linalg.norm(delta[:3]) < 1e-7 and np.linalg.norm(delta[3:]) < 1e-6:
                break
    return T
