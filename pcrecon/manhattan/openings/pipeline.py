"""The opening stage as a pipeline: check inputs, group faces into wall planes, the point
passes (:mod:`.passes`), the image analysis per plane (:mod:`.image`), duplicates merged."""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.manhattan.openings import index
from pcrecon.manhattan.openings.evidence import SightLines, through_sample
from pcrecon.manhattan.openings.frame import WallPlane, coplanar_groups
from pcrecon.manhattan.openings.image import find_in_wall
from pcrecon.manhattan.openings.params import OpeningParams
from pcrecon.manhattan.openings.passes import wall_evidence
from pcrecon.manhattan.openings.results import OpeningResult, WallResult, empty_info
from pcrecon.model import Level, Opening, WallFace

#: two openings of different wall planes closer than this (centres, and widths) are one
#: (protruding frames, faces meeting at a reveal); the better-supported one is kept
DUPLICATE_DISTANCE = 0.15  # m


def detect_openings(
    points: np.ndarray | None,
    wall_faces: tuple,
    levels: tuple = (),
    params: OpeningParams | dict | None = None,
    *,
    columns: tuple | None = None,
    stations: np.ndarray | None = None,
) -> tuple:
    """Find doors and windows in the wall faces of an interior solid.

    Parameters
    ----------
    points : (n, 3) float64 or float32, metres, or None
        The scan (original points, or at least all points near the walls and
        the points seen through the openings), in the same frame as the faces.
        The whole scan can be passed: the points near each wall are selected
        here, in one chunked pass (no copy of the cloud is made).
    wall_faces : tuple of WallFace
        Vertical faces of the interior solid, normals into the room.
    levels : tuple of Level, optional
        Floors are used to decide what "reaches the floor" means.
    params : OpeningParams or dict, optional
        The parameters, or overrides of :data:`DEFAULTS`.
    columns : (x, y, z) tuple of 1-D arrays, optional (keyword only)
        The scan as three coordinate columns of equal length (float64 or
        float32; contiguous ones are read without any copy) instead of
        ``points``; pass ``points=None`` then.
    stations : (k, 3) float64, optional (keyword only)
        Scanner positions in the frame of the faces: a candidate whose reveals
        were not seen (a sparse scan, a jamb hidden by an open leaf) is still a
        hole when the scan saw *through* it (:func:`seen_through`).

    Returns
    -------
    tuple of Opening
        Sorted by wall id, then by position along the wall.
    """
    return detect_openings_detailed(points, wall_faces, levels, params, columns=columns,
                                    stations=stations).openings


def detect_openings_detailed(
    points: np.ndarray | None,
    wall_faces: tuple,
    levels: tuple = (),
    params: OpeningParams | dict | None = None,
    *,
    columns: tuple | None = None,
    stations: np.ndarray | None = None,
    sight_lines=None,
) -> OpeningResult:
    """As :func:`detect_openings`, also returning parameters and candidates.

    ``sight_lines``: the seen-through test to use (an object with the ``share`` method of
    :class:`SightLines`) instead of the straight sight lines of ``stations`` (the curved
    walls' unrolled frame: :mod:`pcrecon.anyangle.arc_openings`).
    """
    p = OpeningParams.coerce(params)
    cloud = index.ScanColumns(points, columns)
    through = sight_lines
    # (the stations' sight lines: what is in sight of them (every candidate) and, with
    # ``seen_through``, what they saw through a candidate without reveals)
    if through is None and stations is not None and len(stations) and cloud.n:
        through = SightLines(through_sample(cloud), np.asarray(stations, dtype=np.float64).reshape(-1, 3),
                             bool(p.seen_through))
    faces = tuple(wall_faces)
    for f in faces:
        if not isinstance(f, WallFace):
            raise InvalidParameter(f"wall_faces must hold WallFace objects, got {type(f).__name__}")
    floors = sorted(float(lv.elevation) for lv in levels if isinstance(lv, Level) and lv.kind == "floor")

    used: dict = {k: v for k, v in p.to_dict().items() if k not in ("grid", "surface_tol", "door_floor_tol")}
    used.update(empty_info())
    groups = [[faces[i] for i in g] for g in coplanar_groups(faces)] if cloud.n else []
    results = run(cloud, groups, floors, p, through)  # also rejects NaN/inf coordinates
    if cloud.n == 0 or not faces:
        return OpeningResult((), used, ())

    openings: list = []
    supports: list = []
    cands: list = []
    for r in results:
        for k, v in r.info.items():
            used[k].update(v)
        for op, sup in r.found:
            openings.append(op)
            supports.append(sup)
        cands.extend(r.candidates)
    kept = merge_duplicates(openings, supports)
    cands.sort(key=lambda c: (c.wall_id, c.s[0], c.t[0]))
    return OpeningResult(
        tuple(openings[i] for i in kept), used, tuple(cands), tuple(float(supports[i]) for i in kept)
    )


def run(cloud, group_faces: list, floors: list, p: OpeningParams, through: SightLines | None = None) -> list:
    """One :class:`WallResult` per group of coplanar faces; rejects NaN/inf coordinates."""
    planes = [WallPlane(gf, p) for gf in group_faces]
    # A wall plane lower or narrower than the smallest opening (a stair riser,
    # a short return) cannot hold one inside its outline: its points are not
    # even selected (on a stairway scan most wall planes are risers).
    fits = [G.smax - G.smin >= p.min_width and G.tmax - G.tmin >= p.min_height for G in planes]
    examined = [G for G, ok in zip(planes, fits) if ok]
    runner = index.Runner(index.workers())
    try:
        evidence = wall_evidence(cloud, examined, p, runner)
        done = runner.map(lambda gi: find_in_wall(evidence[gi], floors, p, through), list(evidence))
    finally:
        runner.close()
    by_plane = dict(zip(evidence, done))
    found = iter([by_plane.get(gi, WallResult()) for gi in range(len(examined))])
    return [next(found) if ok else WallResult() for ok in fits]


def merge_duplicates(openings: list, supports: list) -> list:
    """Indices of the openings kept, sorted by wall id and position along the wall.

    Duplicates across wall planes (protruding frames, faces meeting at a reveal): of two
    openings with nearly the same centre and width the better-supported one is kept.
    """
    order = np.argsort(-np.asarray(supports, dtype=float), kind="stable")
    kept: list = []
    for i in order:
        ci = np.asarray(openings[i].corners).mean(axis=0)
        dup = False
        for j in kept:
            cj = np.asarray(openings[j].corners).mean(axis=0)
            if (np.linalg.norm(ci - cj) < DUPLICATE_DISTANCE
                    and abs(openings[i].width - openings[j].width) < DUPLICATE_DISTANCE):
                dup = True
                break
        if not dup:
            kept.append(i)
    kept.sort(key=lambda i: (openings[i].wall_id, _along(openings[i])))
    return kept


def _along(o: Opening) -> float:
    c = np.asarray(o.corners)
    return float(c[0, 0] * 1e3 + c[0, 1])
