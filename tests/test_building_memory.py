"""The bounded-memory passes of a building run give exactly the whole-array results (issue 18, scale)."""

import threading
import time

import numpy as np

from pcrecon.building.memory import PointBudget, room_indices, seeded_sample


def test_seeded_sample_is_the_whole_draw_in_chunks():
    xyz = np.random.default_rng(3).normal(size=(100_003, 3))
    for m, seed in [(1_000, 0), (37_000, 5), (99_999, 2)]:
        keep = np.random.default_rng(seed).random(len(xyz)) < m / len(xyz)
        want = np.compress(keep, xyz, axis=0)
        got = seeded_sample(xyz, m, seed, chunk=4_099)  # (chunks that do not divide n)
        assert got.shape == want.shape and np.array_equal(got, want)
        assert abs(len(got) - m) < 5 * np.sqrt(m)
    assert seeded_sample(xyz, 200_000, 0) is xyz


def test_room_indices_are_the_stable_argsort_slices():
    rng = np.random.default_rng(1)
    room_of = rng.integers(-1, 7, size=50_001).astype(np.int32)
    room_of[room_of == 4] = -1  # (a room with no point)
    order = np.argsort(room_of, kind="stable")
    bounds = np.searchsorted(room_of[order], np.arange(8 + 1))
    got = room_indices(room_of, 8, chunk=3_001)
    assert len(got) == 8
    for r in range(8):
        want = order[bounds[r]: bounds[r + 1]]
        assert got[r].dtype == np.int32 and np.array_equal(got[r], want)
    assert len(got[4]) == 0 and len(got[7]) == 0


def test_point_budget_never_holds_more_than_its_limit():
    budget, peak, lock = PointBudget(10), [0], threading.Lock()

    def job(k):
        with budget.hold(k):
            with lock:
                peak[0] = max(peak[0], budget.used)
            time.sleep(0.01)

    threads = [threading.Thread(target=job, args=(k,)) for k in (6, 6, 3, 25, 4, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(5)
    assert not any(t.is_alive() for t in threads)  # (a job over the limit runs alone, never waits forever)
    assert budget.used == 0 and 0 < peak[0] <= 10
