"""Tests of pcrecon.export.obj: the OBJ holds exactly the model's solid and openings."""

import numpy as np
import pytest

from pcrecon.export.obj import write_obj
from models import box_model as _box_model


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
