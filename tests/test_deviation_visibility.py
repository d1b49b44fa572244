"""Free-space evidence (scanner rays seen through a member's design faces), against known moves."""

from __future__ import annotations

import numpy as np
import pytest
from steel_models import TOL, UNDER_BAR, bar_frame, box, run

from pcrecon.deviation.members import member_outline
from pcrecon.deviation.visibility import see_through


def _flange_and_deck():
    # the IFC-staal case: a flange along the bar's -y edge hides the bar's overhang when it
    # moves that way; a deck above shows through the strip the bar left along its +y edge
    return (box("flange", (0.0, -0.18, 2.996), (3.0, 0.0, 3.006), "IfcPlate"),
            box("deck", (0.0, -0.4, 3.3), (3.0, 0.5, 3.32), "IfcPlate"))


_KNOWN = pytest.mark.parametrize("per_point", [True, False], ids=["station per point", "stations only"])


@_KNOWN
def test_a_bar_moved_under_a_flange_is_seen_through_and_flagged(per_point):
    shift = -0.03
    sim, mm = run(bar_frame(*_flange_and_deck()), {0: (0.0, shift, 0.0)}, UNDER_BAR, per_point=per_point)
    bar = mm.members[0]
    # the fit cannot see the move (the overhang is inside the flange) ...
    assert any(abs(w[1]) > 0.5 for w in bar.weak_directions), bar.as_dict()
    # ... the rays through the strip it left can: they reach the deck 0.3 m behind (with the
    # stations but not the station of each point: no station sees those deck points past the
    # bar's design, and every one that could have crosses the bar)
    assert bar.see_through >= 20 and bar.status == "out of tolerance", bar.as_dict()
    assert "see_through" in bar.flagged_by, bar.flagged_by
    # the deepest crossing is a lower bound of the move, and close to it
    assert TOL < bar.vacated <= abs(shift) + 1e-4 and bar.vacated >= abs(shift) - 0.004, bar.vacated
    for m in mm.members[1:]:
        assert m.see_through == 0 and m.status == "within tolerance", m.as_dict()


@_KNOWN
@pytest.mark.parametrize("move", [(0.0, 0.0, 0.0), (0.0, -0.008, 0.0), (0.0, 0.007, 0.007)],
                         ids=["nominal", "8 mm under the flange", "7 mm away and up"])
def test_a_member_within_tolerance_lets_no_ray_through(move, per_point):
    _, mm = run(bar_frame(*_flange_and_deck()), {0: move} if any(move) else {}, UNDER_BAR, per_point=per_point)
    for m in mm.members:
        assert m.see_through == 0 and m.status == "within tolerance", m.as_dict()


def test_estimated_stations_are_not_used_to_follow_rays():
    # a bare cloud: the stations estimated stand near the true ones, not at them, and the rays
    # they imply cross members that the true rays pass beside; no ray counts, for or against
    _, mm = run(bar_frame(*_flange_and_deck()), {0: (0.0, -0.03, 0.0)}, UNDER_BAR, per_point=None)
    assert mm.stations_estimated
    assert all(m.see_through == 0 for m in mm.members)


def _plate_outline():
    el = box("plate", (0.0, 0.0, 1.0), (1.0, 1.0, 1.01), "IfcPlate")
    tri = el.vertices[el.faces]
    g = np.stack(np.meshgrid(np.linspace(0.01, 0.99, 50), np.linspace(0.01, 0.99, 50)), -1).reshape(-1, 2)
    pts = np.c_[g, np.ones(len(g))]
    return member_outline(tri, pts, np.tile([0, 0, -1.0], (len(pts), 1)))


def test_only_rays_ending_on_a_member_deep_inside_the_face_and_far_behind_it_count():
    ol = _plate_outline()
    station = np.array([0.5, 0.5, 0.0])
    # points 0.5 m above the plate, seen through it at (x, y) on its underside
    xy = np.array([[0.5, 0.5], [0.3, 0.6], [0.005, 0.5], [0.5, 0.012], [0.7, 0.2]])
    hit = np.c_[xy, np.ones(len(xy))]
    pts = station + (hit - station) * 1.5
    origin = np.tile(station, (len(pts), 1))
    el = np.array([1, 1, 1, 1, -1])  # the last ends on nothing known (an outlier, the ground)
    st = see_through(pts, origin, el, {0: ol}, TOL, 0.006)
    # the two crossings near the edges (5 and 12 mm inside) could be a member moved by less
    # than the tolerance; the last ray's end is not a confirmed surface
    assert st[0].n_rays == 2 and st[0].depth == pytest.approx(0.5, abs=1e-6)
    # a point just behind the face (a member moved 8 mm away from the scanner) is no evidence
    near = station + (hit[:1] - station) * 1.008
    assert see_through(near, origin[:1], el[:1], {0: ol}, TOL, 0.006)[0].n_rays == 0
    # unknown stations: nothing to follow
    assert see_through(pts, np.full_like(pts, np.nan), el, {0: ol}, TOL, 0.006)[0].n_rays == 0


def test_stations_are_estimated_on_the_side_the_scan_was_seen_from():
    # a bare cloud of a plate seen from below (and of a column and a beam): the estimated
    # stations see the plate's underside, so they stand below it
    from pcrecon.deviation.visibility import estimate_stations

    els = [box("plate", (0, 0, 3.0), (1.2, 0.6, 3.02), "IfcPlate"),
           box("beam", (0, 1.5, 2.8), (1.2, 1.6, 3.0)),
           box("column", (2.0, 0.0, 0.0), (2.2, 0.2, 3.0), "IfcColumn")]
    sim, mm = run(els, {}, [[0.6, 0.3, 0.5], [0.3, 0.9, 0.8]], per_point=None)
    assert mm.stations_estimated and len(mm.stations) >= 1
    assert np.all(mm.stations[:, 2] < 3.0), mm.stations
    for m in mm.members:
        assert m.status in ("within tolerance", "not scanned"), m.as_dict()
    # the same points moved onto the plate's top face can only have been seen from above
    plate = sim.design_xyz[sim.element == 0]
    tri = np.concatenate([e.vertices[e.faces] for e in els])
    assert len(plate) > 500
    below = estimate_stations(plate, tri)
    above = estimate_stations(plate + [0.0, 0.0, 0.02], tri, heights=(1.5, 4.5))
    assert len(below) and np.all(below[:, 2] < 3.0), below
    assert len(above) and np.all(above[:, 2] > 3.02), above
    assert len(estimate_stations(np.zeros((0, 3)), tri)) == 0


def test_member_stations_keep_a_minor_view():
    # most points on a large plate's underside (seen from below); 2 % on the top face of a
    # block beside it, lower, seen only from above: the member stage keeps the station that
    # explains them (with a 3 % gain they were left to a station below, through their block)
    from pcrecon.deviation.visibility import MEMBER_STATION_MIN_GAIN, member_stations

    els = [box("deck", (0, 0, 3.0), (4.0, 4.0, 3.02), "IfcPlate"),
           box("step", (6.0, 0, 0.0), (6.5, 0.5, 2.02), "IfcColumn")]
    g = np.arange(0.025, 4.0, 0.05)
    deck = np.array([[x, y, 3.0] for x in g for y in g])
    h = np.arange(0.02, 0.5, 0.04)
    step = np.array([[6.0 + x, y, 2.02] for x in h for y in h])
    pts = np.concatenate([deck, step])
    el = np.repeat([0, 1], [len(deck), len(step)])
    assert 0.01 < len(step) / len(pts) < 0.03
    tri = [e.vertices[e.faces] for e in els]
    few = member_stations(pts, el, tri, 30, heights=(1.0, 4.0), min_gain=0.03)
    more = member_stations(pts, el, tri, 30, heights=(1.0, 4.0), min_gain=MEMBER_STATION_MIN_GAIN)
    assert len(few) == 1 and few[0, 2] < 2.02, few
    assert len(more) == 2 and more[0, 2] < 2.02 and more[1, 2] > 3.02, more


def test_seeing_station_tells_the_side_of_a_plate():
    """A 10 mm plate's top face point: blocked from below by the plate's underside, seen from
    above; its own member does not block it when told so, and then it is seen from both sides
    of its plate (side unknown, -1)."""
    from pcrecon.deviation.visibility import seeing_station

    tri = np.array([[[-1, -1, 0], [1, -1, 0], [1, 1, 0]], [[-1, -1, 0], [1, 1, 0], [-1, 1, 0]]], float)
    p = np.array([[0.0, 0.0, 0.01]])
    st = np.array([[0.0, 0.0, -2.0], [0.0, 0.0, 2.0], [5.0, 0.0, 0.5]])
    assert seeing_station(p, tri, st).tolist() == [1]
    up = np.array([[0.0, 0.0, 1.0]])
    assert seeing_station(p, tri, st, normals=up).tolist() == [1]
    own = dict(point_element=np.array([0]), triangle_element=np.array([0, 0]))
    assert seeing_station(p, tri, st, **own).tolist() == [1]  # nearest of the two that see it
    assert seeing_station(p, tri, st, normals=up, **own).tolist() == [-1]
    # under the plate: blocked from above, seen from the side (its ray passes beside the plate)
    assert seeing_station(np.array([[0.0, 0.0, -0.5]]), tri, st[1:]).tolist() == [1]
