"""Run the independent RoI chunks serially or on a Dask cluster.

Every chunk is processed by the pure function
:func:`pcrecon.facades.recognize.recognize_chunk` from its own points (seeded, no
shared state), so any executor gives bit-identical results; results are returned in
RoI order whatever order the workers finish in.

Executors
---------
``"serial"``   in this process, one chunk after the other;
``"local"``    a ``dask.distributed.LocalCluster`` started for the job (``workers``
               processes, one thread each; ``processes=False`` uses threads);
``scheduler``  the address of a running Dask scheduler (``tcp://host:8786``): the same
               tasks run on that distributed cluster.
"""

from __future__ import annotations

from typing import Sequence

from pcrecon.cluster import DASK_CONFIG, ClusterError, import_distributed, results_in_order
from pcrecon.cluster import probe as _probe
from pcrecon.errors import InvalidParameter
from pcrecon.progress import Progress, report

__all__ = ["ClusterError", "run_chunks"]


def run_chunks(tasks: Sequence[tuple], executor: str = "local", scheduler: str | None = None,
               workers: int = 2, processes: bool = True, progress: Progress | None = None,
               stage: str = "recognizing facades", span: tuple[float, float] = (0.0, 1.0)) -> list:
    """Run ``recognize_chunk(*task)`` for every task; results in task order.

    Parameters
    ----------
    tasks : sequence of argument tuples for :func:`recognize_chunk`
    executor : ``"serial"`` or ``"local"`` (ignored when ``scheduler`` is given)
    scheduler : str, optional
        Address of an existing Dask scheduler.
    workers : int
        Workers of the local cluster.
    processes : bool
        Local cluster of processes (True) or threads (False, quicker to start).
    """
    from pcrecon.facades.recognize import recognize_chunk

    lo, hi = span
    n = len(tasks)
    if n == 0:
        return []
    if scheduler is None and executor == "serial":
        out = []
        for i, t in enumerate(tasks):
            report(progress, f"{stage} (chunk {i + 1}/{n})", lo + (hi - lo) * i / n)
            out.append(recognize_chunk(*t))
        return out
    if scheduler is None and executor != "local":
        raise InvalidParameter(f"executor must be 'serial' or 'local', got {executor!r}")
    if workers < 1:
        raise InvalidParameter(f"workers must be >= 1, got {workers}")
    dask, dd = import_distributed("run the chunks one by one (--serial)")
    Client, LocalCluster = dd.Client, dd.LocalCluster

    cluster = None
    try:
        # (workers forked by a fork server started with SIGINT ignored: Ctrl-C reaches this process)
        with dask.config.set({**DASK_CONFIG, "distributed.worker.multiprocessing-method": "forkserver"}):
            if scheduler is not None:
                _probe(scheduler)
                try:
                    client = Client(scheduler, timeout="20s")
                except (OSError, TimeoutError) as exc:
                    raise ClusterError(
                        f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with "
                        "'dask scheduler' and workers with 'dask worker ADDRESS', or omit "
                        "--scheduler to use a local cluster") from exc
            else:
                try:
                    if processes:
                        # workers forked by a fork server that ignores Ctrl-C (this process
                        # shuts them down); this process keeps handling it while they start
                        from distributed.utils import get_mp_context

                        from pcrecon.signals import forkserver_ignoring_sigint

                        forkserver_ignoring_sigint(get_mp_context())
                    cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=processes, dashboard_address=":0",
                                           silence_logs=50)
                except Exception as exc:  # workers that cannot start (spawn guard, limits)
                    raise ClusterError(
                        f"cannot start a local Dask cluster of {workers} "
                        f"{'processes' if processes else 'threads'} ({exc}); use --threads, "
                        "--serial, or --scheduler ADDRESS") from exc
                client = Client(cluster)
            try:
                # Biggest chunks first: better load balance; results re-ordered below.
                order = sorted(range(n), key=lambda i: -len(tasks[i][0]))
                futs = {}
                for i in order:
                    # Points travel to the workers once, as scattered data, not inside the graph.
                    xyz_f, idx_f = client.scatter([tasks[i][0], tasks[i][2]], direct=scheduler is None)
                    args = (xyz_f, tasks[i][1], idx_f) + tuple(tasks[i][3:])
                    f = client.submit(recognize_chunk, *args, pure=False, key=f"facade-chunk-{i}")
                    futs[f] = i
                return results_in_order(
                    futs, lambda i: f"chunk {i}",
                    lambda done, i: report(progress, f"{stage} ({done}/{n} chunks)", lo + (hi - lo) * done / n))
            finally:
                client.close()
    except KeyboardInterrupt:
        # Ctrl-C / SIGTERM while chunks are scattered: the pending transfers end with
        # "Task exception was never retrieved" tracebacks logged by asyncio in the
        # cluster's event loop as the cluster closes; the interruption is reported
        # by the caller in one line
        import logging

        logging.getLogger("asyncio").setLevel(logging.CRITICAL)
        raise
    finally:
        if cluster is not None:
            cluster.close()

