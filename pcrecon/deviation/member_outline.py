"""A member's design faces and their outlines, for the point-to-surface terms of its fit.

:func:`member_outline` groups a member's design triangles into planar faces and finds each
face's boundary segments with their outward in-plane normals ("sides");
:func:`edge_terms` says where points lie relative to the outline of the face they matched.
Design frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.geometry.meshes import closest_on_mesh, closest_on_triangles

@dataclass(frozen=True, eq=False)
class MemberOutline:
    """The planar faces of one member's design mesh and their boundary edges.

    What the point-to-surface terms of :func:`fit_member` need: the face of each design sample,
    the triangles of each face and the segments of the face's outline, each with the outward
    unit normal in the face's plane, grouped by that direction into "sides" (the two long
    edges of a flat bar's underside are two sides, opposite to each other).

    Attributes
    ----------
    tri : (t, 3, 3) triangle corners, metres; tri_face : (t,) planar face of each triangle
    sample_face : (m,) planar face of each design sample (the ``design_pts`` of the fit)
    seg : (s, 2, 3) outline segments, metres; seg_face : (s,) their face; seg_out : (s, 3) outward
        in-plane unit normal; seg_side : (s,) side of each segment
    side_opp : (k,) the side opposite to each side (outward normals antiparallel), -1: none
    face_tri : (f, T, 3, 3) the triangles of each face, padded with repeats of its first one
    face_seg : (f, S) the outline segments of each face, padded with repeats (-1: none at all)
    """

    tri: np.ndarray
    tri_face: np.ndarray
    sample_face: np.ndarray
    seg: np.ndarray
    seg_face: np.ndarray
    seg_out: np.ndarray
    seg_side: np.ndarray
    side_opp: np.ndarray
    face_tri: np.ndarray = field(default_factory=lambda: np.zeros((0, 1, 3, 3)))
    face_seg: np.ndarray = field(default_factory=lambda: np.zeros((0, 1), np.int64))


def member_outline(triangles: np.ndarray, design_pts: np.ndarray,
                   design_nrm: np.ndarray | None = None) -> MemberOutline:
    """Planar faces, outlines and sides of a member's mesh (see :class:`MemberOutline`).

    Parameters
    ----------
    triangles : (t, 3, 3) the member's design triangles, metres (outward by the right-hand rule)
    design_pts : (m, 3) the member's design samples, metres (each lies on a triangle)
    design_nrm : optional (m, 3) their unit normals (those of their triangles)
    """
    from pcrecon.deviation.sample_ifc import planar_faces

    tri = np.asarray(triangles, np.float64)
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    good = np.linalg.norm(cr, axis=1) > 1e-12
    tri, cr = tri[good], cr[good]
    fn = cr / np.linalg.norm(cr, axis=1, keepdims=True)
    face, n_f = planar_faces(tri)
    # the face of each sample: the one whose plane it lies in with the same normal (a planar face
    # is all the triangles of one plane and normal); a sample on none (the 1 mm rounding of the
    # face grouping) takes the face of its closest triangle
    pts = np.asarray(design_pts, np.float64)
    first = np.array([np.flatnonzero(face == f)[0] for f in range(n_f)], np.int64)
    nf, of = fn[first], np.einsum("ij,ij->i", fn[first], tri[first, 0])
    off = np.abs(pts @ nf.T - of)
    on = off < 1e-3
    if design_nrm is not None:
        on &= np.asarray(design_nrm, np.float64) @ nf.T > 0.999
    sample_face = np.argmin(np.where(on, off, np.inf), axis=1)
    lost = ~on.any(axis=1)
    if lost.any():
        _, k = closest_on_mesh(pts[lost], tri)
        sample_face[lost] = face[k]
    # outline: the triangle edges of a face that no other triangle of the face shares (vertices
    # matched to 0.1 mm), and only where the face does not go on past the edge (a T-junction
    # of the tessellation would otherwise be an outline in the middle of a face)
    _, vid = np.unique(np.round(tri.reshape(-1, 3) / 1e-4).astype(np.int64), axis=0, return_inverse=True)
    vid = vid.reshape(-1, 3)
    e0, e1 = vid, np.roll(vid, -1, axis=1)  # edge k: corner k -> corner k + 1
    ek = np.stack([np.repeat(face, 3), np.minimum(e0, e1).ravel(), np.maximum(e0, e1).ravel()], axis=1)
    _, inv, cnt = np.unique(ek, axis=0, return_inverse=True, return_counts=True)
    once = cnt[inv.reshape(-1)] == 1
    te = np.repeat(np.arange(len(tri)), 3)[once]
    kk = np.tile(np.arange(3), len(tri))[once]
    p0, p1 = tri[te, kk], tri[te, (kk + 1) % 3]
    third = tri[te, (kk + 2) % 3]
    d = p1 - p0
    out = np.cross(d, fn[te])
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)
    out *= np.where(np.einsum("ij,ij->i", out, third - p0) > 0, -1.0, 1.0)[:, None]
    # just outside the midpoint of a true outline edge there is no triangle of the same face
    probe = 0.5 * (p0 + p1) + 1e-3 * out
    keep = np.ones(len(te), bool)
    for f in np.unique(face[te]):
        sel = np.flatnonzero(face[te] == f)
        c, _ = closest_on_mesh(probe[sel], tri[face == f])
        keep[sel] = np.linalg.norm(c - probe[sel], axis=1) > 5e-4
    te, p0, p1, out = te[keep], p0[keep], p1[keep], out[keep]
    # sides: outward directions within ~18 degrees of each other
    side = np.full(len(out), -1, np.int64)
    dirs = []
    for s in range(len(out)):
        for k, v in enumerate(dirs):
            if out[s] @ v > 0.95:
                side[s] = k
                break
        else:
            side[s] = len(dirs)
            dirs.append(out[s])
    dirs = np.array(dirs).reshape(-1, 3)
    cos = dirs @ dirs.T
    opp = np.where((cos < -0.95).any(axis=1), np.argmin(cos, axis=1), -1) if len(dirs) else np.zeros(0, np.int64)
    # per face, padded with repeats (a repeated triangle or segment does not change a minimum):
    # the per-point work is then one vectorised pass whatever the number of faces
    n_f = int(face.max()) + 1 if len(face) else 0
    tris = [np.flatnonzero(face == f) for f in range(n_f)]
    segs = [np.flatnonzero(face[te] == f) for f in range(n_f)]
    T = max((len(v) for v in tris), default=1)
    S = max((len(v) for v in segs), default=1) or 1
    face_tri = np.stack([tri[np.resize(v, T)] for v in tris]) if n_f else np.zeros((0, 1, 3, 3))
    face_seg = np.stack([np.resize(v, S) if len(v) else np.full(S, -1) for v in segs]) if n_f \
        else np.zeros((0, 1), np.int64)
    return MemberOutline(tri, face, sample_face, np.stack([p0, p1], axis=1), face[te], out, side, opp,
                         face_tri, face_seg.astype(np.int64))


def edge_terms(yc: np.ndarray, j: np.ndarray, nrm: np.ndarray, design_pts: np.ndarray,
                outline: MemberOutline, ray: np.ndarray | None = None):
    """Where each point lies relative to the outline of the design face it matched.

    Parameters
    ----------
    yc : (k, 3) points, design frame, metres; j : (k,) the design sample each one matched
    nrm : (k, 3) that sample's unit normal; design_pts : (m, 3) the member's design samples
    ray : optional (k, 3) unit direction of the scanner ray of each point (NaN: unknown).  A
        scanner's noise is along its ray: the ray's intersection with the face's plane is where
        on the face the point was measured, without the in-plane part of the range noise (which
        at an oblique view blurs an edge by millimetres); orthogonal projection without it

    Returns
    -------
    u : (k, 3) in-plane unit vector: towards the face for a point beyond its outline, else the
        inward normal of the nearest outline segment
    beyond : (k,) metres, how far beyond the outline the point's projection on the face's plane
        lies (0 inside)
    inside : (k,) metres, how far inside the outline it lies (0 beyond, inf: the face has no outline)
    side : (k,) the side (:class:`MemberOutline`) of the nearest outline segment, -1: none
    """
    h = np.einsum("ij,ij->i", design_pts[j] - yc, nrm)  # height under the plane along the normal
    proj = yc + h[:, None] * nrm
    if ray is not None:
        dn = np.einsum("ij,ij->i", ray, nrm)
        # along the ray where it meets the plane at 30 degrees or more (a grazing ray's
        # intersection would move by the plane's misfit over its slope)
        along = np.isfinite(dn) & (np.abs(dn) >= 0.5)
        proj[along] = yc[along] + (h[along] / dn[along])[:, None] * ray[along]
    f = outline.sample_face[j]
    # closest point of the projection on the face: itself inside, a point of the outline beyond
    cand = closest_on_triangles(proj, outline.face_tri[f])
    dd = np.einsum("ntj,ntj->nt", cand - proj[:, None], cand - proj[:, None])
    o = cand[np.arange(len(proj)), np.argmin(dd, axis=1)] - proj
    d = np.linalg.norm(o, axis=1)
    out = d > 1e-6
    # the nearest outline segment (its side and inward normal)
    sg = outline.face_seg[f]
    has = sg[:, 0] >= 0
    sgc = np.maximum(sg, 0)
    a, b = outline.seg[sgc, 0], outline.seg[sgc, 1]
    ab = b - a
    tt = np.clip(np.einsum("nsj,nsj->ns", proj[:, None] - a, ab) / np.maximum(np.einsum("nsj,nsj->ns", ab, ab), 1e-300),
                 0, 1)
    dq = np.linalg.norm(proj[:, None] - (a + tt[..., None] * ab), axis=2)
    near = sgc[np.arange(len(proj)), np.argmin(dq, axis=1)]
    side = np.where(has, outline.seg_side[near], -1)
    inside = np.where(out, 0.0, np.where(has, dq.min(axis=1), np.inf))
    u = np.where(out[:, None], o / np.maximum(d, 1e-300)[:, None], -outline.seg_out[near])
    beyond = np.where(out, d, 0.0)
    return u, beyond, inside, side
