"""Openings in curved walls in the IFC (issue 19): a void with radial jambs in the arc IfcWall.

An opening the any-angle method found in a curved wall
(:mod:`pcrecon.anyangle.arc_openings`) has its corners on the room face's circle:
the chord rectangle.  It goes to the curved wall's one IfcWall
(:mod:`pcrecon.export.ifc_arcs`); its IfcOpeningElement is placed on the chord
(origin at the chord's start on the room face, x along the chord, y into the
wall, z up) and its body is the ring sector between the jambs' radii, from
inside the room face to beyond the far face, extruded up over the opening's
height: the jambs radial as in the wall.  The door or window fills it at the
chord, like any other (:meth:`pcrecon.export.ifc.IfcWriter.filler_body`).
The opening's rectangle for the wall quantities (``cuts``) runs along the arc
from the wall's start.  It has no IfcRelSpaceBoundary hole (the facets of the
curved wall carry the space boundaries; an opening spans several of them).
"""

from __future__ import annotations

import numpy as np

from pcrecon.geometry.polygons import polygon_area

#: the void's plan sector reaches this far beyond both faces of the wall (metres), as
#: the straight openings' void does (``opening_margin`` of the writer) plus the chords'
#: deviation of its polygon (VOID_TOL)
VOID_TOL = 0.001


def _angle(p: np.ndarray, c: np.ndarray) -> float:
    return float(np.arctan2(p[1] - c[1], p[0] - c[0]))


def arc_cut(wp, corners: np.ndarray, margin: float) -> tuple[tuple, tuple] | None:
    """(cut, arc) of an opening with ``corners`` (4, 3, local frame) in the curved wall ``wp``.

    ``cut`` = (face id, u0, u1, z0, z1, area): u along the arc from the wall's start;
    ``arc`` = (origin (2,), x direction (2,), sector profile ((k, 2) in the chord frame),
    z0, height) in the wall's placement frame.  None when the corners do not lie on
    the wall's circle (within 1 cm).
    """
    from pcrecon.anyangle.curved import arc_points

    centre, radius, axis = np.asarray(wp.arc[0], float), float(wp.arc[1]), np.asarray(wp.arc[2], float)
    uvw = wp.to_wall(np.asarray(corners, float))
    p0, p1 = uvw[0, :2], uvw[1, :2]
    if max(abs(np.linalg.norm(p - centre) - radius) for p in (p0, p1)) > 0.01:
        return None
    from shapely.geometry import Point, Polygon

    t = float(wp.thickness)
    mid = 0.5 * (p0 + p1)
    radial = (mid - centre) / np.linalg.norm(mid - centre)
    # which side of the circle the wall stands on: its body holds the point half a thickness
    # beyond the circle (the room inside it) or before it (the room outside)
    body = Polygon(np.asarray(wp.profile, float))
    room_inside = body.contains(Point(*(centre + (radius + 0.5 * t) * radial)))
    into = radial if room_inside else -radial
    w = float(np.linalg.norm(p1 - p0))
    x = (p1 - p0) / w
    if float(np.array([-x[1], x[0]]) @ into) < 0:  # (the chord frame's y, z x x, into the wall)
        p0, p1, x = p1, p0, -x
    y = np.array([-x[1], x[0]])
    lo, hi = (radius - margin, radius + t + margin) if room_inside else (radius - t - margin, radius + margin)
    a0, a1 = _angle(p0, centre), _angle(p1, centre)
    da = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
    b0, b1 = (a0, a0 + da) if da > 0 else (a0 + da, a0)
    outer = arc_points(centre, hi, b0, b1, VOID_TOL, inscribed=True)
    inner = arc_points(centre, lo, b0, b1, VOID_TOL, inscribed=True)[::-1]
    ring = np.vstack([outer, inner])
    prof = np.column_stack([(ring - p0) @ x, (ring - p0) @ y])
    if polygon_area(prof) < 0:
        prof = prof[::-1]  # (counter-clockwise in the chord frame)
    z0, z1 = float(uvw[:, 2].min()), float(uvw[:, 2].max())
    s_start = abs((_angle(p0, centre) - _angle(axis[0], centre) + np.pi) % (2 * np.pi) - np.pi) * radius
    s_end = abs((_angle(p1, centre) - _angle(axis[0], centre) + np.pi) % (2 * np.pi) - np.pi) * radius
    u0, u1 = min(s_start, s_end), max(s_start, s_end)
    cut = (wp.face_id, u0, u1, z0, z1, w * (z1 - z0))
    return cut, (tuple(p0), tuple(x), tuple(map(tuple, prof)), z0, z1 - z0)


def arc_void(writer, op, wall, arc: tuple, wall_height: float, margin: float):
    """Place ``op`` on its chord in ``wall`` and give it the sector body (see the module doc)."""
    origin, x, prof, z0, h = arc
    writer.place(op, wall.ObjectPlacement, (origin[0], origin[1], z0), (0.0, 0.0, 1.0), (x[0], x[1], 0.0))
    eb = margin if z0 <= 1e-3 else 0.0
    et = margin if z0 + h >= wall_height - 1e-3 else 0.0
    pos = writer.axis3((0.0, 0.0, -eb))
    rep = writer.body([writer.extrude(writer.profile([tuple(p) for p in prof]), h + eb + et, pos)])
    return rep
