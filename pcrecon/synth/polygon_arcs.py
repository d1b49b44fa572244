"""Openings in the curved walls of the polygon rooms (issue 19: doors and windows in curved walls).

An :class:`ArcOpening` is cut through a curved wall (a vertical cylinder of the
room's outline, :attr:`pcrecon.synth.polygon.PolygonSpec.arcs`) between two angles
about its centre: its jambs are *radial* (as a mason sets them in a round wall),
so its reveals are planes through the cylinder's axis.  It speaks the duck type
of :class:`~pcrecon.synth.polygon.PolyOpening` that the scene and the truth use
(``kind``, ``s0``, ``width``, ``z0``, ``z1``, :meth:`frame`, :meth:`corners`) and
adds its own cut (:meth:`cut`), its test for reveal probes (:meth:`in_cut`) and
its pane (:meth:`glass_mesh`).

The truth of such an opening is its chord rectangle: the corners on the circle
at the jambs' angles (bottom-left first, counter-clockwise seen from inside),
``width`` the chord between them (what :class:`pcrecon.model.Opening` measures).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter

#: the cut reaches this far beyond the wall on both sides (metres): through any wall
#: of the generator (0.2 m) with room to spare, never into a wall across the room
CUT_MARGIN = 0.1
#: chords of the cut's curved sides within this of their circles (metres): they lie
#: CUT_MARGIN off the wall, so a coarse polygon does
CUT_TOL = 0.005


@dataclass(frozen=True)
class ArcOpening:
    """A rectangular (in the unrolled wall) opening through a curved wall, radial jambs.

    Parameters
    ----------
    kind : {"door", "window"}
    centre : (2,) tuple, radius : float (metres): the wall's room-side circle
    a0, a1 : float, radians, a0 < a1: the jambs' angles about the centre
    z0, z1 : float, metres (absolute z)
    room_inside : bool, the room lies inside the circle (a convex wall seen from inside)
    thickness : float, metres, the wall's
    """

    kind: str
    centre: tuple
    radius: float
    a0: float
    a1: float
    z0: float
    z1: float
    room_inside: bool = True
    thickness: float = 0.2

    def __post_init__(self) -> None:
        if self.kind not in ("door", "window"):
            raise InvalidParameter(f"opening kind must be 'door' or 'window', got {self.kind!r}")
        if not (0 < self.a1 - self.a0 < np.pi and self.z0 < self.z1 and self.radius > self.thickness + CUT_MARGIN):
            raise InvalidParameter(f"arc opening needs 0 < a1 - a0 < pi, z0 < z1 and a radius beyond the wall: {self}")

    s0 = 0.0  # (the duck type of PolyOpening: the opening starts at its frame's origin)

    @property
    def width(self) -> float:
        """Chord between the jambs on the room-side circle (metres)."""
        return float(2.0 * self.radius * np.sin(0.5 * (self.a1 - self.a0)))

    def _ends(self) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(self.centre, float)
        p = [c + self.radius * np.array([np.cos(a), np.sin(a)]) for a in (self.a0, self.a1)]
        # (the room's counter-clockwise outline runs along a circle it lies inside
        # counter-clockwise about the centre, along one it lies outside clockwise)
        return (p[0], p[1]) if self.room_inside else (p[1], p[0])

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Chord start (2,), unit direction u (2,) along it and the inward normal n (2,)."""
        a, b = self._ends()
        u = (b - a) / np.linalg.norm(b - a)
        return a, u, np.array([-u[1], u[0]])

    def corners(self) -> np.ndarray:
        """(4, 3) chord rectangle, bottom-left first, counter-clockwise seen from inside."""
        p0, p1 = self._ends()
        return np.array([[*p0, self.z0], [*p1, self.z0], [*p1, self.z1], [*p0, self.z1]])

    def _band(self) -> tuple[float, float]:
        r, t = self.radius, self.thickness
        return (r - CUT_MARGIN, r + t + CUT_MARGIN) if self.room_inside else (r - t - CUT_MARGIN, r + CUT_MARGIN)

    def cut(self, depth_out: float = 0.0, depth_in: float = 0.0):
        """The manifold3d solid removed from the shell: the ring sector between the jambs.

        (``depth_out``/``depth_in`` of PolyOpening's cut are not needed: the sector
        reaches CUT_MARGIN beyond both faces of the wall.)
        """
        from pcrecon.anyangle.curved import arc_points
        from pcrecon.anyangle.solid import prism

        lo, hi = self._band()
        # counter-clockwise: the outer arc from a0 to a1, the inner one back (both CUT_MARGIN
        # off the wall, so their chords' few mm do not matter)
        outer = arc_points(self.centre, hi, self.a0, self.a1, CUT_TOL, inscribed=True)
        inner = arc_points(self.centre, lo, self.a0, self.a1, CUT_TOL, inscribed=True)[::-1]
        return prism(np.vstack([outer, inner]), self.z0, self.z1)

    def in_cut(self, p: np.ndarray) -> np.ndarray:
        """Whether points (n, 3) lie in the cut (reveal probes)."""
        c = np.asarray(self.centre, float)
        d = np.asarray(p, float)[:, :2] - c
        rho = np.linalg.norm(d, axis=1)
        ang = (np.arctan2(d[:, 1], d[:, 0]) - self.a0) % (2 * np.pi)
        lo, hi = self._band()
        return ((ang > 0) & (ang < self.a1 - self.a0) & (rho > lo) & (rho < hi)
                & (p[:, 2] > self.z0) & (p[:, 2] < self.z1))

    def glass_mesh(self, recess: float) -> tuple[np.ndarray, np.ndarray]:
        """The pane ``recess`` behind the room face: quads along the arc (vertices, triangles)."""
        from pcrecon.anyangle.curved import arc_points

        r = self.radius + (recess if self.room_inside else -recess)
        xy = arc_points(self.centre, r, self.a0, self.a1, 0.001, inscribed=True)
        k = len(xy)
        v = np.vstack([np.column_stack([xy, np.full(k, self.z0)]), np.column_stack([xy, np.full(k, self.z1)])])
        i = np.arange(k - 1)
        t = np.vstack([np.column_stack([i, i + 1, k + i + 1]), np.column_stack([i, k + i + 1, k + i])])
        return v, t


def arc_opening(kind: str, centre, radius: float, mid: float, width: float, z0: float, z1: float,
                room_inside: bool = True, thickness: float = 0.2) -> ArcOpening:
    """An opening of chord ``width`` centred on angle ``mid`` (radians) of the circle."""
    half = float(np.arcsin(0.5 * width / radius))
    return ArcOpening(kind, tuple(map(float, centre)), float(radius), mid - half, mid + half, float(z0), float(z1),
                      room_inside, thickness)


def curved_open(seed: int = 0, **kw):
    """:func:`pcrecon.synth.polygon.curved` with a window and a door in its bulge."""
    from pcrecon.synth.polygon import curved

    return curved(seed, arc_openings=True, **kw)


def curved_in_open(seed: int = 0, **kw):
    """:func:`pcrecon.synth.polygon.curved_in` with a door and a window in its curved wall."""
    from pcrecon.synth.polygon import curved_in

    return curved_in(seed, arc_openings=True, **kw)


#: the curved rooms with openings in their curved walls (issue 19: openings in curved walls)
ARC_OPENING_SCENES = {"curved_open": curved_open, "curved_in_open": curved_in_open}
