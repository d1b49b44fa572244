"""Tests of pcrecon.export.obj: the OBJ holds exactly the model's solid and openings."""

import numpy as np
import pytest

from pcrecon.export.obj import write_obj


def _box_model(offset=(500000.0, 5400000.0, 120.0), with_openings=True, rotation=0.3):
    """A 5 x 4 x 3 m room (pose frame [0,5]x[0,4]x[0,3]) with a door and a window, by hand."""
    import trimesh

    from pcrecon.model import BuildingModel, Cuboid, Level, Mesh, Opening, Projection, WallFace

    pivot = np.array([2.0, -1.0, 0.0])
    c, s = np.cos(rotation), np.sin(rotation)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def local(p):  # pose-normalised -> local, inverse of R @ (p - pivot)
        return np.asarray(p, float) @ R + pivot

    box = trimesh.creation.box(bounds=[[0, 0, 0], [5, 4, 3]])
    solid = Mesh(local(box.vertices), np.asarray(box.faces, dtype=np.int64))
    corners = local([[x, y, z] for x in (0, 5) for y in (0, 4) for z in (0, 3)])
    # walls: south (y=0, normal +y, runs along -x), east, north, west
    walls = []
    for wid, (p0, p1, n) in enumerate([((5, 0), (0, 0), (0, 1, 0)), ((5, 4), (5, 0), (-1, 0, 0)),
                                        ((0, 4), (5, 4), (0, -1, 0)), ((0, 0), (0, 4), (1, 0, 0))]):
        q = [[*p0, 0], [*p1, 0], [*p1, 3], [*p0, 3]]
        walls.append(WallFace(wid, local(q), np.asarray(n, float) @ R))
    openings = []
    if with_openings:
        door = [[3.9, 0, 0], [3.0, 0, 0], [3.0, 0, 2.1], [3.9, 0, 2.1]]
        win = [[5, 1.0, 0.9], [5, 2.5, 0.9], [5, 2.5, 2.1], [5, 1.0, 2.1]]
        openings = [Opening("door", 0, local(door)), Opening("window", 1, local(win))]
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            pa, pb = corners[a], corners[b]
            qa, qb = (pa - pivot) @ R.T, (pb - pivot) @ R.T
            if np.sum(np.abs(qa - qb) > 1e-9) == 1:
                edges.append((pa, pb))
    kinds = ["room"] * len(edges)
    for op in openings:
        cc = np.asarray(op.corners)
        for k in range(4):
            edges.append((cc[k], cc[(k + 1) % 4]))
            kinds.append(op.kind)
    img = np.zeros((40, 50), bool)
    img[2:38, 2:48] = True
    projs = (
        Projection("XY", img, np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]]),
                   np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]])),
        Projection("XZ", img[:30], np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]]),
                   np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]])),
        Projection("YZ", img[:30, :40], np.array([-0.2, -0.2]), 0.11, np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]]),
                   np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]])),
    )
    return BuildingModel(
        solid=solid,
        cuboids=(Cuboid(np.zeros(3), np.array([5.0, 4.0, 3.0])),),
        rotation=rotation,
        pivot=pivot,
        corners=corners,
        wall_faces=tuple(walls),
        openings=tuple(openings),
        levels=(Level("floor", 0.0, (local([[0, 0, 0], [5, 0, 0], [5, 4, 0], [0, 4, 0]]),)),
                Level("ceiling", 3.0, (local([[0, 0, 3], [5, 0, 3], [5, 4, 3], [0, 4, 3]]),))),
        wireframe=np.array(edges, dtype=float),
        wireframe_kinds=np.array(kinds),
        offset=np.asarray(offset, float),
        crs="EPSG:25832",
        parameters={"grid_xy": 0.02, "wall_buffer": 0.2, "openings": {"grid": {0: 0.0225}}},
        stats={"timing": {"pose": 0.0123456789, "csg": 0.5}, "points": {"input": 1234567, "virtual": 4567}},
        projections=projs,
    )


def _parse_obj(path):
    """{object name: (vertices (v, 3), faces as lists of 0-based global indices)} and header comments."""
    objs, verts, comments, cur = {}, [], [], None
    for line in open(path, encoding="ascii"):
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "#":
            comments.append(line)
        elif tok[0] == "o":
            cur = tok[1]
            objs[cur] = {"v0": len(verts), "faces": []}
        elif tok[0] == "v":
            verts.append([float(t) for t in tok[1:4]])
        elif tok[0] == "f":
            objs[cur]["faces"].append([int(t.split("/")[0]) - 1 for t in tok[1:]])
    return objs, np.array(verts), comments


def test_interior_object_has_exactly_the_solid_and_its_volume(tmp_path):
    model = _box_model()
    out = tmp_path / "model.obj"
    write_obj(out, model)
    objs, verts, _ = _parse_obj(out)
    assert list(objs) == ["interior", "door_0_wall_0", "window_1_wall_1"]
    faces = np.array(objs["interior"]["faces"])
    assert faces.shape == np.asarray(model.solid.faces).shape
    tri = verts[faces]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert vol == pytest.approx(60.0, abs=1e-4)
    assert vol == pytest.approx(model.solid.volume, abs=1e-4)
    np.testing.assert_allclose(verts[: len(model.solid.vertices)], model.solid.vertices, atol=1e-6)


def test_an_independent_reader_sees_a_watertight_interior_of_the_same_volume(tmp_path):
    import trimesh

    model = _box_model()
    out = tmp_path / "model.obj"
    write_obj(out, model)
    scene = trimesh.load(out, force="scene", process=False, split_objects=True, group_material=False)
    geoms = scene.geometry
    interior = next(g for name, g in geoms.items() if name.startswith("interior"))
    assert interior.is_watertight
    assert interior.volume == pytest.approx(model.solid.volume, abs=1e-4)


def test_each_opening_is_a_named_quad_with_its_corners(tmp_path):
    model = _box_model()
    out = tmp_path / "model.obj"
    write_obj(out, model)
    objs, verts, _ = _parse_obj(out)
    for name, op in zip(["door_0_wall_0", "window_1_wall_1"], model.openings):
        (face,) = objs[name]["faces"]
        assert len(face) == 4
        np.testing.assert_allclose(verts[face], op.corners, atol=1e-6)


def test_coordinates_are_local_and_the_offset_is_in_the_header(tmp_path):
    model = _box_model(offset=(500000.0, 5400000.0, 120.0))
    out = tmp_path / "model.obj"
    write_obj(out, model)
    _, verts, comments = _parse_obj(out)
    assert np.abs(verts).max() < 100.0  # local, not UTM
    head = "".join(comments)
    assert "offset 500000.000000 5400000.000000 120.000000" in head
    assert "EPSG:25832" in head


def test_model_without_openings_has_only_the_interior(tmp_path):
    out = tmp_path / "m.obj"
    write_obj(out, _box_model(with_openings=False))
    objs, _, _ = _parse_obj(out)
    assert list(objs) == ["interior"]


def test_a_failed_write_leaves_the_previous_file_and_no_temporaries(tmp_path):
    from dataclasses import replace

    from pcrecon.errors import InvalidParameter
    from pcrecon.model import Mesh

    out = tmp_path / "model.obj"
    write_obj(out, _box_model())
    before = out.read_bytes()
    bad = replace(_box_model(), solid=Mesh(np.zeros((3, 3)), np.array([["a", "b", "c"]])))
    with pytest.raises(InvalidParameter):
        write_obj(out, bad)
    with pytest.raises(InvalidParameter):
        write_obj(out, replace(_box_model(), solid=Mesh(np.zeros((3, 3)), np.array([[0, 1, 7]]))))
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.obj"]
