"""Parameters of the storey and room stages of a whole-building reconstruction (issue 18).

Every threshold of :mod:`pcrecon.building.storeys` and :mod:`pcrecon.building.rooms`
is here with its reason, as a field of :class:`BuildingParams` (:data:`DEFAULTS` is its
table).  ``build``'s ``params`` dict holds both these names and the per-room method's
(:data:`pcrecon.manhattan.params.DEFAULTS`); :func:`split` separates them.  Lengths in metres.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.params import Params, param

_AUTO = ("room_cell",)  # (the fields that may be None = automatic)


@dataclass(frozen=True)
class BuildingParams(Params):
    """The parameters of the storey and room stages of :func:`pcrecon.building.reconstruct.plan_building`.

    Lengths in metres.  ``None`` (``room_cell`` only) = automatic, from the measured
    spacing.  :data:`DEFAULTS` lists the same fields as ``name -> (default, reason)``;
    :meth:`from_dict` takes the values :func:`split` takes (numbers as text, a list for
    ``wall_band``) and stores them as :func:`split` returns them.
    """

    what = "building"

    # -- storeys ---------------------------------------------------------------
    level_bin: float = param(0.02, "z histogram bin of the horizontal planes (2 cm: a floor's noise band)")
    level_min_area: float = param(2.0, "smallest plan coverage of a floor or ceiling plane, m^2 (a desk top holds "
                                       "~1)")
    level_cell: float = param(0.25, "plan cell of the coverage maps comparing two levels, m")
    min_room_height: float = param(1.8, "smallest floor-to-ceiling height of a room, m (below: a table or a shelf)")
    max_room_height: float = param(8.0, "largest floor-to-ceiling height of one storey's room, m (a hall)")
    level_overlap: float = param(0.3, "a floor must have a ceiling over this share of its coverage (ground seen "
                                      "outside through a window has none)")
    min_storey_height: float = param(2.2, "a floor at least this far above a storey's floor, over a slab, starts a "
                                          "new storey; closer ones are split levels of the same storey, m")
    max_slab: float = param(0.8, "thickest slab: a ceiling at most this far below a floor is the slab's underside, "
                                 "m")
    slab_cut: float = param(0.1, "without a seen underside, the storey's cloud starts this far below its floor, m")
    # -- rooms ----------------------------------------------------------------
    room_cell: float | None = param(None, "plan cell of the free-space map, m (auto: 5 cm, at least 1.2 spacings)")
    wall_band: tuple = param((1.0, 2.0), "heights above the floor whose points are wall evidence: above desks and "
                                         "chairs, below door heads (a doorway stays free)")
    floor_band: float = param(0.1, "points within this of a floor / ceiling level show the floor / ceiling, m")
    top_band: float = param(2.0, "a ceiling level is at least this far above the floor, m (below: a table or a "
                                 "shelf)")
    max_door_width: float = param(1.1, "widest doorway: a free-space neck narrower than this separates two rooms (a "
                                       "corridor must be wider), m")
    door_head: float = param(2.15, "highest door head above the floor, m: wall evidence above it up to the ceiling "
                                   "is a wall or a lintel, never furniture or an open doorway")
    lintel_band: float = param(0.6, "height of the band above the door heads whose points show walls and lintels, m "
                                    "(furniture stays below it; capped under the lowest ceiling): a lintel far from "
                                    "every station has a point or two per cell and metre of height")
    lintel_reach: float = param(0.2, "mid-height evidence within this of a lintel-band piece is wall, m: the band "
                                     "is seen at grazing incidence as a dotted line (a closed door's leaf under a "
                                     "sparse lintel stays wall); furniture stands against the walls or farther than "
                                     "this from them")
    lintel_share: float = param(0.5, "two regions stay apart only when this share of the cut between them lies "
                                     "under wall evidence above the door heads (a lintel; furniture narrowing a "
                                     "corridor has none)")
    min_passage: float = param(0.5, "narrowest passage between two regions that can join them into one room, m (two "
                                    "grown regions touching at a corner do not)")
    sill_band: float = param(0.3, "wall evidence for a room's rim starts this far above the floor, m (under the "
                                  "window sills, above skirting and floor clutter)")
    min_enclosure: float = param(0.5, "share of a room's rim that must be wall evidence or another room (ground and "
                                      "roofs outside, seen through windows, have an open rim)")
    min_enclosure_partial: float = param(0.25, "the same for a region without a station when stations are known: a "
                                               "room seen only through its doorway is closed where it was seen")
    max_partition: float = param(0.2, "thickest partition: a wall point goes to the nearest room within half of it "
                                      "beyond the free space, so its two faces go to their two rooms, m")
    max_exterior_wall: float = param(0.6, "thickest exterior wall, m: points up to this far beyond a room's free "
                                          "space go to the nearest room, so a room keeps its window and door "
                                          "reveals (the evidence of its exterior walls' thickness); a partition's "
                                          "two faces still go to their two rooms, each being nearest to its own")
    fill_gap: float = param(0.6, "holes in the seen ceiling/floor up to this size are closed, m: far from a station "
                                 "the floor and ceiling are seen as rings tens of cm apart (a 1 degree step at 3 m "
                                 "and grazing incidence); walls are cut out after, so no room joins another through "
                                 "it")
    far_fill_gap: float = param(1.2, "wider gaps, up to this, closed where they open onto the seen space (not only "
                                     "onto walls: the outside of an inner corner), m: far from the stations the "
                                     "floor and ceiling are seen in rings up to a metre apart (1 degree, 8 m along "
                                     "a corridor, 1.3 m below the ceiling: 0.9 m)")
    max_unseen_hole: float = param(4.0, "largest unseen piece of a room's plan closed as seen, m^2: far from the "
                                        "stations the floor and ceiling are seen in rings over a metre apart, gaps "
                                        "walled or seen on every side (a larger piece, or one reaching the map's "
                                        "edge, is outside)")
    max_wall_gap: float = param(0.5, "length of the segments a line of wall evidence is closed along, m (gaps up to "
                                     "about half of it are closed at any angle, up to all of it along the closing's "
                                     "directions): a wall seen at grazing incidence or far from every station is a "
                                     "dotted line; a doorway is wider (0.7 m and more)")
    station_clear: float = param(0.4, "wall evidence this close to a known station does not keep two regions apart, "
                                      "m (a scanner does not see itself: its tripod, its operator)")
    station_snap: float = param(1.0, "a station outside every room's free space stands in the nearest room within "
                                     "this, m (the floor right under a scanner is not seen)")
    min_room_width: float = param(0.6, "narrowest room, m: a free region nowhere this wide is a strip along an "
                                       "exterior wall's outer face or in a reveal, seen past the wall (a corridor "
                                       "is wider than a door)")
    min_room_area: float = param(1.0, "smallest room, m^2 (a smaller free region is a niche or a reveal)")
    min_wall_piece: float = param(0.3, "shortest piece of wall evidence, m (a stray return or a chair back is "
                                       "shorter; the jamb of a doorway in a partition is its thickness deep but a "
                                       "wall's length long)")
    min_wall_points: int = param(2, "points of the wall band a plan cell needs to be wall evidence")
    max_plan_cells: int = param(40_000_000, "largest free-space map (a storey of 300 x 300 m at 5 cm)")
    sample: int = param(1_000_000, "points sampled for the plan maps (a 10 M point storey is mapped on a seeded "
                                   "sample, its points assigned in full): 5 cm cells of a seen ceiling need no more")
    storey_sample: int = param(300_000, "points sampled for the storey levels: a level holds tens of thousands of "
                                        "them")
    seed: int = param(0, "seed of the sampling")

    def validate(self) -> None:
        for name, v in self.to_dict().items():
            if v is None:
                self._require(name in _AUTO, f"parameter '{name}' cannot be None (automatic)")
                continue
            _check(name, v)  # (the value's rule and its message: the same as for a ``build`` dict)
            if name == "wall_band":
                self._require(isinstance(v, tuple), f"wall_band must be a tuple (low, high), got {v!r}")
            elif name == "seed":
                self._require(isinstance(v, numbers.Integral) and not isinstance(v, bool),
                              f"parameter 'seed' must be an integer, got {v!r}")
            else:
                self._require(isinstance(v, numbers.Real) and not isinstance(v, bool),
                              f"parameter '{name}' must be a number, got {v!r}")

    @classmethod
    def from_dict(cls, overrides=None) -> BuildingParams:
        """Defaults with ``overrides`` applied as :func:`split` reads them (``None`` = default)."""
        overrides = dict(overrides or {})
        if set(overrides) - set(cls.names()):
            return super().from_dict(overrides)  # (raises, listing the known names)
        return cls(**{k: _check(k, v) for k, v in overrides.items() if v is not None})


#: name -> (default, reason).  ``None`` = automatic (from the measured spacing).  (The
#: fields of :class:`BuildingParams`.)
DEFAULTS: dict = {name: (default, doc) for name, default, doc in BuildingParams.table()}


def split(params: dict | None) -> tuple[dict, dict]:
    """``(building params with defaults, per-room overrides)`` of a ``build`` params dict.

    ``seed`` goes to both.  Unknown names are left to the per-room method, which refuses them.
    """
    params = dict(params or {})
    room = {k: v for k, v in params.items() if k not in DEFAULTS or k == "seed"}
    out = BuildingParams.from_dict({k: v for k, v in params.items() if k in DEFAULTS}).to_dict()
    return out, room


def _check(name: str, value):
    """``value`` of the field ``name`` as :func:`split` stores it; :class:`InvalidParameter` if invalid."""
    if name == "wall_band":
        try:
            lo, hi = (float(x) for x in value)
        except (TypeError, ValueError):
            raise InvalidParameter(f"wall_band must be two heights (low, high) in metres, got {value!r}") from None
        if not 0 <= lo < hi:
            raise InvalidParameter(f"wall_band must satisfy 0 <= low < high, got {value!r}")
        return (lo, hi)
    if name == "seed":
        try:
            return int(value)
        except (TypeError, ValueError):
            raise InvalidParameter(f"parameter 'seed' must be an integer, got {value!r}") from None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidParameter(f"parameter '{name}' must be a number, got {value!r}") from None
    if not np.isfinite(x) or x <= 0:
        raise InvalidParameter(f"parameter '{name}' must be a positive number, got {value!r}")
    return x
