"""The sidebar panel: 3D View > N > pcrecon."""

from __future__ import annotations

import bpy


class PCRECON_UL_members(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=item.ifc_class)
        row.label(text=item.global_id)
        row.label(text=f"{item.displacement * 1000:.0f} mm")


class PCRECON_PT_panel(bpy.types.Panel):
    bl_label = "pcrecon Scan-to-BIM"
    bl_idname = "PCRECON_PT_panel"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "pcrecon"

    def draw(self, context):
        from .core import capabilities

        s = context.scene.pcrecon

        def why(layout, tool):  # the reason a tool's button is greyed out, where people look
            msg = capabilities.missing(tool)
            if msg:
                layout.label(text=msg, icon="ERROR")

        col = self.layout.column()
        box = col.box()
        box.label(text="Scan", icon="POINTCLOUD_DATA")
        box.prop(s, "display_budget")
        box.prop(s, "color_source")
        box.operator("pcrecon.import_scan", icon="IMPORT")
        if s.scan_path:
            box.label(text=bpy.path.basename(s.scan_path))
        box = col.box()
        box.label(text="Build model", icon="MOD_BUILD")
        box.prop(s, "grid_size")
        box.prop(s, "wall_thickness")
        box.prop(s, "detect_openings")
        box.prop(s, "output_dir")
        box.operator("pcrecon.build_model", icon="PLAY")
        why(box, "build")
        row = box.row(align=True)
        for fmt in ("IFC", "DXF", "OBJ"):
            row.operator("pcrecon.export", text=fmt).format = fmt
        if s.export_notes:
            for note in s.export_notes.split("; "):
                box.label(text=note, icon="ERROR")
        _draw_rooms(box)
        box = col.box()
        box.label(text="Deviation (as-built vs design)", icon="DRIVER_DISTANCE")
        box.prop(s, "design_path")
        box.prop(s, "tolerance")
        box.operator("pcrecon.deviation", icon="PLAY")
        box.label(text="Minutes on large scans; Esc cancels", icon="TIME")
        why(box, "deviation")
        if s.legend:
            box.label(text=s.legend, icon="COLOR")
        if len(s.members):
            box.label(text="Members out of tolerance (click to select):")
            box.template_list("PCRECON_UL_members", "", s, "members", s, "member_index", rows=5)
        box = col.box()
        box.label(text="More tools", icon="TOOL_SETTINGS")
        box.operator("pcrecon.edges", icon="MESH_DATA")
        why(box, "edges")
        box.operator("pcrecon.scaffold", icon="MOD_LATTICE")
        why(box, "scaffold")
        box.prop(s, "footprints_path")
        box.operator("pcrecon.facades", icon="HOME")
        why(box, "facades")
        col.operator("pcrecon.open_report", icon="URL")
        for draw in EXTRA_SECTIONS:
            draw(col.box(), context)
        if s.status:
            col.label(text=s.status, icon="INFO")


def building_rooms(collection_name: str = "pcrecon model") -> list:
    """[(storey collection name, [(room name, area m^2, observed)])] of a built building, from its collections."""
    root = bpy.data.collections.get(collection_name)
    out = []
    for storey in (sorted(root.children, key=lambda c: c.name) if root is not None else ()):
        rooms = []
        for c in sorted(storey.children, key=lambda c: c.name):
            obj = next((o for o in c.objects if o.get("pcrecon_role") == "interior"), None)
            if c.name.startswith("Room ") and obj is not None:
                rooms.append((c.name[5:], float(obj.get("area_m2", 0.0)), str(obj.get("observed", "full"))))
        if rooms:
            out.append((storey.name, rooms))
    return out


def _draw_rooms(box) -> None:
    """The rooms of a built building, storey by storey (name, area, partially observed)."""
    for storey, rooms in building_rooms():
        box.label(text=storey, icon="OUTLINER_COLLECTION")
        for name, area, observed in rooms:
            box.label(text=f"{name}   {area:.1f} m2" + ("   (partially observed)" if observed == "partial" else ""),
                      icon="MESH_CUBE")


#: other modules append draw functions for their sections (deviation, edges, ...)
EXTRA_SECTIONS: list = []

classes = [PCRECON_UL_members, PCRECON_PT_panel]


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
