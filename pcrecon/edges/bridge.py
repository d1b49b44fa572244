"""Collinear crease pieces joined across gaps that both faces of the crease span (the last line stage)."""

from __future__ import annotations

import numpy as np

from pcrecon.edges.lines import Segment, _kind


#: longest gap (metres) two collinear crease pieces may bridge when both faces of the crease run
#: through it (a wall-ceiling crease broken by sparse or grazing samples above a window)
BRIDGE_MAX_GAP_M = 1.5
#: share of the gap's samples at which both faces must be present
BRIDGE_MIN_SUPPORT = 0.8


def _crease_faces(samples: np.ndarray, tree, normals: np.ndarray, planar: np.ndarray, d: np.ndarray,
                  r: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The two face normals that meet along a crease sampled at ``samples`` (None: not two)."""
    idx = np.unique(np.concatenate([np.asarray(i, np.int64) for i in tree.query_ball_point(samples, r)] + [np.zeros(0, np.int64)]))
    idx = idx[planar[idx]]
    n = normals[idx]
    n = n[np.abs(n @ d) < 0.3]
    if len(n) < 6:
        return None
    votes = np.abs(n @ n.T) > 0.9
    f1 = n[int(np.argmax(votes.sum(axis=1)))]
    rest = n[np.abs(n @ f1) < 0.5]
    if len(rest) < 3:
        return None
    f2 = rest[int(np.argmax((np.abs(rest @ rest.T) > 0.9).sum(axis=1)))]
    return f1, f2


def bridge_creases(segments: list[Segment], pts: np.ndarray, normals: np.ndarray, planar: np.ndarray,
                   voxel: float, *, tol: float, max_gap: float = BRIDGE_MAX_GAP_M,
                   min_support: float = BRIDGE_MIN_SUPPORT, radius: float = 5.0,
                   up: np.ndarray | None = None) -> list[Segment]:
    """Join collinear crease pieces whose gap (up to ``max_gap`` metres) the crease's two faces span.

    Edge candidates thin out along a crease where it is sampled sparsely or at grazing incidence
    (a wall-ceiling crease above a window), which breaks one edge into pieces 0.5-1 m apart.  A
    gap is bridged only when, at ``min_support`` of its samples (one per voxel), planar points of
    *both* faces that meet along the pieces (normals within 25 deg of theirs, perpendicular to
    the line, on that face's plane through the line within ``tol``) lie within ``radius`` voxels
    (PCA normals are planar from 2-3 voxels off a crease): across a door recess (the leaf
    parallel to the wall but behind it), a window or between two reveals one of the
    faces is missing, and the pieces stay apart.
    """
    from scipy.spatial import cKDTree

    up = np.array([0.0, 0.0, 1.0]) if up is None else up
    segs = sorted(segments, key=lambda s: -s.n_points)
    if len(segs) < 2:
        return segs
    tree = cKDTree(pts)
    r = radius * voxel
    cos_max = np.cos(np.radians(5.0))
    changed = True
    while changed:
        changed = False
        for i in range(len(segs)):
            a = segs[i]
            if a.edge_type != "crease":
                continue
            da = a.direction
            for j in range(i + 1, len(segs)):
                b = segs[j]
                if b.edge_type != "crease" or abs(float(b.direction @ da)) < cos_max:
                    continue
                ends = np.array([b.p0, b.p1])
                rr = ends - a.p0
                if np.linalg.norm(rr - np.outer(rr @ da, da), axis=1).max() > 1.5 * tol:
                    continue
                ta = np.sort([0.0, float((a.p1 - a.p0) @ da)])
                tb = np.sort(rr @ da)
                g0, g1 = (ta[1], tb[0]) if tb[0] >= ta[1] else (tb[1], ta[0])
                if not 0 < g1 - g0 <= max_gap:
                    continue
                faces = _crease_faces(a.p0 + np.linspace(ta[0], ta[1], 8)[:, None] * da, tree, normals, planar, da, r)
                if faces is None:
                    continue
                gs = a.p0 + np.arange(g0 + 0.5 * voxel, g1, voxel)[:, None] * da
                ok = 0
                for g, nb in zip(gs, tree.query_ball_point(gs, r)):
                    nb = np.asarray(nb, np.int64)
                    nb = nb[planar[nb]] if len(nb) else nb
                    n, off = normals[nb], pts[nb] - g
                    # each face's points on that face's plane through the line (a door leaf
                    # recessed 12 cm behind a wall is parallel to it, not the wall)
                    ok += bool(len(nb)) and all(bool(np.any((np.abs(n @ f) > 0.9) & (np.abs(off @ f) <= tol)))
                                                for f in faces)
                if ok < min_support * len(gs):
                    continue
                wa, wb = a.n_points, b.n_points
                lo, hi = min(ta[0], tb[0]), max(ta[1], tb[1])
                m = ends.mean(axis=0) - a.p0
                base = a.p0 + wb * (m - (m @ da) * da) / (wa + wb)
                res = float(np.sqrt((wa * a.residual ** 2 + wb * b.residual ** 2) / (wa + wb)))
                segs[i] = Segment(base + lo * da, base + hi * da, wa + wb, res, a.cluster, _kind(da, up),
                                  a.snapped, a.edge_type)
                del segs[j]
                changed = True
                break
            if changed:
                break
    segs.sort(key=lambda s: (s.kind, tuple(np.round(s.p0, 4)), tuple(np.round(s.p1, 4))))
    return segs
