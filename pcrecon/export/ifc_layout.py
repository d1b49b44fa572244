"""Building-element layout for the IFC exporter: which face is a wall, how walls join.

This module is pure numpy and holds every decision the IFC writer takes about
*where* elements go, so that it can be tested without ifcopenshell.  It reads a
:class:`~pcrecon.model.BuildingModel` and never changes its geometry: the interior
faces stay exactly where the reconstruction put them.  What it adds is the
exporter's own job:

* walls of a given thickness placed *outside* each interior wall face (the room
  keeps its scanned size); where two faces of the room face each other closer than twice
  that thickness (a thin partition, a column), each wall takes half of the gap;
* corner joins: where two walls meet at a convex corner of the room one of them is
  extended by the thickness, at a concave (re-entrant) corner one of them is
  shortened by it, so that the wall bodies neither leave a gap nor overlap.  The
  choice is consistent: the wall that *ends* at the corner (walking the faces
  counter-clockwise as seen from inside) takes the adjustment, unless its height is
  not covered by its partners, in which case the partner that starts there does;
* vertical faces that are not walls: a face from a floor level up to a higher floor
  level is a *step* (riser or slab edge) and belongs to the slab or stair flight of
  the upper level; a face from a ceiling level up to a higher ceiling level is a
  *soffit* and belongs to the lower ceiling's covering (a bulkhead);
* floor levels linked by risers no higher than ``max_riser`` with small treads form
  stair flights; levels between two flights are landings;
* storeys: a floor level at least ``storey_min_height`` above the current storey
  starts a new storey;
* openings: each goes to every coplanar wall it overlaps (faces split along vertical
  lines, e.g. beside a stair, can share one door), and is filled in the wall of its own
  ``wall_id``.

Walls and joins are :mod:`~pcrecon.export.ifc_layout_walls`', stairs and slabs
:mod:`~pcrecon.export.ifc_layout_stairs`', openings :mod:`~pcrecon.export.ifc_layout_openings`';
the records they make are :mod:`pcrecon.export.ifc_plans`'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import IfcError, InvalidParameter
from pcrecon.export.ifc_layout_openings import _plan_openings
from pcrecon.export.ifc_layout_stairs import _slabs, _stairs
from pcrecon.export.ifc_layout_walls import (_corner_joins, _corner_pairs, _drop_contained, _mitres, _thicknesses,
                                             _wall_plans)
# the plan records are the layout's results: importable from here as before (issue 20 moved them)
from pcrecon.export.ifc_plans import (CoveringPlan, FlightPlan, Join, Layout, OpeningPlan, SlabPlan,  # noqa: F401
                                      StoreyPlan, WallPlan, level_area)

_UP = np.array([0.0, 0.0, 1.0])


def _on_boundary(points_xy: np.ndarray, poly: np.ndarray, tol: float) -> bool:
    """True when every point lies on the boundary of the polygon (XY) within tol."""
    p = np.asarray(poly, float)[:, :2]
    a, b = p, np.roll(p, -1, axis=0)
    ab = b - a
    ll = np.maximum((ab * ab).sum(1), 1e-18)
    for q in np.atleast_2d(points_xy):
        t = np.clip(((q - a) * ab).sum(1) / ll, 0.0, 1.0)
        d = np.linalg.norm(a + t[:, None] * ab - q, axis=1)
        if d.min() > tol:
            return False
    return True


def _face_frame(face, tol: float):
    """Normalised wall face: (c0, xdir, ydir, length, zb, zt) with ydir away from the room."""
    c = np.asarray(face.corners, float)
    n = np.asarray(face.normal, float)
    if c.shape != (4, 3) or not np.all(np.isfinite(c)) or n.shape != (3,) or not np.all(np.isfinite(n)):
        raise IfcError(
            f"wall face {face.id}: expected corners (4, 3) and normal (3,) of finite numbers, got "
            f"{c.shape} and {n.shape}; the reconstruction result is corrupt"
        )
    n = n.copy()
    n[2] = 0.0
    if np.linalg.norm(n) < 0.5:
        raise IfcError(f"wall face {face.id}: normal {face.normal} is not horizontal; only vertical faces are walls")
    n /= np.linalg.norm(n)
    zb, zt = float(c[:, 2].min()), float(c[:, 2].max())
    # the bottom edge: the two corners nearest zb
    bottom = c[np.argsort(c[:, 2], kind="stable")[:2]]
    xdir = np.cross(_UP, n)  # left-to-right seen from the room
    u = (bottom - bottom[0]) @ xdir
    start = bottom[int(np.argmin(u))].copy()
    length = float(np.ptp(u))
    if length <= tol or zt - zb <= tol:
        raise IfcError(
            f"wall face {face.id}: degenerate rectangle ({length:.4f} x {zt - zb:.4f} m); "
            "faces must be at least 1 mm in each direction"
        )
    start[2] = zb
    return start, xdir, -n, length, zb, zt


@dataclass(frozen=True, eq=False)
class _FaceRoles:
    # what each vertical face of the model is (wall, step, soffit) and what the steps and
    # soffits ask of the levels' slabs and coverings
    frames: dict  # face id -> (start, xdir, ydir, length, z bottom, z top)
    wall_ids: list
    steps: list
    soffits: list
    step_bottom: dict  # floor level -> lowest bottom asked by its step faces
    riser_edges: list  # (lower level, upper level, rise)
    soffit_top: dict
    consumed_ceilings: set
    step_level: dict
    soffit_level: dict
    ceiling_slab: dict


def plan_layout(
    model,
    wall_thickness: float = 0.2,
    slab_thickness: float = 0.2,
    ceiling_thickness: float = 0.05,
    max_riser: float = 0.25,
    tread_max_area: float = 1.5,
    storey_min_height: float = 2.2,
    tol: float = 1e-3,
    join_tol: float = 0.01,
    min_length: float = 0.01,
) -> Layout:
    """Decide walls, joins, slabs, flights, coverings and storeys for ``model``.

    Parameters
    ----------
    model : BuildingModel
    wall_thickness, slab_thickness, ceiling_thickness : float, metres
        Thickness of walls (outside each face), floor slabs (below each floor
        level) and ceiling coverings (above each ceiling level).
    max_riser : float, metres
        Highest step between floor levels that still counts as a stair riser.
    tread_max_area : float, m^2
        Largest floor level that can be a stair tread (landings/floors are larger).
    storey_min_height : float, metres
        A floor this much above the current storey's elevation starts a new storey.
    tol : float, metres
        Tolerance for "this edge is at that level".
    join_tol : float, metres
        Largest plan distance between two wall face ends that still meet at a corner.
    min_length : float, metres
        Shortest wall a concave-corner join may leave; below it the partner is shortened.

    Returns
    -------
    Layout
    """
    for name, v in (("wall_thickness", wall_thickness), ("slab_thickness", slab_thickness),
                    ("ceiling_thickness", ceiling_thickness)):
        if not (np.isfinite(v) and 0.0 < v <= 5.0):
            raise InvalidParameter(f"{name} must be a thickness in metres in (0, 5], got {v!r}")
    t = float(wall_thickness)
    levels = tuple(model.levels)
    floors = [i for i, lv in enumerate(levels) if lv.kind == "floor"]
    ceilings = [i for i, lv in enumerate(levels) if lv.kind == "ceiling"]
    fr = _face_roles(model, levels, floors, ceilings, slab_thickness, ceiling_thickness, tol, join_tol)
    frames, wall_ids = fr.frames, fr.wall_ids
    thick = _thicknesses(frames, wall_ids, t, tol)
    pairs = _corner_pairs(frames, wall_ids, tol, join_tol)
    adjust, joins = _corner_joins(frames, wall_ids, thick, pairs, tol, min_length)
    outer_end = _mitres(frames, wall_ids, thick, pairs, adjust, joins, tol)
    walls = _wall_plans(frames, wall_ids, thick, adjust, outer_end, tol)
    walls, contained_in = _drop_contained(walls, tol)
    if contained_in:
        joins = [j for j in joins if j.end_face not in contained_in and j.start_face not in contained_in]
    if (model.stats or {}).get("anyangle", {}).get("curved_walls"):  # (issue 19: one IfcWall per curved wall)
        from pcrecon.export.ifc_arcs import merge_arc_walls

        walls, joins, contained_in = merge_arc_walls(model, walls, joins, contained_in)

    openings = _plan_openings(model, frames, walls, contained_in=contained_in)
    flights, in_flight, landing, stair_of_flight, n_stairs, below, above = _stairs(
        levels, floors, fr.riser_edges, max_riser, tread_max_area, tol)
    slabs = _slabs(levels, floors, fr.step_bottom, in_flight, landing, stair_of_flight, below, above,
                   slab_thickness)
    coverings = []
    for i in sorted(ceilings, key=lambda k: (levels[k].elevation, k)):
        if i in fr.consumed_ceilings:
            continue
        e = float(levels[i].elevation)
        coverings.append(CoveringPlan(i, e, float(max(e + ceiling_thickness, fr.soffit_top.get(i, -np.inf)))))
    storeys = _storeys(model, slabs, storey_min_height, tol)
    return Layout(tuple(walls), tuple(joins), tuple(fr.steps), tuple(fr.soffits), tuple(slabs), tuple(coverings),
                  tuple(flights), n_stairs, storeys, openings, fr.step_level, fr.soffit_level, fr.ceiling_slab,
                  contained_in)


def _face_roles(model, levels, floors, ceilings, slab_thickness, ceiling_thickness, tol, join_tol) -> _FaceRoles:
    """Each vertical face a wall, a step (riser or slab edge, held by the upper floor's
    slab or flight) or a soffit (held by the lower ceiling's covering)."""
    f_el = np.array([levels[i].elevation for i in floors], float)
    c_el = np.array([levels[i].elevation for i in ceilings], float)

    def at(z, els):
        return bool(els.size) and bool(np.any(np.abs(els - z) <= tol))

    def levels_with_edge(idx_list, z, edge_xy):
        hit = [i for i in idx_list if abs(levels[i].elevation - z) <= tol
               and any(_on_boundary(edge_xy, p, max(join_tol, tol)) for p in levels[i].polygons)]
        if not hit:  # the polygons may be coarse; fall back to the elevation alone
            hit = [i for i in idx_list if abs(levels[i].elevation - z) <= tol]
        return hit

    r = _FaceRoles({}, [], [], [], {}, [], {}, set(), {}, {}, {})
    seen_ids = set()
    for face in model.wall_faces:
        if face.id in seen_ids:
            raise IfcError(f"wall face id {face.id} appears twice; ids must be unique")
        seen_ids.add(face.id)
        fr = _face_frame(face, tol)
        start, xdir, ydir, length, zb, zt = fr
        r.frames[face.id] = fr
        edge_xy = np.array([start[:2] + xdir[:2] * length * s for s in (0.25, 0.5, 0.75)])
        top_floor = at(zt, f_el) and not at(zt, c_el)
        if top_floor and (at(zb, f_el) or at(zb, c_el)):
            r.steps.append(face.id)
            uppers = levels_with_edge(floors, zt, edge_xy)
            if at(zb, f_el):
                lowers = levels_with_edge(floors, zb, edge_xy)
                bottom = zb - slab_thickness
                for lo in lowers:
                    for up in uppers:
                        r.riser_edges.append((lo, up, zt - zb))
            else:  # slab edge above a ceiling: the slab reaches down to that ceiling
                bottom = zb
                for c in levels_with_edge(ceilings, zb, edge_xy):
                    r.consumed_ceilings.add(c)
                    if uppers:
                        r.ceiling_slab.setdefault(c, uppers[0])
            if uppers:
                r.step_level[face.id] = uppers[0]
            for up in uppers:
                r.step_bottom[up] = min(r.step_bottom.get(up, np.inf), bottom)
        elif at(zb, c_el) and at(zt, c_el) and not at(zb, f_el):
            r.soffits.append(face.id)
            lows = levels_with_edge(ceilings, zb, edge_xy)
            if lows:
                r.soffit_level[face.id] = lows[0]
            for lo in lows:
                r.soffit_top[lo] = max(r.soffit_top.get(lo, -np.inf), zt + ceiling_thickness)
        else:
            r.wall_ids.append(face.id)
    return r


def _storeys(model, slabs, storey_min_height, tol) -> tuple:
    # a floor at least storey_min_height above the current storey starts a new one
    base_els = sorted(s.top for s in slabs if s.role == "floor") or sorted(s.top for s in slabs)
    if not base_els:
        zs = np.asarray(model.solid.vertices, float)[:, 2] if len(model.solid.vertices) else np.zeros(1)
        base_els = [float(zs.min())]
    storey_els = [base_els[0]]
    for e in base_els[1:]:
        if e >= storey_els[-1] + storey_min_height - tol:
            storey_els.append(e)
    return tuple(StoreyPlan(f"Level {k}", float(e)) for k, e in enumerate(storey_els))
