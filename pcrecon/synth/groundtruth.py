"""Exact ground truth of a Manhattan scene, derived from its definition (never from the scan).

The interior is a union of axis-aligned boxes, so it is exactly described by an
occupancy grid over the distinct box coordinates.  On that grid:

* a grid vertex is a *corner* of the interior polyhedron iff the 2x2x2 cells
  around it are not invariant along any axis (on a face they are invariant along
  two axes, on an edge along one), so collinear and coplanar points never appear;
* a grid edge is a *boundary edge* iff its 2x2 cells are not invariant along
  either of the two other axes;
* faces are the cell faces between an occupied and an empty cell.

Vertical faces are grouped per plane and inward normal and split into
rectangles along vertical lines (as seed 001 does); horizontal faces give the
floor and ceiling levels.  Everything is then moved to the *local frame of the
scanned cloud* (:meth:`pcrecon.synth.scene.Scene.to_local`), and ``offset``
says where that frame sits in the world (global = local + offset).

The grid is :mod:`pcrecon.synth.groundtruth_grid`, the record (:class:`GroundTruth`, its
scores and JSON) :mod:`pcrecon.synth.groundtruth_record`; both importable from here.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.geometry.polygons import polygon_area
from pcrecon.model import Level, Opening, WallFace
from pcrecon.synth.groundtruth_grid import _Grid, _rectangles, _runs  # noqa: F401
from pcrecon.synth.groundtruth_record import FORMAT, VERSION, GroundTruth, _l, _room_to_local  # noqa: F401


# ------------------------------------------------------------------ builder
def visible_from_stations(scene, targets: np.ndarray, elevation_min_deg: float = -60.0,
                          max_range: float = 80.0, toward: float = 0.005) -> np.ndarray:
    """Whether scene-frame points (m, 3) are in line of sight of at least one station.

    Each target is moved ``toward`` metres toward the station (so a point on a surface
    does not hide itself); it is visible when nothing is hit before it, it lies within
    ``max_range`` and above the scanner's lowest elevation.
    """
    from pcrecon.synth.scanner import _cast, _raycasting_scene

    targets = np.asarray(targets, float).reshape(-1, 3)
    seen = np.zeros(len(targets), dtype=bool)
    if not len(targets):
        return seen
    rc, lut = _raycasting_scene(scene)
    for st in scene.stations:
        v = targets - st
        dist = np.linalg.norm(v, axis=1)
        d = v / np.maximum(dist, 1e-12)[:, None]
        q_dist = dist - toward
        ok = (q_dist > 0) & (dist <= max_range) & (np.arcsin(np.clip(d[:, 2], -1, 1)) >= np.radians(elevation_min_deg))
        idx = np.flatnonzero(ok & ~seen)
        if not len(idx):
            continue
        t, _obj, _n = _cast(rc, lut, st, d[idx])
        seen[idx[t >= q_dist[idx] - 1e-3]] = True
    return seen


def _rect_grid(corners: np.ndarray, step: float = 0.1) -> np.ndarray:
    """Cell centres of a ``step`` grid on a rectangle given by BL, BR, TR, TL corners."""
    c = np.asarray(corners, float)
    u, w = c[1] - c[0], c[3] - c[0]
    nu = max(int(np.ceil(np.linalg.norm(u) / step)), 1)
    nw = max(int(np.ceil(np.linalg.norm(w) / step)), 1)
    a = (np.arange(nu) + 0.5) / nu
    b = (np.arange(nw) + 0.5) / nw
    A, B = np.meshgrid(a, b, indexing="ij")
    return c[0] + A.reshape(-1, 1) * u + B.reshape(-1, 1) * w


def ground_truth(scene, scan: dict | None = None, visibility: bool = True) -> GroundTruth:
    """Exact ground truth of a Manhattan scene (one built by :func:`pcrecon.synth.scenes.manhattan_scene`).

    Parameters
    ----------
    scene : pcrecon.synth.scene.Scene
        Must carry its ``spec``.
    scan : dict, optional
        Scanner settings to record (their elevation range and max range also bound
        the visibility computation).
    visibility : bool
        Compute which corners, and which fraction of each wall face and opening, the
        stations can see (a few ray casts).
    """
    spec = scene.spec
    if spec is None:
        raise InvalidParameter(
            f"scene {scene.name!r} has no Manhattan specification; ground truth is only defined "
            "for scenes built with pcrecon.synth.manhattan_scene (or the scene factories)"
        )
    boxes = spec.box_array()
    g = _Grid(boxes)
    faces_room = _wall_rects(g)
    wall_faces = []
    for fid, f in enumerate(faces_room):
        c, n = _rect_corners(*f)
        wall_faces.append(WallFace(fid, scene.to_local(c), _rot(n, scene.rotation)))
    openings, closed, info = _truth_openings(scene, spec, faces_room)
    levels = _truth_levels(scene, g)
    corners_room = g.corners()
    corner_vis = wall_vis = None
    if visibility:
        corner_vis, wall_vis = _visibility(scene, scan, corners_room, wall_faces, openings + closed, info)

    return GroundTruth(
        scene=scene.name,
        corners=scene.to_local(corners_room),
        edges=scene.to_local(g.edges()),
        wall_faces=tuple(wall_faces),
        openings=tuple(openings),
        closed_doors=tuple(closed),
        opening_info=tuple(info),
        levels=tuple(levels),
        rotation=float(scene.rotation),
        translation=np.asarray(scene.translation, float),
        offset=np.asarray(scene.offset, float),
        interior_volume=g.volume(),
        boxes_room=boxes,
        stations=scene.to_local(scene.stations),
        objects=tuple(scene.object_table()),
        scan=dict(scan or {}),
        corner_visible=corner_vis,
        wall_visible=wall_vis,
    )


def _wall_rects(g: _Grid) -> list:
    """Wall faces: vertical faces of the union, split along vertical lines, as
    ``(axis, sign, coord, u0, u1, z0, z1)`` rows (room frame), sorted."""
    faces_room = []
    for a in (0, 1):
        u = 1 - a
        for i, sign, mask in g.faces(a):
            # mask axes are (other axes in increasing order) = (u, z) for a in (0, 1)
            for j0, j1, k0, k1 in _rectangles(mask):
                faces_room.append((a, sign, g.c[a][i], g.c[u][j0], g.c[u][j1], g.c[2][k0], g.c[2][k1]))
    faces_room.sort(key=lambda f: (f[0], f[2], f[1], f[3], f[5]))
    return faces_room


def _rect_corners(a, sign, coord, u0, u1, z0, z1):
    """Corners (4, 3) of a vertical rectangle counter-clockwise seen from inside, and its normal."""
    # seen from inside (looking along -normal), "right" is (-n) x z
    n = np.zeros(3)
    n[a] = sign
    right = np.cross(-n, [0.0, 0.0, 1.0])
    uax = 1 - a
    left_u, right_u = (u0, u1) if right[uax] > 0 else (u1, u0)
    pts = []
    for uu, zz in ((left_u, z0), (right_u, z0), (right_u, z1), (left_u, z1)):
        p = np.zeros(3)
        p[a], p[uax], p[2] = coord, uu, zz
        pts.append(p)
    return np.array(pts), n


def _truth_openings(scene, spec, faces_room) -> tuple[list, list, list]:
    """Open openings, closed doors (each with the wall face it is in) and one info dict per
    opening (open ones first)."""
    tol = 1e-9
    openings, closed, info = [], [], []
    order = [o for o in spec.openings if not o.closed] + [o for o in spec.openings if o.closed]
    for o in order:
        sign = spec.inward_sign(o)
        ctr = np.zeros(3)
        ctr[o.axis], ctr[1 - o.axis], ctr[2] = o.coord, 0.5 * (o.u0 + o.u1), 0.5 * (o.z0 + o.z1)
        wid = -1
        for fid, f in enumerate(faces_room):
            a, s, coord, u0, u1, z0, z1 = f
            if a == o.axis and s == sign and abs(coord - o.coord) < tol and \
                    u0 - tol <= ctr[1 - a] <= u1 + tol and z0 - tol <= ctr[2] <= z1 + tol:
                wid = fid
                break
        c, _ = _rect_corners(o.axis, sign, o.coord, o.u0, o.u1, o.z0, o.z1)
        inside_pt = ctr.copy()
        inside_pt[o.axis] += sign * 0.05
        inside_pt[2] = o.z0 + 1e-6
        floor = spec.floor_below(inside_pt)
        op = Opening(o.kind, wid, scene.to_local(c))
        (closed if o.closed else openings).append(op)
        info.append({"name": o.name, "kind": o.kind, "closed": bool(o.closed), "wall_id": wid,
                     "width": float(o.width), "height": float(o.height), "sill": float(o.z0 - floor),
                     "floor": float(floor)})
    return openings, closed, info


def _truth_levels(scene, g: _Grid) -> list:
    """Floor and ceiling levels: horizontal faces of the union, CCW rings, by elevation."""
    from shapely.geometry import box as sbox
    from shapely.ops import unary_union

    levels = []
    for i, sign, mask in g.faces(2):
        kind = "floor" if sign > 0 else "ceiling"
        polys = unary_union([sbox(g.c[0][jx], g.c[1][jy], g.c[0][jx + 1], g.c[1][jy + 1])
                             for jx, jy in np.argwhere(mask)])
        geoms = list(getattr(polys, "geoms", [polys]))
        z = g.c[2][i]
        rings = []
        for pg in sorted(geoms, key=lambda p: (-p.area, p.bounds)):
            pg = pg.simplify(0.0)
            ring = np.asarray(pg.exterior.coords)[:-1]
            if polygon_area(ring) < 0:
                ring = ring[::-1]
            rings.append(scene.to_local(np.column_stack([ring, np.full(len(ring), z)])))
        levels.append(Level(kind, float(z + (scene.translation - scene.offset)[2]), tuple(rings)))
    levels.sort(key=lambda lv: (lv.elevation, lv.kind))
    return levels


def _visibility(scene, scan, corners_room, wall_faces, all_openings, info):
    """Which corners the stations see, and the seen fraction of each wall face (returned) and
    opening (written into its ``info`` dict as ``visible_fraction``)."""
    sc = scan or {}
    kw = {"elevation_min_deg": float(sc.get("elevation_min_deg", -60.0)),
          "max_range": float(sc.get("max_range", 80.0))}
    corner_vis = visible_from_stations(scene, corners_room, **kw)
    rects = [np.asarray(scene.to_scene(f.corners)) for f in wall_faces] + \
            [np.asarray(scene.to_scene(o.corners)) for o in all_openings]
    grids = [_rect_grid(r) for r in rects]
    seen = visible_from_stations(scene, np.vstack(grids), **kw) if grids else np.zeros(0, bool)
    fractions, k = [], 0
    for gpts in grids:
        fractions.append(float(seen[k:k + len(gpts)].mean()))
        k += len(gpts)
    wall_vis = np.asarray(fractions[:len(wall_faces)])
    for i, fr in enumerate(fractions[len(wall_faces):]):
        info[i]["visible_fraction"] = fr
    return corner_vis, wall_vis


def _rot(n: np.ndarray, rotation: float) -> np.ndarray:
    c, s = np.cos(rotation), np.sin(rotation)
    return np.array([c * n[0] - s * n[1], s * n[0] + c * n[1], n[2]])
