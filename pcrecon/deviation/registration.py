"""Scan -> design registration without an initial guess (seed 003, section 2.2).

Coarse (no initial guess; any yaw, tilt up to 10 degrees, offsets of kilometres, partial
overlap, unbuilt members):

- ``"level"``: the scan's vertical from its normals, then yaw candidates and a translation by
  correlation of occupancy grids (:mod:`pcrecon.deviation.coarse`), each refined by ICP;
- :func:`coarse_fpfh_ransac`: FPFH features + RANSAC (Open3D), LCP-verified, for frames of
  any rotation (the fallback of ``"auto"``).

Fine (from the coarse pose): :func:`fine_icp`, point-to-plane ICP against the design's exact
normals with shrinking correspondence distances and a Tukey kernel (Open3D; ``"gicp"``: its
generalized ICP), then :func:`facing_icp` (faces turned towards the scanner) and rounds without
the members that disagree with one rigid pose (:func:`_member_consensus`).

:func:`register` runs the stages :func:`centre` -> :func:`coarse_stage` -> :func:`fine_inputs`
-> :func:`fine_stage` -> :func:`best_of_rivals` -> :func:`verify`, each returning a frozen result
(:class:`Centred`, :class:`CoarseResult`, :class:`FineInputs`, :class:`FineResult`), and returns a
:class:`Registration` with its evidence and per-axis uncertainty, or raises when the result is
not trustworthy; its options are one :class:`RegistrationParams`.  Everything works on
centred copies (the clouds may be 100 m or 500 km away from the origin) and returns a float64 4x4 scan->design transform.  The paper's 4PCS and 3D-NDT
are in :mod:`pcrecon.deviation.baselines` (benchmark only).
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter, ReconstructionError, require
from pcrecon.geometry.fitting import apply, point_to_plane_system, se3, solve_damped, tukey_weights
from pcrecon.params import Params, param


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
    evidence : dict, why the result is trusted: ``inlier_fraction``; ``members``
        (``members_seen``, ``members_agreeing``, ``disagreeing``: design element indices of the
        members the rigid pose does not explain, i.e. moved or not as designed); ``coarse``
        (the vertical found, its tilt, the yaw candidates, the candidates' fitness);
        ``second_pose`` when a second coarse pose was run through the fine stage
    sigma : dict, 1-sigma registration uncertainty per axis (:func:`pose_uncertainty`):
        ``translation_m`` (x, y, z of the design frame), ``rotation_rad`` (about x, y, z)
    """

    transform: np.ndarray
    fitness: float
    rms: float
    method: str
    time: float
    threshold: float
    stages: tuple = field(default_factory=tuple)
    evidence: dict = field(default_factory=dict)
    sigma: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"transform": np.asarray(self.transform).tolist(), "fitness": self.fitness,
                "rms": self.rms, "method": self.method, "time": self.time,
                "threshold": self.threshold, "stages": list(self.stages),
                "uncertainty": self.sigma, "evidence": self.evidence}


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


# ---------------------------------------------------------------- workflow
COARSE_METHODS = ("auto", "level", "fpfh")
FINE_METHODS = ("icp", "gicp")
#: a coarse candidate this close (relative fitness) to the best, metres away from it, makes the
#: answer ambiguous unless the fine stage separates them (a scan of one of several equal bays)
AMBIGUOUS_RATIO = 0.9
#: the fine fitness a second pose must stay below, relative to the best, to count as distinct
FINE_AMBIGUOUS_RATIO = 0.95
#: share of the members the scan shows that must agree with the rigid pose (the rest moved,
#: or the pose is wrong): below it the registration is not trusted
MIN_AGREEING = 0.5
#: ``"auto"`` tries FPFH+RANSAC when the level search explains less of the coarse scan than this
#: (a frame far from level; a partial scan with clutter explains 0.4-0.5 at the right pose)
FPFH_BELOW = 0.3
#: design points of the cheap ICP stages (a random part of the design: they only need the pose
#: to a few centimetres)
COARSE_DESIGN_SAMPLE = 60_000
#: coarse voxel when none is given: 1/100 of the design diagonal, clipped to this range (m)
#: (a few voxels across a member, and a coarse cloud of some ten thousand points)
COARSE_VOXEL_RANGE = (0.1, 0.3)


@dataclass(frozen=True)
class RegistrationParams(Params):
    """Parameters of :func:`register` (metres, counts)."""

    what = "registration"

    coarse: str = param("auto", "'level' (vertical from the normals, yaw and translation by correlation: "
                                "pcrecon.deviation.coarse), 'fpfh' (FPFH+RANSAC, any rotation), 'auto' (level "
                                "first, FPFH when it explains less than FPFH_BELOW of the scan), or 'none' "
                                "with an initial transform")
    fine: str = param("icp", "'icp' (point-to-plane, Tukey kernel) or 'gicp' (Open3D's generalized ICP)")
    coarse_voxel: float | None = param(None, "m, voxel of the coarse stage; None: 1/100 of the design "
                                             "diagonal within COARSE_VOXEL_RANGE")
    fine_voxel: float = param(0.05, "m, voxel of the scan in the fine stage")
    threshold: float = param(0.02, "m, inlier distance of the reported fitness and RMS")
    seed: int = param(0, "seed of every random choice (RANSAC, subsets)")
    min_fitness: float = param(0.3, "below this share of the scan on the design the scan is declared not "
                                    "to overlap it")
    fpfh_restarts: int = param(12, "RANSAC restarts (repetitive steel often locks onto a wrong bay)")
    trim_rounds: int = param(3, "fine rounds without the members that disagree with one rigid pose "
                                "(with design_element)")
    max_design: int = param(1_500_000, "most design points in the fine stage (those near the coarse-posed "
                                       "scan first)")
    max_fine: int = param(80_000, "most scan voxels in the fine stage (a random subset beyond that: six "
                                  "parameters stay pinned far below a millimetre)")

    def validate(self) -> None:
        self._require(self.coarse in COARSE_METHODS + ("none",),
                      f"coarse registration must be one of {COARSE_METHODS}, got {self.coarse!r}")
        self._require(self.fine in FINE_METHODS,
                      f"fine registration must be one of {FINE_METHODS}, got {self.fine!r}")
        self._positive("fine_voxel", "threshold", unit="m")
        self._positive("coarse_voxel", allow_none=True, unit="m")
        self._require(0 <= self.min_fitness <= 1, f"min_fitness must be in [0, 1], got {self.min_fitness!r}")
        for name, least in (("fpfh_restarts", 1), ("trim_rounds", 0), ("max_design", 1000), ("max_fine", 100)):
            v = getattr(self, name)
            self._require(isinstance(v, numbers.Integral) and v >= least,
                          f"registration parameter {name!r} must be an integer >= {least}, got {v!r}")


@dataclass(frozen=True, eq=False)
class Centred:
    """Both clouds centred (float32 inside Open3D, and well-conditioned rotations).

    S : (n, 3) scan - cs; D, N : (m, 3) design - cd and its normals; cv : coarse voxel (m);
    Tin, Tout : (4, 4) the centring of the scan and its inverse for the design
    (``x_design = Tout Tc Tin x_scan`` for a pose ``Tc`` between the centred frames).
    """

    S: np.ndarray
    D: np.ndarray
    N: np.ndarray
    cs: np.ndarray
    cd: np.ndarray
    cv: float
    Tin: np.ndarray
    Tout: np.ndarray


@dataclass(frozen=True, eq=False)
class CoarseResult:
    """Coarse poses, best first: ``candidates`` of ``(T (4, 4), fitness, method)`` (centred
    frames); ``evidence`` of the search (None for an initial pose); ``method`` of the best;
    ``stages`` the records of the stages run."""

    candidates: tuple
    evidence: dict | None
    method: str
    stages: tuple


@dataclass(frozen=True, eq=False)
class FineInputs:
    """What every fine run uses (centred frames).

    Sf : (k, 3) scan voxels; Df, Nf, Ef : design points near the coarse poses, normals and
    element indices (Ef None without elements); tree_f : cKDTree of Df; st_c : (s, 3)
    stations or None; origin_f : (k, 3) station of each voxel (NaN: unknown) or None;
    rivals : coarse candidates that explain the scan almost as well as the best.
    """

    Sf: np.ndarray
    Df: np.ndarray
    Nf: np.ndarray
    Ef: np.ndarray | None
    tree_f: object
    st_c: np.ndarray | None
    origin_f: np.ndarray | None
    rivals: tuple


@dataclass(frozen=True, eq=False)
class FineResult:
    """One fine run: ``T`` (4, 4) centred frames, ``keep`` (k,) voxels of the members kept,
    ``members`` the member evidence, ``stages`` its records."""

    T: np.ndarray
    keep: np.ndarray
    members: dict
    stages: tuple


def _stage(name: str, t: float, fitness: float, rms: float = 0.0) -> dict:
    return {"name": name, "time": t, "fitness": fitness, "rms": rms}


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


def _scan_normals(xyz: np.ndarray, voxel: float) -> np.ndarray:
    """Unit normals of the scan's ``voxel`` centres (Open3D, 2.5 voxels radius), (n, 3)."""
    o3d = require("open3d", "pcrecon[deviation]")

    pc = _o3d_cloud(xyz)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
    return np.asarray(pc.normals, dtype=np.float64)



def centre(scan: np.ndarray, design: np.ndarray, design_normals: np.ndarray, p: RegistrationParams) -> Centred:
    """:class:`Centred` copies of the clouds and the coarse voxel."""
    scan = np.asarray(scan, dtype=np.float64)
    design = np.asarray(design, dtype=np.float64)
    cs_, cd_ = scan.mean(axis=0), design.mean(axis=0)
    S, D = scan - cs_, design - cd_
    N = np.asarray(design_normals, dtype=np.float64)
    diag = float(np.linalg.norm(D.max(axis=0) - D.min(axis=0)))
    cv = p.coarse_voxel or float(np.clip(diag / 100, *COARSE_VOXEL_RANGE))
    Tin = np.eye(4)
    Tin[:3, 3] = -cs_
    Tout = np.eye(4)
    Tout[:3, 3] = cd_
    return Centred(S, D, N, cs_, cd_, cv, Tin, Tout)


def coarse_stage(c: Centred, p: RegistrationParams, initial: np.ndarray | None = None) -> CoarseResult:
    """Coarse poses (or the ``initial`` one with ``coarse='none'``); raises when the best
    explains less than half of ``min_fitness`` of the coarse scan."""
    if p.coarse == "none":
        if initial is None:
            raise InvalidParameter("coarse='none' needs an initial transform")
        T0 = np.linalg.inv(c.Tout) @ initial @ np.linalg.inv(c.Tin)
        return CoarseResult(((T0, 1.0, "initial"),), None, "initial", ())
    stages: list = []
    cands, ev = _coarse_search(c.S, c.D, c.N, p.coarse, c.cv, p.seed, p.fpfh_restarts, stages)
    fbest = cands[0][1] if cands else 0.0
    if fbest < 0.5 * p.min_fitness:
        raise ReconstructionError(
            f"the scan does not overlap the design: the best coarse alignment brings only "
            f"{100 * fbest:.0f} % of the scan within {1.5 * c.cv * 1000:.0f} mm of the design; check that "
            "the scan shows this structure, or crop the scan to it (--crop)")
    return CoarseResult(tuple(cands), ev, cands[0][2], tuple(stages))


def _coarse_search(S, D, N, coarse, cv, seed, fpfh_restarts, stages):
    """Coarse candidates, best first: a list of ``(T (4, 4), fitness, method)`` (centred frames),
    and the evidence dict of the search; appends its stage records to ``stages``."""
    from scipy.spatial import cKDTree

    from pcrecon.deviation import coarse as cs

    Sc, Dc = _voxel_down(S, cv), _voxel_down(D, cv)
    # ground / slab of the site that the design lacks: left out of the coarse stage only
    # (the fine stage's shrinking correspondence distances ignore it anyway)
    ground, gfill = _dominant_plane(Sc, cv, seed=seed)
    # ... unless the design has as filled a plane (a slab it will be matched against)
    if ground.any() and _dominant_plane(Dc, cv, min_share=0.1, min_fill=0.0, seed=seed)[1] < 0.8 * gfill:
        Sc = Sc[~ground]
        stages.append(_stage("ground_removed", 0.0, float(ground.mean())))
    tree_c = cKDTree(Dc)
    sub = np.random.default_rng(seed + 1).permutation(len(D))[:COARSE_DESIGN_SAMPLE]
    Ds, Ns = D[sub], N[sub]

    def refine(T):
        return fine_icp(Sc, Ds, Ns, T, distances=(3 * cv, 1.5 * cv), iterations=20)

    def score(T):
        return evaluate(T, Sc, tree_c, 1.5 * cv)[0]

    cands, ev = [], {}
    if coarse in ("level", "auto"):
        t = time.perf_counter()
        nv = 0.08  # normals of members a few decimetres wide need voxels of a few centimetres
        found, ev = cs.level_yaw_search(Sc, _scan_normals(_voxel_down(S, nv), nv), D[sub], Ns, voxel=cv,
                                        refine=refine, score=score)
        cands += [(c.transform, c.fitness, "level") for c in found]
        stages.append(_stage("level_yaw_fft", time.perf_counter() - t, cands[0][1] if cands else 0.0))
    if coarse == "fpfh" or (coarse == "auto" and (not cands or cands[0][1] < FPFH_BELOW)):
        t = time.perf_counter()
        cands.append(_fpfh_restarts(Sc, Dc, cv, seed, fpfh_restarts, score))
        stages.append(_stage("fpfh_ransac", time.perf_counter() - t, cands[-1][1]))
    cands.sort(key=lambda c: -c[1])
    distinct = []  # FPFH may find a pose the level search found too
    for c in cands:
        if all(not cs.same_pose(c[0], d[0], Sc, 2 * cv) for d in distinct):
            distinct.append(c)
    cands = distinct
    ev["candidates"] = [{"fitness": float(f), "method": m} for _, f, m in cands[:4]]
    return cands, ev


def _fpfh_restarts(Sc, Dc, cv, seed, restarts, score) -> tuple:
    """``(T, fitness, "fpfh")``: the best of FPFH+RANSAC runs with other seeds.

    RANSAC on repetitive steel often locks onto a wrong bay: restart with other seeds and
    keep the best LCP, stopping once most of the scan is explained (0.85) or when the
    first four runs explain almost nothing (< 0.3: no overlap to find).
    """
    best = (-1.0, np.eye(4))
    for k in range(restarts):
        Tk = coarse_fpfh_ransac(Sc, Dc, voxel=cv, seed=seed * 1000 + k)
        fk = score(Tk)
        if fk > best[0]:
            best = (fk, Tk)
        if best[0] >= 0.85 or (k >= 3 and best[0] < 0.3):
            break
    return best[1], best[0], "fpfh"


def fine_inputs(c: Centred, coarse: CoarseResult, p: RegistrationParams, design_element=None,
                stations=None, station_index=None) -> FineInputs:
    """The scan voxels, the design near the coarse poses and the stations of the fine stage."""
    from scipy.spatial import cKDTree

    Sf = _voxel_down(c.S, p.fine_voxel)
    if len(Sf) > p.max_fine:
        # a building-size scan: a random part of its voxels pins six parameters as well (the
        # per-axis sigma stays far below a millimetre) at a fraction of the cost
        Sf = Sf[np.sort(np.random.default_rng(p.seed + 2).choice(len(Sf), p.max_fine, replace=False))]
    # a second coarse pose metres away that explains the coarse scan almost as well (up to two
    # of them: the fine stage may separate one and not the other) goes through the fine stage too
    cands = coarse.candidates
    rivals = tuple(x for x in cands[1:] if x[1] >= AMBIGUOUS_RATIO * cands[0][1])[:2]
    Df_idx = _design_near(c.D, np.concatenate([apply(x[0], Sf) for x in (cands[0],) + rivals]), c.cv, p.seed,
                          p.max_design)
    Df, Nf = c.D[Df_idx], c.N[Df_idx]
    Ef = None if design_element is None else np.asarray(design_element)[Df_idx]
    origin_f, st_c = None, None
    if stations is not None:
        st_c = np.asarray(stations, dtype=np.float64).reshape(-1, 3) - c.cs
        if station_index is not None:
            # the station of each fine-stage voxel point: that of its nearest scan point
            si = np.asarray(station_index, dtype=np.int64)
            _, nn = cKDTree(c.S).query(Sf)
            origin_f = np.where((si[nn] >= 0)[:, None], st_c[np.maximum(si[nn], 0)], np.nan)
    return FineInputs(Sf, Df, Nf, Ef, cKDTree(Df), st_c, origin_f, rivals)


def fine_stage(c: Centred, Tc: np.ndarray, f: FineInputs, p: RegistrationParams,
               design_triangles: list | None = None) -> FineResult:
    """Fine registration from the coarse pose ``Tc`` (centred frames): ICP at shrinking
    distances, the facing-faces ICP with stations (given or estimated from the design
    triangles), then rounds without the members that disagree with one rigid pose."""
    cv, fine, Sf, Df, Nf, tree_f = c.cv, p.fine, f.Sf, f.Df, f.Nf, f.tree_f
    stages: list = []
    # large distances on the coarse voxels against a random part of the design (cheap), the
    # last ones on the fine cloud
    sub = np.random.default_rng(p.seed + 1).permutation(len(Df))[:COARSE_DESIGN_SAMPLE]
    Tf = fine_icp(_voxel_down(c.S, max(cv / 2, 0.1)), Df[sub], Nf[sub], Tc,
                  distances=(3 * cv, cv, 0.3 * cv), method=fine, iterations=30)
    Tf = fine_icp(Sf, Df, Nf, Tf, distances=(0.05, 0.02, 0.012), method=fine, iterations=30)
    st_c = f.st_c
    if st_c is not None:
        Tf = facing_icp(Tf, Sf, tree_f, Nf, f.origin_f, st_c)
    elif design_triangles is not None and f.Ef is not None:
        st_c = _estimated_stations(Tf, Sf, tree_f, f.Ef, design_triangles, c.cd, p.seed)
        stages.append(_stage("stations_estimated", 0.0, float(len(st_c))))
        if len(st_c):
            Tf = facing_icp(Tf, Sf, tree_f, Nf, None, st_c)
        else:
            st_c = None
    keep, members = np.ones(len(Sf), bool), {}
    if f.Ef is not None and p.trim_rounds > 0:
        for _ in range(p.trim_rounds):
            dT, keep_k, members = _member_consensus(Tf, Sf, tree_f, Nf, f.Ef, 2 * p.threshold)
            if keep_k.sum() < 0.2 * len(Sf):
                break
            keep = keep_k
            Tf = dT @ Tf
            if st_c is not None:
                Tf = facing_icp(Tf, Sf[keep], tree_f, Nf, None if f.origin_f is None else f.origin_f[keep], st_c)
            else:
                Tf = fine_icp(Sf[keep], Df, Nf, Tf, distances=(0.03, 0.015, 0.01), method=fine, iterations=30)
        stages.append(_stage("member_trim", 0.0, float(keep.mean())))
    return FineResult(Tf, keep, members, tuple(stages))


def best_of_rivals(c: Centred, best: FineResult, f: FineInputs, p: RegistrationParams, reach: float,
                   evidence: dict, design_triangles: list | None = None) -> tuple:
    """``(FineResult, fitness, rms)``: the best fine pose over the coarse rivals; raises when a
    rival metres away explains the scan as well (the scan cannot tell them apart).

    ``evidence`` receives ``second_pose`` (and, when raising, the inlier fraction and members).
    """
    ff, rf = evaluate(best.T, f.Sf, f.tree_f, p.threshold, f.Nf, reach)
    for rival in f.rivals:
        other = fine_stage(c, rival[0], f, p, design_triangles)
        f2 = evaluate(other.T, f.Sf, f.tree_f, p.threshold, f.Nf, reach)[0]
        apart = float(np.sqrt(np.mean(np.sum((apply(best.T, f.Sf) - apply(other.T, f.Sf)) ** 2, axis=1))))
        evidence["second_pose"] = {"fitness": f2, "apart_m": apart}
        if apart > 2 * p.threshold and min(f2, ff) >= FINE_AMBIGUOUS_RATIO * max(f2, ff):
            evidence.update(inlier_fraction=max(ff, f2), members=best.members)
            raise _untrusted(f"two poses {apart:.2f} m apart explain the scan as well (fitness "
                             f"{100 * ff:.0f} % and {100 * f2:.0f} %): the scan shows too little of what makes "
                             "the structure unique", evidence)
        if f2 > ff:
            # (the rival's own stage records are not reported: the best pose's are)
            best = FineResult(other.T, other.keep, other.members, best.stages)
            ff, rf = f2, evaluate(other.T, f.Sf, f.tree_f, p.threshold, f.Nf, reach)[1]
    return best, ff, rf


def verify(ff: float, members: dict, evidence: dict, p: RegistrationParams) -> None:
    """Raise :class:`ReconstructionError` when the fine pose is not trustworthy: too little of
    the scan on the design, or most of the members it shows disagreeing with the pose."""
    if ff < p.min_fitness:
        raise ReconstructionError(
            f"the scan does not overlap the design: after registration only {100 * ff:.0f} % of the scan "
            f"points lie within {p.threshold * 1000:.0f} mm of the design (need {100 * p.min_fitness:.0f} %); "
            "check that the scan shows this structure, or crop the scan to it (--crop)")
    if members.get("members_seen", 0) >= 4 and \
            members["members_agreeing"] < MIN_AGREEING * members["members_seen"]:
        raise _untrusted("most of the members the scan shows disagree with the fitted pose", evidence)


def pose_uncertainty(T: np.ndarray, scan: np.ndarray, tree, normals: np.ndarray, threshold: float) -> dict:
    """1-sigma uncertainty of a point-to-plane registration per axis (design frame).

    From the Gauss-Newton Hessian ``H = J^T J`` of the point-to-plane residuals ``r`` of the
    inlier points (``|r| < threshold``), ``Cov = s^2 H^-1`` with ``s^2 = sum r^2 / (n - 6)``;
    rotations about the inliers' centroid.  The points are taken as independent (they are
    voxel-thinned), so this is a lower bound when residuals are correlated along a member.

    Returns
    -------
    dict: ``translation_m`` (3,) sigma along design x, y, z at the centroid; ``rotation_rad`` (3,)
    sigma about x, y, z; ``centroid`` (3,) centred design frame; ``n`` inlier points; ``sigma_m``
    the residual scale
    """
    q = apply(T, scan)
    d, i = tree.query(q, distance_upper_bound=threshold)
    ok = np.isfinite(d)
    qo, nn = q[ok], normals[i[ok]]
    r = np.einsum("ij,ij->i", tree.data[i[ok]] - qo, nn)
    inl = np.abs(r) < threshold
    qo, nn, r = qo[inl], nn[inl], r[inl]
    if len(r) < 10:
        return {"translation_m": [float("inf")] * 3, "rotation_rad": [float("inf")] * 3, "n": int(len(r))}
    cen = qo.mean(axis=0)
    H, _ = point_to_plane_system(qo - cen, nn, r)
    s2 = float(r @ r) / max(len(r) - 6, 1)
    C = s2 * np.linalg.pinv(H)
    sd = np.sqrt(np.maximum(np.diag(C), 0))
    return {"translation_m": sd[3:].tolist(), "rotation_rad": sd[:3].tolist(), "centroid": cen.tolist(),
            "n": int(len(r)), "sigma_m": float(np.sqrt(s2))}


def _design_near(D: np.ndarray, q: np.ndarray, cv: float, seed: int, max_design: int) -> np.ndarray:
    """Indices of the design points the fine stage uses: those near the coarse-posed scan ``q``
    (cells of ``2 cv`` and their neighbours: a scan of part of a large design), at most
    ``max_design`` of them (a random subset beyond that: thinner, so keep the cap generous)."""
    from pcrecon.deviation.extract import occupied_mask

    idx = np.flatnonzero(occupied_mask(D, q, 2 * cv, dilate=1))
    if len(idx) < 1000:  # a coarse pose far off: the fine stage then finds nothing and says so
        idx = np.arange(len(D))
    if len(idx) > max_design:
        idx = np.sort(np.random.default_rng(seed).choice(idx, max_design, replace=False))
    return idx


def _untrusted(what: str, evidence: dict) -> ReconstructionError:
    m = evidence.get("members", {})
    agree = (f"; {m['members_agreeing']} of the {m['members_seen']} members the scan shows agree with one "
             f"rigid pose" if m.get("members_seen") else "")
    return ReconstructionError(
        f"registration not trustworthy: {what} (inlier fraction {100 * evidence.get('inlier_fraction', 0):.0f} %"
        f"{agree}); check that the scan shows this structure, or crop the scan to it (--crop)")



def register(scan: np.ndarray, design: np.ndarray, design_normals: np.ndarray, *,
             params: RegistrationParams | dict | None = None, initial: np.ndarray | None = None,
             design_element: np.ndarray | None = None, stations: np.ndarray | None = None,
             station_index: np.ndarray | None = None, design_triangles: list | None = None,
             **options) -> Registration:
    """Register a scan to the as-designed cloud: centre -> coarse -> fine -> verification.

    Parameters
    ----------
    scan : (n, 3) float64 scan points (any frame within 10 degrees of level for ``"level"``)
    design : (m, 3) float64 as-designed points, design frame (+z up)
    design_normals : (m, 3) outward normals of ``design``
    params : RegistrationParams (or a dict of its fields); ``**options``: single fields
        overriding it (``coarse="fpfh"``, ``seed=3``, ...; see :class:`RegistrationParams`)
    initial : (4, 4) scan -> design start, with ``coarse="none"``
    design_element : (m,) element index of every design point; when given the fine stage
        is repeated ``trim_rounds`` times without the members that deviate from the design
        (moved or bent members would otherwise pull the whole scan by millimetres;
        see :func:`_member_consensus`), and which members agree is reported as evidence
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
    InvalidParameter
        On an unknown or invalid parameter.
    ReconstructionError
        When the result is not trustworthy, with the evidence: fewer than ``min_fitness`` of
        the scan on the design, fewer than :data:`MIN_AGREEING` of the members the scan shows
        agreeing with one rigid pose, or a second pose metres away that explains the scan as well.
    """
    p = RegistrationParams.coerce(params)
    if options:
        p = RegistrationParams.from_dict({**p.to_dict(), **options})
    t_all = time.perf_counter()
    c = centre(scan, design, design_normals, p)
    coarse = coarse_stage(c, p, initial)
    evidence: dict = {} if coarse.evidence is None else {"coarse": coarse.evidence}
    t = time.perf_counter()
    f = fine_inputs(c, coarse, p, design_element, stations, station_index)
    fine = fine_stage(c, coarse.candidates[0][0], f, p, design_triangles)
    # inliers: on a design face within ``threshold``, the design samples' spacing allowed for
    reach = float(np.hypot(p.threshold, _design_spacing(f.tree_f, p.seed)))
    fine, ff, rf = best_of_rivals(c, fine, f, p, reach, evidence, design_triangles)
    stages = coarse.stages + fine.stages + (_stage(p.fine, time.perf_counter() - t, ff, rf),)
    evidence.update(inlier_fraction=ff, members=fine.members)
    verify(ff, fine.members, evidence, p)
    sigma = pose_uncertainty(fine.T, f.Sf[fine.keep], f.tree_f, f.Nf, p.threshold)
    # back to the original frames: x_design = Tf (x_scan - cs) + cd
    T = c.Tout @ fine.T @ c.Tin
    return Registration(T, ff, rf, f"{coarse.method}+{p.fine}", time.perf_counter() - t_all, p.threshold,
                        stages, evidence, sigma)
