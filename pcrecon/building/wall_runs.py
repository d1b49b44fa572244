"""Stages 1 and 2 of :mod:`pcrecon.building.walls`: wall runs of each room, and runs of two rooms paired.

*Runs* (:func:`room_runs`): the faces of one room on one plane merged along the line where
they touch, per storey band (:func:`storey_bands`).  *Pairs* (:func:`pair_runs`): two runs of
different rooms that face each other ``min_partition``..``max_partition`` apart, nearest first,
each part of a run given once.  The parameters are :data:`pcrecon.building.walls.WALL_PARAMS`;
see that module's doc for the method.

Frames: local metres of the input cloud, z up, plan geometry in (x, y).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np


# -- runs ---------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Run:
    """Faces of one room on one plane ``n . x = c`` (n into the room), over ``s0..s1`` along ``u``."""

    room: int
    faces: tuple  # WallFace ids (negative: footprint edges of a room without a model)
    n: np.ndarray
    c: float
    s0: float
    s1: float
    z0: float
    z1: float
    spans: tuple = ()  # (face id, s0, s1, z0, z1) of each face along the run
    band: int = 0  # storey index of the band (floor to slab) the run lies in

    @property
    def u(self) -> np.ndarray:
        """Direction along the run with the room on its left."""
        return np.array([self.n[1], -self.n[0]])

    def point(self, s: float) -> np.ndarray:
        return self.c * self.n + s * self.u


def _faces_of(room, p: dict) -> list:
    """(face id, n (2,), c, s0, s1, z0, z1) of a room's wall faces, or of its footprint edges without a model."""
    out = []
    if room.model is not None:
        for f in room.model.wall_faces:
            c = np.asarray(f.corners, dtype=np.float64)
            if c[:, 2].max() - c[:, 2].min() < p["min_wall_height"]:
                continue
            n = np.asarray(f.normal, dtype=np.float64)[:2]
            n = n / np.linalg.norm(n)
            u = np.array([n[1], -n[0]])
            s = c[:, :2] @ u
            out.append((int(f.id), n, float(np.mean(c[:, :2] @ n)), float(s.min()), float(s.max()),
                        float(c[:, 2].min()), float(c[:, 2].max())))
        return out
    fp = np.asarray(room.footprint, dtype=np.float64)
    for k in range(len(fp)):
        p, q = fp[k], fp[(k + 1) % len(fp)]
        d = q - p
        L = float(np.linalg.norm(d))
        if L <= 0:
            continue
        n = np.array([-d[1], d[0]]) / L
        u = np.array([n[1], -n[0]])
        out.append((-1 - k, n, float(p @ n), float(min(p @ u, q @ u)), float(max(p @ u, q @ u)),
                    float(room.floor), float(room.ceiling)))
    return out


def storey_bands(rooms: Sequence, storeys: Sequence) -> list:
    """(storey index, floor z, slab underside z) per storey: walls span their storey from floor to slab.

    The underside is the highest ceiling of the storey's rooms below the next storey's floor (a lower
    ceiling is suspended or lowered; a stair shaft reaching the storey above is left out).
    """
    sts = sorted(storeys, key=lambda s: s.elevation)
    if not sts:
        return [(0, min(r.floor for r in rooms), max(r.ceiling for r in rooms))] if rooms else []
    out = []
    for k, st in enumerate(sts):
        nxt = sts[k + 1].elevation if k + 1 < len(sts) else np.inf
        cs = [r.ceiling for r in rooms if r.storey == st.index and r.ceiling <= nxt]
        top = max(cs) if cs else (nxt if np.isfinite(nxt) else st.elevation + st.height)
        out.append((st.index, float(st.elevation), float(top)))
    return out


def room_runs(room, p: dict, bands: Sequence = ((0, -np.inf, np.inf),)) -> list:
    """The wall runs of one room per storey band: faces grouped by plane, merged along the line where they touch."""
    runs = []
    for band, lo, hi in bands:
        faces = [(f[0], f[1], f[2], f[3], f[4], max(f[5], lo), min(f[6], hi)) for f in _faces_of(room, p)]
        faces = [f for f in faces if f[6] - f[5] >= p["min_wall_height"]]
        runs += [replace(r, band=band, z0=max(lo, r.z0) if np.isfinite(lo) else r.z0,
                         z1=hi if np.isfinite(hi) else r.z1) for r in _plane_runs(room.id, faces, p)]
    return runs


def _plane_runs(room_id: int, faces: list, p: dict) -> list:
    faces = sorted(faces, key=lambda f: (round(float(np.arctan2(f[1][1], f[1][0])), 6), f[2], f[3]))
    cos_tol = np.cos(p["parallel_angle"])
    groups: list = []
    for f in faces:
        for g in groups:
            if float(g[0][1] @ f[1]) > cos_tol and abs(g[0][2] - f[2]) < p["same_plane"]:
                g.append(f)
                break
        else:
            groups.append([f])
    runs = []
    for g in groups:
        w = np.array([f[4] - f[3] for f in g])
        n = np.sum([f[1] * wi for f, wi in zip(g, w)], axis=0)
        n /= np.linalg.norm(n)
        c = float(np.average([f[2] for f in g], weights=np.maximum(w, 1e-9)))
        u = np.array([n[1], -n[0]])
        # re-project the faces' ends on the common line, then split where they do not touch
        ivs = sorted((min(a, b), max(a, b), f) for f in g
                     for a, b in [tuple(((f[2] * f[1] + s * np.array([f[1][1], -f[1][0]])) @ u) for s in (f[3], f[4]))])
        cur = [ivs[0]]
        for iv in ivs[1:]:
            if iv[0] <= max(x[1] for x in cur) + p["run_gap"]:
                cur.append(iv)
            else:
                runs.append(_make_run(room_id, n, c, cur))
                cur = [iv]
        runs.append(_make_run(room_id, n, c, cur))
    return runs


def _make_run(room_id: int, n, c, ivs) -> _Run:
    return _Run(room=int(room_id), faces=tuple(sorted(iv[2][0] for iv in ivs)), n=n, c=c,
                s0=min(iv[0] for iv in ivs), s1=max(iv[1] for iv in ivs),
                z0=min(iv[2][5] for iv in ivs), z1=max(iv[2][6] for iv in ivs),
                spans=tuple((iv[2][0], iv[0], iv[1], iv[2][5], iv[2][6]) for iv in ivs))


# -- pairs ----------------------------------------------------------------------


def _to_other(s: float, a: _Run, b: _Run) -> float:
    """Coordinate along ``b`` of the point of ``a``'s line at ``s``."""
    return float(a.point(s) @ b.u)


def _pair_candidate(a: _Run, b: _Run, p: dict):
    """(distance, lo, hi) in ``a``'s coordinates when ``a`` and ``b`` face each other across a wall, else None."""
    if a.room == b.room or a.band != b.band or float(a.n @ b.n) > -np.cos(p["parallel_angle"]):
        return None
    if min(a.z1, b.z1) - max(a.z0, b.z0) < p["min_height_overlap"]:
        return None
    sb = sorted(float(b.point(s) @ a.u) for s in (b.s0, b.s1))
    lo, hi = max(a.s0, sb[0]), min(a.s1, sb[1])
    if hi - lo < p["min_overlap"]:
        return None
    da = [a.c - float(b.point(_to_other(s, a, b)) @ a.n) for s in (lo, hi)]
    db = [b.c - float(a.point(s) @ b.n) for s in (lo, hi)]
    d = 0.25 * (sum(da) + sum(db))
    if not all(p["min_partition"] <= x <= p["max_partition"] for x in da + db):
        return None
    return d, lo, hi


def _subtract(ivs: list, cut: tuple) -> list:
    """Intervals ``ivs`` minus the interval ``cut``."""
    out = []
    for a, b in ivs:
        if cut[1] <= a or cut[0] >= b:
            out.append((a, b))
            continue
        if cut[0] > a:
            out.append((a, cut[0]))
        if cut[1] < b:
            out.append((cut[1], b))
    return out


def pair_runs(runs: list, p: dict) -> tuple[list, list]:
    """Pieces of runs: ``[(i, j, lo, hi, d)]`` paired (in run i's coordinates) and ``[(i, lo, hi)]`` left over."""
    cands = []
    if runs:  # near-opposite normals and segments within reach: a cheap vectorised filter first
        N = np.array([r.n for r in runs])
        mid = np.array([r.point(0.5 * (r.s0 + r.s1)) for r in runs])
        half = np.array([0.5 * (r.s1 - r.s0) for r in runs])
        for i, a in enumerate(runs):
            near = (N[i + 1:] @ a.n < -np.cos(p["parallel_angle"])) & (
                np.linalg.norm(mid[i + 1:] - mid[i], axis=1) <= half[i + 1:] + half[i] + p["max_partition"])
            for j in i + 1 + np.flatnonzero(near):
                c = _pair_candidate(a, runs[j], p)
                if c is not None:
                    cands.append((c[0], i, int(j), c[1], c[2]))
    cands.sort(key=lambda x: (round(x[0], 4), x[1], x[2]))
    free = [[(r.s0, r.s1)] for r in runs]
    pairs = []
    for d, i, j, lo, hi in cands:
        avail = [(max(lo, a), min(hi, b)) for a, b in free[i] if min(hi, b) > max(lo, a)]
        for a0, a1 in avail:
            bs = sorted(_to_other(s, runs[i], runs[j]) for s in (a0, a1))
            for b0, b1 in free[j]:
                x0, x1 = max(bs[0], b0), min(bs[1], b1)
                if x1 - x0 < p["min_overlap"]:
                    continue
                s = sorted(_to_other(t, runs[j], runs[i]) for t in (x0, x1))
                pairs.append((i, j, s[0], s[1], d))
        for lo2, hi2 in [(q[2], q[3]) for q in pairs if q[0] == i and q[1] == j]:
            free[i] = _subtract(free[i], (lo2, hi2))
            bs = sorted(_to_other(s, runs[i], runs[j]) for s in (lo2, hi2))
            free[j] = _subtract(free[j], (bs[0], bs[1]))
    left = [(i, a, b) for i, iv in enumerate(free) for a, b in iv if b - a > p["max_partition"]]
    return pairs, left


def _span_of(run: _Run, lo: float, hi: float) -> list:
    """Face ids of ``run`` overlapping ``lo..hi``."""
    return [sp[0] for sp in run.spans if min(hi, sp[2]) - max(lo, sp[1]) > 0]
