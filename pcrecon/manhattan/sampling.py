"""Seeded samples of a scan and box tests over it: the performance plumbing of the
Manhattan stages (:mod:`pcrecon.manhattan.reconstruct`), kept out of the algorithm modules.

A run draws one uniform number per point and seed, once; every sample of the run is
the points whose draw is below its rate, so samples are nested and the same points
of the scan and of its rotated copy.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np

_UNIFORM: dict = {}
_UNIFORM_LOCK = threading.Lock()
#: largest sample drawn through the cached index (bigger ones compare all n draws)
_SAMPLE_CAP = 1_000_000


def sample(xyz: np.ndarray, m: int, seed: int) -> np.ndarray:
    # Seeded Bernoulli sample of about m points, in input order (O(n), unlike
    # a permutation).  One uniform draw per (length, seed) is reused, so the
    # samples of one run are nested, and samples of the scan and of its
    # rotated copy (same length) are the same points.  The indices and draws
    # below the largest rate are kept: later samples cost O(m), not O(n).
    # Samples of the cached array are read-only and shared between callers.
    n = len(xyz)
    if n <= m:
        return xyz
    key = (n, seed)
    with _UNIFORM_LOCK:  # (the pose search starts on a second thread)
        if key not in _UNIFORM:
            if len(_UNIFORM) >= 4:  # a few lengths per run (scan, voxel centroids, ...)
                _UNIFORM.pop(next(iter(_UNIFORM)))
            u = np.random.default_rng(seed).random(n, dtype=np.float32)
            idx = np.flatnonzero(u < min(1.0, _SAMPLE_CAP / n))
            _UNIFORM[key] = (u, idx, u[idx], [None, None, {}])
        u, idx, u_sub, rows = _UNIFORM[key]
        if m > _SAMPLE_CAP:
            return xyz[u < m / n]
        if rows[0] is None or rows[0]() is not xyz:
            # The rows of the largest sample, gathered once per array: the
            # smaller samples of the same array are then sequential selections
            # from it, not random gathers over the whole scan (on a 3.6 M point
            # scan the gathers cost ~0.1 s).  Rows of other arrays of the same
            # length (the scan rotated) are gathered directly.  (A weak
            # reference: the cache must not keep a scan alive, and its rows
            # go when the scan goes.)
            if rows[0] is not None and rows[0]() is not None:
                return xyz.take(idx[u_sub < m / n], axis=0)
            sub = frozen(xyz.take(idx, axis=0))  # (take: a row gather ~2x faster than xyz[idx])
            rows[:] = [weakref.ref(xyz, lambda _, rows=rows: rows.__setitem__(slice(None), [None, None, {}])),
                       sub, {}]
        sub, done = rows[1], rows[2]
        if m in done:  # the same sample again (a run asks for each size two or three times)
            return done[m]
    keep = u_sub < m / n
    # all rows of the largest sample: the rows themselves, not a copy of them
    out = sub if keep.all() else frozen(np.compress(keep, sub, axis=0))
    with _UNIFORM_LOCK:
        return done.setdefault(m, out)


def frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def in_box(P: np.ndarray, lo: np.ndarray, hi: np.ndarray, axes=(0, 1, 2)) -> np.ndarray:
    # Column-wise box test: avoids the (n, 3) temporaries of np.all(P >= lo ...).
    m = np.ones(len(P), dtype=bool)
    for ax in axes:
        c = P[:, ax]
        m &= c >= lo[ax]
        m &= c <= hi[ax]
    return m


def count_in_box(cols: tuple, lo: np.ndarray, hi: np.ndarray) -> int:
    # points of the (x, y, z) columns inside the box, chunk by chunk
    from pcrecon.parallel import map_chunks

    def part(i: int, j: int) -> int:
        m = np.ones(j - i, dtype=bool)
        for ax, c in enumerate(cols):
            m &= c[i:j] >= lo[ax]
            m &= c[i:j] <= hi[ax]
        return int(np.count_nonzero(m))

    return int(sum(map_chunks(part, len(cols[0]))))
