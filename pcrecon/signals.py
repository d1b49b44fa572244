"""Signals and child processes.

The CLI turns SIGINT and SIGTERM into exceptions of its main thread
(:mod:`pcrecon.cli`), so every ``finally`` block removes its temporaries and the
run ends with one line.  Ctrl-C in a terminal reaches the whole process group,
though: a worker process that gets it too prints its own KeyboardInterrupt
traceback.  Worker processes forked by a fork server started with SIGINT ignored
(:func:`forkserver_ignoring_sigint`) ignore it too and are shut down by their
parent instead.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator


def forkserver_ignoring_sigint(ctx) -> None:
    """Start ``ctx``'s fork server (a ``multiprocessing`` "forkserver" context) so that
    every worker it forks ignores Ctrl-C; their parent handles it and shuts them down.

    Ctrl-C in a terminal reaches the whole process group, and a worker that gets it
    prints its own KeyboardInterrupt traceback.  Only an *ignored* disposition
    survives exec (a handler is reset, and Python's process spawning clears a blocked
    mask), and a Python started with SIGINT ignored keeps it ignored; the fork server
    restores that disposition in every process it forks.  So SIGINT is ignored here
    only while the fork server's process is spawned (milliseconds: a Ctrl-C in that
    window is lost), not while the workers start and register (seconds, during which
    a Ctrl-C now stops the run).  A fork server already running is left as it is.
    """
    from multiprocessing import forkserver

    if ctx.get_start_method() != "forkserver":
        raise ValueError(f"a forkserver context is needed, got {ctx.get_start_method()!r}")
    if threading.current_thread() is not threading.main_thread():
        forkserver.ensure_running()
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait (blocked) until the block ends, then are handled.

    For steps that must not be cut: the renames of a commit (half of the new outputs
    beside half of the old), and forks (an exception raised in one of the fork
    handlers Python runs, e.g. logging's, is ignored: the signal would be lost).
    A forked child inherits the mask and must unblock the signals itself.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
