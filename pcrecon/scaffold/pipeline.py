"""The scaffold detection pipeline: stages in order, no file I/O."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.params import Params, param
from pcrecon.progress import Progress, report

#: labelled.laz classification codes (ASPRS 2 ground, 6 building; 64+ user range)
CODE_UNASSIGNED, CODE_GROUND, CODE_BUILDING = 1, 2, 6
CODE_TUBE, CODE_TOEBOARD, CODE_PLANK, CODE_SCAFFOLD_OTHER = 64, 65, 66, 67
CODE_NAMES = {CODE_UNASSIGNED: "unassigned", CODE_GROUND: "ground", CODE_BUILDING: "building",
              CODE_TUBE: "tube", CODE_TOEBOARD: "toeboard", CODE_PLANK: "plank",
              CODE_SCAFFOLD_OTHER: "scaffold other"}
SCAFFOLD_CODES = (CODE_TUBE, CODE_TOEBOARD, CODE_PLANK, CODE_SCAFFOLD_OTHER)


@dataclass(frozen=True)
class ScaffoldParams(Params):
    """Parameters of :func:`detect_scaffold` (metres), on the common base
    (:class:`pcrecon.params.Params`: validated when made, :meth:`from_dict`)."""

    what = "scaffold"

    voxel: float = param(0.04, "voxel edge, m (seed 002: 4 cm, the tube radius)")
    pixel: float = param(0.15, "counting-image pixel, m (about three tube diameters)")
    min_height: float = param(1.2, "height of the structure selected as the main body, m")
    plane_threshold: float = param(0.05, "RANSAC inlier distance of the facade planes, m")
    radius_prior: float = param(0.04, "tube radius prior, m (seed 002: 4 cm); the prior of the radius shared "
                                      "by the scaffold's tubes (pcrecon.scaffold.sections.shared_radius, "
                                      "data-dominated when a scaffold has more than a few tubes)")
    radius_prior_sd: float = param(0.015, "spread of the tube radius prior, m")
    toeboard_thickness: float = param(0.03, "fixed toeboard thickness, m (a 3 cm board cannot be measured "
                                            "under 1-2 cm noise)")
    seed: int = param(0, "RANSAC seed")

    def validate(self) -> None:
        self._positive("voxel", "pixel", "min_height", "plane_threshold", "radius_prior",
                       "radius_prior_sd", "toeboard_thickness", unit="m")
        self._require(isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool),
                      f"scaffold parameter 'seed' must be an integer, got {self.seed!r}")


@dataclass(frozen=True, eq=False)
class Prepared:
    """Output of the geometric stages before classification."""

    vox: object
    facades: tuple
    members: tuple  # per facade: indices into vox.centres
    usz: tuple  # per facade: (k, 3) facade coordinates of those voxels
    support: tuple  # per facade: indices of the voxels neighbourhoods come from
    main_body: np.ndarray
    image: object


def prepare(xyz: np.ndarray, params: ScaffoldParams, progress: Progress | None = None) -> Prepared:
    """Filter, voxelise, select the main body, find and group vertical planes."""
    from pcrecon.scaffold.filter import select_main_body, voxelise
    from pcrecon.scaffold.planes import group_facades, vertical_planes

    report(progress, "filtering and voxel grid", 0.02)
    vox = voxelise(xyz, params.voxel)
    report(progress, "selecting the main building body", 0.1)
    body, image = select_main_body(vox, params.pixel, params.min_height)
    if body.sum() < 100:
        raise ReconstructionError(
            "no structure taller than {:.1f} m found in the scan (no building wall or "
            "scaffold); scaffold detection needs a scan of a facade".format(params.min_height))
    report(progress, "vertical planes", 0.15)
    pts = vox.centres[body]
    min_inl = max(150, int(0.01 * len(pts)))
    planes = vertical_planes(pts, params.plane_threshold, min_inliers=min_inl, seed=params.seed)
    facades = [f for f in group_facades(pts, planes)
               if np.ptp(f.u_range) >= 1.5 and np.ptp(f.z_range) >= 1.5]
    if not facades:
        raise ReconstructionError("no vertical building surface of at least 1.5 x 1.5 m found")
    taken = np.zeros(len(vox.centres), bool)
    members, uszs, support = [], [], []
    for f in facades:
        usz = f.local(vox.centres)
        m = f.zone(usz) & ~taken
        taken |= m
        idx = np.flatnonzero(m)
        members.append(idx)
        uszs.append(usz[idx])
        # neighbourhoods reach 0.6 m past the zone: no artificial edge at its border
        support.append(np.flatnonzero(f.zone(usz, margin=0.95) | m))
    return Prepared(vox, tuple(facades), tuple(members), tuple(uszs), tuple(support), body, image)


def has_scaffold(facade) -> bool:
    """A facade carries a scaffold when the plane grouping found a row in front of it."""
    return facade.inner is not None or facade.outer is not None


def voxel_labels(vox, point_labels: np.ndarray, n_classes: int = 4) -> np.ndarray:
    """Majority label of the points of each voxel, (m,) int64."""
    ok = vox.inverse >= 0
    m = len(vox.centres)
    counts = np.bincount(vox.inverse[ok] * n_classes + point_labels[ok].astype(np.int64),
                         minlength=m * n_classes).reshape(m, n_classes)
    return np.argmax(counts, axis=1)


def training_data(scenes, feature_set: str, params: ScaffoldParams | dict | None = None, *,
                  per_class: int = 4000, seed: int = 0):
    """Features and ground-truth classes of the facade voxels of generated scenes.

    At most ``per_class`` voxels per class and scene are kept (a deterministic
    random subset) so that rare classes (toeboards) are not swamped.
    """
    from pcrecon.scaffold.features import point_features

    params = ScaffoldParams.coerce(params)
    rng = np.random.default_rng(seed)
    Xs, ys = [], []
    for scene in scenes:
        prep = prepare(scene.cloud.xyz, params)
        lab = voxel_labels(prep.vox, scene.cloud.attributes["gt_class"])
        for f, idx, usz, sup in zip(prep.facades, prep.members, prep.usz, prep.support):
            if len(idx) < 50 or not has_scaffold(f):
                continue
            X = point_features(prep.vox.centres[idx], usz, f, params.voxel, feature_set,
                               support=prep.vox.centres[sup])
            y = lab[idx]
            for c in range(4):
                sel = np.flatnonzero(y == c)
                if len(sel) > per_class:
                    sel = np.sort(rng.choice(sel, per_class, replace=False))
                Xs.append(X[sel])
                ys.append(y[sel])
    return np.vstack(Xs), np.concatenate(ys)


@dataclass(frozen=True, eq=False)
class ScaffoldResult:
    """Everything :func:`detect_scaffold` found.

    Parameters
    ----------
    tubes, toeboards : tuples of :class:`~pcrecon.scaffold.tubes.Tube` /
        :class:`~pcrecon.scaffold.toeboards.Toeboard` (cloud's local frame).
    facades : tuple of :class:`~pcrecon.scaffold.planes.Facade`
    labels : (n,) uint8
        Per input point class code (:data:`CODE_NAMES`).
    seed_class : (n,) int8
        Random-forest class of the point's voxel (0 scatter, 1 plane, 2 toeboard,
        3 tube), -1 when filtered out or outside every facade.
    element : (n,) int32
        Index of the tube (or ``len(tubes) +`` index of the toeboard) a point lies
        on, -1 for none.
    noise : float
        Noise standard deviation estimated on the building surface, metres.
    """

    tubes: tuple
    toeboards: tuple
    facades: tuple
    labels: np.ndarray
    seed_class: np.ndarray
    element: np.ndarray
    noise: float
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    crs: str | None = None
    stats: dict = field(default_factory=dict)

    @property
    def scaffold_mask(self) -> np.ndarray:
        """(n,) bool: points of the scaffold (removed from ``building_only``)."""
        return np.isin(self.labels, SCAFFOLD_CODES)


def _noise_model(usz_raw: np.ndarray, plane_mask: np.ndarray):
    """Local noise std from building-surface points (robust spread across the wall).

    Returns (callable usz -> sigma, global sigma).
    """
    from scipy.spatial import cKDTree

    wall = usz_raw[plane_mask & (np.abs(usz_raw[:, 1]) < 0.1)]
    if len(wall) < 50:
        return (lambda p: 0.015), 0.015
    s = wall[:, 1]
    glob = float(1.4826 * np.median(np.abs(s - np.median(s))))
    tree = cKDTree(wall[:, [0, 2]])
    k = min(300, len(wall))

    def sigma(p):
        _, ii = tree.query(np.asarray(p)[[0, 2]], k=k)
        v = s[ii]
        # the wall is planar only locally: centre on the local median
        return float(np.clip(1.4826 * np.median(np.abs(v - np.median(v))), 0.002, 0.05))

    return sigma, glob


def detect_scaffold(cloud, params: ScaffoldParams | dict | None = None, *, model=None,
                    progress: Progress | None = None) -> ScaffoldResult:
    """Detect and reconstruct the scaffold in front of the facades of ``cloud``.

    Parameters
    ----------
    cloud : PointCloud
    params : ScaffoldParams or dict of overrides, optional
    model : Forest or None (keyword only, as ``progress``)
        Classifier (default: the shipped model).
    progress : callback (stage, fraction)
    """
    import time

    from pcrecon.scaffold import classify

    params = ScaffoldParams.coerce(params)
    forest = model if model is not None else classify.load()
    timings = {}
    t = time.perf_counter()
    xyz = cloud.xyz
    prep = prepare(xyz, params, progress)
    timings["prepare_s"] = time.perf_counter() - t
    vox = prep.vox
    n = len(xyz)
    t = time.perf_counter()
    vcls, vfac = _classify_voxels(prep, params, forest, progress)
    timings["classify_s"] = time.perf_counter() - t
    ok = vox.inverse >= 0
    seed_class = np.full(n, -1, np.int8)
    seed_class[ok] = vcls[vox.inverse[ok]]
    pfac = np.full(n, -1, np.int32)
    pfac[ok] = vfac[vox.inverse[ok]]

    labels = np.full(n, CODE_UNASSIGNED, np.uint8)
    element = np.full(n, -1, np.int32)
    tubes, boards = [], []
    sigmas = []
    t = time.perf_counter()
    for k, f in enumerate(prep.facades):
        report(progress, f"reconstructing facade {k + 1}/{len(prep.facades)}", 0.6 + 0.3 * k / len(prep.facades))
        pi = np.flatnonzero(pfac == k)
        if len(pi) == 0:
            continue
        ft, fb, lab, el, glob = _facade_elements(xyz, pi, seed_class[pi], f, prep.members[k], prep.usz[k],
                                                 vcls, params, len(tubes), len(boards))
        sigmas.append(glob)
        tubes.extend(ft)
        boards.extend(fb)
        labels[pi] = lab
        element[pi] = el
    nt = len(tubes)
    b = element <= -2
    element[b] = nt + (-2 - element[b])
    timings["reconstruct_s"] = time.perf_counter() - t
    report(progress, "done", 1.0)
    stats = dict(points=n, voxels=len(vox.centres), main_body_voxels=int(prep.main_body.sum()),
                 facades=len(prep.facades), tubes=len(tubes), toeboards=len(boards),
                 feature_set=forest.feature_set, **{k: round(v, 3) for k, v in timings.items()})
    if not tubes and not boards:
        # an empty result is an answer (a bare facade) or a miss (a scaffold too sparsely seen):
        # the outputs and the command say which evidence it rests on, never silently nothing
        rows = sum(1 for f in prep.facades if has_scaffold(f))
        stats["notes"] = [f"no scaffold tube or toeboard modelled: {len(prep.facades)} facade(s) found, "
                          f"{rows} with a scaffold row in front of it"
                          + ("" if rows else " (none there, or its tubes too sparsely seen to form a row)")]
    return ScaffoldResult(tuple(tubes), tuple(boards), prep.facades, labels, seed_class, element,
                          float(np.median(sigmas)) if sigmas else 0.0, np.asarray(cloud.offset),
                          cloud.crs, stats)


def _classify_voxels(prep: Prepared, params: ScaffoldParams, forest, progress) -> tuple[np.ndarray, np.ndarray]:
    # class (-1: none) and facade index of every voxel in front of a facade with a scaffold row
    from pcrecon.scaffold.features import point_features

    vox = prep.vox
    vcls = np.full(len(vox.centres), -1, np.int8)
    vfac = np.full(len(vox.centres), -1, np.int32)
    for k, (f, idx, usz, sup) in enumerate(zip(prep.facades, prep.members, prep.usz, prep.support)):
        report(progress, f"classifying facade {k + 1}/{len(prep.facades)}", 0.3 + 0.3 * k / len(prep.facades))
        if len(idx) < 50 or not has_scaffold(f):
            continue  # no scaffold row in front of this wall: nothing to classify
        X = point_features(vox.centres[idx], usz, f, params.voxel, forest.feature_set,
                           support=vox.centres[sup])
        vcls[idx] = forest.predict(X)
        vfac[idx] = k
    return vcls, vfac


def _facade_elements(xyz, pi, sc, f, vi, vq, vcls, params: ScaffoldParams, base_t: int, base_b: int):
    """Tubes and toeboards of one facade and the labels of its points.

    ``pi``: the facade's points, ``sc`` their seed classes, ``vi``/``vq`` its voxels and
    their facade coordinates.  Returns (tubes, toeboards, labels, elements, noise):
    elements index the tubes from ``base_t``; boards are ``-2 - (base_b + j)``, resolved
    once all tubes are known."""
    from pcrecon.scaffold.structure import sparse_transoms
    from pcrecon.scaffold.toeboards import reconstruct_toeboards
    from pcrecon.scaffold.tubes import reconstruct_tubes

    usz = f.local(xyz[pi])
    sigma, glob = _noise_model(usz, sc == 1)
    vc = vcls[vi]
    ft = reconstruct_tubes(vq[vc == 3], usz[sc == 3], sigma, f, params.voxel,
                           params.radius_prior, params.radius_prior_sd, params.seed,
                           planes=usz[sc == 1])
    if any(tb.radius_evidence.get("noise_model") == "range" for tb in ft):
        near = f.zone(f.local(xyz))
        ft = ft + sparse_transoms(f.local(xyz[near]), ft, f, glob)
    std = np.array([f.local(np.vstack([tb.start]))[0, :2] for tb in ft if tb.role == "standard"]
                   ).reshape(-1, 2)
    # a laser's range noise lies across a board facing it: its face keeps sharp edges
    lat = [tb.radius_evidence["lateral_noise_m"] for tb in ft
           if "lateral_noise_m" in tb.radius_evidence]
    in_plane = float(np.hypot(lat[0], 0.3 * glob)) if lat else None
    fb = reconstruct_toeboards(vq[vc == 2], usz[sc == 2], sigma, f, std, params.voxel,
                               params.toeboard_thickness, planes=usz[sc == 1],
                               in_plane_sigma=in_plane)
    lab, el = _point_labels(usz, sc, f, ft, fb, glob, base_t, base_b)
    return ft, fb, lab, el, glob


def _point_labels(usz, sc, f, ft, fb, glob, base_t: int, base_b: int):
    # per-point labels from the class and the facade geometry; points explained by a
    # reconstructed element take its class (and its index)
    lab = np.full(len(usz), CODE_UNASSIGNED, np.uint8)
    s, z = usz[:, 1], usz[:, 2]
    scaffold_zone = s > 0.2
    lab[(sc == 1) & ~scaffold_zone] = CODE_BUILDING
    lab[(sc == 1) & scaffold_zone] = CODE_PLANK
    lab[(sc == 1) & (z < f.z_range[0] + 0.15)] = CODE_GROUND
    lab[(sc == 0) & scaffold_zone] = CODE_SCAFFOLD_OTHER
    lab[sc == 2] = CODE_TOEBOARD
    lab[sc == 3] = CODE_TUBE
    el = np.full(len(usz), -1, np.int32)
    for j, tb in enumerate(ft):
        a, b = f.local(np.vstack([tb.start, tb.end]))
        d = b - a
        L = np.linalg.norm(d)
        d /= L
        r = usz - a
        tt = r @ d
        dist = np.linalg.norm(r - np.outer(tt, d), axis=1)
        m = (tt > -0.02) & (tt < L + 0.02) & (dist < tb.radius + 2.5 * glob) & (sc != 2)
        lab[m] = CODE_TUBE
        el[m] = base_t + j
    for j, bd in enumerate(fb):
        c = f.local(bd.centre[None])[0]
        R = np.column_stack([f.u, f.normal, [0, 0, 1.0]])
        ax = bd.axes @ R  # world -> facade directions
        rel = (usz - c) @ ax.T
        half = bd.size / 2 + np.array([0.02, 2 * glob, 2.5 * glob])
        m = np.all(np.abs(rel) < half, axis=1) & (sc != 3)
        lab[m] = CODE_TOEBOARD
        el[m] = -2 - (base_b + j)  # resolved after all tubes are known
    return lab, el
