"""Generated buildings: the truth is consistent with itself and with the scan; the scorer is sane."""

from __future__ import annotations

import dataclasses

import numpy as np
import shapely
import pytest
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from pcrecon.building.evaluate import score
from pcrecon.building.evaluate_truth import truth_as_building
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
        here = [polys[r.id] for r in t.rooms
                if r.storey == s.index or (r.kind == "stair" and any(st.storey_to == s.index for st in t.stairs))]
        rooms = shapely.union_all(here, grid_size=1e-6)  # GEOS needs a grid: near-collinear rotated edges
        region = outer.difference(rooms, grid_size=1e-6)
        ws = [Polygon(w.plan_polygon()) for w in t.walls if w.storey == s.index]
        u = shapely.union_all(ws, grid_size=1e-6)
        assert u.symmetric_difference(region, grid_size=1e-6).area < 1e-3  # a real gap: >= 0.01 m^2
        assert sum(p.area for p in ws) == pytest.approx(u.area, abs=1e-3)  # no overlaps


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
    tg = sc.targets()
    assert all(v["ok"] for v in tg.values()), {k: v for k, v in tg.items() if not v["ok"]}


def _merge(B, ia, ib):
    """Merge rooms ia and ib (adjacent) into one: union footprint over the wall between them."""
    ra, rb = B.rooms[ia], B.rooms[ib]
    u = unary_union([Polygon(r.footprint).buffer(0.08, join_style=2) for r in (ra, rb)])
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
    assert not sc.targets()["max_corner_rmse"]["ok"] and sc.targets()["min_room_iou"]["ok"]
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
    # an opening found on a closed door is neither a hit nor a false positive
    closed = [o for o in t.openings if o.kind == "door" and o.closed]
    assert closed
    extra_ops = tuple(o for o in B.openings if o.id != closed[0].id)
    sc_without = score(dataclasses.replace(B, openings=extra_ops), t)
    sc_with = score(B, t)
    assert sc_without.opening_recall == sc_with.opening_recall == 1.0
    assert sc_without.opening_precision == sc_with.opening_precision == 1.0
    assert sc_with.closed_doors_found == sc_without.closed_doors_found + 1
    # a room without a station not flagged partial
    b2 = random_building(2, drop_station=True)
    B2 = truth_as_building(b2.truth)
    assert score(B2, b2.truth).perfect
    rooms2 = tuple(dataclasses.replace(r, observed="full") for r in B2.rooms)
    assert score(dataclasses.replace(B2, rooms=rooms2), b2.truth).observed_flag_errors == 1
    # an extra storey found far below renumbers the storeys: walls still match through the storey match
    from pcrecon.building.model import Storey

    st = (Storey(0, "-1", B.storeys[0].elevation - 30.0, 3.0, ()),) + tuple(
        dataclasses.replace(s_, index=s_.index + 1) for s_ in B.storeys)
    walls = tuple(dataclasses.replace(w, storey=w.storey + 1) for w in B.walls)
    sc = score(dataclasses.replace(B, storeys=st, walls=walls), t)
    assert sc.walls_matched == sc.walls_true and sc.storeys_found == len(t.storeys) + 1
    # a door between the wrong rooms breaks the adjacency
    adj = list(B.adjacency)
    a, oid, b = adj[0]
    other = next(r.id for r in t.rooms if r.id not in (a, b) and r.storey == t.rooms[a].storey)
    adj[0] = (a, oid, other)
    sc = score(dataclasses.replace(B, adjacency=tuple(adj)), t)
    assert not sc.adjacency_exact


# ------------------------------------------------------------------ IFC truth
def _gross_areas(path):
    import ifcopenshell
    import ifcopenshell.util.element as ue

    f = ifcopenshell.open(str(path))
    out = {}
    for sp in f.by_type("IfcSpace"):
        q = ue.get_psets(sp).get("BaseQuantities", {})
        out[str(sp.Name)] = q.get("GrossFloorArea")
    return out


def test_ifc_truth_of_the_fzk_house(shared_data):
    from pcrecon.synth.ifcscan import ifc_building_truth

    path = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    t = ifc_building_truth(path, np.zeros((0, 3)), np.zeros(3))
    assert len(t.storeys) == 2 and len(t.rooms) == 7
    assert [s.elevation for s in t.storeys] == pytest.approx([0.0, 2.7])
    gross = _gross_areas(path)
    for r in t.rooms:
        assert polygon_area(r.footprint) > 0
        assert r.area == pytest.approx(gross[r.name], rel=0.01), r.name
    # walls: 0.24 partitions and 0.30 exterior walls; every door joins two spaces or a space and the outside
    assert sorted({round(w.thickness, 3) for w in t.walls}) == [0.24, 0.3]
    doors = [o for o in t.openings if o.kind == "door"]
    assert len(doors) == 5 and sum(o.kind == "window" for o in t.openings) == 11
    polys = {r.id: Polygon(r.footprint) for r in t.rooms}
    for o in doors:
        a, b = o.rooms
        assert a != b
        for r in (a, b):
            if r != OUTSIDE:
                assert polys[r].distance(Point(o.centre)) < t.walls[o.wall].thickness / 2 + 1e-3
    assert score(truth_as_building(t), t).perfect


def test_ifc_truth_of_the_duplex_counts(shared_data):
    from pcrecon.synth.ifcscan import ifc_building_truth

    t = ifc_building_truth(shared_data / "ifc" / "Ifc2x3_Duplex_Architecture.ifc", np.zeros((0, 3)), np.zeros(3))
    assert len(t.storeys) == 4 and len(t.rooms) == 21
    assert [len(s.rooms) for s in t.storeys] == [0, 10, 10, 1]
    assert score(truth_as_building(t), t).perfect


def test_ifc_building_scan_of_the_fzk_house(shared_data):
    from pcrecon.synth.ifcscan import scan_ifc_building

    cloud, info, t = scan_ifc_building(shared_data / "ifc" / "AC20-FZK-Haus.ifc", seed=0, step_deg=2.0)
    assert len(t.stations) == 7 and all(r.has_station for r in t.rooms)
    np.testing.assert_allclose(t.stations, info.stations)
    for r in t.rooms:  # each station inside its space, 1.5 m above its floor
        (st,) = r.stations
        assert Polygon(r.footprint).contains(Point(st[:2]))
        assert st[2] == pytest.approx(r.floor + 1.5)
    cls = set(info.classes()[cloud.attributes["object_id"]])
    assert not cls & {"IfcDoor", "IfcWindow"} and "IfcWallStandardCase" in cls


def test_truth_json_round_trip_and_e57(tmp_path):
    from pcrecon.synth.building import BuildingTruth, read_building_scan, write_building_scan

    b = random_building(1, rooms=4)
    t2 = BuildingTruth.from_json(b.truth.to_json())
    assert t2.summary() == b.truth.summary()
    assert score(truth_as_building(t2), b.truth).perfect
    cloud, st = scan_building(b, seed=0, step_deg=4.0)
    p = write_building_scan(tmp_path / "b.e57", cloud, b.truth)
    c2, t3 = read_building_scan(p)
    assert len(c2) == len(cloud)
    np.testing.assert_allclose(np.sort(c2.global_xyz()[:, 2]), np.sort(cloud.global_xyz()[:, 2]), atol=1e-3)
    np.testing.assert_allclose(t3.global_stations(), st)


def test_score_room_levels_and_opening_sizes():
    t = random_building(4).truth
    B = truth_as_building(t)
    rooms = tuple(dataclasses.replace(r, ceiling=r.ceiling + 0.03) if k == 0 else r for k, r in enumerate(B.rooms))
    ops = tuple(dataclasses.replace(o, width=o.width - 0.02) if k == 0 else o for k, o in enumerate(B.openings))
    sc = score(dataclasses.replace(B, rooms=rooms, openings=ops), t)
    errs = [r.ceiling_error for r in sc.rooms]
    assert errs[0] == pytest.approx(0.03) and max(map(abs, errs[1:])) < 1e-9
    assert min(sc.opening_width_errors) == pytest.approx(-0.02) and max(sc.opening_width_errors) < 1e-9
    assert max(map(abs, sc.opening_sill_errors)) < 1e-9


def test_glass_panes_let_most_pulses_through():
    b = random_building(15, glass=True)
    kinds = b.scene.kinds()
    assert (kinds == "glass").sum() == sum(o.kind == "window" for o in b.truth.openings)
    cloud, _ = scan_building(b, seed=0, step_deg=3.0)
    k = kinds[cloud.attributes["object_id"]]
    n_glass, n_out = int((k == "glass").sum()), int(np.isin(k, ["ground", "exterior"]).sum())
    assert 0 < n_glass < n_out  # a few returns from the panes, most pulses reach the outside


def test_any_ifc_scored_by_the_same_code(shared_data):
    from pcrecon.synth.ifcscan import ifc_as_building, ifc_building_truth

    path = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    t = ifc_building_truth(path, np.zeros((0, 3)), np.zeros(3))
    assert score(ifc_as_building(path), t).perfect
    shifted = score(ifc_as_building(path, offset=np.array([0.03, 0.0, 0.0])), t)
    assert shifted.max_corner_rmse == pytest.approx(0.03, abs=1e-6)
    assert max(map(abs, shifted.storey_elevation_errors)) < 1e-9


def test_ifc_recorded_frame_is_applied(shared_data, tmp_path):
    import ifcopenshell
    import ifcopenshell.api.pset

    from pcrecon.synth.ifcscan import ifc_as_building, ifc_building_truth, model_frame

    src = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    f = ifcopenshell.open(str(src))
    site = f.by_type("IfcSite")[0]
    # the module functions: ifcopenshell.api.run("pset.add_pset", ...) is deprecated in 0.9
    ps = ifcopenshell.api.pset.add_pset(f, product=site, name="Pcrecon_LocalFrame")
    ifcopenshell.api.pset.edit_pset(f, pset=ps, properties={
        "Eastings": 500100.0, "Northings": 5700200.0, "OrthogonalHeight": 40.0})
    path = tmp_path / "framed.ifc"
    f.write(str(path))
    frame = model_frame(path)
    np.testing.assert_allclose(frame, [500100.0, 5700200.0, 40.0])
    t = ifc_building_truth(src, np.zeros((0, 3)), np.zeros(3))
    # the truth of a cloud whose offset is the frame: local = model coordinates
    t_framed = dataclasses.replace(t, offset=frame)
    assert score(ifc_as_building(path, offset=t_framed.offset), t_framed).perfect


def test_score_on_seeds_runs_a_method_and_aggregates():
    from pcrecon.building.evaluate_seeds import aggregate, score_on_seeds
    from pcrecon.building.model import Building

    seen = []

    def nothing(cloud, stations):
        seen.append((len(cloud), stations is None))
        return Building((), (), (), (), ())

    rows = score_on_seeds(nothing, (1, 2), step_deg=6.0, stations=False, storeys=1, rooms=4)
    assert [r["seed"] for r in rows] == [1, 2] and all(s for _, s in seen)
    assert all(r["score"].dropped == r["score"].rooms_true for r in rows)
    agg = aggregate(rows)
    assert agg["seeds"] == 2 and agg["targets"]["rooms_merged_split_dropped_spurious"]["met"] == 0
