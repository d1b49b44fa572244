"""``build``: scan -> Manhattan interior model -> OBJ, DXF, report, plan, IFC.

:func:`build` reads the scan (:func:`pcrecon.io.read`) unless given a cloud,
runs :func:`pcrecon.manhattan.reconstruct.reconstruct` and writes every output
into one directory atomically (:func:`pcrecon.io.atomic.atomic_dir`): either
all outputs appear, or none (a failed run never leaves a half-written OUTDIR).
An exporter that is not installed in this version is skipped with a note in
``report.json`` (``extra.skipped``).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
import time
from pathlib import Path

from pcrecon.errors import InvalidParameter, about
from pcrecon.model import BuildingModel
from pcrecon.progress import Progress, report

#: output file -> (module, function)
OUTPUTS = {
    "model.obj": ("pcrecon.export.obj", "write_obj"),
    "wireframe.dxf": ("pcrecon.export.dxf", "write_dxf"),
    "plan.png": ("pcrecon.export.plan", "write_plan"),
    "model.ifc": ("pcrecon.export.ifc", "write_ifc"),
}


def default_outdir(path: str | os.PathLike) -> Path:
    """``/data/room.laz`` -> ``/data/room_bim``."""
    p = Path(path)
    return p.with_name(p.stem + "_bim")


#: writer processes: outputs each one writes, and the libraries it imports while
#: the main process reconstructs.  Only the IFC writer has one: ifcopenshell
#: takes ~0.2 s of CPU to import, its writing ~40 ms.  The main process writes
#: the rest while the IFC writer writes: plan.png (~20-40 ms; OpenCV is loaded
#: there already), model.obj and wireframe.dxf (~2 ms each, no library to load:
#: see :mod:`pcrecon.export.dxf`).
_WRITER_GROUPS = (
    (("model.ifc",), ("ifcopenshell", "pcrecon.export.ifc")),
)


def _die_with_parent() -> None:
    # A writer waits on its task queue, whose other end it holds itself: if
    # the build process is killed (SIGKILL, the OOM killer) the queue never
    # closes and the writer would wait forever.  Linux ends it with its parent.
    try:
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL))
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        pass


def _writer_init(modules) -> None:
    import signal

    _die_with_parent()
    # Ctrl-C reaches the whole process group: the build process reports it (one
    # line) and shuts its writers down; a writer printing its own KeyboardInterrupt
    # traceback would only add noise.  SIGTERM ends a writer silently (the CLI's
    # handler, inherited by the fork, would raise in it).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})  # (forked while deferred)
    if os.getppid() == 1:  # (the parent died before the line above)
        os._exit(1)
    _preload(modules)


def _preload(modules) -> None:
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            pass  # the writer reports what is missing when it runs


def _ready() -> bool:
    return True


class _Writers:
    """Writer processes forked before the scan is read (Linux only).

    Each imports its libraries (ifcopenshell: about 0.2 s of CPU) while the
    main process reads and reconstructs, then writes its outputs from the
    pickled :class:`BuildingModel` while the main process writes the others
    and the report.
    Forked early, the children share none of the scan's memory.
    """

    def __init__(self, names) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        from pcrecon.signals import signals_deferred

        ctx = multiprocessing.get_context("fork")
        self.pools = []
        for outputs, modules in _WRITER_GROUPS:
            if not set(outputs) & set(names):
                continue  # (e.g. --no-ifc: no process importing ifcopenshell beside the build)
            pool = ProcessPoolExecutor(1, mp_context=ctx, initializer=_writer_init, initargs=(modules,))
            with signals_deferred():  # (a Ctrl-C raised inside a fork handler would be lost)
                pool.submit(_ready)  # start the process (and its imports) now
            self.pools.append((outputs, pool))

    def close(self, abort: bool = False) -> None:
        """Join the writers; ``abort`` (the build failed or was interrupted) ends them first.

        A writer may still be importing ifcopenshell (~0.8 s) when a bad input is
        refused: waiting for it would only delay the refusal.
        """
        for _, pool in self.pools:
            if abort:
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()
            pool.shutdown(wait=True, cancel_futures=True)


def _write_outputs(names, tmp: Path, model: BuildingModel, options: dict) -> tuple[list, list]:
    """Write the named outputs into ``tmp``; returns (written, skipped)."""
    written, skipped = [], []
    for name in names:
        module, func = OUTPUTS[name]
        fn = _exporter(module, func)
        if fn is None:
            skipped.append(f"{name}: {module}.{func} is not available in this version")
            continue
        if name == "model.ifc":
            fn(tmp / name, model, **options)
        else:
            fn(tmp / name, model)
        written.append(name)
    return written, skipped


def _exporter(module: str, func: str):
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            return None
        raise
    return getattr(mod, func, None)


def build(path_or_cloud, outdir: str | os.PathLike | None = None, params: dict | None = None,
          progress: Progress | None = None, ifc: bool = True, schema: str = "IFC4",
          wall_thickness: float = 0.2, write: bool = True, processes: bool = False,
          stations=None, ifc_options: dict | None = None, single_room: bool | None = None,
          scheduler: str | None = None):
    """Reconstruct a Manhattan interior, or a whole building, and write its outputs.

    A scan of one storey holding one room goes the single-room path
    (:func:`pcrecon.manhattan.reconstruct.reconstruct`, unchanged); a scan of
    several rooms or storeys gives a :class:`pcrecon.building.model.Building`
    (:func:`pcrecon.building.reconstruct.reconstruct_building`), written under
    the same output names.  :func:`reconstruct_scan` decides and says why in
    ``stats["path"]``.

    Parameters
    ----------
    path_or_cloud : str, PathLike or PointCloud
        A scan file (any format :func:`pcrecon.io.read` knows) or a cloud.
    outdir : str or PathLike, optional
        Output directory; default ``<scan stem>_bim/`` next to the scan.  Required
        when a cloud is given and ``write`` is true.
    params : dict, optional
        Reconstruction parameters (see :data:`pcrecon.manhattan.params.DEFAULTS`).
    progress : callable(stage, fraction), optional
    ifc : bool
        Also write ``model.ifc``.
    schema : {"IFC4", "IFC2X3"}
    wall_thickness : float, metres
        Wall thickness of the IFC walls (placed outside the interior faces).
    write : bool
        False: reconstruct only (no files).
    processes : bool
        Write the outputs in forked writer processes started before reading
        (Linux; what the CLI does).  Not for embedding applications such as
        Blender, where forking the host process is unsafe: they write in-process.
    stations : (k, 3) array, path of a stations file, False or None
        Scanner positions in the scan's global frame (a file as
        :func:`pcrecon.io.stations.read_stations` reads it); None: the scan
        file's own (E57 poses, PCD VIEWPOINT: :func:`pcrecon.io.read_scan`), else
        estimated from the scan; False: always estimated.  Where known stations came
        from is reported (``stats["stations"]["from"]``).  The room's floor and
        ceiling are the planes the stations stand between (see
        :mod:`pcrecon.manhattan.stations`).
    ifc_options : dict, optional
        More keyword parameters of :func:`pcrecon.export.ifc.write_ifc` (``crs``, ``datum``, ...).
    single_room : bool, optional
        True: always the single-room path (today's, without the storey and room
        split: a large open-plan room whose furniture could look like partitions);
        None: decided from the scan.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): a building's room
        jobs run on that cluster, with the same outputs (see
        :mod:`pcrecon.building.jobs`); checked before anything is read or written.
        A single room is one job and runs here.  Default: threads of this process.

    Returns
    -------
    BuildingModel or Building
        ``model.stats["outputs"]`` lists the files written, ``model.stats["timing"]``
        includes ``read`` and ``write``.
    """
    import numpy as np

    from pcrecon.cloud import PointCloud

    if schema not in ("IFC4", "IFC2X3"):
        raise InvalidParameter(f"schema must be IFC4 or IFC2X3, got '{schema}'")
    if not (0 < float(wall_thickness) <= 2.0):
        raise InvalidParameter(f"wall thickness must be in (0, 2] metres, got {wall_thickness}")
    seed = (params or {}).get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32:
        raise InvalidParameter(f"seed must be an integer in 0..{2**32 - 1}, got {seed!r}")
    if scheduler is not None:
        from pcrecon.cluster import import_distributed, probe

        import_distributed("omit --scheduler")
        probe(scheduler)  # (a wrong address: one line now, not after the scan is read)
    t0 = time.perf_counter()
    names = [n for n in OUTPUTS if ifc or n != "model.ifc"]
    is_path = not isinstance(path_or_cloud, PointCloud)
    if is_path:
        from pcrecon import io

        io.check_file(path_or_cloud)  # (what a header claims, before a writer process is started)
    claim = contextlib.nullcontext()
    if write:
        if outdir is None and is_path:
            outdir = default_outdir(path_or_cloud)
        if outdir is not None:
            # before any work: the folder can be written, no input is among the files
            # replaced (the whole set, model.ifc too when --no-ifc), no other run there
            claim = claim_outputs(outdir, inputs=[path_or_cloud] if is_path else [],
                                  outputs=list(OUTPUTS) + ["report.json"])
    with about(path_or_cloud if is_path else None), claim:
        writers = _Writers(names) if (processes and write and sys.platform.startswith("linux")) else None
        ok = False
        try:
            model = _build(path_or_cloud, outdir, params, progress, ifc, names, schema, wall_thickness, write,
                           writers, t0, stations, ifc_options, single_room, scheduler)
            ok = True
            return model
        finally:
            if writers is not None:
                writers.close(abort=not ok)


#: libraries the reconstruction needs, imported on a thread while the scan is read
_RECONSTRUCTION_IMPORTS = ("pykdtree.kdtree", "cv2", "manifold3d", "pcrecon.manhattan.reconstruct",
                           "pcrecon.manhattan.openings")


def _note_stations(model, scan) -> None:
    """Say in the report where known stations came from (nothing when there were none,
    so a scan without stations reports as before)."""
    if scan.stations is None:
        return
    st = model.stats.get("stations")
    if isinstance(st, dict) and not st.get("estimated", True):
        st["from"] = scan.stations_from
    else:
        model.stats["stations_from"] = scan.stations_from


def _build(path_or_cloud, outdir, params, progress, ifc, names, schema, wall_thickness, write, writers, t0,
           stations=None, ifc_options=None, single_room=None, scheduler=None):
    import threading

    from pcrecon.cloud import PointCloud

    # Reading is mostly numpy work that releases the GIL: the imports of the
    # next stages (~0.2 s) overlap with it instead of following it.
    prefetch = threading.Thread(target=_preload, args=(_RECONSTRUCTION_IMPORTS,), daemon=True)
    prefetch.start()

    from pcrecon.io.scan import read_scan

    if isinstance(path_or_cloud, PointCloud):
        source = path_or_cloud.source
    else:
        report(progress, "reading scan", 0.0)
        source = str(path_or_cloud)
    # the reconstruction uses coordinates only: skip decoding attributes.  The stations
    # (given, a stations file, E57 poses, PCD VIEWPOINT) come with the scan, in its frame.
    scan = read_scan(path_or_cloud, stations, xyz_only=True)
    cloud = scan.cloud
    t_read = time.perf_counter() - t0
    if write and outdir is None:
        if source is None:
            raise InvalidParameter("build() of an in-memory cloud needs outdir= (or write=False)")
        outdir = default_outdir(source)

    def sub(stage: str, frac: float) -> None:
        report(progress, stage, 0.05 + 0.75 * frac)

    # Not joined first: the reconstruction starts on numpy-only work (samples,
    # the pose search's start) while the prefetch thread finishes; a module it
    # needs that is still being imported there is waited for by the import
    # system's per-module lock.
    model = reconstruct_scan(cloud, params=params, progress=sub, stations=scan.stations,
                             single_room=single_room, scheduler=scheduler)
    _note_stations(model, scan)
    prefetch.join()
    model.stats["timing"]["read"] = t_read
    if not write:
        return model

    t1 = time.perf_counter()
    outdir = Path(outdir)
    skipped: list = []
    written: list = []
    options = {"schema": schema, "wall_thickness": wall_thickness}
    # the IFC's date is the scan file's (deterministic: the same input gives the same bytes)
    options.update({"source": source if source and os.path.isfile(source) else None, **(ifc_options or {})})
    with atomic_dir(outdir) as tmp:
        if writers is None:
            for k, name in enumerate(names):
                report(progress, f"writing {name}", 0.8 + 0.04 * k)
                w, sk = _write_outputs([name], tmp, model, options)
                written += w
                skipped += sk
        else:
            report(progress, "writing " + ", ".join(names), 0.8)
            futures = [pool.submit(_write_outputs, [n for n in outs if n in names], tmp, model, options)
                       for outs, pool in writers.pools]
            grouped = {n for outs, _ in writers.pools for n in outs}
            from concurrent.futures import wait

            try:
                w, sk = _write_outputs([n for n in names if n not in grouped], tmp, model, options)
            finally:
                # every writer finishes before a failure is raised: atomic_dir then
                # removes a temporary directory nobody writes into any more
                wait(futures)
            written += w
            skipped += sk
            for fut in futures:
                w, sk = fut.result()  # a writer's exception is raised here: atomic_dir discards tmp
                written += w
                skipped += sk
            written.sort(key=names.index)
        model.stats["timing"]["write"] = time.perf_counter() - t1
        model.stats["timing"]["end_to_end"] = time.perf_counter() - t0
        model.stats["outputs"] = written + ["report.json"]
        extra = {"input": source, "outdir": str(outdir.resolve()), "outputs": model.stats["outputs"],
                 "skipped": skipped, "ifc": _ifc_extra(model, options) if ifc else None}
        fn = _exporter("pcrecon.export.report", "write_report")
        if fn is None:
            import json

            (tmp / "report.json").write_text(json.dumps({"skipped": skipped}, indent=1))
        else:
            fn(tmp / "report.json", model, extra=extra)
    report(progress, "done", 1.0)
    return model


def reconstruct_scan(cloud, params: dict | None = None, progress=None, stations=None, single_room: bool | None = None,
                     scheduler: str | None = None):
    """One room (:class:`BuildingModel`) or a whole building (:class:`~pcrecon.building.model.Building`).

    The storeys and rooms are found first (:func:`pcrecon.building.reconstruct.plan_building`);
    one storey with one room, or a scan whose storeys cannot be decided (the
    single-room method then gives its own answer or its own refusal), goes
    :func:`pcrecon.manhattan.reconstruct.reconstruct` on the whole cloud exactly
    as before.  ``stats["path"]`` says which path was taken and why.  ``scheduler``: a
    Dask scheduler's address, where a building's room jobs run (see
    :func:`~pcrecon.building.reconstruct.reconstruct_building`).
    """
    from pcrecon.building import params as bprm
    from pcrecon.errors import PcreconError
    from pcrecon.manhattan.reconstruct import MIN_POINTS, reconstruct

    _, room_params = bprm.split(params)
    if single_room:
        path = {"decision": "single room", "reason": "asked for (single_room=True)"}
    elif len(cloud.xyz) < MIN_POINTS:
        path = {"decision": "single room", "reason": f"fewer than {MIN_POINTS} points"}
    else:
        from pcrecon.building.reconstruct import plan_building, reconstruct_building, with_assignment

        try:
            plan = plan_building(cloud.xyz, params, stations)
        except PcreconError as exc:
            path = {"decision": "single room", "reason": f"storeys and rooms undecided ({exc})"}
        else:
            path = {"decision": "single room", "reason": "one storey holding one room",
                    "storeys": len(plan.storeys), "rooms": plan.n_rooms, "timing": plan.stats["timing"]}
            if not plan.single and len(plan.storeys) == 1:
                plan = with_assignment(plan, cloud.xyz)  # (kept: the building path reuses it)
            few = _rooms_too_small(plan, MIN_POINTS)
            if few:
                # (the building path would leave those out as unmodellable: one room remains)
                path["reason"] = (f"one storey holding one room with enough points to model ({few} more "
                                  f"region(s) of fewer than {MIN_POINTS} points)")
            elif not plan.single:
                building = reconstruct_building(cloud, params, progress, stations, plan=plan, scheduler=scheduler)
                building.stats["path"] = {**path, "decision": "building",
                                          "reason": f"{len(plan.storeys)} storey(s), {plan.n_rooms} room(s)"}
                return building
    model = reconstruct(cloud, params=room_params or params, progress=progress, stations=stations)
    model.stats["path"] = path
    return model


def _rooms_too_small(plan, min_points: int) -> int:
    """How many rooms besides one are too small for the room method (fewer than ``min_points``)
    when ``plan`` (its points assigned) is one storey of which exactly one room has enough
    points; else 0."""
    import numpy as np

    if plan.single or len(plan.storeys) != 1 or plan.room_of is None:
        return 0
    room_of = plan.room_of
    counts = np.bincount(room_of[room_of >= 0], minlength=plan.n_rooms)
    big = int(np.count_nonzero(counts >= min_points))
    return len(counts) - big if big == 1 else 0


def _ifc_extra(model, options) -> dict:
    """report.json's ``ifc``: schema, wall thickness, and how the model is georeferenced."""
    crs = options.get("crs") or model.crs
    frame = (f"georeferenced: IfcMapConversion to {crs}" if crs else
             "local engineering frame: no CRS is known, so no IfcMapConversion; the offset is in "
             "Pcrecon_LocalFrame on the IfcSite (give --crs EPSG:<code> to georeference)")
    return {"schema": options["schema"], "wall_thickness": options["wall_thickness"], "crs": crs,
            "georeferencing": frame, "datum": options.get("datum", 0.0)}


from pcrecon.io.atomic import atomic_dir, claim_outputs  # noqa: E402  (light module, kept at the end for clarity)
