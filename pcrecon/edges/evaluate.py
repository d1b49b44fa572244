"""Segment-level precision / recall / F1 against ground-truth edges.

A predicted segment P and a true segment G *match* when at least half of P's
length lies within ``tol`` (5 cm) of G and at least half of G's length lies
within ``tol`` of P.  Matching is one-to-one (an optimal assignment), so a true
edge split into two short pieces, or detected twice, costs precision.
Precision = matched predictions / predictions, recall = matched truths / truths
(the paper's TP / FP / FN counts of line segments, equations 1-3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Score:
    """Segment-level scores.

    Attributes
    ----------
    precision, recall, f1 : float
    tp, fp, fn : int
    matches : tuple of (int, int)
        (predicted index, true index) pairs.
    """

    precision: float
    recall: float
    f1: float
    tp: int
    fp: int
    fn: int
    matches: tuple

    def as_dict(self) -> dict:
        return {"precision": self.precision, "recall": self.recall, "f1": self.f1,
                "tp": self.tp, "fp": self.fp, "fn": self.fn}


def _samples(seg: np.ndarray, step: float) -> np.ndarray:
    n = max(2, int(np.ceil(np.linalg.norm(seg[1] - seg[0]) / step)) + 1)
    # sample midpoints of n equal pieces so every sample stands for the same length
    f = (np.arange(n) + 0.5) / n
    return seg[0] + f[:, None] * (seg[1] - seg[0])


def _dist_to_segment(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    a, b = seg
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def covered_fraction(a: np.ndarray, b: np.ndarray, tol: float = 0.05, step: float = 0.01) -> float:
    """Fraction of segment ``a``'s length within ``tol`` of segment ``b`` (both (2, 3))."""
    return float(np.mean(_dist_to_segment(_samples(a, step), b) <= tol))


def segment_scores(pred: np.ndarray, truth: np.ndarray, tol: float = 0.05,
                   min_fraction: float = 0.5) -> Score:
    """Precision, recall and F1 of predicted vs true segments.

    Parameters
    ----------
    pred : (p, 2, 3) float64, metres
    truth : (t, 2, 3) float64, metres
    tol : float, metres
    min_fraction : float

    Returns
    -------
    Score
    """
    from scipy.optimize import linear_sum_assignment

    pred = np.asarray(pred, float).reshape(-1, 2, 3)
    truth = np.asarray(truth, float).reshape(-1, 2, 3)
    P, T = len(pred), len(truth)
    ok = np.zeros((P, T), bool)
    gain = np.zeros((P, T))
    for i, p in enumerate(pred):
        for j, g in enumerate(truth):
            # cheap reject: far apart bounding boxes
            if (np.minimum(p.max(0), g.max(0)) - np.maximum(p.min(0), g.min(0)) < -tol).any():
                continue
            fp = covered_fraction(p, g, tol)
            if fp < min_fraction:
                continue
            fg = covered_fraction(g, p, tol)
            if fg >= min_fraction:
                ok[i, j] = True
                gain[i, j] = fp + fg
    matches = ()
    if P and T and ok.any():
        r, c = linear_sum_assignment(-np.where(ok, gain, 0.0))
        matches = tuple((int(a), int(b)) for a, b in zip(r, c) if ok[a, b])
    tp = len(matches)
    prec = tp / P if P else (1.0 if T == 0 else 0.0)
    rec = tp / T if T else 1.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return Score(prec, rec, f1, tp, P - tp, T - tp, matches)
