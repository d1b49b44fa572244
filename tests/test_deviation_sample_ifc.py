"""IFC -> as-designed cloud (seed 003, 2.1.1) on the real models in ../shared/data/ifc."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcrecon.cli import main
from pcrecon.deviation.sample_ifc import load_design, planar_faces, sample_design, sample_triangles
from pcrecon.errors import IfcError


def test_unit_triangle_grid_has_one_point_per_spacing_squared():
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    pts, nrm, _ = sample_triangles(tri, 0.01)
    assert abs(len(pts) - 0.5 / 0.01 ** 2) / (0.5 / 0.01 ** 2) < 0.02
    assert np.allclose(nrm, [0, 0, 1])
    # all inside the triangle
    assert (pts[:, 0] >= -1e-9).all() and (pts[:, 1] >= -1e-9).all() and (pts[:, 0] + pts[:, 1] <= 1 + 1e-9).all()


def test_sliver_triangles_still_get_points():
    tri = np.array([[[0, 0, 0], [2, 0, 0], [1, 0.004, 0]]], float)
    pts, _, _ = sample_triangles(tri, 0.02)
    assert len(pts) >= 45  # a row at mid-height (1 m wide there), one point per 2 cm


def test_staal_steel_model_is_sampled_with_every_member_and_outward_normals(shared_data):
    d = load_design(shared_data / "ifc" / "IFC-staal.ifc")
    classes = [e.ifc_class for e in d.elements]
    assert d.schema == "IFC2X3"
    assert classes.count("IfcBeam") == 53 and classes.count("IfcColumn") == 15
    s = sample_design(d, 0.05)
    assert set(np.unique(s.element)) == set(range(len(d.elements)))
    assert np.allclose(np.linalg.norm(s.normals, axis=1), 1, atol=1e-5)
    # outward: by the divergence theorem (1/3) sum (x - c).n dA is the (positive) volume
    for e, el in enumerate(d.elements):
        m = s.element == e
        vol = np.einsum("ij,ij->i", s.xyz[m] - el.centroid(), s.normals[m]).sum() * 0.05 ** 2 / 3
        assert vol > 0, el.guid
    # the grid density matches the surface area
    area = sum(el.area() for el in d.elements)
    assert 0.9 < len(s) * 0.05 ** 2 / area < 1.6


@pytest.mark.parametrize("name,schema,n", [("example.ifc", "IFC2X3", 85), ("AC20-FZK-Haus.ifc", "IFC4", 46)])
def test_other_real_models_are_read(shared_data, name, schema, n):
    d = load_design(shared_data / "ifc" / name)
    assert d.schema == schema and len(d.elements) == n
    s = sample_design(d, 0.1)
    assert len(s) > 1000 and len(np.unique(s.element)) == n


def test_planar_faces_of_a_box_are_six():
    from pcrecon.geometry.meshes import box_mesh

    v, f = box_mesh([0, 0, 0], [1, 2, 3])
    face, n = planar_faces(v[f])
    assert n == 6 and len(np.unique(face)) == 6


def test_sample_ifc_command_writes_cloud_and_element_table(shared_data, tmp_path):
    from pcrecon.io import read

    out = tmp_path / "design.ply"
    assert main(["sample-ifc", str(shared_data / "ifc" / "IFC-staal.ifc"), "-o", str(out),
                 "--spacing", "0.1", "--classes", "IfcColumn"]) == 0
    c = read(out)
    table = json.loads((tmp_path / "design.elements.json").read_text())
    assert len(table["elements"]) == 15 and table["ifc_classes"] == ["IfcColumn"]
    el = np.asarray(c.attributes["element"])
    assert set(np.unique(el)) == set(range(15))
    assert "normals" in c.attributes or "nx" in c.attributes


@pytest.mark.parametrize("case", ["unsupported", "missing", "no_elements", "bad_class"])
def test_bad_ifc_gives_one_line_error_exit_2_and_no_output(shared_data, tmp_path, capsys, case):
    ifc = {"unsupported": shared_data / "ifc" / "unsupported" / "ifc4rc4.ifc",
           "missing": tmp_path / "nope.ifc"}.get(case, shared_data / "ifc" / "IFC-staal.ifc")
    extra = {"no_elements": ["--classes", "IfcWindow"], "bad_class": ["--classes", "IfcNotAThing"]}.get(case, [])
    out = tmp_path / "o" / "design.ply"
    assert main(["sample-ifc", str(ifc), "-o", str(out)] + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pcrecon-ifc: error:")
    assert not out.exists()


def test_unreadable_schema_raises_ifc_error(shared_data):
    with pytest.raises(IfcError, match="IFC4RC4"):
        load_design(shared_data / "ifc" / "unsupported" / "ifc4rc4.ifc")
