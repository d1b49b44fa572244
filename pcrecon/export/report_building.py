"""``report.json`` of a whole building (:class:`~pcrecon.building.model.Building`).

Schema ``pcrecon.building-report/1`` (keys in this order; numbers rounded as
:func:`pcrecon.export.report.jsonable` does; every coordinate LOCAL, ``global = local + offset``):

``schema``, ``generator``, ``units``, ``frame`` {description, offset, crs}, ``parameters``,
``counts`` {storeys, rooms, rooms_partial, walls, doors, windows, slabs, adjacency, stairs},
``storeys`` [{index, name, elevation, height, rooms: [{id, name, observed, footprint, area, floor,
ceiling, height, volume_m3, stations, model {corners, wall_faces, openings, levels} or null,
walls: [{id, thickness, thickness_source, length, axis, other_side}], openings: [{id, kind, wall,
to, centre, width, height, sill, depth}]}], slabs: [{id, kind, bottom, top, thickness,
thickness_from_scan, area, holes (stair wells, (k, 2) outlines)}]}], ``walls`` [every wall: {id, storey, axis, length, angle_deg,
thickness, thickness_source, bottom, top, rooms (names, "outside")}], ``openings`` [every door and
window], ``adjacency`` {nodes: [room names and "outside"], edges: [{a, b, opening, kind}]} (room -
door - room, and doors to the outside), ``stairs`` [{id, from_storey, to_storey, risers, treads, riser,
going, width, rise, run, start, end, well, treads_seen, room, upper_room (names or null)}], ``notes`` (what the method could not decide), ``timing_s``,
``point_counts``, ``stats``, ``extra``.
"""

from __future__ import annotations

import math

import numpy as np

from pcrecon.building.model import OUTSIDE, Building, polygon_area
from pcrecon.export.report import _sorted, jsonable

SCHEMA = "pcrecon.building-report/1"


def _names(b: Building) -> dict:
    names = {r.id: r.name for r in b.rooms}
    names[OUTSIDE] = "outside"
    return names


def _opening(o, names) -> dict:
    row = {"id": int(o.id), "kind": o.kind, "wall": int(o.wall), "to": [names.get(r, str(r)) for r in o.rooms],
           "centre": np.asarray(o.centre, float), "width": o.width, "height": o.height, "sill": o.sill,
           "depth": o.depth}
    if getattr(o, "shape", "rectangle") == "round":  # (rectangles keep the rows they had)
        row.update(shape="round", diameter=o.diameter)
    return row


def _wall(w, names) -> dict:
    return {"id": int(w.id), "storey": int(w.storey), "axis": np.asarray(w.axis, float), "length": w.length,
            "angle_deg": math.degrees(w.angle), "thickness": w.thickness, "thickness_source": w.thickness_source,
            "bottom": w.bottom, "top": w.top, "rooms": [names.get(r, str(r)) for r in w.rooms]}


def _room(b: Building, r, names) -> dict:
    m = r.model
    walls = [{"id": int(w.id), "thickness": w.thickness, "thickness_source": w.thickness_source,
              "length": w.length, "axis": np.asarray(w.axis, float),
              "other_side": names.get(next((x for x in w.rooms if x != r.id), r.id))}
             for w in b.walls if r.id in w.rooms]
    return {
        "id": int(r.id), "name": r.name, "observed": r.observed,
        "footprint": np.asarray(r.footprint, float), "area": r.area, "floor": r.floor, "ceiling": r.ceiling,
        "height": r.height, "volume_m3": r.volume, "stations": np.asarray(r.stations, float).reshape(-1, 3),
        "model": None if m is None else {"corners": int(len(np.asarray(m.corners).reshape(-1, 3))),
                                         "wall_faces": len(m.wall_faces), "openings": len(m.openings),
                                         "levels": len(m.levels)},
        "walls": walls,
        "openings": [_opening(o, names) for o in b.openings if r.id in o.rooms],
    }


def _storey(b: Building, s, names) -> dict:
    return {"index": int(s.index), "name": s.name, "elevation": s.elevation, "height": s.height,
            "rooms": [_room(b, r, names) for r in b.rooms_of(s.index)],
            "slabs": [{"id": int(x.id), "kind": x.kind, "bottom": x.bottom, "top": x.top, "thickness": x.thickness,
                       "thickness_from_scan": bool(x.thickness_from_scan),
                       "area": abs(polygon_area(x.footprint)),
                       "holes": [np.asarray(h, float) for h in getattr(x, "holes", ())]}
                      for x in b.slabs if x.storey == s.index]}


def _stair(st, names) -> dict:
    return {"id": int(st.id), "from_storey": int(st.storey_from), "to_storey": int(st.storey_to),
            "risers": int(st.risers), "treads": int(st.risers - 1), "riser": st.riser, "going": st.going,
            "width": st.width, "rise": st.rise, "run": st.run, "start": np.asarray(st.start, float),
            "end": np.asarray(st.end, float), "well": np.asarray(st.well, float), "treads_seen": int(st.treads_seen),
            "room": names.get(st.room), "upper_room": names.get(st.upper_room)}


def adjacency_graph(b: Building) -> dict:
    """Room - door - room graph: nodes are room names (and "outside"), one edge per door."""
    names = _names(b)
    kinds = {o.id: o.kind for o in b.openings}
    nodes = [r.name for r in b.rooms] + (["outside"] if any(OUTSIDE in e[::2] for e in b.adjacency) else [])
    edges = [{"a": names.get(a, str(a)), "b": names.get(c, str(c)), "opening": int(o), "kind": kinds.get(o, "door")}
             for a, o, c in b.adjacency]
    return {"nodes": nodes, "edges": edges}


def build_report_building(b: Building, extra: dict | None = None) -> dict:
    """The report of a building as a dict (what :func:`pcrecon.export.report.write_report` writes for it), JSON-ready."""
    from pcrecon import __version__

    names = _names(b)
    stats = dict(b.stats or {})
    kinds = [o.kind for o in b.openings]
    rep = {
        "schema": SCHEMA,
        "generator": {"name": "pcrecon", "version": __version__},
        "units": "m",
        "frame": {"description": "coordinates are local: global = local + offset",
                  "offset": np.asarray(b.offset, dtype=np.float64).reshape(3), "crs": b.crs},
        "parameters": _sorted(dict(b.parameters or {})),
        "counts": {"storeys": len(b.storeys), "rooms": len(b.rooms),
                   "rooms_partial": sum(r.observed == "partial" for r in b.rooms), "walls": len(b.walls),
                   "doors": kinds.count("door"), "windows": kinds.count("window"), "slabs": len(b.slabs),
                   "adjacency": len(b.adjacency), "stairs": len(getattr(b, "stairs", ()))},
        "storeys": [_storey(b, s, names) for s in b.storeys],
        "walls": [_wall(w, names) for w in b.walls],
        "openings": [_opening(o, names) for o in b.openings],
        "adjacency": adjacency_graph(b),
        "stairs": [_stair(st, names) for st in getattr(b, "stairs", ())],
        "notes": list(b.notes),
        "timing_s": stats.get("timing", stats.get("timings", {})),
        "point_counts": stats.get("points", stats.get("point_counts", {})),
        "stats": stats,
        "extra": dict(extra or {}),
    }
    return jsonable(rep)

