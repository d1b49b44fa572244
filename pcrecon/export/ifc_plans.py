"""The plan of the IFC exporter's elements: what :func:`pcrecon.export.ifc_layout.plan_layout` decides.

Small frozen records, pure numpy: a wall box behind a face (:class:`WallPlan`), corner joins,
slabs, coverings, stair flights, openings cut into walls, storeys, and the whole
:class:`Layout` the writer reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.geometry.polygons import polygon_area


@dataclass(frozen=True, eq=False)
class WallPlan:
    """One IfcWall: a box behind a wall face.

    Parameters
    ----------
    face_id : int
        :attr:`WallFace.id` it stands behind.
    origin : (3,) float64, metres
        Local-frame point of the wall's placement: on the room face, at the bottom,
        at the start of the (possibly extended) wall.
    xdir, ydir : (3,) float64
        Unit axes: along the wall (left to right seen from the room) and into the
        wall (away from the room).  z is up.
    length, height, thickness : float, metres
        Box size along xdir (including the corner adjustments), up, and along ydir.
    start_adjust, end_adjust : float, metres
        How far the wall reaches beyond the face at its start and end (+thickness:
        extended at a convex corner, -thickness: shortened at a concave one, 0).
    face_length : float, metres
        Length of the interior face itself.
    profile : ((4, 2) tuple) or None
        The body's plan quadrilateral in the wall's placement frame (x along ``xdir``
        from ``origin``, y along ``ydir``): inner edge on y = 0, outer edge on
        y = thickness, each end either square or cut along the mitre of a corner
        that is not a right angle (issue 19).  None: the box ``length`` x
        ``thickness`` (every wall of a Manhattan room).  A curved wall's profile is
        the polygon of its facets' bodies (:mod:`pcrecon.export.ifc_arcs`).
    arc : (centre (2,), radius, ((3, 2) start, middle, end)) or None
        A curved wall (issue 19): its room face's circle in the placement frame, and
        three points of the axis arc on it.  ``length`` is then the arc's length.
    """

    face_id: int
    origin: np.ndarray
    xdir: np.ndarray
    ydir: np.ndarray
    length: float
    height: float
    thickness: float
    start_adjust: float
    end_adjust: float
    face_length: float
    profile: tuple = None
    arc: tuple = None

    @property
    def plan_area(self) -> float:
        """Area of the body's plan (m^2): ``length * thickness`` for a box."""
        if self.profile is None:
            return self.length * self.thickness
        return abs(polygon_area(np.asarray(self.profile, float)))

    @property
    def gross_volume(self) -> float:
        if self.profile is None:
            return self.length * self.height * self.thickness
        return self.plan_area * self.height

    def to_wall(self, points: np.ndarray) -> np.ndarray:
        """Local-frame points (n, 3) -> wall coordinates (u along, v into, w up)."""
        d = np.asarray(points, float) - self.origin
        return np.stack([d @ self.xdir, d @ self.ydir, d[..., 2]], axis=-1)


@dataclass(frozen=True, eq=False)
class Join:
    """Two walls meeting at a corner: ``end_face`` ends where ``start_face`` starts."""

    end_face: int
    start_face: int
    kind: str  # "convex" or "concave" (as seen from the room)
    adjusted: str  # "end", "start" or "none": which wall took the thickness; "mitre": both cut along it


@dataclass(frozen=True, eq=False)
class SlabPlan:
    """A floor level as a block: polygon(s) extruded from ``bottom`` to ``top``.

    role is "floor", "landing" or "tread"; flight is the flight index for treads.
    """

    level_index: int
    bottom: float
    top: float
    role: str
    flight: int = -1
    stair: int = -1


@dataclass(frozen=True, eq=False)
class CoveringPlan:
    """A ceiling level as a covering block from ``bottom`` (the scanned ceiling) up."""

    level_index: int
    bottom: float
    top: float


@dataclass(frozen=True, eq=False)
class FlightPlan:
    treads: tuple  # level indices, ascending
    stair: int
    risers: int
    riser_height: float
    base: float  # elevation the flight starts from


@dataclass(frozen=True, eq=False)
class OpeningPlan:
    """Where one model opening goes.

    Parameters
    ----------
    index : int
        Position in ``model.openings``.
    kind : {"door", "window"}
    wall : int
        Face id of the wall whose opening the door/window fills (the model's ``wall_id``
        when that face is a wall that the opening overlaps, else the wall it overlaps most).
    cuts : tuple of (face_id, u0, u1, z0, z1, area)
        Every coplanar wall the opening overlaps (a door can span faces that the
        reconstruction split along vertical lines, e.g. beside a stair), with the
        opening's rectangle in that wall's frame (u along it from the wall's start,
        z up from its bottom; metres) and the overlap area (m^2).  The first is ``wall``.
    """

    index: int
    kind: str
    wall: int
    cuts: tuple
    #: an opening in a curved wall: its chord frame and void (pcrecon.export.ifc_arc_openings.arc_cut)
    arc: tuple = None


@dataclass(frozen=True, eq=False)
class StoreyPlan:
    name: str
    elevation: float


@dataclass(frozen=True, eq=False)
class Layout:
    walls: tuple
    joins: tuple
    steps: tuple  # face ids represented by a slab/flight edge
    soffits: tuple  # face ids represented by a ceiling covering
    slabs: tuple
    coverings: tuple
    flights: tuple
    n_stairs: int
    storeys: tuple
    openings: tuple = ()
    step_level: dict = None  # step face id -> floor level whose slab/flight holds it
    soffit_level: dict = None  # soffit face id -> ceiling level whose covering holds it
    ceiling_slab: dict = None  # ceiling level without covering -> floor level whose slab is its underside
    contained_in: dict = None  # wall face whose box lies inside another wall's -> that wall's face id

    def storey_of(self, z: float, tol: float = 1e-3) -> int:
        """Index of the storey an element starting at height ``z`` belongs to."""
        idx = 0
        for i, s in enumerate(self.storeys):
            if z >= s.elevation - tol:
                idx = i
        return idx


def level_area(level) -> float:
    """Net area of a level: outer polygons minus clockwise (hole) polygons."""
    return float(sum(polygon_area(p) for p in level.polygons))
