"""Geometry helpers of the building IFC writer: points, placements, profiles, curves, bodies.

:class:`GeometryMixin` is mixed into :class:`pcrecon.export.ifc._Writer`; it needs ``self.f``
(the ifcopenshell file), ``self.v2x3``, ``self._dirs`` (a dict) and the representation contexts
``self.body_ctx``, ``self.axis_ctx`` and ``self.plan_ctx``.  Closed curves return to their first
point by reference (buildingSMART rule GEM111).
"""

from __future__ import annotations

from pcrecon.geometry.graphs import face_components


class GeometryMixin:
    @staticmethod
    def _c(v) -> tuple:
        return tuple(float(round(float(x), 9)) + 0.0 for x in v)

    def pt(self, v):
        return self.f.createIfcCartesianPoint(self._c(v))

    def dir(self, v):
        key = self._c(v)
        if key not in self._dirs:
            self._dirs[key] = self.f.createIfcDirection(key)
        return self._dirs[key]

    def axis3(self, loc=(0.0, 0.0, 0.0), z=(0.0, 0.0, 1.0), x=(1.0, 0.0, 0.0)):
        return self.f.createIfcAxis2Placement3D(self.pt(loc), self.dir(z), self.dir(x))

    def place(self, product, rel_to, loc=(0.0, 0.0, 0.0), z=(0.0, 0.0, 1.0), x=(1.0, 0.0, 0.0)):
        pl = self.f.createIfcLocalPlacement(rel_to, self.axis3(loc, z, x))
        product.ObjectPlacement = pl
        return pl

    def polyline(self, pts2d):
        """Closed polyline: the last point is the first one by reference (GEM111)."""
        pts = [self.f.createIfcCartesianPoint(self._c(p)) for p in pts2d]
        return self.f.createIfcPolyline(pts + [pts[0]])

    def profile(self, outer, holes=()):
        if holes:
            return self.f.createIfcArbitraryProfileDefWithVoids(
                "AREA", None, self.polyline(outer), [self.polyline(h) for h in holes])
        return self.f.createIfcArbitraryClosedProfileDef("AREA", None, self.polyline(outer))

    def rect(self, x0, y0, w, h):
        pos = self.f.createIfcAxis2Placement2D(self.f.createIfcCartesianPoint(self._c((x0 + w / 2, y0 + h / 2))),
                                               None)
        return self.f.createIfcRectangleProfileDef("AREA", None, pos, float(w), float(h))

    def extrude(self, profile, depth, position=None, direction=(0.0, 0.0, 1.0)):
        return self.f.createIfcExtrudedAreaSolid(profile, position or self.axis3(), self.dir(direction),
                                                 float(depth))

    def shape(self, reps):
        return self.f.createIfcProductDefinitionShape(None, None, reps)

    def body(self, items, kind="SweptSolid"):
        return self.f.createIfcShapeRepresentation(self.body_ctx, "Body", kind, list(items))

    def curve2d(self, pts2d, closed=False):
        """A 2D curve through ``pts2d``: IfcIndexedPolyCurve (IFC4) or IfcPolyline (IFC2X3);
        ``closed`` returns to the first point (by reference in a polyline, GEM111)."""
        f = self.f
        pts = [tuple(float(c) for c in p) for p in pts2d]
        if self.v2x3:
            ents = [f.createIfcCartesianPoint(p) for p in pts]
            return f.createIfcPolyline(ents + ents[:1] if closed else ents)
        if closed:
            pts = pts + pts[:1]
        return f.createIfcIndexedPolyCurve(f.createIfcCartesianPointList2D(pts), None, False)

    def mesh(self, verts, faces):
        """Triangle mesh body: IfcPolygonalFaceSet (IFC4) or IfcFacetedBrep (IFC2X3, one per
        connected component: a closed shell must be one component, buildingSMART rule BRP002)."""
        f = self.f
        if self.v2x3:
            pts = [f.createIfcCartesianPoint(v) for v in verts]
            items = []
            for comp in face_components(faces, len(verts)):
                shell = []
                for tri in comp:
                    loop = f.createIfcPolyLoop([pts[int(i)] for i in tri])
                    shell.append(f.createIfcFace([f.createIfcFaceOuterBound(loop, True)]))
                items.append(f.createIfcFacetedBrep(f.createIfcClosedShell(shell)))
            return self.body(items, "Brep")
        coords = f.createIfcCartesianPointList3D([tuple(v) for v in verts])
        polys = [f.createIfcIndexedPolygonalFace([int(i) + 1 for i in tri]) for tri in faces]
        return self.body([f.createIfcPolygonalFaceSet(coords, None, polys, None)], "Tessellation")

    def footprint(self, outlines):
        """FootPrint representation: the outlines as a 2D curve set (GEM002 wants one beside a Brep)."""
        curves = [self.curve2d([tuple(p[:2]) for p in o], closed=True) for o in outlines if len(o) >= 3]
        item = self.f.createIfcGeometricCurveSet(curves)
        return self.f.createIfcShapeRepresentation(self.plan_ctx, "FootPrint", "GeometricCurveSet", [item])

    def wall_axis(self, length):
        return self.f.createIfcShapeRepresentation(self.axis_ctx, "Axis", "Curve2D",
                                                   [self.curve2d([(0.0, 0.0), (length, 0.0)])])

    def arc_axis(self, centre, radius, points):
        """A curved wall's Axis (issue 19): the arc through ``points`` (start, middle, end; plan,
        placement frame) on the circle ``centre``, ``radius``.  IFC4: an IfcIndexedPolyCurve of one
        IfcArcIndex; IFC2X3: an IfcTrimmedCurve of an IfcCircle, trimmed by the two end points."""
        f = self.f
        pts = [tuple(float(c) for c in p) for p in points]
        if self.v2x3:
            circle = f.createIfcCircle(f.createIfcAxis2Placement2D(self.pt(centre), None), float(radius))
            (x0, y0), (x1, y1), (x2, y2) = pts
            ccw = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) > 0
            a, b = (pts[0], pts[2]) if ccw else (pts[2], pts[0])
            curve = f.createIfcTrimmedCurve(circle, [self.pt(a)], [self.pt(b)], True, "CARTESIAN")
        else:
            curve = f.createIfcIndexedPolyCurve(f.createIfcCartesianPointList2D(pts),
                                                [f.createIfcArcIndex((1, 2, 3))], False)
        return self.f.createIfcShapeRepresentation(self.axis_ctx, "Axis", "Curve2D", [curve])

    def wall_body(self, length, height, thickness, profile=None):
        """The wall's box: its plan rectangle (x along the wall, y away from the room) extruded up;
        ``profile``: its plan quadrilateral instead (mitred ends, :class:`~pcrecon.export.ifc_plans.WallPlan`)."""
        f = self.f
        pts = [(0.0, 0.0), (0.0, thickness), (length, thickness), (length, 0.0)] if profile is None else profile
        curve = self.curve2d([tuple(float(c) for c in p) for p in pts], closed=True)
        prof = f.createIfcArbitraryClosedProfileDef("AREA", None, curve)
        return self.body([f.createIfcExtrudedAreaSolid(prof, self.axis3(), self.dir((0.0, 0.0, 1.0)),
                                                       float(height))])
