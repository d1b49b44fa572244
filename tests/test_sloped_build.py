"""``build`` writes a room under sloped ceilings (issue 19): the IFC read back against the truth.

The IfcSpace body is the box cut by the slope planes, the walls are clipped under them (gable walls
reach the ridge, knee walls end at the slope), each slope is an IfcSlab ROOF with its pitch; a slope
seen only in a small patch is refused (exit 2), never a guessed roof.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from pcrecon.manhattan.reconstruct import reconstruct
from pcrecon.manhattan.slopes import SlopedCeilingError
from pcrecon.model import Mesh
from test_export_ifc import WEBIFC


def _geom(e):
    import ifcopenshell.geom

    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    g = ifcopenshell.geom.create_shape(s, e).geometry
    return np.array(g.verts, float).reshape(-1, 3), np.array(g.faces, np.int64).reshape(-1, 3)


@pytest.fixture(scope="module")
def attic():
    """Attic seed 0 (tuning): a gable of 44.4 and 47.4 degrees, knee walls 0.81 m, 3 clutter boxes."""
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(0, step_deg=0.6)
    return cloud, truth, st, reconstruct(cloud, stations=st)


@pytest.fixture(scope="module")
def written(attic, tmp_path_factory):
    from pcrecon.export.ifc import write_ifc

    model = attic[3]
    out = {}
    for schema in ("IFC4", "IFC2X3"):
        p = tmp_path_factory.mktemp("sloped") / f"{schema}.ifc"
        write_ifc(p, model, schema=schema, timestamp=0)
        out[schema] = p
    return out


def _shift(model, f):
    # the file's frame: the model's less the writer's shift (lowest floor at the datum)
    (sp,) = f.by_type("IfcSpace")
    v, _ = _geom(sp)
    return np.asarray(model.solid.vertices).min(axis=0) - v.min(axis=0)


@pytest.mark.parametrize("schema", ["IFC4", "IFC2X3"])
def test_the_written_space_is_the_attic_under_its_slopes(attic, written, schema):
    import ifcopenshell

    cloud, truth, st, model = attic
    f = ifcopenshell.open(str(written[schema]))
    (sp,) = f.by_type("IfcSpace")
    v, t = _geom(sp)
    assert Mesh(v, t).volume == pytest.approx(truth.solid.volume, rel=0.02)
    # its height is the ridge's above the floor (the box's virtual top is gone)
    tv = np.asarray(truth.solid.vertices)
    assert np.ptp(v[:, 2]) == pytest.approx(np.ptp(tv[:, 2]), abs=0.01)
    roofs = [e for e in f.by_type("IfcSlab") if e.PredefinedType == "ROOF"]
    assert len(roofs) == 2
    pitches = sorted(float(np.degrees(p.NominalValue.wrappedValue)) for r in roofs for d in r.IsDefinedBy
                     if d.is_a("IfcRelDefinesByProperties") and d.RelatingPropertyDefinition.is_a("IfcPropertySet")
                     for p in d.RelatingPropertyDefinition.HasProperties if p.Name == "PitchAngle")
    assert np.allclose(pitches, sorted(s.pitch_deg for s in truth.slopes), atol=0.1)
    assert not f.by_type("IfcCovering")  # (no flat ceiling at the box's virtual top)
    # the space's quantities follow its solid: height to the ridge, volume, the slopes as its ceiling
    q = {x.Name: x[3] for d in sp.IsDefinedBy if d.is_a("IfcRelDefinesByProperties")
         and d.RelatingPropertyDefinition.is_a("IfcElementQuantity") for x in d.RelatingPropertyDefinition.Quantities}
    assert q["Height"] == pytest.approx(np.ptp(tv[:, 2]), abs=0.01)
    assert q["NetVolume"] == pytest.approx(truth.solid.volume, rel=0.02)
    tf = np.asarray(truth.solid.faces)
    cr = np.cross(tv[tf[:, 1]] - tv[tf[:, 0]], tv[tf[:, 2]] - tv[tf[:, 0]])
    up = cr[:, 2] / np.linalg.norm(cr, axis=1) > 0.1
    assert q["GrossCeilingArea"] == pytest.approx(0.5 * np.linalg.norm(cr[up], axis=1).sum(), rel=0.02)


def test_gable_walls_reach_the_ridge_and_knee_walls_end_at_the_slope(attic, written):
    import ifcopenshell

    cloud, truth, st, model = attic
    f = ifcopenshell.open(str(written["IFC4"]))
    shift = _shift(model, f)
    tv = np.asarray(truth.solid.vertices) - shift
    tops = []
    for w in f.by_type("IfcWall"):
        wv, _ = _geom(w)
        face = [fc for fc in model.wall_faces if f"Wall {fc.id}" == w.Name][0]
        n, c = np.asarray(face.normal, float), np.asarray(face.corners, float)[0] - shift
        top = wv[np.abs((wv - c) @ n) < 0.01, 2].max()  # the body's top on the interior face
        true_top = tv[np.abs((tv - c) @ n) < 0.05, 2].max()  # the truth room's highest point on that face
        assert top == pytest.approx(true_top, abs=0.01), w.Name
        tops.append(top)
    ridge, knee = tv[:, 2].max(), truth.spec["knee"] + tv[:, 2].min()
    assert sorted(tops)[-2:] == pytest.approx([ridge, ridge], abs=0.01)  # the two gables
    assert sorted(tops)[:2] == pytest.approx([knee, knee], abs=0.02)  # the two knee walls
    # the quantities are the clipped body's
    for w in f.by_type("IfcWall"):
        q = {x.Name: x[3] for d in w.IsDefinedBy if d.is_a("IfcRelDefinesByProperties")
             and d.RelatingPropertyDefinition.is_a("IfcElementQuantity") for x in d.RelatingPropertyDefinition.Quantities}
        v, t = _geom(w)
        assert q["NetVolume"] == pytest.approx(Mesh(v, t).volume, rel=1e-6)
        assert q["Height"] == pytest.approx(np.ptp(v[:, 2]), abs=1e-6)


@pytest.mark.parametrize("schema", ["IFC4", "IFC2X3"])
def test_the_sloped_room_file_passes_validate_and_the_ids(written, schema):
    import ifcopenshell

    from test_export_building import _problems

    assert _problems(ifcopenshell.open(str(written[schema]))) == ([], [])


def test_web_ifc_reads_the_clipped_walls_and_roof_slabs_as_ifcopenshell_does(written):
    import ifcopenshell

    if shutil.which("node") is None or not (WEBIFC / "node_modules" / "web-ifc").exists():
        pytest.skip("node or web-ifc not installed (npm install --prefix tests/webifc)")
    proc = subprocess.run(["node", str(WEBIFC / "check.mjs"), str(written["IFC4"]), str(written["IFC2X3"])],
                          capture_output=True, text=True, timeout=300, check=True)
    for line, schema in zip(proc.stdout.splitlines(), ("IFC4", "IFC2X3")):
        r = json.loads(line)
        assert "error" not in r
        f = ifcopenshell.open(str(written[schema]))
        for cls in ("IfcWallStandardCase" if schema == "IFC2X3" else "IfcWall", "IfcSlab", "IfcSpace"):
            for e in r["elements"][cls]:
                x = next(y for y in f.by_type(cls) if y.Name == e["name"])
                assert e["has_geometry"]
                assert e["volume"] == pytest.approx(Mesh(*_geom(x)).volume, rel=1e-3), (schema, e["name"])


def test_the_same_scan_writes_the_same_file(attic, written, tmp_path):
    from pcrecon.export.ifc import write_ifc

    again = reconstruct(attic[0], stations=attic[2])
    write_ifc(tmp_path / "IFC4.ifc", again, timestamp=0)  # (the header names the file)
    assert (tmp_path / "IFC4.ifc").read_bytes() == written["IFC4"].read_bytes()


def test_the_report_lists_each_slope(attic):
    truth, model = attic[1], attic[3]
    rows = model.stats["slopes"]
    assert len(rows) == 2
    for t in truth.slopes:
        r = min(rows, key=lambda r: abs(r["pitch_deg"] - t.pitch_deg))
        assert abs(r["pitch_deg"] - t.pitch_deg) < 0.1
        assert abs((r["falls_towards_deg"] - t.falls_towards_deg + 180) % 360 - 180) < 0.5
        assert r["face_area_m2"] > 5 and 0.5 <= r["seen_share"] <= 1.0


def test_a_slope_seen_only_in_a_small_patch_is_refused(attic):
    """The same attic with one slope's points cut to a 1.2 x 1.2 m patch (a hatch's view): refused by name."""
    cloud, truth, st, _ = attic
    from pcrecon.cloud import PointCloud

    s = truth.slopes[0]
    xyz = cloud.xyz
    on = np.abs(xyz @ s.normal - s.offset) < 0.05
    centre = xyz[on].mean(axis=0)
    patch = on & (np.abs(xyz - centre)[:, :2].max(axis=1) < 0.6)
    thin = PointCloud(xyz[~on | patch], offset=cloud.offset, crs=cloud.crs)
    with pytest.raises(SlopedCeilingError) as e:
        reconstruct(thin, stations=st)
    assert "pitched" in str(e.value)


def test_clip_half_plane_keeps_the_part_below_the_line():
    from pcrecon.geometry.polygons import clip_half_plane, polygon_area

    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    assert polygon_area(clip_half_plane(sq, (1.0, 0.0), 0.5)) == pytest.approx(1.0)  # x <= 0.5
    assert polygon_area(clip_half_plane(sq, (1.0, 1.0), 2.0)) == pytest.approx(2.0)  # below the diagonal
    assert len(clip_half_plane(sq, (1.0, 0.0), -1.0)) == 0
    assert np.array_equal(clip_half_plane(sq, (0.0, 1.0), 5.0), sq)


def _cut_to_patch(cloud, slope, half: float):
    """The scan with the points on ``slope`` cut to a square patch (half side ``half`` m in plan) around their
    centre: a slope seen through a hatch, or glazed / dark but for a patch."""
    from pcrecon.cloud import PointCloud

    xyz = cloud.xyz
    on = np.abs(xyz @ slope.normal - slope.offset) < 0.05
    patch = on & (np.abs(xyz - xyz[on].mean(axis=0))[:, :2].max(axis=1) < half)
    return PointCloud(xyz[~on | patch], offset=cloud.offset, crs=cloud.crs)


@pytest.fixture(scope="module")
def lean_to_with_collar():
    """Attic seed 6 (tuning): a 40.4-degree lean-to from a 1.06 m knee wall up to a collar ceiling at 2.72 m."""
    from pcrecon.synth.attic import scan_attic

    return scan_attic(6, step_deg=0.6)


@pytest.mark.parametrize("half", [0.6, 0.3])
def test_a_lean_to_seen_in_a_patch_beyond_the_collar_is_refused_not_a_box(lean_to_with_collar, half):
    """Seed 6 with its slope cut to a square patch (1.2 m: 2.1 m^2 on the slope; 0.6 m: under the 1 m^2 a
    slope needs elsewhere).  The box under the collar found no wall on the slope's side (the knee wall is
    1.9 m beyond the collar's edge) and ended there: a 62.8 m^3 box for the 78.7 m^3 room, written with exit 0.
    The patch lies outside that box, where the slope search did not look."""
    cloud, truth, st = lean_to_with_collar
    with pytest.raises(SlopedCeilingError) as e:
        reconstruct(_cut_to_patch(cloud, truth.slopes[0], half), stations=st)
    assert "40.4 deg" in str(e.value) and "\n" not in str(e.value)


def test_the_lean_to_with_collar_scanned_whole_is_written_under_its_slope(lean_to_with_collar):
    from pcrecon.manhattan.evaluate import sample_mesh, surface_scores

    cloud, truth, st = lean_to_with_collar
    model = reconstruct(cloud, stations=st)
    (row,) = model.stats["slopes"]
    assert abs(row["pitch_deg"] - truth.slopes[0].pitch_deg) < 0.05
    assert model.solid.volume == pytest.approx(truth.solid.volume, rel=0.002)
    sc = surface_scores(model.solid, sample_mesh(truth.solid, 0.02), tol=0.05)
    assert sc["completeness"] > 0.99 and sc["correctness"] > 0.99


def test_a_gable_with_one_slope_unseen_is_refused_not_the_half_under_the_other(attic):
    """Attic seed 0 with one slope's points cut to a 0.5 m patch (under the detection's 1 m^2): only the other
    slope is found; the box under its lifted points ended at the ridge (no wall there, only the end of the
    ceiling points), and the room written was that half: 5.9 of 25.7 m^3 (IoU 0.23), exit 0."""
    cloud, truth, st, _ = attic
    with pytest.raises(SlopedCeilingError) as e:
        reconstruct(_cut_to_patch(cloud, truth.slopes[0], 0.25), stations=st)
    assert "found no wall at" in str(e.value) and "\n" not in str(e.value)


def test_a_box_ending_at_furniture_where_a_slope_was_not_seen_is_refused():
    """Attic seed 15 (tuning, a 49.3 / 43.4-degree gable) with its 49.3-degree slope cut to a 0.5 m patch: the
    box under the other slope ended on a clutter box's front (no slope seen beyond), 46.2 of 61.6 m^3,
    IoU 0.70, exit 0.  That wall face is seen on 9 % of it; every real wall of the attics on >= 69 %."""
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(15, step_deg=0.6)
    with pytest.raises(SlopedCeilingError) as e:
        reconstruct(_cut_to_patch(cloud, truth.slopes[0], 0.25), stations=st)
    assert "is seen on" in str(e.value) and "\n" not in str(e.value)


def test_a_lean_to_whose_slope_shows_no_point_is_refused_not_the_box_under_the_collar(lean_to_with_collar):
    """Seed 6 with its slope's points removed entirely (glazed, dark or unscanned): no slope is found, and the
    box under the collar (no wall found on the slope's side) was written with exit 0: 54.1 of 78.7 m^3, IoU 0.67.
    Its floor goes on 1.8 m beyond that side to the knee wall, with nothing seen above the station over it."""
    from pcrecon.errors import ReconstructionError

    cloud, truth, st = lean_to_with_collar
    with pytest.raises(ReconstructionError) as e:
        reconstruct(_cut_to_patch(cloud, truth.slopes[0], 0.0), stations=st)
    from pcrecon.manhattan.unseen_ceiling import UnseenCeilingError

    assert isinstance(e.value, UnseenCeilingError) and "\n" not in str(e.value)
    # the floor beyond: the knee wall is (collar - knee) / tan(pitch) beyond the collar's edge
    depth = float(str(e.value).split("floor goes on ")[1].split(" m")[0])
    s = truth.spec
    assert depth == pytest.approx((s["collar"] - s["knee"]) / np.tan(np.radians(s["pitches"][0])), abs=0.15)


def test_a_lean_to_whose_low_knee_wall_is_a_far_wall_is_written():
    """Held-out wide-building 203 of helper attic25 (seen since): a 9.2 x 3.3 m lean-to from a 0.59 m knee wall
    up a 48.2-degree slope to a 4.3 m high wall.  The knee wall (5.4 m^2) covers less than 10 % of the high
    wall's 40 m^2, so the box took it from where the rays end (a far wall) and the far-wall rule refused the room;
    the knee wall's face is seen on 99 % of it, and the room is written within 0.2 % of its volume."""
    from pcrecon.manhattan.evaluate import sample_mesh, surface_scores
    from pcrecon.synth.attic import scan_attic

    wide = {"L": (3.0, 10.0), "W": (2.5, 7.0), "knee": (0.4, 2.0), "pitch": (15.0, 60.0)}  # (bench_sloped_build.WIDE)
    cloud, truth, st = scan_attic(203, step_deg=0.6, ranges=wide)
    model = reconstruct(cloud, stations=st)
    assert model.stats["sides"]["far_walls"]  # (the case: a side taken from the rays)
    (row,) = model.stats["slopes"]
    assert abs(row["pitch_deg"] - truth.slopes[0].pitch_deg) < 0.05
    assert model.solid.volume == pytest.approx(truth.solid.volume, rel=0.002)
    sc = surface_scores(model.solid, sample_mesh(truth.solid, 0.02), tol=0.05)
    assert sc["completeness"] > 0.99 and sc["correctness"] > 0.99


def _stepped_gable(step_x: float, step_z: float):
    """A 4 x 3 m room under a 45-degree gable (knee walls 1.0 m, ridge 2.5 m along x at y 1.5) whose box
    steps ``step_x`` m out of the +x gable above ``step_z`` (as FZK's Galerie box at the ridge strip's
    points): (box, solid, points on every wall face of the cut solid but the step's), levelled frame."""
    from types import SimpleNamespace

    import manifold3d

    from pcrecon.model import WallFace

    top = 2.6  # (the box's virtual top, over the ridge)
    room = manifold3d.Manifold.cube([4.0, 3.0, top]) + manifold3d.Manifold.cube(
        [step_x, 3.0, top - step_z]).translate([4.0, 0.0, step_z])
    r = 1 / np.sqrt(2.0)
    cut = room.trim_by_plane([0.0, r, -r], -r).trim_by_plane([0.0, -r, -r], -4 * r)  # z <= 1 + y, z <= 4 - y
    mesh = cut.to_mesh()
    solid = Mesh(np.asarray(mesh.vert_properties, float)[:, :3], np.asarray(mesh.tri_verts, np.int64))

    def face(i, a, b, z0, z1, n):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return WallFace(i, np.array([[*a, z0], [*b, z0], [*b, z1], [*a, z1]]), np.asarray(n, float))

    faces = (face(0, (4, 0), (0, 0), 0.0, top, (0, 1, 0)), face(1, (0, 3), (4, 3), 0.0, top, (0, -1, 0)),
             face(2, (0, 0), (0, 3), 0.0, top, (1, 0, 0)), face(3, (4, 3), (4, 0), 0.0, step_z, (-1, 0, 0)),
             face(4, (4 + step_x, 3), (4 + step_x, 0), step_z, top, (-1, 0, 0)))
    box = SimpleNamespace(wall_faces=faces, level_rotation=np.eye(3), level_centre=np.zeros(3))
    g = np.arange(0.02, 4.0, 0.04)  # (a 4 cm grid of points on each face)
    pts = []
    for y in (0.0, 3.0):  # the knee walls, 1.0 m
        x, z = (a.ravel() for a in np.meshgrid(g, g[g < 1.0]))
        pts.append(np.column_stack([x, np.full_like(x, y), z]))
    for x, zmax in ((0.0, top), (4.0, step_z)):  # the gables under the slopes (at +x: below the step)
        y, z = (a.ravel() for a in np.meshgrid(g[g < 3.0], g[g < zmax]))
        k = z <= np.minimum(1.0 + y, 4.0 - y)
        pts.append(np.column_stack([np.full(k.sum(), x), y[k], z[k]]))
    return box, solid, np.concatenate(pts)


def test_a_sliver_wall_face_where_the_box_steps_under_the_ridge_is_not_judged():
    """FZK's Galerie in the whole-building scan at 0.5 deg (helper round26): the box's top stepped 10 cm out
    of the +x gable under the ridge, leaving a 0.002 m^2 wall face no point covers; the room was refused
    ("its wall 1 is seen on 0% of its 0.0 m^2 face").  A face under ``min_wall_face`` (0.05 m^2, five
    10 cm cells) is not judged; an unseen face of 0.5 m^2 where the box steps 0.6 m out still is."""
    from pcrecon.manhattan.sloped_model import SLOPED_MODEL, _walls_seen, face_area

    p = {k: v for k, (v, _) in SLOPED_MODEL.items()}
    box, solid, pts = _stepped_gable(0.1, 2.45)
    assert face_area(solid, (1.0, 0.0, 0.0), 4.1) == pytest.approx(0.0025, rel=1e-4)  # (the sliver)
    _walls_seen(pts, box, solid, (), "a gable", p)  # (every real wall face is seen)
    box, solid, pts = _stepped_gable(0.6, 2.0)
    assert face_area(solid, (1.0, 0.0, 0.0), 4.6) == pytest.approx(0.25, rel=1e-4)
    with pytest.raises(SlopedCeilingError, match="its wall 4 is seen on 0% of its"):
        _walls_seen(pts, box, solid, (), "a gable", p)


def test_a_lean_to_whose_slope_thins_out_towards_its_knee_wall_is_written_in_a_building():
    """Wide-building 408 of helper slope26 (held out there, seen since): a 4.5 x 3.4 m lean-to, its 36-degree slope
    down to a 0.43 m knee wall.  The slope's far strip is sparse, its 5th-percentile height 0.84 m above its foot:
    lifted only 0.6 m below that, its lowest 0.33 m was left, the box's ceiling-level outline stopped short of the
    knee wall and the box ended at a clutter box's front (refused: "found no wall at xmax").  Lifted down to where
    the slope's points end, the room is written within 0.2 % of its volume."""
    from pcrecon.building.reconstruct import reconstruct_building
    from pcrecon.manhattan.evaluate import sample_mesh, surface_scores
    from pcrecon.synth.attic import scan_attic

    wide = {"L": (3.0, 10.0), "W": (2.5, 7.0), "knee": (0.4, 2.0), "pitch": (15.0, 60.0)}  # (bench_sloped_build.WIDE)
    cloud, truth, st = scan_attic(408, step_deg=0.6, ranges=wide)
    b = reconstruct_building(cloud, stations=st)
    (room,) = [r for r in b.rooms if r.model is not None]
    (row,) = room.model.stats["slopes"]
    assert abs(row["pitch_deg"] - truth.slopes[0].pitch_deg) < 0.05
    assert room.model.solid.volume == pytest.approx(truth.solid.volume, rel=0.002)
    sc = surface_scores(room.model.solid, sample_mesh(truth.solid, 0.02), tol=0.05)
    assert sc["completeness"] > 0.99 and sc["correctness"] > 0.99
