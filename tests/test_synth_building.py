"""Generated buildings: the truth is consistent with itself and with the scan; the scorer is sane."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from pcrecon.building.evaluate import score, truth_as_building
from pcrecon.building.model import OUTSIDE, polygon_area
from pcrecon.synth.building import (
    HELD_OUT_SEEDS,
    TUNING_SEEDS,
    random_building,
    scan_building,
    truth_surface_distance,
)

SEEDS = (0, 1, 3, 4, 7)


@pytest.fixture(scope="module", params=SEEDS)
def building(request):
    return random_building(request.param)


def test_seed_lists_disjoint():
    assert not set(TUNING_SEEDS) & set(HELD_OUT_SEEDS)


def test_deterministic():
    a, b = random_building(5).truth, random_building(5).truth
    assert a.summary() == b.summary()
    for ra, rb in zip(a.rooms, b.rooms):
        np.testing.assert_array_equal(ra.footprint, rb.footprint)
    np.testing.assert_array_equal(a.stations, b.stations)


def test_footprints_ccw_and_storeys(building):
    t = building.truth
    assert 1 <= len(t.storeys) <= 3
    for r in t.rooms:
        assert polygon_area(r.footprint) > 0
        assert r.ceiling > r.floor
        assert r.floor == pytest.approx(t.storeys[r.storey].elevation)
    for s0, s1 in zip(t.storeys[:-1], t.storeys[1:]):
        slab = [s for s in t.slabs if s.storey == s1.index and s.kind == "floor"][0]
        assert slab.bottom == pytest.approx(s0.ceiling)
        assert slab.top == pytest.approx(s1.elevation)
        assert 0.2 <= slab.thickness <= 0.35


def test_walls_equal_gaps_and_tile_the_wall_region(building):
    t = building.truth
    polys = {r.id: Polygon(r.footprint) for r in t.rooms}
    for w in t.walls:
        a, b = w.rooms
        assert a != b
        if OUTSIDE not in w.rooms:
            assert 0.10 - 1e-9 <= w.thickness <= 0.15 + 1e-9
            assert polys[a].distance(polys[b]) == pytest.approx(w.thickness, abs=1e-6)
        else:
            assert 0.25 - 1e-9 <= w.thickness <= 0.50 + 1e-9
        # the left room is on the left of the axis
        d = w.axis[1] - w.axis[0]
        mid = 0.5 * (w.axis[0] + w.axis[1])
        nl = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        for side, rid in ((1, a), (-1, b)):
            p = Point(mid + side * nl * (w.thickness / 2 + 0.01))
            if rid == OUTSIDE:
                assert not any(pp.contains(p) for pp in polys.values())
            else:
                assert polys[rid].contains(p)
    for s in t.storeys:
        outer = Polygon([sl for sl in t.slabs if sl.kind == "roof"][0].footprint)
        rooms = unary_union([polys[r.id] for r in t.rooms
                             if r.storey == s.index or (r.kind == "stair" and any(st.storey_to == s.index
                                                                                    for st in t.stairs))])
        region = outer.difference(rooms)
        ws = [Polygon(w.plan_polygon()) for w in t.walls if w.storey == s.index]
        u = unary_union(ws)
        assert u.symmetric_difference(region).area < 1e-6
        assert sum(p.area for p in ws) == pytest.approx(u.area, abs=1e-6)  # no overlaps


def test_openings_on_their_walls(building):
    t = building.truth
    polys = {r.id: Polygon(r.footprint) for r in t.rooms}
    for o in t.openings:
        w = t.walls[o.wall]
        assert set(o.rooms) == set(w.rooms)
        assert Polygon(w.plan_polygon()).buffer(1e-6).contains(Point(o.centre))
        assert o.depth == pytest.approx(w.thickness)
        if o.kind == "door":
            a, b = o.rooms
            assert OUTSIDE not in o.rooms
            assert polys[a].distance(polys[b]) == pytest.approx(w.thickness, abs=1e-6)
            assert o.sill == pytest.approx(t.storeys[o.storey].elevation)
        else:
            assert OUTSIDE in o.rooms
    # every room can be reached from a corridor through doors
    adj = t.adjacency()
    for r in t.rooms:
        assert any(r.id in p for p in adj), r.name


def test_scan_points_on_truth_surfaces():
    b = random_building(1, rooms=4)
    cloud, st = scan_building(b, seed=0, step_deg=3.0)
    assert np.allclose(cloud.offset, np.floor(b.scene.translation))
    assert st.shape == (len(b.truth.stations), 3)
    kinds = b.scene.kinds()[cloud.attributes["object_id"]]
    sel = np.isin(kinds, ["wall", "floor", "ceiling", "reveal"]) & (cloud.attributes["outlier"] == 0)
    d = truth_surface_distance(b.truth, cloud.xyz[sel])
    assert np.quantile(d, 0.99) < 0.008  # 2 mm + 0.1 mm/m noise: 3 sigma at ~15 m
    assert d.max() < 0.02
    outside = np.isin(kinds, ["ground", "exterior"]).mean()
    assert 0.001 < outside < 0.05
    c2, s2 = scan_building(b, seed=0, step_deg=3.0, stations=False)
    assert s2 is None and "scan_index" not in c2.attributes


def test_drop_station():
    b = random_building(2, drop_station=True)
    blind = [r for r in b.truth.rooms if not r.has_station]
    assert len(blind) == 1 and len(blind[0].stations) == 0
    assert not np.any(b.truth.station_rooms == blind[0].id)
    assert any(o.kind == "door" and not o.closed and blind[0].id in o.rooms for o in b.truth.openings)


def test_score_perfect_on_truth(building):
    sc = score(truth_as_building(building.truth), building.truth)
    assert sc.perfect
    assert sc.rooms_matched == len(building.truth.rooms)
    assert max(map(abs, sc.partition_thickness_errors)) < 1e-9
    assert max(map(abs, sc.storey_elevation_errors)) < 1e-9
    assert sc.as_dict()["rooms_true"] == len(building.truth.rooms)


def _merge(B, ia, ib):
    """Merge rooms ia and ib (adjacent) into one: union footprint over the wall between them."""
    ra, rb = B.rooms[ia], B.rooms[ib]
    u = unary_union([Polygon(ra.footprint).buffer(0.08, join_style=2), Polygon(rb.footprint).buffer(0.08, join_style=2)])
    u = u.buffer(-0.08, join_style=2)
    fp = np.asarray(u.exterior.coords)[:-1]
    rooms = [r for k, r in enumerate(B.rooms) if k not in (ia, ib)]
    rooms.append(dataclasses.replace(ra, footprint=fp, id=999))
    return dataclasses.replace(B, rooms=tuple(rooms))


def test_score_degrades_as_expected():
    t = random_building(1).truth
    B = truth_as_building(t)
    # a 2 cm shift of one room: RMSE 0.02, IoU below 1
    rooms = tuple(dataclasses.replace(r, footprint=r.footprint + [0.02, 0.0]) if k == 2 else r
                  for k, r in enumerate(B.rooms))
    sc = score(dataclasses.replace(B, rooms=rooms), t)
    assert sc.max_corner_rmse == pytest.approx(0.02, abs=1e-9)
    assert sc.min_room_iou < 0.999 and not sc.perfect
    # two neighbours merged: one merge, nothing dropped
    door = next(o for o in t.openings if o.kind == "door" and OUTSIDE not in o.rooms
                and all(t.rooms[r].kind == "room" for r in o.rooms))
    ia, ib = door.rooms
    sc = score(_merge(B, ia, ib), t)
    assert sc.merged == 1 and sc.dropped == 0 and sc.spurious == 0 and sc.rooms_matched == len(t.rooms) - 2
    # a room left out: dropped
    sc = score(dataclasses.replace(B, rooms=B.rooms[1:]), t)
    assert sc.dropped == 1 and sc.merged == 0
    # a spurious room far away
    extra = dataclasses.replace(B.rooms[0], id=998, footprint=B.rooms[0].footprint + [100.0, 0.0])
    sc = score(dataclasses.replace(B, rooms=B.rooms + (extra,)), t)
    assert sc.spurious == 1
    # a partition 1.5 cm too thick
    wi = next(k for k, w in enumerate(B.walls) if OUTSIDE not in w.rooms)
    walls = tuple(dataclasses.replace(w, thickness=w.thickness + 0.015) if k == wi else w
                  for k, w in enumerate(B.walls))
    sc = score(dataclasses.replace(B, walls=walls), t)
    assert max(sc.partition_thickness_errors) == pytest.approx(0.015)
    assert 0.9 < sc.wall_iou < 1.0
    # one opening missed, one window called a door
    ops = list(B.openings)
    wk = next(k for k, o in enumerate(ops) if o.kind == "window")
    ops[wk] = dataclasses.replace(ops[wk], kind="door")
    req = sum(1 for o in t.openings if not (o.kind == "door" and o.closed))
    dk = next(k for k, o in enumerate(ops) if o.kind == "door" and not t.openings[o.id].closed and k != wk)
    del ops[dk]
    sc = score(dataclasses.replace(B, openings=tuple(ops)), t)
    assert sc.opening_recall == pytest.approx((req - 1) / req)
    assert sc.opening_recall_kind == pytest.approx((req - 2) / req)
    # a door between the wrong rooms breaks the adjacency
    adj = list(B.adjacency)
    a, oid, b = adj[0]
    other = next(r.id for r in t.rooms if r.id not in (a, b) and r.storey == t.rooms[a].storey)
    adj[0] = (a, oid, other)
    sc = score(dataclasses.replace(B, adjacency=tuple(adj)), t)
    assert not sc.adjacency_exact
