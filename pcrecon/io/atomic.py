"""Output safety: atomic writes, an output location owned by one run.

* :func:`atomic_path` / :func:`atomic_paths` write to temporary siblings and rename
  them onto the outputs on success: a crash or an error mid-write never leaves a
  half-written file, and an existing good output is replaced only by a complete
  new one.
* :func:`atomic_dir` does the same for a folder of outputs.  The set of files a
  command may write (``outputs=``) is replaced *as a whole*: a file of that set the
  new run did not write (``model.ifc`` of an earlier build beside a ``--no-ifc``
  build) is removed, so the folder never mixes two runs.
* :func:`claim_outputs` is what a workflow enters before any work: it checks that
  the output location can be written (not a file, not an unwritable folder), that
  no input is among the files the run will replace, and takes a lock so that a
  second run into the same place is refused instead of racing the first.

Every failure of the output location (no space left, no permission, read-only
file system) is an :class:`~pcrecon.errors.OutputError` naming the place, and
leaves nothing behind.  Temporary files and folders are removed in ``finally``
blocks, so the CLI's SIGINT/SIGTERM handling (which raises in the main thread)
cleans them up too.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
import threading
from pathlib import Path
from typing import Iterable, Iterator, Sequence

from pcrecon.errors import OutputError, about
from pcrecon.signals import signals_deferred

#: errno values that mean "this output location cannot take the outputs" (not a bug)
_LOCATION_ERRNOS = {errno.ENOSPC: "no space left on the device", errno.EDQUOT: "disk quota exceeded",
                    errno.EROFS: "read-only file system", errno.EACCES: "permission denied",
                    errno.EPERM: "operation not permitted", errno.EFBIG: "file too large",
                    errno.ENOTDIR: "a path component is not a folder", errno.EISDIR: "is a folder"}

#: claims held by this process: resolved output path -> _Claim
_CLAIMS: dict[str, "_Claim"] = {}
_CLAIMS_LOCK = threading.Lock()
#: temporary folders and files of the commits in progress (a file written inside or
#: onto one reports its errors through the real output path, not the hidden temporary one)
_TEMPS: set[str] = set()


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def location_error(exc: OSError, where: str | os.PathLike) -> OutputError | None:
    """The :class:`OutputError` for an ``OSError`` of the output location, or None for others."""
    if isinstance(exc, OutputError):
        return exc
    why = _LOCATION_ERRNOS.get(getattr(exc, "errno", None))
    if why is None:
        return None
    err = OutputError(f"{where}: cannot write the outputs: {why}; nothing was written")
    err.errno = exc.errno
    return err


@contextlib.contextmanager
def _location_errors(where: Path) -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        err = location_error(exc, where)
        if err is None:
            raise
        raise err from exc


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_location(path: str | os.PathLike, kind: str = "folder") -> Path:
    """Refuse an output ``path`` that cannot be written, before any work is done.

    ``kind`` is ``"folder"`` (a folder of outputs: must not be an existing file) or
    ``"file"`` (must not be an existing folder).  The nearest existing folder on the
    way must be a writable folder.  Raises :class:`OutputError`; returns ``path``.
    """
    p = Path(path)
    if kind == "folder" and p.exists() and not p.is_dir():
        raise OutputError(f"{p}: the output folder is an existing file; give a folder with -o")
    if kind == "file" and p.is_dir():
        raise OutputError(f"{p}: the output file is an existing folder; give a file name")
    base = _nearest_existing(p if kind == "folder" else p.parent)
    if not base.is_dir():
        raise OutputError(f"{p}: cannot create the output {kind}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(f"{p}: cannot write the output {kind}: no write permission in {base}")
    return p


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def refuse_inputs_among(replaced: Iterable[Path], inputs: Iterable) -> None:
    """Raise :class:`OutputError` when an input is one of the files a run would replace."""
    ins = [Path(i) for i in inputs if isinstance(i, (str, os.PathLike))]
    for r in replaced:
        for i in ins:
            if _same_file(r, i) or Path(os.path.abspath(r)) == Path(os.path.abspath(i)):
                raise OutputError(f"{i}: this input is one of the files the run would replace "
                                  f"({r}); write the outputs somewhere else (-o)")


class _Claim:
    """The lock and the promises of one run into one output place."""

    def __init__(self, path: Path, inputs: Sequence, outputs: Sequence[str], kind: str) -> None:
        self.path, self.inputs, self.outputs, self.kind = path, list(inputs), list(outputs), kind
        self.lock_path = path.parent / f".{path.name}.pcrecon-lock"
        self.fd: int | None = None
        self.depth = 0
        self.made: list[Path] = []

    def acquire(self) -> None:
        import fcntl

        base = _nearest_existing(self.path.parent)
        self.made = [q for q in [self.path.parent, *self.path.parent.parents] if q != base and not q.exists()
                     and base in q.parents]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:  # (a lock file unlinked by the previous owner between open and flock: retry)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise OutputError(f"{self.path}: another pcrecon run is writing into this output "
                                      f"{self.kind} (lock {self.lock_path.name}); wait for it or use "
                                      "another -o") from None
                raise
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                return
            os.close(fd)

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.lock_path)  # while still holding it: nobody else holds this inode
        except FileNotFoundError:
            pass
        os.close(self.fd)
        self.fd = None
        for q in self.made:  # folders made only to hold the lock: a failed run leaves none
            with contextlib.suppress(OSError):
                q.rmdir()


def _key(path: Path) -> str:
    return os.path.abspath(path)


@contextlib.contextmanager
def claim_outputs(path: str | os.PathLike, inputs: Sequence = (), outputs: Sequence[str] = (),
                  kind: str = "folder") -> Iterator[Path]:
    """Own the output ``path`` for the duration of a run.

    Checks the location (:func:`check_output_location`), refuses an input that is
    among the files the run would replace (``outputs``: names inside the folder, or
    for ``kind="file"`` the paths of the output files), and holds a lock beside
    ``path`` so that a concurrent run into the same place gets an
    :class:`OutputError` instead of both succeeding.  Re-entrant within a process
    (a workflow called by another keeps the outer claim).  The lock file is removed
    on exit.
    """
    p = Path(path)
    key = _key(p)
    with _CLAIMS_LOCK:
        held = _CLAIMS.get(key)
        if held is not None and held.fd is not None:
            held.depth += 1
    if held is not None and held.fd is not None:
        try:
            yield p
        finally:
            held.depth -= 1
        return
    check_output_location(p, kind)
    replaced = [p / n for n in outputs] if kind == "folder" else [Path(n) for n in outputs] or [p]
    refuse_inputs_among(replaced, inputs)
    claim = _Claim(p, inputs, outputs, kind)
    with _location_errors(p):
        claim.acquire()
    with _CLAIMS_LOCK:
        _CLAIMS[key] = claim
    try:
        yield p
    finally:
        with _CLAIMS_LOCK:
            _CLAIMS.pop(key, None)
        claim.release()


def owns_outputs(outdir: str, inputs: Sequence[str] = (), outputs=(), kind: str = "folder"):
    """Decorator of a workflow function: its inputs checked, its output place claimed first.

    ``outdir`` and ``inputs`` name the function's parameters holding the output place
    and the input paths (parameters that hold arrays, clouds or None are skipped);
    ``outputs`` is the command's list of output names, or a function of the bound
    arguments returning it.  Before the body runs: every input exists and can be
    read, with the header checks of its format (:func:`pcrecon.io.check_file`), then
    :func:`claim_outputs`.
    """
    import functools
    import inspect

    def deco(fn):
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            from pcrecon.io import check_file

            bound = sig.bind(*args, **kwargs)
            bound.apply_defaults()
            given = {**bound.arguments.get("kwargs", {}), **bound.arguments}
            ins = [given[n] for n in inputs if isinstance(given.get(n), (str, os.PathLike))]
            for i in ins:
                check_file(i)
            out = bound.arguments.get(outdir)
            with about(ins[0] if ins else None):
                if out is None:
                    return fn(*args, **kwargs)
                names = outputs(bound.arguments) if callable(outputs) else outputs
                with claim_outputs(out, ins, names, kind):
                    return fn(*args, **kwargs)

        return wrapper

    return deco


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The temporary name keeps the suffix so that libraries that pick a format
    from the extension (laspy, ezdxf, trimesh) still do.
    """
    with atomic_paths([path]) as (tmp,):
        yield tmp


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | os.PathLike]) -> Iterator[list[Path]]:
    """Like :func:`atomic_path` for a set of files that belong together (an output pair).

    Every file is written to its temporary sibling first; only when all are complete
    are they renamed onto their paths, so an error (a full disk on the second file)
    leaves none of them, and the old set stays as it was.
    """
    outs = [Path(p) for p in paths]
    tmps: list[Path] = []
    umask = _umask()
    first = os.path.abspath(outs[0])
    inside = any(first.startswith(d + os.sep) or first == d for d in _TEMPS)
    try:
        with (contextlib.nullcontext() if inside else _location_errors(outs[0])):
            for out in outs:
                out.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=f".tmp{out.suffix}", dir=out.parent)
                os.close(fd)
                tmps.append(Path(tmp))
                _TEMPS.add(os.path.abspath(tmp))
            yield list(tmps)
            with signals_deferred():
                for tmp, out in zip(tmps, outs):
                    if tmp.exists():
                        # mkstemp creates 0600; give the output the usual permissions (0666 minus umask)
                        os.chmod(tmp, 0o666 & ~umask)
                        os.replace(tmp, out)
    finally:
        for tmp in tmps:
            _TEMPS.discard(os.path.abspath(tmp))
            with contextlib.suppress(OSError):
                tmp.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike, outputs: Sequence[str] | None = None,
               inputs: Sequence = ()) -> Iterator[Path]:
    """Yield a temporary directory; on success move every file in it into ``path``.

    Files are moved with :func:`os.replace` (atomic per file, all of them while
    SIGINT/SIGTERM wait).  ``outputs`` names every file the command may write into
    ``path`` (default: those of the run's :func:`claim_outputs`): the ones this run
    did not write are removed, so the folder holds one run's set.  On any error the
    temporary directory is removed and ``path`` is left untouched (it is not even
    created if it did not exist).
    """
    path = Path(path)
    claim = _CLAIMS.get(_key(path))
    if outputs is None:
        outputs = claim.outputs if claim is not None and claim.kind == "folder" else ()
    inputs = list(inputs) + (claim.inputs if claim is not None else [])
    with contextlib.ExitStack() as stack:
        if claim is None:  # an API caller that did not claim the folder: claim it for the commit
            stack.enter_context(claim_outputs(path, inputs, outputs))
        with _location_errors(path):
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
        _TEMPS.add(os.path.abspath(tmp))
        try:
            with _location_errors(path):
                yield tmp
                _commit_dir(tmp, path, outputs, inputs)
        finally:
            _TEMPS.discard(os.path.abspath(tmp))
            shutil.rmtree(tmp, ignore_errors=True)


def _commit_dir(tmp: Path, path: Path, outputs: Sequence[str], inputs: Sequence) -> None:
    umask = _umask()
    files = [item for item in sorted(tmp.rglob("*")) if item.is_file()]
    names = {str(item.relative_to(tmp)) for item in files}
    stale = [path / n for n in outputs if n not in names and (path / n).is_file()]
    refuse_inputs_among([path / n for n in names] + stale, inputs)
    with signals_deferred():
        path.mkdir(parents=True, exist_ok=True)
        for item in files:
            dest = path / item.relative_to(tmp)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.chmod(item, 0o666 & ~umask)
            os.replace(item, dest)
        for old in stale:  # a file of the previous set this run did not make
            with contextlib.suppress(FileNotFoundError):
                old.unlink()
