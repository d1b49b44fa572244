"""Stair flights, landings and slabs of the IFC layout (:func:`pcrecon.export.ifc_layout.plan_layout`).

Floor levels linked by risers no higher than ``max_riser`` with small treads form flights;
levels between two flights are landings; flights connected through landings are one stair;
every floor level gets a slab (a tread, a landing or a floor) down to the lowest step it holds.
"""

from __future__ import annotations

import numpy as np

from pcrecon.export.ifc_plans import FlightPlan, SlabPlan, level_area
from pcrecon.geometry.graphs import components


def _stairs(levels, floors, riser_edges, max_riser, tread_max_area, tol):
    """Treads linked by risers: flights (connected treads), landings (a flight below and
    one above) and stairs (flights connected through landings).

    Returns (flights, level -> flight, landings, flight -> stair, number of stairs, below, above)."""
    areas = {i: abs(level_area(levels[i])) for i in floors}
    below: dict[int, list[tuple[int, float]]] = {i: [] for i in floors}
    above: dict[int, list[tuple[int, float]]] = {i: [] for i in floors}
    for lo, up, rise in sorted(set(riser_edges)):
        below[up].append((lo, rise))
        above[lo].append((up, rise))
    tread = {i for i in floors if areas[i] <= tread_max_area and below[i]
             and all(r <= max_riser + tol for _, r in below[i] + above[i])}
    flights_idx = _tread_components(levels, tread, below, above)
    in_flight = {k: n for n, fl in enumerate(flights_idx) for k in fl}
    # landings: non-tread levels with a flight below and a flight above
    landing = set()
    for i in floors:
        if i in in_flight:
            continue
        fb = {in_flight[m] for m, _ in below[i] if m in in_flight}
        fa = {in_flight[m] for m, _ in above[i] if m in in_flight}
        if fb and fa:
            landing.add(i)
    # stairs: flights connected through landings, numbered by their lowest flight
    links = []
    for i in sorted(landing):
        fl = sorted({in_flight[m] for m, _ in below[i] + above[i] if m in in_flight})
        links += [(fl[0], a) for a in fl[1:]]
    n_stairs, label = components(len(flights_idx), np.array(links, dtype=np.int64).reshape(-1, 2))
    stair_of_flight = {a: int(label[a]) for a in range(len(flights_idx))}
    flights = []
    for n, fl in enumerate(flights_idx):
        rises = [r for k in fl for _, r in below[k]] + [r for k in fl for m, r in above[k] if m not in in_flight]
        base_levels = [m for k in fl for m, _ in below[k] if m not in in_flight]
        base = min((levels[m].elevation for m in base_levels), default=levels[fl[0]].elevation - rises[0])
        flights.append(FlightPlan(tuple(fl), stair_of_flight[n], len(rises), float(np.mean(rises)), float(base)))
    return flights, in_flight, landing, stair_of_flight, n_stairs, below, above


def _tread_components(levels, tread, below, above) -> list:
    # connected components of treads (through riser edges between treads), two or more treads each;
    # members and components in order of (elevation, level index), components by their lowest tread
    order = sorted(tread, key=lambda k: (levels[k].elevation, k))
    pairs = [(k, m) for k in order for m, _ in below[k] + above[k] if m in tread]
    _, label = components(max(tread, default=-1) + 1, np.array(pairs, dtype=np.int64).reshape(-1, 2))
    comps: dict[int, list[int]] = {}
    for k in order:
        comps.setdefault(int(label[k]), []).append(k)
    return [c for c in comps.values() if len(c) >= 2]


def _slabs(levels, floors, step_bottom, in_flight, landing, stair_of_flight, below, above,
           slab_thickness) -> list:
    # one slab per floor level, down to the lowest step face it holds
    slabs = []
    for i in sorted(floors, key=lambda k: (levels[k].elevation, k)):
        e = float(levels[i].elevation)
        bottom = float(min(e - slab_thickness, step_bottom.get(i, np.inf)))
        if i in in_flight:
            slabs.append(SlabPlan(i, bottom, e, "tread", in_flight[i], stair_of_flight[in_flight[i]]))
        elif i in landing:
            st = stair_of_flight[next(in_flight[m] for m, _ in below[i] + above[i] if m in in_flight)]
            slabs.append(SlabPlan(i, bottom, e, "landing", -1, st))
        else:
            slabs.append(SlabPlan(i, bottom, e, "floor"))
    return slabs
