"""Stairs between storeys (issue 18, point 6) on a generated two-storey building with a straight stair.

The stair is found from the scan (:mod:`pcrecon.building.stairs`) and checked against the
generator's truth: riser count, riser height and going within 1 cm, width within 3 cm, the well's
outline against the true slab opening (IoU), the hole in the upper floor slab; no stair where the
building has none.  The IFC holds it as an IfcStair contained in the lower storey with its flight
(IFC4: Pset_StairFlightCommon) and an IfcOpeningElement voiding the upper floor slab, and passes
ifcopenshell.validate and ``ifc/pcrecon.ids``.
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from pcrecon.building.evaluate import score
from pcrecon.building.evaluate_stairs import score_stairs
from pcrecon.building.reconstruct import plan_building, reconstruct_building
from pcrecon.building.stairs import find_stairs
from pcrecon.synth.building import random_building, scan_building
from test_ifc_rules import rules  # noqa: F401 - the fixture runs buildingSMART's rules

STEP = 1.0  # degrees: ~0.75 M points for 2 x 5 rooms


@pytest.fixture(scope="module")
def stair_building():
    b = random_building(7, storeys=2, rooms=4, stair=True)
    cloud, st = scan_building(b, seed=0, step_deg=STEP)
    return b.truth, reconstruct_building(cloud, stations=st - cloud.offset)


def test_the_stair_is_found_with_its_risers_going_and_width(stair_building):
    truth, res = stair_building
    s = score_stairs(res, truth)
    assert (s.stairs_true, s.stairs_found, s.matched) == (1, 1, 1)
    (st,), (t,) = res.stairs, truth.stairs
    assert (st.storey_from, st.storey_to) == (0, 1)
    assert st.risers == t.risers
    assert abs(st.riser - t.riser) < 0.01
    assert abs(st.going - t.tread) < 0.01
    assert abs(st.width - t.width) < 0.03
    assert s.well_iou[0] >= 0.95
    # the walking line climbs from the first riser to the landing
    d = np.asarray(t.end) - np.asarray(t.start)
    assert float(np.dot(np.asarray(st.end) - np.asarray(st.start), d)) > 0.9 * float(d @ d)
    assert np.linalg.norm(np.asarray(st.end) - np.asarray(t.end)) < 0.1
    assert s.ok


def test_the_upper_floor_slab_has_the_well_as_its_hole_and_its_thickness(stair_building):
    truth, res = stair_building
    assert score_stairs(res, truth).slab_holes_found == 1
    (slab,) = [sl for sl in res.slabs if sl.kind == "floor" and sl.storey == 1]
    assert len(slab.holes) == 1 and slab.thickness_from_scan
    (tslab,) = [sl for sl in truth.slabs if sl.kind == "floor" and sl.storey == 1]
    assert abs(slab.thickness - tslab.thickness) < 0.01
    assert max(abs(e) for e in score(res, truth).storey_elevation_errors) < 0.01


def test_no_stair_where_there_is_none():
    b = random_building(7, storeys=2, rooms=4, stair=False)
    cloud, st = scan_building(b, seed=0, step_deg=1.5)
    plan = plan_building(cloud.xyz, None, st - cloud.offset)
    ext = np.concatenate([s.footprint for s in b.truth.slabs])
    stairs, _notes = find_stairs(cloud.xyz, plan.storeys, ext)
    assert stairs == ()


@pytest.mark.parametrize("schema", ("IFC4", "IFC2X3"))
def test_ifc_stair_flight_and_slab_opening(stair_building, schema, tmp_path):
    ifcopenshell = pytest.importorskip("ifcopenshell")
    from test_export_building import _problems

    from pcrecon.export.ifc import write_ifc

    truth, res = stair_building
    f = ifcopenshell.open(str(write_ifc(tmp_path / "m.ifc", res, schema=schema, timestamp=1700000000)))
    (stair,) = f.by_type("IfcStair")
    assert stair.ContainedInStructure[0].RelatingStructure.Name.startswith("00")
    (flight,) = f.by_type("IfcStairFlight")
    assert flight.Decomposes[0].RelatingObject == stair
    if schema == "IFC4":
        import ifcopenshell.util.element as el

        ps = el.get_psets(flight)["Pset_StairFlightCommon"]
        assert ps["NumberOfRiser"] == truth.stairs[0].risers
        assert abs(ps["RiserHeight"] - truth.stairs[0].riser) < 0.01
        assert abs(ps["TreadLength"] - truth.stairs[0].tread) < 0.01
    else:
        assert flight.NumberOfRiser == truth.stairs[0].risers
    wells = [r for r in f.by_type("IfcRelVoidsElement") if r.RelatingBuildingElement.is_a("IfcSlab")]
    assert len(wells) == 1
    assert wells[0].RelatingBuildingElement.ContainedInStructure[0].RelatingStructure.Name.startswith("01")
    assert _problems(f) == ([], [])


def test_report_and_plan_show_the_stair(stair_building, tmp_path):
    import json

    import cv2

    from pcrecon.export.plan import write_plan
    from pcrecon.export.report import write_report

    truth, res = stair_building
    write_report(tmp_path / "report.json", res)
    rep = json.loads((tmp_path / "report.json").read_text())
    (st,) = rep["stairs"]
    assert rep["counts"]["stairs"] == 1
    assert st["risers"] == truth.stairs[0].risers and st["from_storey"] == 0 and st["to_storey"] == 1
    holes = [sl["holes"] for s in rep["storeys"] for sl in s["slabs"] if sl["kind"] == "floor" and s["index"] == 1]
    assert len(holes) == 1 and len(holes[0]) == 1
    write_plan(tmp_path / "plan.png", res)
    img = cv2.imread(str(tmp_path / "plan.png"))
    # the stair's colour is drawn (flight and well)
    assert np.count_nonzero(np.all(img == (0x9a, 0x3d, 0x6a), axis=2)) > 100


def test_obj_has_the_flight_with_its_steps(stair_building, tmp_path):
    from pcrecon.export.obj import write_obj

    truth, res = stair_building
    write_obj(tmp_path / "m.obj", res)
    text = (tmp_path / "m.obj").read_text().splitlines()
    i = text.index("o S00_stair_0")
    verts = []
    for line in text[i + 1:]:
        if line.startswith("o "):
            break
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
    z = np.asarray(verts)[:, 2]
    t = truth.stairs[0]
    # its top tread one riser under the upper floor
    assert abs(z.max() - (truth.storeys[1].elevation - t.riser)) < 0.01


def test_web_ifc_reads_the_flight_with_its_volume_and_the_slab_with_its_well(stair_building, tmp_path):
    import json
    import shutil
    import subprocess
    from pathlib import Path

    webifc = Path(__file__).resolve().parent / "webifc"
    if not (shutil.which("node") and (webifc / "node_modules" / "web-ifc").is_dir()):
        pytest.skip("node or web-ifc not installed (npm install --prefix tests/webifc)")
    from pcrecon.export.ifc import write_ifc

    truth, res = stair_building
    paths = [write_ifc(tmp_path / f"m_{s}.ifc", res, schema=s, timestamp=1700000000) for s in ("IFC4", "IFC2X3")]
    proc = subprocess.run(["node", str(webifc / "check.mjs"), *map(str, paths)], capture_output=True, text=True,
                          timeout=300, check=True, cwd=str(webifc))
    assert "error" not in proc.stderr.lower()
    st = res.stairs[0]
    # the flight's solid: a step per tread, floor to tread
    want = st.width * st.going * st.riser * sum(range(1, st.risers))
    for line in [ln for ln in proc.stdout.splitlines() if ln.strip()]:
        r = json.loads(line)
        (fl,) = r["elements"]["IfcStairFlight"]
        assert fl["has_geometry"] and fl["volume"] == pytest.approx(want, rel=1e-3)
        assert r["counts"]["IfcSlab"] == len(res.slabs)
        assert all(e["has_geometry"] for e in r["elements"]["IfcSlab"])
        # web-ifc cuts the well out of the upper floor slab (the opening voids it)
        (sl,) = [x for x in res.slabs if x.kind == "floor" and x.storey == 1]
        vol = Polygon(sl.footprint).difference(Polygon(sl.holes[0])).area * sl.thickness
        (got,) = [e["volume"] for e in r["elements"]["IfcSlab"] if e["name"].startswith("Floor 01")]
        assert got == pytest.approx(vol, rel=1e-3)


def test_the_stair_space_spans_both_storeys_in_the_ifc(stair_building, tmp_path):
    ifcopenshell = pytest.importorskip("ifcopenshell")
    from pcrecon.export.ifc import write_ifc

    truth, res = stair_building
    st = res.stairs[0]
    room = next(r for r in res.rooms if r.id == st.room)
    t = next(r for r in truth.rooms if r.id == truth.stairs[0].room)
    # the stair space: lower floor to the upper storey's ceiling (the truth's stair shaft)
    assert room.storey == 0 and abs(room.floor - t.floor) < 0.01 and abs(room.ceiling - t.ceiling) < 0.01
    if room.model is not None:  # a room that held the flight: its body reaches up through the well
        z = np.asarray(room.model.solid.vertices)[:, 2]
        assert abs(z.max() - t.ceiling) < 0.01 and abs(z.min() - t.floor) < 0.01
    f = ifcopenshell.open(str(write_ifc(tmp_path / "m.ifc", res, timestamp=1700000000)))
    sp = next(x for x in f.by_type("IfcSpace") if x.Name == room.name)
    ceil = [b for b in sp.BoundedBy if b.Description == "ceiling"]
    # its ceiling is bounded by the roof over the upper storey, not by the slab it passes through
    assert [b.RelatedBuildingElement.PredefinedType for b in ceil] == ["ROOF"]


def test_a_stair_space_of_its_own_has_the_floor_under_it_and_the_slabs_over_it():
    """A well whose flight no lower room holds (the shaft a room of its own, kept apart from the corridor by
    its doorway's lintel, not modelled: its ceiling is the upper storey's) lies beside the storeys'
    outlines, 0.24 mm off their edge as on seed 7: the upper floor and the roof reach over it, the lower
    floor under it (the IFC space's floor and roof boundaries are found by its centre)."""
    from pcrecon.building.model import Slab, Stair
    from pcrecon.building.stair_wells import slabs_over_wells

    outline = np.array([[0.0, 0.0], [8.0, 0.0], [8.0, 6.0], [0.0, 6.0]])
    well = np.array([[8.00024, 1.0], [12.0, 1.0], [12.0, 2.2], [8.00024, 2.2]])
    slabs = (Slab(0, 0, "floor", outline, -0.3, 0.0, False), Slab(1, 1, "floor", outline, 2.7, 3.0, False),
             Slab(2, 1, "roof", outline, 5.7, 6.0, False))
    stair = Stair(0, 0, 1, well, np.array([8.5, 1.6]), np.array([11.5, 1.6]), 1.0, 17, 0.176, 0.25, 0.0, 3.0,
                  room=7)
    covered = [Polygon(s.footprint).buffer(1e-6).covers(Polygon(well)) for s in slabs_over_wells(slabs, (stair,), (), {7})]
    assert covered == [True, True, True]
    out = slabs_over_wells(slabs, (stair,), (), {7})
    assert [len(s.holes) for s in out] == [0, 1, 0] and np.allclose(out[1].holes[0], well)
    assert abs(Polygon(out[1].footprint).area - (48.0 + 4.0 * 1.2)) < 0.01  # the outline's own edges kept
    # a room of the lower storey holds the flight (its floor is the room's): the lower floor as it was
    held = slabs_over_wells(slabs, (stair,), (), set())
    assert held[0].footprint is outline and Polygon(held[1].footprint).buffer(1e-6).covers(Polygon(well))


@pytest.mark.parametrize("schema", ("IFC4", "IFC2X3"))
def test_buildingsmart_rules_find_no_failure_with_the_stair(stair_building, schema, tmp_path, rules):  # noqa: F811
    from test_ifc_rules import _fails

    from pcrecon.export.ifc import write_ifc

    _, res = stair_building
    result = rules(write_ifc(tmp_path / "m.ifc", res, schema=schema, timestamp=1700000000))
    assert _fails(result) == {}
