"""Wall frames: a face's (u, v, n) frame, coplanar face groups, the wall plane of a group.

A wall plane is one or more coplanar faces (the reconstruction may split one wall into
several rectangles at ceiling steps); its image and points are in the plane's frame:
``s`` along the wall (``u``), ``t`` up (``v``), ``d`` the distance from the plane into
the room (``n``).
"""

from __future__ import annotations

import numpy as np

from pcrecon.model import WallFace

#: m, points are selected up to buffer + this in front of a face: the wall surface may lie
#: in front of the model's face (a face put inside a wall that is mostly holes: Duplex's
#: stacked windows, 22-29 cm), and the surface fit looks for it there
FRONT_REACH = 0.30


def face_frame(face: WallFace) -> tuple:
    """Unit vectors (u along the wall, v up, n into the room) and the origin corner."""
    c = np.asarray(face.corners, dtype=np.float64)
    n = np.asarray(face.normal, dtype=np.float64).copy()
    n[2] = 0.0
    n /= np.linalg.norm(n)
    v = np.array([0.0, 0.0, 1.0])
    u = c[1] - c[0]
    u = u - n * (u @ n)
    u[2] = 0.0
    if np.linalg.norm(u) < 1e-9:
        u = np.cross(v, n)
    u /= np.linalg.norm(u)
    return u, v, n, c[0]


def coplanar_groups(faces: tuple) -> list:
    """Indices of faces grouped by plane (same normal, same offset within 3 cm)."""
    groups: list = []
    keys: list = []
    for i, f in enumerate(faces):
        u, v, n, o = face_frame(f)
        off = float(o @ n)
        for g, (gn, goff) in zip(groups, keys):
            if gn @ n > 0.9999 and abs(goff - off) < 0.03:
                g.append(i)
                break
        else:
            groups.append([i])
            keys.append((n, off))
    return groups


def exact_axis(w: np.ndarray):
    """k when ``w`` is exactly +-e_k (k = 0, 1): then a dot product with it is one difference."""
    for k in (0, 1):
        if abs(w[k]) == 1.0 and w[1 - k] == 0.0 and w[2] == 0.0:
            return k
    return None


class WallPlane:
    """One wall plane (its coplanar faces): frame, outline and the tests of its neighbourhood."""

    def __init__(self, faces: list, p):
        self.faces = faces
        u, v, n, o = face_frame(faces[0])
        self.u, self.v, self.n, self.o = u, v, n, o
        rects = []
        for f in faces:
            c = np.asarray(f.corners, dtype=np.float64) - o
            s_ = c @ u
            t_ = c @ v
            rects.append((float(s_.min()), float(s_.max()), float(t_.min()), float(t_.max()), f.id))
        self.rects = rects
        self.smin = min(r[0] for r in rects)
        self.smax = max(r[1] for r in rects)
        self.tmin = min(r[2] for r in rects)
        self.tmax = max(r[3] for r in rects)
        buffer = float(p.buffer)
        depth = float(p.max_wall_thickness)
        margin = 0.05
        # the room-side half space in front of / behind the plane, cut to the group's extent
        self.dlo, self.dhi = -depth - 0.1, buffer + FRONT_REACH
        self.slo, self.shi = self.smin - margin, self.smax + margin
        self.tlo, self.thi = self.tmin - margin, self.tmax + margin
        self.nax = exact_axis(n)
        self.uax = exact_axis(u)

    def select(self, X, Y, Z, idx, n_inside: int, zlo: float, zhi: float) -> tuple:
        """(s, t, d) of the chunk points ``idx`` in the neighbourhood: d = (p - o).n, ...

        The first ``n_inside`` points are known to pass the tests on d and s;
        ``zlo``, ``zhi``: the chunk's height range (the t test is skipped when
        it lies inside).
        """
        o, n, u = self.o, self.n, self.u
        t = Z[idx]
        t -= o[2]  # v = +z
        if self.nax is not None and self.uax is not None:
            C = (X, Y)
            d = C[self.nax][idx]
            d -= o[self.nax]
            if n[self.nax] < 0:
                np.negative(d, out=d)
            s = C[self.uax][idx]
            s -= o[self.uax]
            if u[self.uax] < 0:
                np.negative(s, out=s)
        else:
            dx = X[idx] - o[0]
            dy = Y[idx] - o[1]
            d = dx * n[0] + dy * n[1]
            s = dx * u[0]
            dy *= u[1]
            s += dy
        keep = None
        if not (zlo - o[2] > self.tlo and zhi - o[2] < self.thi):
            keep = (t > self.tlo) & (t < self.thi)
        if n_inside < len(idx):
            db, sb = d[n_inside:], s[n_inside:]
            kb = (db > self.dlo) & (db < self.dhi) & (sb > self.slo) & (sb < self.shi)
            if keep is None:
                keep = np.ones(len(idx), dtype=bool)
                keep[n_inside:] = kb
            else:
                keep[n_inside:] &= kb
        if keep is not None and not keep.all():
            k = np.flatnonzero(keep)
            s, t, d = s[k], t[k], d[k]
        return s, t, d

    def region_xy(self) -> np.ndarray:
        """The four xy corners of the selected neighbourhood (a rectangle in plan)."""
        o, n, u = self.o[:2], self.n[:2], self.u[:2]
        return np.array([o + s * u + d * n for s in (self.slo, self.shi) for d in (self.dlo, self.dhi)])


def owner(rects: list, sc: float, tc: float) -> int:
    """Id of the face rectangle containing (sc, tc), else the nearest one."""
    best, bd = rects[0][4], np.inf
    for (s0, s1, t0, t1, fid) in rects:
        ds = max(s0 - sc, 0.0, sc - s1)
        dt = max(t0 - tc, 0.0, tc - t1)
        dist = np.hypot(ds, dt)
        if dist < bd:
            best, bd = fid, dist
    return int(best)


def floor_below(floors: list, z_origin: float, t0c: float, rects: list, sc: float, tol: float):
    """Wall-frame height of the floor the hole reaches, or None (a window).

    Candidate floors: the floor levels, and the bottom of the face rectangle
    under the hole (the interior solid's floor there).
    """
    cands = [fl - z_origin for fl in floors]
    for (s0, s1, t0, t1, _) in rects:
        if s0 - 1e-6 <= sc <= s1 + 1e-6:
            cands.append(t0)
    best = None
    for ft in cands:
        if ft - tol <= t0c <= ft + tol and (best is None or abs(t0c - ft) < abs(t0c - best)):
            best = ft
    return best

