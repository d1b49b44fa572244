"""Storeys and rooms of generated buildings (issue 18): counts, footprint IoU and levels
against the generator's exact truth (pcrecon.synth.building), with and without stations;
the single-room path of ``build`` unchanged; bad input refused."""

from __future__ import annotations

from pathlib import Path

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


def _plan_rooms_scored(plan, offset, truth):
    """The plan's room regions (free-space outlines, no room model) scored against the truth."""
    from pcrecon.building.model import Building, Room, Storey
    from pcrecon.building.reconstruct import region_outline

    rooms, storeys = [], []
    for k, (s, sp) in enumerate(zip(plan.storeys, plan.splits)):
        top = max(s.ceilings)
        ids = []
        for lab in range(1, sp.count + 1):
            fp = region_outline(sp, lab)
            ids.append(len(rooms))
            rooms.append(Room(len(rooms), f"{k:02d}.{lab:02d}", k, fp, float(s.elevation), float(top), None,
                              sp.stations[lab - 1], "partial" if sp.partial[lab - 1] else "full"))
        storeys.append(Storey(k, f"{k:02d}", float(s.elevation), float(top - s.elevation), tuple(ids)))
    b = Building(tuple(storeys), tuple(rooms), (), (), (), (), np.asarray(offset, float), None, {}, {}, ())
    return score(b, truth)


@pytest.mark.parametrize("with_stations", [True, False])
def test_long_corridor_one_room_with_and_without_stations(with_stations):
    """Tuning seed 0: 13 rooms off a 1.4 m corridor 20 m long, scanned from three stations in it (its
    middle seen as floor/ceiling rings a metre apart).  The corridor used to come out in pieces (split
    at its stations, or at its unseen middle) and, without stations, a room was dropped."""
    b = random_building(0)
    cloud, st = scan_building(b, seed=0, step_deg=1.0, stations=with_stations)
    plan = plan_building(cloud.xyz, None, None if st is None else st - cloud.offset)
    s = _plan_rooms_scored(plan, cloud.offset, b.truth)
    assert s.rooms_found == s.rooms_true == 15
    assert (s.merged, s.split, s.dropped, s.spurious) == (0, 0, 0, 0)
    # free-space regions stop a widened wall cell or two short of each face (0.8-0.9 IoU before the
    # room models; the narrow corridor loses most)
    assert min(r.iou for r in s.rooms) >= 0.75
    assert np.median([r.iou for r in s.rooms]) >= 0.82
    assert s.observed_flag_errors == 0


def test_dotted_wall_closed_at_any_angle_doorway_kept():
    """A wall at 68 degrees seen as dots 0.15-0.28 m apart is closed; its 0.8 m doorway stays open."""
    import cv2

    from pcrecon.building import free_space as F
    from pcrecon.geometry.grids import disk

    cell, n = 0.05, 200
    img = np.zeros((n, n), np.uint8)
    u = np.array([np.cos(np.radians(68)), np.sin(np.radians(68))])
    rng = np.random.default_rng(0)
    t, dots = 0.0, []
    while t < 8.0:
        if not 2.9 <= t <= 3.9:  # the doorway
            dots.append(t)
        t += rng.uniform(0.15, 0.28)
    for t in dots:
        i, j = (np.array([1.0, 1.0]) + t * u) / cell
        img[int(i), int(j)] = 1
    wall = cv2.dilate(img, disk(F.WALL_WIDEN))
    closed = F._close_along_lines(wall, int(round(0.5 / cell))).astype(bool)

    n_raw, _ = cv2.connectedComponents(wall, connectivity=8)
    n_closed, lab = cv2.connectedComponents(closed.astype(np.uint8), connectivity=8)
    assert n_raw - 1 > 15 and n_closed - 1 == 2  # two wall pieces, one each side of the doorway
    jambs = (max(t for t in dots if t < 3.4), min(t for t in dots if t > 3.4))
    assert jambs[1] - jambs[0] >= 0.9
    ends = [(np.array([1.0, 1.0]) + t * u) / cell for t in jambs]
    assert lab[int(ends[0][0]), int(ends[0][1])] != lab[int(ends[1][0]), int(ends[1][1])]
    # closing fills the gaps, it does not widen the wall
    assert closed.sum() < 1.5 * (8.0 / cell) * (2 * F.WALL_WIDEN + 1)


def _corridor_maps(angle_deg: float, raw_along: tuple, width: float, cell: float = 0.05):
    """A corridor ``width`` wide at ``angle_deg`` cut across at u = 0 into labels 1 / 2, the widened
    apart map over the whole cut (what a sign or a soffit at one end, widened and closed, gives),
    the raw evidence over the cut only where ``raw_along`` (v range across the corridor, m)."""
    n = int(8.0 / cell)
    i, j = np.mgrid[0:n, 0:n]
    p = (np.stack([i, j], -1) + 0.5) * cell - 4.0
    a = np.radians(angle_deg)
    u = p @ np.array([np.cos(a), np.sin(a)])
    v = p @ np.array([-np.sin(a), np.cos(a)])
    free = (np.abs(v) < 0.5 * width) & (np.abs(u) < 3.0)
    labels = np.where(free, np.where(u < 0, 1, 2), 0).astype(np.int32)
    apart = np.abs(u) < 0.15
    raw = (np.abs(u) < 0.04) & (v >= raw_along[0]) & (v <= raw_along[1])
    return labels, apart, free, raw


@pytest.mark.parametrize("angle", [0.0, 68.0])
def test_corridor_cut_without_a_lintel_along_it_is_merged_doorway_kept(angle):
    """The real storey's corridor (multiroom_floor_sample2) was cut in two at a bend: a soffit at one
    end of the cut and a sign at the other, widened and closed, covered the whole cut.  A cut with raw
    evidence above the door heads along under LINTEL_COVER of its length is open; a doorway's lintel,
    seen along all of it, keeps its two rooms apart, and so does a long cut (a wall seen sparsely)."""
    from pcrecon.building import rooms as R

    cell = 0.05
    labels, apart, free, raw = _corridor_maps(angle, (0.3, 0.5), 0.95)
    out = R._merge_open_necks(labels, apart, free, 0.5, cell, 0.5, None, 1.1, raw, 0.2)
    assert len(np.unique(out[out > 0])) == 1
    labels, apart, free, raw = _corridor_maps(angle, (-0.5, 0.5), 0.95)
    out = R._merge_open_necks(labels, apart, free, 0.5, cell, 0.5, None, 1.1, raw, 0.2)
    assert len(np.unique(out[out > 0])) == 2
    # without the raw evidence the widened maps alone decide (as before)
    out = R._merge_open_necks(labels, apart, free, 0.5, cell, 0.5, None, 1.1, None, 0.2)
    assert len(np.unique(out[out > 0])) == 2
    # a cut longer than the widest doorway under widened evidence stays apart even with sparse raw evidence
    labels, apart, free, raw = _corridor_maps(angle, (0.5, 0.9), 2.0)
    out = R._merge_open_necks(labels, apart, free, 0.5, cell, 0.5, None, 1.1, raw, 0.2)
    assert len(np.unique(out[out > 0])) == 2


REAL_STOREY = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "scans" / "multiroom_floor_sample2.ply"


@pytest.mark.skipif(not REAL_STOREY.exists(), reason="real storey scan not available")
def test_real_storey_corridor_arms_one_room():
    """Real storey scan (10 cm spacing, walls 68 degrees off the axes): the corridor's two arms
    either side of its bend (points read off the inspected plan) are one region; the storey has
    between 10 and 16 regions (counted on the plan: ~11 rooms and offices, a split corridor)."""
    from pcrecon.io import read

    c = read(REAL_STOREY)
    plan = plan_building(c.xyz, None, None)
    assert len(plan.storeys) == 1
    sp = plan.splits[0]
    assert 10 <= sp.count <= 16

    def label(xy):
        f, ok = sp.grid.index(np.array([xy]))
        return int(sp.labels.ravel()[f[0]]) if ok[0] else 0

    arm_a, arm_b = label((15.81, 15.35)), label((12.32, 19.42))
    assert arm_a > 0 and arm_a == arm_b
    assert label((17.16, 23.55)) not in (0, arm_a)  # the large room beside the corridor stays apart


def test_region_of_closed_gaps_only_is_dropped_a_far_seen_room_kept():
    """A region whose cells hold floor / ceiling points under MIN_SEEN_SHARE of them was never seen
    (tuning seed 1: strips outside an exterior wall's face and beside a stair flight, 0-3 % seen,
    made by the gap closing); a room seen far from every station as rings a metre apart (20 % of
    its cells) is kept."""
    from pcrecon.building import rooms as R

    n = 120
    labels = np.zeros((n, n), np.int32)
    labels[10:60, 10:110] = 1  # a room seen as rings: every fifth row of cells seen
    labels[70:85, 10:110] = 2  # a strip of closed gaps: one seen cell in a hundred
    seen = np.zeros((n, n), bool)
    seen[10:60:5, 10:110] = True
    seen[70:85, 10:110:100] = True
    share = [seen[labels == k].mean() for k in (1, 2)]
    assert share[0] >= 0.2 > R.MIN_SEEN_SHARE > 0.01 >= share[1]
    out = R._unseen_dropped(labels, seen)
    assert np.array_equal(out == 1, labels == 1) and not (out == 2).any()
    assert np.array_equal(R._unseen_dropped(labels, None), labels)


@pytest.mark.skipif(not REAL_STOREY.exists(), reason="real storey scan not available")
def test_real_storey_thinned_to_10_cm_is_modelled_room_by_room_on_its_wall_points():
    """The real storey (10.2 cm spacing) was refused: "none of the 14 room(s) found could be
    modelled: 10 room(s): the scan's points are 10.2 cm apart ... needs at most 5 cm".  Its rooms
    are now modelled at a coarser min_element (said in the notes) with the noise of their largest
    plane (the 16-neighbour estimate, 3-5 cm, spans edges at this spacing; the floor is 5 mm thick):
    most rooms modelled, each with its walls on the wall points and few faces."""
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.io import read
    from pcrecon.manhattan.evaluate import wall_support

    c = read(REAL_STOREY)
    b = reconstruct_building(c)
    rooms = [r for r in b.rooms if r.model is not None]
    assert len(rooms) >= 9
    assert any("modelled at min_element 31 cm" in n for n in b.notes)
    for r in rooms:
        assert r.model.parameters["min_element"] == pytest.approx(0.31)
        assert len(r.model.wall_faces) <= 10, r.name
        assert wall_support(r.model, c.xyz)["median"] < 0.02, r.name


def test_plane_noise_is_the_range_noise_of_the_largest_plane_under_clutter():
    """measure.plane_noise: a tilted 6 x 4 m floor with 4 mm noise, 10 cm apart, a table top 0.75 m
    above it and scattered clutter: 4 mm within 15 % (the 16-neighbour estimate is not)."""
    from pcrecon.manhattan.measure import coarse, plane_noise

    rng = np.random.default_rng(3)
    g = np.stack(np.meshgrid(np.arange(0, 6, 0.1), np.arange(0, 4, 0.1)), -1).reshape(-1, 2)
    floor = np.c_[g, 0.02 * g[:, 0] + rng.normal(0, 0.004, len(g))]
    table = np.c_[rng.uniform(1, 2.5, (400, 2)), np.full(400, 0.75)]
    clutter = rng.uniform((0, 0, 0), (6, 4, 2.5), (600, 3))
    xyz = np.vstack([floor, table, clutter])
    assert plane_noise(xyz, 0) == pytest.approx(0.004, rel=0.15)
    # a room this sparse is modelled at min_element spacing / SPARSE_LIMIT, with that noise
    p = coarse(xyz, {})
    assert p["min_element"] == pytest.approx(0.30, abs=0.011) and p["noise"] == pytest.approx(0.004, rel=0.15)
    assert coarse(xyz, {"min_element": 0.2}) == {"min_element": 0.2}
