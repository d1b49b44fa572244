"""Straight line segments from clustered edge points.

The paper stops at a point line frame; users need vector lines.  Each DBSCAN
cluster (a door frame, a room corner, a beam) holds several edges, so segments
are found by a direction-guided sequential RANSAC: every hypothesis is a seed
point with its local edge direction (principal axis of its neighbouring edge
points, snapped to a dominant direction of the scan when it is Manhattan);
the best-supported line is refined by least squares, split at gaps along its
length, and its points are removed before the next one.  Collinear pieces
(also across clusters) are merged at the end.

Everything inside one RANSAC round is vectorized over (hypotheses x points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True, eq=False)
class Segment:
    """One straight 3D edge segment.

    Attributes
    ----------
    p0, p1 : (3,) float64, metres
        Endpoints.
    n_points : int
        Supporting edge points.
    residual : float, metres
        RMS distance of the supporting points to the line.
    cluster : int
        DBSCAN cluster it came from (the largest one when merged; -1 for an edge joined
        between the corners of others, :mod:`~pcrecon.edges.corners`).
    kind : str
        ``"vertical"``, ``"horizontal"`` or ``"oblique"`` (the DXF layer).
    snapped : bool
        Whether the direction was snapped to a dominant direction.
    edge_type : str
        ``"crease"`` (two scanned faces meet) or ``"boundary"`` (a face ends in free
        space), by the majority of its supporting points.
    """

    p0: np.ndarray
    p1: np.ndarray
    n_points: int
    residual: float
    cluster: int
    kind: str
    snapped: bool
    edge_type: str = "crease"

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.asarray(self.p1) - np.asarray(self.p0)))

    @property
    def direction(self) -> np.ndarray:
        d = np.asarray(self.p1) - np.asarray(self.p0)
        return d / max(np.linalg.norm(d), 1e-12)

    def as_dict(self) -> dict:
        return {
            "p0": [float(v) for v in self.p0],
            "p1": [float(v) for v in self.p1],
            "length": self.length,
            "n_points": int(self.n_points),
            "residual": float(self.residual),
            "cluster": int(self.cluster),
            "kind": self.kind,
            "edge_type": self.edge_type,
            "snapped": bool(self.snapped),
        }


def _kind(d: np.ndarray, up: np.ndarray) -> str:
    c = abs(float(np.dot(d, up)))
    if c > np.cos(np.radians(10)):
        return "vertical"
    if c < np.sin(np.radians(10)):
        return "horizontal"
    return "oblique"


def dominant_directions(
    normals: np.ndarray, planarity: np.ndarray, min_planarity: float = 0.5, min_share: float = 0.6
) -> np.ndarray | None:
    """Manhattan frame of a scan from the normals of its planar points.

    The vertical is taken as z (terrestrial scans are levelled); the two
    horizontal axes come from the circular mean of four times the azimuth of the
    wall normals.  Returns None when fewer than ``min_share`` of the planar
    normals, or of the wall normals alone, lie within 10 degrees of the frame
    (not a Manhattan scan).

    Returns
    -------
    (3, 3) float64 or None
        Rows are unit axes (x', y', z).
    """
    pl = planarity > min_planarity
    n = normals[pl]
    if len(n) < 50:
        return None
    walls = n[np.abs(n[:, 2]) < 0.2]
    if len(walls) < 20:
        return None
    az = np.arctan2(walls[:, 1], walls[:, 0])
    theta = np.angle(np.exp(4j * az).mean()) / 4.0
    axes = np.array([[np.cos(theta), np.sin(theta), 0.0], [-np.sin(theta), np.cos(theta), 0.0],
                     [0.0, 0.0, 1.0]])
    close = np.cos(np.radians(10))
    share = (np.abs(n @ axes.T).max(axis=1) > close).mean()
    # the floor alone must not make a scan Manhattan: the walls must agree too
    wall_share = (np.abs(walls @ axes[:2].T).max(axis=1) > close).mean()
    return axes if share >= min_share and wall_share >= min_share else None


def local_directions(xyz: np.ndarray, k: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Principal direction and linearity of each edge point among its k nearest edge points.

    Returns
    -------
    dirs : (n, 3) float64 unit vectors
    linearity : (n,) float64 in [0, 1]
    """
    from scipy.spatial import cKDTree

    from pcrecon.geometry.neighbourhoods import neighbourhood_pca

    n = len(xyz)
    k = int(min(k, n))
    if k < 3:
        return np.tile([1.0, 0.0, 0.0], (n, 1)), np.zeros(n)
    _, idx = cKDTree(xyz).query(xyz, k=k, workers=-1)
    w, v = neighbourhood_pca(xyz, idx)
    lin = (w[:, 2] - w[:, 1]) / np.maximum(w[:, 2], 1e-18)
    return v[:, :, 2], lin


def _snap(d: np.ndarray, axes: np.ndarray | None, max_angle: float) -> tuple[np.ndarray, bool]:
    if axes is None:
        return d, False
    c = axes @ d
    i = int(np.argmax(np.abs(c)))
    if abs(c[i]) >= np.cos(max_angle):
        return axes[i] * np.sign(c[i]), True
    return d, False


def _fit(points: np.ndarray, axes, max_angle) -> tuple[np.ndarray, np.ndarray, bool]:
    c = points.mean(axis=0)
    d = points - c
    w, v = np.linalg.eigh(d.T @ d)
    direction, snapped = _snap(v[:, 2], axes, max_angle)
    return c, direction, snapped


def fit_segments(
    xyz: np.ndarray,
    labels: np.ndarray,
    *,
    axes: np.ndarray | None = None,
    tol: float = 0.04,
    min_points: int = 8,
    min_length: float = 0.3,
    max_gap: float = 0.12,
    snap_angle: float = np.radians(8.0),
    hypotheses: int = 48,
    k_dir: int = 12,
    boundary: np.ndarray | None = None,
    seed: int = 0,
) -> list[Segment]:
    """Robust line segments of every cluster.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
        Clustered edge points.
    labels : (n,) int
        Cluster of each point, -1 for noise (ignored).
    axes : (3, 3) float64 or None
        Dominant directions to snap to (:func:`dominant_directions`).
    tol : float, metres
        Inlier distance to a line (about the half width of an edge band).
    min_points : int
        Minimum support of a segment.
    min_length : float, metres
        Shorter segments are dropped.
    max_gap : float, metres
        A line's inliers are split where consecutive ones are farther apart.
    snap_angle : float, radians
        Directions within this angle of a dominant direction are snapped to it.
    hypotheses : int
        RANSAC hypotheses per round.
    k_dir : int
        Neighbours for the local edge direction.
    boundary : (n,) bool or None
        Boundary points (the rest are creases); sets each segment's ``edge_type``.
    seed : int

    Returns
    -------
    list of Segment
    """
    if not tol > 0 or not min_length >= 0 or not max_gap > 0:
        raise InvalidParameter(
            f"tol, max_gap must be > 0 and min_length >= 0 metres, got {tol}, {max_gap}, {min_length}"
        )
    xyz = np.asarray(xyz, float)
    labels = np.asarray(labels)
    rng = np.random.default_rng(seed)
    up = axes[2] if axes is not None else np.array([0.0, 0.0, 1.0])
    out: list[Segment] = []
    is_bnd = np.zeros(len(xyz), bool) if boundary is None else np.asarray(boundary, bool)
    fit = _LineFit(axes, tol, min_points, min_length, max_gap, snap_angle, hypotheses, up)
    for lab in np.unique(labels[labels >= 0]):
        P = xyz[labels == lab]
        BP = is_bnd[labels == lab]
        if len(P) < min_points:
            continue
        out += _cluster_segments(P, BP, int(lab), fit, k_dir, rng)
    return out


#: a point supports a line only when its local direction is within this of the line's
COMPATIBLE_ANGLE_DEG = 30.0
#: RANSAC rounds per cluster (each takes one line out; a cluster rarely holds more than ~20 edges)
MAX_ROUNDS = 200


@dataclass(frozen=True, eq=False)
class _LineFit:
    """The options of :func:`fit_segments` that every cluster uses (see there)."""

    axes: np.ndarray | None
    tol: float
    min_points: int
    min_length: float
    max_gap: float
    snap_angle: float
    hypotheses: int
    up: np.ndarray


def _cluster_segments(P: np.ndarray, BP: np.ndarray, lab: int, fit: _LineFit, k_dir: int, rng) -> list:
    """Segments of one cluster: rounds of RANSAC lines, each split at gaps, its points removed."""
    axes, tol, min_points = fit.axes, fit.tol, fit.min_points
    cos_compat = np.cos(np.radians(COMPATIBLE_ANGLE_DEG))
    out: list = []
    D, lin = local_directions(P, k_dir)
    # snap the seed directions too: hypotheses then agree exactly with the frame
    if axes is not None:
        c = np.abs(D @ axes.T)
        best = c.argmax(axis=1)
        ok = c.max(axis=1) >= np.cos(fit.snap_angle * 2)
        D = np.where(ok[:, None], axes[best], D)
    alive = np.ones(len(P), bool)
    for _ in range(MAX_ROUNDS):
        idx = np.flatnonzero(alive)
        if len(idx) < min_points:
            break
        Q, DQ = P[idx], D[idx]
        seed_b, sel = _ransac_line(Q, DQ, lin[idx], fit, cos_compat, rng)
        if sel is None:
            break
        c0, d0, snapped = _fit(Q[sel], axes, fit.snap_angle)
        r = Q - c0
        tt = r @ d0
        dd = np.linalg.norm(r - tt[:, None] * d0, axis=1)
        sel = (dd < tol) & (np.abs(DQ @ d0) >= cos_compat)
        if sel.sum() < min_points:
            alive[idx[seed_b]] = False
            continue
        out += _pieces(Q, BP[idx], sel, tt, lab, fit)
        # remove the line's points, and any point lying on it within its extent
        ts = tt[sel]
        lo, hi = ts.min() - tol, ts.max() + tol
        on = (dd < tol) & (tt >= lo) & (tt <= hi)
        alive[idx[on | sel]] = False
    return out


def _ransac_line(Q, DQ, lin, fit: _LineFit, cos_compat: float, rng) -> tuple:
    """``(seed index, inlier mask)`` of the best of ``hypotheses`` lines through points of ``Q``
    along their local directions ``DQ`` (drawn by linearity), refined by least squares; the
    mask is None when no line has ``min_points`` inliers."""
    tol, min_points = fit.tol, fit.min_points
    w = lin + 1e-3
    h = min(fit.hypotheses, len(Q))
    seeds = rng.choice(len(Q), h, replace=False, p=w / w.sum())
    S, SD = Q[seeds], DQ[seeds]
    # squared distance of every point to every hypothesis line, (m, h),
    # from dot products only (no (h, m, 3) temporary)
    q2 = np.einsum("mi,mi->m", Q, Q)[:, None]
    s2 = np.einsum("hi,hi->h", S, S)[None, :]
    qs = Q @ S.T
    t = Q @ SD.T - np.einsum("hi,hi->h", S, SD)[None, :]
    dist2 = q2 - 2.0 * qs + s2 - t * t
    inl = (dist2 < tol * tol) & (np.abs(DQ @ SD.T) >= cos_compat)
    score = inl.sum(axis=0)
    b = int(np.argmax(score))
    if score[b] < min_points:
        return seeds[b], None
    sel = inl[:, b]
    # least-squares refinement, twice (inliers change with the line)
    for _ in range(2):
        c0, d0, snapped = _fit(Q[sel], fit.axes, fit.snap_angle)
        r = Q - c0
        tt = r @ d0
        dd = np.linalg.norm(r - tt[:, None] * d0, axis=1)
        new = (dd < tol) & (np.abs(DQ @ d0) >= cos_compat)
        if new.sum() < min_points:
            break
        sel = new
    return seeds[b], sel


def _pieces(Q, BQ, sel, tt, lab: int, fit: _LineFit) -> list:
    """The inliers ``sel`` of a line (``tt``: position along it) split where consecutive ones
    are more than ``max_gap`` apart; a Segment of each piece long and supported enough."""
    ts = tt[sel]
    order = np.argsort(ts)
    ts_sorted = ts[order]
    cuts = np.flatnonzero(np.diff(ts_sorted) > fit.max_gap)
    starts = np.concatenate([[0], cuts + 1])
    ends = np.concatenate([cuts + 1, [len(ts_sorted)]])
    sel_idx = np.flatnonzero(sel)[order]
    out = []
    for s0, e0 in zip(starts, ends):
        piece = sel_idx[s0:e0]
        if len(piece) < fit.min_points:
            continue
        a, bnd = ts_sorted[s0], ts_sorted[e0 - 1]
        if bnd - a < fit.min_length:
            continue
        pc, pd, psnap = _fit(Q[piece], fit.axes, fit.snap_angle)
        # keep the piece's own centre but span its extent on the refined line
        tp = (Q[piece] - pc) @ pd
        res = np.sqrt(np.mean(np.sum((Q[piece] - pc - tp[:, None] * pd) ** 2, axis=1)))
        p0, p1 = pc + tp.min() * pd, pc + tp.max() * pd
        et = "boundary" if BQ[piece].mean() > 0.5 else "crease"
        out.append(Segment(p0, p1, len(piece), float(res), int(lab), _kind(pd, fit.up), psnap, et))
    return out


def merge_collinear(
    segments: list[Segment],
    *,
    tol: float = 0.04,
    max_gap: float = 0.15,
    max_angle: float = np.radians(5.0),
    up: np.ndarray | None = None,
    corners: bool = False,
) -> list[Segment]:
    """Merge segments that lie on one line and overlap or nearly touch.

    Two segments merge when their directions differ by less than ``max_angle``,
    each one's endpoints lie within ``tol`` of the other's line, and the gap
    between them along the line is below ``max_gap``.  The merged segment keeps
    the heavier one's direction, on the support-weighted mean line, spanning both.
    Passes repeat until nothing merges.  With ``corners``, a gap whose two ends are
    both corners (a perpendicular segment ends within :data:`CORNER_TOLS` tolerances
    of each) is not crossed: there the edges turn (see :func:`_gap_at_corners`).
    """
    up = np.array([0.0, 0.0, 1.0]) if up is None else up
    segs = sorted(segments, key=lambda s: -s.n_points)
    cos_max = np.cos(max_angle)
    changed = True
    while changed and len(segs) > 1:
        changed = False
        P0 = np.array([s.p0 for s in segs])
        P1 = np.array([s.p1 for s in segs])
        D = P1 - P0
        D /= np.maximum(np.linalg.norm(D, axis=1), 1e-12)[:, None]
        alive = np.ones(len(segs), bool)
        for i in range(len(segs)):
            if not alive[i]:
                continue
            # candidates: parallel, alive, later (lighter) segments
            js = np.flatnonzero(alive & (np.abs(D @ D[i]) >= cos_max))
            js = js[js > i]
            for j in js:
                a, b = segs[i], segs[j]
                da = D[i]
                ends = np.array([b.p0, b.p1])
                r = ends - a.p0
                perp = np.linalg.norm(r - np.outer(r @ da, da), axis=1)
                if perp.max() > tol:
                    continue
                ta = np.sort([0.0, float((a.p1 - a.p0) @ da)])
                tb = np.sort(r @ da)
                gap = max(tb[0] - ta[1], ta[0] - tb[1])
                if gap > max_gap:
                    continue
                if corners and gap > CORNER_TOLS * tol and _gap_at_corners(
                        a.p0, da, ta, tb, P0, P1, D, cos_max, CORNER_TOLS * tol):
                    continue
                wa, wb = a.n_points, b.n_points
                m = ends.mean(axis=0) - a.p0
                off = wb * (m - (m @ da) * da) / (wa + wb)
                lo, hi = min(ta[0], tb[0]), max(ta[1], tb[1])
                base = a.p0 + off
                res = float(np.sqrt((wa * a.residual**2 + wb * b.residual**2) / (wa + wb)))
                segs[i] = Segment(base + lo * da, base + hi * da, wa + wb, res, a.cluster,
                                  _kind(da, up), a.snapped, a.edge_type)
                alive[j] = False
                changed = True
        segs = [s for s, ok in zip(segs, alive) if ok]
    segs.sort(key=lambda s: (s.kind, tuple(np.round(s.p0, 4)), tuple(np.round(s.p1, 4))))
    return segs


#: tolerances (of the merge) within which a perpendicular segment's end makes a gap's end a
#: corner: extended lines reach their corners to a scan row or two (3-7 cm at 3 cm voxels)
CORNER_TOLS = 1.7


def _gap_at_corners(a0, da, ta, tb, P0, P1, D, cos_par: float, r: float) -> bool:
    """Whether both ends of the gap between two collinear segments (positions ``ta``, ``tb``
    along ``da`` from ``a0``) have a perpendicular segment (rows of ``P0``, ``P1``, ``D``)
    ending within ``r``.

    A beam's end against a wall and a window's head beside it lie on one line 15 cm apart,
    and so do the wall-ceiling creases either side of a beam: each piece ends where a
    perpendicular edge starts (the beam's, the jamb's), and the wall between them is flat.
    A crease broken by a gap in its edge points has no such edges at the gap.
    """
    if tb[0] > ta[1]:
        ends = (a0 + ta[1] * da, a0 + tb[0] * da)
    else:
        ends = (a0 + tb[1] * da, a0 + ta[0] * da)
    perp = np.abs(D @ da) < np.sqrt(max(1.0 - cos_par**2, 0.0)) + 0.1
    if not perp.any():
        return False
    E = np.concatenate([P0[perp], P1[perp]])
    return all(bool((np.linalg.norm(E - e, axis=1) <= r).any()) for e in ends)
