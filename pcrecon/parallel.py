"""Chunked, threaded passes over big point arrays.

numpy's element-wise kernels release the GIL, so two threads working on
separate cache-sized chunks of a 10 M point array use both cores of a small
machine and keep their temporaries in cache (an (n, 3) float64 temporary of a
whole scan is hundreds of MB of memory traffic per operation).  This is the
one place that decides chunk size and thread count.
"""

from __future__ import annotations

import os
from typing import Callable, Sequence

#: points per chunk: a few (chunk,) float64 temporaries fit in L2/L3
CHUNK = 1 << 17


def workers() -> int:
    """Threads to use: the CPUs this process may run on (at most 8)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    return max(1, min(8, n))


def chunks(n: int, chunk: int = CHUNK) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` covering ``range(n)`` in order."""
    return [(s, min(n, s + chunk)) for s in range(0, n, chunk)]


def map_chunks(fn: Callable[[int, int], object], n: int, chunk: int = CHUNK) -> Sequence:
    """``[fn(start, stop) for each chunk]``, in chunk order, on :func:`workers` threads.

    ``fn`` must only write to disjoint slices of shared outputs (or return its
    result); the order of the returned list is the chunk order, so reductions
    over it are deterministic.
    """
    parts = chunks(n, chunk)
    nw = workers()
    if nw == 1 or len(parts) < 2:
        return [fn(s, e) for s, e in parts]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=min(nw, len(parts))) as pool:
        return list(pool.map(lambda se: fn(*se), parts))


def map_items(fn: Callable, items) -> list:
    """``[fn(x) for x in items]`` on :func:`workers` threads, in order."""
    items = list(items)
    nw = workers()
    if nw == 1 or len(items) < 2:
        return [fn(x) for x in items]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=min(nw, len(items))) as pool:
        return list(pool.map(fn, items))
