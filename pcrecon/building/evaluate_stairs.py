"""Stairs of a whole-building reconstruction scored against exact truth (issue 18, point 6).

:func:`score_stairs` matches found stairs to the truth's one-to-one on the well / slab-opening
IoU, same overlay precision as :func:`pcrecon.building.evaluate.score`; every tolerance is in
:data:`STAIR_TOLERANCES` with its reason.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from pcrecon.building.evaluate import GRID, _clean, _poly
from pcrecon.building.model import Building


#: stair tolerances: name -> (value, reason)
STAIR_TOLERANCES = {
    "stair_match": (0.5, "a found stair matches a true one (same storeys) when its well's outline overlaps the "
                         "true slab opening by at least this IoU"),
    "riser": (0.01, "issue 18: rise within 1 cm"),
}


@dataclass(frozen=True)
class StairScore:
    """Stairs found against the truth's (``BuildingTruth.stairs``); errors found - true, metres.

    ``matched`` pairs are one-to-one on the well / slab-opening IoU; per matched stair: the
    well IoU, whether the riser count is right, riser, going and width errors.
    """

    stairs_true: int
    stairs_found: int
    matched: int
    well_iou: tuple
    risers_right: tuple
    riser_errors: tuple
    going_errors: tuple
    width_errors: tuple
    slab_holes_found: int  # holes in the found slabs matched to a true slab opening

    @property
    def ok(self) -> bool:
        """Every true stair found, none spurious, riser count right and rise within 1 cm."""
        return (self.matched == self.stairs_true == self.stairs_found and all(self.risers_right)
                and all(abs(e) <= STAIR_TOLERANCES["riser"][0] for e in self.riser_errors))

    def as_dict(self) -> dict:
        d = asdict(self)
        d["ok"] = self.ok
        return _clean({k: list(v) if isinstance(v, tuple) else v for k, v in d.items()})


def score_stairs(building: Building, truth) -> StairScore:
    """Score ``building.stairs`` and its slabs' holes against ``truth.stairs`` (same local frame)."""
    from scipy.optimize import linear_sum_assignment

    T = list(getattr(truth, "stairs", ()))
    F = list(getattr(building, "stairs", ()))
    iou = np.zeros((len(T), len(F)))
    for i, t in enumerate(T):
        for j, f in enumerate(F):
            if (f.storey_from, f.storey_to) != (t.storey_from, t.storey_to):
                continue
            a, b = _poly(t.slab_opening), _poly(f.well)
            inter = a.intersection(b, grid_size=GRID).area
            iou[i, j] = inter / max(a.area + b.area - inter, 1e-12)
    pairs = []
    if T and F:
        ri, ci = linear_sum_assignment(-iou)
        pairs = [(int(i), int(j)) for i, j in zip(ri, ci) if iou[i, j] >= STAIR_TOLERANCES["stair_match"][0]]
    holes = 0
    for t in T:
        for sl in building.slabs:
            if sl.kind == "floor" and sl.storey == t.storey_to:
                for h in getattr(sl, "holes", ()):
                    a, b = _poly(t.slab_opening), _poly(h)
                    inter = a.intersection(b, grid_size=GRID).area
                    holes += inter / max(a.area + b.area - inter, 1e-12) >= STAIR_TOLERANCES["stair_match"][0]
    return StairScore(
        stairs_true=len(T), stairs_found=len(F), matched=len(pairs),
        well_iou=tuple(float(iou[i, j]) for i, j in pairs),
        risers_right=tuple(bool(F[j].risers == T[i].risers) for i, j in pairs),
        riser_errors=tuple(float(F[j].riser - T[i].riser) for i, j in pairs),
        going_errors=tuple(float(F[j].going - T[i].tread) for i, j in pairs),
        width_errors=tuple(float(F[j].width - T[i].width) for i, j in pairs),
        slab_holes_found=int(holes))
