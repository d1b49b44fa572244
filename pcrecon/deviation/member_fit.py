"""The rigid fit of one member's scan points onto its design surfaces.

Gauss-Newton, 6 degrees of freedom about the member centroid, Tukey weights, shrinking
correspondence distances (:mod:`pcrecon.geometry.fitting` builds and solves the normal
equations).  The fit is point-to-plane inside a design face and point-to-surface beyond its
outline (:class:`pcrecon.deviation.member_outline.MemberOutline`): the underside of a flat bar moved across its width overhangs
its design edge, and that overhang (not another member's face in line with it) measures the
move, once the scan holds the face from both sides.  It starts from a grid search of the
translation over the member's constrained axes (:func:`pcrecon.deviation.member_search.initial_translation`): a member moved by
more than a plate thickness otherwise settles with a flange's points on its other face.
Directions that the visible surfaces do not constrain (a prismatic beam seen without its ends
cannot show an axial shift) are not fitted, reported as zero and listed as weak, with the
standard error of the rest.  Stages: the start (:func:`initial_translation`), the
Gauss-Newton loop (:func:`_solve` over :func:`_terms`), the outline sides kept
(:func:`_fit_pose`), and the uncertainty and weak directions of the result
(:func:`_fit_result`); :func:`fit_member` chains them.

All arrays in metres; the design frame unless said otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.deviation.extract import front_facing, nearest_surface
from pcrecon.deviation.member_outline import MemberOutline, edge_terms
from pcrecon.deviation.member_search import initial_translation
from pcrecon.geometry.fitting import point_to_plane_system, se3, tukey_weights


@dataclass(frozen=True)
class MemberFit:
    """Rigid as-built pose of one member relative to its design.

    Attributes
    ----------
    displacement : (3,) metres, design-frame displacement of the centroid (as-built - design)
    rotation : (3,) radians, rotation vector of the as-built pose about the centroid
    max_displacement : metres, largest displacement of any design vertex of the member
    rms : metres, point-to-plane RMS of the fitted points
    n_used : points in the final fit
    weak : (3,) the first of ``weak_directions`` (an unconstrained one when there is one), or zeros
    weak_directions : (w, 3) every translation direction the fit cannot measure to ``max_se``
        (w = 0..3); the displacement is reported as zero along them
    covariance : (3, 3) m^2, covariance of the displacement in the measured directions
        (point-to-plane residual RMS squared times the inverse normal matrix, weak directions
        projected out)
    weak_shift : (w,) metres, the fitted (unreported) displacement along each weak direction
    covariance6 : (6, 6) covariance of the fit's (rotation vector, translation), scan -> design
    weak_se : (w,) metres, standard error of the displacement along each weak direction (inf:
        too few points to say anything)
    """

    displacement: np.ndarray
    rotation: np.ndarray
    max_displacement: float
    rms: float
    n_used: int
    weak: np.ndarray
    weak_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    covariance: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    weak_shift: np.ndarray = field(default_factory=lambda: np.zeros(0))
    covariance6: np.ndarray = field(default_factory=lambda: np.full((6, 6), np.nan))
    weak_se: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _rotvec(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def _extent(v: np.ndarray) -> float:
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


@dataclass(frozen=True, eq=False)
class FitProblem:
    """What every stage of one member's fit reads (design frame, metres; see :func:`fit_member`).

    ``x`` (n, 3) the points relative to ``centroid``; ``tree`` a k-d tree of ``design_pts``;
    ``own`` (n,) the points no other member's face explains; ``scale`` metres, the half-size the
    rotation parameters are scaled by; ``k_near`` design samples considered per point; ``search``
    metres, the least reach of the sample look-up with the outline; ``t0`` (3,) the start.
    """

    points: np.ndarray
    x: np.ndarray
    centroid: np.ndarray
    tree: object
    design_pts: np.ndarray
    design_nrm: np.ndarray
    origin: np.ndarray | None
    stations: np.ndarray | None
    outline: MemberOutline | None
    own: np.ndarray
    scale: float
    k_near: int
    t0: np.ndarray
    distances: tuple = (0.08, 0.05, 0.03, 0.02, 0.012)
    iterations: int = 10
    ridge: float = 1e-3
    search: float = 0.04

    @property
    def n_sides(self) -> int:
        return len(self.outline.side_opp) if self.outline is not None else 0


def _nearest_face_beyond(p: FitProblem, y, ok, b, ray, dmax, cols):
    """For the points ``b`` (of the matched ones) beyond their face's outline: the face nearest as a surface.

    The face was chosen by its plane; a point beyond that face's outline may lie on another face
    (a point of a bar's 8 mm side, by noise a few millimetres out, is nearer the underside's
    plane than its own).  ``cols`` = (nn, r, u, beyond, inside, side) are updated in place for
    the points that have such a face.
    """
    ib = np.flatnonzero(ok)[b]
    q = y[ib] + p.centroid
    _, kc = p.tree.query(q, k=p.k_near, distance_upper_bound=max(dmax, p.search))
    kc = np.atleast_2d(kc)
    m = len(p.design_pts)
    cok = kc < m
    kc = np.minimum(kc, m - 1)
    if p.origin is not None or p.stations is not None:
        cok &= front_facing(p.design_nrm[kc], q, None if p.origin is None else p.origin[ib], p.stations)
    nb, kk = kc.shape
    rep = lambda a: np.repeat(a, kk, axis=0)  # noqa: E731
    cn = p.design_nrm[kc.ravel()]
    cu, cb, ci, cs = edge_terms(rep(q), kc.ravel(), cn, p.design_pts, p.outline, None if ray is None else rep(ray[b]))
    cr = np.einsum("ij,ij->i", p.design_pts[kc.ravel()] - rep(q), cn)
    cd = np.where(cok.ravel(), np.hypot(cr, cb), np.inf).reshape(nb, kk)
    best = np.argmin(cd, axis=1)
    take = np.isfinite(cd[np.arange(nb), best])
    sel = np.arange(nb) * kk + best
    b, sel = b[take], sel[take]
    for col, new in zip(cols, (cn, cr, cu, cb, ci, cs)):
        col[b] = new[sel]


def _terms(p: FitProblem, R, t, dmax, allowed, factor, band):
    """Residuals and normal equations at the pose (R, t); None with fewer than 6 matches.

    Returns H (6, 6) with the outline terms' information, g (6,), the points used, the weighted
    point-to-plane RMS, the Tukey-weighted points at each outline side, and Hs (6, 6): H with
    only the outline terms that pull (points beyond an edge).
    """
    y = p.x @ R.T + t
    # with the outline the weight goes by the distance to the surface, not to the nearest
    # sample: look a bit farther for samples (the strip of a face next to another member has
    # none within a few centimetres, its contact samples are left out)
    i, dpl = nearest_surface(p.tree, p.design_nrm, y + p.centroid, dmax if p.outline is None else max(dmax, p.search),
                             k=p.k_near, origin=p.origin, stations=p.stations)
    ok = np.isfinite(dpl)
    if ok.sum() < 6:
        return None
    yo, nn = y[ok], p.design_nrm[i[ok]]
    r = np.einsum("ij,ij->i", p.design_pts[i[ok]] - p.centroid - yo, nn)
    c = dmax / 2  # Tukey biweight
    if p.outline is not None:
        ray = None
        if p.origin is not None:
            # the rays, turned with the points into the fitted frame
            ray = (p.points[ok] - p.origin[ok]) @ R.T
            ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        u, beyond, inside, side = edge_terms(yo + p.centroid, i[ok], nn, p.design_pts, p.outline, ray)
        # a point inside its face is already there (no other face's surface is nearer than its plane)
        b = np.flatnonzero(beyond > 0)
        if len(b):
            _nearest_face_beyond(p, y, ok, b, ray, dmax, (nn, r, u, beyond, inside, side))
        beyond = np.where(p.own[ok], beyond, 0.0)
    else:
        beyond = np.zeros(len(r))
    # the point's distance to the surface (to the plane inside a face) decides its weight
    w = tukey_weights(np.hypot(r, beyond), c)
    # rotations scaled by the member's half-size: every parameter is then a length at the
    # member's extremities, and an eigenvalue of H counts (Tukey-weighted) points
    H, g = point_to_plane_system(yo, nn, r, w, scale=p.scale)
    support = np.zeros(p.n_sides)
    Hs = H.copy()
    if p.outline is not None:
        e = ((beyond > 0) | (inside < band)) & p.own[ok] & (side >= 0) & (w > 0)
        e[e] &= allowed[side[e]]
        He, ge = point_to_plane_system(yo[e], u[e], beyond[e], w[e] * factor[side[e]], scale=p.scale)
        H += He
        g += ge
        support = np.bincount(side[e], w[e], minlength=p.n_sides)
        # the step itself is Gauss-Newton on the residuals there are: the points just inside
        # an edge hold it (they count for the information, H) but pull nothing
        o = e & (beyond > 0)
        Hs += point_to_plane_system(yo[o], u[o], beyond[o], w[o] * factor[side[o]], scale=p.scale)[0]
    used = int((w > 0).sum())
    rms = float(np.sqrt(np.sum(w * r * r) / max(w.sum(), 1e-12)))
    return H, g, used, rms, support, Hs


def _solve(p: FitProblem, allowed, min_sup, start=None, stages=None):
    """Gauss-Newton over the shrinking gates ``stages`` from ``start`` (R, t) (default: the search's start).

    Returns R, t, points used, RMS, the last normal matrix and the outline sides' support.
    """
    stages = p.distances if stages is None else stages
    R, t = (np.eye(3), p.t0.copy()) if start is None else start
    ones = np.ones(p.n_sides)
    used, rms, Hf, support = 0, float("nan"), np.zeros((6, 6)), np.zeros(p.n_sides)
    for dmax in stages:
        for _ in range(p.iterations):
            band = 2 * max(rms if np.isfinite(rms) else 0.002, 0.001)
            out = _terms(p, R, t, dmax, allowed, ones, band)
            if out is None:
                break
            H, g, used_i, rms_i, support_i, Hs = out
            # no step at all in the directions fewer than min_sup points constrain (a prism's
            # axial shift without its ends, the spin of a flat bar seen from one side, a few
            # stray points at a member's end): they would drift on noise.  The wide-gate stages
            # are damped (short steps); the last one is plain Gauss-Newton, so that a direction
            # few but enough points fix (the end face of a beam) is measured, not pulled to zero
            ew, EV = np.linalg.eigh(H)
            keep = ew >= min_sup
            lam = 0.0 if dmax == p.distances[-1] else p.ridge * max(ew[-1], 1e-12)
            Vk = EV[:, keep]
            if p.outline is None:
                delta = Vk @ ((Vk.T @ g) / (ew[keep] + lam))
            else:
                # (within the directions H keeps; none along which not even one point pulls)
                aw, AV = np.linalg.eigh(Vk.T @ Hs @ Vk)
                ak = aw >= 1.0
                delta = Vk @ (AV[:, ak] @ ((AV[:, ak].T @ (Vk.T @ g)) / (aw[ak] + lam)))
            delta[:3] /= p.scale
            dR = se3(delta[:3], np.zeros(3))[:3, :3]
            R, t = dR @ R, dR @ t + delta[3:]
            used, rms, Hf, support = used_i, rms_i, H, support_i
            if np.abs(delta).max() < 1e-6:
                break
    return R, t, used, rms, Hf, support


def _fit_pose(p: FitProblem, min_support: float, min_side: float):
    """The fitted pose with the outline sides that count; R, t, used, RMS, normal matrix, allowed sides."""
    if p.outline is None:
        allowed = np.zeros(0, bool)
        R, t, used, rms, Hf, _ = _solve(p, allowed, min_support)
        return R, t, used, rms, Hf, allowed
    allowed = np.ones(p.n_sides, bool)
    R, t, used, rms, Hf, support = _solve(p, allowed, min_support)

    def paired(sup):
        opp = p.outline.side_opp
        so = np.where(opp >= 0, sup[np.maximum(opp, 0)], 0.0)
        return (opp >= 0) & (np.minimum(sup, so) >= min_side), so

    ok_side, _ = paired(support)
    if np.any(~ok_side & (support >= min_side)):
        # an outline side held from one side only (by a few points' worth or more) moved the
        # fit along it: fit again without the terms of such sides (their shift is not
        # measured, and must not tilt the rest)
        allowed = ok_side
        R, t, used, rms, Hf, support = _solve(p, allowed, min_support)
        ok_side, _ = paired(support)
        allowed &= ok_side
    # the normal matrix of the result: each side's terms weigh at most as much as its
    # opposite side's (the information of a shift along them is that of the weaker side)
    band = 2 * max(rms if np.isfinite(rms) else 0.002, 0.001)
    _, so = paired(support)
    factor = np.where(allowed, np.minimum(1.0, so / np.maximum(support, 1e-12)), 0.0)
    out = _terms(p, R, t, p.distances[-1], allowed, factor, band)
    if out is not None:
        Hf, _, used, rms, _, _ = out
    return R, t, used, rms, Hf, allowed


def _frozen_measured(p: FitProblem, R, t, allowed, frozen_t, disp, S, min_flag_support):
    """Shift and standard error along the frozen translation directions ``frozen_t`` (f, 3).

    A frozen direction that ``min_flag_support`` points or more constrain (the 8 mm side of a
    flat bar seen by a dozen points) is measured for the flag only: the last stage again from
    the result, stepping wherever that many points pull; its shift and standard error there can
    flag the member, never enter the reported displacement (inf: still frozen).
    """
    frozen_shift = frozen_t @ disp
    frozen_se = np.full(len(frozen_t), np.inf)
    R2, t2, _, rms2, H2, _ = _solve(p, allowed, min_flag_support, (R, t), p.distances[-1:])
    if not np.any(H2):
        return frozen_shift, frozen_se
    c2, fr2 = _covariance(H2, max(rms2, 0.001) if np.isfinite(rms2) else 1.0, min_flag_support)
    Rb2 = R2.T
    ct = Rb2 @ (S @ c2 @ S)[3:, 3:] @ Rb2.T
    # still frozen at the lower threshold: nothing measured
    still = np.linalg.norm(fr2[3:].T @ (Rb2.T @ frozen_t.T), axis=0) > 0.5 if fr2.size else \
        np.zeros(len(frozen_t), bool)
    frozen_shift = frozen_t @ (-Rb2 @ t2)
    frozen_se = np.where(still, np.inf, np.sqrt(np.maximum(np.einsum("fi,ij,fj->f", frozen_t, ct, frozen_t), 1e-12)))
    return frozen_shift, frozen_se


def _fit_result(p: FitProblem, vertices, R, t, used, rms, Hf, allowed, max_se, min_support,
                min_flag_support) -> MemberFit:
    """The :class:`MemberFit` of the pose (R, t) (scan -> design): displacement, covariance, weak directions."""
    centroid = p.centroid
    # the fit maps scan -> design: y = R x + t.  As-built pose of the design member:
    # p_built = R^T (p_design - c - t) + c
    Rb = R.T
    disp = -Rb @ t
    vb = (vertices - centroid - t) @ R + centroid  # rows: R^T (v - c - t) + c
    # covariance of the fitted parameters (the translation's is marginal over the rotation: a
    # beam's axial shift and its tilt share the end-face points).  The residual RMS is floored at
    # 1 mm: a fit on a handful of points can come out with a tiny RMS by chance
    sigma = max(rms, 0.001) if np.isfinite(rms) else 1.0
    cov6, frozen = _covariance(Hf, sigma, min_support)
    S = np.diag([1 / p.scale] * 3 + [1.0] * 3)
    cov6 = S @ cov6 @ S
    # translation directions that lie (mostly) in the frozen parameter subspace: never fitted
    mw, mv = np.linalg.eigh(frozen[3:] @ frozen[3:].T)
    frozen_t = _signed((Rb @ mv[:, mw > 0.5]).T)
    if len(frozen_t) and min_flag_support < min_support:
        frozen_shift, frozen_se = _frozen_measured(p, R, t, allowed, frozen_t, disp, S, min_flag_support)
    else:
        frozen_shift, frozen_se = frozen_t @ disp, np.full(len(frozen_t), np.inf)
    P = np.eye(3) - frozen_t.T @ frozen_t
    cov = P @ (Rb @ cov6[3:, 3:] @ Rb.T) @ P
    ev, evec = np.linalg.eigh(cov)
    evec = _signed(evec.T).T
    # in the fitted part, weak: standard error above max_se, or fewer than min_support points'
    # worth of information (sigma^2 / variance): a handful of stray points at a beam's end
    # (another member's, in contact) would otherwise "measure" a 15 mm axial shift
    free = np.abs(evec.T @ P @ evec).diagonal() > 0.5
    is_weak = free & (ev > min(max_se ** 2, sigma ** 2 / min_support))
    weak_dirs = np.concatenate([frozen_t, evec[:, is_weak].T])
    # a weak direction known from fewer than min_flag_support points cannot flag the member
    weak_se = np.concatenate([frozen_se,
                              np.where(ev[is_weak] > sigma ** 2 / min_flag_support, np.inf, np.sqrt(ev[is_weak]))])
    # a shift along a direction the visible faces do not constrain is not measured: report zero
    # there (and the direction), rather than noise; the fitted value is kept apart
    weak_shift = np.concatenate([frozen_shift, evec[:, is_weak].T @ disp])
    # in a fixed order (by their main axis): whether a direction came out frozen or weakly
    # fitted, which decides where it was listed, can follow the last bits of the fit
    order = np.argsort(np.argmax(np.abs(weak_dirs), axis=1), kind="stable") if len(weak_dirs) else np.zeros(0, int)
    weak_dirs, weak_se, weak_shift = weak_dirs[order], weak_se[order], weak_shift[order]
    corr = -weak_dirs.T @ (weak_dirs @ disp)
    disp = disp + corr
    vb = vb + corr
    maxd = float(np.linalg.norm(vb - vertices, axis=1).max()) if len(vertices) else float(np.linalg.norm(disp))
    weak = weak_dirs[0] if len(weak_dirs) else np.zeros(3)
    # the standard errors reported are those of the measured part
    P = np.eye(3) - weak_dirs.T @ weak_dirs
    return MemberFit(disp, _rotvec(Rb), maxd, rms, used, weak, weak_dirs, P @ cov @ P, weak_shift, cov6, weak_se)


def fit_member(points: np.ndarray, design_pts: np.ndarray, design_nrm: np.ndarray,
               vertices: np.ndarray, centroid: np.ndarray,
               distances=(0.08, 0.05, 0.03, 0.02, 0.012), iterations: int = 10,
               ridge: float = 1e-3, max_se: float = 0.0006, min_support: float = 20.0,
               min_flag_support: float = 8.0, view: np.ndarray | None = None,
               origin: np.ndarray | None = None, stations: np.ndarray | None = None,
               outline: MemberOutline | None = None, foreign: np.ndarray | None = None,
               min_side: float = 3.0, start: np.ndarray | None = None) -> MemberFit:
    """Rigid fit of a member's scan points onto its design surfaces.

    Point-to-plane inside the design faces; with ``outline``, point-to-surface: a point whose
    projection on the face it matched lies beyond that face's outline (the underside of a flat
    bar moved across its width overhangs its design edge) is also pulled back in the face's plane
    by that distance.  A point inside a face is no evidence about the face's edges (the rest of
    the face may be hidden), so the pull is one-sided; once the fit has brought the scanned
    face's edges onto the design outline, the points just inside an outline edge (within two
    noise sigmas) carry the information about that edge in the normal matrix.  An edge counts
    only when the scan is held from the opposite side too (an outline edge with the opposite
    outward normal also has points at it): a face seen up to one edge only, its other end hidden
    behind another member, does not fix the shift along it, which stays a weak direction.

    Parameters
    ----------
    points : (n, 3) scan points of the member, design frame
    design_pts, design_nrm : (m, 3) the member's design samples and outward normals
    vertices : (v, 3) the member's design mesh vertices (for the largest displacement)
    centroid : (3,) the member's design centroid (rotation centre)
    ridge : Levenberg damping relative to the largest eigenvalue of the normal matrix in the
        wide-gate stages (keeps the early steps short); the last stage is undamped
    max_se : metres; a translation direction whose standard error exceeds this is weak
    min_support : the fit never steps along a parameter direction (rotations scaled by the
        member's half-size) that less than this many points constrain; a translation direction
        carried by less information (residual variance over its variance) is weak too
    min_flag_support : a weak direction with less than this cannot flag the member either
        (its ``weak_se`` is infinite)
    view : optional (3,) unit vector, the mean outward normal of the faces seen nearby (a guess
        of where the scanners stood, used only without ``origin``/``stations``)
    origin : optional (n, 3) design-frame station each point was scanned from (NaN rows: unknown)
    stations : optional (k, 3) design-frame stations (for points whose own station is unknown)
    outline : optional :func:`member_outline` of the member (from its design triangles and
        ``design_pts``): enables the point-to-surface terms
    foreign : optional (n,) bool, points that another member's design surface explains as well
        (the flange of a beam in line with a flat bar's underside, next to its edge): they get
        no term for lying beyond the outline
    min_side : (Tukey-weighted) points an outline side needs at it, and its opposite side too,
        before either counts
    start : optional (3,) design-frame displacement to refine instead of searching: no grid
        search, only the last (narrowest) gate of ``distances`` (the reading of the points on the
        other face of a plate, :mod:`pcrecon.deviation.member_sides`)
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(design_pts)
    x = points - centroid
    if origin is not None or stations is not None:
        view = None
    if start is None:
        t0 = initial_translation(x, centroid, tree, design_pts, design_nrm, view=view, origin=origin,
                                 stations=stations)
    else:
        t0, distances = -np.asarray(start, np.float64), tuple(distances)[-1:]
    scale = max(0.5 * _extent(vertices), 0.05) if len(vertices) else max(0.5 * _extent(points), 0.05)
    # the facing test removes candidates (the far face of a plate): look at a few more
    k_near = 8 if origin is not None or stations is not None else 6
    own = np.ones(len(points), bool) if foreign is None else ~np.asarray(foreign, bool)
    p = FitProblem(points, x, centroid, tree, design_pts, design_nrm, origin, stations, outline, own, scale,
                   k_near, t0, tuple(distances), iterations, ridge)
    R, t, used, rms, Hf, allowed = _fit_pose(p, min_support, min_side)
    return _fit_result(p, vertices, R, t, used, rms, Hf, allowed, max_se, min_support, min_flag_support)


def _signed(rows: np.ndarray) -> np.ndarray:
    """Unit vectors (rows) with their largest component positive.

    An eigenvector's sign is arbitrary: the last bits of a covariance, which follow the order
    of threaded sums, flip it from run to run, and the weak directions reported would with it.
    """
    if not len(rows):
        return rows
    big = rows[np.arange(len(rows)), np.argmax(np.abs(rows), axis=1)]
    return rows * np.where(big < 0, -1.0, 1.0)[:, None]


def _covariance(H: np.ndarray, sigma: float, min_info: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the parameters of a Gauss-Newton fit with normal matrix ``H`` (6, 6).

    ``sigma^2 H^+`` over the eigen-directions with at least ``min_info``; the others are
    frozen (the fit never steps along them: their value is not estimated, so it carries no
    variance here) and returned as the columns of the second array, (6, f).
    """
    if not np.any(H):
        return np.zeros((6, 6)), np.eye(6)
    w, V = np.linalg.eigh(H)
    keep = w >= min_info
    Vk = V[:, keep]
    return sigma ** 2 * (Vk / w[keep]) @ Vk.T, V[:, ~keep]


def vertex_significance(fit: MemberFit, vertices: np.ndarray, centroid: np.ndarray) -> float:
    """Largest vertex displacement minus three of its standard errors, metres.

    A member whose fit tilts it by noise (few points, or a rotation its visible faces barely
    constrain) moves its far vertices by a lot but with an uncertainty as large; this lower
    bound is what the data shows for sure.  Displacement along weak directions is not counted.
    """
    from scipy.spatial.transform import Rotation

    if not len(vertices) or not np.all(np.isfinite(fit.covariance6)):
        return float("nan")
    Rb = Rotation.from_rotvec(fit.rotation).as_matrix()
    vb = (vertices - centroid) @ Rb.T + centroid + fit.displacement
    dv = vb - vertices
    a = vertices - centroid
    # d(vertex) = dw x a + dt: Jacobian [-[a]x, I] per vertex, variance along the displacement
    J = np.zeros((len(a), 3, 6))
    J[:, 0, 1], J[:, 0, 2] = a[:, 2], -a[:, 1]
    J[:, 1, 0], J[:, 1, 2] = -a[:, 2], a[:, 0]
    J[:, 2, 0], J[:, 2, 1] = a[:, 1], -a[:, 0]
    J[:, :, 3:] = np.eye(3)
    n = np.linalg.norm(dv, axis=1)
    u = dv / np.maximum(n, 1e-12)[:, None]
    Ju = np.einsum("vi,vij->vj", u, J)
    var = np.einsum("vj,jk,vk->v", Ju, fit.covariance6, Ju)
    return float(np.max(n - 3 * np.sqrt(np.maximum(var, 0))))
