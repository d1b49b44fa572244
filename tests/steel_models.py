"""Small steel structures for the member-stage tests: boxes, a flat-bar frame, a simulated run.

Each case is ray-cast from known stations (:func:`pcrecon.synth.steel.simulate_steel_scan`,
identity pose) and analysed in the design frame by
:func:`pcrecon.workflows.deviation.measure_members`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.deviation.sample_ifc import Design, DesignElement, sample_design
from pcrecon.synth.steel import simulate_steel_scan
from pcrecon.workflows.deviation import measure_members

TOL = 0.01


def box(name, lo, hi, cls="IfcBeam") -> DesignElement:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    # outward orientation: flip the triangles whose normal points to the box centre
    t = v[f]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    flip = np.einsum("ij,ij->i", n, t.mean(axis=1) - v.mean(axis=0)) < 0
    f[flip] = f[flip][:, ::-1]
    return DesignElement(name.ljust(22, "_"), cls, name, v, f)


def i_beam(name, p0, p1, h=0.22, b=0.22, tw=0.0095, tf=0.016, cls="IfcBeam") -> DesignElement:
    """An I-section from ``p0`` to ``p1``, its web vertical (default HEB220: h = b = 220 mm)."""
    from pcrecon.synth.steel import _i_section

    V, F = _i_section(np.asarray(p0, float), np.asarray(p1, float), h, b, tw, tf, np.array([0.0, 0.0, 1.0]))
    return DesignElement(name.ljust(22, "_"), cls, name, V, F)


def run(elements, moved, stations, analysed=None, per_point=True, density=4000.0, seed=0):
    """Simulate ``elements`` (moves: {index: translation}) and analyse the first ``analysed``.

    ``per_point``: the analysis gets the stations and the station of every point (True), the
    stations only (False), or nothing, so that it estimates them (None).
    """
    d = Design(tuple(elements), "synthetic", "test")
    sim = simulate_steel_scan(d, seed=seed, density=density, noise=0.002, n_bent=0, unbuilt_fraction=0.0,
                              moved={i: (np.asarray(t, float), np.eye(3)) for i, t in moved.items()},
                              stations=np.asarray(stations, float), ground=False, outliers=0.0,
                              transform=np.eye(4))
    da = Design(tuple(elements[:analysed]), "synthetic", "test") if analysed else d
    # the points of elements past ``analysed`` (clutter) stay in the scan
    mm = measure_members(da, sample_design(da, 0.02), sim.design_xyz, tolerance=TOL,
                         stations=None if per_point is None else sim.stations,
                         station_index=sim.station_index if per_point else None)
    return sim, mm


def err(member, truth):
    """Displacement error in the directions the fit measured (weak ones are reported as 0)."""
    w = member.weak_directions
    t = np.asarray(truth, float)
    return float(np.linalg.norm(member.displacement - (t - w.T @ (w @ t))))


def bar_frame(*extra):
    """A 3 m flat bar 80 x 8 mm (its width along y) at 3 m, and a beam and a column away from it."""
    return [box("flat bar", (0.0, 0.0, 3.0), (3.0, 0.08, 3.008)), *extra,
            box("beam", (0.0, 1.5, 2.8), (3.0, 1.6, 3.0)),
            box("column", (4.0, 0.0, 0.0), (4.2, 0.2, 3.0), "IfcColumn")]


#: stations under the bar, between the planes of its 8 mm sides: only its underside is seen
UNDER_BAR = [[0.8, 0.04, 1.0], [2.2, 0.04, 1.0]]
