"""A room under sloped ceilings in the single-room IFC writer (issue 19): walls clipped under the
roof planes, a roof slab per slope, the space's boundaries on them.

The model (:mod:`pcrecon.manhattan.sloped_model`) keeps the box's wall faces, which reach a
virtual top above the ridge, and lists its slope planes in ``stats["slopes"]``.  Here

* each wall body is its extrusion clipped by every slope plane it reaches: an
  IfcBooleanClippingResult (DIFFERENCE) of the IfcExtrudedAreaSolid and an IfcHalfSpaceSolid on
  the plane, representation type "Clipping" -- what ArchiCAD and Revit write for a wall attached to
  a roof, and what IFC2X3 allows an IfcWallStandardCase; gable walls then reach the ridge, knee walls
  end at the slope; their quantities are the clipped body's;
* each slope is an IfcSlab of PredefinedType ROOF contained in the storey: the plane's part of the
  roof over the room and its walls (where that slope is the lowest), extruded along the plane's
  normal by the slab thickness, Pset_SlabCommon PitchAngle.  Not an IfcRoof container: ArchiCAD's own
  AC20-FZK-Haus writes its pitched roof as two such slabs ("Dach-1", "Dach-2"), Revit imports an
  IfcSlab ROOF into its Roofs category and Bonsai lists it as a roof slab; a container with no
  geometry of its own would add an element a coordinator's clash run cannot see;
* the space's boundaries on its walls are the clipped wall faces, and each slope face of the
  interior solid is a boundary related to its roof slab.

:class:`RoofsMixin` is mixed into :class:`pcrecon.export.ifc._Writer`; none of it runs for a
model without ``stats["slopes"]`` (a box room's file is unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.geometry.polygons import clip_half_plane, counter_clockwise, polygon_area

_UP = np.array([0.0, 0.0, 1.0])
#: m; a plane below a wall's highest corner by more than this cuts it (a clip that removes nothing is
#: not written)
CUT_MIN = 1e-4


def _planes(model) -> list:
    return [(np.asarray(s["normal"], float), float(s["offset"]), s) for s in (model.stats or {}).get("slopes") or ()]


def clip_face(origin, xdir, length, height, planes) -> np.ndarray:
    """The part of a vertical rectangle (``origin`` its bottom-left, ``xdir`` along it, ``length`` x
    ``height``) under every plane, as (k, 2) face coordinates (along, up)."""
    q = np.array([[0.0, 0.0], [length, 0.0], [length, height], [0.0, height]])
    for n, d, _ in planes:
        q = clip_half_plane(q, (float(n @ xdir), float(n[2])), d - float(n @ origin))
        if len(q) < 3:
            return np.zeros((0, 2))
    return q


class RoofsMixin:
    """Clipped walls, roof slabs and the space's boundaries under them."""

    @property
    def slopes(self) -> list:
        if not hasattr(self, "_slopes"):
            self._slopes = _planes(self.model)
        return self._slopes

    def _wall_frame(self, wp):
        x = np.asarray(wp.xdir, float)
        x = x / np.linalg.norm(x)
        return np.asarray(wp.origin, float), x, np.cross(_UP, x)

    def clipped_wall(self, rep, wp):
        """``rep`` (the wall's SweptSolid body) clipped by every slope plane that reaches the wall."""
        f = self.f
        o, x, y = self._wall_frame(wp)
        prof = self._wall_profile(wp)
        top = np.array([o + px * x + py * y + wp.height * _UP for px, py in prof])
        item = rep.Items[0]
        cut = False
        for n, d, _ in self.slopes:
            if (top @ n).max() <= d + CUT_MIN:
                continue
            # the plane in the wall's placement frame (columns x, y, z)
            nl = np.array([n @ x, n @ y, n[2]])
            dl = d - float(n @ o)
            ref = np.cross(nl, [0.0, 0.0, 1.0]) if abs(nl[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
            plane = f.createIfcPlane(self.axis3(nl * dl, nl, ref / np.linalg.norm(ref)))
            # the half space above the plane: its normal points into it (AgreementFlag false)
            item = f.createIfcBooleanClippingResult("DIFFERENCE", item, f.createIfcHalfSpaceSolid(plane, False))
            cut = True
        if not cut:
            return rep
        f.remove(rep)  # (the box's representation, now unused: IfcShapeRepresentation's WR21)
        return self.body([item], "Clipping")

    def _wall_profile(self, wp):
        th = float(wp.thickness)
        return ([(0.0, 0.0), (0.0, th), (float(wp.length), th), (float(wp.length), 0.0)]
                if wp.profile is None else [tuple(map(float, p)) for p in wp.profile])

    def wall_quantities(self, wp) -> dict:
        """Height, side area and volume of the wall's body clipped under the slopes (no openings under them)."""
        from pcrecon.geometry.meshes import hexahedron_mesh
        from pcrecon.manhattan.slopes import clip_to_ceilings
        from pcrecon.model import Mesh

        o, x, y = self._wall_frame(wp)
        p = [o + px * x + py * y for px, py in self._wall_profile(wp)]
        if len(p) != 4:  # (a wall plan is a quadrilateral; anything else keeps the box's figures)
            return {}
        ring = [p[0], p[1], p[3], p[2]]  # hexahedron order: corner 4 i + 2 j + k, k up
        corners = [c + k * wp.height * _UP for c in ring for k in (0, 1)]
        v, t = hexahedron_mesh(corners)
        body = clip_to_ceilings(Mesh(v, t), tuple(_Plane(n, d) for n, d, _ in self.slopes))
        face = clip_face(o, x, float(wp.length), float(wp.height), self.slopes)
        z = np.asarray(body.vertices)[:, 2]
        side = abs(polygon_area(face)) if len(face) else 0.0
        return {"Height": float(z.max() - z.min()), "GrossSideArea": side, "NetSideArea": side,
                "GrossVolume": float(body.volume), "NetVolume": float(body.volume)}

    def sloped_areas(self, flat_ceiling: float) -> tuple[float, float]:
        """(wall area, ceiling area) of the space under the slopes: its wall faces clipped under them,
        ``flat_ceiling`` (a collar's) plus the slope faces of the interior solid."""
        from pcrecon.export.ifc_layout import _face_frame
        from pcrecon.manhattan.sloped_model import face_area

        wall = 0.0
        for face in self.model.wall_faces:
            start, xdir, _, length, zb, zt = _face_frame(face, 1e-3)
            q = clip_face(np.asarray(start, float), np.asarray(xdir, float), length, zt - zb, self.slopes)
            wall += abs(polygon_area(q)) if len(q) else 0.0
        return wall, flat_ceiling + sum(face_area(self.model.solid, n, d) for n, d, _ in self.slopes)

    def roof_slabs(self, thickness: float):
        """An IfcSlab ROOF per slope: the slope's part of the roof over the room's outline grown by
        the walls' thickness (where it is the lowest slope, and below a collar ceiling), ``thickness``
        thick along its normal."""
        from shapely.geometry import Polygon
        from shapely.ops import unary_union

        m, f = self.model, self.f
        if not self.slopes:
            return
        grow = max((float(wp.thickness) for wp in self.layout.walls), default=0.2)
        floors = [Polygon(np.asarray(p, float)[:, :2]) for lv in m.levels if lv.kind == "floor" for p in lv.polygons
                  if polygon_area(p) > 0]
        if not floors:
            return
        outline = unary_union(floors).buffer(grow, join_style=2)
        rings = [counter_clockwise(np.asarray(g.exterior.coords)[:-1]) for g in getattr(outline, "geoms", [outline])]
        self.roof_entities = []
        slabs = []
        top = ((m.stats or {}).get("sloped") or {}).get("flat_top")
        for i, (n, d, s) in enumerate(self.slopes):
            a_i, c_i = n[:2], n[2]
            parts = []
            for ring in rings:
                q = ring
                for j, (n2, d2, _) in enumerate(self.slopes):
                    if j != i:  # where this slope is the lower one: h_i <= h_j
                        q = clip_half_plane(q, -a_i / c_i + n2[:2] / n2[2], d2 / n2[2] - d / c_i)
                        if len(q) < 3:
                            break
                if len(q) >= 3 and top is not None:  # up to the collar ceiling (above it the roof was not seen)
                    q = clip_half_plane(q, -a_i / c_i, top - d / c_i)
                if len(q) >= 3 and polygon_area(q) > 1e-4:
                    parts.append(q)
            if not parts:
                continue
            sl = self.root("IfcSlab", self.k.unique(f"roof|{self.direction_key(s['falls_towards_deg'])}"),
                           name=f"Roof slope {s['pitch_deg']:.1f} deg")
            sl.PredefinedType = "ROOF"
            sl.Description = f"sloped ceiling falling towards {s['falls_towards_deg']:.0f} deg (plan)"
            self.place(sl, self.storeys[0].ObjectPlacement)
            items, area, perim = [], 0.0, 0.0
            for q in parts:
                items.append(self._roof_item(q, n, d, thickness))
                area += polygon_area(q) / c_i
                perim += float(np.linalg.norm(np.diff(np.vstack([q, q[:1]]), axis=0), axis=1).sum())
            sl.Representation = self.shape([self.present("roof", self.body(items))])
            self.slab_quantities(sl, area, perim, thickness)
            self.pset(sl, "Pset_SlabCommon", {"Reference": "as-built roof", "Status": "EXISTING",
                                              "PitchAngle": float(np.radians(s["pitch_deg"]))})
            self.roof_entities.append((sl, n, d))
            slabs.append(sl)
        if slabs:
            self.contain(slabs, self.storeys[0])
            self.associate_material(slabs, self.material("Roof (material not surveyed)", "unknown"), "roofs")

    def direction_key(self, deg: float) -> str:
        # the slope's fall rounded to 5 degrees (what a re-survey keeps)
        return f"fall{int(round(float(deg) / 5.0)) * 5 % 360:03d}"

    def _roof_item(self, q, n, d, thickness):
        # the plan polygon lifted onto the plane, in the plane's frame (x horizontal along it, z = normal)
        x = np.cross(n, _UP)
        x /= np.linalg.norm(x)
        y = np.cross(n, x)
        h = (d - q @ n[:2]) / n[2]
        p3 = np.column_stack([q, h])
        o = p3[0]
        uv = np.column_stack([(p3 - o) @ x, (p3 - o) @ y])
        if polygon_area(uv) < 0:
            uv = uv[::-1]
        prof = self.profile([tuple(map(float, p)) for p in uv])
        return self.extrude(prof, thickness, self.axis3(self.storey_rel(o, 0), n, x))

    def slope_boundaries(self, boundary):
        """The space's boundaries on its roof slabs: each slope face of the interior solid (``boundary``
        is :meth:`SpacesMixin.space_boundaries`' writer of one)."""
        if not getattr(self, "roof_entities", None):
            return
        from pcrecon.manhattan.sloped_model import face_polygons

        for sl, n, d in self.roof_entities:
            x = np.cross(n, _UP)
            x /= np.linalg.norm(x)
            for k, poly in enumerate(face_polygons(self.model.solid, n, d)):
                o = poly[0]
                # plane frame: z = the normal (away from the space), x along the slope's horizontal
                y = np.cross(n, x)
                uv = [(float((p - o) @ x), float((p - o) @ y)) for p in poly]
                boundary(sl, self.storey_rel(o, 0), tuple(n), tuple(x), uv, (), "roof face", f"face{k}")


@dataclass(frozen=True)
class _Plane:
    """A plane ``normal . p = offset`` as :func:`pcrecon.manhattan.slopes.clip_to_ceilings` takes it."""

    normal: np.ndarray
    offset: float
