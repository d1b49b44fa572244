"""Walls of the single-room IFC writer: an IfcWall per :class:`~pcrecon.export.ifc_plans.WallPlan`
(its type by thickness with a one-layer material set, AXIS2 POSITIVE: the layer grows away from the
room), and IfcRelConnectsPathElements ATEND / ATSTART between joined walls.

:class:`WallsMixin` is mixed into :class:`pcrecon.export.ifc._Writer`.
"""

from __future__ import annotations

from pcrecon.export.ifc_openings import opening_area
from pcrecon.export.ifc_plans import WallPlan
from pcrecon.export.ifc_styles import _NOT_SURVEYED


class WallsMixin:
    """Wall types, walls and their connections."""

    def wall_type(self, th, mat):
        """(IfcWallType, its one-layer IfcMaterialLayerSet) of the thickness ``th`` (metres)."""
        f = self.f
        mm = f"{th * 1000:.0f}"
        wtype = self.root("IfcWallType", self.k.unique(f"walltype|{mm}"), name=f"As-built wall {mm} mm")
        wtype.PredefinedType = "STANDARD" if self.v2x3 else "SOLIDWALL"
        lset = f.create_entity("IfcMaterialLayerSet", LayerSetName=wtype.Name)
        layer = f.create_entity("IfcMaterialLayer", Material=mat, LayerThickness=float(th))
        if not self.v2x3:
            layer.Name = "Core"
        lset.MaterialLayers = [layer]
        self.associate_material([wtype], lset, self.k.key(wtype))
        return wtype, lset

    def type_walls(self, by_storey, by_type, types, offset):
        """Walls contained in their storeys ({storey: walls}), typed and layered by thickness
        ({thickness: walls}, ``types`` {thickness: (type, layer set)}); ``offset(thickness)`` is the
        layer set's offset from the wall's axis."""
        for k, ws in sorted(by_storey.items()):
            self.contain(ws, self.storeys[k])
        for th, ws in sorted(by_type.items(), reverse=True):
            wtype, lset = types[th]
            self.assign_type(ws, wtype)
            usage = self.f.create_entity("IfcMaterialLayerSetUsage", ForLayerSet=lset, LayerSetDirection="AXIS2",
                                         DirectionSense="POSITIVE", OffsetFromReferenceLine=float(offset(th)))
            self.associate_material(ws, usage, f"walls|{th * 1000:.0f}")

    def walls(self):
        cls = "IfcWallStandardCase" if self.v2x3 else "IfcWall"
        self.wall_entities: dict[int, object] = {}
        self.wall_plans: dict[int, WallPlan] = {}
        self.wall_keys: dict[int, str] = {}
        if not self.layout.walls:
            return
        mat = self.material(_NOT_SURVEYED, "unknown")
        # one wall type (with its one-layer set) per thickness: the default one, and thinner
        # ones where a partition or column between two parts of the room is thinner
        types: dict[float, tuple] = {}
        for th in sorted({round(wp.thickness, 6) for wp in self.layout.walls}, reverse=True):
            types[th] = self.wall_type(th, mat)
        faces = {fc.id: fc for fc in self.model.wall_faces}
        by_storey: dict[int, list] = {}
        by_type: dict[float, list] = {}
        keys = self.wall_keys_of(self.layout.walls, faces)
        for wp in self.layout.walls:
            k = self.layout.storey_of(wp.origin[2])
            key = keys[wp.face_id]
            w = self.root(cls, key, name=f"Wall {wp.face_id}")
            w.Description = f"behind interior face {wp.face_id}"
            by_storey.setdefault(k, []).append(w)
            by_type.setdefault(round(wp.thickness, 6), []).append(w)
            self.wall_entities[wp.face_id] = w
            self.wall_plans[wp.face_id] = wp
            self.wall_keys[wp.face_id] = key
        # the layer grows away from the room: axis on the room face, positive direction
        self.type_walls(by_storey, by_type, types, lambda th: 0.0)
        for wp in self.layout.walls:
            w = self.wall_entities[wp.face_id]
            k = self.layout.storey_of(wp.origin[2])
            self.place(w, self.storeys[k].ObjectPlacement, self.storey_rel(wp.origin, k), (0.0, 0.0, 1.0),
                       wp.xdir)
            axis = self.wall_axis(float(wp.length)) if wp.arc is None else self.arc_axis(*wp.arc)
            body = self.wall_body(float(wp.length), float(wp.height), float(wp.thickness), wp.profile)
            body = self.present("wall", self.clipped_wall(body, wp) if self.slopes else body)
            w.Representation = self.shape([axis, body])
            cuts = [cu for op in self.layout.openings for cu in op.cuts if cu[0] == wp.face_id]
            side = sum(opening_area(cu[5], self.is_round(op.index))
                       for op in self.layout.openings for cu in op.cuts if cu[0] == wp.face_id)
            foot = sum((min(cu[2], wp.length) - max(cu[1], 0.0)) * wp.thickness for cu in cuts if cu[3] <= 1e-3)
            L, H, T, A = wp.length, wp.height, wp.thickness, wp.plan_area  # (A = L * T but for mitred ends)
            self.qto(w, "Qto_WallBaseQuantities", {
                "Length": L, "Width": T, "Height": H, "GrossFootprintArea": A, "NetFootprintArea": A - foot,
                "GrossSideArea": L * H, "NetSideArea": L * H - side,
                "GrossVolume": L * H * T if wp.profile is None else A * H,
                "NetVolume": (L * H - side) * T, **(self.wall_quantities(wp) if self.slopes else {})})
            # IsExternal, LoadBearing, ExtendToStructure: a scan from inside cannot tell, so not stated
            self.pset(w, "Pset_WallCommon", {"Reference": types[round(wp.thickness, 6)][0].Name,
                                             "Status": "EXISTING"})
        for j in self.layout.joins:
            a, b = self.wall_entities[j.end_face], self.wall_entities[j.start_face]
            self.root("IfcRelConnectsPathElements", f"connects|{self.k.key(a)}|{self.k.key(b)}",
                      Description=f"{j.kind} corner", RelatingElement=a, RelatedElement=b,
                      RelatingPriorities=[], RelatedPriorities=[], RelatingConnectionType="ATEND",
                      RelatedConnectionType="ATSTART")
