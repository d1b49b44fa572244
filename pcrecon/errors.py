"""Exception hierarchy.

Every error pcrecon raises on purpose derives from :class:`PcreconError`; the
specific ones also derive from the matching built-in so that callers who catch
``ValueError`` or ``FileNotFoundError`` keep working.  Messages say what was
expected, what came, and how to fix it; the CLI prints them as one line and
exits with code 2.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterator


class PcreconError(Exception):
    """Base class of every error raised by pcrecon on purpose."""


class InputFileNotFound(PcreconError, FileNotFoundError):
    """An input path does not exist or is not a regular file."""


class UnsupportedFormat(PcreconError, ValueError):
    """The file extension / format is not one pcrecon reads or writes."""


class CorruptFile(PcreconError, ValueError):
    """The file exists but cannot be decoded (truncated, garbage, wrong header)."""


class InvalidPointCloud(PcreconError, ValueError):
    """Point data that no stage can use: empty, wrong shape, NaN/inf coordinates."""


class InvalidParameter(PcreconError, ValueError):
    """A parameter value outside its valid range."""


class UnreadableInput(PcreconError, PermissionError):
    """An input file exists but this process may not read it."""


class OutputError(PcreconError, OSError):
    """The output location cannot take the outputs (a file where a folder is asked for,
    no permission, no space left, another run writing there, an input among the outputs)."""


class ResourceLimit(InvalidParameter):
    """An option would make the run exceed a named limit (points, memory, neighbours)."""


class MissingDependency(PcreconError, ImportError):
    """An optional heavy library is not installed."""


class ReconstructionError(PcreconError, RuntimeError):
    """The input cannot be modelled by the requested method (e.g. not Manhattan)."""


class IfcError(PcreconError, ValueError):
    """An IFC file cannot be read or does not contain what was asked for."""


@contextlib.contextmanager
def about(path) -> Iterator[None]:
    """A :class:`PcreconError` raised inside that does not name ``path`` gets it as a prefix.

    The stages deep inside a run ("found 0 dominant planes ...") do not know which
    file they work on; the user must still be told which input was refused.
    """
    try:
        yield
    except PcreconError as exc:
        text = str(exc)
        name = str(path) if path is not None else ""
        if not name or name in text or os.path.basename(name) in text:
            raise
        try:
            new = type(exc)(f"{name}: {text}")
        except Exception:  # an error class with its own constructor: keep it as it is
            raise exc from None
        raise new.with_traceback(exc.__traceback__) from exc


def require(module: str, extra: str = "") -> object:
    """Import an optional heavy dependency or raise :class:`MissingDependency`.

    Parameters
    ----------
    module : str
        Dotted module name, e.g. ``"open3d"``.
    extra : str
        The pip requirement that provides it, shown in the message.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - exercised only without the dep
        pkg = extra or module.split(".")[0]
        raise MissingDependency(
            f"pcrecon needs the optional package '{pkg}' for this step but it is not "
            f"installed ({exc}); install it with: pip install '{pkg}'"
        ) from exc


def require_installed(modules, extra: str, job: str) -> None:
    """Refuse ``job`` before its work when one of its optional engines is not installed.

    Only ``importlib.util.find_spec`` (no import: ``import open3d`` takes a second, and the
    module that needs an engine imports it through :func:`require` when it runs).

    Parameters
    ----------
    modules : iterable of str
        Top-level module names, e.g. ``("open3d", "numba")``.
    extra : str
        The pip requirement that brings them, e.g. ``"pcrecon[deviation]"``.
    job : str
        What cannot run, for the message (``"the deviation job"``).
    """
    import importlib.util

    def found(name: str) -> bool:
        try:
            return importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a broken package, or a parent that is no package
            return False

    missing = [m for m in modules if not found(m)]
    if missing:
        raise MissingDependency(f"{job} needs {' and '.join(missing)}, not installed here; "
                                f"install it with: pip install '{extra}'")
