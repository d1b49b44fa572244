"""Operators: translate UI events into pcrecon calls; report errors, never raise.

Long jobs (build, deviation) run as modal operators: the workflow runs in a worker
thread (core.jobs.Job), a timer polls its progress into wm.progress_* and the
status line, Esc cancels, and results are applied on the main thread.  In
background mode there is no event loop (timers never fire), so ``invoke`` falls
through to ``execute``, which does the whole job synchronously.
"""

from __future__ import annotations

import os

import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .core import jobs
from .core import model as core_model
from .core import scan as core_scan

#: results of the last jobs, per scene name (Python objects cannot live in bpy props)
RESULTS: dict[str, dict] = {}


def _settings(context):
    return context.scene.pcrecon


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

    def execute(self, context):
        from .tool import scene

        s = _settings(context)
        try:
            disp = core_scan.prepare_scan(self.filepath, s.display_budget, s.color_source)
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
        s.scan_path = os.path.abspath(self.filepath)
        s.scan_object = obj.name
        s.status = f"{disp.n_total:,} points ({len(disp.xyz):,} shown)"
        self.report({"INFO"}, f"Imported {name}: {s.status}")
        return {"FINISHED"}


class _ModalJob:
    """Mixin: run ``self.make_job(context)`` modally with progress, or synchronously headless."""

    _job = None
    _timer = None

    def execute(self, context):
        try:
            job = self.make_job(context)
            result = job.run()
        except Exception as exc:
            self.report({"ERROR"}, jobs.error_message(exc))
            _settings(context).status = "failed"
            return {"CANCELLED"}
        return self._finish(context, result)

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._job = self.make_job(context).start()
        except Exception as exc:
            self.report({"ERROR"}, jobs.error_message(exc))
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()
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
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        if job.error is not None:
            self.report({"ERROR"}, jobs.error_message(job.error))
            _settings(context).status = "failed"
            return {"CANCELLED"}
        if job.cancelled:
            self.report({"WARNING"}, "cancelled")
            _settings(context).status = "cancelled"
            return {"CANCELLED"}
        return self._finish(context, job.result)


class PCRECON_OT_build_model(_ModalJob, bpy.types.Operator):
    """Reconstruct the interior (walls, floors, ceilings, doors, windows) from the scan"""

    bl_idname = "pcrecon.build_model"
    bl_label = "Build Model"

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
        outdir = bpy.path.abspath(s.output_dir) if s.output_dir else None
        return jobs.Job(build, s.scan_path, outdir=outdir, params=params, wall_thickness=s.wall_thickness)

    def _finish(self, context, model):
        from .tool import scene

        s = _settings(context)
        _store(context, "model", model)
        coll = scene.collection("pcrecon model", scene.collection())
        scene.clear_collection(coll)
        specs = core_model.meshes_from_model(model, s.wall_thickness)
        for spec in specs:
            scene.mesh_object(spec, coll)
        kinds = [o.kind for o in model.openings]
        s.status = (f"{len(model.wall_faces)} walls, {kinds.count('door')} doors, "
                    f"{kinds.count('window')} windows")
        self.report({"INFO"}, f"Built model: {s.status}")
        return {"FINISHED"}


class PCRECON_OT_export(bpy.types.Operator, ExportHelper):
    """Export the last built model (same writers as the command line)"""

    bl_idname = "pcrecon.export"
    bl_label = "Export"
    format: EnumProperty(items=[("IFC", "IFC", ""), ("DXF", "DXF", ""), ("OBJ", "OBJ", "")], default="IFC")
    filename_ext = ".ifc"
    filter_glob: StringProperty(default="*.ifc;*.dxf;*.obj", options={"HIDDEN"})

    def invoke(self, context, event):
        self.filename_ext = "." + self.format.lower()
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        model = last(context, "model")
        if model is None:
            self.report({"ERROR"}, "no model yet: run Build Model first")
            return {"CANCELLED"}
        path = bpy.path.ensure_ext(self.filepath, "." + self.format.lower())
        try:
            if self.format == "IFC":
                from pcrecon.export.ifc import write_ifc

                write_ifc(path, model, wall_thickness=_settings(context).wall_thickness)
            elif self.format == "DXF":
                from pcrecon.export.dxf import write_dxf

                write_dxf(path, model)
            else:
                from pcrecon.export.obj import write_obj

                write_obj(path, model)
        except Exception as exc:
            self.report({"ERROR"}, jobs.error_message(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Wrote {path}")
        return {"FINISHED"}


class PCRECON_OT_deviation(_ModalJob, bpy.types.Operator):
    """Register the scan to the design IFC and colour it by signed deviation per member"""

    bl_idname = "pcrecon.deviation"
    bl_label = "Compute Deviations"

    def make_job(self, context):
        from pcrecon.errors import InputFileNotFound

        s = _settings(context)
        if not s.design_path:
            raise InputFileNotFound("no design: choose a design IFC first")
        if not s.scan_path:
            raise InputFileNotFound("no scan: import a scan first (pcrecon > Import Scan)")
        try:
            from pcrecon.workflows.deviation import deviation
        except ImportError as exc:  # e.g. Blender 5.1+ (Python 3.13): no Open3D wheels
            from pcrecon.errors import MissingDependency

            raise MissingDependency(f"deviation needs Open3D, which is not available here ({exc})") from exc
        design = bpy.path.abspath(s.design_path)
        base = bpy.path.abspath(s.output_dir) if s.output_dir else os.path.dirname(s.scan_path)
        outdir = os.path.join(base, os.path.splitext(os.path.basename(s.scan_path))[0] + "_deviation")
        return jobs.Job(deviation, design, s.scan_path, outdir, tolerance=s.tolerance)

    def _finish(self, context, result):
        from .core import deviation as core_dev
        from .tool import scene

        res, files = result
        s = _settings(context)
        _store(context, "deviation", res)
        coll = scene.collection("pcrecon deviation", scene.collection())
        scene.clear_collection(coll)
        offset = core_dev.display_offset(res.design)
        for spec in core_dev.design_meshes(res.design, offset):
            obj = scene.mesh_object(spec, coll)
            obj.display_type = "WIRE"
        xyz, rgba, limit = core_dev.deviation_points(res, offset, s.display_budget)
        pts = scene.point_object("Deviation", xyz, rgba, coll)
        scene.remember_offset(pts, offset)
        pts["pcrecon_limit_m"] = limit
        s.members.clear()
        for m in core_dev.out_of_tolerance(res):
            item = s.members.add()
            item.global_id, item.ifc_class = m.guid, m.ifc_class
            item.displacement = float(max(m.max_displacement, 0.0)) if m.max_displacement == m.max_displacement else 0.0
            item.object_name = core_dev.member_object_name(m)
        s.legend = f"blue -{limit * 1000:.0f} mm, white 0, red +{limit * 1000:.0f} mm"
        s.status = (f"registration {res.registration.method}, rms {res.registration.rms * 1000:.1f} mm; "
                    f"{len(s.members)} of {len(res.members)} members out of tolerance")
        self.report({"INFO"}, s.status)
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


def _tool_outdir(s, suffix: str) -> str:
    base = bpy.path.abspath(s.output_dir) if s.output_dir else os.path.dirname(s.scan_path)
    return os.path.join(base, os.path.splitext(os.path.basename(s.scan_path))[0] + suffix)


def _need_scan(s):
    from pcrecon.errors import InputFileNotFound

    if not s.scan_path:
        raise InputFileNotFound("no scan: import a scan first (pcrecon > Import Scan)")


class _ToolJob(_ModalJob):
    """Shared finish of the edges / facades / scaffold tools: meshes into a collection."""

    collection_name = ""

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

    def make_job(self, context):
        from pcrecon.workflows.edges import run_edges

        s = _settings(context)
        _need_scan(s)
        return jobs.Job(run_edges, s.scan_path, _tool_outdir(s, "_edges"))

    def _finish(self, context, run):
        from .core import tools

        _store(context, "edges", run)
        return self._show(context, tools.edge_specs(run), f"{len(run.result.segments)} edge segments")


class PCRECON_OT_scaffold(_ToolJob, bpy.types.Operator):
    """Detect scaffolding tubes and toeboards (also writes the scan without scaffold)"""

    bl_idname = "pcrecon.scaffold"
    bl_label = "Detect Scaffold"
    collection_name = "pcrecon scaffold"

    def make_job(self, context):
        from pcrecon.workflows.scaffold import run_scaffold

        s = _settings(context)
        _need_scan(s)
        return jobs.Job(run_scaffold, s.scan_path, _tool_outdir(s, "_scaffold"))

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

    def make_job(self, context):
        from pcrecon.workflows.facades import run_facades

        s = _settings(context)
        _need_scan(s)
        fp = bpy.path.abspath(s.footprints_path) if s.footprints_path else None
        # threads, not processes: a Blender session must not fork worker interpreters
        return jobs.Job(run_facades, s.scan_path, _tool_outdir(s, "_facades"), footprints_path=fp,
                        executor="serial")

    def _finish(self, context, result):
        from .core import tools

        _store(context, "facades", result)
        return self._show(context, tools.facade_specs(result), f"{len(result.facades)} facades")


classes = [PCRECON_OT_edges, PCRECON_OT_scaffold, PCRECON_OT_facades, PCRECON_OT_import_scan, PCRECON_OT_build_model, PCRECON_OT_export, PCRECON_OT_deviation,
           PCRECON_OT_select_member]


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
