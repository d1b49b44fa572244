"""Doors and windows of the single-room IFC writer: an IfcOpeningElement voiding its wall, filled by an
IfcDoor or IfcWindow of a type that says what the scan tells (the operation is not surveyed), with a
lining through the wall's depth and a leaf or pane in its middle.

:class:`OpeningsMixin` is mixed into :class:`pcrecon.export.ifc._Writer`.
"""

from __future__ import annotations

import math

import numpy as np

from pcrecon.export.ifc_kernel import end_labels
from pcrecon.export.ifc_keys import GUID_TOLERANCE
from pcrecon.export.ifc_styles import _STYLES
from pcrecon.geometry.circles import circle_polygon as _circle


#: the share of its square a round window's circle (inscribed in it) covers
ROUND_SHARE = math.pi / 4.0


def opening_area(rect_area: float, round_: bool) -> float:
    """The area of an opening whose drawn rectangle (a round window's: the square around its circle)
    covers ``rect_area`` of the wall: a round window's circle takes ``ROUND_SHARE`` of it.  Both IFC
    writers' opening, filling, wall and space quantities use it."""
    return ROUND_SHARE * rect_area if round_ else rect_area


class OpeningsMixin:
    """Opening types, openings, their voids and fillings."""

    def _opening_types(self):
        """One door / window type per operation the scan tells (today: none, so NOTDEFINED and a
        type that says the operation was not surveyed); the type dictates it (BLT001, BLT002)."""
        types = {}
        for o in self.model.openings:
            op = getattr(o, "operation", None)  # e.g. SINGLE_SWING_LEFT, when a reconstruction knows
            key = (o.kind, op or "NOTDEFINED")
            if key in types:
                continue
            what = "operation" if o.kind == "door" else "partitioning"
            label = f"As-built {o.kind}" + (f" ({op.lower().replace('_', ' ')})" if op else f" ({what} not surveyed)")
            if self.v2x3:
                ty = self.root("IfcDoorStyle" if o.kind == "door" else "IfcWindowStyle", f"{o.kind}type|{key[1]}",
                               name=label)
                ty.OperationType = key[1] if o.kind == "door" else "NOTDEFINED"
                ty.ConstructionType = "NOTDEFINED"
                ty.ParameterTakesPrecedence = False
                ty.Sizeable = False
            else:
                ty = self.root("IfcDoorType" if o.kind == "door" else "IfcWindowType", f"{o.kind}type|{key[1]}",
                               name=label)
                ty.PredefinedType = o.kind.upper()
                if o.kind == "door":
                    ty.OperationType = key[1]
                else:
                    ty.PartitioningType = "NOTDEFINED"
            ty.HasPropertySets = self._joinery_properties(o.kind, f"{o.kind}type|{key[1]}")
            types[key] = (ty, [])
        return types

    def _joinery_properties(self, kind, tkey):
        """Lining and panel properties of the nominal joinery the bodies draw (:meth:`_filling_items`:
        a 5 cm lining through the wall's depth (the nominal wall's), a 4 cm door leaf / 2 cm pane);
        operation and position are not surveyed."""
        depth = max((wp.thickness for wp in self.layout.walls), default=0.2)
        if kind == "door":
            lining = self.root("IfcDoorLiningProperties", f"lining|{tkey}", name="Lining (nominal)",
                               LiningDepth=float(depth), LiningThickness=0.05)
            panel = self.root("IfcDoorPanelProperties", f"panel|{tkey}", name="Panel (nominal)", PanelDepth=0.04,
                              PanelOperation="NOTDEFINED", PanelWidth=1.0, PanelPosition="NOTDEFINED")
        else:
            lining = self.root("IfcWindowLiningProperties", f"lining|{tkey}", name="Lining (nominal)",
                               LiningDepth=float(depth), LiningThickness=0.05)
            panel = self.root("IfcWindowPanelProperties", f"panel|{tkey}", name="Panel (nominal)",
                              OperationType="NOTDEFINED", PanelPosition="NOTDEFINED", FrameThickness=0.05)
        return [lining, panel]

    def openings(self):
        m = self.model
        margin = float(self.o["opening_margin"])
        types = self._opening_types()
        counters = {"door": 0, "window": 0}
        mats = {"door": ("Door (material not surveyed)", "wood"), "window": ("Window (material not surveyed)", "glass")}
        by_kind: dict[str, list] = {"door": [], "window": []}
        # key of a door or window: the wall it fills an opening of, and its ordinal among the
        # doors (windows) of that wall from the wall's end it is nearer to (then by sill height),
        # clustered at the survey's tolerance (no grid: see walls; :func:`end_labels`)
        on_wall: dict[tuple, list] = {}
        for plan in self.layout.openings:
            c = plan.cuts[0]
            on_wall.setdefault((plan.wall, plan.kind), []).append((plan.index, (0.5 * (c[1] + c[2]), c[3])))
        ordinal = {}
        for (fid, _), items in on_wall.items():
            length = self.wall_plans[fid].length if fid in self.wall_plans else 0.0
            ordinal.update(zip([i for i, _ in items], end_labels([p for _, p in items], length, GUID_TOLERANCE)))
        for plan in self.layout.openings:
            o = m.openings[plan.index]
            counters[o.kind] += 1
            label = f"{o.kind.capitalize()} {counters[o.kind]}"
            primary = None
            base = np.asarray(o.corners, float)
            okey = self.k.unique(f"{o.kind}|{self.wall_keys.get(plan.wall, plan.wall)}|{ordinal[plan.index]}")
            for part, (face_id, u0, u1, z0, z1, area) in enumerate(plan.cuts):
                wp, wall = self.wall_plans[face_id], self.wall_entities[face_id]
                w, h, t = u1 - u0, z1 - z0, wp.thickness
                name = f"Opening for {label}" + (f" (part {part + 1})" if part else "")
                op = self.root("IfcOpeningElement", f"opening|{okey}|{self.wall_keys[face_id]}", name=name)
                if not self.v2x3:
                    op.PredefinedType = "OPENING"
                else:
                    op.ObjectType = "Opening"
                self.root("IfcRelVoidsElement", f"voids|{self.k.key(op)}", RelatingBuildingElement=wall,
                          RelatedOpeningElement=op)
                if plan.arc is not None:  # (in a curved wall: on its chord, radial jambs)
                    from pcrecon.export.ifc_arc_openings import arc_void

                    rep = arc_void(self, op, wall, plan.arc, wp.height, margin)
                    self.k.layer(_STYLES["opening"][3], rep)
                    op.Representation = self.shape([rep])
                else:
                    self.place(op, wall.ObjectPlacement, (u0, 0.0, z0))
                    # the void: deeper than the wall on both sides, and past the wall's outline where the
                    # opening touches or crosses it, so that no face of the cut is coplanar with a wall face
                    op.Representation = self.shape([self.void(u0, u1, z0, z1, wp.length, wp.height, t, margin,
                                                              self.is_round(plan.index))])
                if not self.v2x3:
                    area = opening_area(area, self.is_round(plan.index))
                    self.qto(op, "Qto_OpeningElementBaseQuantities", {"Width": w, "Height": h, "Depth": t,
                                                                      "Area": area, "Volume": area * t})
                if primary is None:
                    primary = (op, wp, w, h, t)
            op, wp, w, h, t = primary
            el = self.filler(o.kind, okey, label, w, h)
            el.Description = f"in wall face {plan.wall}"
            self.root("IfcRelFillsElement", f"fills|{okey}", RelatingOpeningElement=op, RelatedBuildingElement=el)
            self.fillers[plan.index] = el
            k = self.layout.storey_of(float(base[:, 2].min()))
            self.contain([el], self.storeys[k])
            self.filler_body(el, o.kind, op, w, h, t, self.is_round(plan.index))
            ty, els = types[(o.kind, getattr(o, "operation", None) or "NOTDEFINED")]
            self.pset(el, "Pset_DoorCommon" if o.kind == "door" else "Pset_WindowCommon",
                      {"Reference": ty.Name, "Status": "EXISTING"})
            els.append(el)
            by_kind[o.kind].append(el)
        for kind, (ty, els) in sorted(types.items()):
            if els:
                self.assign_type(els, ty)
        for kind, els in by_kind.items():
            if els:  # (a material nothing uses would be an orphan resource, IFC106)
                self.associate_material(els, self.material(*mats[kind]), f"{kind}s")

    def is_round(self, index: int) -> bool:
        """Whether opening ``index`` of the model is a round window (its stats row says so:
        :mod:`pcrecon.manhattan.openings.round`); its rectangle is the square around the circle."""
        rows = (getattr(self.model, "stats", None) or {}).get("openings") or ()
        return index < len(rows) and isinstance(rows[index], dict) and rows[index].get("shape") == "round"

    def void(self, u0, u1, z0, z1, length, height, t, margin, round_=False):
        """Body of an opening element: the opening (u0..u1 along its wall of ``length``, z0..z1 up
        its ``height``) through the wall's thickness ``t``, in the opening's frame (origin u0, z0);
        ``round_``: the circle inscribed in that square (a round window, inside its wall)."""
        e0 = margin if u0 <= 1e-3 else 0.0
        e1 = margin if u1 >= length - 1e-3 else 0.0
        eb = margin if z0 <= 1e-3 else 0.0
        et = margin if z1 >= height - 1e-3 else 0.0
        if round_:
            prof = self.profile(_circle(0.5 * (u1 - u0), 0.5 * (z1 - z0), 0.5 * min(u1 - u0, z1 - z0)))
        else:
            prof = self.rect(-e0, -eb, u1 - u0 + e0 + e1, z1 - z0 + eb + et)
        # extrusion frame: X along the wall, extrusion along -Y (towards the room), profile Y up
        pos = self.axis3((0.0, t + margin, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
        rep = self.body([self.extrude(prof, t + 2 * margin, pos)])
        self.k.layer(_STYLES["opening"][3], rep)
        return rep

    def filler(self, kind, okey, label, w, h):
        """The IfcDoor / IfcWindow of an opening, sized."""
        el = self.root("IfcDoor" if kind == "door" else "IfcWindow", okey, name=label)
        el.OverallWidth = float(w)
        el.OverallHeight = float(h)
        if not self.v2x3:
            el.PredefinedType = kind.upper()
        return el

    def filler_body(self, el, kind, op, w, h, t, round_=False):
        """Place a door / window in its opening, with its nominal body and quantities."""
        self.place(el, op.ObjectPlacement)
        items = self._round_items(w, h, t) if round_ else self._filling_items(kind, w, h, t)
        el.Representation = self.shape([self.present(kind, self.body(items))])
        qname = "Qto_DoorBaseQuantities" if kind == "door" else "Qto_WindowBaseQuantities"
        self.qto(el, qname, {"Width": w, "Height": h, "Area": opening_area(w * h, round_)})

    def _filling_items(self, kind, w, h, t):
        """Door / window body in its own frame (origin bottom-left on the room face, x along the
        wall, y into it, z up): a lining through the wall's depth and a leaf / pane in its middle.
        The scan gives the opening, not the joinery, so these are plain nominal shapes."""
        fr = min(0.05, w / 4.0, h / 4.0)
        # profiles drawn in the wall plane (x along, y up), extruded from the far face back to the room
        through = self.axis3((0.0, t, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
        if kind == "door":  # U-shaped lining: jambs and head, open at the floor
            lining = self.profile([(0.0, 0.0), (fr, 0.0), (fr, h - fr), (w - fr, h - fr), (w - fr, 0.0), (w, 0.0),
                                   (w, h), (0.0, h)])
            leaf, x0, z0, z1 = min(0.04, 0.5 * t), fr, 0.0, h - fr
        else:  # ring lining around the pane
            lining = self.profile([(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)],
                                  [[(fr, fr), (fr, h - fr), (w - fr, h - fr), (w - fr, fr)]])
            leaf, x0, z0, z1 = min(0.02, 0.5 * t), fr, fr, h - fr
        panel = self.extrude(self.rect(x0, 0.5 * (t - leaf), w - 2 * x0, leaf), z1 - z0,
                             self.axis3((0.0, 0.0, z0)))
        return [self.extrude(lining, t, through), panel]

    def _round_items(self, w, h, t):
        """A round window's nominal body: a ring lining through the wall and a round pane in its middle."""
        r = 0.5 * min(w, h)
        fr = min(0.05, r / 4.0)
        c = (0.5 * w, 0.5 * h)
        lining = self.profile(_circle(*c, r), [_circle(*c, r - fr)[::-1]])
        leaf = min(0.02, 0.5 * t)
        through = self.axis3((0.0, t, 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
        pane = self.axis3((0.0, 0.5 * (t + leaf), 0.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))
        return [self.extrude(lining, t, through), self.extrude(self.profile(_circle(*c, r - fr)), leaf, pane)]
