"""The any-angle room: plan polygon from the scan's wall lines, prisms per ceiling height (issue 19).

:func:`reconstruct` takes the :class:`~pcrecon.anyangle.detect.ScanStructure`
measured by the dispatch and returns a :class:`~pcrecon.model.BuildingModel`
like the Manhattan method's: the interior solid (union of one prism per
ceiling height, manifold3d), its corners, a :class:`~pcrecon.model.WallFace`
per wall rectangle at its true angle, floor and ceiling levels (polygons),
openings from the Manhattan opening detector (it works in each face's own
frame, so slanted faces need nothing else) and the wireframe.  ``cuboids`` is
empty (no Manhattan primitives); ``rotation`` turns the strongest wall
direction onto the x axis (for plan.png).  ``stats["anyangle"]`` lists the
directions and every wall line with its measured and snapped angle.

Not modelled yet (said in the notes when the scan suggests it): several floor
levels (stairs).  Curved walls (:mod:`pcrecon.anyangle.curved`) are circles in the
plan arrangement, approximated by plane segments in the solid;
``stats["anyangle"]["curved_walls"]`` reports each circle; their openings are found
on the unrolled wall (:mod:`pcrecon.anyangle.arc_openings`).  ``stats["openings"]``
lists every opening as the Manhattan method does (kind, wall, width, height, reveal
depth), ``curved_wall`` the index of its circle (None: a straight wall).
"""

from __future__ import annotations

import time

import numpy as np

from pcrecon.anyangle.curved import T as CURVED_T
from pcrecon.errors import ReconstructionError
from pcrecon.model import BuildingModel, Mesh

#: smallest simplification of the outline (metres): vertices closer than this to
#: the line of their neighbours are collinear leftovers of the arrangement
COLLINEAR_TOL = 1e-6


def _clean_ring(poly) -> np.ndarray:
    ring = np.asarray(poly.exterior.coords)[:-1]
    if not poly.exterior.is_ccw:
        ring = ring[::-1]
    changed = True
    while changed and len(ring) > 3:
        changed = False
        prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
        a, b = ring - prev, nxt - ring
        cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) / np.maximum(np.linalg.norm(a, axis=1) * 1.0, 1e-12)
        short = np.linalg.norm(a, axis=1) < COLLINEAR_TOL
        bad = np.flatnonzero((cross < COLLINEAR_TOL) | short)
        if len(bad):
            ring = np.delete(ring, bad[0], axis=0)
            changed = True
    return ring


def _solid(parts: list, floor: float):
    import manifold3d as m3d

    from pcrecon.anyangle.solid import prism
    from pcrecon.geometry.meshes import manifold_to_mesh

    pieces, rings = [], []
    for poly, z in parts:
        for g in getattr(poly, "geoms", [poly]):
            ring = _clean_ring(g)
            rings.append((ring, z))
            pieces.append(prism(ring, floor, z))
    solid = m3d.Manifold.batch_boolean(pieces, m3d.OpType.Add)
    v, f = manifold_to_mesh(solid)
    return Mesh(v, f), rings


def _openings(xyz: np.ndarray, faces: tuple, lvls: tuple, overrides: dict, seed: int):
    from pcrecon.manhattan import params as prm
    from pcrecon.manhattan.openings import detect_openings
    from pcrecon.manhattan.measure import measure as _measure

    spacing, noise, far, _ = _measure(xyz, seed)
    p = prm.resolve(overrides, spacing, noise, far)
    if not p["openings"]:
        return (), p, None
    op = {"buffer": p["wall_buffer"]}
    if p["opening_grid"] is not None:
        op["grid"] = p["opening_grid"]
    return tuple(detect_openings(xyz, faces, lvls, op)), p, op


#: points of the sample the stations are estimated from (as the Manhattan method's extent sample)
STATION_SAMPLE = 200_000


def _stations(xyz: np.ndarray, p: dict, stations, seed: int):
    """The scanner stations (k, 3) local: the known ones, else estimated from the floor and ceiling
    points (:func:`pcrecon.manhattan.stages.levels_of`); None when they cannot be decided."""
    from pcrecon.manhattan.reconstruct import _sample
    from pcrecon.manhattan.stages import levels_of

    if stations is not None:
        return np.asarray(stations, np.float64).reshape(-1, 3)
    try:
        _, lv = levels_of(_sample(xyz, STATION_SAMPLE, seed), p, None)
    except ReconstructionError:
        return None
    return None if lv is None else np.asarray(lv.stations, np.float64)


def _arc_openings(xyz, arcs, faces, lvls, op, p, stations, seed) -> tuple[tuple, list, list]:
    """Openings in the curved walls (:mod:`pcrecon.anyangle.arc_openings`), their report, notes."""
    from pcrecon.anyangle.arc_openings import detect_arc_openings

    if not arcs or op is None:
        return (), [], []
    return detect_arc_openings(xyz, arcs, faces, lambda f, a: _on_arcs(f, [a]), lvls, op, p,
                               _stations(xyz, p, stations, seed))


#: a wall face whose bottom corners lie this close to a curved wall's circle is one of its
#: facets (metres): the facets' vertices are within seg_tol of it
ARC_FACE_TOL = 0.01


def _on_arcs(face, arcs) -> bool:
    from pcrecon.anyangle.curved import on_arc

    if not arcs:
        return False
    k = on_arc(np.asarray(face.corners)[:2, :2], arcs, ARC_FACE_TOL)
    return bool(k[0] >= 0 and k[0] == k[1])


def arc_stats(a, faces) -> dict:
    """The report entry of a curved wall: circle, arc, fit, and the wall faces that approximate it."""
    return {"centre_xy_m": [round(a.centre[0], 5), round(a.centre[1], 5)], "radius_m": round(a.radius, 5),
            "start_deg": round(a.start_deg % 360.0, 3), "end_deg": round(a.start_deg % 360.0 + a.end_deg - a.start_deg, 3),
            "arc_length_m": round(a.arc_len, 4), "fit_rms_m": round(a.rms, 5), "support": a.support,
            "faces": [f.id for f in faces if _on_arcs(f, [a])]}


def reconstruct(xyz: np.ndarray, st, offset, crs, overrides: dict, progress=None, stations=None) -> BuildingModel:
    """Model the room of ``xyz`` (local frame) from its measured structure ``st``; ``stations``
    (k, 3) local, if known (the seen-through test of curved walls' openings; else estimated)."""
    from pcrecon.anyangle.curved import on_arc, with_arcs
    from pcrecon.anyangle.outline import wall_lines, outline_parts
    from pcrecon.anyangle.solid import polyhedron_corners, wall_faces, wireframe
    from pcrecon.manhattan.wireframe import levels as solid_levels
    from pcrecon.progress import report

    t0 = time.perf_counter()
    seed = int(overrides.get("seed", 0))
    report(progress, "wall lines at any angle", 0.2)
    lines = wall_lines(st)
    lines, arcs = with_arcs(st, lines, seed)
    parts = outline_parts(st, lines, arcs)
    if not parts:
        raise ReconstructionError("no closed room outline: the wall lines found do not enclose the ceiling region")
    solid, rings = _solid(parts, st.floor)
    if solid.volume <= 0:
        raise ReconstructionError("the reconstructed interior has no volume")
    curved = (lambda xy: on_arc(xy, arcs, ARC_FACE_TOL) >= 0) if arcs else None  # noqa: E731
    corners = polyhedron_corners(solid.vertices, solid.faces, curved)
    faces = tuple(wall_faces(solid))
    lvls = tuple(solid_levels(solid))
    t_geom = time.perf_counter() - t0
    report(progress, "openings", 0.6)
    # (a curved wall's facets are one unrolled plane for the detector: _arc_openings)
    straight = tuple(f for f in faces if not _on_arcs(f, arcs))
    openings, p, op = _openings(xyz, straight, lvls, overrides, seed)
    from pcrecon.manhattan.stages import opening_stats

    op_report = [dict(r, curved_wall=None) for r in opening_stats(openings, straight, tuple(xyz.T), p)]
    arc_ops, arc_report, arc_notes = _arc_openings(xyz, arcs, faces, lvls, op, p, stations, seed)
    openings, op_report = openings + arc_ops, op_report + arc_report
    wire, kinds = wireframe(solid, openings)
    d0 = float(st.directions_deg[0]) if len(st.directions_deg) else 0.0
    rotation = float(-np.deg2rad(((d0 + 45.0) % 90.0) - 45.0))
    fp = parts[0][0]
    pivot = np.array([fp.centroid.x, fp.centroid.y, st.floor])
    notes = ["walls at several plan angles: modelled as a polygon outline with prisms per ceiling height "
             "(pcrecon.anyangle), not by the Manhattan method"]
    if arcs:
        notes.append(f"{len(arcs)} curved wall(s) (vertical cylinders, radius and centre in "
                     "stats.anyangle.curved_walls): the solid, spaces and wall faces approximate each "
                     f"by plane segments within {1000 * CURVED_T('seg_tol'):.0f} mm of the circle; "
                     "openings in them are found on the unrolled wall, their corners on the circle")
        notes += arc_notes
    if len(rings) > len(parts):
        notes.append("the room outline falls apart into several pieces; each is modelled")
    used = {ln.snapped_deg for ln in lines}
    R = np.array([[np.cos(rotation), -np.sin(rotation)], [np.sin(rotation), np.cos(rotation)]])
    vp = np.column_stack([(np.asarray(solid.vertices)[:, :2] - pivot[:2]) @ R.T, np.asarray(solid.vertices)[:, 2]])
    lo, hi = vp.min(axis=0), vp.max(axis=0)
    stats = {
        "method": "anyangle",
        # (the bounding box in the frame turned by ``rotation``, about ``pivot``, as the Manhattan stats)
        "extent_pose": {"lo": lo.tolist(), "hi": hi.tolist(), "size": (hi - lo).tolist()},
        "points": {"input": int(len(xyz))},
        "rotation_deg": float(np.rad2deg(rotation)),
        "anyangle": {
            "directions_deg": [round(float(d), 4) for d in st.directions_deg],
            "direction_shares": [round(float(s), 4) for s in st.shares],
            "walls": [{"normal_measured_deg": round(ln.measured_deg, 4), "normal_snapped_deg": round(ln.snapped_deg, 4),
                       "offset_m": round(ln.offset, 4), "support": ln.support} for ln in lines],
            "distinct_angles": len(used),
            "parts": [{"ceiling_z": round(z, 4), "area_m2": round(float(g.area), 4)} for g, z in parts],
            "floor_z": round(float(st.floor), 4),
            "curved_walls": [arc_stats(a, faces) for a in arcs],
        },
        "openings": op_report,
        "volume_m3": float(solid.volume),
        "notes": notes,
        "timing": {"geometry": t_geom, "total": time.perf_counter() - t0},
    }
    return BuildingModel(solid=solid, cuboids=(), rotation=rotation, pivot=pivot, corners=corners,
                         wall_faces=faces, openings=openings, levels=lvls, wireframe=wire,
                         wireframe_kinds=kinds, offset=np.asarray(offset, float), crs=crs, parameters=p,
                         stats=stats, projections=())
