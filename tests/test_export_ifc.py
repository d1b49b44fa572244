"""IFC export (issue 4): validity, IDS, real cuts, joins, round trip, web-ifc, determinism.

The scenes are hand-built BuildingModels with exact ground truth: a set of axis-aligned
plan cells, each with its own floor and ceiling height (a 2.5D interior).  From the
cells we derive what the reconstruction delivers: the interior solid (union of the
cell boxes, manifold3d), the vertical faces (walls to the outside, steps between
floors, soffits between ceilings, merged where coplanar and contiguous), the
floor/ceiling levels and the openings; optionally rotated about Z (scan orientation)
and with a global offset.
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

from pcrecon.errors import IfcError, InvalidParameter
from pcrecon.geometry.polygons import polygon_area
from pcrecon.model import BuildingModel, Level, Mesh, Opening, WallFace

ROOT = Path(__file__).resolve().parents[1]
IDS_PATH = ROOT / "ifc" / "pcrecon.ids"
WEBIFC = ROOT / "tests" / "webifc"
GEO_OFFSET = (512345.25, 5403210.75, 40.0)


def _rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cells_model(cells, openings=(), rotation=0.0, offset=(0.0, 0.0, 0.0), crs=None):
    """Build a BuildingModel.

    Parameters
    ----------
    cells : list of (x0, x1, y0, y1, floor, ceiling)
    openings : list of (kind, face_selector, u0, z0, width, height)
        face_selector(face_dict) -> bool picks the wall face (in the unrotated frame);
        u0 is measured from the face's bottom-left corner (seen from the room), z0 from
        the floor of that face.
    rotation : float, radians about Z (applied to everything, around the origin)
    """
    import manifold3d

    cells = [tuple(float(v) for v in c) for c in cells]
    xs = sorted({c[0] for c in cells} | {c[1] for c in cells})
    ys = sorted({c[2] for c in cells} | {c[3] for c in cells})
    nx, ny = len(xs) - 1, len(ys) - 1
    fl = np.full((nx, ny), np.nan)
    ce = np.full((nx, ny), np.nan)
    for x0, x1, y0, y1, f, c in cells:
        for i in range(nx):
            for j in range(ny):
                if xs[i] >= x0 - 1e-9 and xs[i + 1] <= x1 + 1e-9 and ys[j] >= y0 - 1e-9 and ys[j + 1] <= y1 + 1e-9:
                    fl[i, j], ce[i, j] = f, c
    raw = []  # (normal(2), line coordinate, along-from, along-to, zb, zt)

    def add(normal, fixed, a0, a1, zb, zt):
        if zt - zb > 1e-9:
            raw.append((normal, fixed, a0, a1, zb, zt))

    for i in range(nx):
        for j in range(ny):
            if np.isnan(fl[i, j]):
                continue
            f, c = fl[i, j], ce[i, j]
            for di, dj, normal in ((-1, 0, (1, 0)), (1, 0, (-1, 0)), (0, -1, (0, 1)), (0, 1, (0, -1))):
                ii, jj = i + di, j + dj
                inside = 0 <= ii < nx and 0 <= jj < ny and not np.isnan(fl[ii, jj])
                if di:
                    fixed = xs[i] if di < 0 else xs[i + 1]
                    a0, a1 = ys[j], ys[j + 1]
                else:
                    fixed = ys[j] if dj < 0 else ys[j + 1]
                    a0, a1 = xs[i], xs[i + 1]
                if not inside:
                    add(normal, fixed, a0, a1, f, c)
                    continue
                fo, co = fl[ii, jj], ce[ii, jj]
                if fo > f:  # neighbour floor higher: step face on our side
                    add(normal, fixed, a0, a1, f, min(fo, c))
                if co < c:  # neighbour ceiling lower: soffit on our side
                    add(normal, fixed, a0, a1, max(co, f), c)
    # merge contiguous coplanar faces with the same z-range
    raw.sort(key=lambda r: (r[0], r[1], r[4], r[5], r[2]))
    merged = []
    for r in raw:
        if merged:
            m = merged[-1]
            if m[0] == r[0] and abs(m[1] - r[1]) < 1e-9 and abs(m[4] - r[4]) < 1e-9 and abs(m[5] - r[5]) < 1e-9 \
                    and abs(m[3] - r[2]) < 1e-9:
                merged[-1] = (m[0], m[1], m[2], r[3], m[4], m[5])
                continue
        merged.append(r)
    R = _rotz(rotation)
    faces, face_info = [], []
    for k, (normal, fixed, a0, a1, zb, zt) in enumerate(merged):
        n = np.array([normal[0], normal[1], 0.0])
        if normal[0]:  # face on x = fixed, along y
            p, q = np.array([fixed, a0, 0.0]), np.array([fixed, a1, 0.0])
        else:
            p, q = np.array([a0, fixed, 0.0]), np.array([a1, fixed, 0.0])
        xdir = np.cross([0.0, 0.0, 1.0], n)
        left, right = (p, q) if (q - p) @ xdir > 0 else (q, p)
        corners = np.array([left + [0, 0, zb], right + [0, 0, zb], right + [0, 0, zt], left + [0, 0, zt]])
        face_info.append(dict(id=k, normal=n, fixed=fixed, a0=a0, a1=a1, zb=zb, zt=zt, corners=corners))
        faces.append(WallFace(k, corners @ R.T, n @ R.T))
    ops = []
    for kind, sel, u0, z0, w, h in openings:
        hits = [fi for fi in face_info if sel(fi)]
        assert len(hits) == 1, f"selector matched {len(hits)} faces"
        fi = hits[0]
        c = fi["corners"]
        xdir = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        bl = c[0] + xdir * u0 + [0, 0, z0]
        oc = np.array([bl, bl + xdir * w, bl + xdir * w + [0, 0, h], bl + [0, 0, h]])
        ops.append(Opening(kind, fi["id"], oc @ R.T))
    solid = None
    for x0, x1, y0, y1, f, c in cells:
        b = manifold3d.Manifold.cube([x1 - x0, y1 - y0, c - f]).translate([x0, y0, f])
        solid = b if solid is None else solid + b
    mesh = solid.to_mesh()
    verts = np.asarray(mesh.vert_properties, float)[:, :3] @ R.T
    tris = np.asarray(mesh.tri_verts, np.int64)
    levels = []
    for kind, col in (("floor", 4), ("ceiling", 5)):
        for e in sorted({c[col] for c in cells}):
            polys = tuple(np.array([[c[0], c[2], e], [c[1], c[2], e], [c[1], c[3], e], [c[0], c[3], e]]) @ R.T
                          for c in cells if c[col] == e)
            levels.append(Level(kind, e, polys))
    corners = np.unique(np.round(np.concatenate([f.corners for f in faces]), 9), axis=0)
    return BuildingModel(
        solid=Mesh(verts, tris), cuboids=(), rotation=float(rotation), pivot=np.zeros(3), corners=corners,
        wall_faces=tuple(faces), openings=tuple(ops), levels=tuple(levels), wireframe=np.zeros((0, 2, 3)),
        wireframe_kinds=np.zeros(0, dtype="<U6"), offset=np.asarray(offset, float), crs=crs)


def face_at(axis, value, lo=None, hi=None):
    """Selector: wall face on plane x=value (axis 'x') or y=value, optionally spanning [lo, hi]."""
    def sel(fi):
        on = abs(fi["fixed"] - value) < 1e-9 and (fi["normal"][0] != 0) == (axis == "x")
        if lo is not None:
            on = on and fi["a0"] <= lo + 1e-9 and fi["a1"] >= hi - 1e-9
        return on and fi["zt"] - fi["zb"] > 1.0
    return sel


def rect_room(rotation=0.0, offset=(0.0, 0.0, 0.0), crs=None):
    """5 x 4 x 2.8 m room with a door and two windows."""
    return cells_model(
        [(0, 5, 0, 4, 0.0, 2.8)],
        openings=[("door", face_at("y", 0.0), 1.0, 0.0, 0.9, 2.05),
                  ("window", face_at("x", 5.0), 1.0, 0.9, 1.2, 1.3),
                  ("window", face_at("y", 4.0), 0.8, 1.0, 1.5, 1.2)],
        rotation=rotation, offset=offset, crs=crs)


def l_room():
    """L-shaped room (one re-entrant corner) with a door in the short wing."""
    return cells_model(
        [(0, 5, 0, 2, 0.0, 2.6), (0, 3, 2, 4, 0.0, 2.6)],
        openings=[("door", face_at("x", 3.0), 0.5, 0.0, 0.9, 2.0),
                  ("window", face_at("y", 0.0), 2.0, 1.0, 1.0, 1.0)])


def two_level_room():
    """Room with a raised platform (floor 0 and 0.45) and a lower ceiling over the platform."""
    return cells_model(
        [(0, 3, 0, 4, 0.0, 3.0), (3, 5, 0, 4, 0.45, 2.7)],
        openings=[("door", face_at("x", 0.0), 1.5, 0.0, 0.9, 2.1)])


def stair_hall(n_steps=6, rise=0.18, going=0.3, width=1.2, rotation=0.0, offset=(0.0, 0.0, 0.0), crs=None):
    """Hall with a straight stair of ``n_steps`` treads up to an upper landing floor."""
    cells = [(0, 2.0, 0, width, 0.0, 3.0)]
    x = 2.0
    for k in range(1, n_steps + 1):
        cells.append((x, x + going, 0, width, k * rise, 3.0 + n_steps * rise))
        x += going
    top = (n_steps + 1) * rise
    cells.append((x, x + 2.0, 0, width, top, 3.0 + n_steps * rise))
    return cells_model(cells, openings=[("door", face_at("x", 0.0), 0.2, 0.0, 0.8, 2.0),
                                        ("window", face_at("y", 0.0, 0.0, 2.0), 0.5, 1.0, 1.0, 1.2)],
                       rotation=rotation, offset=offset, crs=crs)


def georef_room():
    """The rectangular room, rotated 0.3 rad (scan orientation), at UTM-scale global coordinates."""
    return rect_room(rotation=0.3, offset=GEO_OFFSET, crs="EPSG:25832")


def synth_model(name):
    """BuildingModel of a pcrecon.synth scene's exact ground truth (what a perfect reconstruction gives)."""
    from pcrecon import synth

    return synth_model_of(synth.ground_truth(getattr(synth, name)(seed=0)))


def synth_model_of(gt):
    import manifold3d

    solid = None
    for lo, hi in gt.boxes_room:
        b = manifold3d.Manifold.cube(list(np.asarray(hi) - lo)).translate(list(lo))
        solid = b if solid is None else solid + b
    mesh = solid.to_mesh()
    verts = gt.to_local(np.asarray(mesh.vert_properties, float)[:, :3])
    return BuildingModel(
        solid=Mesh(verts, np.asarray(mesh.tri_verts, np.int64)), cuboids=(), rotation=gt.rotation, pivot=np.zeros(3),
        corners=gt.corners, wall_faces=gt.wall_faces, openings=gt.openings, levels=gt.levels, wireframe=gt.edges,
        wireframe_kinds=np.array(["room"] * len(gt.edges)), offset=gt.offset,
        crs="EPSG:25832" if np.any(gt.offset) else None)


def stair_geo():
    """Everything at once: stair, landing floor, door, window, soffit, rotation, UTM offset, CRS."""
    return stair_hall(rotation=-0.7, offset=GEO_OFFSET, crs="EPSG:25832")


SCENES = {"stair_geo": stair_geo, "rect": rect_room, "l": l_room, "two_level": two_level_room, "stair": stair_hall,
          "georef": georef_room,
          "synth_office": lambda: synth_model("office"), "synth_hallway": lambda: synth_model("l_hallway"),
          "synth_stairway": lambda: synth_model("stairway")}
SCHEMAS = ("IFC4", "IFC2X3")


# ---------------------------------------------------------------------------------------------
# fixtures: every scene written once per schema
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def models():
    return {name: make() for name, make in SCENES.items()}


@pytest.fixture(scope="module")
def files(models, tmp_path_factory):
    from pcrecon.export.ifc import write_ifc

    out = tmp_path_factory.mktemp("ifc")
    paths = {}
    for name, model in models.items():
        for schema in SCHEMAS:
            paths[name, schema] = write_ifc(out / f"{name}_{schema}.ifc", model, schema=schema,
                                            author="Test Surveyor", organization="pcrecon tests")
    return paths


@pytest.fixture(scope="module")
def opened(files):
    import ifcopenshell

    return {k: ifcopenshell.open(str(p)) for k, p in files.items()}


def _geom(entity, openings=True):
    import ifcopenshell.geom

    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    if not openings:
        s.set("disable-opening-subtractions", True)
    sh = ifcopenshell.geom.create_shape(s, entity)
    v = np.array(sh.geometry.verts, float).reshape(-1, 3)
    f = np.array(sh.geometry.faces, np.int64).reshape(-1, 3)
    return v, f


def _volume(v, f):
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _map(ifc):
    """(E, N, H, a, b, scale) of the file's map conversion; identity when it has none."""
    import ifcopenshell.util.element as ue

    if ifc.schema == "IFC2X3":
        p = ue.get_pset(ifc.by_type("IfcProject")[0], "ePSet_MapConversion")
        if not p:
            return _local_frame(ifc)
        return (p["Eastings"], p["Northings"], p["OrthogonalHeight"], p.get("XAxisAbscissa", 1.0),
                p.get("XAxisOrdinate", 0.0), p.get("Scale", 1.0))
    mc = ifc.by_type("IfcMapConversion")
    if not mc:
        return _local_frame(ifc)
    m = mc[0]
    return (m.Eastings, m.Northings, m.OrthogonalHeight, m.XAxisAbscissa if m.XAxisAbscissa is not None else 1.0,
            m.XAxisOrdinate if m.XAxisOrdinate is not None else 0.0, m.Scale if m.Scale is not None else 1.0)


def _local_frame(ifc):
    """The offset of a model without CRS (a local engineering frame): Pcrecon_LocalFrame on the site."""
    import ifcopenshell.util.element as ue

    p = ue.get_pset(ifc.by_type("IfcSite")[0], "Pcrecon_LocalFrame")
    if not p:
        return 0.0, 0.0, 0.0, 1.0, 0.0, 1.0
    return p["Eastings"], p["Northings"], p["OrthogonalHeight"], 1.0, 0.0, 1.0


def _to_map(ifc, p):
    e, n, h, a, b, s = _map(ifc)
    p = np.atleast_2d(np.asarray(p, float))
    r = np.hypot(a, b)
    a, b = a / r, b / r
    return np.stack([e + s * (a * p[:, 0] - b * p[:, 1]), n + s * (b * p[:, 0] + a * p[:, 1]), h + p[:, 2]], axis=1)


def _matrix(entity):
    import ifcopenshell.util.placement

    return np.asarray(ifcopenshell.util.placement.get_local_placement(entity.ObjectPlacement), float)


def _walls(ifc):
    return ifc.by_type("IfcWallStandardCase") if ifc.schema == "IFC2X3" else ifc.by_type("IfcWall")


def _net_volume_expected(model, ifc_wall, wp):
    """Gross box minus the part of every coplanar opening rectangle that lies on this wall."""
    cut = 0.0
    for o in model.openings:
        c = np.asarray(o.corners) - wp.origin
        if np.abs(c @ wp.ydir).max() > 0.01:
            continue
        u, z = c @ wp.xdir, c[:, 2]
        du = max(0.0, min(u.max(), wp.length) - max(u.min(), 0.0))
        cut += du * max(0.0, min(z.max(), wp.height) - max(z.min(), 0.0))
    return wp.gross_volume - cut * wp.thickness


# ---------------------------------------------------------------------------------------------
# validity
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("schema", SCHEMAS)
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_ifcopenshell_validate_reports_no_schema_errors(opened, scene, schema):
    import ifcopenshell.validate

    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(opened[scene, schema], log, express_rules=False)
    assert log.statements == []


@pytest.mark.parametrize("schema", SCHEMAS)
def test_ifcopenshell_validate_with_express_rules_reports_no_errors(opened, schema):
    """Express rules (WHERE rules, functions) on the file that holds every kind of element."""
    import ifcopenshell.validate

    ifc = opened["stair_geo", schema]
    assert {"IfcStair", "IfcDoor", "IfcWindow", "IfcCovering", "IfcSlab", "IfcSpace"} <= {e.is_a() for e in ifc}
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(ifc, log, express_rules=True)
    assert log.statements == []


def test_validator_does_catch_a_broken_file(opened):
    """Guard against a validator that silently passes everything: break a copy, expect errors."""
    import ifcopenshell
    import ifcopenshell.guid
    import ifcopenshell.validate

    broken = ifcopenshell.file.from_string(opened["rect", "IFC4"].to_string())
    opening, other_wall = broken.by_type("IfcOpeningElement")[0], broken.by_type("IfcWall")[1]
    broken.create_entity("IfcRelVoidsElement", GlobalId=ifcopenshell.guid.new(), RelatingBuildingElement=other_wall,
                         RelatedOpeningElement=opening)  # an opening may void one element only
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(broken, log, express_rules=False)
    assert len(log.statements) >= 1 and "VoidsElements" in str(log.statements[0]["message"])


@pytest.mark.parametrize("schema", SCHEMAS)
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_every_file_passes_the_pcrecon_ids(opened, scene, schema):
    from ifctester import ids

    spec = ids.open(str(IDS_PATH), validate=True)
    spec.validate(opened[scene, schema], should_filter_version=True)
    failed = {s.name: [str(f.get("reason") if isinstance(f, dict) else f.reason) for r in s.requirements for f in r.failures][:3]
              for s in spec.specifications if s.status is False}
    assert failed == {}
    applied = [s.name for s in spec.specifications if s.status is True]
    assert len(applied) >= 15


def test_the_ids_rejects_designs_that_pcrecon_did_not_write(shared_data):
    """The IDS has teeth: Bonsai's and ArchiCAD's models miss pcrecon's psets/quantities."""
    import ifcopenshell
    from ifctester import ids

    spec = ids.open(str(IDS_PATH))
    for name in ("project0-openings.ifc", "AC20-FZK-Haus.ifc"):
        spec.validate(ifcopenshell.open(str(shared_data / "ifc" / name)), should_filter_version=True)
        failed = {s.name for s in spec.specifications if s.status is False}
        assert {"Walls (IFC4)", "Doors (IFC4)", "Spaces (IFC4)"} <= failed, name


# ---------------------------------------------------------------------------------------------
# content
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("schema", SCHEMAS)
def test_header_units_contexts_and_spatial_tree_are_filled(opened, files, schema):
    ifc = opened["rect", schema]
    h = ifc.header.file_name
    assert h.name == files["rect", schema].name
    assert h.author == ("Test Surveyor",) and h.organization == ("pcrecon tests",)
    assert h.originating_system.startswith("pcrecon ") and "IfcOpenShell" in h.preprocessor_version
    units = {u.UnitType: (u.Name, u.Prefix) for u in ifc.by_type("IfcSIUnit")}
    assert units == {"LENGTHUNIT": ("METRE", None), "AREAUNIT": ("SQUARE_METRE", None),
                     "VOLUMEUNIT": ("CUBIC_METRE", None), "PLANEANGLEUNIT": ("RADIAN", None)}
    subs = {(c.ContextIdentifier, c.TargetView) for c in ifc.by_type("IfcGeometricRepresentationSubContext")}
    assert {("Body", "MODEL_VIEW"), ("Axis", "GRAPH_VIEW")} <= subs
    project = ifc.by_type("IfcProject")[0]
    site = project.IsDecomposedBy[0].RelatedObjects[0]
    building = site.IsDecomposedBy[0].RelatedObjects[0]
    storeys = building.IsDecomposedBy[0].RelatedObjects
    assert site.is_a("IfcSite") and building.is_a("IfcBuilding")
    assert [s.is_a() for s in storeys] == ["IfcBuildingStorey"]
    assert storeys[0].Elevation == 0.0 and storeys[0].Name == "00 Ground floor"
    histories = ifc.by_type("IfcOwnerHistory")
    assert len(histories) == 1
    assert all(e.OwnerHistory == histories[0] for e in ifc.by_type("IfcRoot"))
    assert histories[0].OwningApplication.ApplicationIdentifier == "pcrecon"
    if schema == "IFC2X3":
        assert len(ifc.by_type("IfcWallStandardCase")) == 4
        assert all(w.is_a("IfcWallStandardCase") for w in ifc.by_type("IfcWall"))
        assert ifc.by_type("IfcElementQuantity")[0].Name == "BaseQuantities"
    else:
        assert [w.is_a() for w in ifc.by_type("IfcWall")] == ["IfcWall"] * 4


@pytest.mark.parametrize("schema", SCHEMAS)
def test_each_opening_voids_its_wall_and_is_filled_by_a_sized_door_or_window(opened, models, schema):
    ifc, model = opened["rect", schema], models["rect"]
    walls = _walls(ifc)
    fills = ifc.by_type("IfcRelFillsElement")
    assert len(ifc.by_type("IfcOpeningElement")) == len(fills) == len(model.openings) == 3
    kinds = sorted(r.RelatedBuildingElement.is_a() for r in fills)
    assert kinds == ["IfcDoor", "IfcWindow", "IfcWindow"]
    for r in fills:
        op, el = r.RelatingOpeningElement, r.RelatedBuildingElement
        assert op.VoidsElements[0].RelatingBuildingElement in walls
        assert el.ContainedInStructure[0].RelatingStructure.is_a("IfcBuildingStorey")
        assert el.OverallWidth > 0.5 and el.OverallHeight > 1.0
        if schema == "IFC4":  # carried by the type, as Bonsai and ArchiCAD do
            import ifcopenshell.util.element as ue

            assert ue.get_predefined_type(el) == el.is_a()[3:].upper()
            assert ue.get_type(el).PredefinedType == el.is_a()[3:].upper()
        # the void is deeper than the wall on both sides
        v, _ = _geom(op)
        wall = op.VoidsElements[0].RelatingBuildingElement
        m = _matrix(wall)
        y = (v - m[:3, 3]) @ m[:3, 1]
        assert y.min() < -0.01 and y.max() > 0.2 + 0.01
    assert sorted(round(d.OverallWidth, 6) for d in ifc.by_type("IfcWindow")) == [1.2, 1.5]
    # each filling sits inside its opening, through the wall's depth: lining (5 cm) + leaf / pane
    for el in ifc.by_type("IfcDoor") + ifc.by_type("IfcWindow"):
        v, f = _geom(el)
        local = (np.linalg.inv(_matrix(el)) @ np.c_[v, np.ones(len(v))].T).T[:, :3]
        w, h, fr = el.OverallWidth, el.OverallHeight, 0.05
        assert local.min(0) == pytest.approx([0, 0, 0], abs=1e-9)
        assert local.max(0) == pytest.approx([w, 0.2, h], abs=1e-9)
        if el.is_a("IfcDoor"):
            want = (2 * fr * h + (w - 2 * fr) * fr) * 0.2 + (w - 2 * fr) * (h - fr) * 0.04
        else:
            want = (w * h - (w - 2 * fr) * (h - 2 * fr)) * 0.2 + (w - 2 * fr) * (h - 2 * fr) * 0.02
        assert _volume(v, f) == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("schema", SCHEMAS)
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_openings_really_cut_the_tessellated_walls(opened, models, scene, schema):
    """ifcopenshell.geom: net wall volume == gross volume minus the openings' volumes (0.1 %)."""
    from pcrecon.export.ifc_layout import plan_layout

    ifc, model = opened[scene, schema], models[scene]
    plans = {f"Wall {w.face_id}": w for w in plan_layout(model).walls}
    n_cut = 0
    for wall in _walls(ifc):
        wp = plans[wall.Name]
        gross = _volume(*_geom(wall, openings=False))
        net = _volume(*_geom(wall))
        assert gross == pytest.approx(wp.gross_volume, rel=1e-3)
        assert net == pytest.approx(_net_volume_expected(model, wall, wp), rel=1e-3)
        n_cut += net < gross * (1 - 1e-3)
    assert n_cut >= len({o.wall_id for o in model.openings})


def _footprints(ifc):
    from shapely.geometry import MultiPoint

    return [MultiPoint(_geom(w, openings=False)[0][:, :2]).convex_hull for w in _walls(ifc)]


JOG = [(0, 0), (2, 0), (2, -0.069), (5, -0.069), (5, 4), (0, 4)]  # a jog thinner than the wall
NICHE = [(0, 0), (2, 0), (2, -0.3), (2.1, -0.3), (2.1, 0), (5, 0), (5, 4), (0, 4)]  # 10 cm wide niche
COLUMN = [[(0, 0), (5, 0), (5, 4), (0, 4)], [(2, 1.5), (2, 2.1), (2.6, 2.1), (2.6, 1.5)]]  # a 0.6 m column


@pytest.mark.parametrize("scene,plan", [("rect", [(0, 0), (5, 0), (5, 4), (0, 4)]),
                                        ("l", [(0, 0), (5, 0), (5, 2), (3, 2), (3, 4), (0, 4)]),
                                        ("jog", JOG), ("niche", NICHE), ("column", COLUMN)])
def test_walls_join_at_corners_without_gap_or_double_volume(opened, scene, plan, tmp_path):
    import ifcopenshell
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from pcrecon.export.ifc import write_ifc

    room = Polygon(plan[0], plan[1:]) if scene == "column" else Polygon(plan)
    if scene in ("jog", "niche", "column"):
        cells = {"jog": [(0, 5, 0, 4, 0.0, 2.5), (2, 5, -0.069, 0, 0.0, 2.5)],
                 "niche": [(0, 5, 0, 4, 0.0, 2.5), (2, 2.1, -0.3, 0, 0.0, 2.5)],
                 "column": [(0, 2, 0, 4, 0.0, 2.5), (2.6, 5, 0, 4, 0.0, 2.5), (2, 2.6, 0, 1.5, 0.0, 2.5),
                            (2, 2.6, 2.1, 4, 0.0, 2.5)]}[scene]
        ifc = ifcopenshell.open(str(write_ifc(tmp_path / f"{scene}.ifc", cells_model(cells))))
    else:
        ifc = opened[scene, "IFC4"]
    prints = _footprints(ifc)
    union = unary_union(prints)
    # no double volume: the footprints only touch
    assert union.area == pytest.approx(sum(p.area for p in prints), abs=1e-9)
    # no gap: walls + room == the room grown by the wall thickness with mitred (square) corners
    outer = room.buffer(0.2, join_style=2)
    assert unary_union([union, room]).symmetric_difference(outer).area < 1e-9
    # and no wall reaches into the room
    assert union.intersection(room).area < 1e-9


def test_two_level_floor_gets_a_slab_per_level_and_the_step_is_part_of_the_upper_slab(opened, models):
    ifc, model = opened["two_level", "IFC4"], models["two_level"]
    slabs = sorted(ifc.by_type("IfcSlab"), key=lambda s: s.Name)
    assert [s.PredefinedType for s in slabs] == ["FLOOR", "FLOOR"]
    lo, hi = (_geom(s)[0] for s in slabs)
    assert lo[:, 2].max() == pytest.approx(0.0) and hi[:, 2].max() == pytest.approx(0.45)
    # the raised slab reaches down to the lower slab's bottom: the step face is closed
    assert hi[:, 2].min() == pytest.approx(lo[:, 2].min()) == pytest.approx(-0.2)
    # the step (0..0.45) and the soffit (2.7..3.0) are not walls; the other six faces are
    assert len(ifc.by_type("IfcWall")) == len(model.wall_faces) - 2 == 6
    ceilings = sorted(ifc.by_type("IfcCovering"), key=lambda c: c.Name)
    assert [c.PredefinedType for c in ceilings] == ["CEILING", "CEILING"]
    low = _geom(ceilings[0])[0]
    assert low[:, 2].min() == pytest.approx(2.7) and low[:, 2].max() == pytest.approx(3.05)


@pytest.mark.parametrize("schema", SCHEMAS)
def test_stairway_becomes_a_stair_whose_flight_holds_every_tread(opened, models, schema):
    ifc, model = opened["stair", schema], models["stair"]
    (stair,) = ifc.by_type("IfcStair")
    (flight,) = ifc.by_type("IfcStairFlight")
    assert flight.Decomposes[0].RelatingObject == stair
    assert stair.ContainedInStructure[0].RelatingStructure.is_a("IfcBuildingStorey")
    if schema == "IFC2X3":
        risers, treads, height = flight.NumberOfRiser, flight.NumberOfTreads, flight.RiserHeight
    else:  # IFC4 deprecates the attributes (buildingSMART rule IFC102): the common pset has them
        import ifcopenshell.util.element as ue

        assert (flight.NumberOfRisers, flight.NumberOfTreads, flight.RiserHeight) == (None, None, None)
        p = ue.get_pset(flight, "Pset_StairFlightCommon")
        risers, treads, height = p["NumberOfRiser"], p["NumberOfTreads"], p["RiserHeight"]
    assert (risers, treads) == (7, 6)
    assert height == pytest.approx(0.18)
    v, f = _geom(flight)
    # six tread blocks, each from 0.2 m below the previous level up to its own level
    assert _volume(v, f) == pytest.approx(sum(0.3 * 1.2 * (0.18 + 0.2) for _ in range(6)), rel=1e-6)
    tops = sorted({round(z, 6) for z in v[:, 2]})
    want = sorted({round(0.18 * k, 6) for k in range(1, 7)} | {round(0.18 * (k - 1) - 0.2, 6) for k in range(1, 7)})
    assert tops == pytest.approx(want)
    floors = sorted(ifc.by_type("IfcSlab"), key=lambda s: s.Name)
    assert [s.PredefinedType for s in floors] == ["FLOOR", "FLOOR"]
    # risers are the stair's, not walls
    assert len(_walls(ifc)) == len(model.wall_faces) - 7 - 1


def test_space_carries_the_interior_solid_and_its_quantities(opened, models):
    import ifcopenshell.util.element as ue

    for scene in ("rect", "l", "stair"):
        ifc, model = opened[scene, "IFC4"], models[scene]
        (space,) = ifc.by_type("IfcSpace")
        assert space.PredefinedType == "INTERNAL"
        assert space.Decomposes[0].RelatingObject.is_a("IfcBuildingStorey")
        v, f = _geom(space)
        assert _volume(v, f) == pytest.approx(model.solid.volume, rel=1e-9)
        q = ue.get_pset(space, "Qto_SpaceBaseQuantities")
        assert q["NetVolume"] == pytest.approx(model.solid.volume)
    q = ue.get_pset(opened["l", "IFC4"].by_type("IfcSpace")[0], "Qto_SpaceBaseQuantities")
    assert q["NetFloorArea"] == pytest.approx(16.0) and q["Height"] == pytest.approx(2.6)
    assert q["GrossCeilingArea"] == pytest.approx(16.0)
    assert q["GrossWallArea"] == pytest.approx(18.0 * 2.6)  # perimeter of the L times the height
    assert q["NetWallArea"] == pytest.approx(18.0 * 2.6 - 0.9 * 2.0 - 1.0 * 1.0)
    q2 = ue.get_pset(opened["l", "IFC2X3"].by_type("IfcSpace")[0], "BaseQuantities")
    assert q2["NetFloorArea"] == pytest.approx(16.0)


@pytest.mark.parametrize("schema", SCHEMAS)
def test_wall_type_layers_psets_and_quantities_match_the_geometry(opened, models, schema):
    import ifcopenshell.util.element as ue

    ifc = opened["rect", schema]
    qname = "BaseQuantities" if schema == "IFC2X3" else "Qto_WallBaseQuantities"
    (wtype,) = ifc.by_type("IfcWallType")
    for w in _walls(ifc):
        assert ue.get_type(w) == wtype
        usage = ue.get_material(w)
        assert usage.is_a("IfcMaterialLayerSetUsage")
        assert usage.LayerSetDirection == "AXIS2" and usage.DirectionSense == "POSITIVE"
        assert usage.OffsetFromReferenceLine == 0.0
        assert usage.ForLayerSet.MaterialLayers[0].LayerThickness == pytest.approx(0.2)
        q = ue.get_pset(w, qname)
        assert q["Width"] == pytest.approx(0.2)
        assert q["GrossVolume"] == pytest.approx(_volume(*_geom(w, openings=False)), rel=1e-9)
        assert q["NetVolume"] == pytest.approx(_volume(*_geom(w)), rel=1e-9)
        assert ue.get_pset(w, "Pset_WallCommon")["Reference"] == wtype.Name
        reps = {r.RepresentationIdentifier: r.RepresentationType for r in w.Representation.Representations}
        assert reps == {"Axis": "Curve2D", "Body": "SweptSolid"}
    # walls of the 5 x 4 room: each extended by the thickness at one end (four convex corners)
    lengths = sorted(round(ue.get_pset(w, qname)["Length"], 6) for w in _walls(ifc))
    assert lengths == [4.2, 4.2, 5.2, 5.2]
    assert len(ifc.by_type("IfcRelConnectsPathElements")) == 4


def test_conventions_match_bonsai_and_archicad(opened, shared_data):
    """Fillings placed relative to their opening, openings relative to their wall, fillings (not
    openings) contained in a storey, walls in a storey, layer usage along AXIS2: all three agree."""
    import ifcopenshell

    refs = {n: ifcopenshell.open(str(shared_data / "ifc" / n)) for n in ("project0-openings.ifc", "AC20-FZK-Haus.ifc")}
    for name, ifc in list(refs.items()) + [("pcrecon", opened["rect", "IFC4"])]:
        fills = ifc.by_type("IfcRelFillsElement")
        assert fills, name
        for r in fills:
            op, el = r.RelatingOpeningElement, r.RelatedBuildingElement
            wall = op.VoidsElements[0].RelatingBuildingElement
            assert el.ObjectPlacement.PlacementRelTo == op.ObjectPlacement, name
            assert op.ObjectPlacement.PlacementRelTo == wall.ObjectPlacement, name
            assert el.ContainedInStructure and not op.ContainedInStructure, name
        assert all(w.ContainedInStructure[0].RelatingStructure.is_a("IfcBuildingStorey")
                   for w in ifc.by_type("IfcWall") if w.ContainedInStructure), name
        assert {u.LayerSetDirection for u in ifc.by_type("IfcMaterialLayerSetUsage")} >= {"AXIS2"}, name
        assert ("ATEND", "ATSTART") in {(c.RelatingConnectionType, c.RelatedConnectionType)
                                         for c in ifc.by_type("IfcRelConnectsPathElements")}, name


# ---------------------------------------------------------------------------------------------
# round trip and georeferencing
# ---------------------------------------------------------------------------------------------
def _axis_world(wall):
    rep = next(r for r in wall.Representation.Representations if r.RepresentationIdentifier == "Axis")
    curve = rep.Items[0]
    pts = curve.Points.CoordList if curve.is_a("IfcIndexedPolyCurve") else [p.Coordinates for p in curve.Points]
    m = _matrix(wall)
    p = np.array([[x, y, 0.0, 1.0] for x, y in pts]) @ m.T
    return p[:, :3]


@pytest.mark.parametrize("schema", SCHEMAS)
@pytest.mark.parametrize("scene", ["georef", "l", "stair", "synth_office", "synth_stairway"])
def test_round_trip_gives_the_interior_corners_and_openings_within_a_millimetre(opened, models, scene, schema):
    ifc, model = opened[scene, schema], models[scene]
    offset = np.asarray(model.offset)
    # geometry stays near the origin even for UTM-scale scans
    coords = np.array([p.Coordinates + (0.0,) * (3 - len(p.Coordinates)) for p in ifc.by_type("IfcCartesianPoint")])
    assert np.abs(coords).max() < 100.0
    # (1) the space body is the interior solid, in global coordinates
    v, _ = _geom(ifc.by_type("IfcSpace")[0])
    got = _to_map(ifc, v)
    want = np.asarray(model.solid.vertices) + offset
    d = np.linalg.norm(got[:, None] - want[None], axis=2)
    assert d.min(1).max() < 1e-3 and d.min(0).max() < 1e-3
    # ... and holds every corner of the model (report.json's "corners")
    d = np.linalg.norm(got[:, None] - (np.asarray(model.corners) + offset)[None], axis=2)
    assert d.min(0).max() < 1e-3
    # (2) every interior wall corner lies on the room-side axis of an IfcWall (bottom edge, 1 mm)
    axes = [(_to_map(ifc, _axis_world(w)), _to_map(ifc, _geom(w, openings=False)[0])) for w in _walls(ifc)]
    from pcrecon.export.ifc_layout import plan_layout

    walls = {w.face_id for w in plan_layout(model).walls}
    for face in model.wall_faces:
        if face.id not in walls:
            continue
        c = np.asarray(face.corners) + offset
        ok = False
        for (a, b), body in axes:
            ab = b - a
            length = float(np.linalg.norm(ab))
            for q in c:
                t = (q - a) @ ab / length**2
                dist_xy = np.linalg.norm((a + t * ab - q)[:2])
                # on the axis line; within the axis, or at most one wall thickness beyond it
                # (a wall shortened at a concave corner, where its partner covers the corner)
                along = max(-t, t - 1.0, 0.0) * length
                if dist_xy > 1e-3 or along > 0.2 + 1e-3 \
                        or not (body[:, 2].min() - 1e-3 <= q[2] <= body[:, 2].max() + 1e-3):
                    break
            else:
                ok = True
                break
        assert ok, f"face {face.id} corners are not on any wall's axis"
    # (3) doors and windows where the model has them
    els = ifc.by_type("IfcDoor") + ifc.by_type("IfcWindow")
    assert len(els) == len(model.openings)
    for o in model.openings:
        want = np.asarray(o.corners) + offset
        best = np.inf
        for el in els:
            if el.is_a()[3:].lower() != o.kind:
                continue
            m = _matrix(el)
            x, z, org = m[:3, 0], m[:3, 2], m[:3, 3]
            local = np.array([org, org + x * el.OverallWidth, org + x * el.OverallWidth + z * el.OverallHeight,
                              org + z * el.OverallHeight])
            best = min(best, float(np.linalg.norm(_to_map(ifc, local) - want, axis=1).max()))
        assert best < 1e-3


@pytest.mark.parametrize("schema", SCHEMAS)
def test_scan_offset_and_crs_go_into_the_map_conversion(opened, schema):
    ifc = opened["georef", schema]
    e, n, h, a, b, s = _map(ifc)
    assert (e, n, h, a, b, s) == (512345.25, 5403210.75, 40.0, 1.0, 0.0, 1.0)
    if schema == "IFC4":
        (mc,) = ifc.by_type("IfcMapConversion")
        assert mc.TargetCRS.Name == "EPSG:25832" and mc.TargetCRS.MapUnit.Name == "METRE"
        assert mc.SourceCRS.is_a("IfcGeometricRepresentationContext")
    else:
        import ifcopenshell.util.element as ue

        assert ue.get_pset(ifc.by_type("IfcProject")[0], "ePSet_ProjectedCRS")["Name"] == "EPSG:25832"
    assert ifc.by_type("IfcBuilding")[0].ElevationOfRefHeight == 40.0
    # a model without offset and CRS carries no georeferencing at all
    assert _map(opened["rect", schema]) == (0.0, 0.0, 0.0, 1.0, 0.0, 1.0)


def test_far_away_local_coordinates_are_moved_to_the_origin_and_into_the_map_conversion(tmp_path):
    import ifcopenshell

    from pcrecon.export.ifc import write_ifc

    far = cells_model([(700000.0, 700005.0, 5400100.0, 5400104.0, 0.0, 2.8)],
                      openings=[("door", face_at("y", 5400100.0), 1.0, 0.0, 0.9, 2.0)])
    ifc = ifcopenshell.open(str(write_ifc(tmp_path / "far.ifc", far)))
    coords = np.array([p.Coordinates + (0.0,) * (3 - len(p.Coordinates)) for p in ifc.by_type("IfcCartesianPoint")])
    assert np.abs(coords).max() < 100.0
    v, _ = _geom(ifc.by_type("IfcSpace")[0])
    got = _to_map(ifc, v)
    d = np.linalg.norm(got[:, None] - np.asarray(far.solid.vertices)[None], axis=2)
    assert d.min(1).max() < 1e-6


# ---------------------------------------------------------------------------------------------
# determinism
# ---------------------------------------------------------------------------------------------
def test_same_model_gives_a_byte_identical_file_in_another_process(files, tmp_path):
    import ifcopenshell

    out = tmp_path / "again.ifc"
    code = ("import sys; sys.path.insert(0, sys.argv[2]); from test_export_ifc import georef_room; "
            "from pcrecon.export.ifc import write_ifc; "
            "write_ifc(sys.argv[1], georef_room(), author='Test Surveyor', organization='pcrecon tests')")
    env = dict(os.environ, PYTHONHASHSEED="4242")
    subprocess.run([sys.executable, "-c", code, str(out.with_name("georef_IFC4.ifc")), str(ROOT / "tests")],
                   check=True, env=env, cwd=str(ROOT), timeout=120)
    assert out.with_name("georef_IFC4.ifc").read_bytes() == files["georef", "IFC4"].read_bytes()
    guids = [e.GlobalId for e in ifcopenshell.open(str(files["georef", "IFC4"])).by_type("IfcRoot")]
    assert len(set(guids)) == len(guids) and all(len(g) == 22 for g in guids)


def test_the_writer_needs_neither_ifcopenshell_api_nor_a_second_owner_history(files, tmp_path):
    """ifcopenshell.api costs more to import than writing the file; the writer creates the
    entities itself, with the one shared owner history and no gaps in the entity ids."""
    import ifcopenshell

    code = ("import sys; sys.path.insert(0, sys.argv[2]); from test_export_ifc import stair_geo; "
            "from pcrecon.export.ifc import write_ifc; write_ifc(sys.argv[1], stair_geo()); "
            "print(sorted(m for m in sys.modules if m.startswith('ifcopenshell.api')))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "s.ifc"), str(ROOT / "tests")], check=True,
                         cwd=str(ROOT), timeout=120, capture_output=True, text=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
    for (scene, schema), path in files.items():
        ifc = ifcopenshell.open(str(path))
        assert len(ifc.by_type("IfcOwnerHistory")) == 1, (scene, schema)
        ids = sorted(e.id() for e in ifc)
        assert ids == list(range(1, len(ids) + 1)), (scene, schema)


def test_different_models_and_timestamps_give_different_guids_and_headers(models, tmp_path, monkeypatch):
    import ifcopenshell

    from pcrecon.export.ifc import write_ifc

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)

    a = ifcopenshell.open(str(write_ifc(tmp_path / "a.ifc", models["rect"])))
    b = ifcopenshell.open(str(write_ifc(tmp_path / "b.ifc", models["l"])))
    c = ifcopenshell.open(str(write_ifc(tmp_path / "c.ifc", models["rect"], timestamp=1767225600)))
    ga, gb = ({e.GlobalId for e in f.by_type("IfcRoot")} for f in (a, b))
    assert not ga & gb
    assert a.header.file_name.time_stamp == "2000-01-01T00:00:00"
    assert c.header.file_name.time_stamp == "2026-01-01T00:00:00"
    assert c.by_type("IfcOwnerHistory")[0].CreationDate == 1767225600
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # the reproducible-builds convention
    d = ifcopenshell.open(str(write_ifc(tmp_path / "d.ifc", models["rect"])))
    assert d.header.file_name.time_stamp == "2023-11-14T22:13:20"


# ---------------------------------------------------------------------------------------------
# an independent reader: web-ifc
# ---------------------------------------------------------------------------------------------
def _web_ifc_available():
    return shutil.which("node") and (WEBIFC / "node_modules" / "web-ifc").is_dir()


def test_web_ifc_opens_every_file_with_matching_counts_and_geometry(files, opened, models):
    if not _web_ifc_available():
        if os.environ.get("CI"):
            raise RuntimeError("CI expects node and tests/webifc/node_modules (make env runs npm install)")
        pytest.skip("node or web-ifc not installed (npm install --prefix tests/webifc)")
    from pcrecon.export.ifc_layout import plan_layout

    keys = sorted(files)
    proc = subprocess.run(["node", str(WEBIFC / "check.mjs")] + [str(files[k]) for k in keys],
                          capture_output=True, text=True, timeout=300, check=True)
    results = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    assert len(results) == len(keys)
    for (scene, schema), r in zip(keys, results):
        model, ifc = models[scene], opened[scene, schema]
        assert "error" not in r, r.get("error")
        assert r["schema"] == schema
        wall_key = "IfcWallStandardCase" if schema == "IFC2X3" else "IfcWall"
        counts = r["counts"]
        n_walls = len(plan_layout(model).walls)
        assert counts[wall_key] == n_walls == len(_walls(ifc))
        assert counts["IfcDoor"] == sum(o.kind == "door" for o in model.openings)
        assert counts["IfcWindow"] == sum(o.kind == "window" for o in model.openings)
        assert counts["IfcSpace"] == 1
        for cls in (wall_key, "IfcDoor", "IfcWindow", "IfcSpace", "IfcSlab", "IfcCovering", "IfcStairFlight"):
            assert all(e["has_geometry"] for e in r["elements"][cls]), (scene, schema, cls)
        # web-ifc's own boolean engine cuts the same volume out of the walls
        for e in r["elements"][wall_key]:
            w = next(x for x in _walls(ifc) if x.Name == e["name"])
            assert e["volume"] == pytest.approx(_volume(*_geom(w)), rel=1e-3), (scene, schema, e["name"])
        (sp,) = r["elements"]["IfcSpace"]
        assert sp["volume"] == pytest.approx(model.solid.volume, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------
def test_bad_parameters_and_inconsistent_models_raise_clear_errors_and_leave_no_file(models, tmp_path):
    from dataclasses import replace

    from pcrecon.export.ifc import write_ifc

    good = tmp_path / "model.ifc"
    write_ifc(good, models["rect"])
    before = good.read_bytes()
    with pytest.raises(InvalidParameter, match="schema"):
        write_ifc(good, models["rect"], schema="IFC5")
    with pytest.raises(InvalidParameter, match="wall_thickness"):
        write_ifc(good, models["rect"], wall_thickness=0.0)
    with pytest.raises(InvalidParameter, match=".ifc"):
        write_ifc(tmp_path / "model.txt", models["rect"])
    orphan = replace(models["rect"], openings=(Opening("door", 99, models["rect"].openings[0].corners),))
    with pytest.raises(IfcError, match="wall face 99"):
        write_ifc(good, orphan)
    outside = replace(models["rect"], openings=(Opening("window", models["rect"].openings[1].wall_id,
                                                        np.asarray(models["rect"].openings[1].corners) + [0, 0, 5.0]),))
    with pytest.raises(IfcError, match="not a rectangle inside"):
        write_ifc(good, outside)
    face = models["rect"].wall_faces[0]
    nan_face = WallFace(face.id, np.where(np.eye(4, 3, dtype=bool), np.nan, face.corners), face.normal)
    with pytest.raises(IfcError, match="finite"):
        write_ifc(good, replace(models["rect"], wall_faces=(nan_face,) + models["rect"].wall_faces[1:]))
    flat = WallFace(face.id, face.corners, np.array([0.0, 0.0, 1.0]))
    with pytest.raises(IfcError, match="not horizontal"):
        write_ifc(good, replace(models["rect"], wall_faces=(flat,) + models["rect"].wall_faces[1:]))
    twice = models["rect"].wall_faces + (models["rect"].wall_faces[0],)
    with pytest.raises(IfcError, match="twice"):
        write_ifc(good, replace(models["rect"], wall_faces=twice))
    with pytest.raises(IfcError, match="offset"):
        write_ifc(good, replace(models["rect"], offset=np.array([np.nan, 0.0, 0.0])))
    assert good.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.ifc"]


# ---------------------------------------------------------------------------------------------
# the real thing: scan -> pcrecon-ifc build -> model.ifc vs report.json
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scene", ["georef_room", "stairway"])
def test_build_of_a_synthetic_scan_writes_an_ifc_that_round_trips_report_json(scene, tmp_path):
    import ifcopenshell
    from ifctester import ids

    from pcrecon import synth
    from pcrecon.workflows.build import build

    cloud, _ = synth.scan(getattr(synth, scene)(seed=0), seed=0, step_deg=1.0)
    model = build(cloud, outdir=tmp_path / "out")
    ifc = ifcopenshell.open(str(tmp_path / "out" / "model.ifc"))
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    offset = np.asarray(report["frame"]["offset"], float)
    assert np.allclose(offset, model.offset)
    spec = ids.open(str(IDS_PATH))
    spec.validate(ifc, should_filter_version=True)
    assert [s.name for s in spec.specifications if s.status is False] == []
    # corners of report.json are vertices of the IfcSpace body, after IfcMapConversion
    v, _ = _geom(ifc.by_type("IfcSpace")[0])
    got = _to_map(ifc, v)
    corners = np.asarray(report["corners"], float) + offset
    d = np.linalg.norm(got[:, None] - corners[None], axis=2)
    assert len(corners) >= 8 and d.min(0).max() < 1e-3
    # every opening of report.json has its door/window there
    els = ifc.by_type("IfcDoor") + ifc.by_type("IfcWindow")
    assert len(els) == len(report["openings"]) >= 1
    for o in report["openings"]:
        want = np.asarray(o["corners"], float) + offset
        errs = []
        for el in els:
            if el.is_a()[3:].lower() != o["kind"]:
                continue
            m = _matrix(el)
            x, z, org = m[:3, 0], m[:3, 2], m[:3, 3]
            local = np.array([org, org + x * el.OverallWidth, org + x * el.OverallWidth + z * el.OverallHeight,
                              org + z * el.OverallHeight])
            errs.append(float(np.linalg.norm(_to_map(ifc, local) - want, axis=1).max()))
        assert min(errs) < 1e-3
    # and the walls are really cut where the openings are
    from pcrecon.export.ifc_layout import plan_layout

    plans = {f"Wall {w.face_id}": w for w in plan_layout(model).walls}
    for wall in _walls(ifc):
        assert _volume(*_geom(wall)) == pytest.approx(_net_volume_expected(model, wall, plans[wall.Name]), rel=1e-3)


def test_a_floor_with_a_hole_becomes_a_slab_with_a_void(tmp_path):
    """Level polygons: counter-clockwise outlines, clockwise holes (a column through the room)."""
    from dataclasses import replace

    import ifcopenshell

    from pcrecon.export.ifc import write_ifc

    m = cells_model([(0, 2, 0, 4, 0.0, 2.5), (2.6, 5, 0, 4, 0.0, 2.5), (2, 2.6, 0, 1.5, 0.0, 2.5),
                     (2, 2.6, 2.1, 4, 0.0, 2.5)])
    outer = np.array([[0, 0, 0], [5, 0, 0], [5, 4, 0], [0, 4, 0]], float)
    hole = np.array([[2, 1.5, 0], [2, 2.1, 0], [2.6, 2.1, 0], [2.6, 1.5, 0]], float)  # clockwise
    levels = tuple(replace(lv, polygons=(outer, hole)) if lv.kind == "floor" else lv for lv in m.levels)
    ifc = ifcopenshell.open(str(write_ifc(tmp_path / "column.ifc", replace(m, levels=levels))))
    (slab,) = ifc.by_type("IfcSlab")
    assert _volume(*_geom(slab)) == pytest.approx((20.0 - 0.36) * 0.2, rel=1e-9)
    assert ifc.by_type("IfcArbitraryProfileDefWithVoids")


def test_a_floor_a_storey_height_up_starts_a_new_storey_holding_its_slab_and_walls(tmp_path):
    import ifcopenshell

    from pcrecon.export.ifc import write_ifc

    m = stair_hall(n_steps=16)  # 17 risers of 0.18 m: the top floor is 3.06 m up
    ifc = ifcopenshell.open(str(write_ifc(tmp_path / "two_storeys.ifc", m)))
    storeys = sorted(ifc.by_type("IfcBuildingStorey"), key=lambda s: s.Elevation)
    assert [s.Elevation for s in storeys] == pytest.approx([0.0, 3.06])
    assert [s.Name for s in storeys] == ["00 Ground floor", "01 First floor"]
    upper = {e.Name for r in storeys[1].ContainsElements for e in r.RelatedElements}
    lower = {e.Name for r in storeys[0].ContainsElements for e in r.RelatedElements}
    assert "Floor +3.060" in upper and "Floor +0.000" in lower and "Stair 1" in lower
    assert any(n.startswith("Wall") for n in upper) and any(n.startswith("Wall") for n in lower)
    # elements of the upper storey are placed relative to it, and still land where the model has them
    slab = next(e for r in storeys[1].ContainsElements for e in r.RelatedElements if e.Name == "Floor +3.060")
    assert slab.ObjectPlacement.PlacementRelTo == storeys[1].ObjectPlacement
    assert _geom(slab)[0][:, 2].max() == pytest.approx(3.06)


def _aabb_overlap(a, b):
    lo, hi = np.maximum(a[0], b[0]), np.minimum(a[1], b[1])
    return float(np.prod(np.clip(hi - lo, 0.0, None)))


@pytest.mark.parametrize("seed", range(12))
def test_random_rooms_walls_neither_overlap_nor_leave_corner_gaps_nor_enter_the_room(seed):
    """pcrecon.synth.random_room (1-3 boxes, own ceiling heights, rotated): exact ground-truth faces."""
    from pcrecon import synth
    from pcrecon.export.ifc_layout import plan_layout

    scene = synth.random_room(seed)
    gt = synth.ground_truth(scene)
    walls = plan_layout(synth_model_of(gt)).walls
    unit = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    boxes = []  # wall boxes in the room frame, where they are axis-aligned
    for w in walls:
        pts = (w.origin + unit[:, :1] * w.length * w.xdir + unit[:, 1:2] * w.thickness * w.ydir
               + unit[:, 2:] * [0, 0, w.height])
        r = gt.to_room(pts)
        boxes.append((r.min(0), r.max(0)))
    overlap = sum(_aabb_overlap(boxes[i], boxes[j]) for i in range(len(boxes)) for j in range(i))
    assert overlap < 1e-9
    intrusion = sum(_aabb_overlap(b, (np.asarray(lo), np.asarray(hi))) for b in boxes for lo, hi in gt.boxes_room)
    assert intrusion < 1e-9
    # corner probes: half a thickness behind each face end and half a thickness beyond it, at mid-height;
    # where that point is outside the room, a wall must hold it (convex corner: the extension)
    probes = 0
    for w in walls:
        face0 = w.origin + w.xdir * w.start_adjust
        for p in (face0 - w.xdir * 0.1, face0 + w.xdir * (w.face_length + 0.1)):
            q = p + w.ydir * 0.1 + [0, 0, 0.5 * w.height]
            if gt.inside(q[None])[0]:
                continue
            probes += 1
            rq = gt.to_room(q[None])[0]
            assert any(np.all(rq >= lo - 1e-9) and np.all(rq <= hi + 1e-9) for lo, hi in boxes), (seed, w.face_id)
    assert probes >= 4


def _inside_mesh(points, verts, faces):
    """Ray-parity point-in-closed-mesh test (one skew ray per point)."""
    d = np.array([0.5773, 0.5774, 0.5775])
    d /= np.linalg.norm(d)
    t = np.asarray(verts, float)[np.asarray(faces)]
    v0, e1, e2 = t[:, 0], t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    out = []
    for p in np.atleast_2d(points):
        h = np.cross(d, e2)
        a = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(a) > 1e-12
        f = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
        s = p - v0
        u = f * np.einsum("ij,ij->i", s, h)
        q = np.cross(s, e1)
        v = f * (q @ d)
        dist = f * np.einsum("ij,ij->i", e2, q)
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (dist > 0)
        out.append(bool(hit.sum() % 2))
    return np.array(out)


@pytest.mark.parametrize("scene", ["rect", "l", "two_level", "stair_geo", "synth_office", "synth_stairway"])
def test_space_boundaries_tile_the_interior_surface_with_normals_pointing_out(opened, models, scene):
    import ifcopenshell.util.placement as up

    for schema in SCHEMAS:
        ifc, model = opened[scene, schema], models[scene]
        (space,) = ifc.by_type("IfcSpace")
        rels = ifc.by_type("IfcRelSpaceBoundary")
        assert all(r.RelatingSpace == space and r.PhysicalOrVirtualBoundary == "PHYSICAL" for r in rels)
        related = [r.RelatedBuildingElement for r in rels]
        assert all(related.count(w) == 1 for w in _walls(ifc))
        assert all(related.count(e) >= 1 for e in ifc.by_type("IfcDoor") + ifc.by_type("IfcWindow"))
        assert {e.is_a() for e in related} <= {"IfcWall", "IfcWallStandardCase", "IfcDoor", "IfcWindow", "IfcSlab",
                                              "IfcStairFlight", "IfcCovering"}
        m_space = _matrix(space)
        total = 0.0
        for r in rels:
            surf = r.ConnectionGeometry.SurfaceOnRelatingElement
            m = m_space @ np.asarray(up.get_axis2placement(surf.BasisSurface.Position), float)
            outer = np.array([p.Coordinates for p in surf.OuterBoundary.Points][:-1], float)
            area = abs(polygon_area(np.c_[outer, np.zeros(len(outer))]))
            if r.Description != "opening":
                area -= sum(abs(polygon_area(np.c_[np.array([p.Coordinates for p in h.Points][:-1]), np.zeros(4)]))
                            for h in surf.InnerBoundaries)
            total += area
            c = (m @ np.r_[outer.mean(0), 0.0, 1.0])[:3]
            n = m[:3, 2]
            # back to the model's local frame through the map conversion (geometry may be shifted)
            probe = _to_map(ifc, np.array([c - 0.005 * n, c + 0.005 * n])) - np.asarray(model.offset)
            inside = _inside_mesh(probe, model.solid.vertices, model.solid.faces)
            assert inside.tolist() == [True, False], (scene, schema, r.Description, r.RelatedBuildingElement.Name)
        # together they are the whole interior surface, openings included
        t = np.asarray(model.solid.vertices)[np.asarray(model.solid.faces)]
        surface = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
        assert total == pytest.approx(surface, rel=1e-6)


def test_cli_build_writes_an_ifc2x3_with_the_requested_wall_thickness(tmp_path):
    import ifcopenshell
    import ifcopenshell.util.element as ue

    from pcrecon import synth
    from pcrecon.cli import main

    cloud, gt = synth.scan(synth.georef_room(seed=0), seed=0, step_deg=1.5)
    scan = tmp_path / "room.laz"
    synth.write_scan(scan, cloud, gt)
    out = tmp_path / "bim"
    assert main(["build", str(scan), "-o", str(out), "--schema", "IFC2X3", "--wall-thickness", "0.3", "--quiet"]) == 0
    ifc = ifcopenshell.open(str(out / "model.ifc"))
    assert ifc.schema == "IFC2X3"
    walls = ifc.by_type("IfcWallStandardCase")
    assert len(walls) == 4
    assert {round(ue.get_pset(w, "BaseQuantities")["Width"], 9) for w in walls} == {0.3}
    # georeferenced end to end: the space lands on the true room corners (UTM), within the
    # reconstruction's accuracy
    v, _ = _geom(ifc.by_type("IfcSpace")[0])
    got = _to_map(ifc, v)
    true = np.asarray(gt.corners) + np.asarray(gt.offset)
    assert np.abs(got).max() > 5e6
    assert np.linalg.norm(true[:, None] - got[None], axis=2).min(1).max() < 0.05


def test_a_thin_partition_gets_two_half_walls_that_neither_overlap_nor_enter_the_room(tmp_path):
    import ifcopenshell
    import ifcopenshell.util.element as ue

    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.ifc_layout import plan_layout

    # U-shaped room around a 10 cm partition (x 2.0..2.1, y 2..4)
    cells = [(0, 5, 0, 2, 0.0, 2.5), (0, 2, 2, 4, 0.0, 2.5), (2.1, 5, 2, 4, 0.0, 2.5)]
    model = cells_model(cells)
    walls = plan_layout(model).walls
    unit = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    boxes = []
    for w in walls:
        pts = (w.origin + unit[:, :1] * w.length * w.xdir + unit[:, 1:2] * w.thickness * w.ydir
               + unit[:, 2:] * [0, 0, w.height])
        boxes.append((pts.min(0), pts.max(0)))
    assert sum(_aabb_overlap(boxes[i], boxes[j]) for i in range(len(boxes)) for j in range(i)) < 1e-9
    rooms = [(np.array([c[0], c[2], c[4]], float), np.array([c[1], c[3], c[5]], float)) for c in cells]
    assert sum(_aabb_overlap(b, r) for b in boxes for r in rooms) < 1e-9
    # the partition is filled exactly by the two half walls and the wall behind its end face
    partition = (np.array([2.0, 2.0, 0.0]), np.array([2.1, 4.0, 2.5]))
    assert sum(_aabb_overlap(b, partition) for b in boxes) == pytest.approx(0.1 * 2.0 * 2.5)
    ifc = ifcopenshell.open(str(write_ifc(tmp_path / "partition.ifc", model)))
    assert sorted(t.Name for t in ifc.by_type("IfcWallType")) == ["As-built wall 200 mm", "As-built wall 50 mm"]
    thin = [w for w in ifc.by_type("IfcWall") if ue.get_type(w).Name == "As-built wall 50 mm"]
    assert len(thin) == 2
    assert all(ue.get_material(w).ForLayerSet.MaterialLayers[0].LayerThickness == pytest.approx(0.05) for w in thin)
    assert all(_volume(*_geom(w)) == pytest.approx(ue.get_pset(w, "Qto_WallBaseQuantities")["NetVolume"]) for w in thin)


def test_a_real_room_scan_exports_a_valid_ifc_with_real_cuts(shared_data, tmp_path):
    """PCL's room scan: a messy reconstruction (many levels, short faces) still gives a clean IFC."""
    import ifcopenshell
    import ifcopenshell.validate
    from ifctester import ids

    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.ifc_layout import plan_layout
    from pcrecon.workflows.build import build

    model = build(str(shared_data / "scans" / "room_scan1.pcd"), write=False)
    ifc = ifcopenshell.open(str(write_ifc(tmp_path / "room.ifc", model)))
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(ifc, log, express_rules=False)
    assert log.statements == []
    spec = ids.open(str(IDS_PATH))
    spec.validate(ifc, should_filter_version=True)
    assert [s.name for s in spec.specifications if s.status is False] == []
    plans = {f"Wall {w.face_id}": w for w in plan_layout(model).walls}
    assert len(plans) >= 4
    for wall in _walls(ifc):
        assert _volume(*_geom(wall)) == pytest.approx(_net_volume_expected(model, wall, plans[wall.Name]), rel=1e-3)
