"""IFC export of a whole building (:class:`~pcrecon.building.model.Building`): storeys, spaces,
shared walls with their measured thickness, slabs, doors between rooms, windows.

:func:`pcrecon.export.ifc.write_ifc` hands a Building here; a single room
(:class:`~pcrecon.model.BuildingModel`) keeps its own writer.  The conventions are the
single-room writer's (:mod:`pcrecon.export.ifc`: header policy, owner history, deterministic
GlobalIds through :class:`~pcrecon.export.ifc_kernel.Kernel`, geometry near the origin, the
lowest floor on the datum, georeferencing only with a known CRS, surface styles and presentation
layers per class), with what a building adds:

* IfcProject > IfcSite > IfcBuilding > one IfcBuildingStorey per :class:`Storey` (Elevation on
  the datum, named like a schedule, :func:`~pcrecon.export.ifc.storey_name`), an IfcSpace per
  :class:`Room` aggregated under its storey (Name the room's, its reconstructed solid as body,
  else its footprint extruded floor to ceiling; FootPrint; Qto_SpaceBaseQuantities;
  ``Pcrecon_Evidence.ObservedFully`` false for a room seen only through a doorway);
* one IfcWall per :class:`Wall` (any angle): placement on the axis start with x along the axis,
  an Axis and a Body whose plan outline is joined to its neighbours without gap or overlap
  (:mod:`pcrecon.export.building_layout`), IfcMaterialLayerSetUsage of the wall's thickness
  centred on the axis (AXIS2, POSITIVE, offset -thickness/2), ``Pcrecon_Evidence.ThicknessFromScan``,
  ``ThicknessSource`` and ``Sides`` (the rooms left and right of the axis, or "outside": where no
  room was scanned, so ``IsExternal`` is not stated, as ``ifc/pcrecon.ids`` asks);
  IfcRelConnectsPathElements between joined walls;
* IfcSlab per :class:`Slab` (FLOOR, or ROOF for the top), with ``Pcrecon_Evidence.ThicknessFromScan``;
  each of its holes (a stair well) an IfcOpeningElement voiding it through its thickness;
* per :class:`Stair` an IfcStair (STRAIGHT_RUN_STAIR) contained in its lower storey, aggregating an
  IfcStairFlight: body the steps (solid to the floor), riser count, riser height and going
  (IFC4: Pset_StairFlightCommon, the attributes being deprecated there; IFC2X3: the attributes);
* per :class:`BuildingOpening` an IfcOpeningElement voiding its wall through its whole thickness and
  the IfcDoor / IfcWindow filling it (a round window: the single-room writer's round void, ring lining
  and pane, :mod:`pcrecon.export.ifc_openings`; its area that of the circle);
* first-level IfcRelSpaceBoundary between each space and every wall (its face on the room's side,
  openings as inner boundaries), door, window, floor slab and the slab or roof above it: a door
  between two rooms is thus related to both spaces.

``Pcrecon_Evidence`` is vendor-prefixed on purpose: ``Pset_`` is reserved for buildingSMART's
standard sets (rule PSE001 fails on unknown ``Pset_`` names).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from pcrecon.building.model import OUTSIDE, Building
from pcrecon.errors import IfcError
from pcrecon.export.building_layout import axis_frame, opening_span, wall_bodies
from pcrecon.export.ifc import _NOT_SURVEYED, _STYLES, ANGLE_SECTOR, GUID_TOLERANCE, _Writer
from pcrecon.export.ifc import _inside, storey_name
from pcrecon.export.ifc_building_roofs import BuildingRoofsMixin
from pcrecon.export.ifc_kernel import direction_label, end_labels, frame_angle, rank_labels, rounded
from pcrecon.export.ifc_openings import opening_area
from pcrecon.geometry.circles import circle_polygon
from pcrecon.geometry.polygons import counter_clockwise, polygon_area

#: name of pcrecon's evidence property set (vendor prefix: ``Pset_`` is buildingSMART's)
EVIDENCE = "Pcrecon_Evidence"
#: metres: a boundary or opening narrower than this is not written (a rounding sliver)
MIN_SIZE = 1e-3
_UP = np.array([0.0, 0.0, 1.0])
#: presentation layer of opening bodies (the single-room writer's)
_OPENING_LAYER = _STYLES["opening"][3]


class _BuildingWriter(BuildingRoofsMixin, _Writer):
    """The single-room writer's project, georeference and presentation steps, with the building's
    own spatial tree, spaces, walls, openings, slabs and boundaries."""

    def __init__(self, building: Building, schema: str, opts: dict):  # noqa: D107 - see the class
        self.model = building
        self.b = building
        self.schema = schema
        self.o = opts
        self.v2x3 = schema == "IFC2X3"
        self._dirs: dict = {}
        self.fillers: dict = {}
        self.offset = np.asarray(building.offset, float)
        base = min((s.elevation for s in building.storeys), default=0.0)
        self.start(self._points(), base, sum(r.area for r in building.rooms))
        # what the shared joinery properties read (the nominal lining is as deep as the thickest wall)
        self.layout = SimpleNamespace(walls=building.walls)
        for w in building.walls:
            self.wall_frame(w)  # refuses degenerate walls before they are joined
        self.bodies = wall_bodies(building.walls)
        self.walls_by_id = {w.id: w for w in building.walls}

    def _points(self) -> np.ndarray:
        b = self.b
        pts = [np.zeros((0, 3))]
        for r in b.rooms:
            fp = np.asarray(r.footprint, float)
            pts += [np.c_[fp, np.full(len(fp), r.floor)], np.c_[fp, np.full(len(fp), r.ceiling)]]
        for w in b.walls:
            ax = np.asarray(w.axis, float)
            pts += [np.c_[ax, np.full(2, w.bottom)], np.c_[ax, np.full(2, w.top)]]
        for s in b.slabs:
            fp = np.asarray(s.footprint, float)
            pts += [np.c_[fp, np.full(len(fp), s.bottom)], np.c_[fp, np.full(len(fp), s.top)]]
        allp = np.concatenate(pts)
        if not len(allp):
            raise IfcError("the building has no rooms, walls or slabs; nothing to export")
        return allp

    # ---- frames and keys ------------------------------------------------------------------------
    def z_of(self, k) -> float:
        """Storey k's elevation in the file (on the datum)."""
        return float(self.b.storeys[k].elevation - self.shift[2])

    def rel(self, p, k) -> np.ndarray:
        """Local-frame point(s) (x, y[, z]) -> storey k's coordinates."""
        p = np.asarray(p, float)
        if p.shape[-1] == 2:
            return p - self.shift[:2]
        return p - self.shift - np.array([0.0, 0.0, self.z_of(k)])

    def gkey(self, p) -> str:
        p = np.asarray(p, float).reshape(-1)
        return rounded(p + self.offset[: len(p)], GUID_TOLERANCE)

    # ---- keys: ordinals among similar elements by position (see _Writer.wall_keys_of) ------------
    def frame(self):
        """(theta0, u, t): the building's plan orientation and its two unit axes."""
        if not hasattr(self, "_frame"):
            th = frame_angle([(math.cos(w.angle), math.sin(w.angle), 0.0) for w in self.b.walls])
            self._frame = (th, np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)]))
        return self._frame

    def ranked(self, groups: dict, prefix) -> dict:
        """{item: key} for ``groups`` {group key: [(item, coords)]}: ``prefix(group)|ordinal``."""
        keys = {}
        for g, items in sorted(groups.items(), key=lambda kv: str(kv[0])):
            for (item, _), r in zip(items, rank_labels([c for _, c in items], GUID_TOLERANCE)):
                keys[item] = self.k.unique(f"{prefix(g)}|{r}")
        return keys

    def wall_keys_of(self) -> dict:
        """{wall id: key}: storey, axis direction in the building frame (a wall's axis has no
        side: d0/d1, or a 10-degree sector mod 180), ordinal by offset across its axis, then along it."""
        th, u, t = self.frame()
        groups: dict = {}
        for w in self.b.walls:
            a, d, n, L = self.wall_frame(w)
            lab = direction_label((math.cos(w.angle), math.sin(w.angle)), th, ANGLE_SECTOR)
            lab = f"d{int(lab[1:]) % 2}" if lab[0] == "d" else f"o{int(lab[1:]) % int(180 / ANGLE_SECTOR)}"
            mid = a + 0.5 * L * d
            across, along = (t, u) if lab == "d0" else (u, t)
            groups.setdefault((w.storey, lab), []).append((w.id, (float(mid @ across), float(mid @ along))))
        return self.ranked(groups, lambda g: f"wall|s{g[0]}|{g[1]}")

    # ---- spatial structure ------------------------------------------------------------------------
    def spatial(self):
        self.site_and_building()
        self.storeys = []
        for s in self.b.storeys:
            self.storeys.append(self.new_storey(s.index, s.index, self.z_of(s.index)))

    def spaces(self):
        self.space_entities = {}
        _, u, t = self.frame()
        groups: dict = {}
        for i, r in enumerate(self.b.rooms):
            c = np.asarray(r.footprint, float).mean(0)
            groups.setdefault(r.storey, []).append((i, (float(c @ u), float(c @ t))))
        keys = self.ranked(groups, lambda k: f"space|s{k}")
        for i, r in enumerate(self.b.rooms):
            key = keys[i]
            sp = self.new_space(key, r.name,
                                f"Room {r.name}" + (" (partially observed)" if r.observed == "partial" else ""))
            st = self.storeys[r.storey]
            self.aggregate([sp], st)
            self.place(sp, st.ObjectPlacement)
            sp.Representation = self.shape([self.present("space", self._space_body(r)),
                                            self.footprint([self.rel(counter_clockwise(r.footprint), r.storey)])])
            perim = float(np.linalg.norm(np.diff(np.vstack([r.footprint, r.footprint[:1]]), axis=0), axis=1).sum())
            self.qto(sp, "Qto_SpaceBaseQuantities", {"Height": r.height, "NetFloorArea": r.area,
                                                      "GrossFloorArea": r.area, "GrossPerimeter": perim,
                                                      "NetVolume": r.volume, "GrossVolume": r.volume})
            props = {"Reference": r.name}
            if not self.v2x3:
                props["IsExternal"] = False
            self.pset(sp, "Pset_SpaceCommon", props)
            self.pset(sp, EVIDENCE, {"ObservedFully": r.observed == "full", "Observed": r.observed,
                                     "Stations": int(len(np.asarray(r.stations).reshape(-1, 3))),
                                     "Reconstructed": r.model is not None})
            self.space_entities[r.id] = sp

    def _space_body(self, r):
        """The room's reconstructed solid (storey coordinates), else its footprint floor to ceiling."""
        if r.model is not None and len(r.model.solid.faces):
            verts = self.rel(np.asarray(r.model.solid.vertices, float), r.storey)
            return self.mesh([self._c(v) for v in verts], np.asarray(r.model.solid.faces, np.int64))
        z0 = r.floor - self.b.storeys[r.storey].elevation
        prof = self.profile(self.rel(counter_clockwise(r.footprint), r.storey))
        return self.body([self.extrude(prof, r.height, self.axis3((0.0, 0.0, z0)))])

    # ---- walls ----------------------------------------------------------------------------------
    def wall_frame(self, w):
        """(start (2,), unit direction (2,), left normal (2,), length) of a wall's axis."""
        a, b = np.asarray(w.axis, float)
        L = float(np.linalg.norm(b - a))
        if not (np.isfinite(L) and L > MIN_SIZE) or not (w.thickness > 0 and w.top > w.bottom):
            raise IfcError(f"wall {w.id}: degenerate (length {L:.4f} m, thickness {w.thickness!r} m, "
                           f"{w.bottom!r}..{w.top!r} m); the reconstruction result is corrupt")
        return axis_frame(w)

    def _wall_types(self):
        """One wall type with its one-layer set per thickness (mm), as the single-room writer."""
        mat = self.material(_NOT_SURVEYED, "unknown")
        return {th: self.wall_type(th, mat) for th in sorted({round(w.thickness, 6) for w in self.b.walls},
                                                              reverse=True)}

    def walls(self):
        cls = "IfcWallStandardCase" if self.v2x3 else "IfcWall"
        self.wall_entities = {}
        if not self.b.walls:
            return
        types = self._wall_types()
        by_storey, by_type = {}, {}
        self.wall_keys = keys = self.wall_keys_of()
        for w in self.b.walls:
            key = keys[w.id]
            e = self.root(cls, key, name=f"Wall {w.id}")
            e.Description = "exterior wall" if OUTSIDE in w.rooms else "partition"
            self.wall_entities[w.id] = e
            by_storey.setdefault(w.storey, []).append(e)
            by_type.setdefault(round(w.thickness, 6), []).append(e)
            self._wall_geometry(w, e)
            self._wall_properties(w, e, types[round(w.thickness, 6)][0])
        # the layer is centred on the axis: it starts half the thickness to the axis' right
        self.type_walls(by_storey, by_type, types, lambda th: -0.5 * th)
        self._wall_connections()

    def _wall_geometry(self, w, e):
        a, d, n, L = self.wall_frame(w)
        k = w.storey
        z0 = w.bottom - self.b.storeys[k].elevation
        self.place(e, self.storeys[k].ObjectPlacement, (*self.rel(a, k), z0), (0.0, 0.0, 1.0), (d[0], d[1], 0.0))
        outline = self.bodies[w.id].outline
        prof = self.f.createIfcArbitraryClosedProfileDef("AREA", None, self.curve2d(outline, closed=True))
        body = self.present("wall", self.sloped_wall_body(w, self.body([self.extrude(prof, w.top - w.bottom)])))
        e.Representation = self.shape([self.wall_axis(L), body])

    def _wall_properties(self, w, e, wtype):
        L, T, H = w.length, w.thickness, w.top - w.bottom
        foot = self.bodies[w.id].area
        ops = [o for o in self.b.openings if o.wall == w.id]
        side = sum(_area(o, o.width, o.height) for o in ops)
        door_foot = sum(o.width * T for o in ops if o.sill <= w.bottom + MIN_SIZE)
        self.qto(e, "Qto_WallBaseQuantities", {
            "Length": L, "Width": T, "Height": H, "GrossFootprintArea": foot, "NetFootprintArea": foot - door_foot,
            "GrossSideArea": L * H, "NetSideArea": L * H - side, "GrossVolume": foot * H,
            "NetVolume": foot * H - side * T, **self.sloped_wall_quantities(w, side)})
        # IsExternal not stated (as the single-room writer, ifc/pcrecon.ids): "outside" is only where no
        # room was scanned; the evidence set says which sides are rooms
        self.pset(e, "Pset_WallCommon", {"Reference": wtype.Name, "Status": "EXISTING"})
        # measured on this wall: its two faces or its reveals ("partitions": the storey's median, inferred)
        self.pset(e, EVIDENCE, {"ThicknessFromScan": w.thickness_source in ("two faces", "reveals"),
                                "ThicknessSource": w.thickness_source,
                                "Thickness": self.f.createIfcPositiveLengthMeasure(float(w.thickness)),
                                "Sides": " | ".join(self._room_name(r) for r in w.rooms)})

    def _room_name(self, rid) -> str:
        return "outside" if rid == OUTSIDE else next((r.name for r in self.b.rooms if r.id == rid), str(rid))

    def _wall_connections(self):
        """IfcRelConnectsPathElements once per pair of joined walls (the lower id relating)."""
        kinds = {"start": "ATSTART", "end": "ATEND", "path": "ATPATH"}
        done = set()
        for w in self.b.walls:
            for other, mine, theirs in self.bodies[w.id].joins:
                pair = (min(w.id, other), max(w.id, other))
                if pair in done or other not in self.wall_entities:
                    continue
                done.add(pair)
                a, b = self.wall_entities[w.id], self.wall_entities[other]
                ka, kb = kinds[mine], kinds[theirs]
                if w.id > other and theirs != "path":
                    a, b, ka, kb = b, a, kb, ka
                self.root("IfcRelConnectsPathElements", f"connects|{self.k.key(a)}|{self.k.key(b)}",
                          Description="wall junction", RelatingElement=a, RelatedElement=b, RelatingPriorities=[],
                          RelatedPriorities=[], RelatingConnectionType=ka, RelatedConnectionType=kb)

    # ---- openings -------------------------------------------------------------------------------
    def opening_rect(self, o):
        """(u0, u1, z0, z1) of an opening in its wall's frame, clipped to the wall."""
        w = self.walls_by_id.get(o.wall)
        if w is None:
            raise IfcError(f"{o.kind} {o.id} is in wall {o.wall}, which is not in the building's walls")
        self.wall_frame(w)  # checked
        u0, u1 = opening_span(w, o)
        z0, z1 = max(o.sill - w.bottom, 0.0), min(o.sill + o.height - w.bottom, w.top - w.bottom)
        if u1 - u0 < MIN_SIZE or z1 - z0 < MIN_SIZE:
            raise IfcError(f"{o.kind} {o.id} does not lie in wall {o.wall} ({u0:.3f}..{u1:.3f} m along it, "
                           f"{z0:.3f}..{z1:.3f} m up)")
        return u0, u1, z0, z1

    def _opening_element(self, okey, name, host):
        """An IfcOpeningElement named ``name`` voiding ``host`` (a wall or a slab)."""
        op = self.root("IfcOpeningElement", f"opening|{okey}", name=name)
        if self.v2x3:
            op.ObjectType = "Opening"
        else:
            op.PredefinedType = "OPENING"
        self.root("IfcRelVoidsElement", f"voids|{okey}", RelatingBuildingElement=host, RelatedOpeningElement=op)
        return op

    def openings(self):
        margin = float(self.o["opening_margin"])
        types = self._opening_types()
        mats = {"door": ("Door (material not surveyed)", "wood"), "window": ("Window (material not surveyed)", "glass")}
        by_kind = {"door": [], "window": []}
        counters = {"door": 0, "window": 0}
        # a door or window: its wall and its ordinal among the doors (windows) of that wall from
        # the wall's end it is nearer to (then by sill height; see _Writer.openings)
        on_wall: dict = {}
        for i, o in enumerate(self.b.openings):
            u0, u1, z0, z1 = self.opening_rect(o)
            on_wall.setdefault((o.wall, o.kind), []).append((i, (0.5 * (u0 + u1), z0)))
        ordinal = {}
        for (wid, _), items in on_wall.items():
            ordinal.update(zip([i for i, _ in items], end_labels([c for _, c in items],
                                                                 self.walls_by_id[wid].length, GUID_TOLERANCE)))
        for i, o in enumerate(self.b.openings):
            w = self.walls_by_id.get(o.wall)
            u0, u1, z0, z1 = self.opening_rect(o)
            wall, t = self.wall_entities[w.id], float(w.thickness)
            counters[o.kind] += 1
            label = f"{o.kind.capitalize()} {counters[o.kind]}"
            okey = self.k.unique(f"{o.kind}|{self.wall_keys[w.id]}|{ordinal[i]}")
            op = self._opening_element(okey, f"Opening for {label}", wall)
            # the opening's frame: bottom-left on the wall's right face, y through the wall (as the
            # single-room writer's, whose fillings and voids it reuses)
            self.place(op, wall.ObjectPlacement, (u0, -0.5 * t, z0))
            op.Representation = self.shape([self.void(u0, u1, z0, z1, w.length, w.top - w.bottom, t, margin,
                                                      _round(o))])
            ww, hh = u1 - u0, z1 - z0
            if not self.v2x3:
                area = _area(o, ww, hh)
                self.qto(op, "Qto_OpeningElementBaseQuantities", {"Width": ww, "Height": hh, "Depth": t,
                                                                  "Area": area, "Volume": area * t})
            el = self._filler(o, op, label, okey, ww, hh, t, types)
            by_kind[o.kind].append(el)
        for (kind, _), (ty, els) in sorted(types.items()):
            if els:
                self.assign_type(els, ty)
        for kind, els in by_kind.items():
            if els:
                self.associate_material(els, self.material(*mats[kind]), f"{kind}s")

    def _filler(self, o, op, label, okey, w, h, t, types):
        el = self.filler(o.kind, okey, label, w, h)
        el.Description = " - ".join(self._room_name(r) for r in o.rooms)
        self.root("IfcRelFillsElement", f"fills|{okey}", RelatingOpeningElement=op, RelatedBuildingElement=el)
        self.fillers[o.id] = el
        self.contain([el], self.storeys[self.walls_by_id[o.wall].storey])
        self.filler_body(el, o.kind, op, w, h, t, _round(o))
        ty, els = types[(o.kind, getattr(o, "operation", None) or "NOTDEFINED")]
        self.pset(el, "Pset_DoorCommon" if o.kind == "door" else "Pset_WindowCommon",
                  {"Reference": ty.Name, "Status": "EXISTING"})
        evidence = {"Rooms": el.Description}
        if o.depth is not None:
            evidence["RevealDepth"] = self.f.createIfcPositiveLengthMeasure(float(o.depth))
        self.pset(el, EVIDENCE, evidence)
        els.append(el)
        return el

    # ---- slabs ----------------------------------------------------------------------------------
    def slabs(self):
        self.slab_entities = {}
        by_storey = {}
        _, u, t = self.frame()
        groups: dict = {}
        for i, s in enumerate(self.b.slabs):
            c = counter_clockwise(s.footprint).mean(0)
            groups.setdefault((s.kind, s.storey), []).append((i, (float(s.top), float(c @ u), float(c @ t))))
        keys = self.ranked(groups, lambda g: f"{g[0]}|s{g[1]}")
        for i, s in enumerate(self.b.slabs):
            k = s.storey
            fp = counter_clockwise(s.footprint)
            key = keys[i]
            name = "Roof" if s.kind == "roof" else f"Floor {storey_name(k)}"
            sl = self.root("IfcSlab", key, name=name)
            sl.PredefinedType = "ROOF" if s.kind == "roof" else "FLOOR"
            self.place(sl, self.storeys[k].ObjectPlacement)
            if not (s.top > s.bottom):
                raise IfcError(f"slab {s.id}: top {s.top!r} is not above its bottom {s.bottom!r}")
            z0 = s.bottom - self.b.storeys[k].elevation
            prof = self.profile(self.rel(fp, k))
            sl.Representation = self.shape([self.present("slab", self.body(
                [self.extrude(prof, s.thickness, self.axis3((0.0, 0.0, z0)))]))])
            area = abs(polygon_area(fp))
            perim = float(np.linalg.norm(np.diff(np.vstack([fp, fp[:1]]), axis=0), axis=1).sum())
            th = s.thickness
            self.slab_quantities(sl, area, perim, th)
            self.pset(sl, "Pset_SlabCommon", {"Reference": f"as-built {s.kind}", "Status": "EXISTING"})
            self.pset(sl, EVIDENCE, {"ThicknessFromScan": bool(s.thickness_from_scan),
                                     "Thickness": self.f.createIfcPositiveLengthMeasure(float(th))})
            self.slab_entities[s.id] = sl
            by_storey.setdefault(k, []).append(sl)
            for n, h in enumerate(getattr(s, "holes", ())):
                self._slab_hole(s, sl, n, counter_clockwise(h), z0)
        for k, els in sorted(by_storey.items()):
            self.contain(els, self.storeys[k])
        if self.b.slabs:
            self.associate_material(list(self.slab_entities.values()),
                                    self.material("Slab (material not surveyed)", "concrete"), "slabs")

    def _slab_hole(self, s, sl, n, hole, z0):
        """An IfcOpeningElement voiding slab ``sl`` through its thickness at ``hole`` (a stair well)."""
        margin = float(self.o["opening_margin"])
        okey = self.k.unique(f"slabhole|{self.k.key(sl)}|{self.gkey(hole.mean(0))}")
        op = self._opening_element(okey, f"Stair well {n + 1} in {sl.Name}", sl)
        self.place(op, sl.ObjectPlacement)
        rep = self.body([self.extrude(self.profile(self.rel(hole, s.storey)), s.thickness + 2 * margin,
                                      self.axis3((0.0, 0.0, z0 - margin)))])
        self.k.layer(_OPENING_LAYER, rep)
        op.Representation = self.shape([rep])
        area = abs(polygon_area(hole))
        if not self.v2x3:
            self.qto(op, "Qto_OpeningElementBaseQuantities", {"Depth": s.thickness, "Area": area,
                                                              "Volume": area * s.thickness})

    # ---- stairs ---------------------------------------------------------------------------------
    def stairs(self):
        """IfcStair (contained in its lower storey) aggregating one IfcStairFlight per :class:`Stair`:
        its steps as a solid (sawtooth section swept across the width), riser count and height,
        going (IFC4: Pset_StairFlightCommon, the attributes being deprecated; IFC2X3: the attributes)."""
        for st in getattr(self.b, "stairs", ()):
            k = st.storey_from
            a, e = np.asarray(st.start, float), np.asarray(st.end, float)
            L = float(np.linalg.norm(e - a))
            if st.risers < 2 or not (L > MIN_SIZE and st.width > MIN_SIZE and st.riser > MIN_SIZE):
                raise IfcError(f"stair {st.id}: degenerate ({st.risers} risers, run {L:.3f} m, width {st.width!r} m)")
            key = self.k.unique(f"stair|s{k}|{self.gkey(a)}")
            stair = self.root("IfcStair", key, name=f"Stair {st.id + 1}")
            stair.Description = f"storey {storey_name(st.storey_from)} to {storey_name(st.storey_to)}"
            if self.v2x3:
                stair.ShapeType = "STRAIGHT_RUN_STAIR"
            else:
                stair.PredefinedType = "STRAIGHT_RUN_STAIR"
            self.contain([stair], self.storeys[k])
            self.place(stair, self.storeys[k].ObjectPlacement)
            fe = self.root("IfcStairFlight", f"flight|{key}|0", name=f"Flight {st.id + 1}")
            props = {"NumberOfRiser": int(st.risers), "NumberOfTreads": int(st.risers - 1),
                     "RiserHeight": float(st.riser), "TreadLength": float(st.going)}
            if self.v2x3:
                for name, v in props.items():
                    setattr(fe, name, v)
            else:
                fe.PredefinedType = "STRAIGHT"
                self.pset(fe, "Pset_StairFlightCommon", {**props, "Status": "EXISTING"})
            d = (e - a) / L
            z0 = st.bottom - self.b.storeys[k].elevation
            self.place(fe, stair.ObjectPlacement, (*self.rel(a, k), z0), (0.0, 0.0, 1.0), (d[0], d[1], 0.0))
            g, r, n = float(st.going), float(st.riser), int(st.risers)
            prof = [(0.0, 0.0)]
            for i in range(1, n):  # tread i at height i * r, from riser i to riser i + 1
                prof += [((i - 1) * g, i * r), (i * g, i * r)]
            prof.append(((n - 1) * g, 0.0))
            # profile in the flight's vertical plane (x along the walking line, y up), swept across its width
            pos = self.axis3((0.0, 0.5 * st.width, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
            body = self.body([self.extrude(self.profile(prof), float(st.width), pos)])
            fe.Representation = self.shape([self.present("stair", body)])
            self.pset(fe, EVIDENCE, {"TreadsSeen": int(st.treads_seen),
                                     "Rise": self.f.createIfcPositiveLengthMeasure(float(st.rise)),
                                     "Width": self.f.createIfcPositiveLengthMeasure(float(st.width))})
            self.aggregate([fe], stair)

    # ---- space boundaries -------------------------------------------------------------------------
    def _boundary(self, space, element, origin, z, x, outer, inners, what):
        f = self.f
        plane = f.createIfcPlane(self.axis3(origin, z, x))
        surf = f.createIfcCurveBoundedPlane(plane, self.polyline(outer), [self.polyline(h) for h in inners])
        key = self.k.unique(f"boundary|{self.k.key(space)}|{self.k.key(element)}|{what}")
        self.root("IfcRelSpaceBoundary", key, Name="1stLevel", Description=what, RelatingSpace=space,
                  RelatedBuildingElement=element, ConnectionGeometry=f.createIfcConnectionSurfaceGeometry(surf, None),
                  PhysicalOrVirtualBoundary="PHYSICAL",
                  InternalOrExternalBoundary="EXTERNAL" if what.startswith("exterior") else "INTERNAL")

    def space_boundaries(self):
        """First-level boundaries of every space: its wall faces (openings as inner boundaries, filled by
        their door or window), its floor slab and the slab or roof above.  Surfaces in the storey's
        coordinates, normals away from the space."""
        for r in self.b.rooms:
            sp = self.space_entities[r.id]
            for w in self.b.walls:
                for side, rid in zip((1.0, -1.0), w.rooms):
                    if rid == r.id:
                        self._wall_boundary(r, sp, w, side)
            below, above = self._slabs_of(r)
            if self.room_slopes(r.id):  # (under sloped ceilings: its slope faces, on its roof slabs)
                above = None
                self.slope_faces(r, sp)
            for slab, z, down in ((below, r.floor, True), (above, r.ceiling, False)):
                if slab is None:
                    continue
                sign = -1.0 if down else 1.0
                fp = self.rel(counter_clockwise(r.footprint), r.storey)
                pts = [(float(p[0]), sign * float(p[1])) for p in (fp if not down else fp[::-1])]
                origin = (0.0, 0.0, z - self.b.storeys[r.storey].elevation)
                self._boundary(sp, self.slab_entities[slab.id], origin, (0.0, 0.0, sign), (1.0, 0.0, 0.0), pts, (),
                               "floor" if down else "ceiling")

    def _slabs_of(self, r):
        """(floor slab, slab or roof above) of room r: of its storey / the next, containing its centre."""
        c = np.asarray(r.footprint, float).mean(0)

        def inside(s):
            return _inside(c, s.footprint)

        floors = [s for s in self.b.slabs if s.kind == "floor" and s.storey == r.storey and inside(s)]
        above = [s for s in self.b.slabs if inside(s) and ((s.kind == "floor" and s.storey == r.storey + 1)
                                                           or (s.kind == "roof" and s.storey == r.storey))]
        if above and r.ceiling > max(s.top for s in above):
            # a stair space reaching through the slab above (its well): the slab or roof over its ceiling
            over = [s for s in self.b.slabs if inside(s) and s.bottom >= r.ceiling - 0.5 * s.thickness]
            above = over or above
        return (floors[0] if floors else None), (min(above, key=lambda s: s.bottom) if above else None)

    def _wall_boundary(self, r, sp, w, side):
        """The face of wall w on room r's side (side +1: left of the axis) with its openings."""
        a, d, n, L = self.wall_frame(w)
        h = 0.5 * w.thickness
        ol = self.bodies[w.id].outline
        on = ol[np.abs(ol[:, 1] - side * h) < 1e-6, 0]
        umin, umax = (float(on.min()), float(on.max())) if len(on) >= 2 else (0.0, L)
        zb, zt = max(w.bottom, r.floor), min(w.top, r.ceiling)
        if umax - umin < MIN_SIZE or zt - zb < MIN_SIZE:
            return
        away = -side * n  # from the room into the wall
        x = -side * d  # plane x: cross(away, up)
        start = a + side * n * h + (umax if side > 0 else umin) * d
        origin = self.rel(np.r_[start, zb], r.storey)
        length, height = umax - umin, zt - zb
        holes, fills = [], []
        for o in self.b.openings:
            if o.wall != w.id:
                continue
            u0, u1, z0, z1 = self.opening_rect(o)
            s0, s1 = sorted(((umax - u) if side > 0 else (u - umin)) for u in (u0, u1))
            s0, s1 = max(s0, 0.0), min(s1, length)
            v0, v1 = max(z0 + w.bottom - zb, 0.0), min(z1 + w.bottom - zb, height)
            if s1 - s0 > MIN_SIZE and v1 - v0 > MIN_SIZE:
                rect = [(s0, -v0), (s0, -v1), (s1, -v1), (s1, -v0)]
                if _round(o) and abs((s1 - s0) - (v1 - v0)) < MIN_SIZE:  # (the circle in its square, if uncut)
                    rect = circle_polygon(0.5 * (s0 + s1), -0.5 * (v0 + v1), 0.5 * (s1 - s0))
                holes.append(rect)
                fills.append((self.fillers.get(o.id), rect[::-1], o))
        what = "exterior wall face" if OUTSIDE in w.rooms else "wall face"
        z3, x3 = (float(away[0]), float(away[1]), 0.0), (float(x[0]), float(x[1]), 0.0)
        outer = self.face_under_slopes(r, start, x, zb, length, height)
        if outer is None:
            outer = [(0.0, 0.0), (length, 0.0), (length, -height), (0.0, -height)]
        elif len(outer) < 3:
            return
        self._boundary(sp, self.wall_entities[w.id], origin, z3, x3, outer, holes, what)
        for filler, rect, o in fills:
            if filler is not None:
                kind = "exterior opening" if OUTSIDE in o.rooms else "opening"
                self._boundary(sp, filler, origin, z3, x3, rect, (), kind)


def _round(o) -> bool:
    """Whether building opening ``o`` is a round window (drawn as the circle inscribed in its square)."""
    return getattr(o, "shape", "rectangle") == "round"


def _area(o, w: float, h: float) -> float:
    """The area of opening ``o`` drawn ``w`` x ``h`` (a round window: its circle's)."""
    return opening_area(w * h, _round(o))


def build_ifc_building(building: Building, schema: str, opts: dict):
    """The IFC of ``building`` in memory (``opts``: the checked options of :func:`pcrecon.export.ifc.build_ifc`)."""
    w = _BuildingWriter(building, schema, opts)
    w.project()
    w.spatial()
    w.georeference()
    w.spaces()
    w.walls()
    w.openings()
    w.slabs()
    w.sloped_roofs()  # (rooms under sloped ceilings only)
    w.stairs()
    w.space_boundaries()
    return w.k.finish()
