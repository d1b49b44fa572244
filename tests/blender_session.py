"""Run by tests/test_blender_addon.py as ``python -I -S blender_session.py CONFIG.json``.

An isolated interpreter: Python's standard library, a folder holding only what Blender ships
(bpy, numpy, requests, ...) and, once installed, the extension and its bundled wheels; nothing
of the project or of its venv.  Installs the real zip like a user would, enables it, drives every
panel tool headless and writes what it observed as JSON (the test process checks it).
"""

import json
import sys
import time

cfg = json.load(open(sys.argv[-1]))
sys.path.append(cfg["blender_site"])  # -I -S: no site-packages at all until here

import importlib.util  # noqa: E402
import os  # noqa: E402
import traceback  # noqa: E402

PROJECT = ("pcrecon", "laspy", "lazrs", "open3d", "scipy", "ifcopenshell", "numba", "cv2")
res: dict = {"errors": {}, "before": {m: importlib.util.find_spec(m) is not None for m in PROJECT}}
res["sys_path_before"] = list(sys.path)
out = cfg["outdir"]
_t_last = [time.perf_counter()]


def mark(label):
    """Seconds spent since the previous mark, under ``label`` (where the session's time goes)."""
    now = time.perf_counter()
    res.setdefault("timing", {})[label] = round(now - _t_last[0], 2)
    _t_last[0] = now


def op_error(fn, **kw):
    """Run an operator expected to fail; Blender turns ERROR reports into RuntimeError."""
    try:
        fn(**kw)
    except RuntimeError as exc:
        return str(exc)
    return None


def files_under(path):
    return sorted(os.path.relpath(os.path.join(d, f), path) for d, _, fs in os.walk(path) for f in fs
                  if "__pycache__" not in d)


def du(path):
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs
               if not os.path.islink(os.path.join(d, f)))


def render(path, objs_hidden=(), size=(480, 360)):
    """Workbench render (flat light, standard view transform: pixels are the shown colours)."""
    import bpy
    import numpy as np

    sc = bpy.context.scene
    if sc.world is None:  # an empty file has no world: Workbench would render on white
        sc.world = bpy.data.worlds.new("pcrecon test world")
    sc.world.color = (0.05, 0.05, 0.05)
    sc.render.engine = "BLENDER_WORKBENCH"
    sc.display.shading.light = "FLAT"
    sc.display.shading.color_type = "VERTEX"
    sc.view_settings.view_transform = "Standard"
    sc.render.resolution_x, sc.render.resolution_y = size
    sc.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], dtype=np.float32).reshape(-1, 4)[:, :3]
    bpy.data.images.remove(img)
    return px


def count_near(px, rgb_linear, tol=0.05):
    import numpy as np

    c = np.asarray(rgb_linear[:3], np.float64)
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return int((np.abs(px - srgb).max(axis=1) < tol).sum())


def scene_state():
    """What a tool changes in a file: objects (with their collection), collections, texts, hidden objects."""
    import bpy

    sc = bpy.context.scene
    return {"objects": sorted((o.name, o.users_collection[0].name if o.users_collection else "") for o in sc.objects),
            "collections": sorted(c.name for c in bpy.data.collections), "texts": sorted(t.name for t in bpy.data.texts),
            "meshes": len(bpy.data.meshes), "hidden": sorted(o.name for o in sc.objects if o.name in bpy.context.view_layer.objects and o.hide_get()),
            "status": sc.pcrecon.status}


def ran(tool, t0):
    """Keep a finished tool's wall time and its progress reports (when it reported, which stage)."""
    last = ops().ACTIVE.get("last")
    res.setdefault("run_s", {})[tool] = round(time.perf_counter() - t0, 2)
    res.setdefault("histories", {})[tool] = [(round(t, 3), st, round(f, 4)) for t, st, f in last.history] \
        if last is not None else []


def modal_run(cls):
    """Run a tool as Blender's UI does (invoke starts the worker, a 0.25 s timer polls it into the
    status line, its last tick applies the result); the operator object is faked: background
    mode has no event loop.  Returns the modal's answer; the statuses shown go into res."""
    from types import SimpleNamespace

    import bpy

    O = ops()
    fake = SimpleNamespace(bl_label=cls.bl_label, collection_name=getattr(cls, "collection_name", ""),
                           _end=lambda ctx: None, report=lambda kind, msg: None)
    fake._finish = lambda ctx, result: cls._finish(fake, ctx, result)
    fake._show = lambda ctx, specs, summary: cls._show(fake, ctx, specs, summary)
    fake._job = cls.make_job(fake, bpy.context).start()
    O.ACTIVE.update(job=fake._job, label=cls.bl_label)
    shown = []
    while True:
        time.sleep(0.25)
        answer = O._ModalJob.modal(fake, bpy.context, SimpleNamespace(type="TIMER"))
        if not shown or shown[-1] != bpy.context.scene.pcrecon.status:
            shown.append(bpy.context.scene.pcrecon.status)
        if answer != {"RUNNING_MODAL"}:
            break
    O.ACTIVE["last"] = fake._job
    res.setdefault("modal_statuses", {})[cls.bl_idname] = shown
    return sorted(answer)


def ops():
    return sys.modules["bl_ext.user_default.pcrecon.operators"]


def aim_camera(centre, offset):
    import bpy
    import mathutils

    sc = bpy.context.scene
    cam = bpy.data.objects.get("pcrecon test cam")
    if cam is None:
        cam = bpy.data.objects.new("pcrecon test cam", bpy.data.cameras.new("pcrecon test cam"))
        sc.collection.objects.link(cam)
    sc.camera = cam
    cam.location = mathutils.Vector(centre) + mathutils.Vector(offset)
    cam.rotation_euler = (mathutils.Vector(centre) - cam.location).to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.update()


def bbox_centre(objs):
    import mathutils

    pts = [o.matrix_world @ mathutils.Vector(c) for o in objs for c in o.bound_box]
    return sum(pts, mathutils.Vector()) / len(pts)


try:
    import bpy
    import numpy as np

    t = time.perf_counter()
    r = bpy.ops.extensions.package_install_files(filepath=cfg["zip"], repo="user_default", enable_on_install=True)
    res["install_and_enable_s"] = time.perf_counter() - t
    res["install"] = sorted(r)
    mod = "bl_ext.user_default.pcrecon"
    res["enabled"] = mod in bpy.context.preferences.addons.keys()
    ext_dir = os.path.dirname(sys.modules[mod].__file__)
    res["ext_dir"] = ext_dir
    # what every Blender start pays: start-up with the extension enabled vs without it (a new
    # interpreter each; disabling and re-enabling would re-sync all wheels, ~30 s, not a start)
    bpy.ops.wm.save_userpref()
    import subprocess

    # (bpy as a module starts with factory preferences: read_userpref is the start-up's
    # preferences load, which enables the saved add-ons)
    probe = ("import sys, time; sys.path.append(%r); import bpy; t = time.perf_counter(); "
             "bpy.ops.wm.read_userpref(); print(time.perf_counter() - t, "
             "%r in bpy.context.preferences.addons.keys())" % (cfg["blender_site"], mod))
    starts = {}
    for label, user in (("with", os.environ["BLENDER_USER_RESOURCES"]), ("without", cfg["outdir"] + "/empty_user")):
        env = dict(os.environ, BLENDER_USER_RESOURCES=user)
        runs = [subprocess.run([sys.executable, "-I", "-S", "-c", probe], capture_output=True, text=True, env=env)
                for _ in range(1)]  # (one each: the test allows 2 s, start-ups take 0.1-0.4 s)
        starts[label] = [r.stdout.split()[-2:] if r.returncode == 0 else r.stderr[-300:] for r in runs]
    res["startup"] = starts
    import lazrs
    import open3d
    import pcrecon

    res["after"] = {m.__name__: m.__file__ for m in (pcrecon, lazrs, open3d)}
    local = os.path.join(os.path.dirname(os.path.dirname(ext_dir)), ".local")
    res["installed_bytes"] = {"extension": du(ext_dir), "wheels": du(local)}
    ext_files_before = files_under(ext_dir)

    s = bpy.context.scene.pcrecon
    s.display_budget = 50_000
    s.output_dir = out
    res["export_poll_before_build"] = bpy.ops.pcrecon.export.poll()
    mark('install, start-up probes')
    # ---------------------------------------------------------------- LAZ import, build, export
    res["import"] = sorted(bpy.ops.pcrecon.import_scan(filepath=cfg["office"]))
    obj = bpy.data.objects[s.scan_object]
    res["scan_object"] = {"name": obj.name, "shown": int(obj["pcrecon_points_shown"]),
                          "vertices": len(obj.data.vertices), "total": int(obj["pcrecon_points_total"]),
                          "offset": list(obj["pcrecon_offset"]), "color_source": obj["pcrecon_color_source"],
                          "has_color": "Col" in obj.data.color_attributes}
    t = time.perf_counter()
    res["build"] = sorted(bpy.ops.pcrecon.build_model())
    ran("build", t)
    root = bpy.data.collections["pcrecon model"]
    res["model_collections"] = sorted(c.name for c in root.children)
    res["objects"] = sorted((o.name, o.get("pcrecon_role", ""), len(o.data.vertices), len(o.data.edges),
                             len(o.data.polygons), [round(v, 4) for v in o.dimensions], o.users_collection[0].name,
                             list(o.color), o.hide_render, o.parent.name if o.parent else "")
                            for o in root.all_objects)
    res["status"] = s.status
    for fmt in ("IFC", "DXF", "OBJ"):
        res.setdefault("export", {})[fmt] = sorted(bpy.ops.pcrecon.export(filepath=f"{out}/panel.{fmt.lower()}",
                                                                          format=fmt))
    # a render of the build: element classes in their colours, ceiling hidden
    from bl_ext.user_default.pcrecon.tool import scene as tscene

    walls = [o for o in root.all_objects if o.get("pcrecon_role") == "wall"]
    aim_camera(bbox_centre(walls), (6, -7, 9))
    px = render(f"{out}/render_build.png")
    res["build_pixels"] = {role: count_near(px, tscene.CLASS_COLOURS[role])
                           for role in ("wall", "floor", "door", "window", "ceiling")}
    res["build_pixels"]["total"] = len(px)
    mark('office build, export, render')
    # ---------------------------------------------------------------- save, reload, move, export
    blend = f"{out}/office.blend"
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    bpy.ops.wm.read_homefile(use_empty=True)  # forget everything held in memory
    bpy.ops.wm.open_mainfile(filepath=blend)
    s = bpy.context.scene.pcrecon
    bpy.context.scene.name = "renamed after reload"
    res["export_reloaded"] = sorted(bpy.ops.pcrecon.export(filepath=f"{out}/reloaded.ifc", format="IFC"))
    wall = bpy.data.objects["Wall 00"]
    n = np.asarray(wall["pcrecon_normal"], float) if "pcrecon_normal" in wall else None
    move = (-0.3 * n) if n is not None else np.array([0.0, 0.0, 0.0])
    wall.location = tuple(move)
    res["moved_wall"] = {"name": wall.name, "move": move.tolist(),
                         "children": sorted(c.name for c in wall.children)}
    doors = sorted(o.name for o in bpy.data.collections["pcrecon Doors"].objects) \
        if "pcrecon Doors" in bpy.data.collections else []
    free_doors = [d for d in doors if bpy.data.objects[d].parent is None or bpy.data.objects[d].parent != wall]
    if free_doors:
        bpy.data.objects.remove(bpy.data.objects[free_doors[0]], do_unlink=True)
    res["deleted_door"] = free_doors[0] if free_doors else None
    ceiling = next((o for o in bpy.data.collections["pcrecon model"].all_objects
                    if o.get("pcrecon_role") == "floor"), None)
    if ceiling is not None:  # a mesh edit: told, not carried
        ceiling.data.vertices[0].co.x += 0.5
    res["export_moved"] = sorted(bpy.ops.pcrecon.export(filepath=f"{out}/moved.ifc", format="IFC"))
    res["export_notes"] = s.export_notes
    mark('save, reload, export')
    # ---------------------------------------------------------------- a real scan (PCD)
    bpy.ops.wm.read_homefile(use_empty=True)
    s = bpy.context.scene.pcrecon
    s.display_budget, s.output_dir = 50_000, out + "/real"
    os.makedirs(out + "/real", exist_ok=True)
    # undo as a user has it: each operator call pushes an undo step ('EXEC_DEFAULT', True: what
    # a click does; a script's bpy.ops call in background mode pushes none)
    bpy.ops.ed.undo_push(message="pcrecon test: empty file")
    undo = {"empty": scene_state()}
    res["real_import"] = sorted(bpy.ops.pcrecon.import_scan("EXEC_DEFAULT", True, filepath=cfg["real_scan"]))
    undo["imported"] = scene_state()
    t = time.perf_counter()
    res["real_build"] = sorted(bpy.ops.pcrecon.build_model("EXEC_DEFAULT", True))
    ran("build (real scan)", t)
    undo["built"] = scene_state()
    undo["undo"] = sorted(bpy.ops.ed.undo())
    undo["after_undo"] = scene_state()  # (undo reloads the file's data: settings read anew)
    undo["export_poll_after_undo"] = bpy.ops.pcrecon.export.poll()
    undo["export_message_after_undo"] = op_error(bpy.ops.pcrecon.export, filepath=f"{out}/real/undone.ifc")
    undo["undo_again"] = sorted(bpy.ops.ed.undo())
    undo["after_second_undo"] = scene_state()
    undo["redo"] = sorted(bpy.ops.ed.redo()) + sorted(bpy.ops.ed.redo())
    undo["after_redo"] = scene_state()
    res["undo"] = undo
    s = bpy.context.scene.pcrecon
    res["real_status"] = s.status
    res["real_export"] = sorted(bpy.ops.pcrecon.export(filepath=f"{out}/real/panel.ifc", format="IFC"))
    mark('real scan build')
    # ---------------------------------------------------------------- deviation
    bpy.ops.wm.read_homefile(use_empty=True)
    s = bpy.context.scene.pcrecon
    s.display_budget, s.output_dir = 200_000, out
    bpy.ops.pcrecon.import_scan(filepath=cfg["steel_scan"])
    s.design_path, s.tolerance = cfg["design"], 0.01
    t = time.perf_counter()
    res["deviation"] = sorted(bpy.ops.pcrecon.deviation())
    res["deviation_s"] = time.perf_counter() - t
    ran("deviation", t)
    res["deviation_status"] = s.status
    dcoll = bpy.data.collections["pcrecon deviation"]
    res["deviation_objects"] = sorted(o.name for o in dcoll.objects)
    dev = bpy.data.objects["Deviation"]
    res["deviation_points"] = int(dev["pcrecon_points_shown"])
    res["members"] = [(m.global_id, m.ifc_class, m.displacement, m.object_name) for m in s.members]
    res["legend"] = s.legend
    scan = bpy.data.objects[s.scan_object]
    res["scan_registered"] = bool(scan.get("pcrecon_registered", False))
    # the registered scan lands on the deviation points (same frame): compare bounding boxes
    sc_c, dv_c = bbox_centre([scan]), bbox_centre([dev])
    res["scan_vs_deviation_centre_m"] = (sc_c - dv_c).length
    res["report_poll"] = bpy.ops.pcrecon.open_report.poll()
    if len(s.members):
        s.member_index = min(1, len(s.members) - 1)  # a click in the list
        res["selected_after_click"] = bpy.context.view_layer.objects.active.name
        res["select_op"] = sorted(bpy.ops.pcrecon.select_member(index=0))
        res["selected_after_op"] = bpy.context.view_layer.objects.active.name
    scan.hide_render = True

    def heat(px):
        # the CLI's coolwarm ramp: red end (0.71, 0.02, 0.15), blue end (0.23, 0.30, 0.75)
        return {"red": int((px[:, 0] - px[:, 2] > 0.2).sum()), "blue": int((px[:, 2] - px[:, 0] > 0.2).sum()),
                "white": int((px.min(axis=1) > 0.93).sum()), "total": len(px)}

    aim_camera(bbox_centre([dev]), (25, -30, 25))
    res["deviation_pixels"] = heat(render(f"{out}/render_deviation.png", size=(960, 720)))
    if len(s.members):  # close-up of the worst member, as a click in the list frames it
        worst = bpy.data.objects[s.members[0].object_name]
        aim_camera(bbox_centre([worst]), (2.5, -3.0, 2.5))
        res["deviation_closeup_pixels"] = heat(render(f"{out}/render_deviation_member.png"))
    mark('deviation')
    # ---------------------------------------------------------------- the other tools
    tools = {}
    for op, path, coll_name in ((bpy.ops.pcrecon.edges, cfg["edges_scan"], "pcrecon edges"),
                                (bpy.ops.pcrecon.scaffold, cfg["scaffold_scan"], "pcrecon scaffold"),
                                (bpy.ops.pcrecon.facades, cfg["facade_scan"], "pcrecon facades")):
        bpy.ops.pcrecon.import_scan(filepath=path)
        t = time.perf_counter()
        try:
            r = modal_run(ops().PCRECON_OT_edges) if coll_name == "pcrecon edges" else sorted(op())
        except RuntimeError as exc:
            r = [str(exc)]
        ran(coll_name.split()[-1], t)
        coll_t = bpy.data.collections.get(coll_name)
        tools[coll_name] = {"op": r, "status": s.status, "objects": sorted(
            (o.name, o.get("pcrecon_role", ""), len(o.data.vertices), len(o.data.edges), len(o.data.polygons))
            for o in (coll_t.objects if coll_t else []))}
    res["tools"] = tools
    mark('edges, scaffold, facades')
    # ---------------------------------------------------------------- Esc in the middle of each tool
    # The modal operator's Esc, with the job its invoke starts (a real worker process), halfway
    # through the tool's run above: how long until the operator has returned and the worker is gone
    from types import SimpleNamespace

    O = ops()
    s.output_dir = out + "/cancel"
    os.makedirs(s.output_dir, exist_ok=True)
    cancel = {}
    for tool, cls, scan in (("build", O.PCRECON_OT_build_model, cfg["office"]),
                            ("deviation", O.PCRECON_OT_deviation, cfg["steel_scan"]),
                            ("edges", O.PCRECON_OT_edges, cfg["edges_scan"]),
                            ("scaffold", O.PCRECON_OT_scaffold, cfg["scaffold_scan"]),
                            ("facades", O.PCRECON_OT_facades, cfg["facade_scan"])):
        s.scan_path = scan
        state, files, around = scene_state(), files_under(out + "/cancel"), sorted(os.listdir(out))
        reports = []
        fake = SimpleNamespace(bl_label=cls.bl_label, _end=lambda ctx: None,
                               report=lambda kind, msg: reports.append(msg))
        job = cls.make_job(fake, bpy.context)
        fake._job = job.start()
        O.ACTIVE.update(job=job, label=cls.bl_label)
        # Esc once the worker is inside its work: after its first progress report (the worker's start
        # takes 0.5-1.4 s), a little further in, never later than 30 % of the tool's run (a quick
        # build on a quiet machine is done within 1.5 s of its start)
        t0 = time.perf_counter()
        limit = t0 + min(max(0.3 * res["run_s"][tool], 1.5), 4.0)
        while job.stage == "starting" and time.perf_counter() < limit:
            time.sleep(0.02)
        time.sleep(max(0.0, min(0.1 * res["run_s"][tool], 0.5, limit - time.perf_counter())))
        at = time.perf_counter() - t0
        c = {"kind": type(job).__name__, "at_s": at, "stage": job.stage, "alive_before": job.alive}
        pid = job.proc.pid if getattr(job, "proc", None) else None
        t = time.perf_counter()
        c["answer"] = sorted(O._ModalJob.modal(fake, bpy.context, SimpleNamespace(type="ESC")))
        c["seconds"] = time.perf_counter() - t
        try:  # the worker is gone (reaped: no such process)
            os.kill(pid, 0)
            c["worker_gone"] = False
        except ProcessLookupError:
            c["worker_gone"] = True
        c["returncode"] = job.proc.returncode if pid else None
        c["busy_after"] = O.busy()
        c["scene_unchanged"] = {k: v for k, v in scene_state().items() if k != "status"} == \
            {k: v for k, v in state.items() if k != "status"}
        c["files_added"] = sorted(set(files_under(out + "/cancel")) - set(files))
        c["around_added"] = sorted(set(os.listdir(out)) - set(around))
        c["reports"] = reports
        cancel[tool] = c
    res["cancel"] = cancel
    s.output_dir = out
    mark('Esc in each tool')
    # ---------------------------------------------------------------- operators as Blender expects
    ops = sys.modules[mod + ".operators"]
    res["undo_flags"] = {c.bl_idname: "UNDO" in getattr(c, "bl_options", set()) for c in ops.classes}
    res["menus"] = {"import": ops._menu_import in bpy.types.TOPBAR_MT_file_import.draw._draw_funcs,
                    "export": ops._menu_export in bpy.types.TOPBAR_MT_file_export.draw._draw_funcs}
    jobs = sys.modules[mod + ".core.jobs"]
    import threading

    gate = threading.Event()
    running = jobs.Job(lambda progress=None: gate.wait(30)).start()
    ops.ACTIVE.update(job=running, label="Build Model")
    res["poll_while_busy"] = bpy.ops.pcrecon.edges.poll()
    res["poll_message_while_busy"] = op_error(bpy.ops.pcrecon.edges)
    gate.set()
    running.wait(10)
    res["poll_after_busy"] = bpy.ops.pcrecon.edges.poll()
    # Esc in the modal loop answers at once, while the worker is still inside a long stage
    from types import SimpleNamespace

    gate = threading.Event()
    long_job = jobs.Job(lambda progress=None: gate.wait(30)).start()
    ops.ACTIVE.update(job=long_job, label="Build Model")
    reports = []
    fake = SimpleNamespace(_job=long_job, bl_label="Build Model", _end=lambda ctx: None,
                           report=lambda kind, msg: reports.append(msg))
    t = time.perf_counter()
    answer = ops._ModalJob.modal(fake, bpy.context, SimpleNamespace(type="ESC"))
    res["esc"] = {"answer": sorted(answer), "seconds": time.perf_counter() - t, "reports": reports,
                  "worker_still_running": not long_job.done, "busy_message": ops.busy()}
    gate.set()
    long_job.wait(10)
    res["esc"]["busy_after_worker_stopped"] = ops.busy()
    mark("operators")
    s.output_dir = ext_dir  # writes inside the extension directory are refused
    res["errors"]["output_in_extension"] = op_error(bpy.ops.pcrecon.edges)
    s.output_dir = out
    s.scan_path = cfg["office"]
    # error paths: reported, not raised as Python exceptions
    res["errors"]["missing_scan"] = op_error(bpy.ops.pcrecon.import_scan, filepath=out + "/nope.laz")
    s.scan_path = out + "/nope.laz"
    res["errors"]["build_missing"] = op_error(bpy.ops.pcrecon.build_model)
    s.scan_path = cfg["office"]  # only the design missing: the error must name it
    s.design_path = out + "/nodesign.ifc"
    res["errors"]["deviation_missing"] = op_error(bpy.ops.pcrecon.deviation)
    res["ext_files_unchanged"] = files_under(ext_dir) == ext_files_before
    res["ext_files_added"] = sorted(set(files_under(ext_dir)) - set(ext_files_before))[:10]
    mark("error paths")
    # the 3.13 zip (Blender 5.1+) must not install into this Blender 5.0, nor displace the 3.11
    # extension (tried while that is enabled: refused in ~2 s; after the disable below, which
    # makes Blender re-sync the wheels, it would wait for that sync, 30-60 s)
    if cfg.get("zip_py313"):
        res["py313_install"] = op_error(bpy.ops.extensions.package_install_files, filepath=cfg["zip_py313"],
                                        repo="user_default", enable_on_install=True) or "no error"
        import tomllib

        with open(os.path.join(ext_dir, "blender_manifest.toml"), "rb") as fh:
            res["manifest_after_py313"] = tomllib.load(fh).get("blender_version_min")
        res["enabled_after_py313"] = mod in bpy.context.preferences.addons.keys()
    mark("3.13 zip refused")
    bpy.ops.preferences.addon_disable(module=mod)
    res["disabled_clean"] = not hasattr(bpy.types.Scene, "pcrecon")
    res["ops_gone"] = "PCRECON_OT_import_scan" not in dir(bpy.types)
    mark("disable")
except Exception:
    res["fatal"] = traceback.format_exc()
with open(cfg["result"], "w") as fh:
    json.dump(res, fh, indent=1, default=str)
