"""An unmoved I-beam whose underside only a scanner below it saw, its stations estimated.

IFC-staal pose "staal 500" (issue 21): an inside scanner stood 0.4 m under two HEB220 beams;
the station estimated nearest to them stood on the next candidate level, 0.13 m *above* their
undersides.  A point's own member does not block its rays (``seeing_station``), so that
station "sees" the underside points and becomes their origin; the facing test then measures
them against the bottom flange's inner face, a flange thickness (16 mm) "out", and the beams,
fitted to 0.1 mm, were flagged by M3C2.  Here the same: candidate levels 1.5 m above the
design's lowest point (1.31 m) put estimated stations at 2.81 m, between the beam's underside
(2.68 m) and its top (2.90 m); the scanners stand at 2.27 m under it and at 4.4 m beside it.
"""

from __future__ import annotations

import numpy as np
import pytest

from steel_models import box, err, i_beam, run

#: the true scanners: two under the beam, one high beside it (the top flange's top face)
STATIONS = [[0.3, 1.0, 2.27], [0.3, 3.0, 2.27], [3.0, 2.0, 4.4]]


def _structure():
    # the column from 1.31 m sets the candidate station levels at 2.81 m and 5.31 m
    return [i_beam("HEB220", (0.0, 0.0, 2.79), (0.0, 4.0, 2.79)),
            box("beam", (2.0, 0.0, 2.8), (2.2, 4.0, 3.0)),
            box("column", (-2.0, 0.0, 1.31), (-1.8, 0.2, 5.4), "IfcColumn")]


@pytest.mark.parametrize("per_point", [None, True], ids=["stations estimated", "station per point"])
def test_unmoved_i_beam_seen_from_below_is_within_tolerance(per_point):
    sim, mm = run(_structure(), {}, STATIONS, per_point=per_point, density=2000.0)
    heb = mm.members[0]
    if per_point is None:
        assert mm.stations_estimated
        # the case: an estimated station stands above the underside and below the top face
        assert any(2.68 < s[2] < 2.90 and np.hypot(*s[:2] - np.array([0.0, 2.0])) < 3.0 for s in mm.stations)
        assert heb.p95 > 0.012  # M3C2 measured the underside on the inner face of the flange
    assert heb.status == "within tolerance" and heb.flagged_by == (), heb
    assert err(heb, np.zeros(3)) <= 0.002, heb.displacement
    for m in mm.members[1:]:
        assert m.status == "within tolerance", m


def test_i_beam_moved_sideways_is_still_out_of_tolerance_with_stations_estimated():
    t = (0.02, 0.0, 0.0)
    sim, mm = run(_structure(), {0: t}, STATIONS, per_point=None, density=2000.0)
    heb = mm.members[0]
    assert heb.status == "out of tolerance" and "displacement" in heb.flagged_by, heb
    assert err(heb, t) <= 0.002, heb.displacement
