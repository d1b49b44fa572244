"""Members in contact: a face hidden at the design position is scanned once its member moves off.

The case of example.ifc's PFC channels with an equal angle bolted along the web: a channel moved
sideways by more than the angle's leg thickness, into the place of an angle not built, shows the
web strip the angle covered (a contact face, left out of the design samples the points are first
matched to).  Those points lie parallel to the angle's design leg within the fit's gate.
Simulated at the identity pose (:func:`pcrecon.synth.steel.simulate_steel_scan`) and analysed
in the design frame by :func:`pcrecon.workflows.deviation.measure_members`.
"""

from __future__ import annotations

import numpy as np
import pytest

from steel_models import TOL, box, err

from pcrecon.deviation.sample_ifc import Design, sample_design
from pcrecon.synth.steel import simulate_steel_scan
from pcrecon.workflows.deviation import measure_members

#: a 100 x 300 "web" 1.5 m long, a 10 mm leg against its +x face over the top 100 mm, two columns
WEB = box("channel", (0.0, 0.0, 2.7), (0.1, 1.5, 3.0))
LEG = box("angle leg", (0.1, 0.0, 2.9), (0.11, 1.5, 3.0))
COLUMNS = [box("column", (1.2, 0.65, 0.0), (1.4, 0.85, 3.2), "IfcColumn"),
           box("column 2", (-0.9, 0.4, 0.0), (-0.7, 0.6, 3.2), "IfcColumn")]
STATIONS = [[1.0, 0.4, 1.6], [0.9, 1.3, 4.0], [-1.0, 0.75, 1.8], [0.7, 0.75, 1.0]]


@pytest.mark.parametrize("per_point", [True, None], ids=["station per point", "stations estimated"])
def test_unbuilt_leg_is_not_scanned_when_the_web_moved_into_its_place(per_point):
    """The web moved 30 mm towards the unbuilt leg: its web strip lies 20 mm off the leg's design
    face.  The web's fitted surface (contact face included) explains that strip as well as a leg
    fitted onto it, and the web's fit is carried by its other faces: the strip is the web's, the
    leg is "not scanned", the web measured to 2 mm and flagged."""
    move = np.array([0.03, 0.0, 0.0])
    built = Design((WEB, *COLUMNS), "synthetic", "test")
    sim = simulate_steel_scan(built, seed=0, density=2500.0, noise=0.002, n_bent=0, unbuilt_fraction=0.0,
                              moved={0: (move, np.eye(3))}, stations=np.asarray(STATIONS, float), ground=False,
                              outliers=0.0, transform=np.eye(4))
    d = Design((WEB, *COLUMNS, LEG), "synthetic", "test")  # the leg last: the simulated indices hold
    kw = {"stations": sim.stations, "station_index": sim.station_index} if per_point else {}
    mm = measure_members(d, sample_design(d, 0.02), sim.design_xyz, tolerance=TOL, **kw)
    web, leg = mm.members[0], mm.members[3]
    assert leg.status == "not scanned", (leg.n_points, leg.displacement, leg.flagged_by)
    assert web.status == "out of tolerance" and err(web, move) <= 0.002, (web.displacement, web.weak_directions)
    for m in mm.members[1:3]:
        assert m.status == "within tolerance", m
