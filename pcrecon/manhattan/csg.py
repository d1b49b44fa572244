"""Boolean operations on the cuboids with manifold3d (seed 001, section 2.4.1).

The cuboids of each plane are united into that plane's solid; the three plane
solids are intersected, which keeps only the space that every projection saw
as interior.  manifold3d's booleans are exact for these axis-aligned inputs
(all coordinates come from the same snapped line positions), so faces of
different planes that should coincide do coincide.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.model import Cuboid, Mesh


def _cube(c: Cuboid):
    import manifold3d as m3d

    size = np.asarray(c.hi, dtype=np.float64) - np.asarray(c.lo, dtype=np.float64)
    return m3d.Manifold.cube(tuple(float(s) for s in size)).translate(tuple(float(v) for v in c.lo))


def union(cuboids: list[Cuboid]):
    """Union of cuboids as a ``manifold3d.Manifold``."""
    import manifold3d as m3d

    if not cuboids:
        raise ReconstructionError("no cuboids to unite")
    parts = [_cube(c) for c in cuboids]
    if len(parts) == 1:
        return parts[0]
    return m3d.Manifold.batch_boolean(parts, m3d.OpType.Add)


def plane_solid(polygon: np.ndarray, plane: str, lo: float, hi: float):
    """The union of a plane's cuboids, built as one prism.

    manifold3d treats exactly touching operands of a union as disjoint
    (symbolic perturbation), so the union of a polygon's rectangle partition
    would keep the shared faces as internal double walls.  Extruding the
    polygon itself gives the same point set as the union of its rectangles
    extruded with the same extent, without internal faces.

    Parameters
    ----------
    polygon : (m, 2) float64, plane coordinates, counter-clockwise
    plane : {"XY", "YZ", "XZ"}
    lo, hi : float, extent along the missing axis
    """
    import manifold3d as m3d

    from pcrecon.manhattan.projection import PLANES

    a, b, c = PLANES[plane]
    cs = m3d.CrossSection([np.asarray(polygon, dtype=np.float64)], m3d.FillRule.Positive)
    prism = m3d.Manifold.extrude(cs, float(hi - lo))
    # Extrusion frame (u, v, w) -> pose frame: coordinate a = u, b = v, c = w + lo,
    # with the sign of w flipped when (a, b, c) is an odd permutation, so the
    # matrix is a proper rotation and the mesh keeps its outward orientation.
    perm_sign = np.linalg.det(np.eye(3)[[a, b, c]])
    m = np.zeros((3, 4))
    m[a, 0] = 1.0
    m[b, 1] = 1.0
    m[c, 2] = perm_sign
    m[c, 3] = lo if perm_sign > 0 else hi
    return prism.transform(m)


def _snap_vertices(v: np.ndarray, values: dict, tol: float = 1e-6) -> np.ndarray:
    # manifold3d's cross sections round coordinates to ~1e-8 m; put every
    # vertex coordinate back onto the exact line position it came from.
    v = v.copy()
    for ax, vals in values.items():
        vals = np.unique(np.asarray(vals, dtype=np.float64))
        if vals.size == 0:
            continue
        j = np.clip(np.searchsorted(vals, v[:, ax]), 1, max(len(vals) - 1, 1))
        lo = vals[j - 1]
        hi = vals[np.minimum(j, len(vals) - 1)]
        near = np.where(np.abs(v[:, ax] - lo) <= np.abs(v[:, ax] - hi), lo, hi)
        ok = np.abs(v[:, ax] - near) <= tol
        v[ok, ax] = near[ok]
    return v


def interior_solid(per_plane: dict, polygons: dict | None = None, extents: dict | None = None) -> Mesh:
    """Intersection of the per-plane unions.

    Parameters
    ----------
    per_plane : dict plane -> list of Cuboid
        The cuboids of each plane (used when ``polygons`` is not given).
    polygons : dict plane -> (m, 2) polygon, optional
    extents : dict plane -> (lo, hi), optional
        With ``polygons``: each plane's union is built as one prism
        (:func:`plane_solid`), identical in shape to the union of its cuboids.

    Returns
    -------
    Mesh
        Closed, outward-oriented triangle mesh of the interior (pose frame).
    """
    import manifold3d as m3d

    if polygons is not None:
        solids = [plane_solid(polygons[p], p, *extents[p]) for p in sorted(polygons)]
    else:
        solids = [union(per_plane[p]) for p in sorted(per_plane)]
    result = m3d.Manifold.batch_boolean(solids, m3d.OpType.Intersect) if len(solids) > 1 else solids[0]
    mesh = result.to_mesh()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
    values: dict = {0: [], 1: [], 2: []}
    for cubs in per_plane.values():
        for cb in cubs:
            for ax in range(3):
                values[ax] += [float(cb.lo[ax]), float(cb.hi[ax])]
    v = _snap_vertices(v, values)
    if len(f) == 0:
        raise ReconstructionError("the three projections have no interior in common "
                                  "(the plane solids do not intersect)")
    return Mesh(v, f)


def cell_solid(xs: np.ndarray, ys: np.ndarray, zs: np.ndarray, per_plane: dict) -> np.ndarray:
    """Occupancy of the grid cells spanned by the line coordinates.

    Independent of manifold3d; used to check the solid and to split faces.

    Returns
    -------
    (len(xs)-1, len(ys)-1, len(zs)-1) bool
        True where a cell's centre lies inside every plane's union.
    """
    cx = 0.5 * (xs[:-1] + xs[1:])
    cy = 0.5 * (ys[:-1] + ys[1:])
    cz = 0.5 * (zs[:-1] + zs[1:])
    X, Y, Z = np.meshgrid(cx, cy, cz, indexing="ij")
    inside = np.ones(X.shape, dtype=bool)
    for plane, cubs in per_plane.items():
        m = np.zeros(X.shape, dtype=bool)
        for c in cubs:
            m |= ((X > c.lo[0]) & (X < c.hi[0]) & (Y > c.lo[1]) & (Y < c.hi[1])
                  & (Z > c.lo[2]) & (Z < c.hi[2]))
        inside &= m
    return inside
