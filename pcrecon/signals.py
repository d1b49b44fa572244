"""Signals and child processes.

The CLI turns SIGINT and SIGTERM into exceptions of its main thread
(:mod:`pcrecon.cli`), so every ``finally`` block removes its temporaries and the
run ends with one line.  Ctrl-C in a terminal reaches the whole process group,
though: a worker process that gets it too prints its own KeyboardInterrupt
traceback.  Processes started inside :func:`children_ignore_sigint` ignore
SIGINT and are shut down by their parent instead.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator


@contextlib.contextmanager
def children_ignore_sigint() -> Iterator[None]:
    """Start worker processes inside: they ignore Ctrl-C, their parent handles it.

    Only an *ignored* disposition survives exec (a blocked mask does not: Python's
    process spawning resets it), so SIGINT is ignored by this process too while the
    workers start: a Ctrl-C in that window (a few seconds) is lost and must be
    repeated.  SIGTERM is untouched.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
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
