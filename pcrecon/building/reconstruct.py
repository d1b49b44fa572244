"""A whole building from one registered scan, as a sequence of small named stages (issue 18).

:func:`plan_building` (no room reconstructed yet):

1. ``measure``: a seeded sample of the scan, its point spacing -> the plan cell;
2. ``storeys``: floor and ceiling levels, one storey per floor level
   (:func:`pcrecon.building.storeys.find_storeys`), the scan split per storey;
3. ``rooms``: each storey's free-space map split at doorways
   (:func:`pcrecon.building.rooms.split_rooms`), every point given its room; a storey
   with no level ceiling under sloped ceilings (an attic under a pitched roof) is split
   with the slopes' points as its ceiling seen; a storey with no room (a roof open to the
   sky) is kept with a note and no rooms (a scan with no room in any storey is refused).

:func:`reconstruct_building` then:

4. ``room models``: each room's cloud (its points, its stations) reconstructed
   by the per-room method (default :func:`pcrecon.manhattan.reconstruct.reconstruct`: a room
   under sloped ceilings is its box cut by the slopes, :mod:`pcrecon.manhattan.sloped_model`),
   rooms as independent jobs on :func:`pcrecon.parallel.map_items`, or on a Dask
   cluster (``scheduler=``, :mod:`pcrecon.building.jobs`) (same result in any order); a room the method cannot model is left out with a note; a model
   that stops short of its room's free space (a long corridor's sparse far ends) is
   pushed out to the walls its region meets (:func:`pcrecon.building.room_extent.extend_room`;
   not a room under slopes: a box pushed out would lose their cut);
5. ``walls``: :func:`pcrecon.building.walls.walls_between_rooms` (shared walls,
   openings between rooms, slabs) when that module is installed;
6. the :class:`~pcrecon.building.model.Building`.

``build`` uses :func:`plan_building` to decide: one storey with one room goes
the single-room path unchanged (see :mod:`pcrecon.workflows.build`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pcrecon.building import params as bprm
from pcrecon.errors import ReconstructionError
from pcrecon.progress import report

#: plan cell of the free-space map: at least this, m (two cells across a 10 cm partition)
MIN_ROOM_CELL = 0.05
#: points the spacing is measured on
SPACING_SAMPLE = 30_000
#: ... and at least this many point spacings (each cell of a seen ceiling holds a point)
CELL_SPACINGS = 1.2
#: points assigned to their rooms at a time (the per-storey gathers are of one chunk)
ASSIGN_CHUNK = 1 << 22


@dataclass(frozen=True, eq=False)
class BuildingPlan:
    """Storeys and rooms of a scan, before any room is reconstructed.

    Parameters
    ----------
    storeys : list of :class:`pcrecon.building.storeys.StoreyLevels`
    splits : list of :class:`pcrecon.building.rooms.RoomSplit`, one per storey
    room_of : (n,) int32 or None
        Room index (0-based, over the whole building, storey by storey) of every point, -1 none
        (None for a single room: see :func:`with_assignment`).
    cell : float, metres
    params : dict, building parameters used
    stats : dict, timings (s)
    """

    storeys: list
    splits: list
    room_of: np.ndarray
    cell: float
    params: dict
    stats: dict

    @property
    def n_rooms(self) -> int:
        return sum(s.count for s in self.splits)

    @property
    def single(self) -> bool:
        """One storey holding one room."""
        return len(self.storeys) == 1 and self.n_rooms == 1


def _sample(xyz: np.ndarray, m: int, seed: int) -> np.ndarray:
    from pcrecon.building.memory import seeded_sample

    return seeded_sample(xyz, m, seed)  # (in chunks: no draw of the whole scan's size)


def _cell(S: np.ndarray, bp: dict) -> float:
    from pcrecon.preprocess import estimate_spacing

    if bp["room_cell"] is not None:
        return float(bp["room_cell"])
    sub = _sample(S, SPACING_SAMPLE, bp["seed"])
    # spacing on a surface scales with 1 / sqrt(density): corrected for the sampling
    s = estimate_spacing(sub, seed=bp["seed"]) * np.sqrt(len(sub) / len(S))
    return float(max(MIN_ROOM_CELL, CELL_SPACINGS * s))


def plan_building(xyz: np.ndarray, params: dict | None = None, stations: np.ndarray | None = None,
                  progress=None) -> BuildingPlan:
    """Stages 1-3: storeys, rooms and the room of every point (see the module doc).

    Parameters
    ----------
    xyz : (n, 3) float64, local metres, z up
    params : dict, optional: building parameters (:data:`pcrecon.building.params.DEFAULTS`)
        and per-room ones (ignored here)
    stations : (k, 3) float64, optional, local frame
    """
    from pcrecon.building.rooms import split_rooms
    from pcrecon.building.storeys import find_storeys, split_by_storey

    bp, _ = bprm.split(params)
    times = {}
    t = time.perf_counter()
    report(progress, "building: storeys", 0.0)
    S = _sample(xyz, int(bp["sample"]), bp["seed"])
    cell = _cell(S, bp)
    storeys = find_storeys(_sample(S, int(bp["storey_sample"]), bp["seed"]), bp, stations)
    times["storeys"] = time.perf_counter() - t
    t = time.perf_counter()
    s_of = split_by_storey(S[:, 2], storeys)
    st_of = None if stations is None else split_by_storey(np.asarray(stations)[:, 2], storeys)
    splits, failed = [], []
    for k, storey in enumerate(storeys):
        report(progress, f"building: rooms of storey {k}", 0.05 * (k + 1) / len(storeys))
        st = None if stations is None else np.asarray(stations)[st_of == k]
        try:
            split = split_rooms(S[s_of == k], storey, bp, cell, st)
            # (the top storey's level ceiling may be a collar under a pitched roof)
            splits.append(_with_roof(S[s_of == k], storey, bp, cell, st, split) if k == len(storeys) - 1 else split)
        except ReconstructionError as exc:
            # one storey with no room (a roof open to the sky) does not void the others; a scan with
            # no room anywhere is refused
            split = _under_slopes(S[s_of == k], storey, bp, cell, st, exc)
            if not split.count:
                failed.append(exc)
            splits.append(split)
    if len(failed) == len(storeys):
        raise failed[0]
    times["rooms"] = time.perf_counter() - t
    plan = BuildingPlan(storeys, splits, None, cell, bp, {"timing": times})
    # (a single room needs no assignment: it goes the single-room path on the whole cloud)
    return plan if plan.single else with_assignment(plan, xyz)


def _under_slopes(xyz: np.ndarray, storey, bp: dict, cell: float, st, exc: ReconstructionError):
    """The rooms of a storey whose split found no room, under its sloped ceilings (an attic under a
    pitched roof has no level ceiling: the slopes' points are its ceiling seen), else no room with a note."""
    from pcrecon.building.rooms import split_rooms
    from pcrecon.manhattan.slopes import sloped_ceilings

    k = storey.index
    slopes = sloped_ceilings(xyz, st, int(bp["seed"]))  # (a pitched roof: named, its pitch)
    why = "; ".join(c.describe() for c in slopes)
    if slopes and not storey.ceilings:
        try:
            split = split_rooms(xyz, storey, bp, cell, st, slopes)
        except ReconstructionError as again:
            exc = again
        else:
            from dataclasses import replace

            return replace(split, notes=split.notes + (f"storey {k} (floor {storey.elevation:.2f} m): no level "
                                                       f"ceiling: its rooms found under {why}",))
    return _no_rooms(storey, f"storey {k} (floor {storey.elevation:.2f} m): no room modelled: "
                             f"{why + ' (not modelled); ' if slopes else ''}{exc}")


def _with_roof(xyz: np.ndarray, storey, bp: dict, cell: float, st, split):
    """The top storey's rooms split again under its sloped ceilings when it has any besides its level
    ceilings (a collar under the slopes): a slope crossing the wall band is no wall.  ``split`` (on the
    level ceilings) when none is found or that split fails."""
    from dataclasses import replace

    from pcrecon.building.rooms import split_rooms
    from pcrecon.manhattan.slopes import sloped_ceilings

    slopes = sloped_ceilings(xyz, st, int(bp["seed"]))
    if not slopes:
        return split
    try:
        again = split_rooms(xyz, storey, bp, cell, st, slopes)
    except ReconstructionError:
        return split
    return replace(again, notes=again.notes + (f"storey {storey.index} (floor {storey.elevation:.2f} m): its rooms "
                                               f"found under {'; '.join(c.describe() for c in slopes)}",))


def _no_rooms(storey, note: str):
    """The :class:`~pcrecon.building.rooms.RoomSplit` of a storey where no room was found: no label, one note."""
    from pcrecon.building.rooms import PlanGrid, RoomSplit

    z = np.zeros((1, 1), dtype=np.int32)
    return RoomSplit(PlanGrid(np.zeros(2), 1.0, (1, 1)), z, z.copy(), np.zeros((1, 1), dtype=bool), (), (), (note,))


def with_assignment(plan: BuildingPlan, xyz: np.ndarray) -> BuildingPlan:
    """The plan with ``room_of`` (the room of every point) filled in."""
    from dataclasses import replace

    if plan.room_of is not None:
        return plan
    t = time.perf_counter()
    room_of = _assign(xyz, plan.storeys, plan.splits)
    return replace(plan, room_of=room_of, stats={"timing": {**plan.stats["timing"], "assign": time.perf_counter() - t}})


def _assign(xyz: np.ndarray, storeys, splits) -> np.ndarray:
    from pcrecon.building.rooms import assign_points
    from pcrecon.building.storeys import split_by_storey

    out = np.full(len(xyz), -1, dtype=np.int32)
    base = np.cumsum([0] + [sp.count for sp in splits])
    # chunk by chunk: the storey labels, indices and coordinates gathered per storey are
    # of one chunk, not of the scan (40-60 bytes a point of the whole scan at once before)
    for s in range(0, len(xyz), ASSIGN_CHUNK):
        part = xyz[s: s + ASSIGN_CHUNK]
        s_of = split_by_storey(part[:, 2], storeys)
        for k, sp in enumerate(splits):
            sel = np.flatnonzero(s_of == k)
            if not len(sel):
                continue
            lab = assign_points(part[sel], sp)
            out[s + sel[lab > 0]] = base[k] + lab[lab > 0] - 1
    return out


def _room_jobs(xyz: np.ndarray, plan: BuildingPlan) -> list[tuple]:
    """(room index, storey index, point indices, stations, partial) of every room, in id order."""
    from pcrecon.building.memory import room_indices

    idx = room_indices(plan.room_of, plan.n_rooms)  # (int32, rooms' points only)
    jobs, r = [], 0
    for k, sp in enumerate(plan.splits):
        for j in range(sp.count):
            jobs.append((r, k, idx[r], sp.stations[j], sp.partial[j]))
            r += 1
    return jobs


def footprint_of(model) -> np.ndarray:
    """Plan outline (k, 2), counter-clockwise, of a room model: the union of its floor polygons."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    polys = [Polygon(np.asarray(p)[:, :2]) for lv in model.levels if lv.kind == "floor" for p in lv.polygons]
    shape = unary_union([p.buffer(0) for p in polys if p.area > 0])
    if shape.geom_type != "Polygon":
        shape = max(shape.geoms, key=lambda g: g.area)
    ring = np.asarray(shape.exterior.coords)[:-1]
    from pcrecon.building.model import polygon_area

    return ring if polygon_area(ring) > 0 else ring[::-1]


def _run_room(job, cloud, room_params, method):
    """One room job -> (model or None, note or None)."""
    from pcrecon.building.jobs import model_room, room_label

    r, k, idx, st, partial = job
    return model_room(cloud.xyz[idx], cloud.offset, cloud.crs, st, room_params, method, room_label(job))


def _rooms(plan: BuildingPlan, jobs, results, xyz: np.ndarray | None = None) -> tuple[list, list]:
    from dataclasses import replace

    from pcrecon.building.jobs import room_label
    from pcrecon.building.model import Room
    from pcrecon.building.room_extent import extend_room
    from pcrecon.building.slabs import sloped as is_sloped

    rooms, notes = [], []
    first = np.cumsum([0] + [sp.count for sp in plan.splits])
    for job, (model, note) in zip(jobs, results):
        r, k, idx, st, partial = job
        if note:
            notes.append(note)
        storey = plan.storeys[k]
        name = f"{k:02d}.{sum(1 for x in rooms if x.storey == k) + 1:02d}"
        if model is not None and is_sloped(model) and not plan.splits[k].slopes:
            # split on its level ceilings: a slope crossing the wall band was taken for a wall, so the
            # room's region (and its points) may stop there: named, not written
            notes.append(f"{room_label(job)}: not modelled: under {len(model.stats['slopes'])} sloped ceiling(s) in a "
                         "storey with a level ceiling, split without them (its region may stop where a slope "
                         "crosses the wall band)")
            model = None
        if model is None:
            if not partial:
                continue
            # seen only through a doorway and not modelled: its seen free space stands for it
            fp = region_outline(plan.splits[k], r - first[k] + 1)
            if fp is None:
                continue
            top = max(storey.ceilings, default=storey.elevation + plan.params["top_band"])
            rooms.append(Room(len(rooms), name, k, fp, storey.elevation, float(top), None,
                              np.zeros((0, 3)), "partial"))
            notes.append(f"room {name}: no scanner station inside and not modelled: its outline is the free "
                         "space seen through its doorway (partially observed)")
            continue
        lv = [v.elevation for v in model.levels]
        sloped = is_sloped(model)
        # (under sloped ceilings the highest ceiling is the solid's top: the ridge or a collar)
        top = float(np.asarray(model.solid.vertices)[:, 2].max()) if sloped else float(max(lv, default=storey.elevation))
        room = Room(len(rooms), name, k, footprint_of(model), float(min(lv, default=storey.elevation)),
                    top, model, np.asarray(st, dtype=np.float64), "partial" if partial else "full")
        if xyz is not None and not sloped:  # (a box pushed out would lose the slopes' cut: not pushed)
            # the model may stop short of the room's free space (long corridors: sparse far ends)
            room, ext = extend_room(room, plan.splits[k], r - first[k] + 1, xyz[idx], plan.params)
            if ext:
                notes.append(ext)
                old = {int(f.id) for f in model.wall_faces}
                room = replace(room, pushed=tuple(sorted(int(f.id) for f in room.model.wall_faces
                                                         if int(f.id) not in old)))
        rooms.append(room)
        if partial:
            notes.append(f"room {name}: no scanner station inside, modelled as far as seen (partially observed)")
    return rooms, notes + _coarse_rooms(rooms)


def _coarse_rooms(rooms: list) -> list:
    # the rooms of a sparse storey modelled at a coarser min_element (pcrecon.manhattan.measure.coarse)
    from pcrecon.manhattan.params import DEFAULTS

    me = float(DEFAULTS["min_element"][0])
    coarse = [r for r in rooms if r.model is not None and float(r.model.parameters.get("min_element", me)) > me]
    if not coarse:
        return []
    sizes = sorted({round(100 * float(r.model.parameters["min_element"])) for r in coarse})
    return [f"rooms {', '.join(r.name for r in coarse)}: the scan is too sparse for elements of {100 * me:.0f} cm: "
            f"modelled at min_element {'-'.join(map(str, sizes))} cm (smaller steps, niches and reveals are not "
            "resolved), the noise measured on each room's largest plane"]


def _why_not(notes: list) -> str:
    """The reasons rooms were not modelled, each once with how many rooms it stopped
    (numbers such as a spacing differ per room: the first room's wording is kept)."""
    import re

    groups: dict = {}
    for n in notes:
        if ": not modelled: " not in n:
            continue
        why = n.split(": not modelled: ", 1)[1]
        groups.setdefault(re.sub(r"[0-9.]+", "#", why), []).append(why)
    if not groups:
        return "no room"
    return "; ".join(f"{len(v)} room(s): {v[0]}" for v in sorted(groups.values(), key=len, reverse=True))


def region_outline(split, label: int) -> np.ndarray | None:
    """Plan outline (k, 2), counter-clockwise, of a room's region of the free-space map
    (cell centres, simplified within one cell); None for an empty region."""
    import cv2

    from pcrecon.building.model import polygon_area

    mask = (split.labels == label).astype(np.uint8)
    cs, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not cs:
        return None
    c = cv2.approxPolyDP(max(cs, key=cv2.contourArea), 1.0, True).reshape(-1, 2)
    if len(c) < 3:
        return None
    g = split.grid
    # (contour points are (column, row) = (y cell, x cell))
    ring = np.c_[g.origin[0] + (c[:, 1] + 0.5) * g.cell, g.origin[1] + (c[:, 0] + 0.5) * g.cell]
    return ring if polygon_area(ring) > 0 else ring[::-1]


def _storeys(plan: BuildingPlan, rooms) -> tuple:
    from pcrecon.building.model import Storey

    out = []
    for k, s in enumerate(plan.storeys):
        mine = [r for r in rooms if r.storey == k]
        if k + 1 < len(plan.storeys):
            height = plan.storeys[k + 1].elevation - s.elevation
        else:
            height = max([r.ceiling for r in mine] + list(s.ceilings), default=s.elevation) - s.elevation
        out.append(Storey(k, f"{k:02d}", float(s.elevation), float(height), tuple(r.id for r in mine)))
    return tuple(out)


def _walls(rooms, storeys, room_params, xyz=None) -> tuple:
    """Stage 5 through :mod:`pcrecon.building.walls` (empty, with a note, when it is not installed);
    ``xyz`` the scan, for faces on a partition's far side (:mod:`pcrecon.building.face_sheets`)."""
    try:
        from pcrecon.building.walls import walls_between_rooms
    except ImportError:
        return (), (), (), (), ("shared walls, openings between rooms and slabs: pcrecon.building.walls is "
                                "not available in this version",)
    res = walls_between_rooms(tuple(rooms), storeys, params=room_params, points=xyz)
    return (tuple(res.walls), tuple(res.openings), tuple(res.adjacency), tuple(res.slabs), tuple(res.notes))


def reconstruct_building(cloud, params: dict | None = None, progress=None, stations=None, method=None,
                         plan: BuildingPlan | None = None, scheduler: str | None = None):
    """Reconstruct every storey and room of a registered scan.

    Parameters
    ----------
    cloud : PointCloud (local frame, z up)
    params : dict, optional
        Building parameters (:data:`pcrecon.building.params.DEFAULTS`) and per-room
        overrides (:data:`pcrecon.manhattan.params.DEFAULTS`).
    progress : callable(stage, fraction), optional; reported per room
    stations : (k, 3) float64, optional, local frame
    method : callable(cloud, params=, progress=, stations=) -> BuildingModel, optional
        The per-room method (default :func:`pcrecon.manhattan.reconstruct.reconstruct`).
    plan : BuildingPlan, optional
        Stages 1-3 already run on this cloud (``build`` runs them to decide the path).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): the room jobs run on
        that cluster (:mod:`pcrecon.building.jobs`; each job gets its room's points only),
        with the same result.  Default: threads of this process.

    Returns
    -------
    pcrecon.building.model.Building

    Raises
    ------
    ReconstructionError
        No storey or no room could be modelled.
    """
    from pcrecon.building.model import Building
    from pcrecon.parallel import map_items

    if method is None:
        from pcrecon.manhattan.reconstruct import reconstruct as method
    t0 = time.perf_counter()
    xyz = cloud.xyz
    if plan is None:
        plan = plan_building(xyz, params, stations, progress)
    plan = with_assignment(plan, xyz)
    _, room_params = bprm.split(params)
    jobs = _room_jobs(xyz, plan)
    done = [0]
    from pcrecon.building.memory import PointBudget

    budget = PointBudget()  # (two big rooms at once were the build's peak memory)

    def run(job):
        with budget.hold(len(job[2])):
            out = _run_room(job, cloud, room_params, method)
        done[0] += 1  # (progress only: the order of the results is the jobs' order)
        report(progress, f"building: room {done[0]} of {len(jobs)} modelled", 0.05 + 0.85 * done[0] / len(jobs))
        return out

    t = time.perf_counter()
    if scheduler is None:
        results = map_items(run, jobs)
    else:
        from pcrecon.building.jobs import run_rooms_on_cluster

        results = run_rooms_on_cluster(jobs, cloud, room_params, method, scheduler, progress)
    rooms, notes = _rooms(plan, jobs, results, xyz)
    t_rooms = time.perf_counter() - t
    if not rooms:
        raise ReconstructionError(f"none of the {len(jobs)} room(s) found could be modelled: {_why_not(notes)}")
    storeys = _storeys(plan, rooms)
    t = time.perf_counter()
    report(progress, "building: shared walls", 0.92)
    walls, openings, adjacency, slabs, wnotes = _walls(rooms, storeys, room_params, xyz)
    times = {**plan.stats["timing"], "room_models": t_rooms, "walls": time.perf_counter() - t,
             "total": time.perf_counter() - t0}
    notes = [n for sp in plan.splits for n in sp.notes] + notes + list(wnotes)
    stats = {"points": {"input": int(len(xyz)), "in_rooms": int(np.count_nonzero(plan.room_of >= 0))},
             "rooms_found": plan.n_rooms, "rooms_modelled": len(rooms), "plan_cell": plan.cell,
             "timing": times}
    from pcrecon.building.stair_wells import with_stairs

    b = Building(storeys, tuple(rooms), walls, openings, slabs, adjacency, np.asarray(cloud.offset, dtype=np.float64),
                 cloud.crs, {**plan.params, **room_params}, stats, tuple(notes))
    s = with_stairs(b, xyz, plan.storeys, room_params)  # stage 6: stairs between storeys, wells in the slabs
    return s if _same_rooms(s.rooms, b.rooms) else _walls_again(s, wnotes, room_params, xyz)


def _same_rooms(a, b) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


def _walls_again(b, wnotes, room_params, xyz=None):
    """``b`` with its walls, openings and adjacency found again: the stair stage added a stair space
    (a well no room held) or grew a room through its well, so faces that met none before meet one now
    (the stair room's walls, the partitions beside it).  The slabs (with their wells) are kept."""
    from dataclasses import replace

    walls, openings, adjacency, _, notes = _walls(b.rooms, b.storeys, room_params, xyz)
    old = set(wnotes)
    return replace(b, walls=walls, openings=openings, adjacency=adjacency,
                   notes=tuple(n for n in b.notes if n not in old) + tuple(notes))
