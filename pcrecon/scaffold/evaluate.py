"""Seed 002's evaluation against ground truth: counts and quality classes.

A ground-truth element is *reconstructed* when at least one reconstructed
element is matched to it.  It is *well* reconstructed when the matched
elements cover at least 75 % of it and the main (longest) match has every
geometric parameter within 25 % (seed 002 Table 2):

* tube: radius error / true radius, length error / true length, axis offset
  (mean distance of the end points from the true axis) / true diameter;
* toeboard: length and height errors / true values, centre offset across the
  board (height and thickness directions) / true height.  The thickness is a
  prior, not measured, so it is reported but not graded.

*Badly* reconstructed elements are matched ones with coverage in [25 %, 75 %) or
errors in [25 %, 50 %); the rest of the matched ones are *failed*.

Matching: a tube matches a true tube when their directions differ by less than
10 degrees, both of its end points lie within 6 cm of the true axis line, and at
least half of it lies along the true tube.  A toeboard matches when the long
axes differ by less than 15 degrees, its centre lies within 10 cm of the true
board's plane and height band, and at least half of it overlaps the true board.
Each reconstructed element goes to the true element it overlaps most.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Evaluation:
    """Counts and rates; ``details`` holds per-element rows."""

    n_true: int
    reconstructed: int
    well: int
    badly: int
    failed: int
    false_positives: int
    n_found: int
    details: tuple = field(default=(), repr=False)

    @property
    def reconstructed_rate(self) -> float:
        return self.reconstructed / self.n_true if self.n_true else 0.0

    @property
    def well_rate(self) -> float:
        """Well-reconstructed true elements / all true elements."""
        return self.well / self.n_true if self.n_true else 0.0

    @property
    def precision(self) -> float:
        return 1.0 - self.false_positives / self.n_found if self.n_found else 0.0


def _union_length(iv: list[tuple[float, float]]) -> float:
    tot, end = 0.0, -np.inf
    for a, b in sorted(iv):
        if b <= end:
            continue
        tot += b - max(a, end)
        end = b
    return tot


def _grade(coverage: float, errors: list[float], matched: bool) -> str:
    if not matched:
        return "missed"
    e = max(errors)
    if coverage >= 0.75 and e < 0.25:
        return "well"
    if coverage >= 0.25 and e < 0.5:
        return "badly"
    return "failed"


def _summarise(rows, n_found, n_assigned) -> Evaluation:
    grades = [r["grade"] for r in rows]
    return Evaluation(
        n_true=len(rows),
        reconstructed=sum(g != "missed" for g in grades),
        well=grades.count("well"),
        badly=grades.count("badly"),
        failed=grades.count("failed"),
        false_positives=n_found - n_assigned,
        n_found=n_found,
        details=tuple(rows),
    )


def evaluate_tubes(found, truth) -> Evaluation:
    """Grade reconstructed tubes (objects with start, end, radius) against true ones."""
    assign: dict[int, list] = {i: [] for i in range(len(truth))}
    n_assigned = 0
    for t in found:
        a, b = np.asarray(t.start, float), np.asarray(t.end, float)
        lt = np.linalg.norm(b - a)
        if lt <= 0:
            continue
        dt = (b - a) / lt
        best = None
        for i, g in enumerate(truth):
            ga, gb = np.asarray(g.start, float), np.asarray(g.end, float)
            L = np.linalg.norm(gb - ga)
            dg = (gb - ga) / L
            if abs(dt @ dg) < np.cos(np.radians(10)):
                continue
            offs = []
            for e in (a, b):
                r = e - ga
                offs.append(np.linalg.norm(r - (r @ dg) * dg))
            if max(offs) > 0.06:
                continue
            ta, tb = sorted([(a - ga) @ dg, (b - ga) @ dg])
            ov = min(tb, L) - max(ta, 0.0)
            if ov < 0.5 * lt:
                continue
            if best is None or ov > best[0]:
                best = (ov, i, (max(ta, 0.0), min(tb, L)), float(np.mean(offs)))
        if best is not None:
            assign[best[1]].append((t, best[2], best[3], lt))
            n_assigned += 1
    rows = []
    for i, g in enumerate(truth):
        L = g.length
        m = assign[i]
        if not m:
            rows.append(dict(index=i, role=g.role, grade="missed", coverage=0.0))
            continue
        cov = _union_length([iv for _, iv, _, _ in m]) / L
        t, iv, off, lt = max(m, key=lambda x: x[3])
        err = dict(radius=abs(t.radius - g.radius) / g.radius, length=abs(lt - L) / L,
                   offset=off / (2 * g.radius))
        rows.append(dict(index=i, role=g.role, grade=_grade(cov, list(err.values()), True),
                         coverage=cov, pieces=len(m), **err))
    return _summarise(rows, len(found), n_assigned)


def evaluate_toeboards(found, truth) -> Evaluation:
    """Grade reconstructed toeboards (centre, axes, size) against true ones."""
    assign: dict[int, list] = {i: [] for i in range(len(truth))}
    n_assigned = 0
    for t in found:
        best = None
        for i, g in enumerate(truth):
            gl = np.asarray(g.axes[0], float)
            if abs(np.asarray(t.axes[0]) @ gl) < np.cos(np.radians(15)):
                continue
            rel = (np.asarray(t.centre) - g.centre) @ np.asarray(g.axes, float).T
            if abs(rel[1]) > g.size[1] / 2 + 0.1 or abs(rel[2]) > g.size[2] / 2 + 0.1:
                continue
            half = t.size[0] / 2
            ta, tb = rel[0] - half, rel[0] + half
            ov = min(tb, g.size[0] / 2) - max(ta, -g.size[0] / 2)
            if ov < 0.5 * t.size[0]:
                continue
            if best is None or ov > best[0]:
                best = (ov, i, (max(ta, -g.size[0] / 2), min(tb, g.size[0] / 2)), rel)
        if best is not None:
            assign[best[1]].append((t, best[2], best[3]))
            n_assigned += 1
    rows = []
    for i, g in enumerate(truth):
        m = assign[i]
        if not m:
            rows.append(dict(index=i, grade="missed", coverage=0.0))
            continue
        cov = _union_length([iv for _, iv, _ in m]) / g.size[0]
        t, iv, rel = max(m, key=lambda x: x[0].size[0])
        err = dict(length=abs(t.size[0] - g.size[0]) / g.size[0],
                   height=abs(t.size[1] - g.size[1]) / g.size[1],
                   offset=float(np.hypot(rel[1], rel[2])) / g.size[1])
        rows.append(dict(index=i, grade=_grade(cov, list(err.values()), True), coverage=cov,
                         pieces=len(m), thickness=abs(t.size[2] - g.size[2]) / g.size[2], **err))
    return _summarise(rows, len(found), n_assigned)


def point_accuracy(pred: np.ndarray, truth: np.ndarray, n_classes: int = 4) -> dict:
    """Overall accuracy and per-class recall / precision / IoU of point classes
    (points with ``pred < 0`` are left out)."""
    ok = pred >= 0
    p, t = pred[ok].astype(int), truth[ok].astype(int)
    cm = np.zeros((n_classes, n_classes), np.int64)
    np.add.at(cm, (t, p), 1)
    tp = np.diag(cm).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rec = tp / cm.sum(1)
        prec = tp / cm.sum(0)
        iou = tp / (cm.sum(0) + cm.sum(1) - tp)
    return dict(accuracy=float(tp.sum() / max(cm.sum(), 1)), recall=rec, precision=prec, iou=iou,
                confusion=cm, n=int(ok.sum()))


def seen(truth_tubes, truth_boards, xyz: np.ndarray, element: np.ndarray, bin_: float = 0.1,
         min_points: int = 8, min_cover: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Which ground-truth elements the scan shows at all: (tubes (n,) bool, toeboards (m,) bool).

    A laser scan from a few stations misses some elements entirely (an inner-row
    toeboard behind the outer one, a transom pointing at the scanner under a deck):
    no method can rebuild those.  An element counts as seen when at least
    ``min_points`` of its points (``element`` = ground-truth element index, tubes
    first) cover ``min_cover`` of its length in ``bin_`` bins.
    """
    def cover(pts, a, d, L):
        if len(pts) < min_points or L <= 0:
            return False
        t = (pts - a) @ d
        nb = max(int(np.ceil(L / bin_)), 1)
        occ = np.unique(np.clip((t / bin_).astype(int), 0, nb - 1))
        return len(occ) / nb >= min_cover

    nt = len(truth_tubes)
    order = np.argsort(element, kind="stable")
    el_sorted = element[order]
    lo = np.searchsorted(el_sorted, np.arange(nt + len(truth_boards)))
    hi = np.searchsorted(el_sorted, np.arange(nt + len(truth_boards)), side="right")
    st = np.zeros(nt, bool)
    for i, g in enumerate(truth_tubes):
        a = np.asarray(g.start, float)
        L = g.length
        st[i] = cover(xyz[order[lo[i]:hi[i]]], a, (np.asarray(g.end) - a) / max(L, 1e-9), L)
    sb = np.zeros(len(truth_boards), bool)
    for j, b in enumerate(truth_boards):
        d = np.asarray(b.axes[0], float)
        a = np.asarray(b.centre) - d * b.size[0] / 2
        sb[j] = cover(xyz[order[lo[nt + j]:hi[nt + j]]], a, d, float(b.size[0]))
    return st, sb
