"""Short edges between the corners of longer ones (after :mod:`~pcrecon.edges.bridge`).

A window reveal's depth edge (the wall's thickness, 0.30-0.45 m) or a beam's end against a
wall holds too few edge points for line fitting: the faces meeting there are seen at grazing
incidence and the corners at both ends blur the direction of its points.  The longer edges it
joins are found, though: the inner and outer rims of the opening, the beam's bottom edge and
the wall-ceiling crease.  Here a hypothesis runs from the end of a found axis-parallel segment,
along a frame axis across it, to the nearest other found segment it meets within
:data:`JOIN_MAX_LENGTH`; it is kept only where a scanned face lies on the hypothesis's line and
*ends* there (its points on one side of the line only), over most of the hypothesis's length --
a line drawn across a flat face, through empty space or along the middle of a face has no
such face.
"""

from __future__ import annotations

import numpy as np

from pcrecon.edges.lines import Segment, _kind

#: m, longest joining edge hypothesised: the deepest reveals (0.45 m) and a beam's depth
#: (0.4 m) with margin; longer edges carry enough points for line fitting
JOIN_MAX_LENGTH = 0.6
#: the hypothesis may pass this many tolerances off the line of the segment it meets (fitted
#: lines sit within a voxel or two of the faces)
JOIN_HIT_TOLS = 2.0
#: m, how far beyond its end the other segment's line may be met: the outer rim of a reveal
#: seen through the window is found only where its boundary points are dense, 5-20 cm short
#: of the corners
JOIN_LINE_REACH = 0.3
#: voxels, radius around the hypothesis searched for face points (PCA normals are planar from
#: 2-3 voxels off a crease)
JOIN_RADIUS_VOXELS = 3.0
#: fewest planar points of the face that ends along the hypothesis
JOIN_MIN_FACE_POINTS = 5
#: |cos| between a crease voxel's PCA normal and the face's normal above which it counts as a
#: point of that face (within 18 degrees): next to a crease whose other face is seen at grazing
#: incidence, the face's rows within 2-3 voxels of it hold a few of the other face's points among
#: their 10 neighbours and are crease candidates, yet their normals stay on the face (0.95-1.00);
#: counting only planar voxels left a reveal's 0.32 m depth edge with 4 of the 4.4 bins it needs
#: (validation offices 12, 13, 21).  A voxel of the other face, or a blend of both at the
#: crease, has its normal 30-60 degrees off and is not counted
JOIN_EDGE_FACE_COS = 0.95
#: largest share of the face's points on the far side of the line (beyond: the line crosses
#: the face, it is not where the face ends)
JOIN_MAX_OTHER_SIDE = 0.1
#: share of the hypothesis's length (one bin per voxel) the face's points must span
JOIN_MIN_SPAN = 0.5
#: cosine of the largest incidence (85 degrees) at which a station can see the face a
#: concave edge's face ends against (beyond, almost no returns: the ground truth's "glimpse")
JOIN_COS_GRAZING = float(np.cos(np.radians(85.0)))
#: copies of one joining edge this many tolerances apart are one edge (more than the scoring's
#: 5 cm at the 3 cm default voxel; the pipeline's DUPLICATE_VOXELS at tol = voxel: at 2.0 a
#: beam end's two copies 6.3 cm apart both stayed)
JOIN_DUPLICATE_TOLS = 2.5
#: a hypothesis this much covered by a found segment (the scoring's 50 % rule) is not new
JOIN_MAX_COVERED = 0.5


def _frame(s: Segment, axes: np.ndarray) -> tuple[int, np.ndarray, np.ndarray] | None:
    """(axis index, p0, p1 in frame coordinates) of an axis-parallel segment, else None."""
    d = s.direction @ axes.T
    a = int(np.argmax(np.abs(d)))
    if abs(d[a]) < 0.999:
        return None
    return a, np.asarray(s.p0) @ axes.T, np.asarray(s.p1) @ axes.T


def _face_ends(loc: np.ndarray, nloc: np.ndarray, planar: np.ndarray, tree, p: np.ndarray,
               b: int, length: float, voxel: float, tol: float,
               stations: np.ndarray, side_margin: float = 0.5) -> int:
    """Points of a scanned face that ends along the frame-axis-``b`` line from ``p`` of
    ``length`` (0: no such face).

    Where a face ends against another one (a concave edge: the jamb on the sill), that other
    face points towards the side the first face's points are on; when no station sees it
    below the grazing limit (:data:`JOIN_COS_GRAZING`) it cannot be seen, and the first face
    ending looks the same as its occlusion shadow (the floor running under a door jamb that
    faces away from every station): not evidence.  ``side_margin``: voxels off the line within
    which a point is on neither side.
    """
    R = JOIN_RADIUS_VOXELS * voxel
    mid = p.copy()
    mid[b] += 0.5 * length
    near = np.asarray(tree.query_ball_point(mid, np.hypot(0.5 * length, R)), np.int64)
    if len(near) == 0:
        return 0
    q = loc[near]
    t = q[:, b] - p[b]
    # the ends are the corners of the other edges: their faces are not this edge's evidence
    # (the face's points: planar voxels and crease voxels whose normal is the face's,
    # JOIN_EDGE_FACE_COS)
    inside = (t > voxel) & (t < length - voxel)
    others = [k for k in range(3) if k != b]
    for u, v in (others, others[::-1]):
        face = planar[near] | (nloc[near, u] >= JOIN_EDGE_FACE_COS)
        on = inside & face & (nloc[near, u] > 0.9) & (np.abs(q[:, u] - p[u]) <= tol)
        off = q[:, v] - p[v]
        on &= np.abs(off) <= R
        pos, neg = on & (off > side_margin * voxel), on & (off < -side_margin * voxel)
        n_pos, n_neg = int(pos.sum()), int(neg.sum())
        n = n_pos + n_neg
        if n < JOIN_MIN_FACE_POINTS or min(n_pos, n_neg) > JOIN_MAX_OTHER_SIDE * n:
            continue
        side = pos if n_pos > n_neg else neg
        # the other face's normal (concave edge) and whether a station sees it below the
        # grazing limit
        g = np.zeros(3)
        g[v] = 1.0 if n_pos > n_neg else -1.0
        rel = stations - mid
        if not np.any(rel @ g > JOIN_COS_GRAZING * np.linalg.norm(rel, axis=1)):
            continue
        bins = np.unique(np.floor(t[side] / voxel).astype(int))
        if len(bins) >= JOIN_MIN_SPAN * (length / voxel - 2):
            return int(side.sum())
    return 0


def join_corners(segments: list[Segment], pts: np.ndarray, normals: np.ndarray, planar: np.ndarray,
                 axes: np.ndarray, voxel: float, *, tol: float, min_length: float,
                 stations: np.ndarray | None, up: np.ndarray | None = None) -> list[Segment]:
    """``segments`` plus the short edges that join the ends of the longer ones to others.

    Parameters
    ----------
    segments : list of Segment
    pts, normals : (n, 3) float64
        Voxel points and their PCA normals.
    planar : (n,) bool
        Points that may support a face (not edge candidates).
    axes : (3, 3) float64
        Manhattan frame (rows).
    voxel, tol : float, metres
    min_length : float, metres
        Segments at least this long are the anchors, and the shortest joining edge.
    stations : (s, 3) float64 or None, metres
        Scanner positions; without them no edge is joined (which faces could be seen is
        unknown, see :func:`_face_ends`).

    Returns
    -------
    list of Segment
        The input and, after it, the joining edges (``n_points``: the points of the face that
        ends along them).
    """
    from scipy.spatial import cKDTree

    from pcrecon.edges.evaluate import covered_fraction

    up = axes[2] if up is None else up
    anchors = []
    for s in segments:
        f = _frame(s, axes) if s.length >= min_length else None
        if f is not None:
            anchors.append(f)
    if len(anchors) < 2 or len(pts) == 0 or stations is None or len(stations) == 0:
        return segments
    st = np.asarray(stations, float).reshape(-1, 3) @ axes.T
    loc = pts @ axes.T
    nloc = np.abs(normals @ axes.T)
    tree = cKDTree(loc)
    ax = np.array([f[0] for f in anchors])
    lo = np.array([np.minimum(f[1], f[2]) for f in anchors])
    hi = np.array([np.maximum(f[1], f[2]) for f in anchors])
    # how far e may lie beyond another anchor for the ray to meet it: a few centimetres off
    # its line, up to JOIN_LINE_REACH beyond its ends along it
    reach = np.full((len(anchors), 3), JOIN_HIT_TOLS * tol)
    reach[np.arange(len(anchors)), ax] = max(JOIN_LINE_REACH, JOIN_HIT_TOLS * tol)
    found = [np.array([s.p0, s.p1]) @ axes.T for s in segments if s.length >= min_length]
    cands: list[tuple[bool, int, np.ndarray]] = []  # (placed on a line, face points, ends)
    for i, (a, p0, p1) in enumerate(anchors):
        for e in (p0, p1):
            for b in range(3):
                if b == a:
                    continue
                for sign in (1.0, -1.0):
                    # anchors the ray along +-b from e meets: e's coordinates off b inside their
                    # extent (within reach), their b coordinate ahead within the longest join
                    lam = sign * (0.5 * (lo[:, b] + hi[:, b]) - e[b])
                    ok = (ax != b) & (np.arange(len(anchors)) != i)
                    ok &= (lam >= min_length) & (lam <= JOIN_MAX_LENGTH)
                    ok &= np.all((lo - reach <= e) | (np.arange(3) == b), axis=1)
                    ok &= np.all((hi + reach >= e) | (np.arange(3) == b), axis=1)
                    if not ok.any():
                        continue
                    j = np.flatnonzero(ok)[int(np.argmin(lam[ok]))]
                    length = float(lam[j])
                    start = e.copy()
                    if ax[j] != a:
                        # an end is placed a scan row or two off the corner; the other
                        # segment's line is where the faces are
                        start[a] = 0.5 * (lo[j, a] + hi[j, a])
                    if sign < 0:
                        start[b] -= length
                    h = np.array([start, start + length * np.eye(3)[b]])
                    if any(covered_fraction(h, g, JOIN_DUPLICATE_TOLS * tol) >= JOIN_MAX_COVERED
                           for g in found):
                        continue
                    n = _face_ends(loc, nloc, planar, tree, start, b, length, voxel, tol, st)
                    if n:
                        cands.append((bool(ax[j] != a), n, h))
    # one edge is hypothesised from both its ends and from anchors a scan row apart: one copy
    # is kept, the others (within twice the tolerance) dropped; first those placed on the
    # line of the segment they meet (an end stops a scan row or two off the corner, a line
    # lies on the faces), then the best-supported
    new, support = [], []
    for _, n, h in sorted(cands, key=lambda c: (not c[0], -c[1])):
        if not any(covered_fraction(h, g, JOIN_DUPLICATE_TOLS * tol) >= JOIN_MAX_COVERED
                   for g in found + new):
            new.append(h)
            support.append(n)
    if not new:
        return segments
    out = list(segments)
    for h, n in zip(new, support):
        w = h @ axes
        d = (w[1] - w[0]) / max(np.linalg.norm(w[1] - w[0]), 1e-12)
        out.append(Segment(w[0], w[1], n, 0.0, -1, _kind(d, up), True, "crease"))
    return out
