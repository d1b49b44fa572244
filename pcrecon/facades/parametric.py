"""Parametric use of the fitted facades (seed 004, sections 4.2 and 5.2).

* :func:`surface_coords` / :func:`from_surface_coords`: a facade's own 2D frame --
  (u along the wall, w up the wall) for planes, (arc length, z) for cylinders;
* :func:`border_polygon`: the facade's border polygon (concave hull in that frame,
  mapped back to 3D);
* :func:`fill_gaps`: add points on the fitted surface where an under-sampled (aerial)
  facade has none, from the ground up to the facade's top;
* :func:`thin`: down-sample a dense (terrestrial) facade to one point per grid cell,
  projected onto the fitted surface;
* :func:`lod1_solids`: LOD1 blocks (footprint x height) with the facades attached to
  their wall surfaces.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True)
class Surface:
    """A facade surface in the cloud-local frame (metres).

    kind ``"plane"``: ``normal`` (3,), ``rho`` with ``normal . x = rho``.
    kind ``"cylinder"``: ``centre`` (3,) on the axis, ``axis`` (3,), ``radius``.
    """

    kind: str
    normal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rho: float = 0.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.array([0, 0, 1.0]))
    radius: float = 0.0

    def basis(self):
        n = self.normal / np.linalg.norm(self.normal)
        h = np.cross([0, 0, 1.0], n)
        if np.linalg.norm(h) < 1e-9:
            h = np.array([1.0, 0, 0])
        h /= np.linalg.norm(h)
        return n, h, np.cross(n, h)

    def distance(self, xyz: np.ndarray) -> np.ndarray:
        if self.kind == "plane":
            return xyz @ (self.normal / np.linalg.norm(self.normal)) - self.rho
        d = xyz[:, :2] - self.centre[:2]
        return np.linalg.norm(d, axis=1) - self.radius


def surface_coords(s: Surface, xyz: np.ndarray, ref_angle: float | None = None) -> np.ndarray:
    """(n, 2) coordinates of points in the facade frame (metres).

    Planes: ``(u, w)`` along the horizontal in-plane direction and up the plane.
    Cylinders (vertical axis): ``(radius * angle, z)``, the angle measured from
    ``ref_angle`` (default: the circular mean of the points), so arcs do not wrap.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if s.kind == "plane":
        n, h, v = s.basis()
        return np.stack([xyz @ h, xyz @ v], axis=1)
    d = xyz[:, :2] - s.centre[:2]
    a = np.arctan2(d[:, 1], d[:, 0])
    if ref_angle is None:
        ref_angle = float(np.arctan2(np.sin(a).mean(), np.cos(a).mean())) if len(a) else 0.0
    a = (a - ref_angle + np.pi) % (2 * np.pi) - np.pi
    return np.stack([a * s.radius, xyz[:, 2]], axis=1)


def from_surface_coords(s: Surface, uw: np.ndarray, ref_angle: float = 0.0) -> np.ndarray:
    """Inverse of :func:`surface_coords`: points exactly on the surface, (n, 3)."""
    uw = np.asarray(uw, dtype=np.float64)
    if s.kind == "plane":
        n, h, v = s.basis()
        return s.rho * n + uw[:, :1] * h + uw[:, 1:2] * v
    a = uw[:, 0] / s.radius + ref_angle
    return np.stack([s.centre[0] + s.radius * np.cos(a), s.centre[1] + s.radius * np.sin(a),
                     uw[:, 1]], axis=1)


def ref_angle_of(s: Surface, xyz: np.ndarray) -> float:
    if s.kind != "cylinder" or len(xyz) == 0:
        return 0.0
    d = xyz[:, :2] - s.centre[:2]
    a = np.arctan2(d[:, 1], d[:, 0])
    return float(np.arctan2(np.sin(a).mean(), np.cos(a).mean()))


def border_polygon(s: Surface, xyz: np.ndarray, ratio: float = 0.3, max_points: int = 4000,
                   simplify: float = 0.05) -> np.ndarray:
    """Border polygon of a facade, (k, 3) float64 vertices on the surface (closed ring, no repeat).

    Concave hull (``shapely.concave_hull`` with ``ratio``) of the points in the facade
    frame, simplified by ``simplify`` metres, mapped back onto the fitted surface.
    """
    import shapely

    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) < 3:
        return np.zeros((0, 3))
    ref = ref_angle_of(s, xyz)
    uw = surface_coords(s, xyz, ref)
    if len(uw) > max_points:
        uw = uw[np.linspace(0, len(uw) - 1, max_points).astype(np.int64)]
    hull = shapely.concave_hull(shapely.multipoints(uw), ratio=ratio)
    if hull.geom_type != "Polygon":
        hull = shapely.multipoints(uw).convex_hull
    if hull.geom_type != "Polygon":
        return np.zeros((0, 3))
    hull = hull.simplify(simplify)
    ring = np.asarray(hull.exterior.coords)[:-1]
    return from_surface_coords(s, ring, ref)


def fill_gaps(s: Surface, xyz: np.ndarray, step: float, ground_z: float | None = None) -> np.ndarray:
    """Points to add on an under-sampled facade, (k, 3) float64.

    The facade's extent in its own frame is covered by a grid of ``step`` metres from
    ``ground_z`` (default: the lowest point) up to the local top of the facade (maximum
    height per ``4 step`` column, so gables keep their shape); a grid node gets a point
    when no measured point lies within ``step``.
    """
    from scipy.spatial import cKDTree

    if step <= 0:
        raise InvalidParameter(f"resampling step must be > 0 m, got {step}")
    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) < 3:
        return np.zeros((0, 3))
    ref = ref_angle_of(s, xyz)
    uw = surface_coords(s, xyz, ref)
    u0, u1 = uw[:, 0].min(), uw[:, 0].max()
    col = 4 * step
    nc = max(1, int(np.ceil((u1 - u0) / col)))
    ci = np.minimum(((uw[:, 0] - u0) / col).astype(np.int64), nc - 1)
    top = np.full(nc, -np.inf)
    np.maximum.at(top, ci, uw[:, 1])
    # Columns without points (holes in the scan) take the neighbours' top.
    good = np.isfinite(top)
    top = np.interp(np.arange(nc), np.flatnonzero(good), top[good])
    w0 = uw[:, 1].min() if ground_z is None else float(ground_z)
    if s.kind == "plane":
        n, h, v = s.basis()
        # w is measured along v (almost z for a facade): convert the ground height.
        if ground_z is not None and abs(v[2]) > 1e-6:
            w0 = (ground_z - s.rho * n[2]) / v[2]
    us = np.arange(u0, u1 + 1e-9, step)
    ws = np.arange(w0, top.max() + 1e-9, step)
    U, Wg = np.meshgrid(us, ws, indexing="ij")
    U, Wg = U.ravel(), Wg.ravel()
    cu = np.minimum(((U - u0) / col).astype(np.int64), nc - 1)
    keep = Wg <= top[cu]
    U, Wg = U[keep], Wg[keep]
    if len(U) == 0:
        return np.zeros((0, 3))
    d, _ = cKDTree(uw).query(np.stack([U, Wg], 1), k=1, distance_upper_bound=step)
    new = ~np.isfinite(d)
    return from_surface_coords(s, np.stack([U[new], Wg[new]], 1), ref)


def thin(s: Surface, xyz: np.ndarray, step: float) -> np.ndarray:
    """Down-sample a facade: one point per ``step`` grid cell of the facade frame, on the surface."""
    if step <= 0:
        raise InvalidParameter(f"resampling step must be > 0 m, got {step}")
    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) == 0:
        return np.zeros((0, 3))
    ref = ref_angle_of(s, xyz)
    uw = surface_coords(s, xyz, ref)
    cell = np.floor(uw / step).astype(np.int64)
    _, inv, cnt = np.unique(cell, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    mean = np.zeros((len(cnt), 2))
    np.add.at(mean, inv, uw)
    mean /= cnt[:, None]
    return from_surface_coords(s, mean, ref)


@dataclass(frozen=True)
class Lod1Solid:
    """A LOD1 block: footprint polygon extruded from ``z0`` to ``z1`` (cloud-local metres).

    ``wall_facades[i]`` is the facade id attached to exterior edge ``i`` (edge from vertex
    i to i+1 of the footprint's exterior ring), or -1.
    """

    building: str
    footprint: object
    z0: float
    z1: float
    wall_facades: tuple


def lod1_solids(footprints: list, names: list, surfaces: dict, facade_points: dict,
                ground_z: dict, top_z: dict, max_distance: float = 2.0,
                max_angle: float = np.radians(15)) -> list[Lod1Solid]:
    """LOD1 blocks per footprint with the facades attached to their walls.

    Parameters
    ----------
    footprints : list of shapely.Polygon (cloud-local XY)
    names : list of str
    surfaces : dict facade id -> Surface
    facade_points : dict facade id -> (k, 3) points (used for the along-wall overlap)
    ground_z, top_z : dict building index -> float (m)
    max_distance, max_angle : float
        A facade is attached to a wall edge when its plane is within ``max_angle`` of the
        edge direction and within ``max_distance`` of the edge midpoint (cylinders: the
        midpoint within ``max_distance`` of the surface).
    """
    out = []
    for bi, (fp, name) in enumerate(zip(footprints, names)):
        ring = np.asarray(fp.exterior.coords)[:-1]
        a, b = ring, np.roll(ring, -1, axis=0)
        mid = 0.5 * (a + b)
        z0, z1 = ground_z.get(bi), top_z.get(bi)
        if z0 is None or z1 is None or not z1 > z0:
            continue
        zm = 0.5 * (z0 + z1)
        walls = []
        for e in range(len(ring)):
            d = b[e] - a[e]
            L = np.linalg.norm(d)
            best, bestd = -1, max_distance
            for fid, s in surfaces.items():
                p = np.array([mid[e, 0], mid[e, 1], zm])
                if s.kind == "plane":
                    n = s.normal / np.linalg.norm(s.normal)
                    if L > 0 and abs(n[:2] @ d) / L > np.sin(max_angle):
                        continue
                    dist = abs(p @ n - s.rho)
                else:
                    dist = abs(np.linalg.norm(p[:2] - s.centre[:2]) - s.radius)
                if dist < bestd:
                    # require the facade points to overlap the edge along its direction
                    q = facade_points[fid][:, :2]
                    if L > 0:
                        t = (q - a[e]) @ d / L**2
                        if not ((t > -0.1) & (t < 1.1)).any():
                            continue
                    best, bestd = fid, dist
            walls.append(int(best))
        out.append(Lod1Solid(name, fp, float(z0), float(z1), tuple(walls)))
    return out
