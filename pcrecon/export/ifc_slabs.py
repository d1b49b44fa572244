"""Slabs, stairs and coverings of the single-room IFC writer: a slab per floor level (treads and
landings grouped into stair flights and an IfcStair), a ceiling covering per ceiling level, each
from the level's polygons.

:class:`SlabsMixin` is mixed into :class:`pcrecon.export.ifc._Writer`.
"""

from __future__ import annotations

import numpy as np

from pcrecon.export.ifc_plans import level_area
from pcrecon.geometry.polygons import polygon_area
from pcrecon.export.ifc_spaces import _inside


class SlabsMixin:
    """Slabs, stair flights and stairs, ceiling coverings."""

    def slab_quantities(self, sl, area, perim, th):
        self.qto(sl, "Qto_SlabBaseQuantities", {"Width": th, "Perimeter": perim, "GrossArea": area,
                                                 "NetArea": area, "GrossVolume": area * th,
                                                 "NetVolume": area * th})

    def _level_items(self, level, bottom, top, k):
        """Extrusions of a level's polygons from ``bottom`` to ``top`` (storey k coordinates)."""
        outers, holes = [], []
        for p in level.polygons:
            p = np.asarray(p, float)
            if len(p) < 3:
                continue
            (outers if polygon_area(p) > 0 else holes).append(p)
        z0 = bottom - self.layout.storeys[k].elevation
        items = []
        for p in outers:
            inner = [h[::-1] for h in holes if _inside(np.asarray(h)[0, :2], p[:, :2])]
            xy = self.local(p)[:, :2]
            hxy = [self.local(h)[:, :2] for h in inner]
            items.append(self.extrude(self.profile(xy, hxy), top - bottom, self.axis3((0.0, 0.0, z0))))
        return items

    def slabs_and_stairs(self):
        m, lay = self.model, self.layout
        stairs = []
        for s in range(lay.n_stairs):
            fl = [fp for fp in lay.flights if fp.stair == s]
            k = lay.storey_of(min(fp.base for fp in fl))
            first = m.levels[fl[0].treads[0]]
            st = self.root("IfcStair", self.level_key("stair", first, fl[0].base), name=f"Stair {s + 1}")
            if self.v2x3:
                st.ShapeType = "NOTDEFINED"
            else:
                st.PredefinedType = "NOTDEFINED"
            self.contain([st], self.storeys[k])
            self.place(st, self.storeys[k].ObjectPlacement)
            stairs.append((st, k))
        parts: dict[int, list] = {s: [] for s in range(lay.n_stairs)}
        flights = []
        for n, fp in enumerate(lay.flights):
            st, k = stairs[fp.stair]
            fe = self.root("IfcStairFlight", f"flight|{self.k.key(st)}|{n}", name=f"Flight {n + 1}")
            if self.v2x3:
                fe.NumberOfRiser = int(fp.risers)
                fe.NumberOfTreads = len(fp.treads)
                fe.RiserHeight = float(fp.riser_height)
            else:  # IFC4 deprecates the attributes (IFC102): Pset_StairFlightCommon carries them
                fe.PredefinedType = "STRAIGHT"
                self.pset(fe, "Pset_StairFlightCommon", {"NumberOfRiser": int(fp.risers),
                                                         "NumberOfTreads": len(fp.treads),
                                                         "RiserHeight": float(fp.riser_height),
                                                         "Status": "EXISTING"})
            parts[fp.stair].append(fe)
            flights.append((fe, fp, k))
        slab_items: dict[int, list] = {}
        by_storey: dict[int, list] = {}
        slabs = []
        for sp in lay.slabs:
            lv = m.levels[sp.level_index]
            if sp.role == "tread":
                fe, fp, k = flights[sp.flight]
                slab_items.setdefault(sp.flight, []).extend(self._level_items(lv, sp.bottom, sp.top, k))
                self.level_entity[sp.level_index] = fe
                continue
            k = stairs[sp.stair][1] if sp.role == "landing" else lay.storey_of(sp.top)
            name = "Landing" if sp.role == "landing" else "Floor"
            sl = self.root("IfcSlab", self.level_key(sp.role, lv, sp.top),
                           name=f"{name} {sp.top - self.shift[2]:+.3f}")
            sl.PredefinedType = "LANDING" if sp.role == "landing" else "FLOOR"
            self.level_entity[sp.level_index] = sl
            slabs.append(sl)
            if sp.role == "landing":
                parts[sp.stair].append(sl)
            else:
                by_storey.setdefault(k, []).append(sl)
            # a landing is part of its stair and placed relative to it; a floor relative to its storey
            parent = stairs[sp.stair][0] if sp.role == "landing" else self.storeys[k]
            self.place(sl, parent.ObjectPlacement)
            items = self._level_items(lv, sp.bottom, sp.top, k)
            if items:
                sl.Representation = self.shape([self.present("slab", self.body(items))])
            area = abs(level_area(lv))
            perim = sum(float(np.linalg.norm(np.diff(np.vstack([p, p[:1]])[:, :2], axis=0), axis=1).sum())
                        for p in lv.polygons)
            self.slab_quantities(sl, area, perim, sp.top - sp.bottom)
            self.pset(sl, "Pset_SlabCommon", {"Reference": "as-built floor", "Status": "EXISTING"})
        for n, (fe, fp, k) in enumerate(flights):
            items = slab_items.get(n, [])
            self.place(fe, stairs[fp.stair][0].ObjectPlacement)
            if items:
                fe.Representation = self.shape([self.present("stair", self.body(items))])
        for s, (st, k) in enumerate(stairs):
            if parts[s]:
                self.aggregate(parts[s], st)
        for k, els in sorted(by_storey.items()):
            self.contain(els, self.storeys[k])
        if slabs:
            self.associate_material(slabs, self.material("Slab (material not surveyed)", "concrete"), "slabs")

    def coverings(self):
        m, lay = self.model, self.layout
        cov = []
        for cp in lay.coverings:
            lv = m.levels[cp.level_index]
            k = lay.storey_of(cp.bottom)
            c = self.root("IfcCovering", self.level_key("ceiling", lv, cp.bottom),
                          name=f"Ceiling {cp.bottom - self.shift[2]:+.3f}")
            c.PredefinedType = "CEILING"
            self.level_entity[cp.level_index] = c
            if self.v2x3:
                self.contain([c], self.storeys[k])
            self.place(c, self.storeys[k].ObjectPlacement)
            items = self._level_items(lv, cp.bottom, cp.top, k)
            if items:
                c.Representation = self.shape([self.present("covering", self.body(items))])
            area = abs(level_area(lv))
            self.qto(c, "Qto_CoveringBaseQuantities", {"Width": cp.top - cp.bottom, "GrossArea": area,
                                                        "NetArea": area})
            self.pset(c, "Pset_CoveringCommon", {"Reference": "as-built ceiling", "Status": "EXISTING"})
            cov.append(c)
        if not cov:
            return
        self.associate_material(cov, self.material("Ceiling (material not surveyed)", "plaster"), "coverings")
        if self.v2x3:
            self.root("IfcRelCoversSpaces", f"covers|{self.k.key(self.space_entity)}", RelatedSpace=self.space_entity,
                      RelatedCoverings=cov)
        else:  # IfcRelCoversSpaces is deprecated in IFC4 (IFC102): the space contains its ceilings
            self.contain(cov, self.space_entity)
