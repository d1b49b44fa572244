"""Chunked, threaded passes over big point arrays.

numpy's element-wise kernels release the GIL, so two threads working on
separate cache-sized chunks of a 10 M point array use both cores of a small
machine and keep their temporaries in cache (an (n, 3) float64 temporary of a
whole scan is hundreds of MB of memory traffic per operation).  This is the
one place that decides chunk size and thread count.
"""

from __future__ import annotations

import os
import threading
from typing import Callable, Sequence

#: points per chunk: a few (chunk,) float64 temporaries fit in L2/L3
CHUNK = 1 << 17

_POOL_LOCK = threading.Lock()
#: (process id, size, executor) of the shared pool, made on first use
_POOL: list = [None, 0, None]
_IN_POOL = threading.local()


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


def _mark_pool_thread() -> None:
    _IN_POOL.active = True


def executor(nw: int):
    """The process's shared pool of ``nw`` (or more) threads, or None inside one of its tasks.

    One pool for every pass instead of one per call: a build makes ~40
    threaded passes, many over samples of 1e5 points that take a millisecond,
    and starting and joining fresh threads costs more than that, up to tens
    of milliseconds while another thread holds the GIL (each start and each
    join waits for a GIL hand-over).  A task of the pool that calls a pass
    again gets None (its caller runs it serially): waiting on the same pool
    from inside it could deadlock.  A forked child (the build's writer
    processes) gets a pool of its own: the parent's threads are not copied.
    """
    if getattr(_IN_POOL, "active", False):
        return None
    from concurrent.futures import ThreadPoolExecutor

    with _POOL_LOCK:
        pid, size, pool = _POOL
        if pool is None or pid != os.getpid() or size < nw:
            if pool is not None and pid == os.getpid():
                pool.shutdown(wait=False)
            pool = ThreadPoolExecutor(max_workers=nw, thread_name_prefix="pcrecon-pass",
                                      initializer=_mark_pool_thread)
            _POOL[:] = [os.getpid(), nw, pool]
        return pool


def map_chunks(fn: Callable[[int, int], object], n: int, chunk: int = CHUNK) -> Sequence:
    """``[fn(start, stop) for each chunk]``, in chunk order, on :func:`workers` threads.

    ``fn`` must only write to disjoint slices of shared outputs (or return its
    result); the order of the returned list is the chunk order, so reductions
    over it are deterministic.
    """
    parts = chunks(n, chunk)
    nw = workers()
    pool = executor(nw) if nw > 1 and len(parts) > 1 else None
    if pool is None:
        return [fn(s, e) for s, e in parts]
    return list(pool.map(lambda se: fn(*se), parts))


def map_items(fn: Callable, items) -> list:
    """``[fn(x) for x in items]`` on :func:`workers` threads, in order."""
    items = list(items)
    nw = workers()
    pool = executor(nw) if nw > 1 and len(items) > 1 else None
    if pool is None:
        return [fn(x) for x in items]
    return list(pool.map(fn, items))
