"""Walls between rooms (pcrecon.building.walls): faces paired into walls, junctions, openings, slabs.

Unit level: rooms made by hand (exact numbers).  Generated buildings
(pcrecon.synth.building) are checked against their truth further down.
"""

from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from pcrecon.building.model import OUTSIDE, Room, Storey
from pcrecon.building.slabs import wall_body
from pcrecon.building.walls import body_overlaps, walls_between_rooms


def polygon_model(footprint, z0, z1, openings=()):
    """A prism room's BuildingModel by hand: ``footprint`` (k, 2) ccw, openings (kind, edge, s0, s1, b, t, depth)."""
    import trimesh

    from pcrecon.model import BuildingModel, Level, Mesh, Opening, WallFace

    fp = np.asarray(footprint, dtype=float)
    faces, ops, stats = [], [], []
    for k in range(len(fp)):
        p, q = fp[k], fp[(k + 1) % len(fp)]
        u = (q - p) / np.linalg.norm(q - p)
        n = np.array([-u[1], u[0], 0.0])
        faces.append(WallFace(k, np.array([[*q, z0], [*p, z0], [*p, z1], [*q, z1]]), n))
    for kind, k, s0, s1, b, t, depth in openings:
        p, q = fp[k], fp[(k + 1) % len(fp)]
        u = (q - p) / np.linalg.norm(q - p)
        a, c = p + s1 * u, p + s0 * u
        ops.append(Opening(kind, k, np.array([[*a, b], [*c, b], [*c, t], [*a, t]])))
        stats.append({"kind": kind, "wall_id": k, "reveal_depth": depth})
    mesh = trimesh.creation.extrude_polygon(Polygon(fp), z1 - z0)
    solid = Mesh(np.asarray(mesh.vertices) + [0, 0, z0], np.asarray(mesh.faces, dtype=np.int64))
    ring = np.c_[fp, np.zeros(len(fp))]
    return BuildingModel(solid=solid, cuboids=(), rotation=0.0, pivot=np.zeros(3), corners=np.zeros((0, 3)),
                         wall_faces=tuple(faces), openings=tuple(ops),
                         levels=(Level("floor", z0, (ring + [0, 0, z0],)), Level("ceiling", z1, (ring + [0, 0, z1],))),
                         wireframe=np.zeros((0, 2, 3)), wireframe_kinds=np.array([], dtype=str),
                         stats={"openings": stats})


def make_room(rid, footprint, z0, z1, openings=(), storey=0, model=True):
    fp = np.asarray(footprint, dtype=float)
    return Room(id=rid, name=f"{storey:02d}.{rid:02d}", storey=storey, footprint=fp, floor=z0, ceiling=z1,
                model=polygon_model(fp, z0, z1, openings) if model else None, stations=np.zeros((0, 3)),
                observed="full" if model else "partial")


def rect(x0, y0, x1, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _two_rooms(t=0.12, model_b=True):
    # A: [0,4]x[0,3]; B: [4+t,8]x[0,3]; a door 0.9 x 2.0 through the partition (A's east face = edge 1,
    # B's west face = edge 3), a window in A's south face with a 0.30 m reveal.
    # reveal depths as pcrecon.manhattan.reveals gives them: the far end of the last 1 cm bin (+ 5 mm)
    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6, [("door", 1, 1.05, 1.95, 0.0, 2.0, t + 0.005),
                                                  ("window", 0, 1.0, 2.2, 0.9, 2.1, 0.305)])
    b = make_room(1, rect(4 + t, 0, 8, 3), 0.0, 2.6, [("door", 3, 1.05, 1.95, 0.0, 2.0, t + 0.005)],
                  model=model_b)
    st = Storey(0, "00", 0.0, 2.6, (0, 1))
    return [a, b], [st]


def test_two_rooms_share_one_partition_with_one_door():
    rooms, storeys = _two_rooms()
    res = walls_between_rooms(rooms, storeys)
    part = [w for w in res.walls if w.rooms == (0, 1)]
    assert len(part) == 1
    w = part[0]
    assert w.thickness == pytest.approx(0.12, abs=1e-9)
    assert w.thickness_source == "two faces"
    assert np.allclose(w.axis[:, 0], 4.06)
    # the partition ends at the inner faces of the exterior walls (y = 0 and 3): a T at both ends
    assert sorted(w.axis[:, 1]) == pytest.approx([0.0, 3.0], abs=1e-9)
    assert w.direction @ [0, 1] > 0.99  # room 0 (x < 4.06) on the left going +y
    assert set(w.faces) == {(0, 1), (1, 3)}
    ext = [x for x in res.walls if OUTSIDE in x.rooms]
    assert len(ext) == 6  # south and north split at the partition, west, east
    for x in ext:  # the window's reveal, on its facade and elsewhere
        assert x.thickness == pytest.approx(0.30) and x.thickness_source == "reveals"
    doors = [o for o in res.openings if o.kind == "door"]
    assert len(doors) == 1 and doors[0].rooms == (0, 1) and doors[0].wall == w.id
    assert doors[0].width == pytest.approx(0.9) and doors[0].height == pytest.approx(2.0)
    assert doors[0].depth == pytest.approx(0.12)
    assert np.allclose(doors[0].centre, [4.06, 1.5])
    wins = [o for o in res.openings if o.kind == "window"]
    assert len(wins) == 1 and wins[0].rooms == (0, OUTSIDE) and wins[0].sill == pytest.approx(0.9)
    assert res.adjacency == ((0, doors[0].id, 1),)


def test_junctions_tile_the_plan_without_gaps_or_overlaps():
    rooms, storeys = _two_rooms()
    res = walls_between_rooms(rooms, storeys)
    assert body_overlaps(res.walls, 1e-9) == []
    bodies = unary_union([Polygon(wall_body(w)) for w in res.walls])
    # the walls fill the outer rectangle minus the two rooms exactly (corners closed, T joints closed)
    expect = Polygon(rect(-0.3, -0.3, 8.3, 3.3)).difference(
        unary_union([Polygon(rect(0, 0, 4, 3)), Polygon(rect(4.12, 0, 8, 3))]))
    assert bodies.symmetric_difference(expect).area < 1e-9


def test_slabs_default_thickness_on_a_single_storey_with_notes():
    rooms, storeys = _two_rooms()
    res = walls_between_rooms(rooms, storeys)
    kinds = [s.kind for s in res.slabs]
    assert kinds == ["floor", "roof"]
    floor, roof = res.slabs
    assert floor.top == 0.0 and floor.thickness == pytest.approx(0.30) and not floor.thickness_from_scan
    assert roof.bottom == 2.6 and not roof.thickness_from_scan
    assert Polygon(floor.footprint).area == pytest.approx(8.6 * 3.6, abs=1e-6)
    assert any("floor slab" in n for n in res.notes) and any("roof slab" in n for n in res.notes)


def test_two_storeys_slab_thickness_measured():
    rooms, _ = _two_rooms()
    up = [make_room(2 + r.id, r.footprint, 2.85, 5.45, storey=1) for r in rooms]
    storeys = [Storey(0, "00", 0.0, 2.85, (0, 1)), Storey(1, "01", 2.85, 2.6, (2, 3))]
    res = walls_between_rooms(rooms + up, storeys)
    mid = [s for s in res.slabs if s.storey == 1 and s.kind == "floor"]
    assert len(mid) == 1 and mid[0].thickness_from_scan
    assert mid[0].bottom == pytest.approx(2.6) and mid[0].top == pytest.approx(2.85)
    # one partition per storey: the storeys' faces do not pair across the slab
    assert sorted(w.rooms for w in res.walls if OUTSIDE not in w.rooms) == [(0, 1), (2, 3)]
    # walls span their storey from its floor to the slab's underside; each storey's junctions its own
    for w in res.walls:
        assert (w.bottom, w.top) == ((0.0, 2.6) if w.storey == 0 else (2.85, 5.45))
    for k in (0, 1):
        ws = [w for w in res.walls if w.storey == k]
        assert body_overlaps(ws, 1e-9) == []
        area = unary_union([Polygon(wall_body(w)) for w in ws]).area
        assert area == pytest.approx(8.6 * 3.6 - 12 - 3.88 * 3, abs=1e-9)


def test_door_to_an_unreconstructed_room_still_connects_it():
    rooms, storeys = _two_rooms(model_b=False)
    res = walls_between_rooms(rooms, storeys)
    doors = [o for o in res.openings if o.kind == "door"]
    assert len(doors) == 1 and doors[0].rooms == (0, 1)
    part = [w for w in res.walls if w.rooms == (0, 1)]
    assert len(part) == 1 and part[0].thickness == pytest.approx(0.12)  # its footprint edge is the face
    assert any("partially observed" in n for n in res.notes)


def test_corridor_face_split_per_room_and_default_thickness_noted():
    # three rooms in a row south of a corridor; no reveals anywhere -> default exterior thickness
    t = 0.12
    xs = [(0, 3), (3 + t, 6), (6 + 2 * t, 9)]
    rooms = [make_room(k, rect(x0, 0, x1, 4), 0, 2.7) for k, (x0, x1) in enumerate(xs)]
    rooms.append(make_room(3, rect(0, 4 + t, 9, 6), 0, 2.7))
    res = walls_between_rooms(rooms, [Storey(0, "00", 0.0, 2.7, (0, 1, 2, 3))], default_thickness=0.25)
    corridor = sorted((w for w in res.walls if 3 in w.rooms and OUTSIDE not in w.rooms), key=lambda w: w.rooms)
    assert [w.rooms for w in corridor] == [(0, 3), (1, 3), (2, 3)]
    assert all(w.thickness == pytest.approx(t) for w in corridor)
    assert [w.rooms for w in res.walls if OUTSIDE not in w.rooms and 3 not in w.rooms] == [(0, 1), (1, 2)]
    ext = [w for w in res.walls if OUTSIDE in w.rooms]
    assert all(w.thickness_source == "default" and w.thickness == 0.25 for w in ext)
    assert any("default" in n for n in res.notes)
    assert body_overlaps(res.walls, 1e-9) == []
    expect = Polygon(rect(-0.25, -0.25, 9.25, 6.25)).difference(unary_union([Polygon(r.footprint) for r in rooms]))
    bodies = unary_union([Polygon(wall_body(w)) for w in res.walls])
    assert bodies.symmetric_difference(expect).area < 1e-9


def test_rotated_plan_gives_the_same_walls():
    rooms, storeys = _two_rooms()
    c, s = np.cos(0.5), np.sin(0.5)
    R = np.array([[c, -s], [s, c]])
    rot = [make_room(r.id, np.asarray(r.footprint) @ R.T, 0.0, 2.6,
                     [("door", 1 if r.id == 0 else 3, 1.05, 1.95, 0.0, 2.0, 0.125)]
                     + ([("window", 0, 1.0, 2.2, 0.9, 2.1, 0.305)] if r.id == 0 else [])) for r in rooms]
    a, b = walls_between_rooms(rooms, storeys), walls_between_rooms(rot, storeys)
    assert len(a.walls) == len(b.walls)
    assert sorted((w.rooms, round(w.thickness, 9)) for w in a.walls) == sorted(
        (w.rooms, round(w.thickness, 9)) for w in b.walls)
    # the same wall bodies, rotated (which wall of an L corner runs through may differ)
    ua = unary_union([Polygon(wall_body(w) @ R.T) for w in a.walls])
    ub = unary_union([Polygon(wall_body(w)) for w in b.walls])
    assert ua.symmetric_difference(ub).area < 1e-9
    assert body_overlaps(b.walls, 1e-9) == []
    assert len([o for o in b.openings if o.rooms == (0, 1)]) == 1


def test_angled_partition_and_split_faces_are_one_wall():
    # a partition at 71.6 deg to the facades; room A's side of it is two collinear faces (a split vertex)
    t = 0.12
    d = np.array([-1.0, 3.0]) / np.sqrt(10)
    n = np.array([3.0, 1.0]) / np.sqrt(10)
    dx = t / n[0]  # horizontal shift of the far face along y = const
    a = make_room(0, [(0, 0), (4, 0), tuple(np.array([4, 0]) + 1.5 * np.sqrt(10) / 3 * d), (3, 3), (0, 3)], 0, 2.6)
    b = make_room(1, [(4 + dx, 0), (8, 0), (8, 3), (3 + dx, 3)], 0, 2.6)
    res = walls_between_rooms([a, b], [Storey(0, "00", 0.0, 2.6, (0, 1))])
    part = [w for w in res.walls if w.rooms == (0, 1)]
    assert len(part) == 1 and len(part[0].faces) == 3  # A's two faces and B's one
    assert part[0].thickness == pytest.approx(t, abs=1e-9)
    assert abs(part[0].direction @ d) == pytest.approx(1.0, abs=1e-9)
    # the angled T junctions leave slivers of t^2/8 tan(18.4 deg) = 0.6 cm^2 at most
    assert body_overlaps(res.walls, 1e-3) == []
    outer = Polygon(rect(-0.2, -0.2, 8.2, 3.2))
    expect = outer.difference(unary_union([Polygon(a.footprint), Polygon(b.footprint)]))
    bodies = unary_union([Polygon(wall_body(w)) for w in res.walls])
    assert bodies.symmetric_difference(expect).area < 4e-3


def test_a_doorway_seen_wider_from_one_side_is_the_hole_open_on_both():
    # room B's view of the doorway took in 0.6 m of dark wall beside it: the hole is the intersection
    t = 0.12
    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6, [("door", 1, 1.05, 1.95, 0.0, 2.0, t + 0.005)])
    b = make_room(1, rect(4 + t, 0, 8, 3), 0.0, 2.6, [("door", 3, 0.45, 1.95, 0.0, 2.05, t + 0.005)])
    res = walls_between_rooms([a, b], [Storey(0, "00", 0.0, 2.6, (0, 1))])
    assert len(res.openings) == 1
    d = res.openings[0]
    assert d.rooms == (0, 1) and d.kind == "door"
    assert d.width == pytest.approx(0.9) and d.height == pytest.approx(2.0)
    assert np.allclose(d.centre, [4.06, 1.5])


# -- a generated building (pcrecon.synth.building), rooms reconstructed one by one ----------------------------------


@pytest.fixture(scope="module")
def generated():
    """Two storeys of four rooms off a corridor (tuning seed 2), scanned at 0.8 deg, walls of the rooms' models."""
    from building_rooms import as_building, reconstructed_rooms

    from pcrecon.building.evaluate import score
    from pcrecon.synth.building import TUNING_SEEDS, random_building, scan_building

    seed = TUNING_SEEDS[2]
    bs = random_building(seed, storeys=2, rooms=4, stair=False)
    cloud, _ = scan_building(bs, seed=seed, step_deg=0.8)
    rooms, storeys = reconstructed_rooms(cloud, bs.truth)
    res = walls_between_rooms(rooms, storeys)
    return bs.truth, rooms, res, score(as_building(rooms, storeys, res, cloud.offset), bs.truth)


def test_generated_partitions_and_wall_bodies(generated):
    truth, rooms, res, sc = generated
    assert len(rooms) == len(truth.rooms)
    assert len(sc.partition_thickness_errors) == sum(OUTSIDE not in w.rooms for w in truth.walls)
    assert np.max(np.abs(sc.partition_thickness_errors)) <= 0.01
    assert sc.walls_matched == sc.walls_true
    assert sc.wall_iou >= 0.90
    assert body_overlaps(res.walls, res.parameters["overlap_tol"]) == []
    assert {w.thickness_source for w in res.walls if OUTSIDE not in w.rooms} == {"two faces"}


def _found_to_truth(rooms, truth):
    by_name = {r.name: r.id for r in truth.rooms}
    return {r.id: by_name[r.name] for r in rooms} | {OUTSIDE: OUTSIDE}


def test_generated_doors_between_rooms_exact(generated):
    truth, rooms, res, sc = generated
    f2t = _found_to_truth(rooms, truth)
    true_doors = [o for o in truth.openings if o.kind == "door" and OUTSIDE not in o.rooms]
    found = [o for o in res.openings if o.kind == "door" and OUTSIDE not in o.rooms]

    def hit(f, t):
        return ({f2t[r] for r in f.rooms} == set(t.rooms)
                and np.linalg.norm(np.asarray(f.centre) - np.asarray(t.centre)) < 0.3)

    assert all(any(hit(f, t) for f in found) for t in true_doors if not t.closed)  # recall 1 (open doors)
    assert all(any(hit(f, t) for t in true_doors) for f in found)  # precision 1 (closed ones may be found)
    assert len({o.id for o in found}) == len(found) and len(found) <= len(true_doors)
    assert {(a, b) for a, _, b in res.adjacency} == {tuple(sorted(o.rooms)) for o in res.openings if o.kind == "door"}


def test_generated_windows_in_exterior_walls(generated):
    truth, rooms, res, sc = generated
    f2t = _found_to_truth(rooms, truth)
    assert sc.opening_precision_kind == 1.0
    wins = [o for o in res.openings if o.kind == "window"]
    assert wins and all(OUTSIDE in o.rooms for o in wins)
    # every window a room's model found is one building window of its room and the outside
    seen = sum(o.kind == "window" for r in rooms for o in r.model.openings)
    assert len(wins) == seen
    for t in (o for o in truth.openings if o.kind == "window"):
        near = [f for f in wins if np.linalg.norm(np.asarray(f.centre) - np.asarray(t.centre)) < 0.3
                and abs(f.sill - t.sill) < 0.1]
        assert len(near) <= 1
        if near:
            assert {f2t[r] for r in near[0].rooms} == set(t.rooms)


def test_generated_slabs(generated):
    truth, rooms, res, sc = generated
    measured = [s for s in res.slabs if s.thickness_from_scan]
    assert [(s.kind, s.storey) for s in measured] == [("floor", 1)]
    t = [s for s in truth.slabs if s.kind == "floor" and s.storey == 1][0]
    assert measured[0].thickness == pytest.approx(t.thickness, abs=0.01)
    assert measured[0].top == pytest.approx(t.top, abs=0.01)
    assert Polygon(measured[0].footprint).symmetric_difference(Polygon(t.footprint)).area < 0.02 * Polygon(t.footprint).area
    defaults = [s for s in res.slabs if not s.thickness_from_scan]
    assert sorted(s.kind for s in defaults) == ["floor", "roof"]
    assert sum("slab" in n and "default" in n for n in res.notes) == 2


def test_a_window_only_one_scanned_side_saw_is_no_hole():
    # room A "sees" a small window in the partition; room B, scanned too, saw wall there
    t = 0.12
    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6, [("window", 1, 1.0, 1.25, 1.0, 1.3, None),
                                                  ("door", 1, 2.0, 2.9, 0.0, 2.0, t + 0.005)])
    b = make_room(1, rect(4 + t, 0, 8, 3), 0.0, 2.6)  # the door is closed: its leaf in B's face
    res = walls_between_rooms([a, b], [Storey(0, "00", 0.0, 2.6, (0, 1))])
    assert [(o.kind, o.rooms) for o in res.openings] == [("door", (0, 1))]
    assert any("window" in n and "left out" in n for n in res.notes)


def test_a_face_in_front_of_a_shared_wall_is_no_wall_of_its_own():
    # room A's east side: the wall face above 1.2 m, a cabinet front 0.22 m inside the room below it
    from dataclasses import replace

    from pcrecon.model import WallFace

    rooms, storeys = _two_rooms()
    a = rooms[0]
    faces = [f for f in a.model.wall_faces if f.id != 1]
    east = np.array([[4.0, 3.0, 1.2], [4.0, 0.0, 1.2], [4.0, 0.0, 2.6], [4.0, 3.0, 2.6]])
    front = east.copy()
    front[:, 0], front[:, 2] = 3.78, [0.0, 0.0, 1.2, 1.2]
    faces += [WallFace(1, east, np.array([-1.0, 0, 0])), WallFace(9, front, np.array([-1.0, 0, 0]))]
    a = replace(a, model=replace(a.model, wall_faces=tuple(faces)))
    res = walls_between_rooms([a, rooms[1]], storeys)
    shared = [w for w in res.walls if 1 in w.rooms and 0 in w.rooms]
    assert len(shared) == 1 and shared[0].thickness == pytest.approx(0.12)
    assert (0, 9) not in {f for w in res.walls for f in w.faces}
    assert body_overlaps(res.walls, 1e-9) == []
    assert any("in front of the wall" in n for n in res.notes)


def test_deterministic_and_bad_parameters_refused():
    from pcrecon.errors import InvalidParameter

    rooms, storeys = _two_rooms()
    a, b = walls_between_rooms(rooms, storeys), walls_between_rooms(list(reversed(rooms)), storeys)
    assert [(w.id, w.rooms, w.axis.tolist(), w.thickness) for w in a.walls] == [
        (w.id, w.rooms, w.axis.tolist(), w.thickness) for w in b.walls]
    assert [(o.id, o.kind, o.wall, o.rooms) for o in a.openings] == [(o.id, o.kind, o.wall, o.rooms) for o in b.openings]
    assert a.notes == b.notes
    with pytest.raises(InvalidParameter, match="max_partition"):
        walls_between_rooms(rooms, storeys, {"max_partition": -1})
    with pytest.raises(InvalidParameter, match="default wall thickness"):
        walls_between_rooms(rooms, storeys, default_thickness=0.0)
    assert walls_between_rooms(rooms, storeys, {"grid_xy": 0.02}).parameters["max_partition"] == 0.6


def _corridor_scene(angle, length=20.0, width=2.0, seen=6.0, model_turn=0.0, far_face=False):
    """A corridor 0..length x 0..width turned by ``angle`` about the origin: its wall points at mid height
    (every 5 cm, 2 mm noise), its free-space region (labels) and a room whose model saw only x < ``seen``
    (the method's open end), that model turned by ``model_turn`` more than the walls about its middle;
    ``far_face``: the neighbours' faces of the partition along y = 0 (12 cm behind, 10x denser: seen from
    their own stations) among the corridor's points, as the room split gives them."""
    from pcrecon.building.rooms import PlanGrid, RoomSplit

    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    rng = np.random.default_rng(0)
    along = np.arange(0.0, length, 0.05)
    across = np.arange(0.0, width, 0.05)
    walls = [np.c_[along, np.zeros_like(along)], np.c_[along, np.full_like(along, width)],
             np.c_[np.full_like(across, length), across]]
    pts = []
    for w in walls:
        for z in (1.0, 1.4, 1.8):
            pts.append(np.c_[w @ R.T + rng.normal(0, 0.002, w.shape), np.full(len(w), z)])
    if far_face:
        far = np.c_[np.arange(0.0, length, 0.005), np.full(len(np.arange(0.0, length, 0.005)), -0.12)]
        for z in (1.0, 1.4, 1.8):
            pts.append(np.c_[far @ R.T + rng.normal(0, 0.002, far.shape), np.full(len(far), z)])
    P = np.concatenate(pts)
    cell = 0.05
    grid = PlanGrid(np.array([-3.0, -3.0]), cell, (int(30 / cell), int(30 / cell)))
    ii, jj = np.meshgrid(np.arange(grid.shape[0]), np.arange(grid.shape[1]), indexing="ij")
    xy = np.c_[ii.ravel(), jj.ravel()] * cell + grid.origin + cell / 2
    loc = xy @ R  # (the inverse turn)
    inside = (loc[:, 0] > 0.1) & (loc[:, 0] < length - 0.1) & (loc[:, 1] > 0.1) & (loc[:, 1] < width - 0.1)
    labels = inside.reshape(grid.shape).astype(np.int32)
    split = RoomSplit(grid, labels, labels.copy(), labels > 0, (np.zeros((1, 3)),), (False,))
    cm, sm = np.cos(angle + model_turn), np.sin(angle + model_turn)
    Rm = np.array([[cm, -sm], [sm, cm]])
    base = np.asarray(rect(0, 0, seen, width), dtype=float)
    mid = base.mean(axis=0)  # (the model's turn is about the middle of what it saw)
    fp = (base - mid) @ Rm.T + mid @ R.T
    return make_room(0, fp, 0.0, 2.7), split, P, R


@pytest.mark.parametrize("angle, turn, far", [(0.0, 0.0, False), (np.radians(30.0), np.radians(0.8), False),
                                              (np.radians(30.0), np.radians(0.3), True)])
def test_a_corridor_model_short_of_its_free_space_is_pushed_to_its_end_wall(angle, turn, far):
    from pcrecon.building.room_extent import extend_room

    room, split, P, R = _corridor_scene(angle, model_turn=turn, far_face=far)
    out, note = extend_room(room, split, 1, P)
    assert note and "pushed out" in note
    true = Polygon(np.asarray(rect(0, 0, 20, 2)) @ R.T)
    got = Polygon(out.footprint)
    assert got.intersection(true).area / got.union(true).area > 0.98
    # the open end at x = 6 is no face any more; the end wall at x = 20 and the sides beyond 6 m are,
    # fitted on the points (to their noise, whatever the model's own angle)
    loc = [np.asarray(f.corners)[:, :2] @ R for f in out.model.wall_faces]
    assert not any(np.ptp(c[:, 0]) < 0.01 and 1.0 < c[0, 0] < 19.0 for c in loc)
    ends = [c for c in loc if np.ptp(c[:, 0]) < 0.01 and c[0, 0] > 19.0]
    assert len(ends) == 1 and abs(ends[0][0, 0] - 20.0) < 0.005
    far = [c for c in loc if np.ptp(c[:, 1]) < 0.02 and c[:, 0].max() > 19.0]
    assert len(far) == 2 and all(np.abs(c[:, 1] - round(c[0, 1] / 2) * 2).max() < 0.005 for c in far)
    # the space's body grew with it: its volume, floor and ceiling are those of the pushed footprint
    # (the IfcSpace body and Qto volume are drawn from the solid, the FootPrint from the footprint)
    area = got.area
    assert out.model.solid.volume == pytest.approx(area * 2.7, rel=0.005)
    assert out.volume == pytest.approx(area * 2.7, rel=0.005)
    for kind, z in (("floor", 0.0), ("ceiling", 2.7)):
        lv = [lv for lv in out.model.levels if lv.kind == kind]
        assert len(lv) == 1 and lv[0].elevation == pytest.approx(z, abs=1e-6)
        assert sum(Polygon(q[:, :2]).area for q in lv[0].polygons) == pytest.approx(area, rel=0.005)
    v = np.asarray(out.model.solid.vertices)
    inside = Polygon(out.footprint).buffer(1e-6)
    assert all(inside.covers(Point(x, y)) for x, y in v[:, :2])
    assert np.asarray(out.model.wireframe).shape[1:] == (2, 3) and len(out.model.corners) >= 8
    # a room along the pushed part pairs with it across a 12 cm partition
    side = make_room(1, np.asarray(rect(12, -3.12, 16, -0.12)) @ R.T, 0.0, 2.7)
    res = walls_between_rooms([out, side], [Storey(0, "00", 0.0, 2.7, (0, 1))])
    shared = [w for w in res.walls if set(w.rooms) == {0, 1}]
    assert len(shared) == 1 and shared[0].thickness == pytest.approx(0.12, abs=0.005)


def test_a_room_model_covering_its_free_space_is_left_as_it_is():
    from pcrecon.building.room_extent import extend_room

    room, split, P, _ = _corridor_scene(0.0, seen=20.0)
    out, note = extend_room(room, split, 1, P)
    assert out is room and note is None


def test_a_push_that_meets_another_rooms_region_and_no_wall_makes_no_face_there():
    from dataclasses import replace

    from pcrecon.building.room_extent import extend_room

    room, split, P, R = _corridor_scene(0.0)
    # the corridor cut in two at x = 14 (a neck between two stations' regions): no wall there
    cells = np.indices(split.labels.shape)[0] * split.grid.cell + split.grid.origin[0] + split.grid.cell / 2
    labels = np.where((split.labels == 1) & (cells > 14.0), 2, split.labels).astype(np.int32)
    out, note = extend_room(room, replace(split, labels=labels), 1, P)
    assert note and "no wall face there" in note
    x = np.asarray(out.footprint)[:, 0]
    assert 13.8 < x.max() < 14.1
    across = [np.asarray(f.corners) for f in out.model.wall_faces if np.ptp(np.asarray(f.corners)[:, 0]) < 0.01]
    assert [round(float(c[0, 0])) for c in across] == [0]


def _pushed_onto_neighbour(pushed: bool):
    # A [0,4]x[0,3] | 0.12 partition | B [4.12,8]x[0,3]; C [0,8]x[3.14,6] north of both.  A's north face is
    # 0.14 m from C (a measured partition); B's model reaches y = 3.14, C's face: B was pushed through the
    # partition to its far face (room_extent), so B's north face and C's south face are one plane.
    from dataclasses import replace

    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6)
    b = make_room(1, rect(4.12, 0, 8, 3.14), 0.0, 2.6)
    c = make_room(2, rect(0, 3.14, 8, 6), 0.0, 2.6)
    if pushed:
        b = replace(b, pushed=(2,))  # edge 2 of B's footprint: its north face
    return [a, b, c], [Storey(0, "00", 0.0, 2.6, (0, 1, 2))]


def test_a_pushed_face_on_a_neighbours_face_is_a_partition_on_its_side():
    rooms, storeys = _pushed_onto_neighbour(True)
    res = walls_between_rooms(rooms, storeys)
    bc = [w for w in res.walls if w.rooms == (1, 2)]
    assert len(bc) == 1
    w = bc[0]
    # as thick as the storey's measured partitions (0.12 and 0.14: median 0.13), on B's side of C's face
    assert w.thickness_source == "partitions" and w.thickness == pytest.approx(0.13, abs=1e-9)
    assert np.allclose(w.axis[:, 1], 3.14 - 0.065)
    assert not [x for x in res.walls if x.rooms in ((1, OUTSIDE), (2, OUTSIDE)) and abs(x.axis[0, 1] - x.axis[1, 1]) < 1e-9
                and 2.9 < x.axis[0, 1] < 3.5]  # no exterior wall either side of that plane
    assert body_overlaps(res.walls, 1e-6) == []


def test_faces_back_to_back_not_pushed_are_one_partition_between_them_noted():
    rooms, storeys = _pushed_onto_neighbour(False)
    res = walls_between_rooms(rooms, storeys)
    bc = [w for w in res.walls if w.rooms == (1, 2)]
    assert len(bc) == 1 and bc[0].thickness_source == "partitions"
    assert np.allclose(bc[0].axis[:, 1], 3.14)  # undecided: centred on the (single) plane
    assert any("was not decided" in n for n in res.notes)


def test_two_unseen_outlines_on_one_line_are_no_wall():
    # a corridor cut in two by the room split: two pieces, both outlines there placed by the push
    from dataclasses import replace

    a = replace(make_room(0, rect(0, 0, 5, 2), 0.0, 2.6), pushed=(1,))
    b = replace(make_room(1, rect(5, 0, 9, 2), 0.0, 2.6), pushed=(3,))
    res = walls_between_rooms([a, b], [Storey(0, "00", 0.0, 2.6, (0, 1))])
    assert not [w for w in res.walls if 4.5 < w.axis[:, 0].mean() < 5.5 and abs(w.axis[0, 0] - w.axis[1, 0]) < 1e-9]
    assert any("no wall there" in n for n in res.notes)
    # the long sides run through the cut as exterior walls of both pieces, meeting end to end
    assert body_overlaps(res.walls, 1e-6) == []


def test_a_corridor_face_turned_against_the_rooms_across_is_refitted_to_their_line():
    # three rooms in a row (0.12 m partitions) south of a corridor whose model is turned 0.56 deg: its
    # south face runs from 0.18 m above the rooms' north faces (y = 3) at x = 0 to 0.06 m at x = 12
    t = 0.12
    xs = [(0, 4), (4 + t, 8), (8 + t, 12)]
    rooms = [make_room(k, rect(x0, 0, x1, 3), 0, 2.7) for k, (x0, x1) in enumerate(xs)]
    rooms.append(make_room(3, [(0, 3.18), (12, 3.06), (12, 5), (0, 5)], 0, 2.7))
    res = walls_between_rooms(rooms, [Storey(0, "00", 0.0, 2.7, (0, 1, 2, 3))])
    corridor = sorted((w for w in res.walls if w.rooms in ((0, 3), (1, 3), (2, 3))), key=lambda w: w.rooms)
    assert [w.rooms for w in corridor] == [(0, 3), (1, 3), (2, 3)]
    for w in corridor:  # on the rooms' line, the measured partitions' thickness
        assert w.thickness == pytest.approx(t, abs=1e-6) and w.thickness_source == "partitions"
        assert np.allclose(w.axis[:, 1], 3 + t / 2, atol=1e-6)
    assert any("turned" in n and "refitted" in n for n in res.notes)


def test_a_room_seen_only_through_a_doorway_gives_no_wall_where_no_face_lies_across_its_outline():
    rooms, storeys = _two_rooms(model_b=False)
    res = walls_between_rooms(rooms, storeys)
    assert [w.rooms for w in res.walls if 1 in w.rooms] == [(0, 1)]  # the partition A's face sees
    assert not [w for w in res.walls if w.rooms == (1, OUTSIDE)]
    assert len([w for w in res.walls if w.rooms == (0, OUTSIDE)]) == 3  # A's own west, south, north
    assert any("room 1: seen only through a doorway" in n for n in res.notes)


def test_walls_are_found_again_when_the_stair_stage_adds_a_stair_space():
    # the stair stage runs after the walls: a stair space it adds (a well no room held: no model) gets its
    # walls, and the room beside it its partition, only when the walls are found again with it
    from pcrecon.building.model import Building
    from pcrecon.building.reconstruct import _walls_again

    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6)
    st = (Storey(0, "00", 0.0, 2.6, (0,)),)
    first = walls_between_rooms([a], st)
    b = Building(st, (a,), first.walls, first.openings, first.slabs, first.adjacency,
                 notes=("a plan note",) + first.notes)
    well = Room(1, "00.02", 0, np.asarray(rect(4.12, 0, 6, 3), float), 0.0, 2.6, None, np.zeros((0, 3)), "full")
    again = _walls_again(replace(b, rooms=(a, well)), first.notes, {})
    assert [w.rooms for w in again.walls if w.rooms == (0, 1)] == [(0, 1)]
    assert [w.thickness for w in again.walls if w.rooms == (0, 1)] == [pytest.approx(0.12)]
    assert any(OUTSIDE in w.rooms and 1 in w.rooms for w in again.walls)  # the well's own edges
    assert again.slabs == b.slabs and again.notes[0] == "a plan note"
    assert not [w for w in again.walls if w.rooms == (0, OUTSIDE) and np.allclose(w.axis[:, 0], w.axis[0, 0])
                and w.axis[0, 0] > 3.9]  # A's east face is no exterior wall any more


# ------------------------------------------------------- faces on a partition's far side (rooms18)
def _wall_between(res, a, b):
    return [w for w in res.walls if set(w.rooms) == {a, b}]


def _x_span(w):
    """Plan x range of a wall body (its axis +- half its thickness along x for a wall along y)."""
    return float(w.axis[:, 0].mean() - 0.5 * w.thickness), float(w.axis[:, 0].mean() + 0.5 * w.thickness)


def test_a_face_split_at_a_height_its_upper_part_on_the_far_face_is_no_wall_of_its_own():
    # A [0,4]x[0,3] | 0.12 partition | B [4.12,8]x[0,3]; A's model took B's face of the partition above
    # 1.2 m (tuning seed 6: a 0.435 m "exterior" wall reaching into B)
    from dataclasses import replace

    from pcrecon.model import WallFace

    rooms, storeys = _two_rooms()
    a = rooms[0]
    faces = [f for f in a.model.wall_faces if f.id != 1]
    low = np.array([[4.0, 3.0, 0.0], [4.0, 0.0, 0.0], [4.0, 0.0, 1.2], [4.0, 3.0, 1.2]])
    up = low.copy()
    up[:, 0], up[:, 2] = 4.12, [1.2, 1.2, 2.6, 2.6]
    faces += [WallFace(1, low, np.array([-1.0, 0, 0])), WallFace(9, up, np.array([-1.0, 0, 0]))]
    res = walls_between_rooms([replace(a, model=replace(a.model, wall_faces=tuple(faces))), rooms[1]], storeys)
    shared = _wall_between(res, 0, 1)
    assert len(shared) == 1 and shared[0].thickness == pytest.approx(0.12)
    assert _x_span(shared[0]) == pytest.approx((4.0, 4.12))
    assert (0, 9) not in {f for w in res.walls for f in w.faces}
    assert body_overlaps(res.walls, 1e-9) == []
    assert any("far side of the wall" in n for n in res.notes)


def test_a_jog_of_a_room_outline_onto_the_neighbours_face_keeps_the_measured_wall_there():
    # A's east side at x = 4.0 except over y 1..2, where its outline took B's face (x = 4.12; tuning
    # seed 0): the wall there stands where the rest of the A-B wall was measured, as thick
    a = make_room(0, [(0, 0), (4, 0), (4, 1), (4.12, 1), (4.12, 2), (4, 2), (4, 3), (0, 3)], 0.0, 2.6)
    b = make_room(1, rect(4.12, 0, 8, 3), 0.0, 2.6)
    res = walls_between_rooms([a, b], [Storey(0, "00", 0.0, 2.6, (0, 1))])
    shared = _wall_between(res, 0, 1)
    ys = sorted((float(w.axis[:, 1].min()), float(w.axis[:, 1].max())) for w in shared)
    assert ys[0][0] == pytest.approx(0.0, abs=0.07) and ys[-1][1] == pytest.approx(3.0, abs=0.07)
    for w in shared:
        assert abs(w.axis[0, 0] - w.axis[1, 0]) < 1e-9 and _x_span(w) == pytest.approx((4.0, 4.12), abs=1e-6)
    assert any("line of their measured wall" in n for n in res.notes)


def test_a_corridor_face_on_the_far_faces_of_the_rooms_off_it_is_moved_to_their_side():
    # A [0,4]x[0,3] | 0.12 | B [4.12,8]x[0,3], a corridor C north of both whose model took the rooms'
    # faces of the partition (y = 3.0) for its own along its whole length (tuning seed 4): one face
    # against two independent fits on one line; the partition goes on C's side, as thick as the
    # storey's measured one
    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6)
    b = make_room(1, rect(4.12, 0, 8, 3), 0.0, 2.6)
    c = make_room(2, rect(0, 3.0, 8, 5), 0.0, 2.6)
    res = walls_between_rooms([a, b, c], [Storey(0, "00", 0.0, 2.6, (0, 1, 2))])
    for r in (0, 1):
        w = _wall_between(res, r, 2)
        assert len(w) == 1 and w[0].thickness_source == "partitions"
        assert w[0].thickness == pytest.approx(0.12) and np.allclose(w[0].axis[:, 1], 3.06)
    assert any("met by one room only" in n for n in res.notes)


def test_an_unpaired_face_with_a_room_behind_is_a_partition_not_an_exterior_wall():
    # A's east face pairs with nothing (B's model has no west face), B's footprint lies behind it; A's
    # window reveals (0.35 m, exterior) must not make that wall 0.35 m thick: the storey's measured
    # partition (A-C, 0.14 m) stands there, on B's side of A's face
    from dataclasses import replace

    a = make_room(0, rect(0, 0, 4, 3), 0.0, 2.6, openings=[("window", 3, 1.0, 2.0, 0.9, 2.0, 0.35)])
    b = make_room(1, rect(4.12, 0, 8, 3), 0.0, 2.6)
    b = replace(b, model=replace(b.model, wall_faces=tuple(f for f in b.model.wall_faces if f.id != 3)))
    c = make_room(2, rect(0, 3.14, 4, 6), 0.0, 2.6)
    res = walls_between_rooms([a, b, c], [Storey(0, "00", 0.0, 2.6, (0, 1, 2))])
    w = _wall_between(res, 0, 1)
    assert len(w) == 1 and w[0].thickness_source == "partitions"
    assert w[0].thickness == pytest.approx(0.14) and _x_span(w[0]) == pytest.approx((4.0, 4.14))

