"""Whether a member is measured: what its points show, not where its design is.

A member moved by about the coverage radius or more, normal to its faces, has every point on
it and a fit that explains them all, yet its design samples have no point within the radius:
its faces' coverage is measured where its fit puts its points.  A member whose rigid fit
explains its points is not put out of tolerance by M3C2 distances its fit already explains
(a channel's web strip, uncovered when the angle bolted to it moved off, has no design sample
of its own and is measured against another face).  Simulated at the identity pose
(:func:`pcrecon.synth.steel.simulate_steel_scan`) and analysed in the design frame by
:func:`pcrecon.workflows.deviation.measure_members`.
"""

from __future__ import annotations

import numpy as np
import pytest

from steel_models import box, err, run

from pcrecon.deviation.sample_ifc import DesignElement

COLUMNS = [box("column", (1.9, 0.65, 0.0), (2.1, 0.85, 3.2), "IfcColumn"),
           box("column 2", (-0.9, 0.4, 0.0), (-0.7, 0.6, 3.2), "IfcColumn")]


def _union(name, boxes, cls="IfcBeam") -> DesignElement:
    """One element made of boxes (a channel: web and flanges)."""
    V, F, n = [], [], 0
    for b in boxes:
        F.append(b.faces + n)
        V.append(b.vertices)
        n += len(b.vertices)
    return DesignElement(name.ljust(22, "_"), cls, name, np.concatenate(V), np.concatenate(F))


def _channel_angle():
    """A PFC-like channel (web 8 mm, flanges 12 mm), two columns and an angle (9.5 mm legs) bolted on
    the channel web's outer face, moved 43 mm into the channel and 13.7 mm up; five stations."""
    L, T = 1.5, 0.0095
    channel = _union("channel", [box("w", (0, 0, 2.7), (0.008, L, 3.0)), box("f1", (0.008, 0, 2.988), (0.09, L, 3.0)),
                                 box("f2", (0.008, 0, 2.7), (0.09, L, 2.712))])
    angle = _union("angle", [box("v", (-T, 0, 2.911), (0, L, 3.0)), box("h", (-0.089, 0, 3.0 - T), (-T, L, 3.0))])
    columns = [box("column", (1.2, 0.65, 0.0), (1.4, 0.85, 3.2), "IfcColumn"), COLUMNS[1]]
    stations = [[1.0, 0.4, 1.6], [0.9, 1.3, 4.0], [-1.0, 0.75, 1.8], [-0.8, 0.75, 4.2], [0.7, 0.75, 1.0]]
    return [channel, *columns, angle], stations, np.array([0.043, 0.0, 0.0137])


@pytest.mark.parametrize("per_point", [True, None], ids=["station per point", "stations estimated"])
def test_a_plate_moved_60_mm_off_its_faces_is_measured_not_missing(per_point):
    """A 1.5 x 0.3 m plate 10 mm thick moved 60 mm up: its points lie 60 mm from every design
    sample (more than the 5 cm coverage radius), all of them on its fitted surface.  It is
    measured (60 mm, within 2 mm) and out of tolerance; on the old coverage it was "not scanned"
    with 386-1218 points and 0.02 of its faces "covered"."""
    plate = box("plate", (0.0, 0.0, 3.0), (1.5, 0.3, 3.01))
    stations = [[0.4, -1.2, 1.6], [1.1, 1.5, 4.0], [0.75, 1.5, 1.8], [0.7, -1.0, 4.2]]
    move = np.array([0.0, 0.0, 0.06])
    sim, mm = run([plate, *COLUMNS], {0: move}, stations, per_point=per_point, density=2500.0)
    p = mm.members[0]
    assert p.status == "out of tolerance", (p.n_points, p.coverage)
    assert p.coverage >= 0.5 and err(p, move) <= 0.002, (p.coverage, p.displacement, p.weak_directions)
    for m in mm.members[1:]:
        assert m.status == "within tolerance", m


def test_a_channel_whose_angle_moved_off_it_is_not_flagged_by_its_uncovered_web_strip():
    """A PFC-like channel (web 8 mm, flanges 12 mm) with an angle (9.5 mm legs) bolted on its
    web's outer face, the angle moved 43 mm into the channel and 13.7 mm up (example.ifc 103's
    angle 7): the web strip the angle covered is scanned, has no design sample of its own (a
    contact face) and is measured by M3C2 against another face, 10-14 mm "out".  The channel's
    fit explains it (0.1 mm): the channel is within tolerance, the angle measured to 2 mm and
    flagged.  Before, the channel was flagged by M3C2 alone."""
    elements, stations, move = _channel_angle()
    sim, mm = run(elements, {3: move}, stations, per_point=True, density=2500.0)
    ch, an = mm.members[0], mm.members[3]
    assert ch.status == "within tolerance", (ch.flagged_by, ch.displacement, ch.p95)
    assert an.status == "out of tolerance" and err(an, move) <= 0.002, (an.displacement, an.weak_directions)
    for m in mm.members[1:3]:
        assert m.status == "within tolerance", m


def test_an_angle_locked_a_leg_thickness_off_with_estimated_stations_is_refitted_its_neighbours_not_declared():
    """The channel/angle scene above without the stations: estimated from the cloud (all three
    at 1.5 m: the high stations that saw the top leg are not found), the fit puts the leg's
    top-face points on its underside, 9.4 mm up (z 23.0 for 13.7) with a 0.1 mm standard error.
    Refitted from a leg thickness across, no station trusted, it puts 198 of the tested points on
    its surface where a line of sight reaches, against 135: the answer is within 2 mm (or, where
    that cannot be told, names the shift and the shift brings it within 2 mm).  On main: 9.4 mm,
    nothing declared; on wip-dev24mem2: declared, and the channel (at its design pose) declared
    ambiguous by its 12 mm flange too."""
    elements, stations, move = _channel_angle()
    sim, mm = run(elements, {3: move}, stations, per_point=None, density=2500.0)
    an = mm.members[3]
    assert an.status == "out of tolerance"
    amb = np.asarray(getattr(an, "side_ambiguity", np.zeros((0, 3))))
    errs = [err(an, move)] + [float(np.linalg.norm(an.displacement + a - move)) for a in amb]
    assert min(errs) <= 0.002, (an.displacement, amb, errs)
    # the thickness named is the leg's, across the leg (z)
    assert err(an, move) <= 0.002 or any(abs(abs(a[2]) - 0.0095) <= 0.0015 for a in amb), amb
    assert an.as_dict()["side_ambiguity"] == [[round(float(v), 4) for v in a] for a in amb]
    # the channel's top flange is seen from below only and its fit shifted by the 12 mm flange
    # explains its points as well, but its fit is the design pose: no ambiguity is declared for
    # a member built as designed (on wip-dev24mem2: [0, 0, -12] mm declared)
    for m in mm.members[:3]:
        assert m.status == "within tolerance", m
        assert len(m.side_ambiguity) == 0 and m.as_dict()["side_ambiguity"] == [], (m.name, m.side_ambiguity)
