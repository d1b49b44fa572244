"""pcrecon: Scan-to-BIM toolkit.

``import pcrecon`` is deliberately light: not even numpy is imported until
:class:`PointCloud` is first used (so that the command line can still set up
the process, e.g. BLAS threads, before numpy loads).  Heavy or optional
libraries (open3d, ifcopenshell, opencv, manifold3d, bpy) are imported inside
the functions that need them.
"""

from __future__ import annotations

import sys as _sys


def _started_as_command() -> bool:
    """True when this process is the ``pcrecon-ifc`` command, not a library user."""
    argv0 = _sys.argv[0] if _sys.argv else ""
    if argv0.rsplit("/", 1)[-1] == "pcrecon-ifc":
        return True
    orig = list(getattr(_sys, "orig_argv", ()))  # runpy sets argv[0] to "-m" while importing
    return argv0 == "-m" and any(a == "-m" and b in ("pcrecon.cli", "pcrecon.cli.__main__")
                                 for a, b in zip(orig, orig[1:]))


def _on_startup_signal(signum, _frame):  # pragma: no cover - runs in a subprocess
    import os

    name = "SIGTERM" if signum == 15 else "SIGINT"
    os.write(2, f"pcrecon-ifc: interrupted ({name}); no partial outputs were left\n".encode())
    os._exit(143 if signum == 15 else 130)


# First of all, and only when this process is the command: a signal while the
# command's modules load ends it with the command's one line and code (130/143)
# instead of Python's KeyboardInterrupt traceback; pcrecon.cli.main installs its
# own handlers later (there is nothing to clean up before).  ``_signal`` is built
# in (``signal`` would import enum first).  Out of reach: the interpreter's own start
# (site and the .pth files of site-packages, 15-45 ms here) before this file runs.
if _started_as_command():
    import _signal

    _signal.signal(_signal.SIGINT, _on_startup_signal)
    _signal.signal(_signal.SIGTERM, _on_startup_signal)  # (startup handlers installed)

__version__ = "0.1.0"

from pcrecon.errors import (  # noqa: E402
    CorruptFile,
    InputFileNotFound,
    InvalidParameter,
    InvalidPointCloud,
    PcreconError,
    ReconstructionError,
    UnsupportedFormat,
)

__all__ = [
    "__version__",
    "PointCloud",
    "PcreconError",
    "InputFileNotFound",
    "UnsupportedFormat",
    "CorruptFile",
    "InvalidPointCloud",
    "InvalidParameter",
    "ReconstructionError",
]


def __getattr__(name: str):
    # PEP 562: ``pcrecon.PointCloud`` / ``from pcrecon import PointCloud`` import numpy on first use
    if name == "PointCloud":
        from pcrecon.cloud import PointCloud

        return PointCloud
    raise AttributeError(f"module 'pcrecon' has no attribute {name!r}")
