"""What a Manhattan scene is made of, in its room frame: interior boxes, openings, clutter.

:class:`ManhattanSpec` (the interior = union of axis-aligned boxes, wall and slab
thickness, neighbour rooms), :class:`OpeningSpec` (made with :func:`door` / :func:`window`),
:class:`ClutterSpec`, and the geometry of openings the scene and its truth share (their
centres, the boxes cut through the walls).  :mod:`pcrecon.synth.scenes` builds scenes of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True)
class OpeningSpec:
    """A rectangular opening cut through a wall, in the room frame.

    Parameters
    ----------
    kind : {"door", "window"}
    axis : {0, 1}
        The wall plane is ``x = coord`` (axis 0) or ``y = coord`` (axis 1); it must be
        the room-side face of a wall of the interior.
    coord : float, metres
    u0, u1 : float, metres
        Extent along the other horizontal axis (y for axis 0, x for axis 1).
    z0, z1 : float, metres
        Bottom and top (absolute z in the room frame); a door's z0 is the floor.
    closed : bool
        A closed door: the hole is filled by a door leaf (not an opening in the ground truth).
    name : str
    """

    kind: str
    axis: int
    coord: float
    u0: float
    u1: float
    z0: float
    z1: float
    closed: bool = False
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("door", "window"):
            raise InvalidParameter(f"opening kind must be 'door' or 'window', got {self.kind!r}")
        if self.axis not in (0, 1):
            raise InvalidParameter(f"opening axis must be 0 (wall x=const) or 1 (wall y=const), got {self.axis}")
        if not (self.u0 < self.u1 and self.z0 < self.z1):
            raise InvalidParameter(f"opening needs u0 < u1 and z0 < z1, got {self}")
        if self.closed and self.kind != "door":
            raise InvalidParameter("only doors can be closed")

    @property
    def width(self) -> float:
        return self.u1 - self.u0

    @property
    def height(self) -> float:
        return self.z1 - self.z0


def door(axis: int, coord: float, u0: float, width: float = 0.9, height: float = 2.1,
         floor: float = 0.0, closed: bool = False, name: str = "") -> OpeningSpec:
    """A door in wall ``axis``/``coord`` from ``u0`` to ``u0 + width``, standing on ``floor``."""
    return OpeningSpec("door", axis, coord, u0, u0 + width, floor, floor + height, closed, name)


def window(axis: int, coord: float, u0: float, width: float = 1.2, sill: float = 0.9,
           height: float = 1.2, floor: float = 0.0, name: str = "") -> OpeningSpec:
    """A window in wall ``axis``/``coord``, ``sill`` metres above ``floor``."""
    return OpeningSpec("window", axis, coord, u0, u0 + width, floor + sill, floor + sill + height, False, name)


@dataclass(frozen=True)
class ClutterSpec:
    """A piece of furniture: one or more boxes, one scene object.

    Parameters
    ----------
    kind : str
        "desk", "cabinet", "partition", ...
    boxes : tuple of ((3,), (3,)) lo/hi corners, room frame
    rgb : (3,) colour
    """

    kind: str
    boxes: tuple
    rgb: tuple = (0.55, 0.45, 0.35)


@dataclass(frozen=True)
class ManhattanSpec:
    """Definition of a Manhattan interior in the room frame.

    Parameters
    ----------
    boxes : tuple of ((3,), (3,))
        Interior = union of these boxes (lo, hi), metres.
    openings : tuple of OpeningSpec
        Including closed doors (``closed=True``).
    clutter : tuple of ClutterSpec
    wall_thickness, slab_thickness : float, metres
    neighbours : tuple of ((3,), (3,))
        Interiors of adjacent rooms (not part of the interior), seen through the
        openings; each must touch the outer face of the shell, never overlap it.
    """

    boxes: tuple
    openings: tuple = ()
    clutter: tuple = ()
    wall_thickness: float = 0.2
    slab_thickness: float = 0.25
    neighbours: tuple = ()

    def __post_init__(self) -> None:
        bx = tuple((tuple(float(c) for c in lo), tuple(float(c) for c in hi)) for lo, hi in self.boxes)
        if not bx:
            raise InvalidParameter("a Manhattan spec needs at least one interior box")
        for lo, hi in bx:
            if not all(a < b for a, b in zip(lo, hi)):
                raise InvalidParameter(f"interior box must have lo < hi on every axis, got {lo}, {hi}")
        object.__setattr__(self, "boxes", bx)
        nb = tuple((tuple(float(c) for c in lo), tuple(float(c) for c in hi)) for lo, hi in self.neighbours)
        grow = np.array([self.wall_thickness, self.wall_thickness, self.slab_thickness])
        for lo, hi in nb:
            for blo, bhi in bx:
                if np.all(np.asarray(lo) < np.asarray(bhi) + grow - 1e-9) and \
                        np.all(np.asarray(hi) > np.asarray(blo) - grow + 1e-9):
                    raise InvalidParameter(
                        f"neighbour room {lo}..{hi} overlaps the shell around interior box {blo}..{bhi}; "
                        "it must start at the outer face of the wall (wall thickness away from the interior)"
                    )
        object.__setattr__(self, "neighbours", nb)
        object.__setattr__(self, "openings", tuple(self.openings))
        object.__setattr__(self, "clutter", tuple(self.clutter))

    def box_array(self) -> np.ndarray:
        """Interior boxes as (b, 2, 3) float64."""
        return np.asarray(self.boxes, dtype=np.float64)

    def inside(self, p: np.ndarray, eps: float = 0.0) -> np.ndarray:
        """Whether points (..., 3) are inside the interior (closed boxes grown by ``eps``)."""
        return inside_boxes(self.box_array(), p, eps)

    def inward_sign(self, o: OpeningSpec) -> int:
        """+1 if the room is on the +axis side of the opening's wall plane, -1 if on the - side."""
        c = _opening_centre(o)
        e = np.zeros(3)
        e[o.axis] = 0.02
        a, b = bool(self.inside(c + e)), bool(self.inside(c - e))
        if a == b:
            raise InvalidParameter(
                f"opening {o.name or o} does not lie on a wall of the interior "
                f"(room on {'both sides' if a else 'neither side'} of plane axis {o.axis} = {o.coord})"
            )
        return 1 if a else -1

    def floor_below(self, p: np.ndarray) -> float:
        """Elevation of the interior floor below a point (room frame)."""
        bx = self.box_array()
        ok = (bx[:, 0, 0] <= p[0] + 1e-9) & (p[0] - 1e-9 <= bx[:, 1, 0]) & \
             (bx[:, 0, 1] <= p[1] + 1e-9) & (p[1] - 1e-9 <= bx[:, 1, 1]) & (bx[:, 0, 2] <= p[2] + 1e-9)
        if not ok.any():
            raise InvalidParameter(f"no interior floor below point {p}")
        return float(bx[ok, 0, 2].max())


def inside_boxes(boxes: np.ndarray, p: np.ndarray, eps: float = 0.0) -> np.ndarray:
    """Whether points (..., 3) lie in the union of boxes (b, 2, 3) grown by ``eps``."""
    p = np.asarray(p, dtype=np.float64)
    flat = p.reshape(-1, 3)
    out = np.zeros(len(flat), dtype=bool)
    for lo, hi in boxes:
        out |= np.all((flat >= lo - eps) & (flat <= hi + eps), axis=1)
    return out.reshape(p.shape[:-1])


def _opening_centre(o: OpeningSpec) -> np.ndarray:
    c = np.zeros(3)
    c[o.axis] = o.coord
    c[1 - o.axis] = 0.5 * (o.u0 + o.u1)
    c[2] = 0.5 * (o.z0 + o.z1)
    return c


def _opening_box(o: OpeningSpec, sign: int, depth_out: float, depth_in: float,
                 shrink: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Box spanning the opening rectangle from ``depth_in`` inside to ``depth_out`` outside the wall face."""
    lo, hi = np.zeros(3), np.zeros(3)
    a, u = o.axis, 1 - o.axis
    ends = sorted([o.coord + sign * depth_in, o.coord - sign * depth_out])
    lo[a], hi[a] = ends
    lo[u], hi[u] = o.u0 + shrink, o.u1 - shrink
    lo[2], hi[2] = o.z0 + shrink, o.z1 - shrink
    return lo, hi


def cut_boxes(spec: ManhattanSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    """The boxes subtracted from the shell for the openings (through the wall, a bit beyond)."""
    return [_opening_box(o, spec.inward_sign(o), spec.wall_thickness + 0.05, 0.05) for o in spec.openings]
