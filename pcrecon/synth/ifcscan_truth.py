"""The whole-building truth of an IFC model (issue 18): what a scan simulated from it is scored against.

The architects' IfcSpaces are the rooms (nobody here drew them), walls, doors, windows and
horizontal slabs come from the model's elements, all in the local frame of
:func:`pcrecon.synth.ifcscan.scan_ifc_building`'s cloud, as a
:class:`pcrecon.synth.building_truth.BuildingTruth`; :func:`ifc_as_building` reads any IFC
model so for scoring.  What the reference models hold: :mod:`pcrecon.synth.ifcscan`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pcrecon.synth.ifcscan_read import (
    IFC_TRUTH,
    _ifc_spaces,
    _open,
    _outline,
    _shapes,
    _survey_classes,
    mesh_section,
    model_frame,
)
from pcrecon.synth.ifcscan_stations import ifc_space_stations


def ifc_building_truth(path: str | os.PathLike, stations: np.ndarray | None = None,
                       offset: np.ndarray | None = None):
    """Whole-building truth of an IFC model from its storeys, IfcSpaces, walls, doors, windows, slabs.

    In the local frame of :func:`scan_ifc_building`'s cloud (global = local + offset).

    * storeys: every IfcBuildingStorey, by elevation (``Elevation``, else its placement);
      ``height`` = to the next storey (top: to its highest space top); ``ceiling`` = its
      highest space top;
    * rooms: one per IfcSpace with a body; footprint = section of the space solid 5 cm
      above its lowest point (largest polygon, CCW); floor / ceiling = z range of the
      solid (a pitched-roof space: its ridge); one ceiling part;
    * walls: one per IfcWall (plan minimum rotated rectangle of its body: axis along the
      long side, thickness the short side, z range), rooms = the spaces 25 cm beyond each
      face at its middle (OUTSIDE if none);
    * openings: per IfcDoor / IfcWindow, from the opening element it fills (plan extent along
      the wall = width, z range = sill and height), centre projected on the wall axis, rooms
      probed on both sides; all open (a survey sees them as holes);
    * slabs: horizontal IfcSlabs (z range <= 0.6 m; sloped roofs are left out), footprint =
      each separate polygon of their mid-height section (>= 0.5 m^2), ``holes`` its holes;
    * no stair truth (IfcStair / IfcStairFlight geometry is not parsed).

    ``stations``: (k, 3) IFC world coordinates, or None for :func:`ifc_space_stations`
    (an empty array: no stations, every room ``has_station`` False).  ``offset``: the
    cloud's offset (None: the one :func:`scan_ifc_building` gives, which needs the
    model's full tessellation; pass zeros for a model in small coordinates to skip it).
    """
    from pcrecon.synth.building import BuildingTruth
    from pcrecon.synth.ifcscan import ifc_scene

    p = Path(path)
    f = _open(p)
    if stations is None:
        stations, st_guids = ifc_space_stations(p)
    else:
        stations = np.asarray(stations, float).reshape(-1, 3)
        st_guids = None
    if offset is None:
        scene, _ = ifc_scene(p, stations if len(stations) else None, _survey_classes(p))
        off, trans = scene.offset, scene.translation
    else:
        off = np.asarray(offset, dtype=np.float64).reshape(3)
        trans = off.copy()
    spaces = _ifc_spaces(f)
    sts, s_index = _storey_elevations(f)
    # rooms (ordered by storey, then name)
    spaces.sort(key=lambda sp: (s_index.get(sp.storey_guid, -1), sp.name))
    st_guids = _station_spaces(spaces, stations) if st_guids is None else st_guids
    st_local = stations - off
    rooms = _truth_rooms(spaces, s_index, st_guids, st_local, off)
    room_of_guid = {sp.guid: rid for rid, sp in enumerate(spaces)}
    storeys = _truth_storeys(sts, rooms, off)
    fps = [(r, _poly_of(r.footprint)) for r in rooms]
    walls, wall_of = _truth_walls(f, off, fps, storeys)
    openings = _truth_openings(f, off, fps, walls, wall_of)
    slabs = _truth_slabs(f, off, s_index)
    return BuildingTruth(tuple(storeys), tuple(rooms), tuple(walls), tuple(openings), tuple(slabs), (),
                         st_local, np.array([room_of_guid.get(g, -1) for g in st_guids], np.int64),
                         off.copy(), 0.0, np.asarray(trans, float).copy(), f"ifc:{p.name}",
                         {"schema": f.schema, "spaces": len(spaces)})


def _storey_elevations(f) -> tuple[list, dict]:
    """``[(elevation, IfcBuildingStorey)]`` by elevation (``Elevation``, else its placement) and
    the index of each storey's GlobalId in that list."""
    sts = []
    for s in f.by_type("IfcBuildingStorey"):
        e = s.Elevation
        if e is None and s.ObjectPlacement is not None:
            import ifcopenshell.util.placement as up

            e = float(up.get_local_placement(s.ObjectPlacement)[2, 3])
        sts.append((float(e or 0.0), s))
    sts.sort(key=lambda x: x[0])
    return sts, {s.GlobalId: i for i, (_, s) in enumerate(sts)}


def _station_spaces(spaces, stations) -> list:
    """The GlobalId of the first space holding each station ("" for none)."""
    from shapely.geometry import Point

    st_guids = []
    for q in stations:
        hit = [sp.guid for sp in spaces if sp.floor <= q[2] <= sp.top and sp.footprint.contains(Point(q[:2]))]
        st_guids.append(hit[0] if hit else "")
    return st_guids


def _truth_rooms(spaces, s_index, st_guids, st_local, off) -> list:
    """One room per space (local frame), with the stations standing in it."""
    from pcrecon.synth.building import TruthRoom

    rooms = []
    for rid, sp in enumerate(spaces):
        fp = _outline(sp.footprint) - off[:2]
        sel = np.array([g == sp.guid for g in st_guids], bool)
        rooms.append(TruthRoom(rid, sp.name, s_index.get(sp.storey_guid, 0),
                               "stair" if "stair" in (sp.long_name + sp.name).lower() else "room", fp,
                               sp.floor - off[2], sp.top - off[2], ((fp, sp.top - off[2]),),
                               st_local[sel] if len(st_local) else np.zeros((0, 3)), bool(sel.any())))
    return rooms


def _truth_storeys(sts, rooms, off) -> list:
    """Storeys: ``height`` to the next one (top: to its highest room ceiling), ``ceiling`` the
    highest ceiling of its rooms."""
    from pcrecon.synth.building import TruthStorey

    storeys = []
    for i, (e, s) in enumerate(sts):
        rs = [r for r in rooms if r.storey == i]
        top = max((r.ceiling for r in rs), default=e - off[2])
        h = (sts[i + 1][0] - e) if i + 1 < len(sts) else top - (e - off[2])
        storeys.append(TruthStorey(i, str(s.Name or f"{i:02d}"), e - off[2], float(h), float(top),
                                   tuple(r.id for r in rs)))
    return storeys


def _room_at(fps, xy, z) -> int:
    """The first room (of ``fps``, ``[(room, footprint polygon)]``) holding the point, else OUTSIDE."""
    from shapely.geometry import Point

    from pcrecon.building.model import OUTSIDE

    for r, g in fps:
        if r.floor - 0.05 <= z <= r.ceiling + 0.05 and g.contains(Point(xy)):
            return r.id
    return OUTSIDE


def _storey_at(storeys, z) -> int:
    """The storey a wall belongs to: the highest whose elevation is below its mid-height
    (a wall's container can be the storey below when it stands on a ceiling void)."""
    k = 0
    for i, s_ in enumerate(storeys):
        if s_.elevation <= z:
            k = i
    return k


def _truth_walls(f, off, fps, storeys) -> tuple[list, dict]:
    """One wall per IfcWall with a body (plan minimum rotated rectangle: axis along the long side,
    thickness the short side), its rooms probed beyond each face; and wall index by entity id."""
    from shapely.geometry import MultiPoint

    from pcrecon.synth.building import TruthWall

    wall_els = [w for w in f.by_type("IfcWall")]
    wshapes = _shapes(f, wall_els, openings=False)
    walls, wall_of = [], {}
    probe = IFC_TRUTH["probe"][0]
    for w in wall_els:
        if w.id() not in wshapes:
            continue
        v, _t = wshapes[w.id()]
        v = v - off
        rect = MultiPoint([tuple(q) for q in v[:, :2]]).minimum_rotated_rectangle
        c = np.asarray(rect.exterior.coords)[:4]
        e0, e1 = c[1] - c[0], c[2] - c[1]
        if np.linalg.norm(e0) >= np.linalg.norm(e1):
            axis = np.array([0.5 * (c[0] + c[3]), 0.5 * (c[1] + c[2])])
            th = float(np.linalg.norm(e1))
        else:
            axis = np.array([0.5 * (c[0] + c[1]), 0.5 * (c[3] + c[2])])
            th = float(np.linalg.norm(e0))
        d = (axis[1] - axis[0]) / np.linalg.norm(axis[1] - axis[0])
        nl = np.array([-d[1], d[0]])
        mid = axis.mean(axis=0)
        zb, zt = float(v[:, 2].min()), float(v[:, 2].max())
        zp = min(zb + 1.0, 0.5 * (zb + zt))
        rl = _room_at(fps, mid + nl * (th / 2 + probe), zp)
        rr = _room_at(fps, mid - nl * (th / 2 + probe), zp)
        wall_of[w.id()] = len(walls)
        walls.append(TruthWall(len(walls), _storey_at(storeys, 0.5 * (zb + zt)), axis, th, zb, zt, (rl, rr)))
    return walls, wall_of


def _truth_openings(f, off, fps, walls, wall_of) -> list:
    """Per IfcDoor / IfcWindow in a truth wall, from the opening element it fills (else its own
    body): extent along the wall clipped to it, rooms probed on both sides; all open."""
    from pcrecon.synth.building import TruthOpening

    probe = IFC_TRUTH["probe"][0]
    openings = []
    fills = [e for e in list(f.by_type("IfcDoor")) + list(f.by_type("IfcWindow"))]
    op_els = {}
    for e in fills:
        for rel in getattr(e, "FillsVoids", ()) or ():
            op_els[e.id()] = rel.RelatingOpeningElement
    oshapes = _shapes(f, list(op_els.values()) + [e for e in fills if e.id() not in op_els])
    for e in fills:
        oe = op_els.get(e.id())
        host = None
        if oe is not None and oe.VoidsElements:
            host = oe.VoidsElements[0].RelatingBuildingElement
        if host is None or host.id() not in wall_of:
            continue
        w = walls[wall_of[host.id()]]
        sh = oshapes.get(oe.id()) if oe is not None else None
        if sh is None:
            sh = oshapes.get(e.id())
        if sh is None:
            continue
        v = sh[0] - off
        d = (w.axis[1] - w.axis[0]) / np.linalg.norm(w.axis[1] - w.axis[0])
        nl = np.array([-d[1], d[0]])
        u = (v[:, :2] - w.axis[0]) @ d
        # the opening element may be deeper than the wall: clip its extent to the wall's
        u0, u1 = float(u.min()), float(u.max())
        zb, zt = float(v[:, 2].min()), float(v[:, 2].max())
        zb, zt = max(zb, w.bottom), min(zt, w.top)
        c = w.axis[0] + d * 0.5 * (u0 + u1)
        zp = zb + min(1.0, 0.5 * (zt - zb))
        ra = _room_at(fps, c + nl * (w.thickness / 2 + probe), zp)
        rb = _room_at(fps, c - nl * (w.thickness / 2 + probe), zp)
        kind = "door" if e.is_a("IfcDoor") else "window"
        openings.append(TruthOpening(len(openings), kind, False, w.id, w.storey, (ra, rb), c, u1 - u0, zt - zb, zb,
                                     w.thickness))
    return openings


def _truth_slabs(f, off, s_index) -> list:
    """Horizontal IfcSlabs of a storey whose z ranges touch (a structural slab and its finish
    layers) become one slab: union footprint, one slab per separate polygon, z range of all."""
    import ifcopenshell.util.element as ue
    from shapely.ops import unary_union

    from pcrecon.synth.building import TruthSlab

    def storey_of(el):
        st = ue.get_container(el)
        return s_index.get(st.GlobalId, 0) if st is not None else 0

    pieces = []
    sl_els = list(f.by_type("IfcSlab"))
    sshapes = _shapes(f, sl_els)
    for s in sl_els:
        if s.id() not in sshapes:
            continue
        v, t = sshapes[s.id()]
        zb, zt = float(v[:, 2].min()), float(v[:, 2].max())
        if zt - zb > IFC_TRUTH["max_slab_rise"][0]:
            continue
        sec = mesh_section(v, t, 0.5 * (zb + zt))
        if sec.is_empty:
            continue
        kind = "roof" if str(getattr(s, "PredefinedType", "")) == "ROOF" else "floor"
        pieces.append((storey_of(s), kind, zb, zt, sec))
    pieces.sort(key=lambda q: (q[0], q[1], q[2]))
    groups = []
    for q in pieces:
        g = groups[-1] if groups else None
        if g is not None and g[0] == q[0] and g[1] == q[1] and q[2] <= g[3] + IFC_TRUTH["slab_touch"][0]:
            groups[-1] = (g[0], g[1], min(g[2], q[2]), max(g[3], q[3]), g[4] + [q[4]])
        else:
            groups.append((q[0], q[1], q[2], q[3], [q[4]]))
    slabs = []
    for st, kind, zb, zt, secs in groups:
        g = unary_union(secs)
        # one slab per separate piece (the Duplex's two units have a slab each)
        for piece in sorted(getattr(g, "geoms", [g]), key=lambda q: -q.area):
            if piece.geom_type != "Polygon" or piece.area < IFC_TRUTH["min_slab_area"][0]:
                continue
            holes = tuple(np.asarray(r.coords, dtype=np.float64)[:-1] - off[:2] for r in piece.interiors)
            slabs.append(TruthSlab(len(slabs), st, kind, _outline(piece) - off[:2], zb - off[2], zt - off[2],
                                   holes))
    return slabs


def _poly_of(p):
    from shapely.geometry import Polygon

    return Polygon(np.asarray(p, float))


def ifc_as_building(path: str | os.PathLike, offset: np.ndarray | None = None):
    """Any IFC model (a reconstruction's ``model.ifc``, Cloud2BIM's output, an architect's model)
    read as a :class:`pcrecon.building.model.Building`, to score it with
    :func:`pcrecon.building.evaluate.score` by the same code as everything else.

    Read exactly as :func:`ifc_building_truth` reads a model (IfcSpaces as rooms, IfcWall
    bodies, doors / windows from their openings, horizontal slabs), then
    :func:`pcrecon.building.evaluate.truth_as_building`.  Coordinates: the model's, plus the
    frame it records (:func:`model_frame`), minus ``offset`` (3,), the offset of the truth it
    is scored against (``truth.offset``; default zeros).  So ``pcrecon``'s own ``model.ifc``
    of a scan scores with ``offset=truth.offset`` whatever shift the writer chose.
    """
    from pcrecon.building.evaluate import truth_as_building

    off = np.zeros(3) if offset is None else np.asarray(offset, dtype=np.float64).reshape(3)
    return truth_as_building(ifc_building_truth(path, np.zeros((0, 3)), off - model_frame(path)))
