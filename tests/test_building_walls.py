"""Walls between rooms (pcrecon.building.walls): faces paired into walls, junctions, openings, slabs.

Unit level: rooms made by hand (exact numbers).  Generated buildings
(pcrecon.synth.building) are checked against their truth further down.
"""

import numpy as np
import pytest
from shapely.geometry import Polygon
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
