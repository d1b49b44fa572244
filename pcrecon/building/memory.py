"""Memory of a building run that grows with the scan: bounded passes over the whole cloud (issue 18).

A building of 100 M points is (n, 3) float64 coordinates (24 bytes a point, 2.4 GB) read
once and kept; everything else a build holds per point of the whole scan is here, kept
small and exact (the results are those of the whole-array code they replace):

- :func:`seeded_sample`: the seeded Bernoulli sample ``xyz[rng.random(n) < m / n]`` drawn
  in chunks (the whole draw was 8 bytes a point, its mask one more);
- :func:`room_indices`: each room's point indices, int32, rooms only (a stable argsort of
  the room labels was an int64 of every point, 8 bytes, kept through the room jobs);
- :class:`PointBudget`: room jobs running at once hold at most this many points between
  them (a room's job copies its points, 24 bytes, and the single-room method needs ~90 bytes
  a point more; two big rooms on two threads were the build's peak); a room bigger than the
  budget runs alone.

Peak resident memory of ``build`` (bench/bench_build_memory.py, BENCHMARKS.md): base
(~150 MB of libraries) + ~32 bytes a point of the scan (coordinates, room labels, room
indices) + ~115 bytes a point of the rooms in flight.
"""

from __future__ import annotations

import threading

import numpy as np

#: points of a seeded draw at a time: 8 MB of float64 draws, the mask 1 MB
SAMPLE_CHUNK = 1 << 20
#: points the room jobs running at once may hold between them: ~115 bytes a point in
#: flight (copy + single-room method) is ~1.8 GB; a smaller scan's rooms never wait
ROOM_POINTS_IN_FLIGHT = 16_000_000


def seeded_sample(xyz: np.ndarray, m: int, seed: int, chunk: int = SAMPLE_CHUNK) -> np.ndarray:
    """``xyz[default_rng(seed).random(n) < m / n]`` (all of ``xyz`` when ``n <= m``), in chunks.

    The generator's doubles are drawn in sequence, so the chunks' draws are the whole
    draw's: the same rows, in input order.
    """
    n = len(xyz)
    if n <= m:
        return xyz
    rng = np.random.default_rng(seed)
    rate = m / n
    parts = [np.compress(rng.random(min(chunk, n - s)) < rate, xyz[s: s + chunk], axis=0)
             for s in range(0, n, chunk)]
    return np.concatenate(parts) if parts else xyz[:0]


def room_indices(room_of: np.ndarray, n_rooms: int, chunk: int = 1 << 22) -> list[np.ndarray]:
    """Point indices (ascending, int32 when they fit) of each room ``0 .. n_rooms - 1`` of ``room_of``.

    Equal to the slices of ``np.argsort(room_of, kind="stable")`` between the rooms'
    bounds; built chunk by chunk, so nothing of the size of the scan is made but the
    indices of the rooms' points.
    """
    n = len(room_of)
    dtype = np.int32 if n < 2**31 else np.int64
    counts = np.bincount(room_of[room_of >= 0], minlength=n_rooms) if n else np.zeros(n_rooms, dtype=np.int64)
    out = [np.empty(int(c), dtype=dtype) for c in counts[:n_rooms]]
    fill = np.zeros(n_rooms, dtype=np.int64)
    for s in range(0, n, chunk):
        lab = room_of[s: s + chunk]
        order = np.argsort(lab, kind="stable")
        sl = lab[order]
        bounds = np.searchsorted(sl, np.arange(n_rooms + 1))
        for r in np.flatnonzero(np.diff(bounds)):
            part = order[bounds[r]: bounds[r + 1]] + s
            out[r][fill[r]: fill[r] + len(part)] = part
            fill[r] += len(part)
    return out


class PointBudget:
    """At most ``limit`` points held by the room jobs running at once (see the module doc).

    ``with budget.hold(k):`` waits until ``k`` more points fit (a job of more than ``limit``
    waits until it is alone).  Which jobs overlap changes only when they run, never a result.
    """

    def __init__(self, limit: int | None = None) -> None:
        self.limit = int(ROOM_POINTS_IN_FLIGHT if limit is None else limit)  # (read when made: a test may lower it)
        self.used = 0
        self.cv = threading.Condition()

    def hold(self, k: int):
        return _Held(self, min(int(k), self.limit))


class _Held:
    def __init__(self, budget: PointBudget, k: int) -> None:
        self.b, self.k = budget, k

    def __enter__(self):
        with self.b.cv:
            self.b.cv.wait_for(lambda: self.b.used + self.k <= self.b.limit)
            self.b.used += self.k
        return self

    def __exit__(self, *exc) -> None:
        with self.b.cv:
            self.b.used -= self.k
            self.b.cv.notify_all()
