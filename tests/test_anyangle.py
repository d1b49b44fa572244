"""Walls at any angle (issue 19): generated polygon rooms against their exact truth.

Coarse scans (1 degree steps) of the tuning seed 0 of every factory; the
figures asked by the issue: every corner found, none spurious, corner RMSE
<= 1 cm, surfaces complete and correct >= 0.98 at 5 cm, openings in the
slanted walls found with their kind (P = R = 1), wall angles within 0.1 degree.
A Manhattan scan is routed to the Manhattan method unchanged.
"""

import functools

import numpy as np
import pytest

from pcrecon.anyangle.detect import is_manhattan, quick_manhattan, scan_structure
from pcrecon.anyangle.evaluate import compare
from pcrecon.synth import office
from pcrecon.synth.polygon import POLYGON_SCENES, TUNING_SEEDS, pentagon, polygon_truth, wings
from pcrecon.synth.scanner import simulate

STEP = 0.6


@functools.lru_cache(maxsize=None)
def _built(name):
    """(truth, model) of a factory's tuning seed 0 (one reconstruction shared by the tests)."""
    from pcrecon.manhattan.reconstruct import reconstruct

    scene = POLYGON_SCENES[name](TUNING_SEEDS[0])
    return polygon_truth(scene), reconstruct(simulate(scene, step_deg=STEP))


def _angles(truth):
    return np.asarray(truth.wall_angles_deg)


def test_truth_of_the_pentagon_and_the_wings():
    t = polygon_truth(pentagon(0))
    assert len(t.footprint) == 5 and len(t.corners) == 10
    a = _angles(t)
    d = np.abs((a[:, None] - a[None, :] + 90) % 180 - 90)
    assert np.isclose(d, 30.0, atol=1e-6).any() and np.isclose(d, 90.0, atol=1e-6).any()
    w = polygon_truth(wings(0))
    dw = np.abs((_angles(w)[:, None] - _angles(w)[None, :] + 90) % 180 - 90)
    assert np.isclose(dw, 45.0, atol=1e-6).any()
    assert len(w.openings) == 3 and {o["kind"] for o in w.openings} == {"door", "window"}


def test_manhattan_test_of_directions():
    assert is_manhattan(np.array([10.0, 100.4]))
    assert not is_manhattan(np.array([10.0, 100.0, 40.0]))
    assert not is_manhattan(np.array([10.0, 102.0]))


def test_a_manhattan_scan_takes_the_manhattan_path():
    cloud = simulate(office(0), step_deg=1.0)
    st = scan_structure(cloud.xyz)
    assert st.manhattan
    assert quick_manhattan(cloud.xyz)  # the cheap test lets it through (no PCA normals on a Manhattan run)
    from pcrecon.anyangle.dispatch import route

    assert route(cloud.xyz, cloud.offset, None, {}) is None


@pytest.mark.parametrize("name", sorted(POLYGON_SCENES))
def test_polygon_room_against_truth(name):
    truth, model = _built(name)
    assert model.stats["method"] == "anyangle"
    r = compare(model, truth, spacing=0.04)
    assert r["corners_found"] == r["corners_true"], r
    assert r["corners_spurious"] == 0, r
    assert r["corner_rmse_m"] <= 0.01, r
    assert r["completeness"] >= 0.98 and r["correctness"] >= 0.98, r
    assert r["openings_precision"] == 1.0 and r["openings_recall"] == 1.0, r
    assert r["angle_err_deg"] <= 0.1, r
    # walls reported with measured and snapped angles
    walls = model.stats["anyangle"]["walls"]
    assert walls and all(abs((w["normal_measured_deg"] - w["normal_snapped_deg"] + 90) % 180 - 90) < 0.5
                         for w in walls)


def test_the_hook_leaves_a_manhattan_build_byte_identical(tmp_path, monkeypatch):
    # the office built with the any-angle hook and with the hook skipped
    # (route replaced by "not mine" without looking): the same bytes in every output
    from pcrecon.anyangle import dispatch
    from pcrecon.synth import write_scan
    from pcrecon.workflows.build import build

    cloud = simulate(office(0), step_deg=1.0)
    scan = write_scan(tmp_path / "office.las", cloud)
    assert dispatch.route(cloud.xyz, cloud.offset, None, {}) is None
    build(scan, tmp_path / "hook", processes=False)
    monkeypatch.setattr(dispatch, "route", lambda *a, **k: None)
    build(scan, tmp_path / "skip", processes=False)
    for name in ("model.ifc", "wireframe.dxf", "model.obj", "plan.png"):
        assert (tmp_path / "hook" / name).read_bytes() == (tmp_path / "skip" / name).read_bytes(), name


def _wall_plans(layout):
    from shapely.geometry import Polygon

    out = []
    for wp in layout.walls:
        prof = np.asarray(wp.profile if wp.profile is not None else
                          [(0, 0), (0, wp.thickness), (wp.length, wp.thickness), (wp.length, 0)], float)
        out.append(Polygon(wp.origin[:2] + prof[:, :1] * wp.xdir[:2] + prof[:, 1:] * wp.ydir[:2]))
    return out


@pytest.mark.parametrize("name", ["pentagon", "wings"])
def test_ifc_walls_join_without_gaps_or_overlaps_at_any_angle(name, tmp_path):
    # the wall bodies tile the ring between the floor outline and its offset by the thickness
    # (plan, shapely), and their IFC bodies (ifcopenshell.geom) hold ring area x height
    import ifcopenshell
    import ifcopenshell.geom
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.ifc_layout import plan_layout

    _, model = _built(name)
    t = 0.2
    layout = plan_layout(model, wall_thickness=t)
    assert any(j.adjusted == "mitre" for j in layout.joins) and all(j.adjusted != "none" for j in layout.joins)
    floor = unary_union([Polygon(np.asarray(p)[:, :2]) for lv in model.levels if lv.kind == "floor"
                         for p in lv.polygons])
    ring = floor.buffer(t, join_style=2, mitre_limit=10).difference(floor)
    plans = _wall_plans(layout)
    overlap = sum(a.intersection(b).area for k, a in enumerate(plans) for b in plans[k + 1:])
    assert overlap < 1e-4 * ring.area
    assert unary_union(plans).symmetric_difference(ring).area < 1e-3 * ring.area
    heights = {round(wp.height, 6) for wp in layout.walls}
    assert len(heights) == 1
    path = write_ifc(tmp_path / "m.ifc", model, wall_thickness=t)
    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    s.set("disable-opening-subtractions", True)
    vol = 0.0
    ifc = ifcopenshell.open(str(path))  # (held: its entities do not keep it alive)
    for w in ifc.by_type("IfcWall"):
        g = ifcopenshell.geom.create_shape(s, w).geometry
        v = np.array(g.verts, float).reshape(-1, 3)[np.array(g.faces, np.int64).reshape(-1, 3)]
        vol += float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)
    assert vol == pytest.approx(ring.area * heights.pop(), rel=0.01)


def test_plan_of_an_any_angle_room_draws_its_outline_with_angles():
    # the XY panel of the pentagon: the floor outline in the polygon colour, one wall-angle label
    # per edge (text in the same colour: more pixels than the outline alone)
    from dataclasses import replace

    from pcrecon.export.plan import COLOURS, _bgr, layout, render_plan

    _, model = _built("pentagon")
    img = render_plan(model)
    _, panels, _ = layout(model)
    x0, y0, x1, y1 = panels["XY"].box
    blue = np.all(img[y0:y1, x0:x1] == np.array(_bgr(COLOURS["polygon"]), np.uint8), axis=2).sum()
    plain = render_plan(replace(model, stats={**model.stats, "method": "other"}))
    blue_plain = np.all(plain[y0:y1, x0:x1] == np.array(_bgr(COLOURS["polygon"]), np.uint8), axis=2).sum()
    assert blue_plain == 0 and blue > 0


# ------------------------------------------------------------------ curved walls (issue 19, beyond)
@functools.lru_cache(maxsize=None)
def _built_curved(seed=TUNING_SEEDS[0]):
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.synth.polygon import curved

    scene = curved(seed)
    return polygon_truth(scene), reconstruct(simulate(scene, step_deg=STEP))


def test_circle_fit_recovers_radius_and_centre_of_a_noisy_arc():
    from pcrecon.anyangle.curved import find_arcs, fit_circle

    rng = np.random.default_rng(3)
    t = rng.uniform(0.2, 1.6, 3000)
    c, r = np.array([4.0, -2.5]), 3.3
    xy = c + (r + rng.normal(0, 0.003, len(t)))[:, None] * np.column_stack([np.cos(t), np.sin(t)])
    cc, rr, rms = fit_circle(xy)
    assert abs(rr - r) < 1e-3 and np.linalg.norm(cc - c) < 2e-3 and rms < 0.004
    nrm = (c - xy) / np.linalg.norm(c - xy, axis=1, keepdims=True)
    line = np.column_stack([rng.uniform(0, 5, 2000), np.full(2000, 8.0)])  # a straight wall: no circle
    arcs = find_arcs(np.vstack([xy, line]), np.vstack([nrm, np.tile([0.0, -1.0], (2000, 1))]))
    assert len(arcs) == 1 and abs(arcs[0].radius - r) < 2e-3
    assert find_arcs(line, np.tile([0.0, -1.0], (2000, 1))) == []


def test_curved_room_against_truth():
    truth, model = _built_curved()
    assert model.stats["method"] == "anyangle"
    r = compare(model, truth, spacing=0.04)
    assert r["arcs_found"] == r["arcs_true"] == 2 and r["arcs_spurious"] == 0, r
    assert r["radius_err_m"] <= 0.01 and r["arc_centre_err_m"] <= 0.01, r
    assert r["corners_found"] == r["corners_true"] and r["corners_spurious"] == 0, r
    assert r["corner_rmse_m"] <= 0.01, r
    assert r["completeness"] >= 0.98 and r["correctness"] >= 0.98, r
    assert r["openings_precision"] == 1.0 and r["openings_recall"] == 1.0, r
    assert r["angle_err_deg"] <= 0.1, r


def test_curved_walls_are_ifc_walls_on_arc_axes(tmp_path):
    # one IfcWall per curved wall, its Axis one IfcArcIndex whose points lie on the reported circle
    # (room face) within 1 cm; the wall bodies (facets merged) hold the same volume as the facet walls
    import ifcopenshell
    import ifcopenshell.geom
    from dataclasses import replace

    from pcrecon.export.ifc import write_ifc
    from pcrecon.export.ifc_layout import plan_layout

    _, model = _built_curved()
    arcs = model.stats["anyangle"]["curved_walls"]
    layout = plan_layout(model)
    flat = plan_layout(replace(model, stats={k: v for k, v in model.stats.items() if k != "anyangle"}))
    assert sum(wp.arc is not None for wp in layout.walls) == len(arcs) == 2
    assert len(layout.walls) == len(flat.walls) - sum(len(a["faces"]) for a in arcs) + len(arcs)
    assert sum(wp.gross_volume for wp in layout.walls) == pytest.approx(sum(wp.gross_volume for wp in flat.walls),
                                                                        rel=1e-6)
    path = write_ifc(tmp_path / "m.ifc", model)
    ifc = ifcopenshell.open(str(path))
    on_arcs = 0
    for w in ifc.by_type("IfcWall"):
        ax = [r for r in w.Representation.Representations if r.RepresentationIdentifier == "Axis"][0].Items[0]
        if not (ax.is_a("IfcIndexedPolyCurve") and ax.Segments):
            continue
        on_arcs += 1
        assert ax.Segments[0].is_a("IfcArcIndex")
        pl = w.ObjectPlacement.RelativePlacement
        x = np.array(pl.RefDirection.DirectionRatios)[:2]
        y = np.array([-x[1], x[0]])
        loc = np.array(pl.Location.Coordinates)[:2] + np.array(w.ObjectPlacement.PlacementRelTo.RelativePlacement
                                                                 .Location.Coordinates)[:2]
        pts = np.array([loc + p[0] * x + p[1] * y for p in ax.Points.CoordList])
        d = [min(abs(np.linalg.norm(pts - a["centre_xy_m"], axis=1) - a["radius_m"]).max() for a in arcs)]
        assert max(d) < 0.01, d
    assert on_arcs == 2


def test_a_cell_behind_a_short_wall_is_outside():
    # a 4 x 3 m room cell and the 0.6 m-wide triangle beyond its wall y = 3 (the sides of a bay
    # meeting 30 cm further out): wall points all along the shared edge, ceiling points only in
    # the room -> the triangle is dropped; without the wall points (a line through open space) kept
    from shapely.geometry import Polygon

    from pcrecon.anyangle.detect import ScanStructure
    from pcrecon.anyangle.outline import WallLine, _drop_behind_walls

    rng = np.random.default_rng(0)
    room = Polygon([(0, 0), (4, 0), (4, 3), (0, 3)])
    tri = Polygon([(1.7, 3), (2.3, 3), (2.0, 3.3)])
    ceil = np.column_stack([rng.uniform(0.1, 3.9, 4000), rng.uniform(0.1, 2.9, 4000), np.full(4000, 2.7)])
    x = rng.uniform(0.0, 4.0, 3000)
    wall = np.column_stack([x, np.full_like(x, 3.0) + rng.normal(0, 0.002, len(x))])
    line = WallLine((0.0, 1.0), 3.0, 90.0, 90.0, len(x))

    def st(wxy):
        return ScanStructure(0.0, wxy, np.tile([0.0, -1.0], (len(wxy), 1)), rng.uniform(1.4, 2.6, len(wxy)), ceil,
                             np.ones((1, 1), bool), np.zeros(2), 0.05, np.array([90.0]), np.array([1.0]), False)

    kept = _drop_behind_walls([[room, 2.7], [tri, None]], [line], st(wall))
    assert len(kept) == 1 and kept[0][0] is room
    assert len(_drop_behind_walls([[room, 2.7], [tri, None]], [line], st(wall[:0]))) == 2
