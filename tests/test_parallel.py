"""pcrecon.parallel: chunked passes on the shared thread pool."""

import os
import signal
import sys

import numpy as np
import pytest

from pcrecon import parallel


def test_map_chunks_in_order_and_covering():
    n = 5 * parallel.CHUNK + 17
    parts = parallel.map_chunks(lambda i, j: (i, j), n)
    assert parts == parallel.chunks(n)
    assert parts[0][0] == 0 and parts[-1][1] == n


def test_map_items_in_order():
    assert parallel.map_items(lambda x: x * x, range(50)) == [x * x for x in range(50)]


def test_passes_share_one_pool():
    parallel.map_items(abs, [-1, 2])
    first = parallel.executor(parallel.workers())
    parallel.map_chunks(lambda i, j: j - i, 3 * parallel.CHUNK)
    assert parallel.executor(parallel.workers()) is first


def test_a_pass_inside_a_pass_runs_serially_without_deadlock():
    # a task of the pool that starts a pass of its own must not wait on the
    # pool's other (possibly busy) threads
    a = np.arange(4 * parallel.CHUNK, dtype=np.float64)

    def outer(k: int) -> float:
        return float(sum(parallel.map_chunks(lambda i, j: a[i:j].sum(), len(a)))) + k

    assert parallel.map_items(outer, range(8)) == [float(a.sum()) + k for k in range(8)]


def test_an_exception_in_a_task_is_raised_and_the_pool_still_works():
    def bad(i, j):
        raise ValueError("chunk failed")

    with pytest.raises(ValueError, match="chunk failed"):
        parallel.map_chunks(bad, 3 * parallel.CHUNK)
    assert parallel.map_items(lambda x: x + 1, [1, 2, 3]) == [2, 3, 4]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork")
def test_a_forked_child_gets_its_own_pool():
    # the parent's pool threads do not exist in a forked child (the build's
    # writer processes): a pass there must start threads of its own, not hang
    parallel.map_items(abs, range(8))  # (idle threads in the parent's pool)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - runs in the child
        signal.alarm(30)  # a hang fails the test instead of blocking it
        try:
            ok = parallel.map_items(lambda x: x * 2, range(10)) == [x * 2 for x in range(10)]
            os.write(w, b"1" if ok else b"0")
        finally:
            os._exit(0)
    os.close(w)
    _, status = os.waitpid(pid, 0)
    assert os.read(r, 1) == b"1" and status == 0
