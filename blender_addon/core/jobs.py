"""Run a pcrecon workflow without freezing Blender's UI.

A :class:`Job` runs the workflow in a worker thread; its progress callback only
records (stage, fraction) and raises :class:`pcrecon.progress.Cancelled` when the
user cancelled, so the workflow stops at the next stage boundary.  The modal
operator polls the job on a timer and applies the result on the main thread
(bpy is not thread-safe).  Headless (background mode, no event loop) the
operator calls :meth:`Job.run` directly.
"""

from __future__ import annotations

import threading
from typing import Any, Callable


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

    # progress callback handed to the workflow
    def progress(self, stage: str, fraction: float) -> None:
        from pcrecon.progress import Cancelled

        self.stage, self.fraction = stage, float(fraction)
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
