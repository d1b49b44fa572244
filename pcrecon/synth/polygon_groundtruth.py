"""The exact truth of a polygon-prism scene (issue 19), in its scan's local frame.

Footprint, the 3D corners of the interior solid, the wall directions, the ceiling
heights, the openings and the curved walls' circles, derived from the scene's
:class:`pcrecon.synth.polygon_spec.PolygonSpec` (never from the scan).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.synth.polygon_spec import interior_manifold
from pcrecon.synth.scene import Scene, manifold_to_mesh


@dataclass(frozen=True, eq=False)
class PolygonTruth:
    """Exact truth of a polygon-prism scene, in the scan's local frame.

    Parameters
    ----------
    footprint : (k, 3) float64
        Outline of the union of the parts at floor level, counter-clockwise.
    corners : (c, 3) float64
        Vertices of the interior solid where three or more face planes meet.
    wall_angles_deg : (w,) float64
        Distinct wall directions in [0, 180) degrees (local frame).
    ceilings : (h,) float64
        Ceiling heights above the floor, metres.
    floor : float
        Floor elevation (local z).
    openings : tuple of dict
        ``kind``, ``corners`` (4, 3), ``width``, ``height``, ``sill`` (above the floor),
        ``wall_angle_deg`` (direction of its wall).
    solid_vertices, solid_faces : the interior solid (local frame) for surface scores
    arcs : tuple of dict
        Curved walls: ``centre`` (2,) local frame, ``radius`` metres.  Their polygon vertices
        are no corners (nor the smooth joins where an arc meets a wall tangentially:
        :func:`smooth_corner`); their edges no wall directions.
    """

    footprint: np.ndarray
    corners: np.ndarray
    wall_angles_deg: np.ndarray
    ceilings: np.ndarray
    floor: float
    openings: tuple
    solid_vertices: np.ndarray
    solid_faces: np.ndarray
    arcs: tuple = ()

    def surface_points(self, spacing: float = 0.02, seed: int = 0) -> np.ndarray:
        """Sample of the interior solid's surface (local frame)."""
        from pcrecon.manhattan.evaluate import sample_mesh
        from pcrecon.model import Mesh

        return sample_mesh(Mesh(self.solid_vertices, self.solid_faces), spacing, seed)


def _angle_deg(u: np.ndarray) -> float:
    return float(np.rad2deg(np.arctan2(u[1], u[0])) % 180.0)


def polygon_truth(scene: Scene) -> PolygonTruth:
    """Truth of a scene made by :func:`polygon_scene`, in its scan's local frame."""
    from pcrecon.anyangle.solid import polyhedron_corners

    spec = scene.spec
    v, f = manifold_to_mesh(interior_manifold(spec))
    loc = lambda p: scene.to_local(np.asarray(p, float))  # noqa: E731
    fp = spec.footprint().simplify(1e-9)
    z0 = min(z for _, z, _ in spec.parts)
    ring = np.asarray(fp.exterior.coords)[:-1]
    ring = ring if fp.exterior.is_ccw else ring[::-1]
    edges = np.roll(ring, -1, axis=0) - ring
    arcs = [{"centre": c, "radius": r} for c, r in spec.arcs]
    curved = None
    if arcs:
        from pcrecon.anyangle.curved import T as curved_T, on_arc

        a, b = on_arc(ring, arcs, 1e-6), on_arc(np.roll(ring, -1, axis=0), arcs, 1e-6)
        edges = edges[(a < 0) | (a != b)]  # (the segments of an arc have no wall direction)
        curved = lambda xy: on_arc(xy, arcs, 1e-6) >= 0  # noqa: E731
    angles = sorted({round((_angle_deg(e) + scene.rotation * 180 / np.pi) % 180.0, 9) for e in edges})
    ops = []
    for o in spec.openings:
        _, u, _ = o.frame()
        ops.append({"kind": o.kind, "corners": loc(o.corners()), "width": o.width, "height": o.z1 - o.z0,
                    "sill": o.z0 - z0,
                    "wall_angle_deg": (_angle_deg(u) + np.rad2deg(scene.rotation)) % 180.0})
    return PolygonTruth(
        footprint=loc(np.column_stack([ring, np.full(len(ring), z0)])),
        corners=loc(polyhedron_corners(v, f, curved, curved_T("smooth_turn_deg") if arcs else 10.0)),
        wall_angles_deg=np.array(angles),
        ceilings=np.array(sorted({z1 - z0 for _, _, z1 in spec.parts})),
        floor=float(loc([[0, 0, z0]])[0, 2]),
        openings=tuple(ops),
        solid_vertices=loc(v),
        solid_faces=f,
        arcs=tuple({"centre": loc([[*c, z0]])[0, :2], "radius": float(r)} for c, r in spec.arcs),
    )
