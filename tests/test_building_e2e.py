"""``build`` of a generated storey end to end: scan file -> Building -> every output file.

The other building tests check the stages (rooms, walls) and the writers (on exact
truth) apart; this one checks that what the pipeline reconstructs is what the
writers write: the IFC holds one space per true room and one wall per found wall,
the doors relate the two spaces they join, and a second build of the same scan
gives the same bytes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcrecon.building.evaluate import score
from pcrecon.building.model import OUTSIDE, Building
from pcrecon.cloud import PointCloud
from pcrecon.io.stations import resolve_stations
from pcrecon.synth.building import random_building, read_building_scan, scan_building, write_building_scan
from pcrecon.workflows.build import build

ifcopenshell = pytest.importorskip("ifcopenshell")


def read_stations_of(scan):
    st = resolve_stations(None, scan)
    assert st is not None and len(st) == 8  # (one per room and corridor, from the file's poses)
    return st


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("e2e")
    b = random_building(4, storeys=1, rooms=6)
    cloud, stations = scan_building(b, seed=0, step_deg=1.5)
    scan = write_building_scan(d / "storey.e57", cloud, b.truth, stations)
    read, truth = read_building_scan(scan)
    # the reader picks its own local offset: the scan re-expressed in the truth's local frame,
    # with the stations of the E57 file's scan poses
    local = PointCloud(read.xyz + (np.asarray(read.offset) - truth.offset), offset=truth.offset)
    model = build(local, outdir=d / "out", stations=read_stations_of(scan))
    return truth, model, d


def test_rooms_and_partitions_match_the_truth(built):
    truth, model, _ = built
    assert isinstance(model, Building)
    s = score(model, truth)
    assert (s.rooms_true, s.rooms_matched, s.merged, s.split, s.dropped, s.spurious) == (7, 7, 0, 0, 0, 0)
    assert s.min_room_iou >= 0.95
    assert max(abs(np.asarray(s.partition_thickness_errors))) < 0.01


def test_ifc_holds_the_building(built):
    _, model, d = built
    f = ifcopenshell.open(str(d / "out" / "model.ifc"))
    spaces = {sp.Name: sp for sp in f.by_type("IfcSpace")}
    assert sorted(spaces) == sorted(r.name for r in model.rooms)
    assert len(f.by_type("IfcWall")) == len(model.walls)
    assert len(f.by_type("IfcDoor")) == sum(o.kind == "door" for o in model.openings)
    # a door between two rooms bounds both spaces
    bounded: dict = {}
    for rel in f.by_type("IfcRelSpaceBoundary"):
        if rel.RelatedBuildingElement and rel.RelatedBuildingElement.is_a("IfcDoor"):
            bounded.setdefault(rel.RelatedBuildingElement.id(), set()).add(rel.RelatingSpace.Name)
    inner = [o for o in model.openings if o.kind == "door" and OUTSIDE not in o.rooms]
    assert inner and sorted(len(v) for v in bounded.values()).count(2) == len(inner)
    from ifcopenshell import validate

    log = validate.json_logger()
    validate.validate(f, log)
    assert log.statements == []
    report = json.loads((d / "out" / "report.json").read_text())
    assert len(report["storeys"]) == 1


def test_a_second_build_gives_the_same_ifc_bytes(built):
    _, _, d = built
    build(d / "storey.e57", outdir=d / "again")
    build(d / "storey.e57", outdir=d / "again2")
    assert (d / "again" / "model.ifc").read_bytes() == (d / "again2" / "model.ifc").read_bytes()


@pytest.fixture(scope="module")
def fzk(shared_data):
    """AC20-FZK-Haus scanned (a station in each IfcSpace, doors and windows left out) and reconstructed."""
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.synth.ifcscan import scan_ifc_building

    cloud, _, truth = scan_ifc_building(shared_data / "ifc" / "AC20-FZK-Haus.ifc", step_deg=1.0)
    return cloud, truth, reconstruct_building(cloud, stations=np.asarray(truth.stations))


def test_fzk_haus_survey_scan_scored_against_its_ifc_spaces(fzk):
    """The whole pipeline on a scan simulated from a real architects' model (AC20-FZK-Haus: a station in
    each IfcSpace, doors and windows left out), scored against its IfcSpaces.  What it can and cannot
    give: the three ground-floor rooms closed by walls exact; the hall, kitchen and living room share one
    open floor with no wall between them (the model separates them only by space boundaries): one room;
    the attic (the Galerie, "7") under the pitched roof has no level ceiling: split under its slopes."""
    _, truth, b = fzk
    s = score(b, truth)
    assert s.storeys_found == 2 and max(abs(np.asarray(s.storey_elevation_errors))) < 0.01
    iou = {r.name: r.iou for r in s.rooms}
    assert min(iou["2"], iou["3"], iou["4"]) >= 0.95
    open_plan = [r for r in b.rooms if r.storey == 0 and r.area > 50]
    assert len(open_plan) == 1 and s.merged == 1
    attic = [r for r in s.rooms if r.name == "7"][0]
    assert attic.iou >= 0.95 and attic.corners_missed == 0 and attic.corners_spurious == 0
    assert any("storey 1" in n and "no level ceiling" in n for n in b.notes)
    # the walls of the closed rooms: partitions exact, exterior walls from the window reveals
    assert sorted(abs(e) < 0.01 for e in s.partition_thickness_errors).count(True) >= 2
    assert s.exterior_thickness_errors and max(abs(np.asarray(s.exterior_thickness_errors))) < 0.01


def test_fzk_haus_attic_is_written_under_its_roof(fzk, shared_data, tmp_path):
    """The Galerie's IfcSpace is the IfcSpace of the architects' model (volume IoU), its four walls are
    clipped under the two 30-degree slopes (gables to the ridge, knee walls to the slope), each slope is
    a ROOF slab, and the file passes validate and the IDS."""
    import ifcopenshell

    from pcrecon.export.ifc import write_ifc
    from pcrecon.model import Mesh
    from pcrecon.synth.ifcscan_read import _ifc_spaces, _open
    from test_export_building import _problems
    from test_sloped_build import _geom
    from test_slopes import _iou

    cloud, _, b = fzk
    write_ifc(tmp_path / "model.ifc", b, timestamp=0)
    f = ifcopenshell.open(str(tmp_path / "model.ifc"))
    (room,) = [r for r in b.rooms if r.storey == 1]
    (sp,) = [e for e in f.by_type("IfcSpace") if e.Name == room.name]
    v, t = _geom(sp)
    shift = np.asarray(room.model.solid.vertices).min(axis=0) - v.min(axis=0)  # (file = local - shift)
    (gal,) = [x for x in _ifc_spaces(_open(shared_data / "ifc" / "AC20-FZK-Haus.ifc")) if x.long_name == "Galerie"]
    truth = Mesh(gal.vertices - cloud.offset - shift, gal.triangles)
    assert _iou(Mesh(v, t), truth) >= 0.99
    roofs = [e for e in f.by_type("IfcSlab") if e.PredefinedType == "ROOF"]
    pitch = [p.NominalValue.wrappedValue for r in roofs for d in r.IsDefinedBy
             if d.RelatingPropertyDefinition.is_a("IfcPropertySet") for p in d.RelatingPropertyDefinition.HasProperties
             if p.Name == "PitchAngle"]
    assert len(roofs) == 2 and np.allclose(np.degrees(pitch), 30.0, atol=0.1)
    tv = np.asarray(truth.vertices)
    mine = [w for w in b.walls if room.id in w.rooms]
    assert len(mine) == 4
    for w in mine:
        e = next(x for x in f.by_type("IfcWall") if x.Name == f"Wall {w.id}")
        assert [r.RepresentationType for r in e.Representation.Representations if r.RepresentationIdentifier == "Body"] == ["Clipping"]
        a, z = np.asarray(w.axis, float)
        d = (z - a) / np.linalg.norm(z - a)
        n = np.r_[-d[1], d[0], 0.0] * (1.0 if w.rooms[0] == room.id else -1.0)  # (towards the room)
        c = np.r_[a, 0.0] + 0.5 * w.thickness * n - shift
        wv, _ = _geom(e)
        top = wv[np.abs((wv - c) @ n) < 0.01, 2].max()  # the body's top on the room's face
        assert abs(top - tv[np.abs((tv - c) @ n) < 0.05, 2].max()) < 0.01
    assert _problems(f) == ([], [])


@pytest.mark.parametrize("name", ["room_scan1.pcd", "room_scan2.pcd"])
def test_a_real_single_room_scan_takes_the_single_room_path(shared_data, name):
    """PCL's real room scans: the room split also finds a region or two of a metre or so (a
    niche behind furniture, a few hundred points) that the room method cannot model; the scan is
    still one room, modelled as before, and the path says why."""
    from pcrecon.model import BuildingModel
    from pcrecon.workflows.build import build

    model = build(str(shared_data / "scans" / name), write=False)
    assert isinstance(model, BuildingModel)
    path = model.stats["path"]
    assert path["decision"] == "single room" and path["storeys"] == 1
    assert path["rooms"] == 1 or "fewer than 1000 points" in path["reason"]
