"""Triangle-mesh primitives: (vertices (v, 3) float64, triangles (t, 3) int) pairs.

Closed primitives face outwards (counter-clockwise seen from outside).  The
synthetic scenes, the scaffold exporter and the tests build their meshes from
these; a mesh file is written by :func:`pcrecon.io.obj.write_obj`.  :func:`closest_on_triangles`
and :func:`closest_on_mesh` give the closest point of points on triangles (the deviation
job's point-to-surface terms).
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np


def box_mesh(lo: Sequence[float], hi: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Closed axis-aligned box, outward-facing triangles.

    Returns
    -------
    vertices : (8, 3) float64
    triangles : (12, 3) int64
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    v = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]]
                  for i in range(8)])
    t = np.array([
        [0, 2, 1], [1, 2, 3],  # -z
        [4, 5, 6], [5, 7, 6],  # +z
        [0, 1, 4], [1, 5, 4],  # -y
        [2, 6, 3], [3, 6, 7],  # +y
        [0, 4, 2], [2, 4, 6],  # -x
        [1, 3, 5], [3, 7, 5],  # +x
    ], dtype=np.int64)
    return v, t


def cylinder_mesh(center_bottom: Sequence[float], radius: float, height: float,
                  segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Closed vertical cylinder (prism with ``segments`` sides)."""
    cx, cy, cz = (float(c) for c in center_bottom)
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([cx + radius * np.cos(a), cy + radius * np.sin(a)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, cz)])
    top = np.column_stack([ring, np.full(segments, cz + height)])
    v = np.vstack([bottom, top, [[cx, cy, cz]], [[cx, cy, cz + height]]])
    tris = []
    cb, ct = 2 * segments, 2 * segments + 1
    for i in range(segments):
        j = (i + 1) % segments
        tris += [[i, j, segments + j], [i, segments + j, segments + i],
                 [cb, j, i], [ct, segments + i, segments + j]]
    return v, np.asarray(tris, dtype=np.int64)


def quad_mesh(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planar quadrilateral from 4 corners (in order), two triangles."""
    return np.asarray(corners, float).reshape(4, 3), np.array([[0, 1, 2], [0, 2, 3]], np.int64)


def merge_meshes(parts: Iterable[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate several (vertices, triangles) meshes into one."""
    vs, ts, n = [], [], 0
    for v, t in parts:
        vs.append(np.asarray(v, float))
        ts.append(np.asarray(t, np.int64) + n)
        n += len(v)
    if not vs:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return np.vstack(vs), np.vstack(ts)


def tube_mesh(start, end, radius, sides: int = 12):
    """Closed prism approximating a cylinder from ``start`` to ``end`` (any direction):
    (2 sides + 2, 3) vertices, (4 sides, 3) faces."""
    a, b = np.asarray(start, float), np.asarray(end, float)
    d = b - a
    d /= np.linalg.norm(d)
    e1 = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    ang = 2 * np.pi * np.arange(sides) / sides
    ring = radius * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    v = np.vstack([a + ring, b + ring, a, b])
    f = []
    for i in range(sides):
        j = (i + 1) % sides
        f += [(i, j, sides + j), (i, sides + j, sides + i)]
        f += [(2 * sides, j, i), (2 * sides + 1, sides + i, sides + j)]
    return v, np.array(f)


def hexahedron_mesh(corners):
    """Closed box from 8 corners in (i, j, k) order (corner ``4 i + 2 j + k``, as
    :meth:`pcrecon.scaffold.toeboards.Toeboard.corners`), triangles facing outwards:
    (8, 3) float64, (12, 3) int."""
    c = np.asarray(corners, float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = []
    centre = c.mean(axis=0)
    for q in quads:
        tri = [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
        n = np.cross(c[q[1]] - c[q[0]], c[q[2]] - c[q[0]])
        if n @ (c[list(q)].mean(axis=0) - centre) < 0:
            tri = [t[::-1] for t in tri]
        f += tri
    return c, np.array(f)


def closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Closest point of each point on each triangle (Ericson, Real-Time Collision Detection 5.1.5).

    Parameters
    ----------
    p : (n, 3) points, metres
    tri : (t, 3, 3) triangle corners, metres, or (n, t, 3, 3): triangles of each point

    Returns
    -------
    (n, t, 3) closest points, metres
    """
    tri = tri[None] if tri.ndim == 3 else tri
    a, b, c = tri[:, :, 0], tri[:, :, 1], tri[:, :, 2]
    P = p[:, None, :]
    ab, ac = b - a, c - a
    dot = lambda u, v: np.einsum("...j,...j->...", u, v)  # noqa: E731
    ap, bp, cp = P - a, P - b, P - c
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    den = va + vb + vc
    den = np.where(np.abs(den) < 1e-300, 1e-300, den)
    out = a + (vb / den)[..., None] * ab + (vc / den)[..., None] * ac  # inside the triangle
    # the Voronoi regions of the edges and corners (disjoint: the order does not matter)
    with np.errstate(divide="ignore", invalid="ignore"):
        wbc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        for m, q in (((va <= 0) & (d4 >= d3) & (d5 >= d6), b + wbc[..., None] * (c - b)),
                     ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + (d2 / (d2 - d6))[..., None] * ac),
                     ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + (d1 / (d1 - d3))[..., None] * ab),
                     ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, out.shape)),
                     ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, out.shape)),
                     ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, out.shape))):
            out = np.where(m[..., None], q, out)
    return out


def closest_on_mesh(p: np.ndarray, tri: np.ndarray, chunk: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) closest point of each point ``p`` (n, 3) on the triangles ``tri`` (t, 3, 3) and (n,) the triangle.

    ``chunk`` bounds the (points x triangles) temporaries of :func:`closest_on_triangles`.
    """
    out, which = np.zeros((len(p), 3)), np.zeros(len(p), np.int64)
    step = max(1, chunk // max(len(tri), 1))
    for s in range(0, len(p), step):
        c = closest_on_triangles(p[s:s + step], tri)
        j = np.argmin(np.einsum("ntj,ntj->nt", c - p[s:s + step, None], c - p[s:s + step, None]), axis=1)
        out[s:s + step], which[s:s + step] = c[np.arange(len(j)), j], j
    return out, which


def manifold_to_mesh(solid) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a manifold3d solid, (v, 3) float64 and (t, 3) int64."""
    mesh = solid.to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    t = np.asarray(mesh.tri_verts, dtype=np.int64).reshape(-1, 3)
    return v, t


def weld_mesh(vertices: np.ndarray, faces: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with vertices closer than ``tol`` merged and the triangles that collapse dropped.

    Booleans of solids whose coordinates came through different computations (a footprint
    from shapely, a solid from manifold3d) leave vertex pairs a nanometre apart joined by
    sliver triangles; an IFC writer rounding coordinates turns them into duplicate points
    and open shells (buildingSMART GEM111, GEM001).

    Parameters
    ----------
    vertices : (v, 3) float64, metres
    faces : (t, 3) int
    tol : float, metres

    Returns
    -------
    (vertices (w, 3) float64, faces (s, 3) int64): each merged group at its first vertex,
    unused vertices removed, order otherwise kept.
    """
    from scipy.spatial import cKDTree

    from pcrecon.geometry.graphs import components

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    pairs = cKDTree(v).query_pairs(tol, output_type="ndarray")
    _, lab = components(len(v), pairs)
    first = np.full(int(lab.max()) + 1 if len(lab) else 0, len(v), dtype=np.int64)
    np.minimum.at(first, lab, np.arange(len(v)))
    f = first[lab[f]]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    used, inv = np.unique(f, return_inverse=True)
    return v[used], inv.reshape(-1, 3).astype(np.int64)
