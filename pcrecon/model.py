"""Result dataclasses shared by the reconstruction stages and the exporters.

Exporters (``pcrecon.export``) read these objects only; they never recompute
geometry.  All coordinates are float64 metres in the *local* frame of the input
:class:`~pcrecon.cloud.PointCloud` (global = local + ``offset``), i.e. in the
scan's own orientation (the pose rotation has already been undone), levelled
when the scan was tilted (:attr:`BuildingModel.level_rotation`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

OpeningKind = Literal["door", "window"]


@dataclass(frozen=True, eq=False)
class Cuboid:
    """An axis-aligned box in the pose-normalised frame.

    Parameters
    ----------
    lo, hi : (3,) float64, metres
        Minimum and maximum corners in the pose-normalised frame.
    """

    lo: np.ndarray
    hi: np.ndarray

    @property
    def size(self) -> np.ndarray:
        return np.asarray(self.hi) - np.asarray(self.lo)

    @property
    def volume(self) -> float:
        return float(np.prod(self.size))


@dataclass(frozen=True, eq=False)
class Mesh:
    """A closed triangle mesh.

    Parameters
    ----------
    vertices : (v, 3) float64, metres
    faces : (f, 3) int64, counter-clockwise seen from outside
    """

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def volume(self) -> float:
        v = np.asarray(self.vertices)[np.asarray(self.faces)]
        return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


class _Rectangle:
    """Width (bottom edge) and height (left edge) of ``corners`` ordered bl, br, tr, tl."""

    corners: np.ndarray

    @property
    def width(self) -> float:
        c = np.asarray(self.corners)
        return float(np.linalg.norm(c[1] - c[0]))

    @property
    def height(self) -> float:
        c = np.asarray(self.corners)
        return float(np.linalg.norm(c[3] - c[0]))


@dataclass(frozen=True, eq=False)
class WallFace(_Rectangle):
    """One vertical planar face of the interior solid (the room side of a wall).

    Parameters
    ----------
    id : int
        Stable index, ordered deterministically.
    corners : (4, 3) float64, metres
        Rectangle corners, counter-clockwise seen from inside the room, starting at
        the bottom-left: bottom-left, bottom-right, top-right, top-left.
    normal : (3,) float64
        Unit normal pointing *into* the room (horizontal).
    """

    id: int
    corners: np.ndarray
    normal: np.ndarray



@dataclass(frozen=True, eq=False)
class Opening(_Rectangle):
    """A door or window found in a wall face.

    Parameters
    ----------
    kind : {"door", "window"}
    wall_id : int
        :attr:`WallFace.id` of the wall it pierces.
    corners : (4, 3) float64, metres
        Rectangle on the wall face plane, same ordering as :class:`WallFace`.
    """

    kind: OpeningKind
    wall_id: int
    corners: np.ndarray


    @property
    def sill(self) -> float:
        """z of the bottom edge, metres, local frame (subtract the wall's floor for the sill height)."""
        return float(np.asarray(self.corners)[:, 2].min())


@dataclass(frozen=True, eq=False)
class Level:
    """A horizontal surface of the interior: floor or ceiling at one elevation.

    Parameters
    ----------
    kind : {"floor", "ceiling"}
    elevation : float, metres (local z)
    polygons : tuple of (k, 3) float64 arrays
        Outline(s) of the surface at that elevation, counter-clockwise from above.
    """

    kind: Literal["floor", "ceiling"]
    elevation: float
    polygons: tuple


@dataclass(frozen=True, eq=False)
class BuildingModel:
    """Everything the Manhattan reconstruction found, ready for the exporters.

    Parameters
    ----------
    solid : Mesh
        The interior solid (local frame, scan orientation).
    cuboids : tuple of Cuboid
        Primitives in the pose-normalised frame (before rotation back).
    rotation : float, radians
        Angle about Z that took the scan into the pose-normalised frame.
    pivot : (3,) float64
        Point the rotation was about (local frame).
    corners : (c, 3) float64
        Corner vertices of the interior solid (where >= 3 faces meet).
    wall_faces, openings, levels : tuples of the dataclasses above
    wireframe : (e, 2, 3) float64
        Boundary edges of the solid and of the openings.
    wireframe_kinds : (e,) str
        "room", "door" or "window" per wireframe edge.
    offset : (3,) float64
        Global offset of the local frame (copied from the input cloud).
    crs : str or None
    parameters : dict
        Every parameter used (automatic ones with their chosen values).
    stats : dict
        Timings per stage (seconds) and point counts.
    projections : tuple of Projection
        The XY/YZ/XZ images and traced boundaries (pose-normalised frame), for plan.png.
    level_rotation : (3, 3) float64, default identity
        Levelling of a tilted scan (:mod:`pcrecon.manhattan.levelling`): every
        coordinate above (and ``pivot``, and the stations in ``stats``) is in the
        LEVELLED local frame ``p_lev = level_rotation @ (p - level_centre) +
        level_centre`` (walls vertical, levels horizontal, as the exporters need);
        the scan's local frame is ``p = level_rotation.T @ (p_lev - level_centre) +
        level_centre``.  Identity for a level scan (the levelled frame is the local one).
    level_centre : (3,) float64, default zeros
        Point the levelling rotates about (local frame).
    """

    solid: Mesh
    cuboids: tuple
    rotation: float
    pivot: np.ndarray
    corners: np.ndarray
    wall_faces: tuple
    openings: tuple
    levels: tuple
    wireframe: np.ndarray
    wireframe_kinds: np.ndarray
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    crs: str | None = None
    parameters: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    projections: tuple = ()
    level_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    level_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True, eq=False)
class Projection:
    """One coordinate-plane projection of the pose-normalised cloud, for plan.png.

    Parameters
    ----------
    plane : {"XY", "YZ", "XZ"}
    image : (h, w) bool
        Occupancy image; row 0 is the *lowest* second coordinate.
    origin : (2,) float64, metres
        Plane coordinates of the lower-left corner of pixel (0, 0).
    grid : float, metres
        Pixel size.
    boundary : (k, 2) float64
        Traced outer boundary (plane coordinates, metres).
    polygon : (m, 2) float64
        Final Manhattan polygon (corners from line intersections).
    """

    plane: str
    image: np.ndarray
    origin: np.ndarray
    grid: float
    boundary: np.ndarray
    polygon: np.ndarray
