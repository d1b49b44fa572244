"""Geometry of a polyhedral interior at any orientation: planes, corners, feature edges, wall faces.

The Manhattan helpers of :mod:`pcrecon.manhattan.wireframe` group a mesh's faces by
axis; here the faces are grouped by their plane (normal and offset), so slanted
walls are faces of their own.  Wall faces reuse the Manhattan decomposition into
rectangles by turning each wall direction onto the x axis.
"""

from __future__ import annotations

import numpy as np

from pcrecon.model import Mesh, WallFace

#: decimals of normals and plane offsets when grouping triangles into planes
#: (1e-6: meshes from manifold3d are exact to ~1e-12; distinct walls differ by mm)
_DEC = 6
#: two triangles meet at a feature edge when their normals differ by more than this (radians)
FEATURE_ANGLE = np.deg2rad(1.0)


def prism(poly: np.ndarray, z0: float, z1: float):
    """A vertical prism (manifold3d) over a counter-clockwise plan polygon (k, 2), from z0 to z1."""
    import manifold3d as m3d

    cs = m3d.CrossSection([np.asarray(poly, float).tolist()], m3d.FillRule.Positive)
    return m3d.Manifold.extrude(cs, float(z1 - z0)).translate([0.0, 0.0, float(z0)])


def _normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = v[f]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    ln = np.linalg.norm(n, axis=1)
    ok = ln > 1e-12
    n[ok] /= ln[ok, None]
    n[~ok] = 0.0
    return n, ok


def plane_ids(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Plane index per triangle (-1 for degenerate ones); same plane = same normal and offset."""
    n, ok = _normals(v, f)
    off = np.einsum("ij,ij->i", n, v[f[:, 0]])
    key = np.round(np.column_stack([n, off]), _DEC) + 0.0
    ids = np.full(len(f), -1, np.int64)
    if ok.any():
        _, inv = np.unique(key[ok], axis=0, return_inverse=True)
        ids[ok] = inv.reshape(-1)
    return ids


def polyhedron_corners(vertices: np.ndarray, faces: np.ndarray, curved=None,
                       smooth_deg: float = 10.0) -> np.ndarray:
    """Vertices where three or more planes with independent normals meet.

    ``curved``: optional function of plan points (n, 2) -> bool (n,), True on a
    curved wall; there a vertex is a corner only when its wall planes turn by
    ``smooth_deg`` or more (not the facets of a circle's polygon, nor a tangential
    join of an arc and a wall).

    Returns
    -------
    (c, 3) float64, sorted lexicographically, duplicates merged.
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    n, _ = _normals(v, f)
    pid = plane_ids(v, f)
    uniq, inv = np.unique(np.round(v, 7), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    planes: dict = {}
    for t in np.flatnonzero(pid >= 0):
        for k in range(3):
            planes.setdefault(int(inv[f[t, k]]), {})[int(pid[t])] = n[t]
    out = [uniq[i] for i, d in planes.items()
           if len(d) >= 3 and np.linalg.matrix_rank(np.array(list(d.values())), tol=1e-3) == 3]
    if out and curved is not None:
        keep = []
        on = curved(np.array(out)[:, :2])
        for p, o in zip(out, on):
            if o:
                d = planes[int(np.flatnonzero(np.all(uniq == p, axis=1))[0])]
                wn = np.array([q for q in d.values() if abs(q[2]) < 1e-6])
                turn = np.rad2deg(np.arccos(np.clip((wn @ wn.T).min(), -1, 1))) if len(wn) > 1 else 0.0
                if turn < smooth_deg:
                    continue
            keep.append(p)
        out = keep
    if not out:
        return np.zeros((0, 3))
    c = np.array(out)
    return c[np.lexsort((c[:, 2], c[:, 1], c[:, 0]))]


def feature_edges(mesh: Mesh) -> np.ndarray:
    """Mesh edges between triangles of different planes, merged into maximal segments, (e, 2, 3)."""
    from pcrecon.manhattan.wireframe import merge_segments

    v = np.asarray(mesh.vertices, float)
    f = np.asarray(mesh.faces, np.int64)
    n, _ = _normals(v, f)
    uniq, inv = np.unique(np.round(v, 7), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    edges: dict = {}
    for t in range(len(f)):
        for k in range(3):
            a, b = int(inv[f[t, k]]), int(inv[f[t, (k + 1) % 3]])
            edges.setdefault((min(a, b), max(a, b)), []).append(t)
    segs = []
    for (a, b), ts in edges.items():
        if len(ts) == 2 and np.arccos(np.clip(n[ts[0]] @ n[ts[1]], -1, 1)) <= FEATURE_ANGLE:
            continue
        segs.append((uniq[a], uniq[b]))
    if not segs:
        return np.zeros((0, 2, 3))
    s = np.array(segs)
    return merge_segments(s[:, 0], s[:, 1])


def _rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wall_faces(mesh: Mesh) -> list[WallFace]:
    """Vertical faces of the solid as rectangles, at any orientation; normals into the room.

    The vertical triangles of each wall direction are turned onto the x/y axes and
    decomposed by :func:`pcrecon.manhattan.wireframe.wall_faces`, then turned back.
    Ids in deterministic order (direction, then the Manhattan order within it).
    """
    from pcrecon.manhattan.wireframe import wall_faces as axis_faces

    v = np.asarray(mesh.vertices, float)
    f = np.asarray(mesh.faces, np.int64)
    n, ok = _normals(v, f)
    vert = ok & (np.abs(n[:, 2]) < 1e-6)
    raw = np.arctan2(n[:, 1], n[:, 0]) % (np.pi / 2)
    ang = np.round(raw, _DEC)
    out: list = []
    for a in np.unique(ang[vert]):
        sel = vert & (ang == a)
        # the exact angle of the group (the rounded key would tilt its faces by up to 1e-6 rad)
        R = _rot(-float(np.median(raw[sel])))
        sub = Mesh(v @ R.T, f[sel])
        for wf in axis_faces(sub):
            out.append(WallFace(len(out), np.asarray(wf.corners) @ R, np.asarray(wf.normal) @ R))
    return out


def wireframe(solid: Mesh, openings: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The solid's feature edges and each opening's outline, (e, 2, 3), with their kinds
    ("room", "door", "window") (e,) str."""
    edges = feature_edges(solid)
    wf, kinds = [edges], ["room"] * len(edges)
    for o in openings:
        c = np.asarray(o.corners)
        wf.append(np.stack([c, np.roll(c, -1, axis=0)], axis=1))
        kinds += [o.kind] * 4
    return np.concatenate(wf), np.array(kinds, dtype=object).astype(str)
