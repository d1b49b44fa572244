"""A room model that stops short of its free-space region, pushed out to the region's walls (issue 18).

The single-room method bounds a side where it found no wall by the extent of the
ceiling points it could close into one region (and its plan projection by where its
occupancy images hold points).  On a long corridor seen from one or two stations the
far ceiling and floor are too sparse for that (1 degree steps at 10 m: 0.4 m between
rings), so the model ends metres before the corridor's end walls, while the
building's free-space map (floor or ceiling seen, nothing at mid height) reaches
them.  Here, per room with a model:

1. every edge of the model's footprint is pushed outward while the room's own
   region of the free-space map covers at least ``region_cover`` of the edge's span
   (a doorway in the edge is narrower than that: the room does not leak into it);
2. a push of at least ``min_push`` is refined on the room's own points at mid height:
   the densest plane parallel to the edge within ``refine_window`` of the region's end
   is the wall face met there (the region ends a cell or two before it: the wall mask
   is widened); none there (the region ends at another room's region, not at a wall):
   the region's end is kept and the note says so;
3. the footprint is the union of the model's and the pushed strips; the model's wall
   faces that now lie inside it (the old, open ends) are dropped with their openings,
   and the new stretches of the outline become wall faces (floor to the model's
   median face top), so :mod:`pcrecon.building.walls` pairs them as any other face;
4. the model's interior solid grows with it (the pushed part of the footprint extruded
   from the floor to that face top, united with the old solid and cut to the new
   footprint), and its corners, levels and wireframe are derived again from it, so the
   space's body and quantities (volume, areas) agree with its footprint and walls.

Nothing assumes walls along the axes: edges are pushed along their own normals.
Frames: the room's local metres, z up.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

#: name -> (default, reason).  Lengths in metres.
EXTENT_PARAMS: dict = {
    "region_cover": (0.6, "an edge is pushed while the room's region covers this share of its span (a doorway "
                          "in a wall covers < 0.5 of a room side >= 2 m; a corridor's open end all of it)"),
    "min_push": (0.30, "pushes shorter than this are the region's cell noise at a wall (1-2 cells of 5 cm "
                       "plus the wall mask's widening), not a missed part of the room"),
    "min_edge": (0.50, "edges shorter than this (jogs, the sides of a door reveal) are not pushed"),
    "edge_margin": (0.10, "the span's ends are left out of the coverage and refinement strips (the "
                          "neighbouring walls' faces and their widened mask)"),
    "refine_window": (0.40, "the wall face is looked for this far before and beyond the region's end"),
    "refine_bin": (0.01, "histogram bin of the wall-face refinement (the faces' noise: mm)"),
    "refine_min_share": (0.5, "a wall face met by a push has points spread over this share of the edge (a "
                              "chair leg or a door jamb far less; a doorway in the wall leaves its sides)"),
    "refine_min_points": (10, "and at least this many points within 1.5 bins of its plane"),
    "fit_window": (0.40, "a new face's wall is looked for this far either side of its place on the pushed outline "
                         "(the model's angle, 0.5-1 degree off, over 20 m)"),
    "fit_piece": (2.0, "length of the pieces a new face's offset is first found on"),
    "fit_outlier": (0.05, "pieces whose offset is farther than this from the line through the others are "
                          "furniture or a recess, not the face"),
    "fit_joint": (0.08, "a fitted new face must pass this close to the model's face it continues (the model's "
                        "faces are good to mm where it saw them; a partition's far face is 10-15 cm off)"),
    "fit_angle": (np.deg2rad(3.0), "a fitted face turned more than this from its place is not that wall"),
    "keep_inside": (0.05, "a model face farther than this inside the pushed footprint is an old open end"),
    "new_face_min": (0.10, "new outline stretches shorter than this are no faces (corner slivers)"),
}


def extent_params(params: dict | None = None) -> dict:
    out = {k: v[0] for k, v in EXTENT_PARAMS.items()}
    out.update({k: v for k, v in (params or {}).items() if k in EXTENT_PARAMS})
    return out


def _coverage(mask: np.ndarray, grid, p0: np.ndarray, u: np.ndarray, n: np.ndarray, s: np.ndarray,
              t: float) -> float:
    """Share of the plan points p0 + s u + t n that fall in ``mask`` cells."""
    xy = p0 + np.outer(s, u) + t * n
    flat, ok = grid.index(xy)
    return float(np.mean(ok & mask.ravel()[flat]))


def _push(mask, grid, p0, u, n, L, p, unseen=None) -> float:
    """Depth (m) the room's region reaches beyond the edge p0 + [0, L] u along n; 0 when it does not.

    ``unseen`` (cells with no evidence at all): the push goes on across a strip the region covers
    too little of while the region and unseen cells together cover it, and ends at the farthest
    strip the region itself covers.  Midway between a long corridor's stations the floor and ceiling
    are rings metres apart, and the gaps between them run out through the dotted exterior wall, so
    the region is bitten there; nothing seen in the bites says the room ends (a wall, another room,
    seen free space of no room would), and the room's own region goes on beyond them.
    """
    step = grid.cell / 2
    s = np.arange(p["edge_margin"], L - p["edge_margin"] + 1e-9, step)
    if len(s) < 2:
        return 0.0
    limit = float(np.hypot(*np.multiply(grid.shape, grid.cell)))
    either = mask if unseen is None else mask | unseen
    t, last = step, 0.0
    while t < limit and _coverage(either, grid, p0, u, n, s, t) >= p["region_cover"]:
        if unseen is None or _coverage(mask, grid, p0, u, n, s, t) >= p["region_cover"]:
            last = t
        t += step
    return last


def _peaks(v: np.ndarray, s: np.ndarray, lo: float, hi: float, span: float, p: dict) -> np.ndarray:
    """Offsets of the faces among offsets ``v`` (positions ``s`` along the edge) over [lo, hi]: histogram
    peaks with ``refine_min_points`` points within 1.5 bins, spread over ``refine_min_share`` of ``span``."""
    b = p["refine_bin"]
    edges = np.arange(lo, hi + b, b)
    h = np.convolve(np.histogram(v, bins=edges)[0], np.ones(3), mode="same")
    cand = np.flatnonzero((h >= p["refine_min_points"]) & (h >= np.roll(h, 1)) & (h >= np.roll(h, -1)))
    out = []
    for k in cand:
        c = edges[k] + b / 2
        near = np.abs(v - c) < 1.5 * b
        if np.ptp(s[near]) >= p["refine_min_share"] * span:
            out.append(c)
    return np.asarray(out)


def _inner_peak(v: np.ndarray, s: np.ndarray, lo: float, hi: float, span: float, p: dict, inward: float):
    """Offset of the face nearest the room's inside (``inward``: +1 when the inside is towards +v), None if
    none.  A partition's other face, 10-15 cm behind, may carry far more points (each wall point goes to its
    nearest room, which can be this one; seen from the other room's station it is dense): the room's own
    face is the first surface seen from inside, however sparse, if it runs along the edge."""
    k = _peaks(v, s, lo, hi, span, p)
    if not len(k):
        return None
    return float(k.max() if inward > 0 else k.min())


def _face_at(P: np.ndarray, p0, u, n, L, depth, p) -> float | None:
    """Offset along n of the wall face the room's mid-height points show near ``depth``; None if none."""
    if not len(P):
        return None
    d = P[:, :2] - p0
    s, v = d @ u, d @ n
    w = p["refine_window"]
    sel = (s > p["edge_margin"]) & (s < L - p["edge_margin"]) & (v > depth - w) & (v < depth + w)
    if np.count_nonzero(sel) < 10:
        return None
    v, s = v[sel], s[sel]
    b = p["refine_bin"]
    c = _inner_peak(v, s, depth - w, depth + w, L, p, -1.0)
    if c is None:
        return None
    near = np.abs(v - c) < 1.5 * b
    # a wall spans the edge; a leg or a jamb does not (spread, not a count of columns: a far wall
    # seen at 1 degree steps has a point every 0.3 m along it)
    if np.count_nonzero(near) < p["refine_min_points"] or np.ptp(s[near]) < p["refine_min_share"] * L:
        return None
    return float(np.median(v[near]))


def _fit_line(P: np.ndarray, a: np.ndarray, b: np.ndarray, p: dict):
    """The segment a-b moved onto the wall face the room's mid-height points show along it (a plane fit:
    the model's pose angle, good to a fraction of a degree over the part it saw, is decimetres off along
    a corridor pushed 20 m further); (a, b) unchanged when the points do not show one face.

    The face is found piece by piece along the segment (``fit_piece`` long, so a turned face is not
    smeared over one histogram): the innermost face of each piece (:func:`_inner_peak`), a line through
    them (pieces off it by more than ``fit_outlier``, furniture, dropped), then a total least-squares fit
    of the points near that line.
    """
    L = float(np.linalg.norm(b - a))
    u = (b - a) / L
    n = np.array([-u[1], u[0]])
    d = P[:, :2] - a
    s, v = d @ u, d @ n
    w, bin_ = p["fit_window"], p["refine_bin"]
    sel = (s > p["edge_margin"]) & (s < L - p["edge_margin"]) & (np.abs(v) < w)
    if np.count_nonzero(sel) < 2 * p["refine_min_points"]:
        return a, b
    xy, s, v = P[sel, :2], s[sel], v[sel]
    k = max(2, int(round(L / p["fit_piece"])))
    cut = np.linspace(p["edge_margin"], L - p["edge_margin"], k + 1)
    ps, pv = [], []
    for s0, s1 in zip(cut[:-1], cut[1:]):
        m = (s >= s0) & (s < s1)
        c = _inner_peak(v[m], s[m], -w, w, s1 - s0, p, 1.0) if np.count_nonzero(m) >= p["refine_min_points"] else None
        if c is not None:
            ps.append(0.5 * (s0 + s1))
            pv.append(c)
    ps, pv = np.asarray(ps), np.asarray(pv)
    ok = np.ones(len(ps), dtype=bool)
    for _ in range(2):
        if np.count_nonzero(ok) < 2:
            return a, b
        slope, icpt = np.polyfit(ps[ok], pv[ok], 1)
        ok = np.abs(pv - (slope * ps + icpt)) < p["fit_outlier"]
    keep = np.abs(v - (slope * s + icpt)) < 3 * bin_
    for band in (3 * bin_, 2 * bin_):
        q = xy[keep]
        if len(q) < p["refine_min_points"] or np.ptp((q - a) @ u) < p["refine_min_share"] * L:
            return a, b
        c = q.mean(axis=0)
        e = np.linalg.eigh(np.cov((q - c).T))[1][:, -1]
        e = e if e @ u > 0 else -e
        if abs(e @ n) > np.sin(p["fit_angle"]):
            return a, b
        m = np.array([-e[1], e[0]])
        keep = np.abs((xy - c) @ m) < band
    return c + ((a - c) @ e) * e, c + ((b - c) @ e) * e


def _edge_lines(ring: np.ndarray, faces: list, p: dict) -> list:
    """Per edge of the outline (k, 2) ccw: (point, unit direction, fitted) of its line: the line of the
    fitted new face covering most of it (a pushed side's fit holds for the model's part of the side
    too: the model's angle is the error), else the edge's own."""
    lines = []
    for a, b in zip(ring, np.roll(ring, -1, axis=0)):
        L = float(np.linalg.norm(b - a))
        u = (b - a) / L
        n = np.array([-u[1], u[0]])
        best, line = 0.5 * L, (a, u, False)
        for f in faces:
            c = np.asarray(f.corners, dtype=np.float64)[:2, :2]
            fl = float(np.linalg.norm(c[1] - c[0]))
            if np.abs((c - a) @ n).max() < p["fit_window"] and fl > best and (c[1] - c[0]) @ u > 0:
                best, line = fl, (c[0], (c[1] - c[0]) / fl, True)
        lines.append(line)
    return lines


def _outline_on_lines(ring: np.ndarray, lines: list, p: dict) -> np.ndarray:
    """The outline with its corners at the crossings of its edges' lines."""
    from pcrecon.geometry.polygons import line_meet

    out = ring.copy()
    for k in range(len(ring)):
        (p0, u0, _), (p1, u1, _) = lines[k - 1], lines[k]
        t = line_meet(p0, u0, p1, u1, parallel=np.sin(np.deg2rad(10.0)))
        if t is not None and np.linalg.norm(p0 + t * u0 - ring[k]) < p["fit_window"]:
            out[k] = p0 + t * u0
    return out


def _faces_on_lines(faces, ring: np.ndarray, lines: list, p: dict) -> list:
    """The model's faces lying on an outline edge whose line was fitted, moved onto that line (same id:
    their openings stay theirs)."""
    from pcrecon.model import WallFace

    out = []
    for f in faces:
        c = np.asarray(f.corners, dtype=np.float64)
        for a, b, (q, e, fitted) in zip(ring, np.roll(ring, -1, axis=0), lines):
            u = (b - a) / np.linalg.norm(b - a)
            n = np.array([-u[1], u[0]])
            if fitted and np.abs((c[:, :2] - a) @ n).max() < p["keep_inside"] and \
                    abs(float(np.asarray(f.normal)[:2] @ n)) > np.cos(p["fit_angle"]):
                xy = q + np.outer((c[:, :2] - q) @ e, e)
                m = np.array([-e[1], e[0]])
                f = WallFace(f.id, np.c_[xy, c[:, 2]], np.array([*(m if m @ n > 0 else -m), 0.0]))
                break
        out.append(f)
    return out


def _ccw(poly):
    from shapely.geometry.polygon import orient

    return orient(poly, 1.0)


def _new_faces(model, F, M, P: np.ndarray, z0: float, z1: float, p: dict, open_ends=()) -> tuple[list, set]:
    """(new WallFaces along F's outline not on M's, ids of M's faces now inside F)."""
    from shapely.geometry import LineString, Point
    from shapely.ops import unary_union

    from pcrecon.model import WallFace

    ring = F.exterior
    drop = set()
    for f in model.wall_faces:
        c = np.asarray(f.corners, dtype=np.float64)
        mid = c[:, :2].mean(axis=0)
        if F.contains(Point(mid)) and ring.distance(Point(mid)) > p["keep_inside"]:
            drop.add(int(f.id))
    fresh = ring.difference(M.exterior.buffer(p["keep_inside"]))
    if open_ends:
        # a push that met no wall ended at another room's region: no face there
        fresh = fresh.difference(unary_union([LineString(e).buffer(p["keep_inside"]) for e in open_ends]))
    pieces = [fresh] if fresh.geom_type == "LineString" else list(getattr(fresh, "geoms", []))
    out, nid = [], 1 + max((int(f.id) for f in model.wall_faces), default=-1)
    for piece in pieces:
        xy = np.asarray(piece.coords)
        for a, b in zip(xy[:-1], xy[1:]):
            if np.linalg.norm(b - a) < p["new_face_min"]:
                continue
            if not LineString([a, b]).within(ring.buffer(1e-6)):
                continue
            fa, fb = _fit_line(P, a, b, p)
            # where the segment continues a face of the model, the model saw that wall: a fit that
            # leaves it there found another surface (a partition's far face), not an angle correction
            joint = [x for x, y in ((a, fa), (b, fb)) if M.exterior.distance(Point(x)) < p["keep_inside"] + 0.01]
            if all(np.linalg.norm(x - y) <= p["fit_joint"] for x, y in ((a, fa), (b, fb))
                   if any(x is j for j in joint)):
                a, b = fa, fb
            d = (b - a) / np.linalg.norm(b - a)
            # F is counter-clockwise: the interior is to the left of each edge
            nin = np.array([-d[1], d[0], 0.0])
            corners = np.array([[*a, z0], [*b, z0], [*b, z1], [*a, z1]])
            out.append(WallFace(nid, corners, nin))
            nid += 1
    return out, drop


#: pieces of a grown solid that touch it at a corner only are grown by this much (metres) to
#: overlap it: far below the survey's tolerance, enough for the union to stay one manifold
PINCH_CLOSING = 1e-3


def pinched_edges(faces: np.ndarray) -> int:
    """Number of edges of the triangle mesh ``faces`` (t, 3) used by more than two triangles."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, c = np.unique(e, axis=0, return_counts=True)
    return int((c > 2).sum())


def grow_model(m, pieces: list, clip=None, faces: tuple | None = None, openings: tuple | None = None):
    """``m`` (a room's :class:`~pcrecon.model.BuildingModel`) with its interior solid grown.

    Parameters
    ----------
    pieces : list of (shapely Polygon, z0, z1)
        Plan parts extruded from ``z0`` to ``z1`` and united with the solid.  They must
        overlap the solid where they meet it (a millimetre is enough): touching operands
        of a manifold3d union stay apart as an internal double face.
    clip : shapely Polygon or None
        The grown solid is cut to this footprint (all heights).
    faces, openings : the model's wall faces and openings after the change (default: as they are)

    Returns
    -------
    The model with the new solid, and corners, levels and wireframe derived from it
    again (so the space's body and quantities agree); None when nothing is left, or when
    the grown solid is not a closed manifold even after :data:`PINCH_CLOSING`.
    """
    import manifold3d as m3d
    from shapely.geometry import Polygon

    from pcrecon.anyangle.solid import polyhedron_corners, prism, wireframe
    from pcrecon.geometry.meshes import weld_mesh
    from pcrecon.manhattan.wireframe import levels as solid_levels
    from pcrecon.model import Mesh
    from pcrecon.geometry.meshes import manifold_to_mesh

    faces = m.wall_faces if faces is None else faces
    openings = m.openings if openings is None else openings
    v, f = np.asarray(m.solid.vertices, float), np.asarray(m.solid.faces)

    def grown(pieces, clip):
        parts = [m3d.Manifold(m3d.Mesh64(vert_properties=np.ascontiguousarray(v),
                                         tri_verts=np.ascontiguousarray(f, dtype=np.uint64)))]
        for poly, z0, z1 in pieces:
            for g in getattr(poly, "geoms", [poly]):
                if g.geom_type == "Polygon" and g.area > 1e-6 and z1 > z0:
                    parts.append(prism(np.asarray(_ccw(Polygon(g.exterior)).exterior.coords)[:-1], z0, z1))
        solid = m3d.Manifold.batch_boolean(parts, m3d.OpType.Add)
        if clip is not None:
            lo = min(float(v[:, 2].min()), *(z0 for _, z0, _ in pieces)) - 1.0
            hi = max(float(v[:, 2].max()), *(z1 for _, _, z1 in pieces)) + 1.0
            solid = solid ^ prism(np.asarray(_ccw(clip).exterior.coords)[:-1], lo, hi)
        return weld_mesh(*manifold_to_mesh(solid))

    sv, sf = grown(pieces, clip)
    if pinched_edges(sf):
        # a piece touching the solid (or a plan part touching another) at a corner only: welded,
        # the solid has an edge of four faces (not a closed shell: buildingSMART GEM001).  The
        # pieces grown by a millimetre overlap what they touch, the clip closed by one bridges
        # its own pinches.
        def close(g):
            return g.buffer(PINCH_CLOSING, join_style=2).buffer(-PINCH_CLOSING, join_style=2)

        sv, sf = grown([(p.buffer(PINCH_CLOSING, join_style=2), z0, z1) for p, z0, z1 in pieces],
                       None if clip is None else close(clip))
        if pinched_edges(sf):
            return None
    mesh = Mesh(sv, sf)
    if not len(sf) or mesh.volume <= 0:
        return None
    wire, kinds = wireframe(mesh, openings)
    return replace(m, solid=mesh, corners=polyhedron_corners(sv, sf), levels=tuple(solid_levels(mesh)),
                   wall_faces=faces, openings=openings, wireframe=wire, wireframe_kinds=kinds)


def extend_room(room, split, label: int, P: np.ndarray, params: dict | None = None):
    """The room pushed out to its region of the free-space map (see the module doc).

    Parameters
    ----------
    room : :class:`pcrecon.building.model.Room` with a model
    split : :class:`pcrecon.building.rooms.RoomSplit` of its storey; ``label`` its region (1-based)
    P : (n, 3) float64, the room's points, local frame

    Returns
    -------
    (room, note or None): the room unchanged (and None) when nothing was pushed.
    """
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from pcrecon.building.model import polygon_area

    p = extent_params(params)
    if room.model is None or len(room.footprint) < 3:
        return room, None
    mask = split.labels == label
    M = _ccw(Polygon(np.asarray(room.footprint)[:, :2]).buffer(0))
    if M.geom_type != "Polygon" or np.count_nonzero(mask) * split.grid.cell ** 2 < M.area + p["min_push"] ** 2:
        return room, None
    z = [float(room.floor) + 0.5, float(room.ceiling) - 0.3]
    mid = P[(P[:, 2] > z[0]) & (P[:, 2] < z[1])]
    ring = np.asarray(M.exterior.coords)
    strips, unrefined, open_ends = [], 0, []
    for a, b in zip(ring[:-1], ring[1:]):
        L = float(np.linalg.norm(b - a))
        if L < p["min_edge"]:
            continue
        u = (b - a) / L
        n = np.array([u[1], -u[0]])  # outward of a counter-clockwise ring
        depth = _push(mask, split.grid, a, u, n, L, p, split.unseen)
        if depth < p["min_push"]:
            continue
        face = _face_at(mid, a, u, n, L, depth, p)
        if face is None:
            unrefined += 1
            face = depth
            open_ends.append([a + face * n, b + face * n])
        strips.append(Polygon([a, b, b + face * n, a + face * n]))
    if not strips:
        return room, None
    F = unary_union([M] + [s.buffer(0) for s in strips]).simplify(1e-3)
    if F.geom_type != "Polygon":
        F = max(F.geoms, key=lambda g: g.area)
    F = _ccw(Polygon(F.exterior))
    tops = [float(np.asarray(f.corners)[:, 2].max()) for f in room.model.wall_faces]
    z1 = float(np.median(tops)) if tops else float(room.ceiling)
    new, drop = _new_faces(room.model, F, M, mid, float(room.floor), z1, p, open_ends)
    m = room.model
    ring = np.asarray(F.exterior.coords)[:-1]
    lines = _edge_lines(ring, new, p)
    kept = _faces_on_lines([f for f in m.wall_faces if int(f.id) not in drop], ring, lines, p)
    keep = [k for k, o in enumerate(m.openings) if int(o.wall_id) not in drop]
    stats = dict(m.stats)
    if isinstance(stats.get("openings"), (list, tuple)):
        stats["openings"] = [stats["openings"][k] for k in keep if k < len(stats["openings"])]
    fp = _outline_on_lines(ring, lines, p)
    fp = fp if polygon_area(fp) > 0 else fp[::-1]
    faces, openings = tuple(kept) + tuple(new), tuple(m.openings[k] for k in keep)
    F = Polygon(np.asarray(fp)[:, :2]).buffer(0)
    # (the added part overlaps the old solid by a millimetre, see grow_model)
    added = F.difference(M).buffer(1e-3, join_style=2).intersection(F)
    grown = grow_model(replace(m, stats=stats), [(added, float(room.floor), z1)], F, faces, openings)
    if grown is None:
        return room, None
    model = grown
    note = (f"room {room.name}: its model stopped {F.area - M.area:.1f} m^2 short of its free space (open or "
            f"sparsely seen ends): {len(strips)} side(s) pushed out to the walls the region meets"
            + (f" ({unrefined} at the region's edge: no wall face there)" if unrefined else ""))
    return replace(room, footprint=fp, model=model), note
