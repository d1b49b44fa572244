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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import IfcError, InvalidParameter
from pcrecon.geometry.polygons import line_meet

_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class WallPlan:
    """One IfcWall: a box behind a wall face.

    Parameters
    ----------
    face_id : int
        :attr:`WallFace.id` it stands behind.
    origin : (3,) float64, metres
        Local-frame point of the wall's placement: on the room face, at the bottom,
        at the start of the (possibly extended) wall.
    xdir, ydir : (3,) float64
        Unit axes: along the wall (left to right seen from the room) and into the
        wall (away from the room).  z is up.
    length, height, thickness : float, metres
        Box size along xdir (including the corner adjustments), up, and along ydir.
    start_adjust, end_adjust : float, metres
        How far the wall reaches beyond the face at its start and end (+thickness:
        extended at a convex corner, -thickness: shortened at a concave one, 0).
    face_length : float, metres
        Length of the interior face itself.
    profile : ((4, 2) tuple) or None
        The body's plan quadrilateral in the wall's placement frame (x along ``xdir``
        from ``origin``, y along ``ydir``): inner edge on y = 0, outer edge on
        y = thickness, each end either square or cut along the mitre of a corner
        that is not a right angle (issue 19).  None: the box ``length`` x
        ``thickness`` (every wall of a Manhattan room).  A curved wall's profile is
        the polygon of its facets' bodies (:mod:`pcrecon.export.ifc_arcs`).
    arc : (centre (2,), radius, ((3, 2) start, middle, end)) or None
        A curved wall (issue 19): its room face's circle in the placement frame, and
        three points of the axis arc on it.  ``length`` is then the arc's length.
    """

    face_id: int
    origin: np.ndarray
    xdir: np.ndarray
    ydir: np.ndarray
    length: float
    height: float
    thickness: float
    start_adjust: float
    end_adjust: float
    face_length: float
    profile: tuple = None
    arc: tuple = None

    @property
    def plan_area(self) -> float:
        """Area of the body's plan (m^2): ``length * thickness`` for a box."""
        if self.profile is None:
            return self.length * self.thickness
        return abs(polygon_area(np.asarray(self.profile, float)))

    @property
    def gross_volume(self) -> float:
        if self.profile is None:
            return self.length * self.height * self.thickness
        return self.plan_area * self.height

    def to_wall(self, points: np.ndarray) -> np.ndarray:
        """Local-frame points (n, 3) -> wall coordinates (u along, v into, w up)."""
        d = np.asarray(points, float) - self.origin
        return np.stack([d @ self.xdir, d @ self.ydir, d[..., 2]], axis=-1)


@dataclass(frozen=True, eq=False)
class Join:
    """Two walls meeting at a corner: ``end_face`` ends where ``start_face`` starts."""

    end_face: int
    start_face: int
    kind: str  # "convex" or "concave" (as seen from the room)
    adjusted: str  # "end", "start" or "none": which wall took the thickness; "mitre": both cut along it


@dataclass(frozen=True, eq=False)
class SlabPlan:
    """A floor level as a block: polygon(s) extruded from ``bottom`` to ``top``.

    role is "floor", "landing" or "tread"; flight is the flight index for treads.
    """

    level_index: int
    bottom: float
    top: float
    role: str
    flight: int = -1
    stair: int = -1


@dataclass(frozen=True, eq=False)
class CoveringPlan:
    """A ceiling level as a covering block from ``bottom`` (the scanned ceiling) up."""

    level_index: int
    bottom: float
    top: float


@dataclass(frozen=True, eq=False)
class FlightPlan:
    treads: tuple  # level indices, ascending
    stair: int
    risers: int
    riser_height: float
    base: float  # elevation the flight starts from


@dataclass(frozen=True, eq=False)
class OpeningPlan:
    """Where one model opening goes.

    Parameters
    ----------
    index : int
        Position in ``model.openings``.
    kind : {"door", "window"}
    wall : int
        Face id of the wall whose opening the door/window fills (the model's ``wall_id``
        when that face is a wall that the opening overlaps, else the wall it overlaps most).
    cuts : tuple of (face_id, u0, u1, z0, z1, area)
        Every coplanar wall the opening overlaps (a door can span faces that the
        reconstruction split along vertical lines, e.g. beside a stair), with the
        opening's rectangle in that wall's frame (u along it from the wall's start,
        z up from its bottom; metres) and the overlap area (m^2).  The first is ``wall``.
    """

    index: int
    kind: str
    wall: int
    cuts: tuple
    #: an opening in a curved wall: its chord frame and void (pcrecon.export.ifc_arc_openings.arc_cut)
    arc: tuple = None


@dataclass(frozen=True, eq=False)
class StoreyPlan:
    name: str
    elevation: float


@dataclass(frozen=True, eq=False)
class Layout:
    walls: tuple
    joins: tuple
    steps: tuple  # face ids represented by a slab/flight edge
    soffits: tuple  # face ids represented by a ceiling covering
    slabs: tuple
    coverings: tuple
    flights: tuple
    n_stairs: int
    storeys: tuple
    openings: tuple = ()
    step_level: dict = None  # step face id -> floor level whose slab/flight holds it
    soffit_level: dict = None  # soffit face id -> ceiling level whose covering holds it
    ceiling_slab: dict = None  # ceiling level without covering -> floor level whose slab is its underside
    contained_in: dict = None  # wall face whose box lies inside another wall's -> that wall's face id

    def storey_of(self, z: float, tol: float = 1e-3) -> int:
        """Index of the storey an element starting at height ``z`` belongs to."""
        idx = 0
        for i, s in enumerate(self.storeys):
            if z >= s.elevation - tol:
                idx = i
        return idx


def polygon_area(poly: np.ndarray) -> float:
    """Signed area (m^2) of a polygon's XY projection, > 0 counter-clockwise."""
    p = np.asarray(poly, float)[:, :2]
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def level_area(level) -> float:
    """Net area of a level: outer polygons minus clockwise (hole) polygons."""
    return float(sum(polygon_area(p) for p in level.polygons))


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


#: walls whose directions are closer than this (|cos|) continue each other: no corner, no mitre (2.6 degrees)
MITRE_MAX_COS = 0.999
#: a mitre's outer point farther than this many wall thicknesses from the room corner (an acute
#: angle) is not drawn: the join is "none" (as the multi-room layout's MITRE_LIMIT)
MITRE_LIMIT = 4.0


def _covers(interval, others, tol) -> bool:
    """True when the union of ``others`` (list of (lo, hi)) covers ``interval``."""
    lo, hi = interval
    reach = lo
    for a, b in sorted(others):
        if a > reach + tol:
            break
        reach = max(reach, b)
    return reach >= hi - tol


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


@dataclass(frozen=True, eq=False)
class _CornerPairs:
    # walls meeting at their ends: all pairs at once
    ends: dict  # wall -> walls starting where it ends (perpendicular, overlapping in height)
    starts: dict  # wall -> walls ending where it starts
    X: np.ndarray  # (w, 3) wall directions
    E: np.ndarray  # (w, 2) plan points where the walls end
    near: np.ndarray  # (w, w) end of a at start of b
    perpendicular: np.ndarray
    overlap: np.ndarray  # in height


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


def _thicknesses(frames, wall_ids, t, tol) -> dict:
    """Wall id -> thickness: thin partitions and columns between two parts of the room.

    Two wall faces facing each other closer than twice the thickness enclose a thin solid
    element; each wall takes half of the gap so that neither enters the room on the other side."""
    thick = {i: t for i in wall_ids}
    for i in wall_ids:
        si, xi, yi, li, zbi, zti = frames[i]
        for j in wall_ids:
            sj, xj, yj, lj, zbj, ztj = frames[j]
            if j == i or float(yi @ yj) > -0.999:
                continue
            d = float((sj - si) @ yi)
            if not (tol < d < 2.0 * t - tol):
                continue
            uj = sorted((float((sj - si) @ xi), float((sj + xj * lj - si) @ xi)))
            if min(li, uj[1]) - max(0.0, uj[0]) <= tol or min(zti, ztj) - max(zbi, zbj) <= tol:
                continue
            thick[i] = min(thick[i], 0.5 * d)
    return thick


def _corner_pairs(frames, wall_ids, tol, join_tol) -> _CornerPairs:
    # wall -> walls starting where it ends (perpendicular, overlapping in height); all pairs at once
    ends: dict[int, list[int]] = {i: [] for i in wall_ids}
    X = E = near = perpendicular = overlap = None
    if wall_ids:
        S = np.array([frames[i][0][:2] for i in wall_ids])
        X = np.array([frames[i][1] for i in wall_ids])
        E = S + X[:, :2] * np.array([frames[i][3] for i in wall_ids])[:, None]
        ZB = np.array([frames[i][4] for i in wall_ids])
        ZT = np.array([frames[i][5] for i in wall_ids])
        near = np.linalg.norm(E[:, None, :] - S[None, :, :], axis=2) <= join_tol
        perpendicular = np.abs(X @ X.T) <= 0.1  # not a coplanar continuation nor opposite
        overlap = np.minimum(ZT[:, None], ZT[None, :]) - np.maximum(ZB[:, None], ZB[None, :]) > tol
        np.fill_diagonal(near, False)
        for a, b in zip(*np.nonzero(near & perpendicular & overlap)):
            ends[wall_ids[a]].append(wall_ids[b])
    starts: dict[int, list[int]] = {j: [] for j in wall_ids}
    for i in wall_ids:
        for j in ends[i]:
            starts[j].append(i)
    return _CornerPairs(ends, starts, X, E, near, perpendicular, overlap)


def _corner_joins(frames, wall_ids, thick, pairs: _CornerPairs, tol, min_length) -> tuple[dict, list]:
    """Right-angled corner joins: (wall -> [start, end] adjustment, joins).

    Convex corners first (extensions never fail), then concave ones: the wall that ends at the
    corner is shortened unless that would use up its length (a jog shorter than the wall
    thickness, common in real reconstructions), in which case its partner is."""
    ends, starts = pairs.ends, pairs.starts
    adjust = {i: [0.0, 0.0] for i in wall_ids}  # [start, end]
    joins = []
    done_start: set[int] = set()
    done_end: set[int] = set()

    def zr(w):
        return frames[w][4], frames[w][5]

    def remaining(w, delta):
        return frames[w][3] + adjust[w][0] + adjust[w][1] + delta

    corners = []
    for i in wall_ids:
        if ends[i]:
            # convex when the partner runs into the room side of wall i (against its ydir)
            kind = "convex" if float(frames[ends[i][0]][1] @ frames[i][2]) < 0 else "concave"
            corners.append((kind != "convex", wall_ids.index(i), i, kind))

    def step(partners, kind):
        # the corner square is as deep as the partners' walls are thick
        th = [thick[p] for p in partners]
        return max(th) if kind == "convex" else -min(th)

    for _, _, i, kind in sorted(corners):
        if i in done_end:
            continue
        delta = step(ends[i], kind)
        if _covers(zr(i), [zr(j) for j in ends[i]], tol) and remaining(i, delta) >= min_length:
            adjust[i][1] += delta
            done_end.add(i)
            for j in ends[i]:
                joins.append(Join(i, j, kind, "end"))
                done_start.add(j)
            continue
        for j in ends[i]:
            if j in done_start:
                continue
            ks = starts[j]
            delta_j = step(ks, kind)
            if _covers(zr(j), [zr(k) for k in ks], tol) and remaining(j, delta_j) >= min_length:
                adjust[j][0] += delta_j
                done_start.add(j)
                done_end.update(ks)
                for k in ks:
                    joins.append(Join(k, j, kind, "start"))
            else:
                joins.append(Join(i, j, kind, "none"))
    return adjust, joins


def _mitres(frames, wall_ids, thick, pairs: _CornerPairs, adjust, joins: list, tol) -> dict:
    """Mitres at corners that are not right angles (issue 19); appends their joins.

    Both walls are cut along the line from the room corner to the point where their outer
    faces meet: the two bodies share that cut, so they neither leave a gap nor overlap.
    (Right-angled corners keep the extend/shorten joins: Manhattan rooms unchanged.)
    Returns wall -> [u of the mitred start's outer corner, of the end's] (from the face start)."""
    outer_end = {i: [None, None] for i in wall_ids}
    if not wall_ids:
        return outer_end
    X, E = pairs.X, pairs.E
    cosines = np.abs(X @ X.T)
    slanted = pairs.near & ~pairs.perpendicular & (cosines < MITRE_MAX_COS) & pairs.overlap
    for a, b in zip(*np.nonzero(slanted)):
        i, j = wall_ids[a], wall_ids[b]
        kind = "convex" if float(frames[j][1] @ frames[i][2]) < 0 else "concave"
        si, xi, yi, li = frames[i][:4]
        sj, xj, yj = frames[j][:3]
        pi, pj = si[:2] + yi[:2] * thick[i], sj[:2] + yj[:2] * thick[j]
        s_i = line_meet(pi, xi[:2], pj, xj[:2])
        mitre_ok = (s_i is not None and abs(frames[i][4] - frames[j][4]) <= tol
                    and abs(frames[i][5] - frames[j][5]) <= tol
                    and outer_end[i][1] is None and outer_end[j][0] is None and adjust[i][1] == 0.0
                    and adjust[j][0] == 0.0)
        if mitre_ok:
            out = pi + s_i * xi[:2]
            s_j = float((out - pj) @ xj[:2])
            mitre_ok = np.linalg.norm(out - E[a]) <= MITRE_LIMIT * max(thick[i], thick[j])
        if not mitre_ok:  # unequal heights, a very acute angle: no join is claimed
            joins.append(Join(i, j, kind, "none"))
            continue
        outer_end[i][1], outer_end[j][0] = s_i, s_j
        joins.append(Join(i, j, kind, "mitre"))
    return outer_end


def _wall_plans(frames, wall_ids, thick, adjust, outer_end, tol) -> list:
    # one WallPlan per wall face, its corner adjustments and mitred profile applied
    walls = []
    for i in wall_ids:
        start, xdir, ydir, length, zb, zt = frames[i]
        a0, a1 = adjust[i]
        total = length + a0 + a1
        if total <= tol:
            raise IfcError(f"wall face {i}: shorter ({length:.3f} m) than the corner joins need; use a thinner wall")
        profile = None
        o0, o1 = outer_end[i]
        if o0 is not None or o1 is not None:
            x_out0 = 0.0 if o0 is None else o0 + a0
            x_out1 = total if o1 is None else o1 + a0
            if x_out1 - x_out0 <= tol:
                raise IfcError(f"wall face {i}: its mitres cross ({length:.3f} m between two concave corners); "
                               "use a thinner wall")
            profile = ((0.0, 0.0), (x_out0, thick[i]), (x_out1, thick[i]), (total, 0.0))
        walls.append(WallPlan(i, start - xdir * a0, xdir, ydir, float(total), float(zt - zb), thick[i], a0, a1,
                              length, profile))
    return walls


def _stairs(levels, floors, riser_edges, max_riser, tread_max_area, tol):
    """Treads linked by risers: flights (connected treads), landings (a flight below and
    one above) and stairs (flights connected through landings).

    Returns (flights, level -> flight, landings, flight -> stair, number of stairs, below, above)."""
    areas = {i: abs(level_area(levels[i])) for i in floors}
    below: dict[int, list[tuple[int, float]]] = {i: [] for i in floors}
    above: dict[int, list[tuple[int, float]]] = {i: [] for i in floors}
    for lo, up, rise in sorted(set(riser_edges)):
        below[up].append((lo, rise))
        above[lo].append((up, rise))
    tread = {i for i in floors if areas[i] <= tread_max_area and below[i]
             and all(r <= max_riser + tol for _, r in below[i] + above[i])}
    flights_idx = _tread_components(levels, tread, below, above)
    in_flight = {k: n for n, fl in enumerate(flights_idx) for k in fl}
    # landings: non-tread levels with a flight below and a flight above
    landing = set()
    for i in floors:
        if i in in_flight:
            continue
        fb = {in_flight[m] for m, _ in below[i] if m in in_flight}
        fa = {in_flight[m] for m, _ in above[i] if m in in_flight}
        if fb and fa:
            landing.add(i)
    # stairs: connected flights + landings
    parent = list(range(len(flights_idx)))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i in landing:
        fl = sorted({in_flight[m] for m, _ in below[i] + above[i] if m in in_flight})
        for a in fl[1:]:
            parent[find(a)] = find(fl[0])
    roots = sorted({find(a) for a in range(len(flights_idx))})
    stair_of_flight = {a: roots.index(find(a)) for a in range(len(flights_idx))}
    flights = []
    for n, fl in enumerate(flights_idx):
        rises = [r for k in fl for _, r in below[k]] + [r for k in fl for m, r in above[k] if m not in in_flight]
        base_levels = [m for k in fl for m, _ in below[k] if m not in in_flight]
        base = min((levels[m].elevation for m in base_levels), default=levels[fl[0]].elevation - rises[0])
        flights.append(FlightPlan(tuple(fl), stair_of_flight[n], len(rises), float(np.mean(rises)), float(base)))
    return flights, in_flight, landing, stair_of_flight, len(roots), below, above


def _tread_components(levels, tread, below, above) -> list:
    # connected components of treads (through riser edges between treads), two or more treads each
    flights_idx: list[list[int]] = []
    seen: set[int] = set()
    for i in sorted(tread, key=lambda k: (levels[k].elevation, k)):
        if i in seen:
            continue
        comp, stack = [], [i]
        seen.add(i)
        while stack:
            k = stack.pop()
            comp.append(k)
            for m, _ in below[k] + above[k]:
                if m in tread and m not in seen:
                    seen.add(m)
                    stack.append(m)
        if len(comp) >= 2:
            flights_idx.append(sorted(comp, key=lambda k: (levels[k].elevation, k)))
    return flights_idx


def _slabs(levels, floors, step_bottom, in_flight, landing, stair_of_flight, below, above,
           slab_thickness) -> list:
    # one slab per floor level, down to the lowest step face it holds
    slabs = []
    for i in sorted(floors, key=lambda k: (levels[k].elevation, k)):
        e = float(levels[i].elevation)
        bottom = float(min(e - slab_thickness, step_bottom.get(i, np.inf)))
        if i in in_flight:
            slabs.append(SlabPlan(i, bottom, e, "tread", in_flight[i], stair_of_flight[in_flight[i]]))
        elif i in landing:
            st = stair_of_flight[next(in_flight[m] for m, _ in below[i] + above[i] if m in in_flight)]
            slabs.append(SlabPlan(i, bottom, e, "landing", -1, st))
        else:
            slabs.append(SlabPlan(i, bottom, e, "floor"))
    return slabs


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


def _drop_contained(walls: list, tol: float) -> tuple[list, dict]:
    """Drop walls whose box lies inside another wall's box.

    This happens at a concave corner next to a wall face shorter than the wall thickness (a
    reconstruction artefact): the short wall cannot be shortened, but the partner's body
    already holds all of it, so leaving it out removes the double volume and changes nothing
    else.  Returns the kept walls and {dropped face id: face id of the wall that holds it}.
    """
    unit = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    kept = list(walls)
    contained_in: dict[int, int] = {}
    for a in sorted(walls, key=lambda w: (w.gross_volume, w.face_id)):
        pts = (a.origin + unit[:, :1] * a.length * a.xdir + unit[:, 1:2] * a.thickness * a.ydir
               + unit[:, 2:] * [0.0, 0.0, a.height])
        for b in kept:
            if b is a:
                continue
            q = b.to_wall(pts)
            inside = ((q[:, 0] >= -tol) & (q[:, 0] <= b.length + tol) & (q[:, 1] >= -tol)
                      & (q[:, 1] <= b.thickness + tol) & (q[:, 2] >= -tol) & (q[:, 2] <= b.height + tol))
            if inside.all():
                kept.remove(a)
                contained_in[a.face_id] = b.face_id
                break
    return kept, contained_in


def _arc_plan(k: int, o, walls, contained_in) -> OpeningPlan:
    """The plan of opening ``k`` in a curved wall (:func:`pcrecon.export.ifc_arc_openings.arc_cut`)."""
    from pcrecon.export.ifc_arc_openings import arc_cut

    fid = (contained_in or {}).get(o.wall_id, o.wall_id)
    wp = next((w for w in walls if w.face_id == fid and w.arc is not None), None)
    got = None if wp is None else arc_cut(wp, o.corners, ARC_VOID_MARGIN)
    if got is None:
        raise IfcError(f"{o.kind} {k} is on curved-wall face {o.wall_id}, but no curved wall holds it on its circle")
    return OpeningPlan(k, o.kind, fid, (got[0],), got[1])


#: the void of an opening in a curved wall reaches this far beyond the wall's faces (metres):
#: the writer's default ``opening_margin`` (no face of the cut coplanar with one of the wall)
ARC_VOID_MARGIN = 0.05


def _plan_openings(model, frames, walls, plane_tol: float = 0.01, contained_in=None) -> tuple:
    """Assign each opening to the coplanar walls it overlaps (see :class:`OpeningPlan`)."""
    out = []
    # (an opening in a curved wall has its corners on the circle, not on one facet's plane: it
    # goes to the arc wall its facet was merged into, pcrecon.export.ifc_arc_openings)
    on_arc = {i for a in ((model.stats or {}).get("anyangle") or {}).get("curved_walls") or [] for i in a["faces"]}
    for k, o in enumerate(model.openings):
        if o.wall_id in on_arc:
            out.append(_arc_plan(k, o, walls, contained_in))
            continue
        if o.kind not in ("door", "window"):
            raise IfcError(f"opening {k}: kind must be 'door' or 'window', got {o.kind!r}")
        c = np.asarray(o.corners, float)
        if c.shape != (4, 3) or not np.all(np.isfinite(c)):
            raise IfcError(f"opening {k}: corners must be (4, 3) finite numbers, got shape {c.shape}")
        if o.wall_id not in frames:
            raise IfcError(f"{o.kind} {k} is on wall face {o.wall_id}, which is not in model.wall_faces; "
                           "the reconstruction result is inconsistent")
        start, xdir, ydir, *_ = frames[o.wall_id]
        off_plane = float(np.abs((c - start) @ ydir).max())
        if off_plane > plane_tol:
            raise IfcError(f"{o.kind} {k} is not a rectangle inside wall face {o.wall_id}: its corners are up "
                           f"to {off_plane:.3f} m off the face's plane (tolerance {plane_tol} m)")
        cuts = []
        for wp in walls:
            if float(wp.ydir @ ydir) < 0.999 or abs(float((wp.origin - start) @ ydir)) > plane_tol:
                continue
            uvw = wp.to_wall(c)
            u0, u1 = float(uvw[:, 0].min()), float(uvw[:, 0].max())
            z0, z1 = float(uvw[:, 2].min()), float(uvw[:, 2].max())
            area = max(0.0, min(u1, wp.length) - max(u0, 0.0)) * max(0.0, min(z1, wp.height) - max(z0, 0.0))
            if area > 1e-6:
                cuts.append((wp.face_id, u0, u1, z0, z1, area))
        total = sum(cu[5] for cu in cuts)
        w, h = o.width, o.height
        if w < 1e-3 or h < 1e-3 or total < 0.5 * w * h:
            raise IfcError(
                f"{o.kind} {k} on wall face {o.wall_id} is not a rectangle inside that face: only "
                f"{total:.3f} of its {w * h:.3f} m^2 lie on walls in that plane")
        cuts.sort(key=lambda cu: (cu[0] != o.wall_id, -cu[5], cu[0]))
        out.append(OpeningPlan(k, o.kind, cuts[0][0], tuple(cuts)))
    return tuple(out)
