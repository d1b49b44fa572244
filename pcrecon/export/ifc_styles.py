"""Presentation and materials of the single-room IFC writer: a surface style and a presentation
layer per class (:data:`_STYLES`), materials by name (one entity each), their associations.

:class:`StylesMixin` is mixed into :class:`pcrecon.export.ifc._Writer`.
"""

from __future__ import annotations


#: surface style (name, RGB, transparency) and presentation layer of each class
_STYLES = {"wall": ("Wall (as-built)", (0.82, 0.80, 0.76), 0.0, "A-WALL"),
           "slab": ("Slab (as-built)", (0.62, 0.62, 0.64), 0.0, "A-FLOR"),
           "roof": ("Roof (as-built)", (0.60, 0.38, 0.30), 0.0, "A-ROOF"),
           "covering": ("Ceiling (as-built)", (0.95, 0.95, 0.93), 0.0, "A-CLNG"),
           "stair": ("Stair (as-built)", (0.55, 0.52, 0.50), 0.0, "A-FLOR-STRS"),
           "door": ("Door (as-built)", (0.55, 0.38, 0.22), 0.0, "A-DOOR"),
           "window": ("Window (as-built)", (0.55, 0.75, 0.90), 0.6, "A-GLAZ"),
           "space": ("Space", (0.40, 0.70, 0.40), 0.8, "A-AREA"),
           "opening": (None, None, 0.0, "A-OPNG")}
_NOT_SURVEYED = "As-built (material not surveyed)"


class StylesMixin:
    """Styles, layers and materials; needs ``self.k`` (the kernel), ``self.f`` and ``self.v2x3``."""

    # ---- presentation ---------------------------------------------------------------------
    def present(self, kind, rep):
        """Surface style of the class on every item of ``rep``, and its presentation layer."""
        name, rgb, transparency, layer = _STYLES[kind]
        if name is not None:
            self.k.styled(rep.Items, self.k.style(name, rgb, transparency))
        self.k.layer(layer, rep)
        return rep

    def material(self, name, category):
        cache = self.__dict__.setdefault("_materials", {})
        if name not in cache:
            m = self.f.create_entity("IfcMaterial", Name=name)
            if not self.v2x3:
                m.Category = category
            cache[name] = m
        return cache[name]

    def associate_material(self, products, material, key):
        return self.k.associate_material(products, material, key)

    def _define(self, product, definition):
        self.k.define([product], definition)
