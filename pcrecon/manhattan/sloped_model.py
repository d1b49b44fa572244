"""A room under sloped ceilings as a model ``build`` writes (issue 19), or a refusal.

:func:`pcrecon.manhattan.slopes.room_under` gives the box model of the room (its sloped
ceilings' points lifted above the ridge, or to a collar ceiling) and the slopes; this module
turns it into a :class:`~pcrecon.model.BuildingModel` whose interior solid is the box cut by the
slope planes, when the scan shows enough of each slope to decide:

* every slope that bounds the room (a face of the cut solid lies on its plane) is covered by
  its own points on at least :data:`SLOPED_MODEL` ``min_seen`` of that face (a slope seen in a
  small patch would make the whole roof a guess);
* the slopes (and a collar ceiling) close the room: nothing of the box's virtual top, above the
  ridge, is left;
* every wall face of the cut solid is covered by its points on at least ``wall_seen`` of it (10 cm
  cells): a box side on a clutter box's front, where the slope over the rest of the room was not
  seen, covers <= 10 % (attic 15 with one slope cut to a patch: IoU 0.70 with exit 0); the walls of
  the tuning attics and the FZK Galerie cover 69-100 %;
* the box has a wall seen on every side (none of ``stats["sides"]["open"]``, and each of ``["far_walls"]``
  with its face covered on ``far_wall_seen``: a lean-to's low knee wall fails the box's relative coverage
  beside its tall wall and is put where the rays end, but it is seen): a
  side bounded only by where the (lifted) ceiling points end, or where the stations' rays end, is
  where a slope the scan did not see goes on (a gable with one slope seen in a patch under the
  detection's area, or not at all: the box was the half under the other slope, IoU 0.2-0.5 with
  exit 0; in a building the room's points end at its region's edge, and the rays with them).

Otherwise the room is refused by name (:func:`pcrecon.manhattan.slopes.refusal`), never a box.
The model keeps the box's wall faces (rectangles up to the virtual top: the IFC writer clips
each wall body under the slope planes, :mod:`pcrecon.export.ifc_roofs`); its ceiling levels are
cut to where they lie under every slope; ``stats["slopes"]`` lists the planes (levelled local
frame) with pitch, fall, the area seen and the area of the face in the model.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pcrecon.errors import ReconstructionError

#: name -> (value, reason)
SLOPED_MODEL = {
    "min_seen": (0.5, "share of a slope's face in the model its own points must cover (10 cm cells): the "
                      "generated attics and the FZK Galerie show 0.8-1.0, a slope seen through a hatch much less"),
    "on_plane": (1e-6, "m; a vertex of the cut solid this close to a slope plane lies on it"),
    "min_face": (0.05, "m^2; a slope whose face in the model is smaller does not bound the room (it is "
                       "dropped: a plane of the roof over a neighbour)"),
    "top_left": (0.01, "m^2; more horizontal face left at the box's virtual top: the slopes do not close the "
                       "room (its ceiling there was never seen)"),
    "edge_angle": (0.5, "degrees; adjacent triangles whose normals differ more meet at a model edge"),
    "wall_seen": (0.25, "share of a wall's face in the model (under the slopes) its points must cover (10 cm cells): "
                        "a box side on a clutter box's front where a slope was not seen covers <= 0.1"),
    "wall_band": (0.05, "m; a point this close to a wall face's plane is on it (noise + the face's fit)"),
    "min_wall_face": (0.05, "m^2; a wall face of the cut solid smaller than this is not judged by wall_seen: "
                            "five 10 cm cells, too few to tell (a sliver where the box's top steps under the ridge: "
                            "FZK's Galerie gable in the whole-building scan at 0.5 deg, 0.002 m^2)"),
    "far_wall_seen": (0.5, "share of a far wall's face (put where the rays end) its points must cover to count as a "
                           "wall seen: wide-building 203's 0.59 m knee wall, failing the box's 10 % coverage beside "
                           "the 4.3 m high wall, covers 99 %; the end of a region's or a slope's points is no wall face"),
}


def levelled(ceilings: tuple, model) -> tuple:
    """The sloped ceilings (scan's local frame) in a box model's levelled frame (unchanged for a level scan)."""
    R = np.asarray(model.level_rotation, float)
    if np.allclose(R, np.eye(3)):
        return tuple(ceilings)
    c = np.asarray(model.level_centre, float)
    out = []
    for s in ceilings:
        n = R @ np.asarray(s.normal, float)
        out.append(dataclasses.replace(s, normal=n, offset=float(s.offset - np.asarray(s.normal) @ c + n @ c)))
    return tuple(out)


def _tri_areas(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    a = 0.5 * np.linalg.norm(n, axis=1)
    return n / np.maximum(2 * a, 1e-18)[:, None], a


def face_area(solid, normal, offset) -> float:
    """Area (m^2) of the solid's faces lying on the plane ``normal . p = offset``."""
    v, f = np.asarray(solid.vertices, float), np.asarray(solid.faces, np.int64)
    n, a = _tri_areas(v, f)
    tol = SLOPED_MODEL["on_plane"][0] * 1e3  # (manifold's cut vertices lie within ~1e-9 m; 1 mm is generous)
    on = (n @ np.asarray(normal, float) > 0.9999) & np.all(np.abs(v[f] @ np.asarray(normal, float) - offset) < tol,
                                                           axis=1)
    return float(a[on].sum())


def model_edges(solid) -> np.ndarray:
    """(e, 2, 3) edges of a closed triangle mesh where its faces' normals change (any angle)."""
    v, f = np.asarray(solid.vertices, float), np.asarray(solid.faces, np.int64)
    n, _ = _tri_areas(v, f)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    tri = np.tile(np.arange(len(f)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, tri = key[order], tri[order]
    i = np.flatnonzero(np.all(key[1:] == key[:-1], axis=1))
    cos = np.cos(np.radians(SLOPED_MODEL["edge_angle"][0]))
    sharp = key[i[np.einsum("ij,ij->i", n[tri[i]], n[tri[i + 1]]) < cos]]
    seg = np.stack([v[sharp[:, 0]], v[sharp[:, 1]]], axis=1)
    return seg[np.lexsort((seg[:, 0, 2], seg[:, 0, 1], seg[:, 0, 0]))]


def model_corners(solid) -> np.ndarray:
    """(c, 3) vertices of a closed mesh where faces of three or more different planes meet."""
    v, f = np.asarray(solid.vertices, float), np.asarray(solid.faces, np.int64)
    n, _ = _tri_areas(v, f)
    key = np.round(n, 3)
    planes: dict = {}
    for t in range(len(f)):
        for k in f[t]:
            planes.setdefault(int(k), set()).add(tuple(key[t]))
    c = v[sorted(k for k, s in planes.items() if len(s) >= 3)]
    c = np.unique(np.round(c, 9), axis=0)
    return c[np.lexsort((c[:, 2], c[:, 1], c[:, 0]))] if len(c) else np.zeros((0, 3))


def clip_level(level, ceilings: tuple):
    """A ceiling level cut to where it lies under every slope (None when nothing is left)."""
    from pcrecon.geometry.polygons import clip_half_plane, polygon_area

    e = float(level.elevation)
    polys = []
    for p in level.polygons:
        q = np.asarray(p, float)[:, :2]
        for c in ceilings:
            # under the slope: n . (x, y, e) <= offset
            q = clip_half_plane(q, np.asarray(c.normal[:2], float), float(c.offset - c.normal[2] * e))
            if len(q) < 3:
                break
        if len(q) >= 3 and abs(polygon_area(q)) > SLOPED_MODEL["top_left"][0]:
            polys.append(np.column_stack([q, np.full(len(q), e)]))
    return dataclasses.replace(level, polygons=tuple(polys)) if polys else None


def sloped_model(xyz: np.ndarray, offset, crs, ceilings: tuple, stations, overrides: dict, why: str):
    """The model of a room under ``ceilings`` (found on ``xyz``), or the refusal naming them.

    ``why`` is what the box model alone did (failed, or took the ridge for a flat ceiling), for
    the refusal's message.

    Raises
    ------
    SlopedCeilingError
        The evidence does not decide the room's roof (a slope seen on too small a share of its
        face, slopes that do not close the room), or its box model fails.
    """
    from pcrecon.manhattan.slopes import clip_to_ceilings, refusal, room_under

    try:
        room = room_under(xyz, offset, crs, ceilings, stations, overrides)
    except ReconstructionError as exc:
        raise refusal(ceilings, f"{why}; the room under them could not be modelled either: {exc}") from None
    box = room.box
    planes = levelled(room.ceilings, box)
    solid = clip_to_ceilings(box.solid, planes)
    p = {k: v[0] for k, v in SLOPED_MODEL.items()}
    sides = box.stats.get("sides") or {}
    opened = list(sides.get("open") or ()) + _far_walls_unseen(xyz, box, solid, list(sides.get("far_walls") or ()), p)
    if opened:
        raise refusal(room.ceilings, f"{why}; the box under them found no wall at {', '.join(opened)} (pose frame), "
                                     "only the end of the ceiling points or of the stations' rays: a slope there was "
                                     "not seen, the room's extent and roof on that side are not decided")
    rows, kept = [], []
    for c in planes:
        fa = face_area(solid, c.normal, c.offset)
        if fa < p["min_face"]:
            continue  # (it cuts nothing of this room)
        share = min(c.area / fa, 1.0)
        if share < p["min_seen"]:
            raise refusal(room.ceilings, f"{why}; its points cover {share:.0%} of the {fa:.1f} m^2 face the "
                                         f"{c.pitch_deg:.1f}-degree slope would have in the model (at least "
                                         f"{p['min_seen']:.0%} decides it)")
        kept.append(c)
        rows.append({"pitch_deg": c.pitch_deg, "falls_towards_deg": c.falls_towards_deg, "area_seen_m2": c.area,
                     "face_area_m2": fa, "seen_share": share, "normal": np.asarray(c.normal, float).tolist(),
                     "offset": float(c.offset), "z_range": np.asarray(c.z_range, float).tolist(),
                     "points": c.points, "rms": c.rms})
    if not kept:
        raise refusal(room.ceilings, f"{why}; none of them bounds the room's box model")
    tops = [lv.elevation for lv in box.levels if lv.kind == "ceiling"]
    v = np.asarray(solid.vertices, float)
    if room.flat_top is None and tops:
        n, a = _tri_areas(v, np.asarray(solid.faces, np.int64))
        left = a[(n[:, 2] > 0.9999) & np.all(v[np.asarray(solid.faces)][:, :, 2] > max(tops) - 1e-6, axis=1)].sum()
        if left > p["top_left"]:
            raise refusal(room.ceilings, f"{why}; the slopes leave {left:.1f} m^2 of the room without a ceiling "
                                         "seen (they do not meet at a ridge over it)")
    _walls_seen(xyz, box, solid, room.ceilings, why, p)
    levels = tuple(lv if lv.kind == "floor" else clip_level(lv, kept) for lv in box.levels)
    levels = tuple(lv for lv in levels if lv is not None)
    stats = dict(box.stats)
    stats["slopes"] = rows
    stats["sloped"] = {"flat_top": room.flat_top, "box_top": max(tops) if tops else None,
                       "box_volume_m3": float(box.solid.volume)}
    stats["notes"] = list(stats.get("notes", [])) + [
        f"the room is under {len(kept)} sloped ceiling(s), modelled as its outline cut by them: "
        + "; ".join(c.describe() for c in kept)
        + ". Openings in its walls are looked for under the slopes (pcrecon.manhattan.openings.under_slopes)"]
    stats["volume_m3"] = float(solid.volume)
    from pcrecon.geometry.transforms import to_pose

    vp = to_pose(np.asarray(solid.vertices, float), box.rotation, box.pivot)  # (the summary's room size)
    stats["extent_pose"] = {"lo": vp.min(axis=0).tolist(), "hi": vp.max(axis=0).tolist(), "size": np.ptp(vp, axis=0).tolist()}
    from pcrecon.manhattan.openings.under_slopes import detect_under_slopes

    # (gables and knee walls, on the points not lifted; the box was made with openings off)
    found = detect_under_slopes(xyz, box, tuple(kept), bool(overrides.get("openings", True)))
    stats["openings"] = found.stats
    stats["notes"] += found.notes
    wf = model_edges(solid)
    return dataclasses.replace(box, solid=solid, corners=model_corners(solid), levels=levels,
                               wireframe=np.concatenate([wf, found.wireframe]), openings=found.openings,
                               wireframe_kinds=np.array(["room"] * len(wf) + list(found.kinds)), stats=stats,
                               projections=tuple(side_view(pr, solid, box) for pr in box.projections))


def levelled_points(xyz: np.ndarray, box) -> np.ndarray:
    """Scan points (local frame) in a box model's levelled frame (unchanged for a level scan)."""
    R, c = np.asarray(box.level_rotation, float), np.asarray(box.level_centre, float)
    return np.asarray(xyz, float) if np.allclose(R, np.eye(3)) else (np.asarray(xyz, float) - c) @ R.T + c


def _face_seen(q: np.ndarray, face, solid, p: dict) -> tuple:
    """``(seen, area)`` m^2 of a box wall face's part in the cut solid: the 10 cm cells of it its points
    (``q``, levelled) cover, and its area (0 when the solid has no face there)."""
    from pcrecon.geometry.polygons import points_in_polygon

    cell = 0.1  # (m; the slopes' coverage grid)
    n = np.asarray(face.normal, float)
    off = float(n @ np.asarray(face.corners, float)[0])
    rings = face_polygons(solid, -n, -off)  # (the solid's face there looks out of the room)
    if not rings:
        return 0.0, 0.0
    u = np.cross([0.0, 0.0, 1.0], n)
    near = q[np.abs(q @ n - off) < p["wall_band"]]
    uz = np.column_stack([near @ u, near[:, 2]])
    inside = np.zeros(len(uz), dtype=bool)
    for r in rings:
        inside |= points_in_polygon(uz, np.column_stack([r @ u, r[:, 2]]))
    seen = len(np.unique(np.floor(uz[inside] / cell).astype(np.int64), axis=0)) * cell ** 2
    return float(seen), face_area(solid, -n, -off)


def _walls_seen(xyz: np.ndarray, box, solid, ceilings: tuple, why: str, p: dict) -> None:
    """Refuse when a wall face of the cut solid is covered by its points on less than ``wall_seen`` of it:
    the box stopped at something that is not the room's wall (a clutter box's front, with the slope over
    the rest of the room not seen)."""
    from pcrecon.manhattan.slopes import refusal

    q = levelled_points(xyz, box)
    for face in box.wall_faces:
        seen, area = _face_seen(q, face, solid, p)
        if area >= p["min_wall_face"] and seen < p["wall_seen"] * area:
            raise refusal(ceilings, f"{why}; its wall {face.id} is seen on {min(seen / area, 1.0):.0%} of its "
                                    f"{area:.1f} m^2 face under the slopes (at least {p['wall_seen']:.0%}): the box "
                                    "may end at furniture where a slope was not seen, the room's extent is not decided")


def _far_walls_unseen(xyz: np.ndarray, box, solid, sides: list, p: dict) -> list:
    """The far-wall sides (pose frame names, the wall put where the stations' rays end) whose face in the cut
    solid its points do not cover on ``far_wall_seen``: a wall that is there shows (a lean-to's knee wall, too
    low a plane beside the tall wall for the box's relative coverage test); the end of a building region's
    points, or of the rays under an unseen slope, shows none."""
    from pcrecon.geometry.transforms import to_pose

    if not sides:
        return []
    q = levelled_points(xyz, box)
    ext = box.stats.get("extent_planes") or {}
    lo, hi = np.asarray(ext.get("lo", (np.nan,) * 3), float), np.asarray(ext.get("hi", (np.nan,) * 3), float)
    out = []
    for side in sides:
        ax = "xy".index(side[0])
        at = lo[ax] if side[1:] == "min" else hi[ax]
        seen, area, best = 0.0, 0.0, None
        for face in box.wall_faces:  # (the face on that side: along the axis, nearest to the extent's plane)
            n = to_pose(np.asarray(face.normal, float) + np.asarray(box.pivot, float), box.rotation, box.pivot)
            gap = abs(to_pose(np.asarray(face.corners, float), box.rotation, box.pivot)[:, ax].mean() - at)
            if abs(n[ax]) > 0.9 and (best is None or gap < best[0]):
                best = (gap, face)
        if best is not None and best[0] < 0.3:
            seen, area = _face_seen(q, best[1], solid, p)
        if not area or seen < p["far_wall_seen"] * area:
            out.append(side)
    return out


def side_view(pr, solid, box):
    """A projection of the box model (its points lifted) for plan.png, cut to the solid's outline in the
    side views (XZ, YZ: the slopes show; the plan stays the footprint)."""
    from pcrecon.geometry.polygons import convex_hull, points_in_polygon
    from pcrecon.geometry.transforms import to_pose

    if pr.plane == "XY":
        return pr
    ax = {"XZ": [0, 2], "YZ": [1, 2]}[pr.plane]
    v = to_pose(np.asarray(solid.vertices, float), box.rotation, box.pivot)[:, ax]
    hull = convex_hull(v)  # (the room's side outline: the slopes over its walls, convex for one or two slopes)
    img = np.asarray(pr.image, bool)
    h, w = img.shape
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    centres = np.column_stack([jj.ravel(), ii.ravel()]) * float(pr.grid) + np.asarray(pr.origin, float) + 0.5 * pr.grid
    inside = points_in_polygon(centres, hull).reshape(h, w)
    return dataclasses.replace(pr, image=img & inside, boundary=hull, polygon=hull)


def face_polygons(solid, normal, offset) -> list:
    """The rings ((k, 3) arrays, counter-clockwise seen from outside) of the solid's faces on the
    plane ``normal . p = offset``: the boundary edges of its triangles there, chained."""
    v, f = np.asarray(solid.vertices, float), np.asarray(solid.faces, np.int64)
    n, _ = _tri_areas(v, f)
    normal = np.asarray(normal, float)
    tol = SLOPED_MODEL["on_plane"][0] * 1e3
    on = (n @ normal > 0.9999) & np.all(np.abs(v[f] @ normal - offset) < tol, axis=1)
    _, ids = np.unique(np.round(v, 7), axis=0, return_inverse=True)
    tri = ids.reshape(-1)[f[on]]
    directed = {(int(a), int(b)) for t in tri for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    nxt = {a: b for a, b in directed if (b, a) not in directed}  # (edges inside the face come twice, reversed)
    pos = {int(i): v[k] for k, i in enumerate(ids.reshape(-1))}
    rings = []
    while nxt:
        start = min(nxt)
        ring, a = [start], nxt.pop(start)
        while a != start and a in nxt:
            ring.append(a)
            a = nxt.pop(a)
        if len(ring) >= 3:
            rings.append(_straight(np.array([pos[i] for i in ring])))
    return rings


def _straight(ring: np.ndarray) -> np.ndarray:
    # drop the vertices between collinear edges (the triangulation's, not corners of the face)
    keep = []
    for i in range(len(ring)):
        a, b = ring[i] - ring[i - 1], ring[(i + 1) % len(ring)] - ring[i]
        if np.linalg.norm(np.cross(a, b)) > 1e-9 * max(np.linalg.norm(a) * np.linalg.norm(b), 1e-18):
            keep.append(i)
    return ring[keep]
