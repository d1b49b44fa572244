"""Outputs of a whole building (issue 18, "Outputs"): model.ifc, report.json, plan.png, wireframe.dxf,
model.obj of a hand-built two-storey :class:`~pcrecon.building.model.Building` (exact truth: a corridor
and three rooms per storey, partitions with doors, exterior windows, everything turned by 30 degrees
at a UTM-like offset, one room partially observed; ``tests/building_models.py``).

The IFC is checked with numbers against the Building (spaces and their quantities, storey elevations,
layer thicknesses, slab thicknesses, doors related to both spaces), with ifcopenshell's geometry
(walls at their true angle, clash-free and closed around every room), and by the IDS,
ifcopenshell.validate, web-ifc and buildingSMART's rules; the single-room outputs are compared byte for
byte with the writers of the commit before the building exporters.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from building_models import EXTERIOR, two_storey_building
from pcrecon.building.model import OUTSIDE
from test_ifc_rules import _fails, rules  # noqa: F401 - the fixture runs buildingSMART's rules

ROOT = Path(__file__).resolve().parents[1]
IDS_PATH = ROOT / "ifc" / "pcrecon.ids"
WEBIFC = ROOT / "tests" / "webifc"
#: the commit before the building exporters: its single-room writers are the reference
BASE_COMMIT = "e82faf8"
SCHEMAS = ("IFC4", "IFC2X3")


@pytest.fixture(scope="module")
def building():
    return two_storey_building()


@pytest.fixture(scope="module")
def outputs(building, tmp_path_factory):
    """{name: path} of every output of the building (IFC in both schemas; IFC4 also georeferenced)."""
    from pcrecon.export.dxf import write_dxf
    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.obj import write_obj
    from pcrecon.export.plan import write_plan
    from pcrecon.export.report import write_report

    d = tmp_path_factory.mktemp("building")
    out = {s: write_ifc(d / f"model_{s}.ifc", building, schema=s, timestamp=1700000000) for s in SCHEMAS}
    out["IFC4_crs"] = write_ifc(d / "model_crs.ifc", building, crs="EPSG:25832", timestamp=1700000000)
    for name, writer in (("plan.png", write_plan), ("wireframe.dxf", write_dxf), ("model.obj", write_obj),
                         ("report.json", write_report)):
        writer(d / name, building)
        out[name] = d / name
    return out


@pytest.fixture(scope="module")
def opened(outputs):
    import ifcopenshell

    return {s: ifcopenshell.open(str(outputs[s])) for s in SCHEMAS}


def _walls(f):
    return f.by_type("IfcWallStandardCase" if f.schema == "IFC2X3" else "IfcWall")


def _qto(e):
    import ifcopenshell.util.element as ue

    q = ue.get_psets(e, qtos_only=True)
    return q.get("Qto_SpaceBaseQuantities") or q.get("Qto_SlabBaseQuantities") or q.get("BaseQuantities") or {}


# ---------------------------------------------------------------------------------------------- IFC
@pytest.mark.parametrize("schema", SCHEMAS)
def test_storeys_on_the_datum_and_one_space_per_room_with_its_quantities(opened, building, schema):
    import ifcopenshell.util.element as ue

    f = opened[schema]
    storeys = sorted(f.by_type("IfcBuildingStorey"), key=lambda s: s.Elevation)
    assert [(s.Name, s.Elevation) for s in storeys] == [("00 Ground floor", 0.0), ("01 First floor", 3.0)]
    spaces = {s.Name: s for s in f.by_type("IfcSpace")}
    assert sorted(spaces) == sorted(r.name for r in building.rooms)
    for r in building.rooms:
        sp = spaces[r.name]
        assert ue.get_container(sp) is None and sp.Decomposes[0].RelatingObject == storeys[r.storey]
        q = _qto(sp)
        assert q["NetFloorArea"] == pytest.approx(r.area, abs=1e-9)
        assert q["Height"] == pytest.approx(r.ceiling - r.floor, abs=1e-9)
        assert q["NetVolume"] == pytest.approx(r.volume, abs=1e-9)
        ev = ue.get_pset(sp, "Pcrecon_Evidence")
        assert ev["ObservedFully"] is (r.observed == "full")
        assert ("partially observed" in sp.LongName) is (r.observed == "partial")
    assert sum(1 for r in building.rooms if r.observed == "partial") == 1


@pytest.mark.parametrize("schema", SCHEMAS)
def test_walls_carry_their_measured_thickness_and_its_source(opened, building, schema):
    import ifcopenshell.util.element as ue

    f = opened[schema]
    walls = _walls(f)
    assert len(walls) == len(building.walls)
    by_name = {w.Name: w for w in walls}
    for w in building.walls:
        e = by_name[f"Wall {w.id}"]
        usage = ue.get_material(e)
        assert usage.is_a("IfcMaterialLayerSetUsage")
        (layer,) = usage.ForLayerSet.MaterialLayers
        assert layer.LayerThickness == pytest.approx(w.thickness, abs=1e-9)
        assert usage.OffsetFromReferenceLine == pytest.approx(-w.thickness / 2, abs=1e-9)
        ev = ue.get_pset(e, "Pcrecon_Evidence")
        assert ev["ThicknessFromScan"] is (w.thickness_source in ("two faces", "reveals"))  # measured on it
        assert ev["ThicknessSource"] == w.thickness_source
        assert ue.get_container(e).Name.startswith(f"{w.storey:02d} ")
        # the axis at the true angle: the placement's x axis is the axis direction
        x = np.array(e.ObjectPlacement.RelativePlacement.RefDirection.DirectionRatios[:2])
        assert x == pytest.approx(w.direction, abs=1e-9)
        (axis,) = [r for r in e.Representation.Representations if r.RepresentationIdentifier == "Axis"]
        assert axis.Items


def _shape(e, settings):
    import ifcopenshell.geom

    g = ifcopenshell.geom.create_shape(settings, e).geometry
    return np.array(g.verts).reshape(-1, 3), np.array(g.faces).reshape(-1, 3)


def _plan_polygon(verts, faces):
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    tris = [Polygon(verts[t, :2]) for t in faces]
    return unary_union([t.buffer(1e-7) for t in tris if t.area > 1e-12])


def test_wall_bodies_meet_without_gap_or_overlap_and_close_every_room(opened, building):
    """ifcopenshell's geometry (openings cut): per storey, no two walls overlap, and the walls'
    union leaves exactly the rooms as holes (no gap at any corner, T or continuation)."""
    import ifcopenshell.geom
    from shapely.geometry import Polygon

    f = opened["IFC4"]
    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    plans = {}
    for e in _walls(f):
        w = next(x for x in building.walls if f"Wall {x.id}" == e.Name)
        v, tri = _shape(e, s)
        plans.setdefault(w.storey, []).append(_plan_polygon(v, tri))
    for k, polys in plans.items():
        over = sum(polys[i].intersection(polys[j]).area for i in range(len(polys)) for j in range(i + 1, len(polys)))
        assert over < 1e-4, (k, over)
        from shapely.ops import unary_union

        union = unary_union(polys)
        assert union.geom_type == "Polygon"
        holes = sorted(Polygon(r).area for r in union.interiors)
        rooms = sorted(r.area for r in building.rooms_of(k))
        assert holes == pytest.approx(rooms, abs=1e-3)
        outer = Polygon(union.exterior).area
        assert outer == pytest.approx((12 + EXTERIOR) * (8 + EXTERIOR), abs=1e-3)


def test_wall_bodies_stand_on_their_axes_at_any_angle(opened, building):
    import ifcopenshell.geom
    import ifcopenshell.util.element as ue

    f = opened["IFC4"]
    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    frame = ue.get_pset(f.by_type("IfcSite")[0], "Pcrecon_LocalFrame")
    # the file's frame: local minus the shift that keeps geometry near the origin (file origin = offset + shift)
    site_shift = np.array([frame["Eastings"], frame["Northings"]]) - building.offset[:2]
    for e in _walls(f):
        w = next(x for x in building.walls if f"Wall {x.id}" == e.Name)
        v, _ = _shape(e, s)
        # the body's extent across the axis is the thickness, along it the axis length (+ joins)
        d, n = w.direction, np.array([-w.direction[1], w.direction[0]])
        a = np.asarray(w.axis)[0]
        q = v[:, :2] + site_shift - a
        across = q @ n
        assert across.max() - across.min() == pytest.approx(w.thickness, abs=1e-6)
        assert abs(across.max() + across.min()) < 1e-6  # centred on the axis
        along = q @ d
        assert along.min() > -EXTERIOR and along.max() < w.length + EXTERIOR


@pytest.mark.parametrize("schema", SCHEMAS)
def test_doors_void_their_partition_and_bound_both_spaces(opened, building, schema):
    f = opened[schema]
    names = {r.id: r.name for r in building.rooms}
    bounds: dict = {}
    for rel in f.by_type("IfcRelSpaceBoundary"):
        bounds.setdefault(rel.RelatedBuildingElement.id(), set()).add(rel.RelatingSpace.Name)
    fillers = f.by_type("IfcDoor") + f.by_type("IfcWindow")
    assert len(fillers) == len(building.openings)
    for el in fillers:
        op = el.FillsVoids[0].RelatingOpeningElement
        wall = op.VoidsElements[0].RelatingBuildingElement
        o = next(x for x in building.openings if el.Description == " - ".join(names.get(r, "outside") for r in x.rooms)
                 and wall.Name == f"Wall {x.wall}")
        assert el.is_a("IfcDoor") is (o.kind == "door")
        assert el.OverallWidth == pytest.approx(o.width, abs=1e-9)
        assert el.OverallHeight == pytest.approx(o.height, abs=1e-9)
        assert bounds[el.id()] == {names[r] for r in o.rooms if r in names}
    doors_between_rooms = [a for a in building.adjacency if a[2] in names]
    assert len(doors_between_rooms) == 6


@pytest.mark.parametrize("schema", SCHEMAS)
def test_every_space_is_bounded_by_its_walls_floor_and_ceiling(opened, building, schema):
    f = opened[schema]
    got: dict = {}
    for rel in f.by_type("IfcRelSpaceBoundary"):
        got.setdefault(rel.RelatingSpace.Name, set()).add(rel.RelatedBuildingElement.Name)
    for r in building.rooms:
        walls = {f"Wall {w.id}" for w in building.walls if r.id in w.rooms}
        assert walls <= got[r.name]
        slabs = {n for n in got[r.name] if n.startswith(("Floor", "Roof"))}
        assert len(slabs) == 2, (r.name, slabs)


@pytest.mark.parametrize("schema", SCHEMAS)
def test_slabs_floor_and_roof_with_their_thickness(opened, building, schema):
    import ifcopenshell.util.element as ue

    f = opened[schema]
    slabs = sorted(f.by_type("IfcSlab"), key=lambda e: (_qto(e)["Width"], e.Name))
    want = sorted(building.slabs, key=lambda s: s.thickness)
    assert [e.PredefinedType for e in sorted(f.by_type("IfcSlab"), key=lambda e: e.Name)].count("ROOF") == 1
    assert [_qto(e)["Width"] for e in slabs] == pytest.approx([s.thickness for s in want], abs=1e-9)
    for e in slabs:
        s = next(x for x in building.slabs if (x.kind == "roof") is (e.PredefinedType == "ROOF")
                 and abs(x.thickness - _qto(e)["Width"]) < 1e-9)
        assert ue.get_pset(e, "Pcrecon_Evidence")["ThicknessFromScan"] is bool(s.thickness_from_scan)
        assert ue.get_container(e) is not None


def _problems(f, express_rules=True) -> tuple:
    """(ifcopenshell.validate's statements, the names of the pcrecon IDS specifications that fail)."""
    import ifcopenshell.validate
    from ifctester import ids

    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(f, log, express_rules=express_rules)
    spec = ids.open(str(IDS_PATH), validate=True)
    spec.validate(f, should_filter_version=True)
    return log.statements, [s.name for s in spec.specifications if s.status is False]


@pytest.mark.parametrize("schema", SCHEMAS)
def test_ids_and_ifcopenshell_validate(opened, schema):
    assert _problems(opened[schema]) == ([], [])


def test_web_ifc_reads_the_building_with_geometry_for_every_element(outputs, opened, building):
    if not (shutil.which("node") and (WEBIFC / "node_modules" / "web-ifc").is_dir()):
        if os.environ.get("CI"):
            raise RuntimeError("CI expects node and tests/webifc/node_modules (make env runs npm install)")
        pytest.skip("node or web-ifc not installed (npm install --prefix tests/webifc)")
    paths = [outputs[s] for s in SCHEMAS]
    proc = subprocess.run(["node", str(WEBIFC / "check.mjs"), *map(str, paths)], capture_output=True, text=True,
                          timeout=300, check=True, cwd=str(WEBIFC))
    assert "error" not in proc.stderr.lower()
    for schema, line in zip(SCHEMAS, [ln for ln in proc.stdout.splitlines() if ln.strip()]):
        r = json.loads(line)
        wall = "IfcWallStandardCase" if schema == "IFC2X3" else "IfcWall"
        assert r["counts"][wall] == len(building.walls)
        assert r["counts"]["IfcSpace"] == len(building.rooms)
        assert r["counts"]["IfcSlab"] == len(building.slabs)
        assert r["counts"]["IfcDoor"] + r["counts"]["IfcWindow"] == len(building.openings)
        for cls in (wall, "IfcSpace", "IfcSlab", "IfcDoor", "IfcWindow"):
            assert all(e["has_geometry"] for e in r["elements"][cls]), (schema, cls)
        vol = {e["name"]: e["volume"] for e in r["elements"]["IfcSpace"]}
        for room in building.rooms:
            assert vol[room.name] == pytest.approx(room.volume, rel=1e-6)


@pytest.mark.parametrize("name", ["IFC4_crs", "IFC2X3"])
def test_buildingsmart_rules_find_no_failure(outputs, rules, name):  # noqa: F811 - the imported fixture
    result = rules(outputs[name])
    assert _fails(result) == {}
    exc = [f["code"] for f in result["features"] if f["status"] == "EXCEPTION"]
    assert exc in ([], ["GEM004"]), exc
    assert sum(f["status"] == "PASS" for f in result["features"]) >= 25


def test_every_output_is_byte_identical_when_written_again(outputs, building, tmp_path):
    from pcrecon.export.dxf import write_dxf
    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.obj import write_obj
    from pcrecon.export.plan import write_plan
    from pcrecon.export.report import write_report

    for s in SCHEMAS:
        again = write_ifc(tmp_path / outputs[s].name, two_storey_building(), schema=s, timestamp=1700000000)
        assert again.read_bytes() == outputs[s].read_bytes()
    for name, writer in (("plan.png", write_plan), ("wireframe.dxf", write_dxf), ("model.obj", write_obj),
                         ("report.json", write_report)):
        writer(tmp_path / name, two_storey_building())
        assert (tmp_path / name).read_bytes() == outputs[name].read_bytes(), name


def test_a_degenerate_wall_is_refused_with_a_clear_error(building, tmp_path):
    from dataclasses import replace

    from pcrecon.errors import IfcError
    from pcrecon.export.ifc import write_ifc

    w0 = building.walls[0]
    bad = replace(building, walls=(replace(w0, axis=np.array([w0.axis[0], w0.axis[0]])),) + building.walls[1:])
    with pytest.raises(IfcError, match="wall 0: degenerate"):
        write_ifc(tmp_path / "bad.ifc", bad)
    assert not (tmp_path / "bad.ifc").exists()


# ------------------------------------------------------------------------------ report, plan, dxf, obj
def test_report_lists_storeys_rooms_walls_openings_and_the_door_graph(outputs, building):
    rep = json.loads(outputs["report.json"].read_text())
    assert rep["schema"] == "pcrecon.building-report/1"
    assert [s["elevation"] for s in rep["storeys"]] == [s.elevation for s in building.storeys]
    rooms = {r["name"]: r for s in rep["storeys"] for r in s["rooms"]}
    for r in building.rooms:
        got = rooms[r.name]
        assert got["area"] == pytest.approx(r.area, abs=1e-5) and got["observed"] == r.observed
        assert sorted(w["id"] for w in got["walls"]) == sorted(w.id for w in building.walls if r.id in w.rooms)
        assert sorted(o["id"] for o in got["openings"]) == sorted(o.id for o in building.openings if r.id in o.rooms)
    names = {r.id: r.name for r in building.rooms}
    edges = {(e["a"], e["opening"], e["b"]) for e in rep["adjacency"]["edges"]}
    assert edges == {(names[a], o, names.get(b, "outside")) for a, o, b in building.adjacency}
    assert rep["counts"]["rooms_partial"] == 1 and rep["notes"] == list(building.notes)
    thick = {w["id"]: (w["thickness"], w["thickness_source"]) for w in rep["walls"]}
    assert thick == {w.id: (pytest.approx(w.thickness), w.thickness_source) for w in building.walls}


def test_plan_draws_every_storey_with_rooms_coloured_walls_filled_and_doors_as_gaps(outputs, building):
    import cv2

    from pcrecon.export.plan import _bgr
    from pcrecon.export.plan_building import WALL_COLOUR, room_colours, storey_panels

    img = cv2.imread(str(outputs["plan.png"]))
    (H, W), panels = storey_panels(building)
    assert img.shape == (H, W, 3) and len(panels) == len(building.storeys)

    def at(k, xy):
        u, v = np.rint(panels[k].px(np.asarray(xy, float))).astype(int)
        return img[v, u].astype(int)

    for r in building.rooms:
        fp = np.asarray(r.footprint)
        probe = 0.6 * fp.mean(0) + 0.4 * fp[0]  # between the label and a corner
        colour = np.array(_bgr(room_colours(building)[r.id]))
        assert np.abs(at(r.storey, probe) - colour).max() < 150  # tinted by its own colour...
        assert not (at(r.storey, probe) == 255).all()  # ...not blank
    colours = room_colours(building)
    for w in building.walls:  # neighbours differ in colour
        if OUTSIDE not in w.rooms:
            assert colours[w.rooms[0]] != colours[w.rooms[1]]
        if not [o for o in building.openings if o.wall == w.id]:
            mid = np.asarray(w.axis).mean(0)
            assert np.abs(at(w.storey, mid) - np.array(_bgr(WALL_COLOUR))).max() <= 2
    for o in building.openings:
        if o.kind == "door":
            w = next(x for x in building.walls if x.id == o.wall)
            assert (at(w.storey, o.centre) == 255).all()  # a gap in the wall


def test_plan_has_side_views_below_the_storeys_with_slabs_rooms_and_levels(outputs, building):
    import cv2

    from pcrecon.export.plan_building import side_panels, storey_panels

    img = cv2.imread(str(outputs["plan.png"]))
    sides = side_panels(building)
    assert set(sides) == {"XZ", "YZ"}
    plans = storey_panels(building)[1].values()
    for plane, pn in sides.items():
        a = 0 if plane == "XZ" else 1
        x0, y0, x1, y1 = pn.box
        assert y1 < img.shape[0] and all(y0 > p.box[3] for p in plans)  # below every storey plan

        def at(u, z):
            c, r = np.rint(pn.px([u, z])).astype(int)
            return img[r, c].astype(int)

        for sl in building.slabs:  # in section grey across its middle
            fp = np.asarray(sl.footprint)[:, a]
            z = 0.5 * (sl.bottom + sl.top)
            dark = [at(u, z).max() < 200 for u in np.linspace(fp.min(), fp.max(), 7)[1:-1]]
            assert sum(dark) >= 4
        for r in building.rooms:  # a room's extent is tinted, not blank
            fp = np.asarray(r.footprint)[:, a]
            assert not (at(0.5 * (fp.min() + fp.max()), 0.5 * (r.floor + r.ceiling)) == 255).all()
        for st in building.storeys:  # each storey level dashed across the panel
            row = img[int(round(pn.px([0.0, st.elevation])[1])), x0 + 1: x1 - 1]
            assert np.count_nonzero((row < 60).all(axis=1)) > 0.25 * (x1 - x0)


def test_dxf_has_a_layer_per_room_and_per_storeys_elements_in_global_coordinates(outputs, building):
    from ezdxf import recover

    doc, auditor = recover.readfile(str(outputs["wireframe.dxf"]))
    assert not auditor.has_errors
    layers = {layer.dxf.name for layer in doc.layers}
    want = {f"S{r.storey:02d}_R{r.name}_room" for r in building.rooms}
    want |= {f"S{k:02d}_{what}" for k in (0, 1) for what in ("walls", "doors", "windows", "slabs")}
    assert want <= layers
    lines = list(doc.modelspace().query("LINE"))
    assert {e.dxf.layer for e in lines} == want
    xy = np.array([(e.dxf.start.x, e.dxf.start.y) for e in lines])
    local = np.concatenate([np.asarray(w.axis) for w in building.walls])
    # global coordinates: local + offset (the walls' axes lie inside the walls' edges)
    assert np.all(xy.min(0) <= local.min(0) + building.offset[:2]) and np.all(xy.max(0) >= local.max(0) + building.offset[:2])
    assert np.all(xy.max(0) - xy.min(0) < np.ptp(local, axis=0) + 2 * EXTERIOR)


def _obj_objects(path):
    objs, verts, cur = {}, [], None
    for line in Path(path).read_text().splitlines():
        if line.startswith("o "):
            cur = line[2:]
            objs[cur] = {"faces": []}
        elif line.startswith("v "):
            verts.append([float(t) for t in line.split()[1:]])
        elif line.startswith("f "):
            objs[cur]["faces"].append([int(t) - 1 for t in line.split()[1:]])
    return objs, np.array(verts)


def test_obj_has_an_object_per_room_with_its_volume_and_the_storeys_walls(outputs, building):
    objs, v = _obj_objects(outputs["model.obj"])
    for r in building.rooms:
        faces = objs[f"S{r.storey:02d}_R{r.name}_room"]["faces"]
        vol = 0.0
        for face in faces:  # fan-triangulate polygons; signed volume of the closed surface
            for i in range(1, len(face) - 1):
                a, b, c = v[face[0]], v[face[i]], v[face[i + 1]]
                vol += np.dot(a, np.cross(b, c)) / 6.0
        assert vol == pytest.approx(r.volume, rel=1e-6)
    for k in (0, 1):
        assert f"S{k:02d}_walls" in objs
        n_doors = sum(1 for o in building.openings if o.kind == "door"
                      and next(w for w in building.walls if w.id == o.wall).storey == k)
        assert sum(1 for name in objs if name.startswith(f"S{k:02d}_door_")) == n_doors


# ------------------------------------------------------------------------------ single room unchanged
_SINGLE = """
import sys
sys.path.insert(0, {tests!r})
from pathlib import Path
from models import box_model
from pcrecon.export.dxf import write_dxf
from pcrecon.export.ifc import write_ifc
from pcrecon.export.obj import write_obj
from pcrecon.export.plan import write_plan
from pcrecon.export.report import write_report
d = Path(sys.argv[1]); d.mkdir(parents=True, exist_ok=True)
m = box_model()
for s in ("IFC4", "IFC2X3"):
    write_ifc(d / ("model_" + s + ".ifc"), m, schema=s, timestamp=1700000000)
write_plan(d / "plan.png", m); write_dxf(d / "wireframe.dxf", m); write_obj(d / "model.obj", m)
write_report(d / "report.json", m)
"""


def test_single_room_outputs_are_byte_identical_to_those_before_the_building_exporters(tmp_path):
    """The writers of BASE_COMMIT (extracted with git) and today's give the same bytes for one room."""
    if shutil.which("git") is None or subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", BASE_COMMIT],
                                                      capture_output=True).returncode != 0:
        pytest.skip(f"needs git and the commit {BASE_COMMIT}")
    base = tmp_path / "base"
    base.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", BASE_COMMIT, "pcrecon"], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
    code = _SINGLE.format(tests=str(ROOT / "tests"))
    for where, d in ((base, tmp_path / "before"), (ROOT, tmp_path / "after")):
        # (cwd outside the repository: ``python -c`` puts the working directory before PYTHONPATH,
        # so run from the repository root both runs imported today's pcrecon)
        subprocess.run([sys.executable, "-c", code, str(d)], check=True, timeout=300, cwd=str(tmp_path),
                       env=dict(os.environ, PYTHONPATH=str(where)))
    names = sorted(p.name for p in (tmp_path / "before").iterdir())
    assert len(names) == 6
    for n in names:
        before, after = ((tmp_path / w / n).read_bytes() for w in ("before", "after"))
        if n.endswith(".ifc"):
            # GlobalIds changed on purpose (issue 22: ordinal keys instead of positions rounded to a
            # 5 cm grid); everything else in the file must be as before
            before, after = (_GLOBAL_ID.sub(rb"\1'-'", x) for x in (before, after))
        if n.endswith(".json"):
            # one rounding residue differs since (-1e-16 before, 0.0 now): numbers to 1e-12
            a, b = (json.loads(x) for x in (after, before))
            assert _close(a, b), n
            continue
        assert after == before, n


def _close(a, b, tol=1e-12) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close(a[k], b[k], tol) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and abs(a - b) <= tol
    return a == b


#: the GlobalId (first attribute) of an IfcRoot entity in a STEP line
_GLOBAL_ID = __import__("re").compile(rb"(?m)^(#\d+=IFC\w+\()'[0-9A-Za-z_$]{22}'")


# ------------------------------------------------------------------------------ wall joins (plan)
def _walls_from(segments, thickness):
    from pcrecon.building.model import OUTSIDE, Wall

    return [Wall(i, 0, np.asarray(s, float), t, 0.0, 2.5, (OUTSIDE, OUTSIDE), "default")
            for i, (s, t) in enumerate(zip(segments, thickness))]


def _rot(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


JUNCTIONS = {
    # name: (segments before the turn, thicknesses)
    "L 90": ([[(0, 0), (4, 0)], [(4, 0), (4, 3)]], [0.3, 0.3]),
    "L 60 two thicknesses": ([[(0, 0), (4, 0)], [(4, 0), (4 - 1.5, 1.5 * np.sqrt(3))]], [0.3, 0.12]),
    "L 135": ([[(0, 0), (4, 0)], [(4, 0), (6, 2)]], [0.2, 0.2]),
    "straight continuation": ([[(0, 0), (4, 0)], [(4, 0), (7, 0)]], [0.25, 0.25]),
    "T of three ends": ([[(0, 0), (4, 0)], [(4, 0), (8, 0)], [(4, 0), (4, 3)]], [0.3, 0.3, 0.12]),
    "T on a path": ([[(0, 0), (8, 0)], [(4, 0), (4, 3)]], [0.3, 0.12]),
    "X of four ends": ([[(0, 0), (4, 0)], [(4, 0), (8, 0)], [(4, 0), (4, 3)], [(4, 0), (4, -3)]],
                       [0.3, 0.3, 0.12, 0.12]),
    "Y at 120": ([[(0, 0), (3, 0)], [(0, 0), (-1.5, 2.6)], [(0, 0), (-1.5, -2.6)]], [0.2, 0.2, 0.2]),
    # axes as architects draw them (to the outer corner) and reconstructions give them (to a face)
    "L drawn to the outer corner": ([[(-0.15, 0), (4.15, 0)], [(4, -0.15), (4, 3.15)]], [0.3, 0.3]),
    "L drawn to the inner faces": ([[(0, 0), (3.85, 0)], [(4, 0.15), (4, 3)]], [0.3, 0.3]),
    "T stem to the face": ([[(0, 0), (8, 0)], [(4, 0.15), (4, 3)]], [0.3, 0.12]),
    "T stem through the wall": ([[(0, 0), (8, 0)], [(4, -0.15), (4, 3)]], [0.3, 0.12]),
}

#: plan area of the joined walls where it is known by hand (m^2): mitred L of 4 m and 3 m arms, T stems cut at
#: the through wall's face
JUNCTION_AREAS = {"L 90": 2.1, "L drawn to the outer corner": 4.15 * 0.3 + 3.15 * 0.3, "L drawn to the inner faces": 2.1,
                  "T stem to the face": 8 * 0.3 + 2.85 * 0.12, "T stem through the wall": 8 * 0.3 + 2.85 * 0.12,
                  "T on a path": 8 * 0.3 + 2.85 * 0.12}


@pytest.mark.parametrize("turn", [0.0, 30.0, 101.0])
@pytest.mark.parametrize("name", sorted(JUNCTIONS))
def test_wall_joins_leave_no_gap_and_no_overlap_at_any_angle(name, turn):
    """The joined bodies tile the walls' union: no two overlap, and together they cover exactly
    what the walls cover with mitred corners (shapely's mitre buffer of the axes, flat ends)."""
    from shapely.geometry import LineString, Polygon
    from shapely.ops import unary_union

    from pcrecon.export.building_layout import to_plan, wall_bodies

    segs, th = JUNCTIONS[name]
    R = _rot(turn)
    walls = _walls_from([np.asarray(s, float) @ R.T + [500.0, -20.0] for s in segs], th)
    bodies = wall_bodies(walls)
    polys = [Polygon(to_plan(w, bodies[w.id].outline)) for w in walls]
    assert all(p.is_valid and p.area > 0 for p in polys)
    over = sum(polys[i].intersection(polys[j]).area for i in range(len(polys)) for j in range(i + 1, len(polys)))
    assert over < 1e-9
    union = unary_union([p.buffer(1e-9) for p in polys])
    assert union.geom_type == "Polygon" and len(union.interiors) == 0  # no gap inside a junction
    # what the walls must cover: each wall's band away from its ends (at a join the faces meet, so a
    # square end of a thicker wall may be cut where it would poke out past a thinner neighbour)
    reach = max(th)
    cores = [LineString([w.axis[0] + reach * w.direction, w.axis[1] - reach * w.direction]).buffer(
        w.thickness / 2, cap_style="flat") for w in walls]
    assert unary_union(cores).difference(union).area < 1e-9  # nothing missing...
    bands = unary_union([LineString(w.axis).buffer(w.thickness / 2, cap_style="flat") for w in walls])
    assert abs(union.area - bands.area) <= sum(w.thickness ** 2 for w in walls)  # ...nothing but the joins changed
    if name in JUNCTION_AREAS:
        assert union.area == pytest.approx(JUNCTION_AREAS[name], abs=1e-6)
    # every wall keeps its thickness across its axis
    for w, p in zip(walls, polys):
        n = np.array([-w.direction[1], w.direction[0]])
        across = (np.asarray(p.exterior.coords) - w.axis[0]) @ n
        assert across.max() - across.min() == pytest.approx(w.thickness, abs=1e-9)


# ------------------------------------------------------------------------------ generated buildings
def test_a_generated_buildings_truth_exports_clean_with_one_space_per_room(tmp_path):
    """bsynth's generator (seed 5, never looked at while writing the exporter): the truth as a
    Building gives a file the IDS and ifcopenshell accept, a space per room with its area, a wall
    per wall with its thickness, and doors bounding the spaces they join."""
    import ifcopenshell
    import ifcopenshell.util.element as ue

    from pcrecon.building.evaluate_truth import truth_as_building
    from pcrecon.export.ifc import write_ifc
    from pcrecon.synth.building import random_building

    b = truth_as_building(random_building(5).truth)
    f = ifcopenshell.open(str(write_ifc(tmp_path / "model.ifc", b)))
    assert _problems(f, express_rules=False) == ([], [])
    spaces = {s.Name: s for s in f.by_type("IfcSpace")}
    assert len(spaces) == len(b.rooms) >= 4
    for r in b.rooms:
        assert _qto(spaces[r.name])["NetFloorArea"] == pytest.approx(r.area, abs=1e-9)
    walls = {w.Name: w for w in _walls(f)}
    for w in b.walls:
        layer = ue.get_material(walls[f"Wall {w.id}"]).ForLayerSet.MaterialLayers[0]
        assert layer.LayerThickness == pytest.approx(w.thickness, abs=1e-9)
    names = {r.id: r.name for r in b.rooms}
    bounded: dict = {}
    for rel in f.by_type("IfcRelSpaceBoundary"):
        bounded.setdefault(rel.RelatedBuildingElement.id(), set()).add(rel.RelatingSpace.Name)
    doors = f.by_type("IfcDoor")
    assert len(doors) == sum(o.kind == "door" for o in b.openings)
    two = [d for d in doors if len(bounded.get(d.id(), ())) == 2]
    assert len(two) == sum(1 for o in b.openings if o.kind == "door" and all(r in names for r in o.rooms))


def test_an_opening_in_a_missing_wall_and_an_empty_building_are_refused(building, tmp_path):
    from dataclasses import replace

    from pcrecon.errors import IfcError
    from pcrecon.export.ifc import write_ifc

    bad = replace(building, openings=(replace(building.openings[0], wall=999),) + building.openings[1:])
    with pytest.raises(IfcError, match="wall 999"):
        write_ifc(tmp_path / "bad.ifc", bad)
    empty = replace(building, storeys=(), rooms=(), walls=(), openings=(), slabs=(), adjacency=())
    with pytest.raises(IfcError, match="nothing to export"):
        write_ifc(tmp_path / "empty.ifc", empty)
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------ Blender add-on
def test_blender_meshes_of_a_building_are_split_by_storey_and_room(building):
    if str(ROOT / "blender_addon") not in sys.path:  # the add-on's pure-Python core, as test_blender_addon imports it
        sys.path.insert(0, str(ROOT / "blender_addon"))
    from core.model import meshes_from_building

    specs = meshes_from_building(building)
    rooms = [m for m in specs if m.role == "interior"]
    assert sorted(m.collection for m in rooms) == sorted(
        (("00 Ground floor", "01 First floor")[r.storey], f"Room {r.name}") for r in building.rooms)
    assert sum(m.role == "wall" for m in specs) == len(building.walls)
    assert sum(m.role in ("door", "window") for m in specs) == len(building.openings)
    assert sum(m.role == "floor" for m in specs) == len(building.slabs)
    for m in rooms:
        r = next(x for x in building.rooms if f"Room {x.name}" == m.name)
        assert m.props["area_m2"] == pytest.approx(r.area) and m.props["observed"] == r.observed


_BLENDER = """
import json, os, sys
sys.path.insert(0, {tests!r})
import bpy
from building_models import two_storey_building
from blender_addon import ui
from blender_addon.tool import scene
from pcrecon.export.ifc import write_ifc
b = two_storey_building()
root = scene.show_building(b, "pcrecon model.json", "pcrecon model")
m, notes = scene.scene_model("pcrecon model.json", "pcrecon model")
d = sys.argv[1]
for sub, x in (("shown", m), ("built", b)):
    os.makedirs(os.path.join(d, sub))
    write_ifc(os.path.join(d, sub, "model.ifc"), x, timestamp=1700000000)
print(json.dumps({{"storeys": sorted(c.name for c in root.children),
                  "rooms": ui.building_rooms(), "notes": notes}}))
"""


def test_blender_shows_storey_and_room_collections_lists_the_rooms_and_exports_the_building(tmp_path):
    pytest.importorskip("bpy")
    code = _BLENDER.format(tests=str(ROOT / "tests"))
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), check=True)
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    b = two_storey_building()
    assert out["storeys"] == ["00 Ground floor", "01 First floor"]
    listed = {name: (area, observed) for _, rooms in out["rooms"] for name, area, observed in rooms}
    assert listed == {r.name: (pytest.approx(r.area), r.observed) for r in b.rooms}
    assert out["notes"] == []
    # what the file keeps is the building: exported from the scene it gives the same IFC
    assert (tmp_path / "shown" / "model.ifc").read_bytes() == (tmp_path / "built" / "model.ifc").read_bytes()
