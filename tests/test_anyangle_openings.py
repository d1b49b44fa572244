"""Openings in slanted and curved walls (issue 19): kinds, corners and reveal depths against truth.

Coarse scans (1 degree steps) of tuning seed 0: the pentagon (a door and a window in the
30-degree wall), the room whose long side curves into it and the room whose long side
bulges out (a door and a window in each curved wall, radial jambs: pcrecon.synth.polygon_arcs).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from pcrecon.anyangle.arc_openings import Unrolling
from pcrecon.anyangle.evaluate import compare, match_points
from pcrecon.manhattan.reconstruct import reconstruct
from pcrecon.synth.polygon import curved_in_open, curved_open, pentagon, polygon_truth
from pcrecon.synth.scanner import simulate

STEP = 1.0
#: the generator's walls are 0.2 m thick
WALL = 0.2


@functools.lru_cache(maxsize=None)
def _built(factory):
    scene = factory(0)
    return polygon_truth(scene), reconstruct(simulate(scene, step_deg=STEP))


def test_unrolling_maps_points_back_and_forth():
    rng = np.random.default_rng(0)
    for inside in (True, False):
        u = Unrolling(np.array([3e5, 5.5e6]), 4.2, 0.7, inside)
        ang = 0.7 + rng.uniform(-1.5, 1.5, 50)
        rho = 4.2 + rng.uniform(-0.8, 0.8, 50)
        p = np.column_stack([3e5 + rho * np.cos(ang), 5.5e6 + rho * np.sin(ang), rng.uniform(0, 3, 50)])
        q = u.forward(p)
        assert np.allclose(u.back(q), p, atol=1e-6)
        # s is the arc length on the circle, d grows into the room (towards the centre when inside)
        assert np.allclose(q[:, 0], 4.2 * (ang - 0.7))
        assert np.allclose(q[:, 1], (4.2 - rho) if inside else (rho - 4.2))


def test_reveals_of_openings_in_a_slanted_wall_are_measured():
    truth, model = _built(pentagon)
    r = compare(model, truth, surface=False)
    assert r["openings_precision"] == r["openings_recall"] == 1.0
    ops = model.stats["openings"]
    assert [o["kind"] for o in ops] == [o.kind for o in model.openings]
    windows = [o["reveal_depth"] for o in ops if o["kind"] == "window"]
    assert len(windows) == 2 and all(abs(d - WALL) <= 0.02 for d in windows), windows
    assert all(o["curved_wall"] is None for o in ops)


def test_openings_in_a_curved_wall_against_truth():
    truth, model = _built(curved_in_open)
    r = compare(model, truth, surface=False)
    assert r["openings_precision"] == r["openings_recall"] == 1.0, r
    arc = [(o, s) for o, s in zip(model.openings, model.stats["openings"]) if s["curved_wall"] is not None]
    assert sorted(o.kind for o, _ in arc) == ["door", "window"]
    circle = model.stats["anyangle"]["curved_walls"][0]
    tc = np.array([o["corners"] for o in truth.openings[2:]])  # (the two in the curved wall)
    for o, s in arc:
        c = np.asarray(o.corners)
        # corners on the room-side circle (the report rounds it to 10 um), within 3 cm of the true ones
        assert np.abs(np.linalg.norm(c[:, :2] - circle["centre_xy_m"], axis=1) - circle["radius_m"]).max() < 1e-4
        pairs = match_points(c.mean(axis=0)[None], tc.mean(axis=1), 0.3)
        assert pairs, c
        assert np.abs(c - tc[pairs[0][1]]).max() < 0.03
        assert s["reveal_depth"] is not None and s["arc_length"] > s["width"]
        if o.kind == "window":
            assert abs(s["reveal_depth"] - WALL) <= 0.02, s


def test_openings_in_a_convex_curved_wall_are_seen_through():
    # the station stands near the bulge's centre: the window's radial jambs are seen edge-on
    # (too few reveal points); the sight lines through it (stations estimated) make it a hole
    truth, model = _built(curved_open)
    r = compare(model, truth, surface=False)
    assert r["openings_precision"] == r["openings_recall"] == 1.0, r
    assert r["opening_size_err_m"] < 0.03
    assert sorted(s["kind"] for s in model.stats["openings"] if s["curved_wall"] is not None) == ["door", "window"]


def test_openings_in_a_curved_wall_are_cut_into_its_arc_ifc_wall(tmp_path):
    # every opening an IfcOpeningElement; the curved wall's body loses the ring sectors between
    # the jambs' radii (0.2 m thick walls), its openings placed on their chords
    import ifcopenshell
    import ifcopenshell.geom

    from pcrecon.export.ifc import write_ifc

    _, model = _built(curved_in_open)
    ifc = ifcopenshell.open(str(write_ifc(tmp_path / "m.ifc", model)))
    assert len(ifc.by_type("IfcOpeningElement")) == len(model.openings) == 4
    assert len(ifc.by_type("IfcDoor")) == len(ifc.by_type("IfcWindow")) == 2

    def volume(e, cut: bool) -> float:
        st = ifcopenshell.geom.settings()
        st.set(st.USE_WORLD_COORDS, True)
        st.set(st.DISABLE_OPENING_SUBTRACTIONS, not cut)
        g = ifcopenshell.geom.create_shape(st, e).geometry
        p = np.array(g.verts).reshape(-1, 3)[np.array(g.faces).reshape(-1, 3)]
        return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6)

    (wall,) = [w for w in ifc.by_type("IfcWall") if len(w.HasOpenings) == 2 and any(
        r.Items[0].is_a("IfcIndexedPolyCurve") and r.Items[0].Segments for r in w.Representation.Representations
        if r.RepresentationIdentifier == "Axis")]
    R = model.stats["anyangle"]["curved_walls"][0]["radius_m"]
    sectors = 0.0
    for o, s in zip(model.openings, model.stats["openings"]):
        if s["curved_wall"] is not None:  # (the room outside the circle: the wall from R - 0.2 to R)
            h = np.ptp(np.asarray(o.corners)[:, 2])
            sectors += 0.5 * (s["arc_length"] / R) * (R ** 2 - (R - WALL) ** 2) * h
    assert volume(wall, False) - volume(wall, True) == pytest.approx(sectors, rel=0.02)


def test_blender_addon_shows_a_curved_wall_as_one_body_on_its_circle():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "blender_addon"))
    from core import model as core_model

    _, model = _built(curved_in_open)
    arc = model.stats["anyangle"]["curved_walls"][0]
    specs = core_model.meshes_from_model(model, WALL)
    (cw,) = [s for s in specs if s.name.startswith("Curved wall")]
    assert cw.props["radius_m"] == arc["radius_m"] and sorted(cw.props["facets"]) == sorted(arc["faces"])
    walls = [s for s in specs if s.role == "wall"]
    assert len(walls) == len(model.wall_faces) - len(arc["faces"]) + 1
    # the room side on the circle (the facets' vertices, within 2 mm), the far side 0.2 m nearer
    # its centre (the room lies outside this circle), the plan the ring sector between them
    rho = np.linalg.norm(cw.vertices[:, :2] - arc["centre_xy_m"], axis=1)
    R = arc["radius_m"]
    assert np.all((np.abs(rho - R) < 0.002) | (np.abs(rho - (R - WALL)) < 0.002))
    m = len(cw.vertices) // 2
    plan = cw.vertices[:m, :2]
    area = 0.5 * abs(np.sum(plan[:, 0] * np.roll(plan[:, 1], -1) - np.roll(plan[:, 0], -1) * plan[:, 1]))
    theta = cw.props["arc_length_m"] / R
    assert area == pytest.approx(0.5 * theta * (R ** 2 - (R - WALL) ** 2), rel=0.01)
