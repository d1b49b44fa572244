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
are in :mod:`pcrecon.deviation.baselines` (benchmark only).  The alignment primitives (FPFH+RANSAC,
ICP, member consensus, scoring) are in :mod:`pcrecon.deviation.alignment` and importable from here.
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from pcrecon.deviation.alignment import (  # noqa: F401 - the primitives are part of this module's API
    _design_spacing, _dominant_plane, _member_consensus, _o3d_cloud, _voxel_down, coarse_fpfh_ransac,
    dominant_plane_mask, evaluate, facing_icp, fine_icp, kabsch, member_translations, member_translations_icp)
from pcrecon.errors import InvalidParameter, ReconstructionError, require
from pcrecon.geometry.fitting import apply, point_to_plane_system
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
        ``translation_m`` (x, y, z of the design frame, at ``centroid``), ``rotation_rad``
        (about x, y, z); with ``design_element``, each member counted as one observation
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
#: fewest members for the cluster-robust sigma of :func:`pose_uncertainty`: its 6 x 6 middle
#: term is a sum over members and is rank-deficient or erratic with only a few of them (below
#: this the independent-points sigma is reported alone)
MIN_CLUSTER_MEMBERS = 10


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


def pose_uncertainty(T: np.ndarray, scan: np.ndarray, tree, normals: np.ndarray, threshold: float,
                     element: np.ndarray | None = None) -> dict:
    """1-sigma uncertainty of a point-to-plane registration per axis (design frame).

    From the Gauss-Newton Hessian ``H = J^T J`` of the point-to-plane residuals ``r`` of the
    inlier points (``|r| < threshold``), ``Cov = s^2 H^-1`` with ``s^2 = sum r^2 / (n - 6)``;
    rotations about the inliers' centroid.  That takes the points as independent, and the
    residuals of one member are not (its fabrication, its sampling, a move below the trim):
    on IFC-staal's issue-21 protocol poses the translation error was 1.2/1.3/2.2 of that sigma
    (RMS over 10 poses, x/y/z; up to 3.8).  With ``element`` (the design element of every design point of ``tree``)
    the reported sigma is also the cluster-robust one, ``H^-1 (sum_m g_m g_m^T) H^-1`` over
    the members' summed scores ``g_m = J_m^T r_m`` (each member one observation), and the larger of the two
    per axis; the independent-points sigma stays under ``*_independent``.

    Returns
    -------
    dict: ``translation_m`` (3,) sigma along design x, y, z at the centroid; ``rotation_rad`` (3,)
    sigma about x, y, z; ``centroid`` (3,) centred design frame; ``n`` inlier points; ``sigma_m``
    the residual scale; ``cluster_members`` the members of the cluster-robust term (0: not used)
    """
    q = apply(T, scan)
    d, i = tree.query(q, distance_upper_bound=threshold)
    ok = np.isfinite(d)
    qo, nn, io = q[ok], normals[i[ok]], i[ok]
    r = np.einsum("ij,ij->i", tree.data[io] - qo, nn)
    inl = np.abs(r) < threshold
    qo, nn, r, io = qo[inl], nn[inl], r[inl], io[inl]
    if len(r) < 10:
        return {"translation_m": [float("inf")] * 3, "rotation_rad": [float("inf")] * 3, "n": int(len(r))}
    cen = qo.mean(axis=0)
    H, _ = point_to_plane_system(qo - cen, nn, r)
    Hi = np.linalg.pinv(H)
    s2 = float(r @ r) / max(len(r) - 6, 1)
    sd_iid = np.sqrt(np.maximum(np.diag(s2 * Hi), 0))
    sd, n_members = sd_iid, 0
    if element is not None:
        el, inv = np.unique(np.asarray(element)[io], return_inverse=True)
        if len(el) >= MIN_CLUSTER_MEMBERS:
            G = np.zeros((len(el), 6))
            np.add.at(G, inv, np.concatenate([np.cross(qo - cen, nn), nn], axis=1) * r[:, None])
            # the fit's own residuals (facing faces, Tukey weights) sum to zero scores; these,
            # nearest-sample ones, need not: only their scatter over the members counts
            G -= G.mean(axis=0)
            Cc = Hi @ (G.T @ G * len(el) / (len(el) - 1)) @ Hi
            sd, n_members = np.maximum(sd_iid, np.sqrt(np.maximum(np.diag(Cc), 0))), len(el)
    return {"translation_m": sd[3:].tolist(), "rotation_rad": sd[:3].tolist(), "centroid": cen.tolist(),
            "n": int(len(r)), "sigma_m": float(np.sqrt(s2)), "cluster_members": int(n_members),
            "translation_m_independent": sd_iid[3:].tolist(), "rotation_rad_independent": sd_iid[:3].tolist()}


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
    sigma = pose_uncertainty(fine.T, f.Sf[fine.keep], f.tree_f, f.Nf, p.threshold, f.Ef)
    # back to the original frames: x_design = Tf (x_scan - cs) + cd
    T = c.Tout @ fine.T @ c.Tin
    return Registration(T, ff, rf, f"{coarse.method}+{p.fine}", time.perf_counter() - t_all, p.threshold,
                        stages, evidence, sigma)
