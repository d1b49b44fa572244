"""Scan -> design registration without an initial guess (seed 003, section 2.2).

Coarse (no initial guess; any yaw, tilt, 100 m offsets, partial overlap):

- :func:`coarse_4pcs`: the paper's 4-point congruent sets (Aiger et al. 2008):
  coplanar wide bases drawn from the scan, affine-invariant ratios r1, r2,
  pair distances d1, d2 and the angle between the pairs as constraints, the
  congruent sets searched in the design, every candidate scored by the largest
  common point set (LCP).
- :func:`coarse_fpfh_ransac`: FPFH features + RANSAC (Open3D), then LCP-verified.

Fine (from the coarse pose):

- :func:`fine_ndt`: 3D-NDT (Magnusson) with coarse-to-fine cell sizes, each stage
  starting from the previous result, as in the paper; our own vectorised code.
- :func:`fine_icp`: point-to-plane ICP against the design's exact normals, with
  shrinking correspondence distances and a Tukey kernel (Open3D); ``"gicp"`` uses
  Open3D's generalized ICP instead.

:func:`register` runs prepare -> coarse -> fine and returns a :class:`Registration`.
Everything works on centred copies (the clouds may be 100 m or 500 km away from
the origin) and returns a float64 4x4 scan->design transform.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter, ReconstructionError


@dataclass(frozen=True)
class Registration:
    """Result of :func:`register`.

    Attributes
    ----------
    transform : (4, 4) float64, maps scan coordinates to the design frame
    fitness : float, fraction of the (down-sampled) scan points within ``threshold`` of the design
    rms : float, metres, RMS distance of those inlier points to the design
    method : str, e.g. ``"fpfh+icp"``
    time : float, seconds (whole registration)
    threshold : float, metres, inlier distance used for fitness/rms
    stages : tuple of dicts (name, time, fitness, rms) per stage
    """

    transform: np.ndarray
    fitness: float
    rms: float
    method: str
    time: float
    threshold: float
    stages: tuple = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {"transform": np.asarray(self.transform).tolist(), "fitness": self.fitness,
                "rms": self.rms, "method": self.method, "time": self.time,
                "threshold": self.threshold, "stages": list(self.stages)}


# ----------------------------------------------------------------- helpers
def apply(T: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (n, 3) points."""
    return np.asarray(xyz) @ T[:3, :3].T + T[:3, 3]


def _se3(w: np.ndarray, t: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-12:
        R = np.eye(3) + K
    else:
        R = np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Batched least-squares rigid transforms.

    Parameters
    ----------
    src, dst : (k, m, 3) or (m, 3) corresponding points

    Returns
    -------
    (k, 4, 4) or (4, 4) transforms with ``dst ~ R src + t``.
    """
    single = src.ndim == 2
    if single:
        src, dst = src[None], dst[None]
    cs, cd = src.mean(axis=1), dst.mean(axis=1)
    H = np.einsum("kmi,kmj->kij", src - cs[:, None], dst - cd[:, None])
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("kji,klj->kil", Vt, U)))
    D = np.tile(np.eye(3), (len(src), 1, 1))
    D[:, 2, 2] = d
    R = np.einsum("kji,kjl,klm->kim", Vt, D, np.transpose(U, (0, 2, 1)))
    T = np.tile(np.eye(4), (len(src), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = cd - np.einsum("kij,kj->ki", R, cs)
    return T[0] if single else T


def _voxel_down(xyz: np.ndarray, size: float) -> np.ndarray:
    from pcrecon.preprocess import voxel_downsample

    cen, _ = voxel_downsample(xyz, size)
    return cen


def evaluate(T: np.ndarray, scan: np.ndarray, tree, threshold: float,
             normals: np.ndarray | None = None) -> tuple[float, float]:
    """LCP fitness and inlier RMS of scan points ``scan`` moved by ``T`` against a design KD-tree.

    With the design ``normals`` the RMS is point-to-plane (the design is sampled
    every few cm, so point-to-point distances mostly measure the sampling).
    """
    q = apply(T, scan)
    d, i = tree.query(q, distance_upper_bound=threshold)
    ok = np.isfinite(d)
    if not ok.any():
        return 0.0, float("inf")
    if normals is not None:
        d = np.abs(np.einsum("ij,ij->i", q[ok] - tree.data[i[ok]], normals[i[ok]]))
    else:
        d = d[ok]
    return float(ok.mean()), float(np.sqrt(np.mean(d ** 2)))


def dominant_plane_mask(xyz: np.ndarray, threshold: float, min_share: float = 0.25,
                        min_fill: float = 0.3, seed: int = 0) -> np.ndarray:
    return _dominant_plane(xyz, threshold, min_share, min_fill, seed)[0]


def _dominant_plane(xyz: np.ndarray, threshold: float, min_share: float = 0.25,
                    min_fill: float = 0.3, seed: int = 0) -> tuple[np.ndarray, float]:
    """Boolean mask of the points of the largest *filled* plane when it holds >= ``min_share`` of them.

    Used on the scan's coarse voxels: a site scan is dominated by the ground (or a
    floor slab) that the steel design does not contain, which would swamp the
    bases of 4PCS and the FPFH matches.  A plane counts only when its points fill
    at least ``min_fill`` of their convex hull (cells of ``threshold``): the
    ground does, a storey of beams at one height does not.  Returns all-False
    when no plane qualifies.
    """
    import open3d as o3d

    none = np.zeros(len(xyz), bool)
    o3d.utility.random.seed(int(seed))
    if len(xyz) < 50:
        return none, 0.0
    model, idx = _o3d_cloud(xyz).segment_plane(threshold, 3, 2000)
    mask = np.zeros(len(xyz), bool)
    mask[np.asarray(idx, dtype=np.int64)] = True
    if mask.mean() < min_share:
        return none, 0.0
    n = np.asarray(model[:3], dtype=np.float64)
    n /= np.linalg.norm(n)
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    from scipy.spatial import ConvexHull

    p = xyz[mask]
    uv = np.stack([p @ u, p @ v], axis=1)
    cells = len(np.unique(np.floor(uv / threshold).astype(np.int64), axis=0))
    try:
        hull = ConvexHull(uv).volume  # area in 2D
    except Exception:  # noqa: BLE001 - degenerate (collinear) inliers: not a filled plane
        return none, 0.0
    fill = min(1.0, cells * threshold ** 2 / max(hull, 1e-12))
    return (mask, fill) if fill >= min_fill else (none, fill)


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


# ------------------------------------------------------------- FPFH+RANSAC
def _o3d_cloud(xyz: np.ndarray, normals: np.ndarray | None = None):
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(xyz, dtype=np.float64)))
    if normals is not None:
        pc.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals, dtype=np.float64))
    return pc


def coarse_fpfh_ransac(scan: np.ndarray, design: np.ndarray, *, voxel: float, seed: int = 0,
                       max_iter: int = 200000, confidence: float = 0.9999) -> np.ndarray:
    """FPFH features + RANSAC on down-sampled clouds (Open3D); returns (4, 4) scan -> design."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    o3d.utility.random.seed(int(seed))
    pcs = []
    for xyz in (scan, design):
        pc = _o3d_cloud(xyz)
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
        f = reg.compute_fpfh_feature(pc, o3d.geometry.KDTreeSearchParamHybrid(radius=6 * voxel, max_nn=100))
        pcs.append((pc, f))
    (ps, fs), (pd, fd) = pcs
    res = reg.registration_ransac_based_on_feature_matching(
        ps, pd, fs, fd, True, 1.5 * voxel, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(1.5 * voxel)],
        reg.RANSACConvergenceCriteria(max_iter, confidence))
    return np.asarray(res.transformation, dtype=np.float64)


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
            T = _se3(delta[:3], delta[3:]) @ T
            if np.linalg.norm(delta[:3]) < 1e-7 and np.linalg.norm(delta[3:]) < 1e-6:
                break
    return T


# -------------------------------------------------------------------- ICP
def fine_icp(scan: np.ndarray, design: np.ndarray, design_normals: np.ndarray, T0: np.ndarray, *,
             distances=(0.5, 0.2, 0.08, 0.03, 0.015), method: str = "icp",
             iterations: int = 40) -> np.ndarray:
    """Point-to-plane ICP (exact design normals) or generalized ICP, shrinking distances.

    Returns
    -------
    (4, 4) scan -> design
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = _o3d_cloud(scan)
    tgt = _o3d_cloud(design, design_normals)
    T = np.asarray(T0, dtype=np.float64).copy()
    if method == "gicp":
        src.estimate_covariances(o3d.geometry.KDTreeSearchParamKNN(20))
        tgt.estimate_covariances(o3d.geometry.KDTreeSearchParamKNN(20))
    for d in distances:
        kernel = reg.TukeyLoss(k=d / 2)
        crit = reg.ICPConvergenceCriteria(1e-6, 1e-6, iterations)
        if method == "gicp":
            r = reg.registration_generalized_icp(src, tgt, d, T, reg.TransformationEstimationForGeneralizedICP(kernel), crit)
        else:
            r = reg.registration_icp(src, tgt, d, T, reg.TransformationEstimationPointToPlane(kernel), crit)
        T = np.asarray(r.transformation, dtype=np.float64)
    return T


def facing_icp(T: np.ndarray, scan: np.ndarray, tree, normals: np.ndarray, origin: np.ndarray | None,
               stations: np.ndarray | None, distances=(0.04, 0.02, 0.01), iterations: int = 10) -> np.ndarray:
    """Point-to-plane ICP in which each point only matches design faces facing its scanner.

    Parameters
    ----------
    T : (4, 4) scan -> design start
    scan : (n, 3) scan points; tree : cKDTree of the design points; normals : (m, 3) their normals
    origin : optional (n, 3) station of each point, scan frame (NaN rows: unknown)
    stations : optional (k, 3) every station, scan frame (for points of unknown station)
    distances : shrinking correspondence distances, metres

    Returns
    -------
    (4, 4) scan -> design
    """
    from pcrecon.deviation.extract import nearest_surface

    T = np.asarray(T, dtype=np.float64).copy()
    for dmax in distances:
        for _ in range(iterations):
            q = apply(T, scan)
            o = None if origin is None else apply(T, origin)
            st = None if stations is None else apply(T, stations)
            i, dpl = nearest_surface(tree, normals, q, dmax, k=8, origin=o, stations=st)
            ok = np.isfinite(dpl)
            if ok.sum() < 30:
                return T
            qo, nn = q[ok], normals[i[ok]]
            r = np.einsum("ij,ij->i", tree.data[i[ok]] - qo, nn)
            c = dmax / 2
            w = np.where(np.abs(r) < c, (1 - (r / c) ** 2) ** 2, 0.0)
            cen = qo.mean(axis=0)
            J = np.concatenate([np.cross(qo - cen, nn), nn], axis=1)
            H = (J * w[:, None]).T @ J
            g = (J * w[:, None]).T @ r
            delta = np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6), g)
            # the rotation is about the points' centroid: conjugate it back to the origin
            C, Ci = np.eye(4), np.eye(4)
            C[:3, 3], Ci[:3, 3] = cen, -cen
            T = C @ _se3(delta[:3], delta[3:]) @ Ci @ T
            if np.abs(delta).max() < 1e-7:
                break
    return T


def member_translations(q: np.ndarray, dq: np.ndarray, nq: np.ndarray, el: np.ndarray,
                        n_elements: int, ridge: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Per-member least-squares translation (point-to-plane) of scan points onto the design.

    Parameters
    ----------
    q : (n, 3) scan points (design frame); dq, nq : (n, 3) nearest design points and normals
    el : (n,) element of each point; n_elements : size of the output
    ridge : damping relative to the largest eigenvalue, so that directions a member does
        not constrain (along a prismatic beam without visible ends) stay near zero

    Returns
    -------
    t : (n_elements, 3) translations moving the points onto the design, metres
    count : (n_elements,) points per member
    """
    r = np.einsum("ij,ij->i", dq - q, nq)
    A = np.zeros((n_elements, 3, 3))
    bvec = np.zeros((n_elements, 3))
    for i in range(3):
        bvec[:, i] = np.bincount(el, nq[:, i] * r, n_elements)
        for j in range(i, 3):
            A[:, i, j] = A[:, j, i] = np.bincount(el, nq[:, i] * nq[:, j], n_elements)
    cnt = np.bincount(el, minlength=n_elements)
    lam = ridge * np.maximum(np.linalg.eigvalsh(A)[:, -1], 1e-12)
    t = np.linalg.solve(A + lam[:, None, None] * np.eye(3), bvec[:, :, None])[:, :, 0]
    t[cnt < 10] = 0.0
    return t, cnt


def member_translations_icp(q: np.ndarray, el: np.ndarray, tree, normals: np.ndarray,
                            n_elements: int, max_dist: float = 0.08, iterations: int = 8,
                            design_element: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Translation-only point-to-plane ICP of every member at once.

    ``el`` assigns the scan points ``q`` to members; in each iteration every
    member's points are shifted by its current translation, matched to the nearest
    design points (of the same member when ``design_element`` is given) and the
    translation is re-estimated by :func:`member_translations`.

    Returns
    -------
    t : (n_elements, 3) metres, count : (n_elements,)
    """
    t = np.zeros((n_elements, 3))
    cnt = np.bincount(el, minlength=n_elements)
    for _ in range(iterations):
        qq = q + t[el]
        d, i = tree.query(qq, distance_upper_bound=max_dist)
        ok = np.isfinite(d)
        if design_element is not None:
            ok[ok] &= design_element[i[ok]] == el[ok]
        if ok.sum() < 10:
            break
        dt, cnt = member_translations(qq[ok], tree.data[i[ok]], normals[i[ok]], el[ok], n_elements)
        t += dt
        if np.abs(dt).max() < 1e-5:
            break
    return t, cnt


def _member_consensus(T, scan, tree, normals, element, threshold,
                      scales=(0.02, 0.01, 0.005, 0.003), inlier: float = 0.004):
    """Rigid correction agreed by the members, and the mask of the points of agreeing members.

    Each member gets a translation-only ICP onto its own design surfaces
    (:func:`member_translations_icp`), i.e. where the current registration leaves it.
    Most members are built where the design says, so a small rigid correction
    ``t_e = omega x c_e + tau`` (``c_e``: member centroid) explains their translations;
    it is fitted by iteratively re-weighted least squares with a Tukey weight per
    member and a shrinking scale (graduated non-convexity), each member counting
    once however many points it has and only in the directions its surfaces
    constrain.  Moved or bent members get zero weight: one heavy moved beam cannot
    outvote many light correct ones, which plain ICP lets it do.

    Returns
    -------
    dT : (4, 4) correction to apply on the left of ``T``
    keep : (n,) bool, points of inlier members within ``threshold`` of the design
    """
    q = apply(T, scan)
    d, i = tree.query(q, distance_upper_bound=threshold)
    ok = np.isfinite(d)
    keep = ok.copy()
    if ok.sum() < 30:
        return np.eye(4), keep
    n_el = int(element.max()) + 1
    qo = q[ok]
    el = element[i[ok]]
    t, cnt = member_translations_icp(qo, el, tree, normals, n_el, design_element=element)
    # per-member direction weights: mean n n^T of the member's points
    nn = normals[i[ok]]
    A = np.zeros((n_el, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            A[:, a, b] = A[:, b, a] = np.bincount(el, nn[:, a] * nn[:, b], n_el)
    has = cnt >= 10
    A[has] /= cnt[has, None, None]
    cen = np.stack([np.bincount(el, qo[:, a], n_el) for a in range(3)], axis=1) / np.maximum(cnt, 1)[:, None]
    ids = np.flatnonzero(has)
    if len(ids) < 4:
        return np.eye(4), keep
    c, Ae, te = cen[ids], A[ids], t[ids]
    M = np.zeros((len(ids), 3, 6))
    M[:, 0, 1], M[:, 0, 2] = c[:, 2], -c[:, 1]
    M[:, 1, 0], M[:, 1, 2] = -c[:, 2], c[:, 0]
    M[:, 2, 0], M[:, 2, 1] = c[:, 1], -c[:, 0]
    M[:, :, 3:] = np.eye(3)
    x = np.zeros(6)
    lmax = np.maximum(np.linalg.eigvalsh(Ae)[:, -1], 1e-12)
    for sc in scales:
        for _ in range(10):
            r = te - np.einsum("kij,j->ki", M, x)
            dist = np.sqrt(np.maximum(np.einsum("ki,kij,kj->k", r, Ae, r), 0) / lmax)
            w = np.where(dist < sc, (1 - (dist / sc) ** 2) ** 2, 0.0)
            if w.sum() < 3:
                break
            MA = np.einsum("kji,kjl->kil", M, Ae)
            H = np.einsum("k,kij,kjl->il", w, MA, M)
            g = np.einsum("k,kij,kj->i", w, MA, te)
            x_new = np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6), g)
            if np.abs(x_new - x).max() < 1e-7:
                x = x_new
                break
            x = x_new
    r = te - np.einsum("kij,j->ki", M, x)
    dist = np.sqrt(np.maximum(np.einsum("ki,kij,kj->k", r, Ae, r), 0) / lmax)
    good = np.zeros(n_el, bool)
    good[ids[dist < inlier]] = True
    keep[np.flatnonzero(ok)[~good[el]]] = False
    return _se3(x[:3], x[3:]), keep


# ---------------------------------------------------------------- workflow
COARSE_METHODS = ("fpfh", "4pcs", "auto")
FINE_METHODS = ("icp", "gicp", "ndt", "ndt+icp")


def _estimated_stations(T: np.ndarray, S: np.ndarray, tree, element: np.ndarray, triangles: list,
                        centre: np.ndarray, seed: int) -> np.ndarray:
    """Scanner stations estimated from the registered scan (centred scan frame, (k, 3))."""
    from pcrecon.deviation.visibility import member_stations

    q = apply(T, S)
    d, i = tree.query(q, distance_upper_bound=0.05)
    el = np.where(np.isfinite(d), element[np.minimum(i, len(element) - 1)], -1)
    # members the (voxel-thinned) scan shows: a few points per member are enough
    st = member_stations(q, el, [t - centre if len(t) else t for t in triangles], 10, seed=seed)
    return apply(np.linalg.inv(T), st) if len(st) else st


def register(scan: np.ndarray, design: np.ndarray, design_normals: np.ndarray, *,
             coarse: str = "auto", fine: str = "icp", coarse_voxel: float | None = None,
             fine_voxel: float = 0.05, threshold: float = 0.02, seed: int = 0,
             min_fitness: float = 0.3, max_tilt_deg: float | None = None,
             initial: np.ndarray | None = None, fpfh_restarts: int = 12,
             design_element: np.ndarray | None = None, trim_rounds: int = 3,
             stations: np.ndarray | None = None, station_index: np.ndarray | None = None,
             design_triangles: list | None = None) -> Registration:
    """Register a scan to the as-designed cloud.

    Parameters
    ----------
    scan : (n, 3) float64 scan points (any frame)
    design : (m, 3) float64 as-designed points, design frame
    design_normals : (m, 3) outward normals of ``design``
    design_element : (m,) element index of every design point; when given the fine stage
        is repeated ``trim_rounds`` times without the members that deviate from the design
        (moved or bent members would otherwise pull the whole scan by millimetres;
        see :func:`_member_consensus`)
    coarse : ``"fpfh"`` (FPFH+RANSAC), ``"4pcs"`` (4PCS+LCP) or ``"auto"`` (FPFH first,
        4PCS when its LCP fitness is low), or ``"none"`` with ``initial``
    fine : ``"icp"`` (point-to-plane), ``"gicp"``, ``"ndt"`` (coarse-to-fine 3D-NDT) or ``"ndt+icp"``
    coarse_voxel : voxel of the coarse stage, metres (default: 1/60 of the design diagonal, >= 0.1)
    fine_voxel : voxel of the scan in the fine stage, metres
    threshold : inlier distance for the reported fitness and RMS, metres
    min_fitness : below this the scan is declared not to overlap the design
    stations : optional (k, 3) scanner positions in the scan frame; station_index : optional (n,)
        station of each scan point (-1 = unknown).  With them the fine stage ends with a
        point-to-plane ICP in which a point only matches design faces turned towards its
        scanner (:func:`facing_icp`): repetitive flanges a plate thickness apart otherwise let
        the whole scan settle one flange thickness off (13.5 mm on the generated frame)
    design_triangles : optional list of (t_e, 3, 3) design triangles of every element (the
        elements of ``design_element``), design frame.  Without ``stations`` they are used to
        estimate the stations from the scan after the fine stage
        (:func:`pcrecon.deviation.visibility.estimate_stations`), which then end it as above

    Raises
    ------
    ReconstructionError
        When no transform brings at least ``min_fitness`` of the scan onto the design.
    """
    from scipy.spatial import cKDTree

    if coarse not in COARSE_METHODS + ("none",):
        raise InvalidParameter(f"coarse registration must be one of {COARSE_METHODS}, got {coarse!r}")
    if fine not in FINE_METHODS:
        raise InvalidParameter(f"fine registration must be one of {FINE_METHODS}, got {fine!r}")
    t_all = time.perf_counter()
    scan = np.asarray(scan, dtype=np.float64)
    design = np.asarray(design, dtype=np.float64)
    # centre both clouds (float32 inside Open3D, and well-conditioned rotations)
    cs_, cd_ = scan.mean(axis=0), design.mean(axis=0)
    S, D = scan - cs_, design - cd_
    diag = float(np.linalg.norm(D.max(axis=0) - D.min(axis=0)))
    cv = coarse_voxel or float(np.clip(diag / 100, 0.1, 0.3))
    stages = []
    Sc, Dc = _voxel_down(S, cv), _voxel_down(D, cv)
    # ground / slab of the site that the design lacks: left out of the coarse stage only
    # (the fine stage's shrinking correspondence distances ignore it anyway)
    ground, gfill = _dominant_plane(Sc, cv, seed=seed)
    # ... unless the design has as filled a plane (a slab it will be matched against)
    if ground.any() and _dominant_plane(Dc, cv, min_share=0.1, min_fill=0.0, seed=seed)[1] < 0.8 * gfill:
        Sc = Sc[~ground]
        stages.append({"name": "ground_removed", "time": 0.0, "fitness": float(ground.mean()), "rms": 0.0})
    tree_c = cKDTree(Dc)
    if coarse == "none":
        if initial is None:
            raise InvalidParameter("coarse='none' needs an initial transform")
        Tin = np.eye(4); Tin[:3, 3] = -cs_
        Tout = np.eye(4); Tout[:3, 3] = cd_
        Tc = np.linalg.inv(Tout) @ initial @ np.linalg.inv(Tin)
        method = "initial"
    else:
        Tc, method = None, None
        if coarse in ("fpfh", "auto"):
            t = time.perf_counter()
            # RANSAC on repetitive steel often locks onto a wrong bay: restart with other
            # seeds and keep the best LCP, stopping once most of the scan is explained
            f1, T1, r1 = -1.0, np.eye(4), 0.0
            for k in range(fpfh_restarts):
                Tk = coarse_fpfh_ransac(Sc, Dc, voxel=cv, seed=seed * 1000 + k)
                fk, rk = evaluate(Tk, Sc, tree_c, 1.5 * cv)
                if fk > f1:
                    f1, T1, r1 = fk, Tk, rk
                if f1 >= 0.85 or (k >= 3 and f1 < 0.3):
                    break
            stages.append({"name": "fpfh_ransac", "time": time.perf_counter() - t, "fitness": f1, "rms": r1})
            Tc, method, fbest = T1, "fpfh", f1
        if coarse == "4pcs" or (coarse == "auto" and fbest < 0.7):
            t = time.perf_counter()
            T2, _ = coarse_4pcs(Sc, Dc, delta=cv, seed=seed, max_tilt_deg=max_tilt_deg)
            f2, r2 = evaluate(T2, Sc, tree_c, 1.5 * cv)
            stages.append({"name": "4pcs_lcp", "time": time.perf_counter() - t, "fitness": f2, "rms": r2})
            if Tc is None or f2 > fbest:
                Tc, method, fbest = T2, "4pcs", f2
    if coarse != "none" and fbest < 0.5 * min_fitness:
        raise ReconstructionError(
            f"the scan does not overlap the design: the best coarse alignment brings only "
            f"{100 * fbest:.0f} % of the scan within {1.5 * cv * 1000:.0f} mm of the design; check that "
            "the scan shows this structure, or crop the scan to it (--crop)")
    # fine
    t = time.perf_counter()
    Sf = _voxel_down(S, fine_voxel)
    Df_idx = np.random.default_rng(seed).permutation(len(D))[: min(len(D), 400000)]
    Df, Nf = D[Df_idx], np.asarray(design_normals, dtype=np.float64)[Df_idx]
    if fine in ("ndt", "ndt+icp"):
        cells = tuple(c for c in (4 * cv, 2 * cv, cv, 0.5 * cv, 0.25) if c >= 0.2) or (0.25,)
        Tf = fine_ndt(Sf, _voxel_down(D, 0.02), Tc, cell_sizes=tuple(sorted(set(cells), reverse=True)))
        if fine == "ndt+icp":
            Tf = fine_icp(Sf, Df, Nf, Tf, distances=(0.08, 0.03, 0.015))
    else:
        # large distances on the coarse voxels (cheap), the last ones on the fine cloud
        sub = np.random.default_rng(seed + 1).permutation(len(Df))[:60000]
        Tf = fine_icp(_voxel_down(S, max(cv / 2, 0.1)), Df[sub], Nf[sub], Tc,
                      distances=(3 * cv, cv, 0.3 * cv), method=fine, iterations=30)
        Tf = fine_icp(Sf, Df, Nf, Tf, distances=(0.05, 0.02, 0.012), method=fine, iterations=30)
    tree_f = cKDTree(Df)
    origin_f, st_c = None, None
    if stations is not None:
        st_c = np.asarray(stations, dtype=np.float64).reshape(-1, 3) - cs_
        if station_index is not None:
            # the station of each fine-stage voxel point: that of its nearest scan point
            si = np.asarray(station_index, dtype=np.int64)
            _, nn = cKDTree(S).query(Sf)
            origin_f = np.where((si[nn] >= 0)[:, None], st_c[np.maximum(si[nn], 0)], np.nan)
        Tf = facing_icp(Tf, Sf, tree_f, Nf, origin_f, st_c)
    elif design_triangles is not None and design_element is not None:
        st_c = _estimated_stations(Tf, Sf, tree_f, np.asarray(design_element)[Df_idx], design_triangles, cd_, seed)
        stages.append({"name": "stations_estimated", "time": 0.0, "fitness": float(len(st_c)), "rms": 0.0})
        if len(st_c):
            Tf = facing_icp(Tf, Sf, tree_f, Nf, None, st_c)
        else:
            st_c = None
    if design_element is not None and trim_rounds > 0:
        Ef = np.asarray(design_element)[Df_idx]
        for _ in range(trim_rounds):
            dT, keep = _member_consensus(Tf, Sf, tree_f, Nf, Ef, 2 * threshold)
            if keep.sum() < 0.2 * len(Sf):
                break
            Tf = dT @ Tf
            if st_c is not None:
                Tf = facing_icp(Tf, Sf[keep], tree_f, Nf, None if origin_f is None else origin_f[keep], st_c)
            else:
                Tf = fine_icp(Sf[keep], Df, Nf, Tf, distances=(0.03, 0.015, 0.01),
                              method="icp" if fine != "gicp" else "gicp", iterations=30)
        stages.append({"name": "member_trim", "time": 0.0, "fitness": float(keep.mean()), "rms": 0.0})
    ff, rf = evaluate(Tf, Sf, tree_f, threshold, Nf)
    stages.append({"name": fine, "time": time.perf_counter() - t, "fitness": ff, "rms": rf})
    # back to the original frames: x_design = Tf (x_scan - cs) + cd
    Tin = np.eye(4); Tin[:3, 3] = -cs_
    Tout = np.eye(4); Tout[:3, 3] = cd_
    T = Tout @ Tf @ Tin
    total = time.perf_counter() - t_all
    if ff < min_fitness:
        raise ReconstructionError(
            f"the scan does not overlap the design: after registration only {100 * ff:.0f} % of the scan "
            f"points lie within {threshold * 1000:.0f} mm of the design (need {100 * min_fitness:.0f} %); "
            "check that the scan shows this structure, or crop the scan to it (--crop)")
    return Registration(T, ff, rf, f"{method}+{fine}", total, threshold, tuple(stages))
