"""``pcrecon-ifc``: the command-line face of pcrecon.

Thin by design: each subcommand module (``pcrecon/cli/<name>.py``) defines
``add_arguments(parser)`` and ``run(args) -> int``; it parses, calls a library
workflow, writes, and returns an exit code.  Modules are imported only when their
subcommand runs, so ``pcrecon-ifc --help`` stays fast.

Exit codes: 0 success, 2 bad input / cannot model (one line on stderr, no
traceback), 1 unexpected internal error, 130 interrupted (SIGINT), 143 terminated
(SIGTERM); temporary outputs are removed in both cases.
"""

from __future__ import annotations

# (the start-up's signal handlers are installed first of all by pcrecon/__init__.py)
import argparse
import importlib
import os
import sys
from typing import Sequence

from pcrecon import __version__
from pcrecon.errors import PcreconError

#: subcommand -> (module, one-line help). Order is the order shown in --help.
COMMANDS: dict[str, tuple[str, str]] = {
    "info": ("pcrecon.cli.info", "print what a point-cloud file holds"),
    "build": ("pcrecon.cli.build", "reconstruct a Manhattan interior: OBJ, DXF, IFC, report"),
    "sample-ifc": ("pcrecon.cli.sample_ifc", "sample an IFC design into an as-designed cloud"),
    "deviation": ("pcrecon.cli.deviation", "as-built vs as-designed deviations of steel members"),
    "edges": ("pcrecon.cli.edges", "line frame of a scan as 3D CAD lines"),
    "facades": ("pcrecon.cli.facades", "facade planes and cylinders per building footprint"),
    "scaffold": ("pcrecon.cli.scaffold", "scaffolding tubes and toeboards"),
}

PROG = "pcrecon-ifc"


def _load(name: str):
    module, _ = COMMANDS[name]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            return None
        raise


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Parser with every subcommand; only ``command``'s arguments are loaded in full."""
    parser = argparse.ArgumentParser(
        prog=PROG, description="pcrecon: laser scans to BIM (IFC, DXF, OBJ, deviation reports)."
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, helptext) in COMMANDS.items():
        p = sub.add_parser(name, help=helptext, description=helptext)
        if name == command:
            mod = _load(name)
            if mod is not None:
                mod.add_arguments(p)
    return parser


#: exit code of the command's one line (a refusal or an interruption) once it is printed, else
#: None: a signal after it must not add a second line, the outcome is already said
_outcome_code: int | None = None


def _say_outcome(line: str, code: int) -> int:
    global _outcome_code
    _outcome_code = code
    print(line, file=sys.stderr)
    return code


def error(message: str) -> int:
    """Print one line on stderr in the CLI's style and return exit code 2."""
    return _say_outcome(f"{PROG}: error: {message}", 2)


def _malloc_settings() -> None:
    # glibc serves every allocation above 128 kB-32 MB (its adaptive mmap
    # threshold) with a fresh mmap and unmaps it on free, so each of the
    # short-lived 1-30 MB arrays of a build (samples, masks, coordinate
    # columns) is page-faulted in again, 4 kB at a time.  Serving them from the
    # heap and keeping freed memory there reuses the pages: on a 3.6 M point
    # build about 0.1 s less system time.  Arrays above 32 MB (glibc's
    # ceiling for the threshold on 64-bit) are still mapped.  Left alone when
    # the user set glibc's own MALLOC_* variables or on other C libraries.
    if any(k.startswith("MALLOC_") for k in os.environ) or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
        libc.mallopt(M_MMAP_THRESHOLD, 32 << 20)
        libc.mallopt(M_TRIM_THRESHOLD, 1 << 30)
        libc.mallopt(M_TOP_PAD, 256 << 20)
    except (OSError, AttributeError):  # not glibc
        pass


def _process_settings() -> None:
    # numpy asks the kernel for transparent huge pages on every large array
    # (madvise).  Where THP defragmentation runs on such faults ("madvise",
    # the usual default), each fresh 100 MB array of a scan stalls in the
    # kernel's page compaction: measured here on a 6 M point build, 1.3 s of
    # system time with it vs 0.4 s without.  The CLI is a short-lived process
    # that allocates big arrays once, so it turns that off, unless the user
    # chose with numpy's own NUMPY_MADVISE_HUGEPAGE variable.
    _malloc_settings()
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return
    import numpy as np

    core = getattr(np, "_core", None) or getattr(np, "core", None)
    setter = getattr(getattr(core, "multiarray", None), "_set_madvise_hugepage", None)
    if setter is not None:
        setter(False)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; tests call it in-process with an argv list.

    Called without ``argv`` (the ``pcrecon-ifc`` script, ``python -m
    pcrecon.cli``) the process ends right after the command (see
    :func:`_exit_now`); with ``argv`` it returns the exit code.
    """
    if argv is None:
        _exit_now(_guarded(sys.argv[1:], ending=True))
    return _guarded(list(argv), ending=False)


def _guarded(argv: list, *, ending: bool) -> int:
    global _outcome_code
    _outcome_code = None
    try:
        return _main(argv, ending=ending)
    except KeyboardInterrupt as exc:  # (one that arrived while _main restored the handlers)
        return _interrupted(exc)


def _exit_now(rc: int) -> None:
    # Everything is written and renamed, and every thread and writer process
    # joined, when a command returns: what is left of a normal interpreter exit
    # is tearing down the modules and the heap of a multi-GB scan, ~40 ms of a
    # one-second build.  Only the standard streams still hold data.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more to say
            pass
    os._exit(rc)


def _main(argv: list, *, ending: bool) -> int:
    # first: a signal arriving while the libraries load is reported like any other
    previous = _catch_signals()
    try:
        return _reported(argv)
    except KeyboardInterrupt as exc:
        # a signal while a refusal or an error was being reported (inside an except clause,
        # before it could settle): still an interruption, not a traceback
        return _interrupted(exc)
    finally:
        if ending:
            # the process ends with the outcome decided here: the start-up handlers
            # (pcrecon/__init__.py) would print a second line for a late signal
            _ignore_signals()
        else:
            _restore_signals(previous)


def _reported(argv: list) -> int:
    """The command's exit code, every failure reported in one line."""
    command = None
    try:
        command = next((a for a in argv if not a.startswith("-")), None)
        return _dispatch(argv, command)
    except PcreconError as exc:
        return error(_one_line(str(exc)))
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except MemoryError:
        return error(f"{command}: ran out of memory; try a smaller input or coarser options")
    except BrokenPipeError:
        # the reader of our stdout went away (``pcrecon-ifc build ... | head -1``):
        # no traceback; stdout goes to devnull so the exit flush cannot fail again
        # (the recipe of the Python docs, "Note on SIGPIPE")
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:
        # an input or output location problem no check caught earlier (a file that
        # became unreadable, a disk that filled up): one line, like every refusal
        from pcrecon.io.atomic import location_error

        err = location_error(exc, exc.filename or command)
        if err is None:
            if _interruption(exc) is not None:
                return _interrupted(_interruption(exc))
            raise
        return error(_one_line(str(err)))
    except Exception as exc:
        # a signal that arrived inside a library's import (numpy turns it into an
        # ImportError) or its callback is still an interruption
        stop = _interruption(exc)
        if stop is None:
            raise
        return _interrupted(stop)


def _interruption(exc: BaseException) -> KeyboardInterrupt | None:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _interrupted(exc: KeyboardInterrupt) -> int:
    # every temporary file and folder was removed by the finally blocks on the way here
    if _outcome_code is not None:  # a signal after a refusal was printed: the refusal stands
        return _outcome_code
    name = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
    return _say_outcome(f"{PROG}: interrupted ({name}); no partial outputs were left",
                        143 if isinstance(exc, Terminated) else 130)


def _dispatch(argv: list, command: str | None) -> int:
    if command == "build" and "numpy" not in sys.modules:
        # The build's threads are its own (chunked numpy passes, writer
        # processes); BLAS is only used on tiny matrices.  OpenBLAS (numpy's
        # and scipy's copy) otherwise starts a thread per core on loading whose
        # start-up spin costs ~0.2 s of CPU, taken from the scan's first passes
        # on a two-core machine.  Must be set before numpy loads; a user's own
        # setting wins.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    _process_settings()
    # numpy's RuntimeWarnings (overflow, invalid value in a cast) on a damaged
    # input are two lines of source on stderr before our one-line refusal; the
    # refusal says what is wrong in our words
    import warnings

    warnings.filterwarnings("ignore", category=RuntimeWarning)
    # multiprocessing's resource tracker (a child started with our -W options)
    # warns of "leaked semaphores" when a run with worker processes is ended by
    # a signal; it cleans them up itself, the warning is only noise after our line
    if "ignore:resource_tracker:UserWarning" not in sys.warnoptions:
        sys.warnoptions.append("ignore:resource_tracker:UserWarning")
    if command not in COMMANDS:
        command = None
    parser = build_parser(command)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed usage / help
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return 2
    mod = _load(args.command)
    if mod is None:
        return error(f"'{args.command}' is not available in this version of pcrecon")
    seed = getattr(args, "seed", None)
    if seed is not None and not 0 <= seed < 2**32:
        return error(f"--seed must be an integer in 0..{2**32 - 1}, got {seed}")
    if args.command == "deviation":
        _quiet_open3d()
    rc = int(mod.run(args) or 0)
    sys.stdout.flush()  # inside the try: a closed pipe is reported here, not at exit
    return rc


def _quiet_open3d() -> None:
    # Open3D prints coloured "[Open3D WARNING]" lines on stdout (e.g. normals of a
    # planar patch); our refusals and results are the only output.  The command
    # imports Open3D anyway, so importing it here first costs nothing.
    try:
        import open3d as o3d

        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    except ImportError:  # pragma: no cover - a dependency of the deviation job
        pass


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that ``finally`` blocks clean up as for Ctrl-C."""


def _importing(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _on_signal(signum, frame) -> None:
    import signal

    if _importing(frame):
        # raised inside an import, the exception would leave a half-imported module
        # (numpy then reports "importing numpy from its source directory"): the
        # signal is sent again shortly, to be raised once the import is done
        import threading

        t = threading.Timer(0.05, os.kill, (os.getpid(), signum))
        t.daemon = True
        t.start()
        return
    if _outcome_code is not None:
        # the command's line is printed and its code decided: nothing left to stop
        # (a signal re-sent by the timer above can arrive this late)
        return
    # the first signal starts the clean-up; further ones must not interrupt it
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _catch_signals() -> dict | None:
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}


def _ignore_signals() -> None:
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)


def _restore_signals(previous: dict | None) -> None:
    import signal

    for s, handler in (previous or {}).items():
        signal.signal(s, handler)


def _one_line(message: str) -> str:
    # a library's multi-line text (libE57's dumps) must not break the one-line promise
    lines = [ln.strip() for ln in message.strip().splitlines() if ln.strip()]
    return lines[0] if lines else message.strip()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
