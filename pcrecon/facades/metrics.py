"""Point-level scores of facade recognition (the paper's definitions, section 5.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True)
class Scores:
    """Confusion counts and precision = TP/(TP+FP), recall = TP/(TP+FN), F1 (harmonic mean)."""

    tp: int
    fp: int
    fn: int
    tn: int

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 0.0

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 0.0

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    def __str__(self) -> str:
        return f"P {self.precision:.3f} R {self.recall:.3f} F1 {self.f1:.3f}"


def point_scores(pred: np.ndarray, truth: np.ndarray) -> Scores:
    """Binary facade / non-facade scores of per-point predictions against ground truth."""
    pred = np.asarray(pred).astype(bool)
    truth = np.asarray(truth).astype(bool)
    if pred.shape != truth.shape:
        raise InvalidParameter(f"predictions {pred.shape} and truth {truth.shape} differ in shape")
    tp = int((pred & truth).sum())
    fp = int((pred & ~truth).sum())
    fn = int((~pred & truth).sum())
    return Scores(tp, fp, fn, int(len(pred) - tp - fp - fn))


def airborne_wall_proxy(xyz: np.ndarray, classification: np.ndarray, footprints: list,
                        near: float = 1.5, radius: float = 0.5, rise: float = 0.5,
                        building_class: int = 6) -> np.ndarray:
    """Reference wall points of a classified airborne tile that has no facade label.

    A point counts as wall when it is ASPRS class ``building_class``, lies within
    ``near`` metres (XY) of a footprint outline, and lies inside a vertical stack: within
    ``radius`` metres (XY) there are building points at least ``rise`` metres higher *and*
    ``rise`` metres lower (a roof edge has nothing above, a lower roof against a taller
    neighbour nothing below; only the top and bottom half metre of a wall is missed).  The proxy
    uses only the data's own classes, the footprints and point positions -- no normals,
    no primitives -- so it is independent of the recognition; used for recall on AHN.
    """
    import shapely
    from scipy.spatial import cKDTree

    xyz = np.asarray(xyz, dtype=np.float64)
    cls = np.asarray(classification)
    out = np.zeros(len(xyz), bool)
    bld = np.flatnonzero(cls == building_class)
    if len(bld) == 0 or not footprints:
        return out
    pts = shapely.points(xyz[bld, :2])
    d = np.full(len(bld), np.inf)
    for fp in footprints:
        d = np.minimum(d, shapely.distance(pts, fp.exterior))
    cand = np.flatnonzero(d <= near)
    tree = cKDTree(xyz[bld, :2])
    z = xyz[bld, 2]
    for i, nb in zip(cand, tree.query_ball_point(xyz[bld[cand], :2], r=radius)):
        dz = z[nb] - z[i]
        if dz.max() >= rise and dz.min() <= -rise:
            out[bld[i]] = True
    return out
