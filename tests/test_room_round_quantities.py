"""The single-room IFC writer's quantities of a round window (its stats row says ``shape: "round"``,
:mod:`pcrecon.manhattan.openings.round`): the opening, the window, the wall's net side area and volume
and the space's net wall area lose the circle, pi/4 d^2, as the building writer's do
(:func:`pcrecon.export.ifc_openings.opening_area`) - not the square around it.  The wall's NetVolume is
checked against ifcopenshell's geometry of the voided wall (the 48-gon is 0.3 % under the circle).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from test_export_ifc import _geom, _volume, cells_model, face_at

D = 1.2  #: m, the round window's diameter (its square's side)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A 5 x 4 x 2.8 m room: a door on y = 0, a round window (1.2 m) on x = 5 and a square one on y = 4."""
    import ifcopenshell

    from pcrecon.export.ifc import write_ifc

    m = cells_model([(0, 5, 0, 4, 0.0, 2.8)],
                    openings=[("door", face_at("y", 0.0), 1.0, 0.0, 0.9, 2.05),
                              ("window", face_at("x", 5.0), 1.0, 0.9, D, D),
                              ("window", face_at("y", 4.0), 0.8, 1.0, 1.5, 1.2)])
    m = dataclasses.replace(m, stats={**(m.stats or {}), "openings": [{}, {"shape": "round", "diameter": D}, {}]})
    p = write_ifc(tmp_path_factory.mktemp("room_round") / "room.ifc", m, schema="IFC4", timestamp=0)
    return m, ifcopenshell.open(str(p))


def _wall_of(f, op):
    return next(r.RelatingBuildingElement for r in f.by_type("IfcRelVoidsElement") if r.RelatedOpeningElement == op)


def test_the_round_windows_opening_and_window_have_the_circles_area(written):
    import ifcopenshell.util.element as ue

    _, f = written
    areas = {}
    for op in f.by_type("IfcOpeningElement"):
        q = ue.get_psets(op, qtos_only=True)["Qto_OpeningElementBaseQuantities"]
        areas[round(q["Width"], 3), round(q["Height"], 3)] = (q["Area"], q["Volume"] / q["Depth"])
    assert areas[D, D] == pytest.approx((math.pi / 4 * D ** 2,) * 2, rel=1e-9)
    assert areas[1.5, 1.2] == pytest.approx((1.8, 1.8), rel=1e-9)  # (a rectangle keeps its own)
    win = {round(ue.get_psets(w, qtos_only=True)["Qto_WindowBaseQuantities"]["Width"], 3):
           ue.get_psets(w, qtos_only=True)["Qto_WindowBaseQuantities"]["Area"] for w in f.by_type("IfcWindow")}
    assert win == pytest.approx({D: math.pi / 4 * D ** 2, 1.5: 1.8}, rel=1e-9)


def test_the_wall_loses_the_circle_in_its_quantities_as_in_its_geometry(written):
    import ifcopenshell.util.element as ue

    _, f = written
    op = next(o for o in f.by_type("IfcOpeningElement")
              if o.Representation.Representations[0].Items[0].SweptArea.is_a("IfcArbitraryClosedProfileDef"))
    wall = _wall_of(f, op)
    q = ue.get_pset(wall, "Qto_WallBaseQuantities")
    assert q["GrossSideArea"] - q["NetSideArea"] == pytest.approx(math.pi / 4 * D ** 2, rel=1e-9)
    # the geometry: the voided wall's volume is the net volume (not less the square's 1.44 m^2 * t)
    assert _volume(*_geom(wall)) == pytest.approx(q["NetVolume"], rel=1e-3)
    sp = ue.get_pset(f.by_type("IfcSpace")[0], "Qto_SpaceBaseQuantities")
    assert sp["GrossWallArea"] - sp["NetWallArea"] == pytest.approx(0.9 * 2.05 + math.pi / 4 * D ** 2 + 1.8,
                                                                        rel=1e-9)
