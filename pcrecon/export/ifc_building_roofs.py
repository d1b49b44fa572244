"""Rooms under sloped ceilings in the building IFC writer (issue 19).

A room of a :class:`~pcrecon.building.model.Building` whose model is under sloped ceilings
(:mod:`pcrecon.manhattan.sloped_model`: its ``stats["slopes"]`` list the planes, local frame) is
written as the single-room writer writes one (:mod:`pcrecon.export.ifc_roofs`, whose methods run
here on that room):

* every wall bounding such a room is its extrusion clipped under the room's slope planes
  (IfcBooleanClippingResult, "Clipping"), with the clipped body's quantities;
* the room's face on each of those walls (its space boundary) is the face under the slopes;
* each slope is an IfcSlab ROOF in the room's storey, and the room's boundary on it its slope
  face; the storey's flat roof slab is not written when every room of the top storey is under
  slopes (:func:`pcrecon.building.slabs.floor_slabs`).

A building with no such room writes nothing of this (its file is unchanged).
"""

from __future__ import annotations

from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np

from pcrecon.building.model import OUTSIDE
from pcrecon.export.ifc_roofs import _planes, clip_face


class BuildingRoofsMixin:
    """Slope planes per room and wall, and the single-room roof methods run on one room at a time."""

    def room_slopes(self, rid) -> list:
        """(normal, offset, row) of the slope planes of room ``rid`` (empty: a box room)."""
        if not hasattr(self, "_room_planes"):
            self._room_planes = {r.id: _planes(r.model) if r.model is not None else [] for r in self.b.rooms}
        return self._room_planes.get(rid, [])

    def wall_slopes(self, w) -> list:
        """The slope planes of the rooms on either side of wall ``w`` (each once)."""
        out, seen = [], set()
        for rid in w.rooms:
            for n, d, row in ([] if rid == OUTSIDE else self.room_slopes(rid)):
                key = (tuple(np.round(n, 9)), round(d, 9))
                if key not in seen:
                    seen.add(key)
                    out.append((n, d, row))
        return out

    @contextmanager
    def _as_room(self, planes, model=None, k: int = 0, walls=None):
        """The single-room roof methods' view of one room: its model and slopes, its walls, its storey
        as their storey 0."""
        saved = {a: getattr(self, a) for a in ("model", "layout", "storeys", "_slopes") if hasattr(self, a)}
        self._slopes = planes
        if model is not None:
            self.model = model
        self.layout = SimpleNamespace(walls=list(self.b.walls if walls is None else walls),
                                      storeys=[SimpleNamespace(elevation=float(self.b.storeys[k].elevation))])
        self.storeys = [self.storeys[k]]
        try:
            yield
        finally:
            if "_slopes" not in saved:
                del self._slopes
            for a, v in saved.items():
                setattr(self, a, v)

    def _wall_plan(self, w):
        """The wall as :class:`~pcrecon.export.ifc_roofs.RoofsMixin` takes one (local frame)."""
        a, d, _, L = self.wall_frame(w)
        return SimpleNamespace(origin=np.array([a[0], a[1], float(w.bottom)]), xdir=np.array([d[0], d[1], 0.0]),
                               thickness=float(w.thickness), length=L, height=float(w.top - w.bottom),
                               profile=[tuple(map(float, p)) for p in self.bodies[w.id].outline])

    def sloped_wall_body(self, w, rep):
        """``rep`` (the wall's extrusion) clipped under the slopes of the rooms it bounds."""
        planes = self.wall_slopes(w)
        if not planes:
            return rep
        with self._as_room(planes):
            return self.clipped_wall(rep, self._wall_plan(w))

    def sloped_wall_quantities(self, w, opening_area: float) -> dict:
        """Height, side areas and volumes of the clipped body (less the openings); {} for a wall
        under no slope or whose plan is not a quadrilateral (the box's figures stay)."""
        planes = self.wall_slopes(w)
        if not planes:
            return {}
        with self._as_room(planes):
            q = self.wall_quantities(self._wall_plan(w))
        if q:
            q["NetSideArea"] = q["GrossSideArea"] - opening_area
            q["NetVolume"] = q["GrossVolume"] - opening_area * float(w.thickness)
        return q

    def face_under_slopes(self, r, start, x, zb, length, height):
        """Room ``r``'s face on a wall as the boundary's outer ring ((along, -up) in the boundary's
        plane, as :meth:`_wall_boundary` writes it), or None for a box room; [] when nothing of it
        is under the slopes."""
        planes = self.room_slopes(r.id)
        if not planes:
            return None
        q = clip_face(np.array([start[0], start[1], zb]), np.array([x[0], x[1], 0.0]), length, height, planes)
        return [(float(s), -float(v)) for s, v in q]

    def sloped_roofs(self):
        """An IfcSlab ROOF per slope of every room under sloped ceilings (``roofs_of``: room id -> its
        (slab, normal, offset))."""
        from pcrecon.building.slabs import SLAB_PARAMS

        thickness = float((self.b.parameters or {}).get("roof_slab", SLAB_PARAMS["roof_slab"][0]))
        self.roofs_of = {}
        for r in self.b.rooms:
            planes = self.room_slopes(r.id)
            if not planes:
                continue
            with self._as_room(planes, r.model, r.storey, [w for w in self.b.walls if r.id in w.rooms]):
                self.roof_entities = []
                self.roof_slabs(thickness)
                self.roofs_of[r.id] = list(self.roof_entities)

    def slope_faces(self, r, sp):
        """Room ``r``'s boundaries on its roof slabs (its slope faces)."""
        ents = getattr(self, "roofs_of", {}).get(r.id)
        if not ents:
            return

        def boundary(sl, origin, z, x, uv, holes, what, where):
            self._boundary(sp, sl, origin, z, x, uv, holes, f"exterior {what} {where}")

        with self._as_room(self.room_slopes(r.id), r.model, r.storey):
            self.roof_entities = ents
            self.slope_boundaries(boundary)
