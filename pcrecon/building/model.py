"""Result dataclasses of a whole-building reconstruction (storeys, rooms, shared walls).

:class:`Building` is what ``build`` returns when a scan holds more than one
room or storey; a single-room scan still gives a :class:`pcrecon.model.BuildingModel`.
Exporters read these objects only.

Frames and units: float64 metres in the *local* frame of the input
:class:`~pcrecon.cloud.PointCloud` (global = local + ``offset``), z up, in the
scan's own orientation.  Plan geometry is 2D (x, y); nothing here assumes
walls along the axes (walls at any angle are described by their axis segment).
Room, wall, opening and slab ids are stable indices: ordered by storey, then by
a deterministic key of their geometry, so the same input gives the same ids.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pcrecon.geometry.polygons import polygon_area
from pcrecon.model import BuildingModel

#: id used in :attr:`Wall.rooms` / :attr:`BuildingOpening.rooms` for the outside
OUTSIDE = -1

Observed = Literal["full", "partial"]
ThicknessSource = Literal["two faces", "reveals", "partitions", "default"]


@dataclass(frozen=True, eq=False)
class Storey:
    """One building storey.

    Parameters
    ----------
    index : int
        0 for the lowest storey scanned, counting up.
    name : str
        Schedule name ("00", "01", ...), as :func:`pcrecon.export.ifc.storey_name`.
    elevation : float, metres (local z)
        Finished floor level of the storey (its main floor).
    height : float, metres
        Floor to floor (to the storey above), or floor to highest ceiling for the top storey.
    rooms : tuple of int
        :attr:`Room.id` of its rooms.
    """

    index: int
    name: str
    elevation: float
    height: float
    rooms: tuple


@dataclass(frozen=True, eq=False)
class Room:
    """One room (a corridor is a room) of one storey.

    Parameters
    ----------
    id : int
    name : str
        "<storey>.<nn>", e.g. "00.03".
    storey : int
        :attr:`Storey.index`.
    footprint : (k, 2) float64, metres
        Interior outline (the room side of its walls) at floor level,
        counter-clockwise from above, no repeated closing vertex.  Any angles.
    floor, ceiling : float, metres (local z)
        Main floor level and highest ceiling level.
    model : BuildingModel or None
        The room's own seed-001 reconstruction (cuboid union, several ceiling
        heights, openings), local frame; None when the room was only seen
        through a doorway and could not be reconstructed.
    stations : (s, 3) float64
        Scanner stations inside the room (local frame); may be empty.
    observed : {"full", "partial"}
        "partial": no station inside, modelled only as far as it was seen.
    pushed : tuple of int
        Ids of the model's wall faces placed where the room was pushed out to its free-space
        region (:func:`pcrecon.building.room_extent.extend_room`), not fitted by the room's own
        method: such a face may be the far face of a partition or the region's edge, so the
        walls stage does not take it for the room side of a wall when it meets another room's face.
    """

    id: int
    name: str
    storey: int
    footprint: np.ndarray
    floor: float
    ceiling: float
    model: BuildingModel | None
    stations: np.ndarray
    observed: Observed = "full"
    pushed: tuple = ()

    @property
    def area(self) -> float:
        return abs(polygon_area(self.footprint))

    @property
    def height(self) -> float:
        return float(self.ceiling - self.floor)

    @property
    def volume(self) -> float:
        """Room volume (m^3): the reconstructed solid's when known, else area x height."""
        if self.model is not None:
            return abs(self.model.solid.volume)
        return self.area * self.height


@dataclass(frozen=True, eq=False)
class Wall:
    """One wall as a building element: a straight run between two spaces or a space and the outside.

    Parameters
    ----------
    id : int
    storey : int
    axis : (2, 2) float64, metres
        Start and end of the wall's centre line in plan (x, y), at any angle.
    thickness : float, metres
    bottom, top : float, metres (local z)
    rooms : tuple of int
        Room ids on the left and right of the axis (start -> end); :data:`OUTSIDE` for the outside.
    thickness_source : {"two faces", "reveals", "partitions", "default"}
        How the thickness was found: the distance of the wall's two scanned faces,
        the depth of its window/door reveals, the median of the storey's measured
        partitions (a partition with one face seen: the other room's outline lies on
        it), or the ``--wall-thickness`` default.
    faces : tuple of (int, int)
        (room id, :attr:`pcrecon.model.WallFace.id` in that room's model) of every room face this wall carries.
    """

    id: int
    storey: int
    axis: np.ndarray
    thickness: float
    bottom: float
    top: float
    rooms: tuple
    thickness_source: ThicknessSource
    faces: tuple = ()

    @property
    def length(self) -> float:
        a = np.asarray(self.axis)
        return float(np.linalg.norm(a[1] - a[0]))

    @property
    def direction(self) -> np.ndarray:
        """Unit plan direction of the axis, start -> end."""
        a = np.asarray(self.axis, dtype=np.float64)
        d = a[1] - a[0]
        return d / np.linalg.norm(d)

    @property
    def angle(self) -> float:
        """Plan angle of the axis (radians, in [0, pi))."""
        d = self.direction
        return float(np.arctan2(d[1], d[0]) % np.pi)


@dataclass(frozen=True, eq=False)
class BuildingOpening:
    """A door or window in a :class:`Wall`.

    Parameters
    ----------
    id : int
    kind : {"door", "window"}
    wall : int
        :attr:`Wall.id` of the wall it voids.
    rooms : tuple of int
        The spaces it connects (a door between two rooms: both ids; a window: (room, OUTSIDE)).
    centre : (2,) float64, metres
        Plan position of its centre on the wall axis.
    width, height : float, metres
    sill : float, metres (local z)
        Bottom of the opening.
    depth : float or None, metres
        Reveal depth measured in the scan, None when not seen.
    shape : {"rectangle", "round"}
        A round window (an oculus in a gable: :mod:`pcrecon.manhattan.openings.round`) is the circle
        inscribed in its width x height square; its IFC void and lining are round.
    diameter : float or None, metres
        The round window's diameter (= width = height), None for a rectangle.
    """

    id: int
    kind: Literal["door", "window"]
    wall: int
    rooms: tuple
    centre: np.ndarray
    width: float
    height: float
    sill: float
    depth: float | None = None
    shape: Literal["rectangle", "round"] = "rectangle"
    diameter: float | None = None


@dataclass(frozen=True, eq=False)
class Slab:
    """A floor slab, or the roof / top ceiling slab.

    Parameters
    ----------
    id : int
    storey : int
        The storey whose floor it is (for the roof: the top storey).
    kind : {"floor", "roof"}
    footprint : (k, 2) float64, metres, counter-clockwise
    bottom, top : float, metres (local z)
    thickness_from_scan : bool
        True when both faces were seen (lower storey's ceiling and this floor).
    holes : tuple of (k, 2) float64, metres, counter-clockwise
        Openings through the slab (a stair well: :attr:`Stair.well`).
    """

    id: int
    storey: int
    kind: Literal["floor", "roof"]
    footprint: np.ndarray
    bottom: float
    top: float
    thickness_from_scan: bool
    holes: tuple = ()

    @property
    def thickness(self) -> float:
        return float(self.top - self.bottom)


@dataclass(frozen=True, eq=False)
class Stair:
    """A straight stair flight from one storey's floor to the next's, through a well in the slab.

    Parameters
    ----------
    id : int
    storey_from, storey_to : int
        :attr:`Storey.index` of the floor it starts on and of the floor it reaches.
    well : (4, 2) float64, metres, counter-clockwise
        Outline of the hole in the slab of ``storey_to`` (measured on the well's faces).
    start, end : (2,) float64, metres
        Plan points of the flight's centre line at its first and its last riser.
    width : float, metres
        Flight width (the treads' extent across the walking line).
    risers : int
        Number of risers (the last one steps onto the upper floor); treads = risers - 1.
    riser, going : float, metres
        Riser height (rise / risers) and going (tread depth, measured along the walking line).
    bottom, top : float, metres (local z)
        The two floor levels.
    treads_seen : int
        How many of the ``risers - 1`` treads were found in the scan at their heights.
    room, upper_room : int
        :attr:`Room.id` of the room holding the flight (lower storey) and of the room above the
        well (upper storey), -1 when none: together the stair space spanning both storeys.
    """

    id: int
    storey_from: int
    storey_to: int
    well: np.ndarray
    start: np.ndarray
    end: np.ndarray
    width: float
    risers: int
    riser: float
    going: float
    bottom: float
    top: float
    treads_seen: int = 0
    room: int = -1
    upper_room: int = -1

    @property
    def rise(self) -> float:
        return float(self.top - self.bottom)

    @property
    def run(self) -> float:
        """Plan length of the flight, first to last riser (m)."""
        return float(np.linalg.norm(np.asarray(self.end) - np.asarray(self.start)))


@dataclass(frozen=True, eq=False)
class Building:
    """A whole-building reconstruction.

    Parameters
    ----------
    storeys, rooms, walls, openings, slabs : tuples of the dataclasses above, ordered by id
    adjacency : tuple of (int, int, int)
        (room a, :attr:`BuildingOpening.id`, room b) for every door between two spaces
        (b may be :data:`OUTSIDE`), a < b when both are rooms.
    offset : (3,) float64
        Global offset of the local frame (copied from the input cloud).
    crs : str or None
    parameters : dict
        Every parameter used.
    stats : dict
        Timings per stage (seconds), point counts.
    notes : tuple of str
        What the method could not decide and said so (partially observed rooms, default thicknesses).
    stairs : tuple of :class:`Stair`, ordered by id
    """

    storeys: tuple
    rooms: tuple
    walls: tuple
    openings: tuple
    slabs: tuple
    adjacency: tuple = ()
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    crs: str | None = None
    parameters: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    notes: tuple = ()
    stairs: tuple = ()

    def rooms_of(self, storey: int) -> tuple:
        return tuple(r for r in self.rooms if r.storey == storey)
