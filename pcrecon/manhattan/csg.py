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


def interior_solid(per_plane: dict) -> Mesh:
    """Intersection of the per-plane unions.

    Parameters
    ----------
    per_plane : dict plane -> list of Cuboid

    Returns
    -------
    Mesh
        Closed, outward-oriented triangle mesh of the interior (pose frame).
    """
    import manifold3d as m3d

    solids = [union(per_plane[p]) for p in sorted(per_plane)]
    result = m3d.Manifold.batch_boolean(solids, m3d.OpType.Intersect) if len(solids) > 1 else solids[0]
    mesh = result.to_mesh()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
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
