"""The child interpreter of a :class:`~.jobs.ProcessJob` (no bpy; run as a script).

    python -I -S worker.py JOBDIR

``JOBDIR/spec.pickle`` holds ``(sys_path, fn, args, kwargs)``: the parent's module path (the
extension's wheels, Blender's numpy) and the workflow call, pickled by reference.  Progress goes
to the parent as JSON lines on the original stdout (file descriptor 1 is then pointed at stderr,
so whatever a library prints cannot break the protocol); the result, or the exception, is pickled
to ``JOBDIR/result.pickle``.

Ending the worker: SIGTERM raises in the main thread, so the workflow's ``finally`` blocks remove
its temporary outputs and lock (the parent kills it outright if that takes longer than its grace
period, and removes them itself).  The worker also ends when its parent goes away (its stdin,
a pipe from the parent, closes): a crashed Blender leaves no job running.
"""

import json
import os
import pickle
import signal
import sys
import threading
import time


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM (BaseException: no ``except Exception`` swallows it)."""


_TERMINATED = []


def _on_term(signum, frame):
    _TERMINATED.append(signum)
    raise Terminated()


def _watch_parent():
    try:
        while os.read(0, 4096):  # b"" once the parent closed the pipe or died
            pass
    except OSError:
        pass
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(2.0)  # the main thread's cleanup did not finish in time
    os._exit(3)


def main(jobdir: str) -> int:
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    signal.signal(signal.SIGTERM, _on_term)
    with open(os.path.join(jobdir, "spec.pickle"), "rb") as fh:
        sys_path = pickle.load(fh)
        sys.path[:] = sys_path  # before the rest is unpickled: it imports the workflow
        fn, args, kwargs = pickle.load(fh)
    threading.Thread(target=_watch_parent, daemon=True).start()

    def progress(stage: str, fraction: float) -> None:
        proto.write(json.dumps({"stage": str(stage), "fraction": float(fraction)}) + "\n")

    try:
        outcome = (True, fn(*args, progress=progress, **kwargs))
    except Terminated:
        return 143
    except Exception as exc:  # the parent reports it (jobs.error_message)
        if _TERMINATED:  # a library turned the SIGTERM into an error of its own: cancelled all the same
            return 143
        import traceback

        traceback.print_exc()
        outcome = (False, exc)
    if _TERMINATED:
        return 143
    tmp = os.path.join(jobdir, "result.pickle.tmp")
    with open(tmp, "wb") as fh:
        try:
            pickle.dump(outcome, fh, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # an unpicklable exception: its text still reaches the user
            fh.seek(0)
            fh.truncate()
            pickle.dump((False, RuntimeError(f"{type(outcome[1]).__name__}: {outcome[1]} ({exc})")), fh)
    os.replace(tmp, os.path.join(jobdir, "result.pickle"))
    proto.write(json.dumps({"done": True}) + "\n")
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1])
    sys.stderr.flush()
    # no interpreter shutdown: it would wait for (or abort on) the workflow's daemon threads
    os._exit(code)
