"""Doors and windows in curved walls: the wall unrolled onto a plane (issue 19).

The opening detector (:func:`pcrecon.manhattan.openings.detect_openings`) works in
the frame of a plane face: ``s`` along it, ``t`` up, ``d`` into the room.  A
curved wall (a circle of :func:`pcrecon.anyangle.curved.find_arcs`, modelled by
plane facets) is a plane once unrolled: ``s`` the arc length on the room-side
circle, ``d`` the radial distance into the room, ``t`` = z.  Its facets become
rectangles on that plane (one wall plane for the detector), the scan points near
the circle are mapped the same way, and the detector runs unchanged: radial jambs
(as a round wall has them) are planes across the unrolled wall, so reveals and
sides are found as in a straight one.  The openings found are mapped back with
their corners on the circle at the jambs' angles (the chord rectangle:
:class:`pcrecon.model.Opening`), and their reveal depths measured in the unrolled
frame (:func:`pcrecon.manhattan.stages.opening_stats`), where they are exact.
A door- or window-shaped hole left out for want of reveal evidence is named in the
notes (a scanner near the circle's centre sees radial jambs edge-on: the method
cannot tell such a hole from an occlusion shadow, and says so).

Thresholds (name: value, reason):

``BAND`` 1.0 m
    points this far from the circle on either side are unrolled: the detector's
    buffer in front of the wall (0.2 m) and its reveals behind (``max_wall_thickness``
    0.6 m), with room to spare.
``END_MARGIN`` 0.5 m
    of arc beyond the facets' ends that is unrolled too (the corners' neighbourhood).
``MAX_SPAN_DEG`` 300
    a curved wall going further round is not unrolled (the angle would be ambiguous
    near its ends): its openings are not looked for, and the notes say so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.model import Opening, WallFace

BAND = 1.0
END_MARGIN = 0.5
MAX_SPAN_DEG = 300.0


@dataclass(frozen=True)
class Unrolling:
    """The map of one curved wall onto a plane: ``s = R * (angle - ref)``, ``d`` into the room, z."""

    centre: np.ndarray
    radius: float
    ref: float
    room_inside: bool

    def forward(self, p: np.ndarray) -> np.ndarray:
        """Local points (n, 3) -> unrolled (s, d, z)."""
        p = np.asarray(p, np.float64).reshape(-1, 3)
        q = p[:, :2] - self.centre
        rho = np.linalg.norm(q, axis=1)
        rel = (np.arctan2(q[:, 1], q[:, 0]) - self.ref + np.pi) % (2 * np.pi) - np.pi
        d = self.radius - rho if self.room_inside else rho - self.radius
        return np.column_stack([self.radius * rel, d, p[:, 2]])

    def back(self, q: np.ndarray) -> np.ndarray:
        """Unrolled (s, d, z) (n, 3) -> local points."""
        q = np.asarray(q, np.float64).reshape(-1, 3)
        ang = self.ref + q[:, 0] / self.radius
        rho = self.radius - q[:, 1] if self.room_inside else self.radius + q[:, 1]
        return np.column_stack([self.centre[0] + rho * np.cos(ang), self.centre[1] + rho * np.sin(ang), q[:, 2]])


def unrolling(centre, radius: float, facets: list) -> Unrolling | None:
    """The unrolling of a circle from its facets (WallFace), or None when they go round too far."""
    c = np.asarray(centre, np.float64)
    mids = np.array([np.asarray(f.corners)[:2, :2].mean(axis=0) for f in facets]) - c
    nrm = np.array([np.asarray(f.normal)[:2] for f in facets])
    inside = bool(np.einsum("ij,ij->i", -mids, nrm).sum() > 0)  # (the normals point at the centre)
    ang = np.arctan2(mids[:, 1], mids[:, 0])
    ref = float(np.arctan2(np.sin(ang).sum(), np.cos(ang).sum()))
    u = Unrolling(c, float(radius), ref, inside)
    ends = np.vstack([np.asarray(f.corners)[:2] for f in facets])
    s = u.forward(ends)[:, 0]
    if np.rad2deg((s.max() - s.min()) / radius) > MAX_SPAN_DEG:
        return None
    return u


def _flat_face(u: Unrolling, f: WallFace) -> WallFace:
    """The facet ``f`` as a rectangle on the unrolled plane d = 0, normal +d (into the room)."""
    c = np.asarray(f.corners, np.float64)
    s = u.forward(c)[:, 0]
    s0, s1 = float(s[:2].min()), float(s[:2].max())
    zb, zt = float(c[:, 2].min()), float(c[:, 2].max())
    # the corner order keeps the face's handedness: (c1 - c0) x normal has the same sign as
    # the unrolled (s1 - s0, 0) x (0, 1), whichever way the map runs
    e, n = (c[1] - c[0])[:2], np.asarray(f.normal, np.float64)[:2]
    xs = (s0, s1) if e[0] * n[1] - e[1] * n[0] > 0 else (s1, s0)
    return WallFace(f.id, np.array([[xs[0], 0, zb], [xs[1], 0, zb], [xs[1], 0, zt], [xs[0], 0, zt]]),
                    np.array([0.0, 1.0, 0.0]))


def _undecided(k: int, candidates, params) -> list:
    """Notes for the door- or window-shaped holes of a curved wall the detector left out as
    occlusion shadows: from near its circle's centre a scanner sees radial jambs edge-on, so a
    real opening there may lack the reveal evidence a straight wall's has."""
    from pcrecon.manhattan.openings.params import OpeningParams

    op = OpeningParams.coerce(params)
    out = []
    for c in candidates:
        big = c.s[1] - c.s[0] >= op.min_width and c.t[1] - c.t[0] >= op.min_height  # (else no opening anyway)
        if big and not c.accepted and c.kind is not None and c.reason.startswith("occlusion shadow"):
            out.append(f"curved wall {k}: a {c.kind}-shaped hole {c.s[1] - c.s[0]:.2f} x {c.t[1] - c.t[0]:.2f} m "
                       f"(at {c.s[0]:.2f}-{c.s[1]:.2f} m along the unrolled wall) is not modelled: its reveals "
                       "were not seen (radial jambs seen edge-on from near the circle's centre); it may be an "
                       "opening or a shadow")
    return out


def detect_arc_openings(xyz: np.ndarray, arcs, faces: tuple, on_arc_face, levels: tuple, params: dict,
                        p: dict) -> tuple[tuple, list, list]:
    """(openings, their report entries, notes) of every curved wall in ``arcs`` (local frame).

    ``on_arc_face(face, arc)`` tells the facets of a circle; ``params`` are the
    detector's, ``p`` the build's resolved parameters (for the reveal gap).
    """
    from pcrecon.manhattan.openings.pipeline import detect_openings_detailed
    from pcrecon.manhattan.stages import opening_stats

    xyz = np.asarray(xyz, np.float64)
    out, report, notes = [], [], []
    for k, a in enumerate(arcs):
        facets = [f for f in faces if on_arc_face(f, a)]
        if not facets:
            continue
        u = unrolling(a.centre, a.radius, facets)
        if u is None:
            notes.append(f"curved wall {k} goes round more than {MAX_SPAN_DEG:.0f} degrees: its openings are "
                         "not looked for")
            continue
        flat = [_flat_face(u, f) for f in facets]
        s = np.array([np.asarray(f.corners)[:, 0] for f in flat])
        rho = np.linalg.norm(xyz[:, :2] - u.centre, axis=1)
        near = np.flatnonzero(np.abs(rho - u.radius) < BAND)
        q = u.forward(xyz[near])
        q = q[(q[:, 0] > s.min() - END_MARGIN) & (q[:, 0] < s.max() + END_MARGIN)]
        res = detect_openings_detailed(q, tuple(flat), levels, params)
        found = res.openings
        notes += _undecided(k, res.candidates, params)
        if not found:
            continue
        cols = (q[:, 0], q[:, 1], q[:, 2])
        stats = opening_stats(found, flat, cols, p)
        for o, st in zip(found, stats):
            c = np.asarray(o.corners, np.float64).copy()
            c[:, 1] = 0.0  # (on the room-side circle)
            back = u.back(c)
            out.append(Opening(o.kind, o.wall_id, back))
            st = dict(st, curved_wall=k, arc_length=st["width"],
                      width=round(float(np.linalg.norm(back[1, :2] - back[0, :2])), 4))
            report.append(st)
    return tuple(out), report, notes
