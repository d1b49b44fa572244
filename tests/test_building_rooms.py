"""Storeys and rooms of generated buildings (issue 18): counts, footprint IoU and levels
against the generator's exact truth (pcrecon.synth.building), with and without stations;
the single-room path of ``build`` unchanged; bad input refused."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.building.evaluate import score
from pcrecon.building.reconstruct import plan_building, reconstruct_building
from pcrecon.errors import PcreconError, ReconstructionError
from pcrecon.synth.building import random_building, scan_building

#: coarse scans: a few seconds per building
STEP = 1.5


@pytest.fixture(scope="module")
def storey():
    b = random_building(3, storeys=1, rooms=4)
    cloud, st = scan_building(b, seed=0, step_deg=STEP)
    return b, cloud, st - cloud.offset


@pytest.mark.parametrize("with_stations", [True, False])
def test_storey_rooms_match_truth(storey, with_stations):
    b, cloud, st = storey
    res = reconstruct_building(cloud, stations=st if with_stations else None)
    s = score(res, b.truth)
    assert s.rooms_found == s.rooms_true == len(b.truth.rooms)
    assert (s.merged, s.split, s.dropped, s.spurious) == (0, 0, 0, 0)
    assert s.min_room_iou >= 0.95
    assert s.max_corner_rmse <= 0.01
    assert all(abs(e) < 0.01 for e in s.storey_elevation_errors)
    # ids are storey-ordered and names follow them
    assert [r.id for r in res.rooms] == list(range(len(res.rooms)))
    assert all(r.name.startswith("00.") for r in res.rooms)


def test_two_storeys_levels_and_rooms():
    b = random_building(7, storeys=2, rooms=4)
    cloud, st = scan_building(b, seed=0, step_deg=STEP)
    res = reconstruct_building(cloud, stations=st - cloud.offset)
    s = score(res, b.truth)
    assert s.storeys_found == s.storeys_true == 2
    assert max(abs(e) for e in s.storey_elevation_errors) < 0.01
    assert s.rooms_found == s.rooms_true
    assert (s.merged, s.split, s.dropped) == (0, 0, 0)
    assert np.median([r.iou for r in s.rooms]) >= 0.95


def test_three_storeys_found_with_and_without_stations():
    b = random_building(4, storeys=3, rooms=4)
    cloud, st = scan_building(b, seed=0, step_deg=2.0)
    truth = [s.elevation for s in b.truth.storeys]
    for stations in (st - cloud.offset, None):
        plan = plan_building(cloud.xyz, None, stations)
        assert len(plan.storeys) == 3
        assert np.allclose([s.elevation for s in plan.storeys], truth, atol=0.01)
        # every point of a storey's cloud lies between its cuts, slabs cut in their middle
        for lo, hi in zip(plan.storeys[:-1], plan.storeys[1:]):
            assert lo.elevation < hi.z_lo < hi.elevation


def test_deterministic(storey):
    _, cloud, st = storey
    a = plan_building(cloud.xyz, None, st)
    b = plan_building(cloud.xyz, None, st)
    assert np.array_equal(a.room_of, b.room_of)


def _wall_cloud(n=20000, seed=0):
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(0, 8, n), rng.normal(0, 0.002, n), rng.uniform(0, 3, n)]


def test_single_wall_refused():
    from pcrecon.cloud import PointCloud

    with pytest.raises(ReconstructionError, match="no floor with a ceiling"):
        plan_building(_wall_cloud())
    from pcrecon.workflows.build import reconstruct_scan

    with pytest.raises(PcreconError):
        reconstruct_scan(PointCloud(_wall_cloud()))


def test_build_returns_building_without_writing(storey, tmp_path):
    from pcrecon.building.model import Building
    from pcrecon.workflows.build import build

    _, cloud, st = storey
    res = build(cloud, tmp_path / "out", write=False, stations=st + cloud.offset)
    assert isinstance(res, Building)
    assert res.stats["path"]["decision"] == "building"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sample", ["office", "hallway", "stairway"])
def test_single_room_samples_take_todays_path(sample, tmp_path):
    """A one-room scan gives today's outputs byte for byte (forced single room = today's code)."""
    import json
    from pathlib import Path

    from pcrecon.workflows.build import build

    scan = Path(__file__).resolve().parents[1] / "samples" / f"{sample}.laz"
    a = build(scan, tmp_path / "auto", ifc=True)
    b = build(scan, tmp_path / "forced", ifc=True, single_room=True)
    assert a.stats["path"]["decision"] == "single room"
    for name in ("model.obj", "wireframe.dxf", "plan.png", "model.ifc"):
        assert (tmp_path / "auto" / name).read_bytes() == (tmp_path / "forced" / name).read_bytes(), name

    def strip(d):
        st = d["stats"]
        for k in ("timing", "path"):
            st.pop(k, None)
        return {k: v for k, v in d.items() if k not in ("timing", "timing_s", "extra")}

    ra = json.loads((tmp_path / "auto" / "report.json").read_text())
    rb = json.loads((tmp_path / "forced" / "report.json").read_text())
    assert strip(ra) == strip(rb)


def test_room_seen_only_through_its_doorway_is_partial_not_merged():
    b = random_building(2, storeys=1, rooms=4, drop_station=True)
    cloud, st = scan_building(b, seed=0, step_deg=STEP)
    res = reconstruct_building(cloud, stations=st - cloud.offset)
    s = score(res, b.truth)
    from shapely.geometry import Polygon

    partial = [r for r in res.rooms if r.observed == "partial"]
    assert len(partial) == 1
    # what was seen of it lies inside the room without a station (modelled as far as seen)
    unscanned = [r for r in b.truth.rooms if not r.has_station]
    seen = Polygon(partial[0].footprint)
    assert seen.intersection(Polygon(unscanned[0].footprint)).area >= 0.9 * seen.area
    # every scanned room is found whole: the unscanned one was not merged into a neighbour
    assert s.merged == 0
    assert all(r.iou >= 0.9 for r in s.rooms if r.has_station)


def test_rooms_in_parallel_or_serially_give_the_same_building(storey, monkeypatch):
    import pcrecon.parallel as par

    _, cloud, st = storey
    a = reconstruct_building(cloud, stations=st)
    monkeypatch.setattr(par, "workers", lambda: 1)
    b = reconstruct_building(cloud, stations=st)
    assert [r.name for r in a.rooms] == [r.name for r in b.rooms]
    for ra, rb in zip(a.rooms, b.rooms):
        assert np.array_equal(ra.footprint, rb.footprint)
        assert np.array_equal(ra.model.solid.vertices, rb.model.solid.vertices)
