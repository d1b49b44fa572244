"""Fitted segments checked against the scan around them (after :mod:`~pcrecon.edges.lines`).

Axis-parallel segments are moved onto the planes that meet there (:func:`snap_to_planes`),
segments with one flat surface on both sides are dropped (:func:`validate_segments`), and
ends grow over the edge points that continue them (:func:`extend_segments`).
"""

from __future__ import annotations

import numpy as np

from pcrecon.edges.lines import Segment

#: share of a segment's length kept off each end of its evidence window (at most the
#: window's radius): corners at the ends bring other faces in; a fixed radius left no window
#: on segments shorter than 2 radii (0.24 m at 3 cm voxels), which were kept unchecked
END_SHARE = 0.25
#: fewest planar points that give a face's orientation (a plane's normal is stable from a
#: handful of PCA normals; the side counts need ``min_support``)
FACE_MIN_ORIENT = 5


def snap_to_planes(
    segments: list[Segment],
    pts: np.ndarray,
    normals: np.ndarray,
    planar: np.ndarray,
    axes: np.ndarray,
    voxel: float,
    *,
    radius: float = 4.0,
    min_support: int = 6,
    max_shift: float = 2.5,
) -> list[Segment]:
    """Move axis-parallel segments onto the planes that meet there.

    Edge points form a band a few voxels wide around an edge and its centre is
    biased towards the better-sampled face.  The faces themselves are exact: for
    a segment along frame axis ``a``, the planar points near it whose normal is
    along ``b`` give the edge's ``b`` coordinate (their median), and likewise for
    ``c``.  When only one face was scanned (a boundary), the other coordinate is
    where that face's points end.

    Parameters
    ----------
    segments : list of Segment
    pts : (n, 3) float64, metres
    normals : (n, 3) float64
    planar : (n,) bool
        Points that may support a plane (not edge candidates).
    axes : (3, 3) float64
        Manhattan frame (rows).
    voxel : float, metres
    radius : float, voxels
        Points within this distance of the segment's line are used.
    min_support : int
        Points a face needs to count.
    max_shift : float, voxels
        A coordinate moves at most this far (beyond, the face is another one).

    Returns
    -------
    list of Segment
    """
    from scipy.spatial import cKDTree

    if not segments:
        return segments
    loc = pts @ axes.T  # coordinates in the frame
    nloc = np.abs(normals @ axes.T)
    tree = cKDTree(loc)
    R = radius * voxel
    out = []
    for s in segments:
        d = s.direction @ axes.T
        a = int(np.argmax(np.abs(d)))
        if not s.snapped or abs(d[a]) < 0.999:
            out.append(s)
            continue
        b, c = [i for i in range(3) if i != a]
        p0, p1 = s.p0 @ axes.T, s.p1 @ axes.T
        lo, hi = sorted((p0[a], p1[a]))
        # corners at the ends bring other faces in; a short one is snapped on its own length
        # (END_SHARE, as validate_segments: a beam end's 0.23 m piece was left 6 cm off the wall)
        end, mid, half = min(R, END_SHARE * (hi - lo)), 0.5 * (p0 + p1), 0.5 * (hi - lo)
        # candidates in a box around the segment, then the cylinder without its ends
        near = tree.query_ball_point(mid, np.sqrt(half**2 + 2 * R * R))
        near = np.asarray(near, np.int64)
        q = loc[near]
        inside = (q[:, a] > lo + end) & (q[:, a] < hi - end)
        db, dc = q[:, b] - mid[b], q[:, c] - mid[c]
        inside &= db * db + dc * dc < R * R
        near, q, db, dc = near[inside], q[inside], db[inside], dc[inside]
        flat = planar[near]
        new = mid.copy()
        moved = False
        for u, v, du, dv in ((b, c, db, dc), (c, b, dc, db)):
            # planar points of the face whose normal is along u fix coordinate u
            face = (nloc[near, u] > 0.9) & flat
            if face.sum() < min_support:
                continue
            cu = float(np.median(q[face, u]))
            if abs(cu - mid[u]) > max_shift * voxel:
                continue
            new[u] = cu
            moved = True
            # the other face exists? (normal along v) else the edge is where this one
            # ends: the last points on the plane, edge points included
            other = (nloc[near, v] > 0.9) & flat
            if other.sum() < min_support:
                on = np.abs(q[:, u] - cu) < voxel
                side = np.median(dv[face])
                vv = np.sort(q[on, v])
                # the face really ends between its last scan row and the next one
                # (which missed it): half a row spacing beyond the last point
                gaps = np.diff(vv)
                gaps = gaps[gaps > 0.3 * voxel]
                half = 0.5 * float(np.median(gaps)) if len(gaps) else 0.0
                half = min(half, voxel)
                ext = float(vv[-1]) + half if side < 0 else float(vv[0]) - half
                if abs(ext - mid[v]) <= max_shift * voxel:
                    new[v] = ext
        if not moved:
            out.append(s)
            continue
        shift = (new - mid) @ axes
        out.append(Segment(s.p0 + shift, s.p1 + shift, s.n_points, s.residual, s.cluster,
                           s.kind, s.snapped, s.edge_type))
    return out


def validate_segments(
    segments: list[Segment],
    pts: np.ndarray,
    normals: np.ndarray,
    planar: np.ndarray,
    voxel: float,
    *,
    radius: float = 4.0,
    min_support: int = 12,
    two_sided: float = 0.3,
    second_face: float = 0.12,
    faceless_below: float = 0.0,
) -> list[Segment]:
    """Drop segments that lie inside one flat surface.

    A real edge is either a crease (faces of two orientations meet there), a
    step (parallel faces at different depths, e.g. a wall and a recessed door
    leaf) or a boundary (one face ends there, so its points lie on one side
    only).  Lines of spurious edge points inside a flat surface (mixed pixels
    along grazing scan lines, noise) have one and the same plane on *both* sides.

    Parameters
    ----------
    segments : list of Segment
    pts, normals : (n, 3) float64
    planar : (n,) bool
        Points that may support a face (not edge candidates).
    voxel : float, metres
    radius : float, voxels
        Cylinder radius around the segment.
    min_support : int
        Fewer planar points than this: too few to count sides; with at least
        :data:`FACE_MIN_ORIENT` only :func:`_face_continues` is asked, below that the
        segment is kept (see ``faceless_below``).
    two_sided : float
        The smaller side must hold at least this share for "flat".
    second_face : float
        Share of normals more than 30 degrees off the main one that makes a crease.
    faceless_below : float, metres
        Segments shorter than this with no face around them (fewer than
        :data:`FACE_MIN_ORIENT` planar points) are dropped: an edge is where faces meet
        or end, and a short line among edge candidates only (grazing, noisy sampling)
        has none; longer ones are kept unchecked (0: all kept).

    Returns
    -------
    list of Segment
    """
    from scipy.spatial import cKDTree

    if not segments:
        return segments
    tree = cKDTree(pts)
    R = radius * voxel
    cos30 = np.cos(np.radians(30.0))
    out = []
    for s in segments:
        d = s.direction
        L = s.length
        mid = 0.5 * (s.p0 + s.p1)
        near = np.asarray(tree.query_ball_point(mid, np.sqrt((L / 2) ** 2 + R * R)), np.int64)
        rel = pts[near] - mid
        t = rel @ d
        perp = rel - np.outer(t, d)
        cyl = (np.abs(t) < L / 2 - min(R, END_SHARE * L)) & (np.einsum("ij,ij->i", perp, perp) < R * R)
        inside = cyl & planar[near]
        few = inside.sum() < min_support
        if inside.sum() < FACE_MIN_ORIENT:
            if L >= faceless_below:
                out.append(s)
            continue
        n = normals[near[inside]]
        w, v = np.linalg.eigh(n.T @ n)
        n1 = v[:, 2]
        off = np.abs(n @ n1) < cos30
        if off.mean() >= second_face:
            out.append(s)  # two face orientations: a crease
            continue
        side = np.cross(n1, d)
        nrm = np.linalg.norm(side)
        if few:
            # too few planar points to count sides (a short segment's window, a crease's
            # band of candidates around it): they still give the face's orientation, and
            # all the points on its plane tell whether it runs on across the line
            h = perp[inside] @ n1
            if nrm < 1e-6 or not _face_continues(perp[cyl] @ (side / nrm), perp[cyl] @ n1,
                                                 float(np.median(h)), voxel, two_sided):
                out.append(s)
            continue
        if nrm < 1e-6:  # the line runs along the normal: not an edge of this face
            continue
        u = perp[inside] @ (side / nrm)
        lm, rm = u < -0.5 * voxel, u > 0.5 * voxel
        left, right = int(lm.sum()), int(rm.sum())
        h = perp[inside] @ n1
        if left and right and min(left, right) >= two_sided * (left + right):
            # both sides face the same way: flat only if they are one plane, not a step
            if abs(float(np.median(h[lm]) - np.median(h[rm]))) <= 1.5 * voxel:
                continue  # one flat face on both sides: not an edge
        elif _face_continues(perp[cyl] @ (side / nrm), perp[cyl] @ n1, float(np.median(h)),
                             voxel, two_sided):
            continue
        out.append(s)
    return out


def _face_continues(u: np.ndarray, h: np.ndarray, h0: float, voxel: float, two_sided: float) -> bool:
    """Whether the face at height ``h0`` runs on across the line: all points (edge candidates
    included) on its plane, more than a voxel to either side, hold the ``two_sided`` share on the
    smaller side."""
    slab = np.abs(h - h0) < voxel
    left, right = int((slab & (u < -voxel)).sum()), int((slab & (u > voxel)).sum())
    return left > 0 and right > 0 and min(left, right) >= two_sided * (left + right)


def extend_segments(segments: list[Segment], edge_pts: np.ndarray, tol: float,
                    max_gap: float) -> list[Segment]:
    """Grow each segment's ends over the edge points that continue it.

    RANSAC counts only points whose local direction agrees with the line, so
    segments stop short of corners, where directions mix.  Here every edge point
    within ``tol`` of the (final) line counts, and an end moves outwards while
    the next point is closer than ``max_gap``.  Segments never shrink.
    """
    from scipy.spatial import cKDTree

    if not segments or len(edge_pts) == 0:
        return segments
    tree = cKDTree(edge_pts)
    out = []
    for s in segments:
        d = s.direction
        L = s.length
        mid = 0.5 * (s.p0 + s.p1)
        near = np.asarray(tree.query_ball_point(mid, L / 2 + 0.5), np.int64)
        rel = edge_pts[near] - mid
        t = rel @ d
        dist = np.linalg.norm(rel - np.outer(t, d), axis=1)
        t = np.sort(t[dist < tol])
        lo, hi = -L / 2, L / 2
        up = t[t > hi]
        for v in up:
            if v - hi > max_gap:
                break
            hi = v
        down = t[t < lo][::-1]
        for v in down:
            if lo - v > max_gap:
                break
            lo = v
        out.append(Segment(mid + lo * d, mid + hi * d, s.n_points, s.residual, s.cluster,
                           s.kind, s.snapped, s.edge_type))
    return out
