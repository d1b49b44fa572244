"""Rooms under sloped ceilings (issue 19): found, named with their pitch, refused by the box model,
and their solid (the outline extruded up to the slopes) measured against the truth."""

from pathlib import Path

import numpy as np
import pytest

from pcrecon.manhattan.evaluate import sample_mesh, surface_scores
from pcrecon.manhattan.reconstruct import reconstruct
from pcrecon.manhattan.slopes import clip_to_ceilings, sloped_ceilings, sloped_room
from pcrecon.model import Mesh


def _iou(a, b) -> float:
    import manifold3d as m3d

    def man(m):
        return m3d.Manifold(m3d.Mesh64(vert_properties=np.array(m.vertices, dtype=np.float64, order="C"),
                                       tri_verts=np.array(m.faces, dtype=np.uint64, order="C")))

    A, B = man(a), man(b)
    i = (A ^ B).volume()
    return i / (A.volume() + B.volume() - i)


@pytest.fixture(scope="module")
def gable():
    """Attic seed 0 (tuning): two slopes pitched 44.4 and 47.4 degrees, rotated 353 degrees, 3 clutter boxes."""
    from pcrecon.synth.attic import scan_attic

    return scan_attic(0, step_deg=0.6)


def test_clip_to_ceilings_cuts_a_box_by_a_tilted_plane():
    from pcrecon.geometry.meshes import box_mesh
    from pcrecon.manhattan.slopes import SlopedCeiling

    v, t = box_mesh([0, 0, 0], [4, 2, 3])
    n = np.array([0.0, -np.sin(np.radians(30)), np.cos(np.radians(30))])  # rises along +y, 30 degrees
    c = SlopedCeiling(n, float(n @ [0, 0, 1.0]), 30.0, 270.0, 0.0, np.zeros(2), 0, 0.0)
    out = clip_to_ceilings(Mesh(v, t), (c,))
    # z(y) = 1 + y tan 30 over 0..2: volume 4 * (2 + 2 tan 30)
    assert out.volume == pytest.approx(4 * (2 + 2 * np.tan(np.radians(30))), rel=1e-9)
    assert np.asarray(out.vertices)[:, 2].max() == pytest.approx(1 + 2 * np.tan(np.radians(30)), abs=1e-9)
    flat = clip_to_ceilings(Mesh(v, t), (c,), flat_top=1.5)
    assert np.asarray(flat.vertices)[:, 2].max() == pytest.approx(1.5, abs=1e-9)


def test_the_slopes_of_a_generated_attic_are_found_within_a_tenth_of_a_degree(gable):
    cloud, truth, st = gable
    found = sloped_ceilings(cloud.xyz, st)
    assert len(found) == len(truth.slopes) == 2
    for t in truth.slopes:
        f = max(found, key=lambda c: c.normal @ t.normal)
        assert np.degrees(np.arccos(min(1.0, f.normal @ t.normal))) < 0.1
        assert abs(f.pitch_deg - t.pitch_deg) < 0.1
        assert abs(f.offset - t.offset) < 0.01


def test_build_models_an_attic_under_its_sloped_ceilings_naming_them_and_their_pitch(gable):
    cloud, truth, st = gable
    m = reconstruct(cloud, stations=st)  # (refused before build wrote sloped rooms: tests/test_sloped_build.py)
    assert len(m.stats["slopes"]) == 2
    note = [n for n in m.stats["notes"] if "sloped ceiling" in n][0]
    for t in truth.slopes:
        assert f"pitched {t.pitch_deg:.1f} deg" in note
    assert _iou(m.solid, truth.solid) >= 0.99


def test_the_attic_solid_is_its_outline_cut_by_the_slopes(gable):
    cloud, truth, st = gable
    room = sloped_room(cloud, st)
    s = surface_scores(room.solid, sample_mesh(truth.solid, 0.02), tol=0.05)
    assert s["completeness"] >= 0.98 and s["correctness"] >= 0.98
    assert _iou(room.solid, truth.solid) >= 0.99
    assert room.flat_top is None


def test_an_attic_whose_slope_meets_a_collar_ceiling_is_cut_by_both():
    """Attic seed 6 (tuning): one 40.4-degree slope from a 1.06 m knee wall up to a flat collar at 2.72 m."""
    from pcrecon.synth.attic import scan_attic

    cloud, truth, st = scan_attic(6, step_deg=0.6)
    room = sloped_room(cloud, st)
    assert room.flat_top == pytest.approx(truth.flat_top, abs=0.01)
    assert _iou(room.solid, truth.solid) >= 0.99
    s = surface_scores(room.solid, sample_mesh(truth.solid, 0.02), tol=0.05)
    assert s["completeness"] >= 0.98 and s["correctness"] >= 0.98


def test_a_box_room_has_no_sloped_ceiling_and_is_modelled_as_before():
    from pcrecon.io import read

    cloud = read(Path(__file__).resolve().parents[1] / "samples" / "office.laz")
    assert sloped_ceilings(cloud.xyz) == ()
    m = reconstruct(cloud)
    assert len(m.corners) >= 8


def test_the_fzk_galerie_under_its_pitched_roof_is_modelled_and_measured(shared_data):
    """AC20-FZK-Haus, the Galerie (IfcSpace "7") under two 30-degree slopes: its walls and slabs (the two
    roof slabs among them) scanned from one station at 1 deg, openings closed (tessellated without the
    opening subtractions: seconds instead of a minute)."""
    from pcrecon.synth.ifcscan_read import _ifc_spaces, _open, _shapes
    from pcrecon.synth.scanner import simulate
    from pcrecon.synth.scene import Scene, SceneObject

    path = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    f = _open(path)
    shapes = _shapes(f, list(f.by_type("IfcWall")) + list(f.by_type("IfcSlab")), openings=False)
    objs = [SceneObject(f"e{i}", "wall", v, t) for i, (v, t) in enumerate(shapes.values())]
    st = np.array([[6.0, 5.0, 4.2]])
    cloud = simulate(Scene(tuple(objs), st), step_deg=1.0)
    sp = [s for s in _ifc_spaces(f) if s.long_name == "Galerie"][0]
    truth = Mesh(sp.vertices, sp.triangles)
    m = reconstruct(cloud, stations=st)  # build writes it (it refused it by name before)
    assert [round(r["pitch_deg"], 1) for r in m.stats["slopes"]] == [30.0, 30.0]
    assert _iou(m.solid, truth) >= 0.99
    room = sloped_room(cloud, st)
    for c in room.ceilings:
        assert abs(c.pitch_deg - 30.0) < 0.1
    assert _iou(room.solid, truth) >= 0.99
    s = surface_scores(room.solid, sample_mesh(truth, 0.02), tol=0.05)
    assert s["completeness"] >= 0.98 and s["correctness"] >= 0.98


def test_slopes_seen_over_a_level_ceiling_through_an_opening_are_not_the_rooms(shared_data):
    """AC20-FZK-Haus, the living room (IfcSpace "5", ceiling 2.5 m) from its own station: through the
    Galerie's stair opening over it the scanner sees the roof's 30-degree slopes from 3.5 m up.  merge14
    modelled it under them (6.09 m tall, 145 m^3, volume IoU 0.39) and build_ifc then failed."""
    import manifold3d as m3d

    from pcrecon.synth.ifcscan import _ifc_spaces, _open, _survey_classes, ifc_space_stations, scan_ifc

    path = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    stations, guids = ifc_space_stations(path)
    sps = {s.name: s for s in _ifc_spaces(_open(path))}
    cloud, _ = scan_ifc(path, stations[[g == sps["5"].guid for g in guids]][:1], step_deg=0.5,
                        classes=_survey_classes(path), ground=True)
    m = reconstruct(cloud)
    assert not m.stats.get("slopes")
    assert abs(np.asarray(m.solid.vertices)[:, 2].max() - (2.5 - cloud.offset[2])) < 0.02
    # no wall parts it from the kitchen ("6") and the hall ("1"): scored against the three
    def man(v, f):
        return m3d.Manifold(m3d.Mesh64(vert_properties=np.array(v, dtype=np.float64, order="C"),
                                       tri_verts=np.array(f, dtype=np.uint64, order="C")))

    union = man(sps["5"].vertices - cloud.offset, sps["5"].triangles)
    for k in ("6", "1"):
        union = union + man(sps[k].vertices - cloud.offset, sps[k].triangles)
    model = man(m.solid.vertices, m.solid.faces)
    inter = (model ^ union).volume()
    assert inter / (model.volume() + union.volume() - inter) >= 0.85
