"""The IfcSpace of the single-room IFC writer and its first-level space boundaries (IfcRelSpaceBoundary):
every face of the interior solid related to the wall, slab, stair flight or covering behind it,
openings as inner boundaries filled by their door or window.

:class:`SpacesMixin` is mixed into :class:`pcrecon.export.ifc._Writer`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.export.ifc_openings import opening_area
from pcrecon.export.ifc_plans import level_area
from pcrecon.geometry.polygons import polygon_area
from pcrecon.geometry.polygons import points_in_polygon


class SpacesMixin:
    """The space (the interior solid as its body, its quantities) and its boundaries."""

    def space(self):
        m = self.model
        verts = np.asarray(m.solid.vertices, float)
        faces = np.asarray(m.solid.faces, np.int64)
        n0 = self.storey_numbers[0] if self.storey_numbers else 0
        sp = self.new_space("space|0", self.o["space_name"] or f"{n0}.01", "Scanned interior")
        self.aggregate([sp], self.storeys[0])
        self.place(sp, self.storeys[0].ObjectPlacement)
        self.space_entity = sp
        if len(verts) and len(faces):
            rel = self.storey_rel(verts, 0)
            reps = [self.present("space", self.mesh([self._c(v) for v in rel], faces))]
            outlines = [self.storey_rel(np.asarray(p, float), 0) for lv in m.levels if lv.kind == "floor"
                        for p in lv.polygons if polygon_area(p) > 0]
            if outlines:
                reps.append(self.footprint(outlines))
            sp.Representation = self.shape(reps)
        floor_area = sum(level_area(lv) for lv in m.levels if lv.kind == "floor")
        height = float(np.ptp(verts[:, 2])) if len(verts) else 0.0
        vol = float(m.solid.volume) if len(faces) else 0.0
        wall_area = sum(w.width * w.height for w in m.wall_faces)
        open_area = sum(opening_area(o.width * o.height, self.is_round(k)) for k, o in enumerate(m.openings))
        ceiling_area = sum(level_area(lv) for lv in m.levels if lv.kind == "ceiling")
        if self.slopes:  # under sloped ceilings: the wall faces below them, the slopes part of the ceiling
            wall_area, ceiling_area = self.sloped_areas(ceiling_area)
        self.qto(sp, "Qto_SpaceBaseQuantities", {"Height": height, "NetFloorArea": floor_area,
                                                  "GrossFloorArea": floor_area, "GrossWallArea": wall_area,
                                                  "NetWallArea": wall_area - open_area,
                                                  "GrossCeilingArea": ceiling_area, "NetVolume": vol,
                                                  "GrossVolume": vol})
        props = {"Reference": "scanned"}
        if not self.v2x3:  # IFC2X3's Pset_SpaceCommon has no IsExternal
            props["IsExternal"] = False
        self.pset(sp, "Pset_SpaceCommon", props)

    def new_space(self, key, name, long_name):
        """An internal IfcSpace (an element of its storey)."""
        sp = self.root("IfcSpace", key, name=name)
        sp.LongName = long_name
        if self.v2x3:
            sp.InteriorOrExteriorSpace = "INTERNAL"
        else:
            sp.PredefinedType = "INTERNAL"
        sp.CompositionType = "ELEMENT"
        return sp

    def space_boundaries(self):
        """First-level space boundaries (IfcRelSpaceBoundary, PHYSICAL): every face of the interior
        solid related to the element behind it, openings as inner boundaries filled by their door or
        window.  Surfaces are IfcCurveBoundedPlane in the space's coordinates, normals pointing away
        from the space."""
        from pcrecon.export.ifc_layout import _face_frame

        f, m, lay = self.f, self.model, self.layout
        sp = self.space_entity
        step_level, soffit_level, ceiling_slab = lay.step_level or {}, lay.soffit_level or {}, lay.ceiling_slab or {}

        def boundary(element, origin, z, x, outer, inners=(), what="", where=""):
            plane = f.createIfcPlane(self.axis3(origin, z, x))
            surf = f.createIfcCurveBoundedPlane(plane, self.polyline(outer), [self.polyline(h) for h in inners])
            key = self.k.unique(f"boundary|{self.k.key(element)}|{what}|{where}")
            self.root("IfcRelSpaceBoundary", key, Name="1stLevel", Description=what, RelatingSpace=sp,
                      RelatedBuildingElement=element,
                      ConnectionGeometry=f.createIfcConnectionSurfaceGeometry(surf, None),
                      PhysicalOrVirtualBoundary="PHYSICAL", InternalOrExternalBoundary="NOTDEFINED")

        for face in m.wall_faces:
            start, xdir, ydir, length, zb, zt = _face_frame(face, 1e-3)
            contained_in = lay.contained_in or {}
            if face.id in self.wall_entities:
                element, what = self.wall_entities[face.id], "wall face"
            elif face.id in contained_in:  # a sliver of wall inside its neighbour's body
                element, what = self.wall_entities.get(contained_in[face.id]), "wall face"
            elif face.id in step_level:
                element, what = self.level_entity.get(step_level[face.id]), "step face"
            else:
                element, what = self.level_entity.get(soffit_level.get(face.id)), "soffit face"
            if element is None:
                continue
            h = zt - zb
            # plane frame: z = ydir (away from the room), x = xdir, so local y points down
            holes, fills = [], []
            a0 = self.wall_plans[face.id].start_adjust if face.id in self.wall_plans else 0.0
            for plan in lay.openings:
                for cut in plan.cuts if plan.arc is None else ():  # (see ifc_arc_openings)
                    if cut[0] != face.id:
                        continue
                    u0, u1 = max(cut[1] - a0, 0.0), min(cut[2] - a0, length)
                    v0, v1 = max(cut[3], 0.0), min(cut[4], h)
                    if u1 - u0 > 1e-6 and v1 - v0 > 1e-6:
                        rect = [(u0, -v0), (u0, -v1), (u1, -v1), (u1, -v0)]
                        holes.append(rect)
                        fills.append((self.fillers.get(plan.index), rect[::-1]))
            origin = self.storey_rel(start, 0)
            where = "face"  # (a second boundary of the element is told apart by its ordinal)
            outer = [(0.0, 0.0), (length, 0.0), (length, -h), (0.0, -h)]
            if self.slopes:  # (the face under the sloped ceilings)
                from pcrecon.export.ifc_roofs import clip_face

                outer = [(float(u), -float(v)) for u, v in clip_face(np.asarray(start, float), np.asarray(xdir, float),
                                                                      length, h, self.slopes)]
                if len(outer) < 3:
                    continue
            boundary(element, origin, ydir, xdir, outer, holes, what, where)
            for filler, rect in fills:
                if filler is not None:
                    boundary(filler, origin, ydir, xdir, rect, (), "opening", where)
        for idx, lv in enumerate(m.levels):
            element = self.level_entity.get(idx)
            if element is None and lv.kind == "ceiling":
                element = self.level_entity.get(ceiling_slab.get(idx))
            if element is None:
                continue
            down = lv.kind == "floor"
            origin = self.storey_rel(np.array([self.shift[0], self.shift[1], lv.elevation]), 0)
            outers, holes = [], []
            for p in lv.polygons:
                p = np.asarray(p, float)
                if len(p) >= 3:
                    (outers if polygon_area(p) > 0 else holes).append(p)
            for p in outers:
                inner = [hh for hh in holes if _inside(np.asarray(hh)[0, :2], p[:, :2])]
                # floor: plane normal down, local y = -Y; ceiling: normal up, local y = +Y
                sign = -1.0 if down else 1.0
                to2 = lambda q: [(float(a), sign * float(b)) for a, b in self.local(q)[:, :2]]
                boundary(element, origin, (0.0, 0.0, -1.0 if down else 1.0), (1.0, 0.0, 0.0), to2(p),
                         [to2(hh) for hh in inner], "floor" if down else "ceiling", "face")
        self.slope_boundaries(boundary)


def _inside(q, poly) -> bool:
    """Whether the XY point ``q`` lies in the polygon ``poly`` ((k, 2+) vertices, XY used): the shared
    containment test (:func:`pcrecon.geometry.polygons.points_in_polygon`); a point on the boundary
    counts as inside (a hole's first vertex on its outer's boundary still belongs to it)."""
    p = np.asarray(poly, float)[:, :2]
    return bool(points_in_polygon(np.asarray(q, float).reshape(-1)[:2], p)[0])
