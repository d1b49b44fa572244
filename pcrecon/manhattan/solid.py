"""Stages 4 and 5 of the Manhattan reconstruction: line positions snapped across the
projections, polygons -> rectangles -> cuboids (:func:`primitive_stage` ->
:class:`Primitives`); the CSG interior solid, its wireframe, corners, wall faces and
levels, and the check that the scan looks like a Manhattan interior
(:func:`solid_stage` -> :class:`Interior`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan import boundary as bnd
from pcrecon.manhattan.csg import interior_solid
from pcrecon.manhattan.measure import Measured
from pcrecon.manhattan.orient import Pose
from pcrecon.manhattan.outlines import Outlines
from pcrecon.manhattan.params import THRESHOLDS as T
from pcrecon.manhattan.pose import to_pose
from pcrecon.manhattan.primitives import extrude, polygon_to_rectangles
from pcrecon.manhattan.projection import PLANES
from pcrecon.manhattan.sampling import in_box, sample
from pcrecon.manhattan.wireframe import feature_edges, levels as solid_levels, solid_corners, wall_faces


@dataclass(frozen=True, eq=False)
class Primitives:
    """Snapped polygons of the projections and their cuboids."""

    snapped: dict  #: axis -> (sorted raw line positions, their cluster representatives)
    polygons: dict  #: plane name -> (k, 2) Manhattan polygon
    cuboids: tuple  #: the model's cuboids (extent of the snapped positions along the missing axis)
    csg_cuboids: dict  #: plane name -> cuboids extruded T.csg_overlap beyond the extent (for the CSG)
    ext_lo: np.ndarray  #: (3,) extent of the CSG extrusions
    ext_hi: np.ndarray
    model_lo: np.ndarray  #: (3,) extent of the snapped line positions
    model_hi: np.ndarray


@dataclass(frozen=True, eq=False)
class Interior:
    """The interior solid and what is read off it."""

    solid: object  #: manifold mesh (vertices, faces, volume), pose frame
    edges: np.ndarray  #: (e, 2, 3) feature edges
    corners: np.ndarray
    faces: list  #: WallFace, pose frame
    levels: list  #: Level, pose frame


def snap(values: list[tuple[float, int]], tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Cluster line positions of one axis (from two projections) and return the
    sorted raw values and their cluster representatives (support-weighted)."""
    if not values:
        return np.zeros(0), np.zeros(0)
    v = np.array([a for a, _ in values], dtype=np.float64)
    w = np.array([max(b, 1) for _, b in values], dtype=np.float64)
    order = np.argsort(v, kind="stable")
    v, w = v[order], w[order]
    cluster = np.r_[0, np.cumsum(np.diff(v) > tol)]
    rep = np.zeros(cluster[-1] + 1)
    for c in range(len(rep)):
        m = cluster == c
        rep[c] = np.sum(v[m] * w[m]) / np.sum(w[m])
    return v, rep[cluster]


def snap_value(x: float, raw: np.ndarray, rep: np.ndarray) -> float:
    i = int(np.argmin(np.abs(raw - x)))
    return float(rep[i])


def primitive_stage(ol: Outlines, p: dict) -> Primitives:
    """Line positions of the three planes snapped together per axis (one wall seen in two
    projections is one plane); polygons, rectangles, cuboids."""
    lo, hi = ol.lo, ol.hi
    per_axis: dict = {0: [], 1: [], 2: []}
    for name, lines in ol.lines.items():
        a, b, _ = PLANES[name]
        for ln in lines:
            per_axis[a if ln.vertical else b].append((ln.rho, ln.support))
    snapped = {ax: snap(vals, p["snap"]) for ax, vals in per_axis.items()}
    per_plane, polygons = {}, {}
    ext_lo = lo - T.csg_overlap
    ext_hi = hi + T.csg_overlap
    for name, lines in ol.lines.items():
        a, b, c = PLANES[name]
        fixed = []
        for ln in lines:
            ax = a if ln.vertical else b
            raw, rep = snapped[ax]
            fixed.append(bnd.Line(ln.vertical, snap_value(ln.rho, raw, rep), ln.start, ln.end, ln.support))
        poly = bnd.clean_polygon(bnd.corners(fixed))
        if len(poly) < 4:
            raise ReconstructionError(f"{name} plane: the boundary collapsed to {len(poly)} corners")
        polygons[name] = poly
        per_plane[name] = polygon_to_rectangles(poly)
    # Cuboids by extrusion with the room's extent along the missing axis (the
    # extent of the snapped line positions of the other two planes).  The CSG
    # uses the same rectangles extruded 1 m beyond it, so that no face of one
    # plane's solid is coplanar with the extent of another's by accident.
    model_lo = np.array([snapped[ax][1].min() if snapped[ax][1].size else lo[ax] for ax in range(3)])
    model_hi = np.array([snapped[ax][1].max() if snapped[ax][1].size else hi[ax] for ax in range(3)])
    csg_cubs = {}
    for name, rects in list(per_plane.items()):
        c = PLANES[name][2]
        csg_cubs[name] = extrude(rects, name, ext_lo[c], ext_hi[c])
        per_plane[name] = extrude(rects, name, model_lo[c], model_hi[c])
    cuboids = tuple(cb for name in ("XY", "YZ", "XZ") for cb in per_plane[name])
    return Primitives(snapped, polygons, cuboids, csg_cubs, ext_lo, ext_hi, model_lo, model_hi)


def solid_stage(pr: Primitives) -> Interior:
    """CSG (manifold3d) -> interior solid; wireframe, corners, wall faces, levels."""
    extents = {name: (pr.ext_lo[PLANES[name][2]], pr.ext_hi[PLANES[name][2]]) for name in pr.polygons}
    solid = interior_solid(pr.csg_cuboids, pr.polygons, extents)
    if solid.volume <= 0:
        raise ReconstructionError("the reconstructed interior has no volume")
    edges = feature_edges(solid)
    corners = solid_corners(solid)
    faces = wall_faces(solid)
    lvls = solid_levels(solid)
    if len(faces) < 4:
        raise ReconstructionError(f"the interior solid has {len(faces)} wall faces; a room needs >= 4")
    return Interior(solid, edges, corners, faces, lvls)


def on_planes(m: Measured, pose: Pose, ol: Outlines, pr: Primitives) -> float:
    """Share of the sampled points on the model's axis-parallel planes; a Manhattan
    interior puts most points on them (below ``T.min_on_planes`` the scan is refused)."""
    S = to_pose(sample(m.xyz, T.sample_on_planes, m.seed), pose.angle, pose.pivot)
    S = np.compress(in_box(S, ol.lo - pose.margin, ol.hi + pose.margin), S, axis=0)
    tol = max(T.on_plane_sigmas * m.sigma, T.on_plane_min)
    on = np.zeros(len(S), dtype=bool)
    for ax in range(3):
        vals = np.unique(pr.snapped[ax][1])
        if vals.size:
            j = np.clip(np.searchsorted(vals, S[:, ax]), 1, max(len(vals) - 1, 1))
            d = np.minimum(np.abs(S[:, ax] - vals[j - 1]), np.abs(S[:, ax] - vals[np.minimum(j, len(vals) - 1)]))
            on |= d < tol
    on_frac = float(on.mean())
    if on_frac < T.min_on_planes:
        raise ReconstructionError(f"only {on_frac:.0%} of the points lie on the axis-parallel planes of "
                                  "the model: the scan does not look like a Manhattan interior")
    return on_frac
