"""Wireframe, corners, wall faces and levels of the interior solid.

Everything is derived from the closed mesh of :func:`pcrecon.manhattan.csg.interior_solid`
in the pose-normalised frame, where every face is axis-parallel:

* triangles are grouped into planar faces by (normal axis, sign, offset);
* feature edges are mesh edges whose two triangles belong to different
  orientations (the face normal changes there), merged into maximal segments;
* corners are vertices where faces of all three orientations meet;
* vertical faces become :class:`~pcrecon.model.WallFace` rectangles (an
  L-shaped wall outline is split into rectangles along vertical lines);
* horizontal faces become :class:`~pcrecon.model.Level` floors and ceilings.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from pcrecon.geometry.polygons import polygon_area
from pcrecon.model import Level, Mesh, WallFace
from pcrecon.manhattan.primitives import polygon_to_rectangles

_ROUND = 7  # decimals (0.1 um) when grouping coordinates that must be equal


def triangle_normals(mesh: Mesh) -> np.ndarray:
    """(f, 3) unit normals (zero for degenerate triangles)."""
    v = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    ln = np.linalg.norm(n, axis=1)
    out = np.zeros_like(n)
    ok = ln > 1e-14
    out[ok] = n[ok] / ln[ok, None]
    return out


def _orientation(normals: np.ndarray) -> np.ndarray:
    # Signed axis code per triangle: +-1, +-2, +-3 for +-x, +-y, +-z; 0 if degenerate.
    ax = np.argmax(np.abs(normals), axis=1)
    sign = np.sign(normals[np.arange(len(normals)), ax])
    code = (ax + 1) * sign
    code[np.abs(normals).max(axis=1) < 0.5] = 0
    return code.astype(np.int64)


def planar_faces(mesh: Mesh) -> dict:
    """Group triangles into axis-parallel planes.

    Returns
    -------
    dict (code, offset) -> (t,) int64 triangle indices
        ``code`` is the signed outward axis (+-1, +-2, +-3), ``offset`` the plane's
        coordinate along that axis (rounded to 0.1 micrometre).
    """
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    code = _orientation(triangle_normals(mesh))
    groups: dict = defaultdict(list)
    for t, c in enumerate(code):
        if c == 0:
            continue
        ax = abs(c) - 1
        off = round(float(v[f[t], ax].mean()), _ROUND)
        groups[(int(c), off)].append(t)
    return {k: np.array(g, dtype=np.int64) for k, g in sorted(groups.items())}


def feature_edges(mesh: Mesh) -> np.ndarray:
    """Edges where the face normal changes, merged into maximal straight segments.

    Returns
    -------
    (e, 2, 3) float64
    """
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    code = _orientation(triangle_normals(mesh))
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    tri = np.tile(np.arange(len(f)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, tri = key[order], tri[order]
    same = np.all(key[1:] == key[:-1], axis=1)
    # Each manifold edge appears exactly twice (one per adjacent triangle).
    i = np.flatnonzero(same)
    differs = code[tri[i]] != code[tri[i + 1]]
    edges = key[i[differs]]
    return merge_segments(v[edges[:, 0]], v[edges[:, 1]])


def merge_segments(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Merge collinear, touching axis-parallel segments into maximal ones.

    Parameters
    ----------
    a, b : (e, 3) float64, segment end points

    Returns
    -------
    (m, 2, 3) float64, deterministic order.
    """
    lines: dict = defaultdict(list)
    rest = []
    for p, q in zip(a, b):
        d = q - p
        ax = int(np.argmax(np.abs(d)))
        off = np.abs(np.delete(d, ax))
        if off.max() > 1e-9 * max(1.0, np.abs(d).max()):
            rest.append((p, q))  # not axis-parallel: keep as is
            continue
        key = (ax,) + tuple(round(float(c), _ROUND) for c in np.delete(p, ax))
        lo, hi = sorted((float(p[ax]), float(q[ax])))
        lines[key].append((lo, hi))
    out = []
    for key in sorted(lines):
        ax = key[0]
        others = [i for i in range(3) if i != ax]
        iv = sorted(lines[key])
        cur = list(iv[0])
        merged = []
        for lo, hi in iv[1:]:
            if lo <= cur[1] + 1e-9:
                cur[1] = max(cur[1], hi)
            else:
                merged.append(cur)
                cur = [lo, hi]
        merged.append(cur)
        for lo, hi in merged:
            p = np.zeros(3)
            q = np.zeros(3)
            p[others] = key[1:]
            q[others] = key[1:]
            p[ax], q[ax] = lo, hi
            out.append((p, q))
    out.extend(rest)
    if not out:
        return np.zeros((0, 2, 3))
    return np.array([[p, q] for p, q in out], dtype=np.float64)


def solid_corners(mesh: Mesh) -> np.ndarray:
    """Vertices where faces of all three axis orientations meet.

    Returns
    -------
    (c, 3) float64, sorted lexicographically (x, y, z), duplicates merged.
    """
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    code = np.abs(_orientation(triangle_normals(mesh)))
    keys = np.round(v, _ROUND)
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mask = np.zeros((len(uniq), 4), dtype=bool)
    for k in range(3):
        mask[inv[f[:, k]], code] = True
    is_corner = mask[:, 1] & mask[:, 2] & mask[:, 3]
    c = uniq[is_corner]
    return c[np.lexsort((c[:, 2], c[:, 1], c[:, 0]))]


def _face_polygons(v: np.ndarray, f: np.ndarray, tris: np.ndarray, dims: tuple[int, int]) -> list:
    # Union of a planar face's triangles in 2D -> shapely polygons.
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    polys = []
    for t in tris:
        p = v[f[t]][:, list(dims)]
        poly = Polygon(p)
        if poly.area > 1e-14:
            polys.append(poly)
    if not polys:
        return []
    u = unary_union(polys)
    geoms = list(getattr(u, "geoms", [u]))
    out = []
    for g in geoms:
        g = g.buffer(0)
        if g.is_empty or g.area < 1e-10:
            continue
        out.extend(list(getattr(g, "geoms", [g])))
    return out


def _rings(poly) -> list[np.ndarray]:
    rings = [np.asarray(poly.exterior.coords)[:-1]]
    rings += [np.asarray(r.coords)[:-1] for r in poly.interiors]
    return rings


def _rectangles_of(poly) -> list:
    # Rectangles of a rectilinear shapely polygon (holes included) along vertical lines.
    return polygon_to_rectangles(_rings(poly), eps=1e-9, decimals=_ROUND)


def wall_faces(mesh: Mesh, min_size: float = 1e-6) -> list[WallFace]:
    """Vertical faces of the solid as rectangles (pose frame).

    Each planar vertical face is decomposed into rectangles along vertical lines
    (maximal in width for equal height ranges).  Normals point into the room.

    Returns
    -------
    list of WallFace, ids in deterministic order (axis, offset, u, z).
    """
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    items = []
    for (code, off), tris in planar_faces(mesh).items():
        ax = abs(code) - 1
        if ax == 2:
            continue
        other = 1 - ax  # horizontal axis along the wall
        n_out = np.zeros(3)
        n_out[ax] = np.sign(code)
        n_in = -n_out
        right = np.cross(-n_in, [0.0, 0.0, 1.0])  # viewer inside looks along -n_in
        sgn = float(np.sign(right[other]))
        for poly in _face_polygons(v, f, tris, (other, 2)):
            for u0, u1, z0, z1 in _rectangles_of(poly):
                if u1 - u0 < min_size or z1 - z0 < min_size:
                    continue
                # Bottom-left seen from inside is the end with the smaller 'right' coordinate.
                ul, ur = (u0, u1) if sgn > 0 else (u1, u0)
                c = np.zeros((4, 3))
                c[:, ax] = off
                c[:, other] = [ul, ur, ur, ul]
                c[:, 2] = [z0, z0, z1, z1]
                items.append(((ax, off, min(u0, u1), z0), c, n_in))
    items.sort(key=lambda t: t[0])
    return [WallFace(i, c, n) for i, (_, c, n) in enumerate(items)]


def levels(mesh: Mesh) -> list[Level]:
    """Floors (outward normal -z) and ceilings (+z) grouped by elevation.

    Returns
    -------
    list of Level, floors first (by elevation), then ceilings.
    """
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    out = []
    for (code, off), tris in planar_faces(mesh).items():
        if abs(code) != 3:
            continue
        kind = "floor" if code < 0 else "ceiling"
        polys = []
        for poly in _face_polygons(v, f, tris, (0, 1)):
            ring = np.asarray(poly.exterior.coords)[:-1]
            if polygon_area(ring) < 0:
                ring = ring[::-1]
            polys.append(np.column_stack([ring, np.full(len(ring), off)]))
        polys.sort(key=lambda p: (p[:, 0].min(), p[:, 1].min()))
        out.append(Level(kind, float(off), tuple(polys)))
    out.sort(key=lambda lv: (lv.kind != "floor", lv.elevation))
    return out
