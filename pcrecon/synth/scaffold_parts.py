"""Ground truth of a generated scaffolded facade (:mod:`pcrecon.synth.scaffold`): classes, parts, elements.

The four point classes of seed 002 (:data:`CLASSES`), the finer parts each point is
labelled with (:data:`PARTS`), the tube and toeboard records (:class:`TubeGT`,
:class:`ToeboardGT`) and the generated scene (:class:`ScaffoldScene`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.cloud import PointCloud

#: seed 002's point classes
CLASSES = ("scatter", "plane", "toeboard", "tube")
SCATTER, PLANE, TOEBOARD, TUBE = range(4)

#: finer ground-truth parts; value -> (name, class)
PARTS = {
    0: ("clutter", SCATTER),
    1: ("wall", PLANE),
    2: ("window", PLANE),
    3: ("ground", PLANE),
    4: ("plank", PLANE),
    5: ("toeboard", TOEBOARD),
    6: ("standard", TUBE),
    7: ("ledger", TUBE),
    8: ("transom", TUBE),
    9: ("brace", TUBE),
    10: ("ladder", SCATTER),
}
PART_ID = {name: k for k, (name, _) in PARTS.items()}

#: outside diameter 48.3 mm of EN 39 scaffold tubes
TUBE_RADIUS = 0.02415


@dataclass(frozen=True, eq=False)
class TubeGT:
    """One scaffold tube: axis from ``start`` to ``end`` (3,) metres, ``radius`` metres.

    ``role`` is standard / ledger / transom / brace; ``row`` inner / outer / between.
    """

    start: np.ndarray
    end: np.ndarray
    radius: float
    role: str
    row: str

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.asarray(self.end) - self.start))


@dataclass(frozen=True, eq=False)
class ToeboardGT:
    """A toeboard cuboid: ``centre`` (3,), ``axes`` (3, 3) rows = length, height, thickness
    unit directions, ``size`` (3,) metres along those axes."""

    centre: np.ndarray
    axes: np.ndarray
    size: np.ndarray
    row: str


@dataclass(frozen=True, eq=False)
class ScaffoldScene:
    """A generated scan with its ground truth (all coordinates local to ``cloud``).

    ``wall_origin`` (3,) is a point of the wall surface at ground level, ``wall_u``
    (3,) the horizontal facade direction and ``wall_normal`` (3,) the outward normal;
    ``rows`` = (inner, outer) distances from the wall, metres; ``noise`` the range
    of the noise std (isotropic for photogrammetry, along the ray for a laser scan).
    """

    cloud: PointCloud
    tubes: tuple
    toeboards: tuple
    wall_origin: np.ndarray
    wall_u: np.ndarray
    wall_normal: np.ndarray
    rows: tuple
    noise: tuple
    params: dict = field(default_factory=dict)
    #: (k, 3) laser scanner stations (cloud's local frame); empty for photogrammetry
    stations: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
