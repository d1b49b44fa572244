"""Room jobs of :func:`pcrecon.building.reconstruct.reconstruct_building` on a Dask cluster.

A room job is the pure function :func:`model_room` of the room's own points: the
single-room method is seeded and keeps no state between calls, so the same job gives
the same model in this process, on a thread or on a remote worker; results are put
back in room order whatever order the workers finish in.  The outputs of a build are
byte-identical with and without ``--scheduler`` (``tests/test_build_cluster.py``).

What crosses the wire, per room (nothing else of the scan leaves this process)
------------------------------------------------------------------------------
to the worker
    the room's points, (n_room, 3) float64 in the local frame (24 bytes a point;
    scattered to the cluster as data, not embedded in the task graph), its stations
    (k, 3) float64, the cloud's offset (3,) and CRS string, the per-room parameters
    (a small dict) and the method (pickled by reference: the workers need the same
    ``pcrecon`` installed);
back
    the room's :class:`~pcrecon.manhattan.model.BuildingModel` (levels, corners,
    wall faces, openings, solid mesh: 50-60 kB on small rooms, 800 kB for a 2.5 M point room
    whose points are 57 MB) or the note saying why it was not
    modelled.

Pushing a model out to its free space (``extend_room``), the shared walls and the
outputs stay in this process: they need the whole plan.
"""

from __future__ import annotations

import uuid

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.progress import report


def model_room(xyz: np.ndarray, offset, crs, stations, room_params: dict, method, label: str):
    """One room -> ``(model or None, note or None)``.

    Parameters
    ----------
    xyz : (n, 3) float64, the room's points, local frame
    offset : (3,) float64, the local frame's origin in the scan's frame
    crs : str or None
    stations : (k, 3) float64, local frame (k may be 0: estimated by the method)
    room_params : dict, per-room parameters of ``method``
    method : callable(cloud, params=, progress=, stations=) -> BuildingModel
    label : str, how the note names the room
    """
    from pcrecon.cloud import PointCloud
    from pcrecon.manhattan.measure import coarse

    sub = PointCloud(xyz, offset=np.asarray(offset), crs=crs)
    try:
        # a room of a storey thinned to 10 cm: modelled at a coarser min_element (said in the notes)
        room_params = coarse(xyz, room_params)
        return method(sub, params=room_params, progress=None, stations=stations if len(stations) else None), None
    except ReconstructionError as exc:
        return None, f"{label}: not modelled: {exc}"


def room_label(job) -> str:
    r, k, idx = job[:3]
    return f"room {r} (storey {k}, {len(idx)} points)"


def run_rooms_on_cluster(jobs, cloud, room_params: dict, method, scheduler: str, progress=None,
                         span: tuple[float, float] = (0.05, 0.90)) -> list:
    """``[model_room(...) for each job]`` on the Dask scheduler at ``scheduler``, in job order.

    Parameters
    ----------
    jobs : list of (room index, storey index, point indices, stations, partial)
    cloud : PointCloud, the whole scan (only each room's rows are sent)
    scheduler : str, address of a running scheduler (``tcp://host:8786``)

    Raises
    ------
    ClusterError
        The scheduler cannot be reached, or a job failed there for a reason that is not ours
        (a worker died, pickling failed).
    """
    from pcrecon.cluster import import_distributed, results_in_order, scheduler_client

    lo, hi = span
    n = len(jobs)
    if n == 0:
        return []
    import_distributed("omit --scheduler")
    run = uuid.uuid4().hex[:12]  # (keys of this run only: two builds may share a scheduler)
    offset = np.asarray(cloud.offset, dtype=np.float64)
    with scheduler_client(scheduler) as client:
        # biggest rooms first: better load balance
        futs = {}
        for i in sorted(range(n), key=lambda i: -len(jobs[i][2])):
            r, k, idx, st, _ = jobs[i]
            pts = client.scatter(np.ascontiguousarray(cloud.xyz[idx]), hash=False)
            f = client.submit(model_room, pts, offset, cloud.crs, np.asarray(st, dtype=np.float64), room_params,
                              method, room_label(jobs[i]), pure=False, key=f"pcrecon-room-{run}-{i}")
            futs[f] = i
        return results_in_order(
            futs, lambda i: f"{room_label(jobs[i])} at {scheduler}",
            lambda done, i: report(progress, f"building: room {done} of {n} modelled (cluster)", lo + (hi - lo) * done / n))
