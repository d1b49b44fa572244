"""Scene properties shown in the panel."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty


def _select_member(settings, context) -> None:
    # clicking a row of the list selects and frames that member
    from .tool import scene

    i = settings.member_index
    if 0 <= i < len(settings.members):
        obj = bpy.data.objects.get(settings.members[i].object_name)
        if obj is not None:
            scene.select_and_frame(obj)


class PCRECON_PG_member(bpy.types.PropertyGroup):
    global_id: StringProperty(name="GlobalId")
    ifc_class: StringProperty(name="Class")
    displacement: FloatProperty(name="Displacement", unit="LENGTH")
    object_name: StringProperty(name="Object")


class PCRECON_AP_preferences(bpy.types.AddonPreferences):
    """Edit > Preferences > Add-ons > pcrecon."""

    bl_idname = __package__
    output_dir: StringProperty(name="Output folder", subtype="DIR_PATH",
                               description="Where tools write when the scene sets no folder; empty = next to the scan")
    display_budget: IntProperty(name="Display points", default=500_000, min=1000,
                                description="Points shown per scan in new scenes (each point is 4 triangles)")

    def draw(self, context):
        self.layout.prop(self, "output_dir")
        self.layout.prop(self, "display_budget")


class PCRECON_PG_settings(bpy.types.PropertyGroup):
    scan_path: StringProperty(name="Scan", subtype="FILE_PATH")
    scan_object: StringProperty(name="Scan object")
    display_budget: IntProperty(name="Display points", default=0, min=0,
                                description="Points shown in the viewport (0: the add-on preferences' value); "
                                            "the full scan is processed from disk")
    color_source: EnumProperty(name="Colour", items=[("auto", "Auto", "RGB, else intensity, else height"),
                                                      ("rgb", "RGB", ""), ("intensity", "Intensity", ""),
                                                      ("height", "Height", "")], default="auto")
    grid_size: FloatProperty(name="Grid size", default=0.0, min=0.0, unit="LENGTH",
                             description="Projection grid size; 0 = automatic from the measured spacing")
    wall_thickness: FloatProperty(name="Wall thickness", default=0.2, min=0.01, unit="LENGTH")
    detect_openings: BoolProperty(name="Detect openings", default=True)
    output_dir: StringProperty(name="Output folder", subtype="DIR_PATH",
                               description="Where build writes its files; empty = next to the scan")
    design_path: StringProperty(name="Design IFC", subtype="FILE_PATH")
    footprints_path: StringProperty(name="Footprints", subtype="FILE_PATH",
                                    description="Building footprints (GeoJSON, shapefile, CSV); optional")
    tolerance: FloatProperty(name="Tolerance", default=0.01, min=0.0, unit="LENGTH")
    status: StringProperty(name="Status", default="")
    export_notes: StringProperty(name="Not exported", default="",
                                 description="Edits of the last export that its file does not carry")
    legend: StringProperty(name="Legend", default="")
    members: CollectionProperty(type=PCRECON_PG_member)
    member_index: IntProperty(default=0, update=_select_member)


classes = (PCRECON_AP_preferences, PCRECON_PG_member, PCRECON_PG_settings)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.pcrecon = bpy.props.PointerProperty(type=PCRECON_PG_settings)


def unregister() -> None:
    del bpy.types.Scene.pcrecon
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
