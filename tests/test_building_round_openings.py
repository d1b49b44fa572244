"""Round windows through the whole-building path (issue 19): a room's round window (an oculus in a
gable, :mod:`pcrecon.manhattan.openings.round`) stays round in the Building and in its outputs.

Before, the building path kept only a rectangle: ``wall_openings`` read the room's opening corners (the
square around the circle) and the building IFC writer voided the wall by that square.  Now the room's
stats row (``shape: "round"``, its diameter) is carried into :class:`~pcrecon.building.model.BuildingOpening`
and the building writers draw the circle (IFC void, lining and pane; DXF / OBJ outline; the plan's side view).

Exact data: the hand-built building of ``tests/building_models.py`` (walls at 30 degrees, a UTM-like offset).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from building_models import two_storey_building

ifcopenshell = pytest.importorskip("ifcopenshell")

DIAMETER = 1.0  #: the round window's (FZK-Haus's Galerie oculi)


@pytest.fixture(scope="module")
def building():
    """The hand-built building with its first window made round (1.0 m, centred where the 1.2 m square was)."""
    b = two_storey_building()
    ops = list(b.openings)
    i = next(k for k, o in enumerate(ops) if o.kind == "window")
    o = ops[i]
    ops[i] = dataclasses.replace(o, width=DIAMETER, height=DIAMETER, sill=o.sill + 0.5 * (o.height - DIAMETER),
                                 shape="round", diameter=DIAMETER)
    return dataclasses.replace(b, openings=tuple(ops)), i


@pytest.fixture(scope="module")
def written(building, tmp_path_factory):
    from pcrecon.export.ifc import write_ifc

    d = tmp_path_factory.mktemp("round_building")
    return {s: ifcopenshell.open(str(write_ifc(d / f"{s}.ifc", building[0], schema=s, timestamp=0)))
            for s in ("IFC4", "IFC2X3")}


def _profile_points(prof):
    pts = prof.OuterCurve.Points.CoordList if prof.OuterCurve.is_a("IfcIndexedPolyCurve") else \
        [p.Coordinates for p in prof.OuterCurve.Points]
    q = np.array(pts, float)[:, :2]
    return q[:-1] if np.allclose(q[0], q[-1]) else q  # (a closed polyline repeats its first point)


def _wall_of(f, op):
    return next(r.RelatingBuildingElement for r in f.by_type("IfcRelVoidsElement") if r.RelatedOpeningElement == op)


def _volume(e):
    import ifcopenshell.geom
    import ifcopenshell.util.shape

    s = ifcopenshell.geom.settings()
    return float(ifcopenshell.util.shape.get_volume(ifcopenshell.geom.create_shape(s, e).geometry))


@pytest.mark.parametrize("schema", ["IFC4", "IFC2X3"])
def test_a_round_building_window_is_voided_by_its_circle_and_the_file_validates(written, schema):
    from test_export_building import _problems

    f = written[schema]
    prof = {op: op.Representation.Representations[0].Items[0].SweptArea for op in f.by_type("IfcOpeningElement")
            if op.Name.startswith("Opening for")}
    round_ = [op for op, p in prof.items() if p.is_a("IfcArbitraryClosedProfileDef")]
    assert len(round_) == 1 and all(p.is_a("IfcRectangleProfileDef") for op, p in prof.items() if op not in round_)
    q = _profile_points(prof[round_[0]])
    r = np.hypot(*(q - q.mean(0)).T)
    assert len(q) >= 48 and 2 * r.max() == pytest.approx(DIAMETER, abs=1e-6) and np.ptp(r) < 1e-6
    window = next(x.RelatedBuildingElement for x in f.by_type("IfcRelFillsElement")
                  if x.RelatingOpeningElement == round_[0])
    assert window.is_a("IfcWindow") and window.OverallWidth == pytest.approx(DIAMETER)
    assert window.OverallHeight == pytest.approx(DIAMETER)
    # its lining: a ring (a circle with a circular hole) through the wall, and a round pane
    items = window.Representation.Representations[0].Items
    ring = [it.SweptArea for it in items if it.SweptArea.is_a("IfcArbitraryProfileDefWithVoids")]
    assert len(ring) == 1 and len(_profile_points(ring[0])) >= 48
    # the space's boundary on that wall has the circle as its inner boundary
    wall = _wall_of(f, round_[0])
    inner = [len(c.Points) if c.is_a("IfcPolyline") else len(c.Points.CoordList)
             for b in f.by_type("IfcRelSpaceBoundary") if b.RelatedBuildingElement == wall
             for c in b.ConnectionGeometry.SurfaceOnRelatingElement.InnerBoundaries]
    assert any(n >= 48 for n in inner)
    if schema == "IFC4":
        import ifcopenshell.util.element as ue

        qto = ue.get_psets(round_[0], qtos_only=True)["Qto_OpeningElementBaseQuantities"]
        assert qto["Area"] == pytest.approx(math.pi / 4 * DIAMETER ** 2, rel=1e-9)
    assert _problems(f) == ([], [])


def test_the_wall_loses_the_circle_not_the_square(written, building, tmp_path):
    """ifcopenshell's geometry of the voided wall: against the same building with that window square, the
    wall keeps the square's corners, (1 - pi / 4) d^2 t."""
    from pcrecon.export.ifc import write_ifc

    b, i = building
    o = b.openings[i]
    t = next(w for w in b.walls if w.id == o.wall).thickness
    ops = list(b.openings)
    ops[i] = dataclasses.replace(o, shape="rectangle", diameter=None)
    square = ifcopenshell.open(str(write_ifc(tmp_path / "square.ifc", dataclasses.replace(b, openings=tuple(ops)),
                                             timestamp=0)))

    def wall_volume(f):
        op = next(x for x in f.by_type("IfcOpeningElement") if x.Name.startswith("Opening for Window 1"))
        return _volume(_wall_of(f, op))

    kept = wall_volume(written["IFC4"]) - wall_volume(square)
    # (the 48-gon's area is 0.29 % under the circle's: 0.0023 m^2 of 0.785)
    assert kept == pytest.approx((1 - math.pi / 4) * DIAMETER ** 2 * t, rel=0.02)


def test_dxf_obj_and_plan_draw_the_circle(building, tmp_path):
    from pcrecon.export.building_layout import opening_outline
    from pcrecon.export.dxf_building import building_edges
    from pcrecon.export.obj_building import building_objects
    from pcrecon.export.plan_building import render_plan_building

    b, i = building
    o = b.openings[i]
    w = next(x for x in b.walls if x.id == o.wall)
    ring = opening_outline(w, o)
    centre = np.r_[o.centre, o.sill + 0.5 * DIAMETER]
    assert len(ring) >= 48 and np.allclose(np.linalg.norm(ring - centre, axis=1), 0.5 * DIAMETER, atol=1e-9)
    _, objects = building_objects(b)
    obj = next(v for name, v, _ in objects if name.endswith(f"_window_{o.id}_wall_{w.id}"))
    assert np.allclose(obj, ring)
    edges, layers, _ = building_edges(b)
    win = edges[[k for k, name in enumerate(layers) if name.endswith("_windows")]] - np.asarray(b.offset)
    near = win[np.linalg.norm(win[:, 0] - centre, axis=1) < DIAMETER]
    assert len(near) == len(ring)
    # the side views draw the circle where the square was: the square's corners are not the window's colour
    square = list(b.openings)
    square[i] = dataclasses.replace(o, shape="rectangle", diameter=None)
    img = [render_plan_building(x).astype(int) for x in (b, dataclasses.replace(b, openings=tuple(square)))]
    assert (img[0] != img[1]).any(axis=2).sum() > 20


def test_a_rooms_round_window_is_a_round_building_opening():
    """wall_openings carries a room's round window (its stats row) into the Building; a rectangle stays one."""
    from pcrecon.building.wall_openings import wall_openings
    from pcrecon.building.walls import WALL_PARAMS
    from pcrecon.model import Opening

    b = two_storey_building()
    room = b.rooms[1]  # (storey 0's west room: its face 2 is on the north exterior wall)
    face = room.model.wall_faces[2]
    c = np.asarray(face.corners, float)
    u = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])

    def square(s0, s1, z0, z1):
        return np.array([c[0] + s0 * u, c[0] + s1 * u, c[0] + s1 * u, c[0] + s0 * u]) + \
            np.array([[0, 0, z0], [0, 0, z0], [0, 0, z1], [0, 0, z1]])

    ops = (Opening("window", face.id, square(0.5, 1.498, 1.2, 2.198)), Opening("window", face.id, square(2.0, 3.0, 1.0, 2.0)))
    rows = [{"shape": "round", "diameter": 0.998, "diameter_from": "reveal"}, {}]
    model = dataclasses.replace(room.model, openings=ops, stats={**room.model.stats, "openings": rows})
    rooms = [dataclasses.replace(room, model=model)]
    found, _, _ = wall_openings(rooms, b.walls, {k: v[0] for k, v in WALL_PARAMS.items()})
    by_width = sorted(found, key=lambda o: o.width)
    assert [o.shape for o in by_width] == ["round", "rectangle"]
    r = by_width[0]
    assert (r.diameter, r.width, r.height) == pytest.approx((0.998, 0.998, 0.998), abs=1e-9)
    assert r.sill == pytest.approx(1.2, abs=1e-9) and by_width[1].diameter is None
