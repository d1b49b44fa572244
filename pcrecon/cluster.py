"""Connecting to a running Dask scheduler, for the commands that take ``--scheduler ADDRESS``.

One place for what ``facades`` and ``build`` share: a fast check that something
listens at a ``tcp://`` address (a wrong address is one clear line at once, before any
output is claimed, instead of a 20 s time-out after the scan is read), the import of
``dask.distributed`` with its install hint (``pip install 'pcrecon[cluster]'``) and the
client with quiet logging.
"""

from __future__ import annotations

import contextlib

from pcrecon.errors import InvalidParameter, MissingDependency, PcreconError

#: seconds a TCP connect to the scheduler may take before the address is called unreachable
PROBE_TIMEOUT = 5.0
#: seconds ``distributed.Client`` may take to connect once the port answers
CONNECT_TIMEOUT = "20s"
#: Dask settings for our jobs: workers may start processes of their own (our writers), no
#: warnings about long GIL holds (a room job holds it for seconds), errors only in the log
DASK_CONFIG = {"distributed.worker.daemon": False,
               "distributed.admin.tick.limit": "30s",
               "distributed.logging.distributed": "error"}


class ClusterError(PcreconError, RuntimeError):
    """The Dask cluster cannot be reached or a task failed on it."""


def _hint() -> str:
    return ("start one with 'dask scheduler' and workers with 'dask worker ADDRESS', "
            "or omit --scheduler to use a local cluster")


def probe(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """Fail fast (one TCP connect) when nothing listens at a tcp:// scheduler address.

    Raises
    ------
    InvalidParameter
        The address is not of the form ``tcp://host:port``.
    ClusterError
        Nothing answers there.
    """
    import socket
    from urllib.parse import urlsplit

    if not isinstance(address, str) or not address.strip():
        raise InvalidParameter(f"scheduler address must look like tcp://host:8786, got {address!r}")
    u = urlsplit(address if "://" in address else f"tcp://{address}")
    if u.scheme not in ("tcp", "tls"):
        return  # inproc://, ucx://, ws://: left to distributed itself
    if not u.hostname:
        raise InvalidParameter(
            f"scheduler address must look like tcp://host:8786, got {address!r}")
    try:
        port = u.port or 8786
    except ValueError as exc:
        raise InvalidParameter(f"scheduler address {address!r} has a bad port") from exc
    try:
        socket.create_connection((u.hostname, port), timeout=timeout).close()
    except OSError as exc:
        raise ClusterError(f"no Dask scheduler answers at {address} ({exc.strerror or exc}); {_hint()}") from exc


def import_distributed(fallback: str = "--serial"):
    """``(dask, dask.distributed)`` or :class:`MissingDependency` with the install hint."""
    try:
        import dask
        import dask.distributed as dd
    except ImportError as exc:
        raise MissingDependency(f"a cluster of workers needs dask ({exc}): install it with "
                                f"pip install 'pcrecon[cluster]', or {fallback}") from exc
    return dask, dd


@contextlib.contextmanager
def scheduler_client(address: str, fallback: str = "omit --scheduler"):
    """A ``distributed.Client`` of the scheduler at ``address`` (closed on exit), our settings applied."""
    dask, dd = import_distributed(fallback)
    with dask.config.set(DASK_CONFIG):
        probe(address)
        try:
            client = dd.Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"cannot reach the Dask scheduler at {address} ({exc}); {_hint()}") from exc
        try:
            yield client
        finally:
            client.close()


def results_in_order(futures: dict, what, done=None) -> list:
    """The results of ``{future: index}`` as a list in index order, gathered as they finish.

    Parameters
    ----------
    futures : dict of ``distributed.Future`` -> int (0..len-1)
    what : callable(index) -> str, how an error names the task
    done : callable(count, index), optional, called after each result (progress)

    Raises
    ------
    PcreconError
        Raised by a task (our own errors keep their type and message).
    ClusterError
        Anything else a task raised (a worker died, pickling failed, ...).
    """
    _, dd = import_distributed()
    out = [None] * len(futures)
    for count, f in enumerate(dd.as_completed(list(futures)), 1):
        i = futures[f]
        try:
            out[i] = f.result()
        except PcreconError:
            raise
        except Exception as exc:  # a worker died, pickling failed, ...
            raise ClusterError(f"{what(i)} failed on the Dask cluster: {type(exc).__name__}: {exc}") from exc
        if done is not None:
            done(count, i)
    return out
