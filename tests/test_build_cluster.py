"""``build --scheduler ADDRESS``: a building's room jobs on a Dask cluster (issue 18, "Speed and scale").

The same generated storey (pcrecon.synth.building, coarse scan) is built with the room
jobs on this process's threads and on a two-worker cluster of processes (the jobs'
points and models pickled across): the outputs must be the same bytes (report.json
apart from its timings), and the cluster must have run one task per room.  A wrong
address is one line, exit 2, and nothing written.
"""

from __future__ import annotations

import json

import pytest

from pcrecon import io
from pcrecon.cli import main
from pcrecon.synth.building import random_building, scan_building

pytest.importorskip("distributed")

OUTPUTS = ("model.ifc", "model.obj", "wireframe.dxf", "plan.png")


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    d = tmp_path_factory.mktemp("cluster")
    b = random_building(3, storeys=1, rooms=4)
    cloud, _ = scan_building(b, seed=0, step_deg=1.5)  # (coarse: ~120 k points, seconds per build)
    io.write(d / "storey.laz", cloud)
    assert main(["build", str(d / "storey.laz"), "-o", str(d / "local"), "--quiet"]) == 0
    return d


def _without_timings(path):
    def strip(o):
        if isinstance(o, dict):
            return {k: strip(v) for k, v in o.items() if k not in ("timing", "timing_s", "outdir")}
        return [strip(v) for v in o] if isinstance(o, list) else o

    return strip(json.loads(path.read_text()))


def test_room_jobs_on_a_cluster_give_the_same_outputs(scan):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        assert main(["build", str(scan / "storey.laz"), "-o", str(scan / "cluster"), "--quiet",
                     "--scheduler", cluster.scheduler_address]) == 0
        # (tasks that reached memory, i.e. ran on a worker, per key prefix)
        ran = {p: tp.state_counts["memory"] for p, tp in cluster.scheduler.task_prefixes.items()}
    report = _without_timings(scan / "cluster" / "report.json")
    assert report["stats"]["path"]["decision"] == "building"
    rooms = report["stats"]["rooms_found"]
    assert rooms >= 4 and ran.get("pcrecon-room", 0) == rooms, ran
    for name in OUTPUTS:
        assert (scan / "cluster" / name).read_bytes() == (scan / "local" / name).read_bytes(), name
    assert report == _without_timings(scan / "local" / "report.json")


def test_room_jobs_one_at_a_time_under_a_small_point_budget_give_the_same_outputs(scan, monkeypatch):
    # a budget below every room's size: each room job waits until it runs alone (the bound that keeps a
    # 100 M point building's peak memory down); the outputs cannot depend on which jobs overlapped
    from pcrecon.building import memory

    held = []
    hold = memory.PointBudget.hold

    def spy(self, k):
        held.append((self.limit, k))
        return hold(self, k)

    monkeypatch.setattr(memory, "ROOM_POINTS_IN_FLIGHT", 1_000)
    monkeypatch.setattr(memory.PointBudget, "hold", spy)
    assert main(["build", str(scan / "storey.laz"), "-o", str(scan / "budget"), "--quiet"]) == 0
    assert held and all(limit == 1_000 and k > limit for limit, k in held)
    for name in OUTPUTS:
        assert (scan / "budget" / name).read_bytes() == (scan / "local" / name).read_bytes(), name
    assert _without_timings(scan / "budget" / "report.json") == _without_timings(scan / "local" / "report.json")


def test_unreachable_scheduler_is_one_line_exit_2_nothing_written(scan, capsys):
    capsys.readouterr()
    out = scan / "nowhere"
    assert main(["build", str(scan / "storey.laz"), "-o", str(out), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "no Dask scheduler answers at tcp://127.0.0.1:9" in err and err.count("\n") == 1, err
    assert main(["build", str(scan / "storey.laz"), "-o", str(out), "--scheduler", "tcp://:x"]) == 2
    assert "scheduler address" in capsys.readouterr().err
    assert not out.exists()
