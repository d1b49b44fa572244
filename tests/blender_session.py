"""Run inside the bpy module (subprocess of tests/test_blender_addon.py).

argv: ZIP SCAN OUTDIR RESULT_JSON.  Installs the extension from the zip, enables it,
drives every operator headless and writes what it observed as JSON.
"""

import json
import sys
import traceback

import bpy

zip_path, scan, outdir, result_path, design, steel_scan, edges_scan, scaffold_scan, facade_scan = sys.argv[-9:]
res: dict = {"errors": {}}


def op_error(fn, **kw):
    """Run an operator expected to fail; Blender turns ERROR reports into RuntimeError."""
    try:
        fn(**kw)
    except RuntimeError as exc:
        return str(exc)
    return None


try:
    r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    res["install"] = sorted(r)
    res["enabled"] = "bl_ext.user_default.pcrecon" in bpy.context.preferences.addons.keys()
    import pcrecon

    res["pcrecon_file"] = pcrecon.__file__
    s = bpy.context.scene.pcrecon
    s.display_budget = 50_000
    res["import"] = sorted(bpy.ops.pcrecon.import_scan(filepath=scan))
    obj = bpy.data.objects[s.scan_object]
    res["scan_object"] = {"name": obj.name, "vertices": len(obj.data.vertices),
                          "total": int(obj["pcrecon_points_total"]), "offset": list(obj["pcrecon_offset"]),
                          "color_source": obj["pcrecon_color_source"],
                          "has_color": "Col" in obj.data.color_attributes,
                          "modifiers": [m.type for m in obj.modifiers]}
    s.output_dir = outdir
    res["build"] = sorted(bpy.ops.pcrecon.build_model())
    coll = bpy.data.collections["pcrecon model"]
    res["objects"] = sorted((o.name, o.get("pcrecon_role", ""), len(o.data.vertices), len(o.data.edges),
                             len(o.data.polygons), [round(v, 4) for v in o.dimensions]) for o in coll.objects)
    res["status"] = s.status
    for fmt in ("IFC", "DXF", "OBJ"):
        res.setdefault("export", {})[fmt] = sorted(bpy.ops.pcrecon.export(filepath=f"{outdir}/panel.{fmt.lower()}", format=fmt))
    # deviation: design IFC + as-built scan
    s.display_budget = 200_000
    bpy.ops.pcrecon.import_scan(filepath=steel_scan)
    s.design_path = design
    s.tolerance = 0.01
    res["deviation"] = sorted(bpy.ops.pcrecon.deviation())
    dcoll = bpy.data.collections["pcrecon deviation"]
    res["deviation_objects"] = sorted(o.name for o in dcoll.objects)
    dev = bpy.data.objects["Deviation"]
    res["deviation_points"] = len(dev.data.vertices)
    res["members"] = [(m.global_id, m.ifc_class, m.displacement, m.object_name) for m in s.members]
    res["legend"] = s.legend
    res["deviation_status"] = s.status
    if len(s.members):
        s.member_index = min(1, len(s.members) - 1)  # a click in the list
        res["selected_after_click"] = bpy.context.view_layer.objects.active.name
        res["select_op"] = sorted(bpy.ops.pcrecon.select_member(index=0))
        res["selected_after_op"] = bpy.context.view_layer.objects.active.name
    # the other tools, each on a scan of its kind
    tools = {}
    for op, path, coll_name in ((bpy.ops.pcrecon.edges, edges_scan, "pcrecon edges"),
                                (bpy.ops.pcrecon.scaffold, scaffold_scan, "pcrecon scaffold"),
                                (bpy.ops.pcrecon.facades, facade_scan, "pcrecon facades")):
        bpy.ops.pcrecon.import_scan(filepath=path)
        r = sorted(op())
        coll_t = bpy.data.collections[coll_name]
        tools[coll_name] = {"op": r, "status": s.status,
                            "objects": sorted((o.name, o.get("pcrecon_role", ""), len(o.data.vertices),
                                               len(o.data.edges), len(o.data.polygons)) for o in coll_t.objects)}
    res["tools"] = tools
    s.scan_path = scan
    # error paths: reported, not raised as Python exceptions
    res["errors"]["missing_scan"] = op_error(bpy.ops.pcrecon.import_scan, filepath=outdir + "/nope.laz")
    s.scan_path = outdir + "/nope.laz"
    res["errors"]["build_missing"] = op_error(bpy.ops.pcrecon.build_model)
    s.design_path = outdir + "/nodesign.ifc"
    res["errors"]["deviation_missing"] = op_error(bpy.ops.pcrecon.deviation)
    # a render a person can look at (Workbench, no GPU needed in background mode)
    try:
        sc = bpy.context.scene
        cam_data = bpy.data.cameras.new("pcrecon cam")
        cam = bpy.data.objects.new("pcrecon cam", cam_data)
        sc.collection.objects.link(cam)
        sc.camera = cam
        interior = next(o for o in coll.objects if o.get("pcrecon_role") == "interior")
        import mathutils

        centre = sum((interior.matrix_world @ mathutils.Vector(c) for c in interior.bound_box), mathutils.Vector()) / 8
        # oblique view from above with ceilings hidden, so walls and openings show
        for o in coll.objects:
            if o.get("pcrecon_role") in ("ceiling", "interior"):
                o.hide_render = True
            if o.get("pcrecon_role") in ("door", "window"):
                o.color = (0.1, 0.8, 0.3, 1) if o["pcrecon_role"] == "door" else (0.8, 0.2, 0.8, 1)
        cam.location = centre + mathutils.Vector((9, -9, 11))
        track = cam.constraints.new("TRACK_TO")
        empty = bpy.data.objects.new("pcrecon target", None)
        sc.collection.objects.link(empty)
        empty.location = centre
        track.target = empty
        sc.render.engine = "BLENDER_WORKBENCH"
        sc.display.shading.color_type = "OBJECT"
        sc.render.resolution_x, sc.render.resolution_y = 640, 480
        sc.render.filepath = outdir + "/render.png"
        bpy.ops.render.render(write_still=True)
        res["render"] = sc.render.filepath
    except Exception as exc:  # rendering needs a GPU context on some machines
        res["render_error"] = f"{type(exc).__name__}: {exc}"
    bpy.ops.preferences.addon_disable(module="bl_ext.user_default.pcrecon")
    res["disabled_clean"] = not hasattr(bpy.types.Scene, "pcrecon")
    res["ops_gone"] = "PCRECON_OT_import_scan" not in dir(bpy.types)
except Exception:
    res["fatal"] = traceback.format_exc()
with open(result_path, "w") as fh:
    json.dump(res, fh, indent=1)
