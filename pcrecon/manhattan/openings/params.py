"""Parameters of the opening stage: :class:`OpeningParams` (and :data:`DEFAULTS`, the same as a dict)."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

from pcrecon.params import Params, param


@dataclass(frozen=True)
class OpeningParams(Params):
    """Parameters of :func:`~pcrecon.manhattan.openings.detect_openings` (metres, fractions).

    ``None`` means "chosen automatically from the data" (the value chosen per wall is
    returned in :attr:`OpeningResult.parameters`).
    """

    what = "opening"

    buffer: float = param(0.20, "m, wall band in front of the face (room side), paper: 20 cm")
    closed_leaf_depth: float = param(0.05, "m, wall band behind the face: a closed leaf (recessed a few cm)")
    grid: float | None = param(None, "m, wall image pixel; auto: from point spacing (paper 2-2.5 cm)")
    surface_tol: float | None = param(None, "m, |distance| to the wall surface of 'surface' points; "
                                            "auto: 4 sigma")
    min_width: float = param(0.25, "m, smallest opening side kept")
    min_height: float = param(0.25, "m, smallest opening side kept")
    min_door_width: float = param(0.5, "m")
    min_door_height: float = param(1.5, "m, a hole reaching the floor lower than this is not a door")
    door_floor_tol: float | None = param(None, "m, bottom within this of a floor = door; auto: max(6 cm, 3 grid)")
    rectangularity: float = param(0.75, "fraction of rows and of columns above half the histogram peak")
    min_fill: float = param(0.70, "component area / bounding-box area")
    max_wall_thickness: float = param(0.6, "m, reveals (jambs, sills, lintels) are looked for this deep")
    reveal_depth: float = param(0.08, "m, seen-into-the-wall evidence is looked for this far behind "
                                      "the surface")
    min_behind_support: float = param(0.2, "fraction of the perimeter with points seen inside the wall "
                                           "(reveals)")
    sides: str = param("auto", "'auto': reveal planes and wall-surface edge; 'surface': the edge only")
    seen_through: bool = param(True, "a candidate without reveal support is kept when the stations' sight "
                                     "lines cross it (seen_through; needs stations) and half of it is in a "
                                     "station's sight (in_sight: a shadow is hidden by its occluder).  Without "
                                     "the in-sight test it was off: two spurious openings on synth.wild "
                                     "500-507")

    def validate(self) -> None:
        def number(v):
            return isinstance(v, numbers.Real)

        for k in ("buffer", "closed_leaf_depth", "reveal_depth", "max_wall_thickness", "min_width", "min_height"):
            v = getattr(self, k)
            self._require(number(v) and v > 0, f"opening parameter {k!r} must be a positive number of metres, "
                                                f"got {v!r}")
        for k in ("grid", "surface_tol", "door_floor_tol"):
            v = getattr(self, k)
            self._require(v is None or (number(v) and v > 0),
                          f"opening parameter {k!r} must be positive (metres) or None for auto, got {v!r}")
        self._require(self.grid is None or 0.002 <= self.grid <= 0.5,
                      f"opening grid must be between 0.002 and 0.5 m, got {self.grid}")
        self._require(self.sides in ("auto", "surface"),
                      f"opening parameter 'sides' must be 'auto' or 'surface', got {self.sides!r}")
        self._require(isinstance(self.seen_through, bool),
                      f"opening parameter 'seen_through' must be True or False, got {self.seen_through!r}")
        for k in ("rectangularity", "min_fill", "min_behind_support"):
            v = getattr(self, k)
            self._require(0 <= v <= 1, f"opening parameter {k!r} must be in [0, 1], got {v!r}")


#: Default parameters as a dict (``None``: chosen automatically from the data).
DEFAULTS: dict = OpeningParams().to_dict()
