"""A room whose walls stand at any plan angle: its specification and its scannable scene.

:class:`PolygonSpec` (vertical prisms over plan polygons, room frame) with its openings
(:class:`PolyOpening`) through the wall of one outline edge; :func:`polygon_scene` builds
the triangle scene by CSG (the module docstring of :mod:`pcrecon.synth.polygon`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pcrecon.anyangle.solid import prism as _prism
from pcrecon.errors import InvalidParameter
from pcrecon.geometry.meshes import quad_mesh
from pcrecon.synth.scene import GLASS_RECESS, GLASS_TRANSMITTANCE, Scene, SceneObject, shell_objects

_RGB = {"wall": ((0.86, 0.85, 0.80), 0.7), "floor": ((0.55, 0.50, 0.45), 0.45),
        "ceiling": ((0.93, 0.93, 0.92), 0.8), "reveal": ((0.80, 0.79, 0.75), 0.7),
        "facade": ((0.75, 0.65, 0.55), 0.55)}


@dataclass(frozen=True)
class PolyOpening:
    """A rectangular opening through the wall of one outline edge (room frame).

    Parameters
    ----------
    kind : {"door", "window"}
    a, b : (2,) float
        The outline edge (room side of the wall), in the interior's counter-clockwise order.
    s0 : float, metres
        Start of the opening along the edge, from ``a``.
    width : float, metres
    z0, z1 : float, metres
        Bottom and top (absolute z); a door's z0 is the floor.
    """

    kind: str
    a: tuple
    b: tuple
    s0: float
    width: float
    z0: float
    z1: float

    def __post_init__(self) -> None:
        if self.kind not in ("door", "window"):
            raise InvalidParameter(f"opening kind must be 'door' or 'window', got {self.kind!r}")
        length = float(np.hypot(*(np.subtract(self.b, self.a))))
        if not (0 < self.s0 and self.s0 + self.width < length and self.z0 < self.z1):
            raise InvalidParameter(f"opening must lie inside its edge (length {length:.2f} m) with z0 < z1: {self}")

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Edge start (2,), unit direction u (2,) and inward normal n (2,)."""
        a = np.asarray(self.a, float)
        u = np.asarray(self.b, float) - a
        u /= np.linalg.norm(u)
        return a, u, np.array([-u[1], u[0]])

    def corners(self) -> np.ndarray:
        """(4, 3) rectangle on the wall face, bottom-left first, counter-clockwise seen from inside."""
        a, u, _ = self.frame()
        p0, p1 = a + self.s0 * u, a + (self.s0 + self.width) * u
        return np.array([[*p0, self.z0], [*p1, self.z0], [*p1, self.z1], [*p0, self.z1]])


@dataclass(frozen=True)
class PolygonSpec:
    """An interior as the union of vertical prisms (room frame).

    Parameters
    ----------
    parts : tuple of ((k, 2) polygon, z0, z1)
        Counter-clockwise plan polygons with their floor and ceiling heights.
    openings : tuple of PolyOpening
    clutter : tuple of ((v, 3), (t, 3)) meshes standing on the floor
    wall_thickness, slab_thickness : float, metres
    arcs : tuple of ((2,) centre, radius) curved walls (vertical cylinders) of the outline, whose
        polygon vertices (:func:`arc_points`, within ``ARC_TOL``) lie on the circle
    """

    parts: tuple
    openings: tuple = ()
    clutter: tuple = ()
    wall_thickness: float = 0.2
    slab_thickness: float = 0.25
    arcs: tuple = ()

    def footprint(self):
        """Union of the parts' plan polygons (shapely)."""
        from shapely.geometry import Polygon
        from shapely.ops import unary_union

        return unary_union([Polygon(np.asarray(pg, float)) for pg, _, _ in self.parts])

    def inside(self, p: np.ndarray, eps: float = 0.0) -> np.ndarray:
        """Whether points (n, 3) lie inside the interior (``eps`` > 0 grows it)."""
        import shapely
        from shapely.geometry import Polygon

        p = np.asarray(p, float).reshape(-1, 3)
        out = np.zeros(len(p), bool)
        for pg, z0, z1 in self.parts:
            poly = Polygon(np.asarray(pg, float)).buffer(eps, join_style="mitre")
            zin = (p[:, 2] >= z0 - eps) & (p[:, 2] <= z1 + eps)
            out |= zin & shapely.contains_xy(poly, p[:, 0], p[:, 1])
        return out

    # (duck type of ManhattanSpec for scenes.exterior_world)
    neighbours = ()

    def box_array(self) -> np.ndarray:
        xy = np.vstack([np.asarray(pg, float) for pg, _, _ in self.parts])
        z0 = min(z for _, z, _ in self.parts)
        z1 = max(z for _, _, z in self.parts)
        return np.array([[[*xy.min(axis=0), z0], [*xy.max(axis=0), z1]]])


def _grown(poly: np.ndarray, t: float) -> np.ndarray:
    from shapely.geometry import Polygon

    g = Polygon(np.asarray(poly, float)).buffer(t, join_style="mitre", mitre_limit=20.0)
    ring = np.asarray(g.exterior.coords)[:-1]
    return ring if g.exterior.is_ccw else ring[::-1]


def _cut(o: PolyOpening, depth_out: float, depth_in: float):
    """The opening's box, ``depth_in`` into the room and ``depth_out`` behind the face."""
    import manifold3d as m3d

    if hasattr(o, "cut"):  # (an opening in a curved wall: synth.polygon_arcs)
        return o.cut(depth_out, depth_in)
    a, u, n = o.frame()
    box = m3d.Manifold.cube([o.width, depth_out + depth_in, o.z1 - o.z0]).translate([o.s0, -depth_out, o.z0])
    m = [[u[0], n[0], 0.0, a[0]], [u[1], n[1], 0.0, a[1]], [0.0, 0.0, 1.0, 0.0]]
    return box.transform(m)


def _in_cuts(spec: PolygonSpec, p: np.ndarray, depth_out: float) -> np.ndarray:
    out = np.zeros(len(p), bool)
    for o in spec.openings:
        if hasattr(o, "in_cut"):
            out |= o.in_cut(p)
            continue
        a, u, n = o.frame()
        s = (p[:, :2] - a) @ u
        d = (p[:, :2] - a) @ n
        out |= ((s > o.s0) & (s < o.s0 + o.width) & (d > -depth_out) & (d < 0.05)
                & (p[:, 2] > o.z0) & (p[:, 2] < o.z1))
    return out


def interior_manifold(spec: PolygonSpec):
    """The interior solid (manifold3d) in the room frame."""
    import manifold3d as m3d

    return m3d.Manifold.batch_boolean([_prism(pg, z0, z1) for pg, z0, z1 in spec.parts], m3d.OpType.Add)


def _shell_objects(spec: PolygonSpec) -> list[SceneObject]:
    import manifold3d as m3d

    t, s = spec.wall_thickness, spec.slab_thickness
    outer = m3d.Manifold.batch_boolean([_prism(_grown(pg, t), z0 - s, z1 + s) for pg, z0, z1 in spec.parts],
                                       m3d.OpType.Add)
    shell = outer - interior_manifold(spec)
    depth = t + 0.05
    if spec.openings:
        shell = shell - m3d.Manifold.batch_boolean([_cut(o, depth, 0.05) for o in spec.openings], m3d.OpType.Add)
    return shell_objects(shell, spec.inside, lambda q: _in_cuts(spec, q, depth), _RGB)


def _glass_objects(spec: PolygonSpec) -> list[SceneObject]:
    objs = []
    for i, o in enumerate(spec.openings):
        if o.kind != "window":
            continue
        if hasattr(o, "glass_mesh"):
            v, t = o.glass_mesh(GLASS_RECESS)
        else:
            _, _, n = o.frame()
            c = o.corners()
            c[:, :2] -= GLASS_RECESS * n
            v, t = quad_mesh(c)
        objs.append(SceneObject(f"glass:{i}", "glass", v, t, (0.75, 0.85, 0.9), 0.15, GLASS_TRANSMITTANCE))
    return objs


def _clutter_objects(spec: PolygonSpec) -> list[SceneObject]:
    return [SceneObject(f"clutter:{i}", "clutter", v, t, (0.55, 0.45, 0.35), 0.5)
            for i, (v, t) in enumerate(spec.clutter)]


def polygon_scene(spec: PolygonSpec, stations: np.ndarray, *, rotation: float = 0.0,
                  translation: Sequence[float] = (0.0, 0.0, 0.0), seed: int = 0, exterior: bool = True,
                  glass: bool = True, name: str = "polygon", default_step_deg: float = 0.3) -> Scene:
    """A scannable scene of a polygon-prism interior (stations in the room frame)."""
    from pcrecon.synth.scenes_objects import exterior_world

    stations = np.asarray(stations, float).reshape(-1, 3)
    bad = ~spec.inside(stations, eps=-0.05)
    if bad.any():
        raise InvalidParameter(f"scanner stations must be inside the interior, these are not: {stations[bad].tolist()}")
    objs = _shell_objects(spec) + _clutter_objects(spec)
    if glass:
        objs += _glass_objects(spec)
    if exterior:
        objs += exterior_world(spec, np.random.default_rng([seed, 7]))
    return Scene(tuple(objs), stations, float(rotation), np.asarray(translation, float), name, spec,
                 default_step_deg)
