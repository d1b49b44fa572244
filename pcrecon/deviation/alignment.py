"""Alignment primitives of the registration: rigid fits, LCP scoring, dominant plane, FPFH+RANSAC,
point-to-plane ICP (Open3D's and the facing-faces one), per-member translations and consensus.

Array functions on (n, 3) float64 points, metres; transforms are (4, 4) float64.  The stages of
:func:`pcrecon.deviation.registration.register` are built from them.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import require
from pcrecon.geometry.fitting import apply, point_to_plane_system, se3, solve_damped, tukey_weights


# ----------------------------------------------------------------- helpers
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
             normals: np.ndarray | None = None, reach: float | None = None) -> tuple[float, float]:
    """LCP fitness and inlier RMS of scan points ``scan`` moved by ``T`` against a design KD-tree.

    With the design ``normals`` the RMS is point-to-plane (the design is sampled
    every few cm, so point-to-point distances mostly measure the sampling), and with ``reach``
    (metres, > ``threshold``: the design sampling allowed for) a point is an inlier when its
    nearest design sample lies within ``reach`` and its point-to-plane distance within
    ``threshold``: the fitness then does not fall with a coarser design sampling.
    """
    q = apply(T, scan)
    d, i = tree.query(q, distance_upper_bound=threshold if reach is None or normals is None else reach)
    ok = np.isfinite(d)
    if not ok.any():
        return 0.0, float("inf")
    if normals is not None:
        d = np.abs(np.einsum("ij,ij->i", q[ok] - tree.data[i[ok]], normals[i[ok]]))
        if reach is not None:
            inl = d < threshold
            ok[np.flatnonzero(ok)[~inl]] = False
            d = d[inl]
            if not len(d):
                return 0.0, float("inf")
    else:
        d = d[ok]
    return float(ok.mean()), float(np.sqrt(np.mean(d ** 2)))


def _design_spacing(tree, seed: int) -> float:
    """Median distance between neighbouring design samples (of the cloud in ``tree``), metres."""
    data = tree.data
    pick = np.random.default_rng(seed).choice(len(data), min(len(data), 2000), replace=False)
    d, _ = tree.query(data[pick], k=2)
    return float(np.median(d[:, 1]))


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
    o3d = require("open3d", "pcrecon[deviation]")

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


# ------------------------------------------------------------- FPFH+RANSAC
def _o3d_cloud(xyz: np.ndarray, normals: np.ndarray | None = None):
    o3d = require("open3d", "pcrecon[deviation]")

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(xyz, dtype=np.float64)))
    if normals is not None:
        pc.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals, dtype=np.float64))
    return pc


def coarse_fpfh_ransac(scan: np.ndarray, design: np.ndarray, *, voxel: float, seed: int = 0,
                       max_iter: int = 200000, confidence: float = 0.9999) -> np.ndarray:
    """FPFH features + RANSAC on down-sampled clouds (Open3D); returns (4, 4) scan -> design."""
    o3d = require("open3d", "pcrecon[deviation]")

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


# -------------------------------------------------------------------- ICP
def fine_icp(scan: np.ndarray, design: np.ndarray, design_normals: np.ndarray, T0: np.ndarray, *,
             distances=(0.5, 0.2, 0.08, 0.03, 0.015), method: str = "icp",
             iterations: int = 40) -> np.ndarray:
    """Point-to-plane ICP (exact design normals) or generalized ICP, shrinking distances.

    Returns
    -------
    (4, 4) scan -> design
    """
    o3d = require("open3d", "pcrecon[deviation]")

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
            w = tukey_weights(r, dmax / 2)
            cen = qo.mean(axis=0)
            delta = solve_damped(*point_to_plane_system(qo - cen, nn, r, w))
            # the rotation is about the points' centroid: conjugate it back to the origin
            C, Ci = np.eye(4), np.eye(4)
            C[:3, 3], Ci[:3, 3] = cen, -cen
            T = C @ se3(delta[:3], delta[3:]) @ Ci @ T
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
                      scales=(0.02, 0.01, 0.005, 0.003), inlier: float = 0.004, agree_tol: float = 0.01):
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
    members : dict ``members_seen`` (with >= 10 points), ``members_agreeing`` (left within
        ``agree_tol`` by the corrected pose), ``members_within_trim`` (within ``inlier``),
        ``disagreeing`` (element indices beyond ``agree_tol``)
    """
    q = apply(T, scan)
    d, i = tree.query(q, distance_upper_bound=threshold)
    ok = np.isfinite(d)
    keep = ok.copy()
    if ok.sum() < 30:
        return np.eye(4), keep, {}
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
        return np.eye(4), keep, {"members_seen": int(len(ids)), "members_agreeing": int(len(ids)),
                                 "disagreeing": []}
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
            x_new = solve_damped(H, g)
            if np.abs(x_new - x).max() < 1e-7:
                x = x_new
                break
            x = x_new
    r = te - np.einsum("kij,j->ki", M, x)
    dist = np.sqrt(np.maximum(np.einsum("ki,kij,kj->k", r, Ae, r), 0) / lmax)
    good = np.zeros(n_el, bool)
    good[ids[dist < inlier]] = True
    keep[np.flatnonzero(ok)[~good[el]]] = False
    # evidence: a member agrees when the pose leaves it within ``agree`` (a member tolerance);
    # the trim's ``inlier`` is tighter, and sparse members scatter beyond it on a right pose
    agree = dist < agree_tol
    members = {"members_seen": int(len(ids)), "members_agreeing": int(agree.sum()),
               "members_within_trim": int(good.sum()), "disagreeing": [int(e) for e in ids[~agree]]}
    return se3(x[:3], x[3:]), keep, members
