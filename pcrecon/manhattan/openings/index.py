"""Speed plumbing of the opening stage: reading the scan in chunks, the cell table, box queries.

The stage sees whole scans (millions of points).  The cloud is read once, in chunks of
CHUNK points on a few threads (numpy's kernels release the GIL), so the temporaries stay
in cache and no copy of the cloud is made.  A chunk point is assigned to the wall planes
whose neighbourhood it may fall in by one look-up in a small 2D table on the walls'
common frame (:class:`CellTable`: a rotation about z that makes them axis-parallel), and
only those candidates get the exact tests of the method (:meth:`WallPlane.select`).  The
sides of a candidate are refined on the original surface points within a few pixels of
it, found through bounding boxes of blocks of points (:class:`BlockIndex`: scans are
stored in scan order, so blocks are compact on the wall).

Nothing here decides anything about openings: results do not depend on CHUNK, SUB or the
number of threads (tests/test_openings.py).
"""

from __future__ import annotations

import threading

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud

CHUNK = 1 << 18  # cloud points per task (the later passes work on a group's part of a task)
SUB = 1 << 16  # cloud points per sub-chunk (its temporaries stay in L2)
BLOCK = 64  # points per bounding box of the local queries


def workers() -> int:
    """Threads to use (:func:`pcrecon.parallel.workers`; a name here so a test can pin it)."""
    from pcrecon.parallel import workers as shared

    return shared()


class Runner:
    """``map`` on a few threads (in order); serial for one worker or one item.

    The threads are the process's shared pool (:func:`pcrecon.parallel.executor`):
    no threads are started and joined per call.
    """

    def __init__(self, nw: int):
        from pcrecon.parallel import executor

        self._ex = executor(nw) if nw > 1 else None

    def map(self, fn, items) -> list:
        items = list(items)
        if self._ex is None or len(items) < 2:
            return [fn(it) for it in items]
        return list(self._ex.map(fn, items))

    def close(self) -> None:
        pass  # (the shared pool stays for the next pass)


class ScanColumns:
    """The scan as three coordinate columns, read chunk by chunk as contiguous float64."""

    def __init__(self, points, columns):
        if columns is not None:
            if points is not None:
                raise InvalidParameter("detect_openings: pass points or columns=(x, y, z), not both")
            cols = [np.asarray(c) for c in columns]
            if len(cols) != 3 or any(c.ndim != 1 for c in cols) or len({len(c) for c in cols}) != 1:
                raise InvalidPointCloud("detect_openings expects columns=(x, y, z): three 1-D arrays of one length")
            self.cols = [c if c.dtype in (np.float64, np.float32) else np.asarray(c, dtype=np.float64) for c in cols]
            self.pts = None
            self.n = len(cols[0])
            return
        pts = np.asarray(points)
        if pts.dtype not in (np.float64, np.float32):
            pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InvalidPointCloud(f"detect_openings expects points of shape (n, 3), got {pts.shape}")
        self.pts = pts
        self.n = len(pts)

    def chunk(self, a: int, b: int) -> tuple:
        if self.pts is not None:
            out = np.empty((3, b - a))
            np.copyto(out, self.pts[a:b].T)  # de-interleave (and widen float32)
            return out[0], out[1], out[2]
        return tuple(c[a:b] if (c.dtype == np.float64 and c.strides[0] == 8)
                     else np.ascontiguousarray(c[a:b], dtype=np.float64) for c in self.cols)



class CellTable:
    """Which groups a point may belong to: one look-up on its cell of the walls' common frame.

    The frame is z-rotated so that the walls are axis-parallel; each group's
    neighbourhood is then a rectangle (for a wall off the frame: its bounding
    rectangle), and a cell holds the *combination* of groups whose rectangles
    it touches, and for each whether the cell lies inside the rectangle (its
    points need only the height test) or on its border (all exact tests).
    Conservative: every point of a neighbourhood gets its group.
    """

    def __init__(self, groups: list):
        n0 = groups[0].n
        ang = float(np.arctan2(n0[1], n0[0]))
        ang = (ang + np.pi / 4) % (np.pi / 2) - np.pi / 4
        self.rot = abs(ang) > 1e-12
        self.c, self.s = (float(np.cos(ang)), float(np.sin(ang))) if self.rot else (1.0, 0.0)
        boxes, inner = [], []
        for G in groups:
            xy = G.region_xy()
            a = self.c * xy[:, 0] + self.s * xy[:, 1]
            b = self.c * xy[:, 1] - self.s * xy[:, 0]
            eps = 1e-6 + 1e-9 * float(np.abs(xy).max())
            boxes.append((a.min() - eps, a.max() + eps, b.min() - eps, b.max() + eps))
            # a wall on the frame: its rectangle is exact, cells well inside need no test
            na_ = self.c * G.n[0] + self.s * G.n[1]
            nb_ = self.c * G.n[1] - self.s * G.n[0]
            on = min(abs(na_), abs(nb_)) <= 1e-12
            inner.append((a.min() + eps, a.max() - eps, b.min() + eps, b.max() - eps) if on else None)
        boxes = np.asarray(boxes)
        alo, ahi = boxes[:, 0].min(), boxes[:, 1].max()
        blo, bhi = boxes[:, 2].min(), boxes[:, 3].max()
        h = max(0.01, np.sqrt((ahi - alo) * (bhi - blo) / float(1 << 20)), (ahi - alo) / 30000.0,
                (bhi - blo) / 30000.0)
        self.inv = 1.0 / h
        # one empty cell below and above the range (clipped points land there)
        self.a0, self.b0 = alo - h, blo - h
        self.na = int(np.floor((ahi - self.a0) * self.inv)) + 2
        self.nb = int(np.floor((bhi - self.b0) * self.inv)) + 2

        def classes(ax, x0, nc):
            # per cell and group: 0 outside, 1 border, 2 inside
            m = np.zeros((nc, len(groups)), dtype=np.int8)
            for gi in range(len(groups)):
                lo, hi = boxes[gi, 2 * ax], boxes[gi, 2 * ax + 1]
                i0 = max(int(np.floor((lo - x0) * self.inv)), 0)
                i1 = min(int(np.floor((hi - x0) * self.inv)), nc - 1)
                m[i0 : i1 + 1, gi] = 1
                if inner[gi] is not None:
                    j0 = max(int(np.ceil((inner[gi][2 * ax] - x0) * self.inv)), 0)
                    j1 = min(int(np.floor((inner[gi][2 * ax + 1] - x0) * self.inv)) - 1, nc - 1)
                    if j1 >= j0:
                        m[j0 : j1 + 1, gi] = 2
            return np.unique(m, axis=0, return_inverse=True)

        ua, ca = classes(0, self.a0, self.na)
        ub, cb = classes(1, self.b0, self.nb)
        pairs = np.minimum(ua[:, None, :], ub[None, :, :]).reshape(-1, len(groups))
        combos, pc = np.unique(pairs, axis=0, return_inverse=True)
        # combo 0 = no group (sorted first; the padding cells make it present)
        assert not combos[0].any() and combos[1:].any(axis=1).all()
        self.ncombo = len(combos)
        dt = np.uint8 if self.ncombo <= 256 else (np.uint16 if self.ncombo <= 65536 else np.int32)
        pc = pc.reshape(len(ua), len(ub)).astype(dt)
        self.table = pc[ca.reshape(-1)[:, None], cb.reshape(-1)[None, :]].reshape(-1)
        self.status = np.ascontiguousarray(combos.T.astype(np.int8))  # (group, combo) -> 0 / 1 / 2
        # per group: combos where its cells are inside, combos where they are on the border
        self.combos_of = [(np.flatnonzero(combos[:, gi] == 2).tolist(), np.flatnonzero(combos[:, gi] == 1).tolist())
                          for gi in range(len(groups))]

    def _cells(self, A, x0, nc, q, out):
        """Cell index along one axis into ``out`` (scratch ``q``); None for NaN/inf."""
        np.subtract(A, x0, out=q)
        q *= self.inv
        lo, hi = q.min(), q.max()
        if not (np.isfinite(lo) and np.isfinite(hi)) and not np.isfinite(A).all():
            return None
        if lo < 0:
            np.maximum(q, 0, out=q)
        if hi > nc - 1:
            np.minimum(q, nc - 1, out=q)
        np.copyto(out, q, casting="unsafe")  # truncation: floor of non-negative values
        return out

    def codes(self, X, Y):
        """Combination code of every point, or None when a coordinate is NaN/inf."""
        m = len(X)
        sc = scratch(m)
        if self.rot:
            A = np.multiply(X, self.c, out=sc.a[:m])
            A += np.multiply(Y, self.s, out=sc.q[:m])
            B = np.multiply(Y, self.c, out=sc.b[:m])
            B -= np.multiply(X, self.s, out=sc.q[:m])
        else:
            A, B = X, Y
        ia = self._cells(A, self.a0, self.na, sc.q[:m], sc.ia[:m])
        ib = self._cells(B, self.b0, self.nb, sc.q[:m], sc.ib[:m]) if ia is not None else None
        if ib is None:
            return None
        ia *= self.nb
        ia += ib
        return self.table[ia]


_SCRATCH = threading.local()


class Scratch:
    """Per-thread work arrays (float64 ``q``, ``a``, ``b``; index ``ia``, ``ib``) of one length."""

    __slots__ = ("q", "a", "b", "ia", "ib")

    def __init__(self, m: int):
        self.q, self.a, self.b = np.empty(m), np.empty(m), np.empty(m)
        self.ia, self.ib = np.empty(m, dtype=np.intp), np.empty(m, dtype=np.intp)


def scratch(m: int) -> Scratch:
    """This thread's work arrays of at least m elements (reused: no page faults per chunk)."""
    sc = getattr(_SCRATCH, "arrays", None)
    if sc is None or len(sc.q) < m:
        sc = Scratch(m)
        _SCRATCH.arrays = sc
    return sc


class BlockIndex:
    """Points kept in parts (columns s, t, ...), found by box queries.

    Bounding boxes of runs of BLOCK consecutive points: a scan is stored in
    scan order, so a block is a short piece of a scan line, compact on the wall.
    """

    def __init__(self, parts: list):
        self.parts = [q for q in parts if len(q[0])]
        self.ncol = len(parts[0]) if parts else 2
        boxes, refs, starts, ends = [], [], [], []
        for ci, q in enumerate(self.parts):
            s, t = q[0], q[1]
            st = np.arange(0, len(s), BLOCK)
            boxes.append(np.stack([np.minimum.reduceat(s, st), np.maximum.reduceat(s, st),
                                   np.minimum.reduceat(t, st), np.maximum.reduceat(t, st)]))
            refs.append(np.full(len(st), ci))
            starts.append(st)
            ends.append(np.minimum(st + BLOCK, len(s)))
        cat = lambda x, shape: np.concatenate(x, axis=-1) if x else np.zeros(shape)  # noqa: E731
        self.box = cat(boxes, (4, 0))
        self.ref = cat(refs, (0,)).astype(np.intp)
        self.start = cat(starts, (0,)).astype(np.intp)
        self.end = cat(ends, (0,)).astype(np.intp)

    def query(self, s0: float, s1: float, t0: float, t1: float) -> tuple:
        """The columns of the points with s0 <= s <= s1 and t0 <= t <= t1."""
        b = self.box
        hit = np.flatnonzero((b[1] >= s0) & (b[0] <= s1) & (b[3] >= t0) & (b[2] <= t1))
        if len(hit) == 0:
            return tuple(np.zeros(0) for _ in range(self.ncol))
        ref = self.ref[hit]
        cut = np.flatnonzero(np.diff(ref)) + 1
        cols: list = [[] for _ in range(self.ncol)]
        for hs in np.split(hit, cut):
            q = self.parts[self.ref[hs[0]]]
            idx = ranges(self.start[hs], self.end[hs])
            for k in range(self.ncol):
                cols[k].append(q[k][idx])
        out = [np.concatenate(c) if len(c) > 1 else c[0] for c in cols]
        m = (out[0] >= s0) & (out[0] <= s1) & (out[1] >= t0) & (out[1] <= t1)
        return tuple(c[m] for c in out)



def ranges(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(a, b)`` for the ranges (a, b), in order."""
    ln = ends - starts
    total = int(ln.sum())
    if len(ln) == 1:
        return np.arange(starts[0], ends[0])
    off = np.cumsum(ln) - ln  # first output position of each range
    out = np.ones(total, dtype=np.intp)
    nz = ln > 0
    st, of = starts[nz], off[nz]
    if len(st) == 0:
        return out[:0]
    out[0] = st[0]
    # at the first position of range k: jump from the end of range k-1 to its start
    out[of[1:]] = st[1:] - (st[:-1] + ln[nz][:-1] - 1)
    return np.cumsum(out, out=out)


def halves(gi: int, items: list) -> list:
    """Jobs ``(gi, items)`` for two threads: the items in two halves (one job when few)."""
    if len(items) < 4:
        return [(gi, items)] if items else []
    h = len(items) // 2
    return [(gi, items[:h]), (gi, items[h:])]

