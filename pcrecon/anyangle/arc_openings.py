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

from dataclasses import dataclass, field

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


@dataclass(frozen=True, eq=False)
class ArcSightLines:
    """The seen-through test of one curved wall, in its unrolled frame.

    From near a circle's centre a scanner sees radial jambs edge-on: an opening of a
    convex curved wall often has too few reveal points, but what lies behind it was
    seen *through* it.  The sight line from a point's nearest station (local frame,
    as :func:`pcrecon.manhattan.openings.evidence.seen_through`) crosses the room-side
    circle at one point (the first crossing from the station); unrolled, that point
    lands in the hole.  ``share`` then counts the crossings in the candidate's cells
    exactly as the straight test does.

    sample : (m, 3) float64 local points (a sample of the scan), stations : (k, 3)
    """

    unrolling: Unrolling
    sample: np.ndarray
    stations: np.ndarray
    _done: dict = field(default_factory=dict, repr=False)  # depth -> crossings (one per wall)

    def crossings(self, depth: float) -> np.ndarray:
        """Unrolled (s, d, z) where the sight lines of the points more than ``depth`` behind
        the wall cross its room-side circle, (c, 3)."""
        if depth not in self._done:
            self._done[depth] = self._crossings(depth)
        return self._done[depth]

    def _crossings(self, depth: float) -> np.ndarray:
        u = self.unrolling
        P = self.sample[u.forward(self.sample)[:, 1] < -depth]
        if not len(P) or not len(self.stations):
            return np.zeros((0, 3))
        st = np.asarray(self.stations, np.float64)
        near = np.argmin(((P[:, None, :2] - st[None, :, :2]) ** 2).sum(axis=2), axis=1)
        S = st[near]
        D = P - S
        f = S[:, :2] - u.centre
        a = (D[:, :2] ** 2).sum(axis=1)
        b = 2.0 * (f * D[:, :2]).sum(axis=1)
        c = (f ** 2).sum(axis=1) - u.radius ** 2
        disc = b * b - 4 * a * c
        ok = (disc >= 0) & (a > 0)
        r = np.sqrt(np.where(ok, disc, 0.0))
        lo, hi = (-b - r) / (2 * np.where(ok, a, 1.0)), (-b + r) / (2 * np.where(ok, a, 1.0))
        lam = np.where(lo > 0, lo, hi)  # (the first crossing beyond the station)
        ok &= (lam > 0) & (lam < 1)
        X = S[ok] + lam[ok, None] * D[ok]
        return u.forward(X)

    def share(self, o, u, v, n, rect: tuple, depth: float):
        """``(share of the rect's cells the crossings hit, (a, b) the rect's span along u)``, as
        :meth:`pcrecon.manhattan.openings.evidence.SightLines.share` (plane frame ``o, u, v``)."""
        from pcrecon.manhattan.openings import evidence as ev

        r0, r1 = rect[0], rect[1]
        s0, s1 = rect[0] + ev.SEEN_THROUGH_INSET, rect[1] - ev.SEEN_THROUGH_INSET
        t0, t1 = rect[2] + ev.SEEN_THROUGH_INSET, rect[3] - ev.SEEN_THROUGH_INSET
        if s1 - s0 < ev.SEEN_THROUGH_CELL or t1 - t0 < ev.SEEN_THROUGH_CELL:
            return 0.0, (r0, r1)
        X = self.crossings(depth) - np.asarray(o, np.float64)
        sc, tc = X @ np.asarray(u, np.float64), X @ np.asarray(v, np.float64)
        ns_, nt_ = int((s1 - s0) / ev.SEEN_THROUGH_CELL), int((t1 - t0) / ev.SEEN_THROUGH_CELL)
        m = (sc > s0) & (sc < s1) & (tc > t0) & (tc < t1)
        i = np.minimum(((sc[m] - s0) / ev.SEEN_THROUGH_CELL).astype(np.int64), ns_ - 1)
        j = np.minimum(((tc[m] - t0) / ev.SEEN_THROUGH_CELL).astype(np.int64), nt_ - 1)
        hit = np.zeros(ns_ * nt_, bool)
        hit[i * nt_ + j] = True
        # (the span is the rectangle's own: a crossing is only as good as its station, and an
        # estimated one is ~10 cm off, which would move the jambs by as much; the sides stay
        # the surface edges the detector measured)
        return float(hit.mean()), (r0, r1)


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


#: a region of a curved wall that is not rectangular (a hole merged with an occlusion shadow)
#: is noted as a hole when this many sight lines cross it (the seen-through test's own count
#: for locating a hole, evidence.SEEN_THROUGH_MIN_POINTS, times ten: a region of a metre or more)
MERGED_CROSSINGS = 300


def _undecided(k: int, candidates, params, through, plane) -> list:
    """Notes for the holes of a curved wall the detector left out: door- or window-shaped ones
    taken for occlusion shadows when no seen-through test could be made (from near its
    circle's centre a scanner sees radial jambs edge-on, so a real opening may lack the
    reveal evidence a straight wall's has), and regions that are not rectangular but seen
    through (a hole merged with a shadow)."""
    from pcrecon.manhattan.openings.params import OpeningParams

    op = OpeningParams.coerce(params)
    out = []
    for c in candidates:
        big = c.s[1] - c.s[0] >= op.min_width and c.t[1] - c.t[0] >= op.min_height  # (else no opening anyway)
        where = f"{c.s[1] - c.s[0]:.2f} x {c.t[1] - c.t[0]:.2f} m (at {c.s[0]:.2f}-{c.s[1]:.2f} m along the unrolled wall)"
        if (big and not c.accepted and c.kind is not None and c.reason.startswith("occlusion shadow")
                and through is None):  # (with stations, no sight line crossing it: a shadow)
            out.append(f"curved wall {k}: a {c.kind}-shaped hole {where} is not modelled: its reveals were "
                       "not seen and the stations are unknown (no seen-through test); it may be an opening "
                       "or a shadow")
        elif big and not c.accepted and c.reason.startswith("not rectangular") and through is not None:
            X = through.crossings(float(op.max_wall_thickness)) - plane[0]
            sc, tc = X @ plane[1], X @ plane[2]
            n = int(((sc > c.s[0]) & (sc < c.s[1]) & (tc > c.t[0]) & (tc < c.t[1])).sum())
            if n >= MERGED_CROSSINGS:
                out.append(f"curved wall {k}: a region {where} is seen through ({n} sight lines) but is not "
                           "rectangular (a hole merged with an occlusion shadow): not modelled")
    return out


def detect_arc_openings(xyz: np.ndarray, arcs, faces: tuple, on_arc_face, levels: tuple, params: dict,
                        p: dict, stations: np.ndarray | None = None) -> tuple[tuple, list, list]:
    """(openings, their report entries, notes) of every curved wall in ``arcs`` (local frame).

    ``on_arc_face(face, arc)`` tells the facets of a circle; ``params`` are the
    detector's, ``p`` the build's resolved parameters (for the reveal gap);
    ``stations`` (k, 3) local, known or estimated: the seen-through test of
    :class:`ArcSightLines` (None: reveals only).
    """
    from pcrecon.manhattan.openings.evidence import SEEN_THROUGH_SAMPLE
    from pcrecon.manhattan.openings.frame import face_frame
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
        through = None
        if stations is not None and len(stations):
            step = max(1, int(np.ceil(len(xyz) / SEEN_THROUGH_SAMPLE)))
            through = ArcSightLines(u, xyz[::step], np.asarray(stations, np.float64).reshape(-1, 3))
        res = detect_openings_detailed(q, tuple(flat), levels, params, sight_lines=through)
        found = res.openings
        fu, fv, _, fo = face_frame(flat[0])  # (the detector's plane frame: the group's first face)
        notes += _undecided(k, res.candidates, params, through, (fo, fu, fv))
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
