"""Operators: translate UI events into pcrecon calls; report errors, never raise.

The tools run as modal operators: the workflow runs in a worker process
(core.jobs.ProcessJob), a timer polls its progress into wm.progress_* and the
status line, Esc ends the worker at once, and results are applied on the main
thread.  In background mode there is no event loop (timers never fire), so
``invoke`` falls through to ``execute``, which runs the same worker and waits.
"""

from __future__ import annotations

import os

import bpy
import numpy as np
from bpy.props import EnumProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .core import capabilities, jobs
from .core import scan as core_scan

#: results of the last jobs, per scene name (Python objects cannot live in bpy props); the
#: built model itself lives in the .blend (see _finish of build), not here
RESULTS: dict[str, dict] = {}
#: the one job running (a second would share the two cores and Blender's data with the first)
ACTIVE: dict = {"job": None, "label": "", "last": None}
#: name of the Text datablock holding the built model (saved with the .blend)
MODEL_TEXT = "pcrecon model.json"
MODEL_COLLECTION = "pcrecon model"


def _settings(context):
    return context.scene.pcrecon


def prefs(context=None):
    """The add-on preferences (output folder, display budget); None when not registered as an add-on."""
    context = context or bpy.context
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon is not None else None


def extension_dir() -> str:
    return os.path.dirname(os.path.abspath(__file__))


def output_base(context, scan_path: str) -> str:
    """Where a tool writes: the scene's output folder, else the preferences' one, else next to
    the scan.  Never inside the extension directory (Blender replaces it on update)."""
    from pcrecon.errors import InvalidParameter

    p = prefs(context)
    chosen = _settings(context).output_dir or (p.output_dir if p is not None else "")
    base = os.path.abspath(bpy.path.abspath(chosen)) if chosen else os.path.dirname(os.path.abspath(scan_path))
    ext = extension_dir()
    if os.path.commonpath([base, ext]) == ext:
        raise InvalidParameter(f"output folder {base} is inside the extension directory; choose another "
                               f"(pcrecon panel > Output folder, or the add-on preferences)")
    return base


def display_budget(context) -> int:
    p = prefs(context)
    return _settings(context).display_budget or (p.display_budget if p is not None else 500_000)


def busy() -> str | None:
    job = ACTIVE["job"]
    if job is None:
        return None
    if job.done:
        ACTIVE["job"] = None
        return None
    if job.cancel_requested:
        return f"the cancelled {ACTIVE['label']} is still stopping (at its next stage); try again in a moment"
    return f"{ACTIVE['label']} is running (Esc cancels it)"


def _poll(cls, context, tool: str, path: str | None = None) -> bool:
    why = busy() or capabilities.missing(tool, path)
    if why:
        cls.poll_message_set(why)
        return False
    return True


def _store(context, key, value) -> None:
    RESULTS.setdefault(context.scene.name, {})[key] = value


def last(context, key):
    return RESULTS.get(context.scene.name, {}).get(key)


class PCRECON_OT_import_scan(bpy.types.Operator, ImportHelper):
    """Import a laser scan as a point object (decimated for display; the full scan stays on disk)"""

    bl_idname = "pcrecon.import_scan"
    bl_label = "Import Scan"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: StringProperty(default="*.las;*.laz;*.e57;*.ply;*.pcd;*.xyz;*.txt;*.pts;*.csv", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _poll(cls, context, "import")

    def execute(self, context):
        from .tool import scene

        s = _settings(context)
        why = capabilities.missing("import", self.filepath)
        if why:
            self.report({"ERROR"}, f"{os.path.basename(self.filepath)}: {why}")
            return {"CANCELLED"}
        try:
            disp = core_scan.prepare_scan(self.filepath, display_budget(context), s.color_source)
        except Exception as exc:  # any failure becomes a report, never a traceback
            self.report({"ERROR"}, jobs.error_message(exc))
            return {"CANCELLED"}
        coll = scene.collection()
        name = os.path.splitext(os.path.basename(self.filepath))[0]
        obj = scene.point_object(name, disp.xyz, disp.colors, coll)
        scene.remember_offset(obj, disp.scene_offset)
        obj["pcrecon_scan_path"] = os.path.abspath(self.filepath)
        obj["pcrecon_points_total"] = disp.n_total
        obj["pcrecon_color_source"] = disp.color_source
        scene.show_attribute_colours(context)
        s.scan_path = os.path.abspath(self.filepath)
        s.scan_object = obj.name
        s.status = f"{disp.n_total:,} points ({len(disp.xyz):,} shown)"
        self.report({"INFO"}, f"Imported {name}: {s.status}")
        return {"FINISHED"}


class _ModalJob:
    """Mixin: run ``self.make_job(context)`` modally with progress, or synchronously headless."""

    _job = None
    _timer = None

    tool = ""

    @classmethod
    def poll(cls, context):
        return _poll(cls, context, cls.tool)

    def execute(self, context):
        job = None
        try:
            job = self.make_job(context)
            ACTIVE.update(job=job, label=self.bl_label)
            result = job.run()
        except Exception as exc:
            self.report({"ERROR"}, jobs.error_message(exc))
            _settings(context).status = "failed"
            return {"CANCELLED"}
        finally:
            ACTIVE.update(job=None, last=job)
        return self._finish(context, result)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._job = self.make_job(context).start()
        except Exception as exc:
            self.report({"ERROR"}, jobs.error_message(exc))
            return {"CANCELLED"}
        ACTIVE.update(job=self._job, label=self.bl_label)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            # a worker process ends here and now (its temporary outputs removed); a thread
            # worker stops at its next stage boundary (busy() says so meanwhile).  Nothing of
            # the job reaches the scene: results are applied only when a job finished.
            job.cancel()
            self._end(context)
            self.report({"WARNING"}, f"{self.bl_label} cancelled")
            _settings(context).status = "cancelled"
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        wm = context.window_manager
        wm.progress_update(int(job.fraction * 100))
        status = f"pcrecon: {job.stage} ({job.fraction * 100:.0f} %) - Esc to cancel"
        _settings(context).status = status
        if context.workspace is not None:
            context.workspace.status_text_set(status)
        if not job.done:
            return {"RUNNING_MODAL"}
        self._end(context)
        if job.error is not None:
            self.report({"ERROR"}, jobs.error_message(job.error))
            _settings(context).status = "failed"
            return {"CANCELLED"}
        if job.cancelled:
            self.report({"WARNING"}, "cancelled")
            _settings(context).status = "cancelled"
            return {"CANCELLED"}
        return self._finish(context, job.result)

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)


class PCRECON_OT_build_model(_ModalJob, bpy.types.Operator):
    """Reconstruct the interior (walls, floors, ceilings, doors, windows) from the scan"""

    bl_idname = "pcrecon.build_model"
    bl_label = "Build Model"
    bl_options = {"REGISTER", "UNDO"}
    tool = "build"

    def make_job(self, context):
        from pcrecon.errors import InputFileNotFound
        from pcrecon.workflows.build import build

        s = _settings(context)
        if not s.scan_path:
            raise InputFileNotFound("no scan: import a scan first (pcrecon > Import Scan)")
        params = {}
        if s.grid_size > 0:
            params.update(grid_xy=s.grid_size, grid_yz=s.grid_size, grid_xz=s.grid_size)
        if not s.detect_openings:
            params["openings"] = False
        outdir = output_base(context, s.scan_path)
        self._outdir = outdir
        return jobs.make(build, s.scan_path, outdir=outdir, params=params, wall_thickness=s.wall_thickness,
                         watch=[outdir])

    def _finish(self, context, model):
        from .tool import scene

        s = _settings(context)
        from pcrecon.building.model import Building

        if isinstance(model, Building):
            scene.show_building(model, MODEL_TEXT, MODEL_COLLECTION)
        else:
            scene.show_model(model, s.wall_thickness, MODEL_TEXT, MODEL_COLLECTION)
        scan = bpy.data.objects.get(s.scan_object)
        if scan is not None:  # the scan's ceiling points would close the room again
            scan.hide_render = True
            if scan.name in context.view_layer.objects:
                scan.hide_set(True)
        scene.show_attribute_colours(context)
        RESULTS.setdefault(context.scene.name, {})["report"] = os.path.join(self._outdir, "plan.png") \
            if hasattr(self, "_outdir") else ""
        kinds = [o.kind for o in model.openings]
        if isinstance(model, Building):
            s.status = (f"{len(model.storeys)} storeys, {len(model.rooms)} rooms, {len(model.walls)} walls, "
                        f"{kinds.count('door')} doors, {kinds.count('window')} windows")
        else:
            s.status = (f"{len(model.wall_faces)} walls, {kinds.count('door')} doors, "
                        f"{kinds.count('window')} windows")
        self.report({"INFO"}, f"Built model: {s.status} (scan hidden: the eye in the Outliner shows it)")
        return {"FINISHED"}


class PCRECON_OT_export(bpy.types.Operator, ExportHelper):
    """Export the model as the scene shows it (objects of the 'pcrecon model' collection; same writers as the CLI)"""

    bl_idname = "pcrecon.export"
    bl_label = "Export"
    format: EnumProperty(items=[("IFC", "IFC", ""), ("DXF", "DXF", ""), ("OBJ", "OBJ", "")], default="IFC")
    filename_ext = ".ifc"
    filter_glob: StringProperty(default="*.ifc;*.dxf;*.obj", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        if bpy.data.texts.get(MODEL_TEXT) is None:
            cls.poll_message_set("no model in this file: run Build Model first")
            return False
        return _poll(cls, context, "export")

    def invoke(self, context, event):
        self.filename_ext = "." + self.format.lower()
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        from .tool import scene

        model, notes = scene.scene_model(MODEL_TEXT, MODEL_COLLECTION)
        if model is None:
            self.report({"ERROR"}, notes[0])
            return {"CANCELLED"}
        path = bpy.path.ensure_ext(self.filepath, "." + self.format.lower())
        if os.path.commonpath([os.path.abspath(path), extension_dir()]) == extension_dir():
            self.report({"ERROR"}, f"{path}: inside the extension directory; choose another folder")
            return {"CANCELLED"}
        thickness = _settings(context).wall_thickness
        try:
            if self.format == "IFC":
                from pcrecon.export.ifc import write_ifc

                # dated like the CLI's model.ifc: the scan file's time (the same bytes for the same scan)
                scan = _settings(context).scan_path
                write_ifc(path, model, wall_thickness=thickness,
                          source=scan if scan and os.path.isfile(scan) else None)
            elif self.format == "DXF":
                from pcrecon.export.dxf import write_dxf

                write_dxf(path, model)
            else:
                from pcrecon.export.obj import write_obj

                write_obj(path, model)
        except Exception as exc:
            self.report({"ERROR"}, jobs.error_message(exc))
            return {"CANCELLED"}
        for note in notes:
            self.report({"WARNING"}, note)
        _settings(context).export_notes = "; ".join(notes)
        self.report({"INFO"}, f"Wrote {path}")
        return {"FINISHED"}


def _frame(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m


class PCRECON_OT_deviation(_ModalJob, bpy.types.Operator):
    """Register the scan to the design IFC and colour it by signed deviation per member"""

    bl_idname = "pcrecon.deviation"
    bl_label = "Compute Deviations"
    bl_options = {"REGISTER", "UNDO"}
    tool = "deviation"

    def make_job(self, context):
        from pcrecon.errors import InputFileNotFound

        s = _settings(context)
        if not s.design_path:
            raise InputFileNotFound("no design: choose a design IFC first")
        if not s.scan_path:
            raise InputFileNotFound("no scan: import a scan first (pcrecon > Import Scan)")
        from pcrecon.workflows.deviation import deviation

        design = bpy.path.abspath(s.design_path)
        outdir = os.path.join(output_base(context, s.scan_path),
                              os.path.splitext(os.path.basename(s.scan_path))[0] + "_deviation")
        return jobs.make(deviation, design, s.scan_path, outdir, tolerance=s.tolerance, watch=[outdir])

    def _finish(self, context, result):
        from .core import deviation as core_dev
        from .tool import scene

        res, files = result
        s = _settings(context)
        _store(context, "deviation", res)
        _store(context, "report", str(files.get("report.html", "")) if isinstance(files, dict) else "")
        coll = scene.collection("pcrecon deviation", scene.collection())
        scene.clear_collection(coll)
        offset = core_dev.display_offset(res.design)
        for spec in core_dev.design_meshes(res.design, offset):
            obj = scene.mesh_object(spec, coll)
            obj.display_type = "WIRE"  # the design as a reference outline over the coloured points
            obj.hide_render = True  # (Workbench renders ignore WIRE: a solid beam would hide them)
        xyz, rgba, limit = core_dev.deviation_points(res, offset, display_budget(context))
        pts = scene.point_object("Deviation", xyz, rgba, coll)
        scene.remember_offset(pts, offset)
        pts["pcrecon_limit_m"] = limit
        # the imported scan follows the registration into the design frame (display offset)
        scan = bpy.data.objects.get(s.scan_object)
        if scan is not None and "pcrecon_offset" in scan:
            m = _frame(-offset) @ np.asarray(res.registration.transform, float) @ _frame(list(scan["pcrecon_offset"]))
            import mathutils

            scan.matrix_world = mathutils.Matrix(m.tolist())  # rows
            scan["pcrecon_registered"] = True
        s.members.clear()
        for worst, m in core_dev.out_of_tolerance_rows(res):
            item = s.members.add()
            item.global_id, item.ifc_class = m.guid, m.ifc_class
            item.displacement = float(worst)
            item.object_name = core_dev.member_object_name(m)
        s.legend = f"blue -{limit * 1000:.0f} mm, white 0, red +{limit * 1000:.0f} mm"
        s.status = (f"registration {res.registration.method}, rms {res.registration.rms * 1000:.1f} mm; "
                    f"{len(s.members)} of {len(res.members)} members out of tolerance")
        scene.show_attribute_colours(context)
        self.report({"INFO"}, s.status)
        return {"FINISHED"}


class PCRECON_OT_open_report(bpy.types.Operator):
    """Open the last report (deviation: report.html; build: plan.png) in the system's viewer"""

    bl_idname = "pcrecon.open_report"
    bl_label = "Open Report"

    @classmethod
    def poll(cls, context):
        path = last(context, "report")
        if not path or not os.path.exists(path):
            cls.poll_message_set("no report yet: run Build Model or Compute Deviations")
            return False
        return True

    def execute(self, context):
        path = last(context, "report")
        bpy.ops.wm.url_open(url="file://" + os.path.abspath(path))
        self.report({"INFO"}, f"Opened {path}")
        return {"FINISHED"}


class PCRECON_OT_select_member(bpy.types.Operator):
    """Select and frame a design member from the deviation list"""

    bl_idname = "pcrecon.select_member"
    bl_label = "Select Member"
    index: IntProperty(default=-1)

    def execute(self, context):
        from .tool import scene

        s = _settings(context)
        i = self.index if self.index >= 0 else s.member_index
        if not (0 <= i < len(s.members)):
            self.report({"ERROR"}, "no member at that position of the list")
            return {"CANCELLED"}
        obj = bpy.data.objects.get(s.members[i].object_name)
        if obj is None:
            self.report({"ERROR"}, f"object of member {s.members[i].global_id} is gone")
            return {"CANCELLED"}
        s.member_index = i
        scene.select_and_frame(obj)
        return {"FINISHED"}


def _tool_outdir(context, suffix: str) -> str:
    s = _settings(context)
    return os.path.join(output_base(context, s.scan_path), os.path.splitext(os.path.basename(s.scan_path))[0] + suffix)


def _need_scan(s):
    from pcrecon.errors import InputFileNotFound

    if not s.scan_path:
        raise InputFileNotFound("no scan: import a scan first (pcrecon > Import Scan)")


class _ToolJob(_ModalJob):
    """Shared finish of the edges / facades / scaffold tools: meshes into a collection."""

    collection_name = ""
    bl_options = {"REGISTER", "UNDO"}

    def _show(self, context, specs, summary: str):
        from .tool import scene

        coll = scene.collection(self.collection_name, scene.collection())
        scene.clear_collection(coll)
        for spec in specs:
            scene.mesh_object(spec, coll)
        _settings(context).status = summary
        self.report({"INFO"}, summary)
        return {"FINISHED"}


class PCRECON_OT_edges(_ToolJob, bpy.types.Operator):
    """Line frame of the scan as 3D edges (also written as edges.dxf)"""

    bl_idname = "pcrecon.edges"
    bl_label = "Extract Edges"
    collection_name = "pcrecon edges"
    tool = "edges"

    def make_job(self, context):
        from pcrecon.workflows.edges import run_edges

        _need_scan(_settings(context))
        outdir = _tool_outdir(context, "_edges")
        return jobs.make(run_edges, _settings(context).scan_path, outdir, watch=[outdir])

    def _finish(self, context, run):
        from .core import tools

        _store(context, "edges", run)
        return self._show(context, tools.edge_specs(run), f"{len(run.result.segments)} edge segments")


class PCRECON_OT_scaffold(_ToolJob, bpy.types.Operator):
    """Detect scaffolding tubes and toeboards (also writes the scan without scaffold)"""

    bl_idname = "pcrecon.scaffold"
    bl_label = "Detect Scaffold"
    collection_name = "pcrecon scaffold"
    tool = "scaffold"

    def make_job(self, context):
        from pcrecon.workflows.scaffold import run_scaffold

        _need_scan(_settings(context))
        outdir = _tool_outdir(context, "_scaffold")
        return jobs.make(run_scaffold, _settings(context).scan_path, outdir, watch=[outdir])

    def _finish(self, context, summary):
        from .core import tools

        _store(context, "scaffold", summary)
        return self._show(context, tools.scaffold_specs(summary["result"]),
                          f"{summary['tubes']} tubes, {summary['toeboards']} toeboards")


class PCRECON_OT_facades(_ToolJob, bpy.types.Operator):
    """Recognize facade planes and cylinders (optionally per building footprint)"""

    bl_idname = "pcrecon.facades"
    bl_label = "Recognize Facades"
    collection_name = "pcrecon facades"
    tool = "facades"

    def make_job(self, context):
        from pcrecon.workflows.facades import run_facades

        s = _settings(context)
        _need_scan(s)
        fp = bpy.path.abspath(s.footprints_path) if s.footprints_path else None
        # serial inside the one worker process: the job's process is the unit Esc ends
        outdir = _tool_outdir(context, "_facades")
        return jobs.make(run_facades, s.scan_path, outdir, footprints_path=fp, executor="serial", watch=[outdir])

    def _finish(self, context, result):
        from .core import tools

        _store(context, "facades", result)
        return self._show(context, tools.facade_specs(result), f"{len(result.facades)} facades")


def _menu_import(self, context):
    self.layout.operator(PCRECON_OT_import_scan.bl_idname, text="Laser Scan (pcrecon: LAS/LAZ/E57/PLY/PCD)")


def _menu_export(self, context):
    for fmt in ("IFC", "DXF", "OBJ"):
        self.layout.operator(PCRECON_OT_export.bl_idname, text=f"pcrecon Model ({fmt})").format = fmt


classes = [PCRECON_OT_edges, PCRECON_OT_scaffold, PCRECON_OT_facades, PCRECON_OT_import_scan, PCRECON_OT_build_model,
           PCRECON_OT_export, PCRECON_OT_deviation, PCRECON_OT_select_member, PCRECON_OT_open_report]


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    job = ACTIVE["job"]
    if job is not None:
        job.cancel()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
