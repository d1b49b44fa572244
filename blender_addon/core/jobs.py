"""Run a pcrecon workflow without freezing Blender's UI, and cancel it at once.

A :class:`ProcessJob` (what the operators use, :func:`make`) runs the workflow in a child
interpreter (``worker.py``, Blender's own Python with the parent's module path): Esc ends that
process within :data:`TERM_GRACE_S` + a kill, whatever stage it is in (deviation's member stage
reports no progress for up to two minutes on a loaded machine, inside numba and Open3D: a flag
checked between stages answered that late), and the temporary outputs a killed worker leaves
are removed.  The scene is only
changed when a job has finished (the operator applies the result on the main thread; bpy is not
thread-safe), so a cancelled job leaves it as it was.

A :class:`Job` runs the workflow in a thread instead; its progress callback raises
:class:`pcrecon.progress.Cancelled` once cancelled, so it stops at the next stage boundary.  It
is the fallback where Blender has no separate Python executable to start.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

#: seconds a worker gets after SIGTERM to remove its temporaries itself (its ``finally``
#: blocks) before it is killed: it answers at once unless it is inside a long C call
TERM_GRACE_S = 0.4


class Job:
    """A workflow call with progress, cancellation and captured result/error."""

    def __init__(self, fn: Callable[..., Any], *args, **kwargs) -> None:
        self._fn, self._args, self._kwargs = fn, args, kwargs
        self.stage = "waiting"
        self.fraction = 0.0
        self.result: Any = None
        self.error: BaseException | None = None
        self.cancelled = False
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        #: (seconds since the start, stage, fraction) of every progress report: the gaps between
        #: them are how late a cancel checked between stages would answer (BENCHMARKS.md)
        self.history: list[tuple[float, str, float]] = []
        self._t0 = time.perf_counter()

    def _record(self, stage: str, fraction: float) -> None:
        self.stage, self.fraction = stage, float(fraction)
        self.history.append((time.perf_counter() - self._t0, stage, self.fraction))

    # progress callback handed to the workflow
    def progress(self, stage: str, fraction: float) -> None:
        from pcrecon.progress import Cancelled

        self._record(stage, fraction)
        if self._cancel.is_set():
            raise Cancelled(stage)

    def run(self) -> Any:
        """Run in the calling thread; returns the result or raises the error."""
        self._target()
        if self.error is not None:
            raise self.error
        return self.result

    def _target(self) -> None:
        from pcrecon.progress import Cancelled

        try:
            self.result = self._fn(*self._args, progress=self.progress, **self._kwargs)
            self.stage, self.fraction = "done", 1.0
        except Cancelled:
            self.cancelled = True
            self.stage = "cancelled"
        except BaseException as exc:  # reported to the user by the operator
            self.error = exc
            self.stage = "failed"
        finally:
            self._done.set()

    def start(self) -> "Job":
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._target, name="pcrecon-job", daemon=True)
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)


class WorkerFailed(Exception):
    """The worker process ended without a result (crashed, or killed from outside)."""


def python_executable() -> str | None:
    """The Python interpreter to start workers with, or None (Blender's own binary, no Python)."""
    exe = sys.executable or ""
    if os.path.basename(exe).lower().startswith("python") and os.path.isfile(exe):
        return exe
    return None


class ProcessJob(Job):
    """A workflow call in a child interpreter: same interface as :class:`Job`.

    ``watch``: the output folders the workflow writes into.  A worker killed mid-write leaves
    the workflow's temporary siblings (``.NAME.*.tmp``) and lock (``.NAME.pcrecon-lock``, see
    :mod:`pcrecon.io.atomic`) there; :meth:`cancel` removes those that appeared during the job.
    """

    def __init__(self, fn: Callable[..., Any], *args, watch=(), executable: str | None = None, **kwargs) -> None:
        super().__init__(fn, *args, **kwargs)
        self.python = executable or python_executable() or sys.executable
        self.watch = [Path(w) for w in watch]
        self.proc: subprocess.Popen | None = None
        self._jobdir = ""
        self._before: dict[Path, set[str]] = {}
        self._lock = threading.Lock()

    def _places(self) -> list[Path]:
        return sorted({q for w in self.watch for q in (w, w.parent)})

    def _listing(self, d: Path) -> set[str]:
        try:
            return set(os.listdir(d))
        except OSError:
            return set()

    def start(self) -> "ProcessJob":
        self._t0 = time.perf_counter()
        self._before = {d: self._listing(d) for d in self._places()}
        self._existed = {w: w.exists() for w in self.watch}
        self._jobdir = tempfile.mkdtemp(prefix="pcrecon-job-")
        with open(os.path.join(self._jobdir, "spec.pickle"), "wb") as fh:
            pickle.dump(list(sys.path), fh)
            pickle.dump((self._fn, self._args, self._kwargs), fh, protocol=pickle.HIGHEST_PROTOCOL)
        log = open(os.path.join(self._jobdir, "worker.log"), "wb")
        worker = os.path.join(os.path.dirname(os.path.abspath(__file__)), "worker.py")
        kw = {"start_new_session": True} if os.name == "posix" else \
            {"creationflags": getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)}
        self.stage = "starting"
        self.proc = subprocess.Popen([self.python, "-I", "-S", worker, self._jobdir], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=log, **kw)
        log.close()
        self._thread = threading.Thread(target=self._read, name="pcrecon-job", daemon=True)
        self._thread.start()
        return self

    def run(self) -> Any:
        self.start()
        self._done.wait()
        if self.error is not None:
            raise self.error
        return self.result

    def _read(self) -> None:
        """Follow the worker's progress lines; then collect its result (reader thread)."""
        try:
            for line in self.proc.stdout:
                try:
                    msg = json.loads(line)
                except ValueError:
                    continue
                if "stage" in msg and not self._cancel.is_set():
                    self._record(msg["stage"], msg["fraction"])
            self.proc.wait()
            with self._lock:
                if self._cancel.is_set():
                    return  # cancel() finishes the job
                self._collect()
        finally:
            self._close_pipes()
            with self._lock:
                if not self._cancel.is_set():
                    self._cleanup_jobdir()
                    self._done.set()

    def _close_pipes(self) -> None:
        if self.proc.poll() is None:
            return  # (the reader stopped early: cancel() ends the worker, the pipes go with it)
        for pipe in (self.proc.stdin, self.proc.stdout):
            try:
                pipe.close()
            except (OSError, ValueError):
                pass

    def _collect(self) -> None:
        path = os.path.join(self._jobdir, "result.pickle")
        try:
            with open(path, "rb") as fh:
                ok, value = pickle.load(fh)
        except FileNotFoundError:
            tail = self._log_tail()
            self.error = WorkerFailed(f"the pcrecon worker stopped (exit code {self.proc.returncode})"
                                      + (f": {tail}" if tail else ""))
            self.stage = "failed"
            return
        except Exception as exc:  # a result this Python cannot load
            self.error, self.stage = exc, "failed"
            return
        if ok:
            self.result, self.stage, self.fraction = value, "done", 1.0
        else:
            self.error, self.stage = value, "failed"

    def _log_tail(self) -> str:
        try:
            lines = Path(self._jobdir, "worker.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return lines[-1][:300] if lines else ""

    def _cleanup_jobdir(self) -> None:
        if self._jobdir:
            shutil.rmtree(self._jobdir, ignore_errors=True)

    def cancel(self) -> None:
        """End the worker now (SIGTERM, then a kill after TERM_GRACE_S) and remove what it left."""
        with self._lock:
            if self._done.is_set():
                return
            self._cancel.set()
        proc = self.proc
        if proc is not None and proc.poll() is None:
            self._signal(signal.SIGTERM)
            try:
                proc.wait(TERM_GRACE_S)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL if hasattr(signal, "SIGKILL") else signal.SIGTERM)
                proc.wait(5)
        self._remove_leftovers()
        with self._lock:
            self.cancelled, self.stage = True, "cancelled"
            self._cleanup_jobdir()
            self._done.set()

    def _signal(self, sig) -> None:
        try:
            if os.name == "posix":
                os.killpg(self.proc.pid, sig)  # its own session: the worker and anything it started
            else:
                self.proc.kill()
        except (ProcessLookupError, PermissionError, OSError):
            pass

    def _remove_leftovers(self) -> None:
        """Temporary outputs and locks of the killed worker (names that appeared during the job)."""
        for d, before in self._before.items():
            for name in sorted(self._listing(d) - before):
                if name.startswith(".") and (".tmp" in name or name.endswith(".pcrecon-lock")):
                    p = d / name
                    if p.is_dir() and not p.is_symlink():
                        shutil.rmtree(p, ignore_errors=True)
                    else:
                        try:
                            p.unlink()
                        except OSError:
                            pass
        for w, existed in self._existed.items():
            if not existed and w.is_dir() and not any(w.iterdir()):
                try:
                    w.rmdir()
                except OSError:
                    pass

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


def make(fn: Callable[..., Any], *args, watch=(), **kwargs) -> Job:
    """The job the operators run: a worker process where Blender has a Python executable,
    else a thread (cancelled at the workflow's next stage)."""
    if python_executable() is not None:
        return ProcessJob(fn, *args, watch=watch, **kwargs)
    return Job(fn, *args, **kwargs)


def error_message(exc: BaseException) -> str:
    """One line for ``self.report({'ERROR'}, ...)``: pcrecon errors as they are, others with their type."""
    from pcrecon.errors import PcreconError

    if isinstance(exc, PcreconError):
        return str(exc)
    if isinstance(exc, ImportError):
        import sys

        name = getattr(exc, "name", None) or str(exc)
        return (f"this tool needs {name}, which is not installed in this Blender (Python "
                f"{sys.version_info.major}.{sys.version_info.minor}); the extension's bundle.json lists what "
                f"its zip left out")
    return f"{type(exc).__name__}: {exc}"
