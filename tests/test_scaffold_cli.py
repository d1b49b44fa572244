"""``pcrecon-ifc scaffold``: outputs, IFC validity, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcrecon.cli import main


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from pcrecon import io
    from pcrecon.synth.scaffold import make_scaffold_scene

    scene = make_scaffold_scene(1002, bays=2, lifts=1, density=1200.0, origin=(691000.0, 5335000.0, 510.0))
    d = tmp_path_factory.mktemp("scaffold")
    scan = d / "facade.laz"
    io.write(scan, scene.cloud)
    out = d / "out"
    code = main(["scaffold", str(scan), "-o", str(out)])
    return scene, scan, out, code


def test_command_writes_every_output(run):
    _, _, out, code = run
    assert code == 0
    for name in ("scaffold.json", "scaffold.ifc", "scaffold.obj", "building_only.laz",
                 "labelled.laz", "scaffold.png"):
        assert (out / name).stat().st_size > 100, name


def test_ifc_is_a_valid_assembly_of_members_and_plates_matching_the_json(run):
    import ifcopenshell
    import ifcopenshell.geom

    from pcrecon.scaffold.export import validate_ifc

    _, _, out, _ = run
    doc = json.loads((out / "scaffold.json").read_text())
    f = ifcopenshell.open(str(out / "scaffold.ifc"))
    assert validate_ifc(f) == []
    members, plates = f.by_type("IfcMember"), f.by_type("IfcPlate")
    assert len(members) == len(doc["tubes"]) > 10
    assert len(plates) == len(doc["toeboards"]) >= 2
    asm = f.by_type("IfcElementAssembly")
    assert asm and asm[0].ObjectType == "SCAFFOLDING"
    parts = {p.id() for rel in asm[0].IsDecomposedBy for p in rel.RelatedObjects}
    assert {m.id() for m in members} <= parts
    # geometry: a member's solid has the JSON tube's length and radius
    t0 = doc["tubes"][0]
    s = ifcopenshell.geom.create_shape(ifcopenshell.geom.settings(), members[0])
    v = np.array(s.geometry.verts).reshape(-1, 3)
    assert abs(np.ptp(v @ (np.subtract(t0["end"], t0["start"]) / t0["length"])) - t0["length"]) < 0.01
    # the global offset is kept: a map conversion when the CRS is known, else a local frame
    import ifcopenshell.util.element as ue

    if doc["crs"]:
        east = f.by_type("IfcMapConversion")[0].Eastings
    else:
        assert not f.by_type("IfcMapConversion") and not f.by_type("IfcProjectedCRS")
        east = ue.get_pset(f.by_type("IfcSite")[0], "Pcrecon_LocalFrame")["Eastings"]
    assert abs(east - doc["offset"][0]) < 1e-6 and doc["offset"][0] > 6e5
    # a proper model: storey, hollow standard tubes, every profile placed, properties
    assert len(f.by_type("IfcBuilding")) == 1 and len(f.by_type("IfcBuildingStorey")) == 1
    assert all(p.Position is not None for p in f.by_type("IfcProfileDef") if hasattr(p, "Position"))
    prof = members[0].Representation.Representations[0].Items[0].SweptArea
    assert prof.is_a("IfcCircleHollowProfileDef") and prof.WallThickness > 0
    assert ue.get_pset(members[0], "Pset_MemberCommon")["Status"] == ["EXISTING"]  # PEnum_ElementStatus


def test_labelled_and_building_only_clouds_split_the_scan(run):
    from pcrecon import io

    scene, scan, out, _ = run
    lab = io.read(out / "labelled.laz")
    bo = io.read(out / "building_only.laz")
    assert len(lab) == len(scene.cloud)
    cls = np.asarray(lab.attributes["classification"])
    assert set(np.unique(cls)) <= {1, 2, 6, 64, 65, 66, 67}
    scaffold = np.isin(cls, [64, 65, 66, 67])
    assert len(bo) == len(lab) - scaffold.sum()
    assert np.allclose(lab.global_xyz(), scene.cloud.global_xyz(), atol=1e-3)
    assert (cls == 64).sum() > 500 and (cls == 6).sum() > 1000


def test_missing_file_and_a_scan_without_facade_exit_with_code_2(tmp_path, capsys):
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    assert main(["scaffold", str(tmp_path / "nope.laz"), "-o", str(tmp_path / "o")]) == 2
    rng = np.random.default_rng(0)
    flat = tmp_path / "flat.ply"
    io.write(flat, PointCloud(np.column_stack([rng.random((3000, 2)) * 8, rng.normal(0, 0.01, 3000)])))
    assert main(["scaffold", str(flat), "-o", str(tmp_path / "o")]) == 2
    assert main(["scaffold", str(flat), "--voxel", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("pcrecon-ifc: error:") == 3
    assert not (tmp_path / "o").exists()


def test_train_command_writes_a_model_the_scaffold_command_can_use(tmp_path, run):
    from pcrecon.scaffold import classify

    _, scan, _, _ = run
    model = tmp_path / "m.npz"
    assert main(["scaffold", "train", "-o", str(model), "--scenes", "1", "--trees", "2"]) == 0
    f = classify.load(model)
    assert len(f.roots) == 2 and f.feature_set == "geom"
    assert main(["scaffold", str(scan), "-o", str(tmp_path / "o"), "--model", str(model), "--no-png"]) == 0
    assert (tmp_path / "o" / "scaffold.json").exists() and not (tmp_path / "o" / "scaffold.png").exists()
    assert main(["scaffold", "train", "--scenes", "0"]) == 2
