"""Doors and windows in the walls of a room under sloped ceilings (issue 19): gables and knee walls.

The model of such a room (:mod:`pcrecon.manhattan.sloped_model`) keeps its box's wall faces:
rectangles up to a virtual top above the ridge.  Looked for on those rectangles, the part of a wall
above the slope (a knee wall ends at the eaves, a gable's triangle ends under the two slopes) is
empty and reads as one large hole.  Here each face is

* cut to the height of its part under the slopes (a knee wall's face ends at the eaves, a gable's at
  the ridge), and
* the part of that rectangle above the slopes is filled with virtual points on the face plane, at the
  measured point spacing of the wall's own surface (so the image pixel chosen from the spacing does
  not change): outside the room there is wall, not a hole, as a survey would draw it;

then :func:`~pcrecon.manhattan.openings.detect_openings_detailed` runs on the scan (the slopes' points
as they are, not lifted) in the box's pose frame, as for a box room.  An opening that reaches into the
filled part by more than :data:`UNDER_SLOPES` ``outside`` is dropped (it cannot be in the wall).
A window whose head is above the eaves, in the gable triangle, is found like any other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: name -> (value, reason)
UNDER_SLOPES = {
    "near_face": (0.02, "m; scan points this close to a face's plane are its surface (the spacing of the "
                        "virtual fill is measured on them)"),
    "min_fill_spacing": (0.005, "m; the virtual fill is never denser (a 10 m^2 gable triangle stays "
                                "under 0.5 M points)"),
    "outside": (0.03, "m; an opening whose corner lies farther than this above the slopes over its wall "
                      "is not in the wall (a hole between the fill and the wall's real top edge)"),
}


@dataclass(frozen=True)
class SlopedOpenings:
    """The openings found in a sloped room's walls (local frame), their stats rows and the wireframe."""

    openings: tuple
    stats: list
    wireframe: np.ndarray  #: (4 per opening, 2, 3) its rectangle's edges, local frame
    kinds: tuple
    notes: list


def _face_part(corners: np.ndarray, planes: list):
    # the face's (along, up) frame and its part under every plane: origin, along, polygon (k, 2)
    from pcrecon.geometry.polygons import clip_half_plane

    c = np.asarray(corners, float)
    z0, z1 = float(c[:, 2].min()), float(c[:, 2].max())
    base = c[np.argsort(c[:, 2], kind="stable")[:2]]
    u = base[1] - base[0]
    length = float(np.linalg.norm(u[:2]))
    u = u / max(length, 1e-12)
    origin = np.array([base[0, 0], base[0, 1], z0])
    q = np.array([[0.0, 0.0], [length, 0.0], [length, z1 - z0], [0.0, z1 - z0]])
    for n, d in planes:
        # n . (origin + a u + t up) <= d
        q = clip_half_plane(q, (float(n @ u), float(n[2])), d - float(n @ origin))
        if len(q) < 3:
            return origin, u, length, z1 - z0, np.zeros((0, 2))
    return origin, u, length, z1 - z0, q


def _spacing(P: np.ndarray, origin, u, n, poly) -> float:
    # the sparse point spacing of the face's own surface points inside its part under the slopes
    from pcrecon.geometry.polygons import points_in_polygon
    from pcrecon.manhattan.openings.surface import SPACING_CELL, spacing_from_counts

    d = (P - origin) @ n
    k = np.abs(d) < UNDER_SLOPES["near_face"][0]
    st = np.column_stack([(P[k] - origin) @ u, P[k, 2] - origin[2]])
    st = st[points_in_polygon(st, poly)] if len(st) else st
    if len(st) < 50:
        return spacing_from_counts(None)
    cell = np.floor(st / SPACING_CELL).astype(np.int64)
    _, counts = np.unique(cell, axis=0, return_counts=True)
    return spacing_from_counts(counts)


def _fill(P, face, planes):
    # (cut face, virtual points on it above the slopes, its part under them) in the pose frame
    from pcrecon.geometry.polygons import points_in_polygon
    from pcrecon.model import WallFace

    origin, u, length, height, poly = _face_part(face.corners, planes)
    if not len(poly):
        return None, np.zeros((0, 3)), poly
    n = np.asarray(face.normal, float).copy()
    n[2] = 0.0
    n /= np.linalg.norm(n)
    top = float(poly[:, 1].max())
    c = np.asarray(face.corners, float).copy()
    c[:, 2] = np.where(c[:, 2] > origin[2] + 0.5 * height, origin[2] + top, c[:, 2])
    cut = WallFace(face.id, c, np.asarray(face.normal, float))
    s = max(_spacing(P, origin, u, n, poly), UNDER_SLOPES["min_fill_spacing"][0])
    a, t = np.meshgrid(np.arange(0.5 * s, length, s), np.arange(0.5 * s, top, s))
    at = np.column_stack([a.ravel(), t.ravel()])
    at = at[~points_in_polygon(at, poly)]
    pts = origin + at[:, :1] * u + at[:, 1:] * np.array([0.0, 0.0, 1.0])
    return cut, pts, poly


def _outside(o, origin_u_poly) -> float:
    # how far (m) the opening's corners lie above the part of the face under the slopes
    from pcrecon.geometry.polygons import points_in_polygon

    origin, u, poly = origin_u_poly
    c = np.asarray(o.corners, float)
    st = np.column_stack([(c - origin) @ u, c[:, 2] - origin[2]])
    worst = 0.0
    for p in st[~points_in_polygon(st, poly)]:
        # vertical distance down to the polygon's top edge over that position
        a = p[0]
        zs = [q0[1] + (q1[1] - q0[1]) * (a - q0[0]) / (q1[0] - q0[0])
              for q0, q1 in zip(poly, np.roll(poly, -1, axis=0)) if min(q0[0], q1[0]) <= a <= max(q0[0], q1[0])
              and abs(q1[0] - q0[0]) > 1e-9]
        worst = max(worst, p[1] - max(zs) if zs else np.inf)
    return worst


def _round_windows(openings: list, faces: list, Pp: np.ndarray, surfaces: dict) -> tuple:
    # round windows (an oculus in a gable) as the square around their circle; the fit per opening or None
    from pcrecon.manhattan.openings.params import DEFAULTS
    from pcrecon.manhattan.openings.round import as_square, round_shape

    by_id = {f.id: f for f in faces}
    out, fits = [], []
    for o in openings:
        fit = round_shape(o, by_id[o.wall_id], Pp, float(surfaces.get(o.wall_id, 0.0)),
                          float(DEFAULTS["max_wall_thickness"]))
        out.append(o if fit is None else as_square(o, by_id[o.wall_id], fit))
        fits.append(fit)
    return out, fits


def detect_under_slopes(xyz: np.ndarray, box, planes: tuple, enabled: bool = True) -> SlopedOpenings:
    """Openings in the walls of ``box`` (the sloped room's box model, local frame; made with openings
    off) under ``planes`` (its slopes in the box's levelled frame, objects with ``normal`` and
    ``offset``); ``xyz`` the scan (local frame, not lifted); ``enabled``: the ``openings`` parameter."""
    from pcrecon.geometry.transforms import from_pose, rotation_matrix, to_pose, to_pose_columns
    from pcrecon.manhattan.openings import detect_openings_detailed
    from pcrecon.manhattan.stages import opening_stats
    from pcrecon.model import Level, Opening, WallFace

    p = box.parameters
    empty = SlopedOpenings((), [], np.zeros((0, 2, 3)), (), [])
    if not enabled:
        return empty
    R = np.asarray(box.level_rotation, float)
    P = np.asarray(xyz, float)
    if not np.allclose(R, np.eye(3)):
        c = np.asarray(box.level_centre, float)
        P = (P - c) @ R.T + c
    angle, pivot = float(box.rotation), np.asarray(box.pivot, float)
    Rz = rotation_matrix(angle)
    pose_planes = [(Rz @ np.asarray(s.normal, float), float(s.offset - np.asarray(s.normal, float) @ pivot))
                   for s in planes]
    Pp = to_pose(P, angle, pivot)
    faces, fills, parts = [], [], {}
    for f in box.wall_faces:
        fp = WallFace(f.id, to_pose(np.asarray(f.corners, float), angle, pivot), Rz @ np.asarray(f.normal, float))
        cut, pts, poly = _fill(Pp, fp, pose_planes)
        if cut is None:
            continue
        faces.append(cut)
        fills.append(pts)
        origin, u, *_ = _face_part(fp.corners, pose_planes)
        parts[f.id] = (origin, u, poly)
    if not faces:
        return empty
    fill = np.concatenate(fills) if fills else np.zeros((0, 3))
    cols = tuple(np.ascontiguousarray(np.concatenate([Pp[:, k], fill[:, k]])) for k in range(3))
    levels = tuple(Level(lv.kind, float(lv.elevation) - float(pivot[2]), ()) for lv in box.levels)
    st = (box.stats.get("stations") or {}).get("positions")
    st_pose = to_pose(np.asarray(st, float).reshape(-1, 3), angle, pivot) if st else None
    oparams = {"buffer": p["wall_buffer"], "seen_through": bool(p["openings_seen_through"])}
    if p.get("opening_grid") is not None:
        oparams["grid"] = p["opening_grid"]
    res = detect_openings_detailed(None, tuple(faces), levels, oparams, columns=cols, stations=st_pose)
    lim = UNDER_SLOPES["outside"][0]
    kept = [o for o in res.openings if _outside(o, parts[o.wall_id]) <= lim]
    notes = []
    if len(kept) < len(res.openings):
        notes.append(f"openings under slopes: {len(res.openings) - len(kept)} hole(s) reaching above the slopes over "
                     "their wall dropped (not in the wall)")
    kept, rounds = _round_windows(kept, faces, Pp, dict(res.parameters.get("surface_offset", {})))
    real = tuple(np.ascontiguousarray(Pp[:, k]) for k in range(3))
    rows = opening_stats(kept, faces, real, p, dict(res.parameters.get("surface_offset", {})))
    for row, fit in zip(rows, rounds):
        if fit is not None:  # (width = height = its diameter)
            row.update(shape="round", diameter=round(2 * fit.radius, 4), diameter_from=fit.source)
    ops = tuple(Opening(o.kind, o.wall_id, from_pose(np.asarray(o.corners, float), angle, pivot)) for o in kept)
    wf = [np.stack([np.asarray(o.corners), np.roll(np.asarray(o.corners), -1, axis=0)], axis=1) for o in ops]
    kinds = tuple(k for o in ops for k in [o.kind] * 4)
    return SlopedOpenings(ops, rows, np.concatenate(wf) if wf else np.zeros((0, 2, 3)), kinds, notes)
