"""The whole line-frame method on arrays: SOR, voxels, PCA, candidates, DBSCAN, alpha, lines."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pcrecon.edges.boundary import boundary_points, range_image
from pcrecon.edges.bridge import bridge_creases
from pcrecon.edges.candidates import edge_candidates
from pcrecon.edges.corners import join_corners
from pcrecon.edges.face_ends import face_end_creases
from pcrecon.edges.cluster import dbscan
from pcrecon.edges.faces import extend_segments, snap_to_planes, validate_segments
from pcrecon.edges.features import Features, pca_features
from pcrecon.edges.lines import Segment, dominant_directions, fit_segments, merge_collinear
from pcrecon.edges.preprocess import outliers_and_spacing, voxel_downsample
from pcrecon.edges.refine import refine_clusters
from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.params import Params, param
from pcrecon.progress import Progress, report


@dataclass(frozen=True)
class EdgeParams(Params):
    """Parameters of the line-frame method (metres, counts); validated when made.

    ``voxel=None`` picks 3 cm (the paper's best) or twice the measured spacing
    when the scan is sparser; ``eps=None`` is twice the voxel (the paper's 5-6 cm
    at 3 cm); ``tol=None`` is one voxel.
    """

    what = "edge"

    voxel: float | None = param(None, "m, voxel of the down-sampling; None: max(3 cm, 2 spacings)")
    sor_k: int = param(16, "neighbours of the statistical outlier removal")
    sor_std: float = param(2.0, "outlier: mean neighbour distance above mean + sor_std std")
    k: int = param(10, "neighbours of the PCA features (the paper: 10)")
    mode: str = param("adaptive", "edge-candidate thresholds (pcrecon.edges.candidates.MODES)")
    z: float = param(6.0, "robust deviations above the median curvature of an 'adaptive' candidate")
    eps: float | None = param(None, "m, DBSCAN radius; None: 2 voxels (the paper: 5-6 cm at 3 cm)")
    min_samples: int = param(4, "DBSCAN core points' neighbours, the point included")
    alpha: float = param(0.08, "m, alpha of the cluster refinement")
    refine: str = param("fast", "cluster refinement (pcrecon.edges.refine.METHODS)")
    tol: float | None = param(None, "m, line-fit inlier distance; None: one voxel")
    min_length: float = param(0.3, "m, shortest segment kept")
    min_points: int = param(8, "fewest points of a fitted segment")
    max_gap: float | None = param(None, "m, largest gap along a segment; None: 8 voxels")
    snap: bool = param(True, "snap directions to the dominant axes of the planes")
    snap_angle_deg: float = param(8.0, "degrees, largest angle snapped to an axis")
    boundaries: str = param("auto", "boundary edges: 'on', 'off', 'auto' (with scanner stations)")
    seed: int = param(0, "seed of the line fitting's sampling")

    def validate(self) -> None:
        for name in ("sor_k", "k", "min_samples", "min_points"):
            if int(getattr(self, name)) < 1:
                raise InvalidParameter(f"{name} must be a positive integer, got {getattr(self, name)}")
        for name in ("voxel", "eps", "tol", "max_gap"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise InvalidParameter(f"{name} must be > 0 metres (or left automatic), got {v}")
        from pcrecon.edges.candidates import MODES
        from pcrecon.edges.refine import METHODS

        if self.mode not in MODES:
            raise InvalidParameter(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.refine not in METHODS:
            raise InvalidParameter(f"refine must be one of {METHODS}, got {self.refine!r}")
        if not (np.isfinite(self.z) and self.z > 0):
            raise InvalidParameter(f"z (robust deviations) must be > 0, got {self.z}")
        if self.boundaries not in ("auto", "on", "off"):
            raise InvalidParameter(
                f"boundaries must be 'auto', 'on' or 'off', got {self.boundaries!r}"
            )
        if not (self.alpha > 0 and self.min_length >= 0 and self.sor_std > 0):
            raise InvalidParameter(
                f"alpha and sor_std must be > 0 and min_length >= 0, got {self.alpha}, "
                f"{self.sor_std}, {self.min_length}"
            )


@dataclass(frozen=True, eq=False)
class EdgeResult:
    """Everything the method produced.

    Attributes
    ----------
    segments : list of Segment
    points : (m, 3) float64
        Voxel-down-sampled points (metres, local frame of the input).
    features : Features
        Eigen-features of ``points``.
    candidate : (m,) bool
        Edge candidates (creases or boundaries).
    boundary : (m,) bool
        Boundary points among the candidates (a surface ends in free space).
    labels : (m,) int64
        Cluster after refinement, -1 for none (also -1 for non-candidates).
    axes : (3, 3) float64 or None
        Dominant directions used for snapping.
    voxel, eps, tol : float
        The values used, metres.
    timings : dict of str to float
        Elapsed seconds per stage (and ``total``); ``cpu_<stage>`` the processor
        seconds of this process (all threads).
    n_input, n_kept : int
        Points in and after outlier removal.
    """

    segments: list
    points: np.ndarray
    features: Features
    candidate: np.ndarray
    boundary: np.ndarray
    labels: np.ndarray
    axes: np.ndarray | None
    voxel: float
    eps: float
    tol: float
    timings: dict = field(default_factory=dict)
    n_input: int = 0
    n_kept: int = 0

    def segment_array(self) -> np.ndarray:
        """(s, 2, 3) float64 endpoints."""
        return np.array([[s.p0, s.p1] for s in self.segments], float).reshape(-1, 2, 3)


# An edge seen from afar (a reveal's outer corner through the window, 3-6 m away) is a
# single row of voxels spaced more than eps / 2 apart: each has one neighbour on either
# side, fewer than min_samples, and DBSCAN calls the whole row noise.  Such leftovers are
# clustered again with SPARSE_MIN_SAMPLES (the point and its two neighbours in the row);
# line fitting still needs min_points on one line and min_length, so scattered noise stays out.
# Only boundary points (a face ends in free space): crease leftovers taken too gave one
# more false segment and no more true ones on the offices (seeds 0-3).
SPARSE_MIN_SAMPLES = 3
# A face seen at grazing incidence ending in free space (the floor through a door, ending
# at the wall's outer face) is sampled in rows up to 2 voxels apart (the ground truth's
# "seen well" limit, 6 cm at the 3 cm voxel), crossing the edge at a slant: the boundary
# voxels are the last few of each row, one short streak per row, and the streaks' nearest
# points lie up to a row spacing plus a voxel (centroid placement) apart -- at or beyond
# DBSCAN's 2 voxels.  The edge fell apart into clusters of 4-11 points, each too few or too
# short for a line (validation offices 10, 12, 20: the door's outer floor edge).  Boundary
# points of clusters that cannot give a segment alone (fewer than min_points, or shorter than
# min_length) are re-clustered with the leftovers at SPARSE_EPS_VOXELS.
SPARSE_EPS_VOXELS = 3.0


def _sparse_lines(xyz: np.ndarray, labels: np.ndarray, eps: float, boundary: np.ndarray,
                  min_points: int = 0, min_length: float = 0.0,
                  voxel: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(labels, promoted)``: ``labels`` with the boundary points left as noise clustered again at
    SPARSE_MIN_SAMPLES (new labels after the existing ones).  With ``min_points`` / ``min_length``,
    then the boundary points of clusters with fewer points or a shorter extent and those still
    noise are clustered once more at ``SPARSE_EPS_VOXELS * voxel``; ``promoted``: the labels made
    so (their lines need a face ending along them, :func:`_face_ends_along`)."""
    labels = np.asarray(labels, np.int64).copy()
    none = np.zeros(0, np.int64)
    idx = np.flatnonzero((labels < 0) & boundary)
    if len(idx) >= SPARSE_MIN_SAMPLES:
        sub = dbscan(xyz[idx], eps, SPARSE_MIN_SAMPLES)
        ok = sub >= 0
        labels[idx[ok]] = sub[ok] + (labels.max() + 1 if len(labels) else 0)
    if not (min_points or min_length) or not (labels >= 0).any():
        return labels, none
    k = labels.max() + 1
    own = labels >= 0
    cnt = np.bincount(labels[own], minlength=k)
    lo = np.full((k, 3), np.inf)
    hi = np.full((k, 3), -np.inf)
    np.minimum.at(lo, labels[own], xyz[own])
    np.maximum.at(hi, labels[own], xyz[own])
    small = (cnt < min_points) | (np.linalg.norm(hi - lo, axis=1) < min_length)
    idx = np.flatnonzero(((labels < 0) | (own & small[np.maximum(labels, 0)])) & boundary)
    if len(idx) < SPARSE_MIN_SAMPLES:
        return labels, none
    labels[idx] = -1
    sub = dbscan(xyz[idx], max(eps, SPARSE_EPS_VOXELS * voxel), SPARSE_MIN_SAMPLES)
    ok = sub >= 0
    first = labels.max() + 1
    labels[idx[ok]] = sub[ok] + first
    return labels, np.arange(first, first + (sub.max() + 1 if ok.any() else 0))

# A boundary line is fitted to the centroids of the face's last voxels, up to a voxel inside
# where the face ends: the face's points between the line and its end (office 20's door floor
# edge, fitted 2.6 cm inside: 5 of 47 points) are on neither side, as far as 1.5 voxels
BOUNDARY_SIDE_MARGIN_VOXELS = 1.5


def _face_ends_along(segs: list, promoted: np.ndarray, pts: np.ndarray, normals: np.ndarray,
                     flat: np.ndarray, axes: np.ndarray | None, voxel: float, tol: float,
                     stations: np.ndarray | None) -> list:
    """``segs`` without the lines of clusters re-clustered at SPARSE_EPS_VOXELS (``promoted``)
    along which no scanned face ends (its points on one side only: the test of a corner join,
    :func:`~pcrecon.edges.corners._face_ends`).  At 3 voxels the boundary voxels of a face
    sampled in rows farther apart than the boundary probe (a ceiling seen from afar, the real
    room_scan1) join along each row into lines with the face on both sides, or on neither."""
    from scipy.spatial import cKDTree

    from pcrecon.edges.corners import _face_ends, _frame

    promo = set(promoted.tolist())
    if axes is None or stations is None or len(stations) == 0:
        return [s for s in segs if s.cluster not in promo]
    loc = pts @ axes.T
    nloc = np.abs(normals @ axes.T)
    tree = cKDTree(loc)
    st = np.asarray(stations, float).reshape(-1, 3) @ axes.T
    keep = []
    for s in segs:
        if s.cluster in promo:
            f = _frame(s, axes)
            if f is None:  # off the frame: a row's own slant, not a face's end
                continue
            b, p0, p1 = f
            start = p0 if p0[b] <= p1[b] else p1
            if not _face_ends(loc, nloc, flat, tree, start, b, abs(float(p1[b] - p0[b])), voxel,
                              tol, st, side_margin=BOUNDARY_SIDE_MARGIN_VOXELS):
                continue
        keep.append(s)
    return keep


def _drop_short_oblique(segs: list, axes: np.ndarray, min_length: float, angle: float) -> list:
    """Segments off every dominant direction and shorter than ``2 * min_length`` dropped.

    Where three faces meet (a room's corner under the ceiling, a beam's end) the edge
    points of the creases blur into a blob and line fitting finds short diagonals across
    it; a real oblique edge of that length (a chamfer, a stair nosing seen end-on) is
    rarer than these, and a longer oblique edge is kept.
    """
    out = []
    for s in segs:
        d = (s.p1 - s.p0) / max(s.length, 1e-12)
        if s.length < 2.0 * min_length and np.abs(axes @ d).max() < np.cos(angle):
            continue
        out.append(s)
    return out


# Lines this many voxels apart are one edge found twice: edge points form a band a few
# voxels wide (two clusters of one crease's band, a corner join placed from both anchors),
# and snap_to_planes already treats a face farther than its max_shift (2.5 voxels) as another.
DUPLICATE_VOXELS = 2.5


def _drop_duplicates(segs: list, voxel: float, min_length: float, angle: float) -> list:
    """Segments shorter than ``2 * min_length`` that lie mostly (half their length) within
    :data:`DUPLICATE_VOXELS` of a longer (or, as long, better supported) parallel one dropped.

    Only short ones: a long segment carries its own evidence, and two long parallel edges a
    few centimetres apart (both faces of a thin leaf) are real.
    """
    from pcrecon.edges.evaluate import covered_fraction

    order = sorted(range(len(segs)), key=lambda i: (-segs[i].length, -segs[i].n_points))
    kept: list[int] = []
    cos = np.cos(angle)
    for i in order:
        s = segs[i]
        if s.length < 2.0 * min_length:
            a = np.array([s.p0, s.p1])
            if any(abs(float(s.direction @ segs[k].direction)) >= cos
                   and covered_fraction(a, np.array([segs[k].p0, segs[k].p1]),
                                        DUPLICATE_VOXELS * voxel) >= 0.5 for k in kept):
                continue
        kept.append(i)
    return [segs[i] for i in sorted(kept)]


def extract_edges(xyz: np.ndarray, params: EdgeParams = EdgeParams(), *,
                  stations: np.ndarray | None = None, scan_index: np.ndarray | None = None,
                  crop: np.ndarray | None = None, crop_axes: np.ndarray | None = None,
                  progress: Progress | None = None) -> EdgeResult:
    """Line frame of a point cloud: :func:`preprocess` -> PCA features and candidates ->
    :func:`boundaries` -> DBSCAN -> alpha refinement -> :func:`lines`.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    params : EdgeParams
    stations : (s, 3) float64 or None, metres
        Scanner positions; they let boundary detection reject occlusion shadows
        and sparse sampling.  ``params.boundaries="auto"`` detects boundaries
        only when they are given.
    scan_index : (n,) int or None
        Station of each point (index into ``stations``); without it every
        station's range image is built from all points.
    crop : (2, 3) float64 or None, metres
        Box ``[lo, hi]``: only points inside are used, and the box faces are not
        boundary edges (the cut of a crop is not an edge of the building).
    crop_axes : (3, 3) float64 or None
        Rows: the axes of the frame ``crop`` is given in (``xyz @ crop_axes.T``);
        default the cloud's own axes.
    progress : callable(stage, fraction) or None

    Returns
    -------
    EdgeResult
    """
    params.check()
    xyz, stations, scan_index, crop, crop_axes, inside = _checked_inputs(xyz, stations, scan_index, crop, crop_axes)
    tm: dict[str, float] = {}
    t0, c0 = time.perf_counter(), time.process_time()
    report(progress, "outlier removal", 0.0)
    pre = preprocess(xyz, inside, params, progress)
    _lap(tm, "preprocess", t0, c0)
    t, c = time.perf_counter(), time.process_time()
    report(progress, "PCA features", 0.2)
    feats = pca_features(pre.points, params.k)
    cand = edge_candidates(feats, params.mode, params.z)
    axes = dominant_directions(feats.normals, feats.planarity) if params.snap else None
    _lap(tm, "features", t, c)
    t, c = time.perf_counter(), time.process_time()
    use_b = params.boundaries == "on" or (params.boundaries == "auto" and stations is not None)
    if use_b:
        report(progress, "boundaries", 0.35)
    bmask = (boundaries(xyz, pre, feats, cand, axes, stations, scan_index, crop, crop_axes) if use_b
             else np.zeros(len(pre.points), bool))
    # creases whose second face is seen at grazing incidence look flat to PCA
    fmask = face_end_creases(pre.points, feats.normals, feats.directions, ~cand.mask & ~bmask,
                             pre.voxel, pre.tree, axes)
    edge_mask = cand.mask | bmask | fmask
    _lap(tm, "boundaries", t, c)
    t, c = time.perf_counter(), time.process_time()
    report(progress, "DBSCAN", 0.45)
    pts, voxel = pre.points, pre.voxel
    eps = params.eps or 2.0 * voxel
    cidx = np.flatnonzero(edge_mask)
    lab_c = dbscan(pts[cidx], eps, params.min_samples)
    _lap(tm, "cluster", t, c)
    t, c = time.perf_counter(), time.process_time()
    report(progress, "alpha-shape refinement", 0.6)
    lab_c = refine_clusters(pts[cidx], lab_c, params.alpha, params.refine, params.min_samples)
    lab_c, promoted = _sparse_lines(pts[cidx], lab_c, eps, bmask[cidx], params.min_points,
                                    params.min_length, voxel)
    labels = np.full(len(pts), -1, np.int64)
    labels[cidx] = lab_c
    _lap(tm, "refine", t, c)
    t, c = time.perf_counter(), time.process_time()
    report(progress, "line fitting", 0.7)
    tol = params.tol or 1.0 * voxel
    segs = lines(pts, feats, cand, bmask, cidx, lab_c, axes, voxel, tol, params, stations, fmask,
                 promoted)
    _lap(tm, "lines", t, c)
    tm["total"] = time.perf_counter() - t0
    tm["cpu_total"] = time.process_time() - c0
    report(progress, "done", 1.0)
    return EdgeResult(segs, pts, feats, edge_mask, bmask, labels, axes, float(voxel), float(eps),
                      float(tol), tm, len(xyz), int(pre.keep.sum()))


def _lap(tm: dict, name: str, t: float, c: float) -> None:
    """Elapsed and processor seconds of a stage since ``t``, ``c``."""
    tm[name] = time.perf_counter() - t
    tm[f"cpu_{name}"] = time.process_time() - c


def _checked_inputs(xyz, stations, scan_index, crop, crop_axes) -> tuple:
    """The inputs as arrays, and the mask of the points inside ``crop``; raises on bad input."""
    xyz = np.asarray(xyz, float)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 50:
        raise InvalidPointCloud(
            f"the edges method needs an (n, 3) cloud of at least 50 points, got shape {xyz.shape}"
        )
    if not np.isfinite(xyz).all():
        raise InvalidPointCloud("the cloud has NaN or infinite coordinates; remove them first")
    if stations is not None:
        stations = np.asarray(stations, float).reshape(-1, 3)
        if not np.isfinite(stations).all():
            raise InvalidParameter("scanner stations must be finite (x, y, z) metres")
    if scan_index is not None:
        scan_index = np.asarray(scan_index).reshape(-1)
        if len(scan_index) != len(xyz):
            raise InvalidParameter(
                f"scan_index has {len(scan_index)} values for {len(xyz)} points"
            )
    inside = np.ones(len(xyz), bool)
    if crop is not None:
        crop = np.asarray(crop, float).reshape(2, 3)
        if not (np.isfinite(crop).all() and (crop[1] > crop[0]).all()):
            raise InvalidParameter(f"crop must be [lo, hi] with lo < hi, got {crop.tolist()}")
        if crop_axes is not None:
            crop_axes = np.asarray(crop_axes, float).reshape(3, 3)
            if not np.allclose(crop_axes @ crop_axes.T, np.eye(3), atol=1e-6):
                raise InvalidParameter("crop_axes must be an orthonormal 3 x 3 matrix (rows = axes)")
        cl = xyz if crop_axes is None else xyz @ crop_axes.T
        inside = np.all((cl >= crop[0]) & (cl <= crop[1]), axis=1)
        if inside.sum() < 50:
            raise InvalidPointCloud(
                f"only {int(inside.sum())} points lie inside the crop box {crop.tolist()}"
            )
    return xyz, stations, scan_index, crop, crop_axes, inside


@dataclass(frozen=True, eq=False)
class Preprocessed:
    """The cloud after outlier removal and voxel down-sampling.

    keep : (n,) bool, input points kept; kept : (n_kept, 3) those points; tree : cKDTree of
    ``kept``; voxel : the voxel used (m); points : (m, 3) float64 voxel centroids.
    """

    keep: np.ndarray
    kept: np.ndarray
    tree: object
    voxel: float
    points: np.ndarray


def preprocess(xyz: np.ndarray, inside: np.ndarray, params: EdgeParams,
               progress: Progress | None = None) -> Preprocessed:
    """Statistical outlier removal (inside the crop), the voxel and the voxel centroids."""
    keep = np.zeros(len(xyz), bool)
    keep[inside], spacing, raw_tree = outliers_and_spacing(xyz[inside], k=params.sor_k,
                                                           std_ratio=params.sor_std,
                                                           return_tree=True)
    x = xyz[keep]
    voxel = params.voxel
    if voxel is None:
        voxel = max(0.03, 2.0 * spacing) if np.isfinite(spacing) else 0.03
    report(progress, "voxel down-sampling", 0.1)
    pts, _ = voxel_downsample(x, voxel)
    if len(pts) <= params.k:
        raise InvalidPointCloud(
            f"only {len(pts)} voxels of {voxel:.3f} m remain, fewer than k={params.k}; "
            "use a smaller --voxel"
        )
    return Preprocessed(keep, x, raw_tree, voxel, pts)


def boundaries(xyz, pre: Preprocessed, feats, cand, axes, stations, scan_index, crop, crop_axes) -> np.ndarray:
    """(m,) bool boundary points among the voxels (a surface ends in free space)."""
    images = None
    if stations is not None and len(stations):
        images = []
        # every return is evidence of a surface, outliers included: use the raw points
        for i, o in enumerate(stations):
            own = xyz if scan_index is None else xyz[scan_index == i]
            if len(own) >= 10:
                images.append(range_image(own, o))
    bmask, _ = boundary_points(pre.points, feats.normals, feats.directions, pre.voxel, raw=pre.kept,
                               raw_tree=pre.tree, axes=axes,
                               images=images, planar=~cand.mask, crop=crop,
                               crop_axes=crop_axes)
    return bmask


def lines(pts, feats, cand, bmask, cidx, lab_c, axes, voxel: float, tol: float, params: EdgeParams,
          stations: np.ndarray | None = None, face_ends: np.ndarray | None = None,
          promoted: np.ndarray | None = None) -> list:
    """Segments of the refined clusters: fit, merge, validate, snap, extend, bridge, filter,
    join corners (with ``stations``).  ``face_ends``: the crease points of
    :func:`~pcrecon.edges.face_ends.face_end_creases` (edge points, yet planar: face evidence)."""
    edge_mask = cand.mask | bmask
    if face_ends is not None:
        edge_mask = edge_mask | face_ends
    max_gap = params.max_gap or 8.0 * voxel
    ok = lab_c >= 0
    # pieces may be shorter than min_length here: extension and merging lengthen them,
    # and the final filter applies min_length
    segs = fit_segments(pts[cidx][ok], lab_c[ok], axes=axes, tol=tol, min_points=params.min_points,
                        min_length=0.6 * params.min_length, max_gap=max_gap,
                        snap_angle=np.radians(params.snap_angle_deg),
                        boundary=bmask[cidx][ok], seed=params.seed)
    if promoted is not None and len(promoted):
        segs = _face_ends_along(segs, promoted, pts, feats.normals, ~cand.mask, axes, voxel, tol,
                                stations)
    up = axes[2] if axes is not None else None
    segs = merge_collinear(segs, tol=1.5 * tol, max_gap=max_gap, up=up)
    # boundary points lie on their plane (their normals are good); crease points do not
    flat = ~cand.mask
    segs = validate_segments(segs, pts, feats.normals, flat, voxel)
    if axes is not None:
        segs = snap_to_planes(segs, pts, feats.normals, flat, axes, voxel)
    segs = extend_segments(segs, pts[edge_mask], tol, 2.0 * voxel)
    # collinear pieces bridge gaps of up to 1.5 max_gap (thin candidate bands break up;
    # openings and pillars are wider than that)
    segs = merge_collinear(segs, tol=1.5 * tol, max_gap=max_gap,
                           up=axes[2] if axes is not None else None, corners=True)
    segs = bridge_creases(segs, pts, feats.normals, flat, voxel, tol=tol, up=up)
    segs = [s for s in segs if s.length >= params.min_length]
    if axes is not None:
        segs = _drop_short_oblique(segs, axes, params.min_length,
                                   np.radians(params.snap_angle_deg))
    # checked again where they now lie: extension, merging and bridging lengthened and
    # moved them (a 0.26 m piece checked before became a 0.37 m line on a flat ceiling)
    segs = validate_segments(segs, pts, feats.normals, flat, voxel,
                             faceless_below=2.0 * params.min_length)
    if axes is not None:
        segs = join_corners(segs, pts, feats.normals, flat, axes, voxel, tol=tol,
                            min_length=params.min_length, stations=stations, up=up)
    return _drop_duplicates(segs, voxel, params.min_length, np.radians(params.snap_angle_deg))
