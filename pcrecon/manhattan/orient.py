"""Stage 2 of the Manhattan reconstruction: the pose about z and the room's extent
(:func:`pose_stage` -> :class:`Pose`).

Levels from the scanner stations (known, or estimated, :mod:`pcrecon.manhattan.stations`);
the robust extent (:func:`pcrecon.manhattan.extent.robust_extent`) at the
histogram-sharpness angle; the exact minimum-area rectangle of the virtual points
inside it; then refinements of the angle on the original points of the dominant walls.
After a small turn the known walls are re-measured where they now are
(:func:`retrack`), after a large one the extent is searched again.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.manhattan import stages
from pcrecon.manhattan.extent import robust_extent
from pcrecon.manhattan.measure import Measured
from pcrecon.manhattan.params import THRESHOLDS as T
from pcrecon.manhattan.pose import fold_angle, min_area_rectangle, refine_angle, to_pose
from pcrecon.manhattan.sampling import in_box, sample


@dataclass(frozen=True, eq=False)
class Pose:
    """The pose-normalised frame (``p_pose = R(angle) (p - pivot)``) and the room's extent in it."""

    angle: float  #: radians, in (-45, 45] degrees after a refinement
    angle0: float  #: the histogram-sharpness start
    angle_hull: float  #: the minimum-area rectangle's angle (angle0 when not trusted)
    pivot: np.ndarray  #: (3,) median of the virtual points in x and y, z = 0
    margin: float  #: m, around the extent
    lo: np.ndarray  #: (3,) extent of the bounding planes
    hi: np.ndarray
    planes: dict  #: robust_extent's planes (0, 1, 2, "ceilings", "open_sides", ...)
    refine_info: list  #: (correction in degrees, wall points used) per refinement step
    st_levels: object  #: StationLevels, or None when the stations' floor and ceiling are undecided

    def stations_pose(self) -> np.ndarray | None:
        """The stations in the pose frame, or None."""
        return None if self.st_levels is None else to_pose(self.st_levels.stations, self.angle, self.pivot)


@dataclass(frozen=True, eq=False)
class _Frame:
    # what every extent measurement of one run shares
    S: np.ndarray
    pivot: np.ndarray
    p: dict
    horizontal: list
    st_levels: object
    margin: float
    sigma: float


def retrack(P: np.ndarray, planes: dict, lo: np.ndarray, hi: np.ndarray, band: float,
            margin: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """Wall planes re-measured after a small rotation: the median coordinate of
    the points within ``band`` of each old position (inside the room's box in
    the other horizontal axis); the extent follows the walls that bound it."""
    out = dict(planes)
    lo, hi = lo.copy(), hi.copy()
    for ax in (0, 1):
        other = 1 - ax
        c = P[:, ax]
        near_box = (P[:, other] >= lo[other] - margin) & (P[:, other] <= hi[other] + margin)
        moved = []
        for pl in planes[ax]:
            sel = near_box & (np.abs(c - pl.position) < band)
            pos = float(np.median(c[sel])) if np.count_nonzero(sel) >= T.retrack_min_points else pl.position
            moved.append(replace(pl, position=pos))
            if lo[ax] == pl.position:
                lo[ax] = pos
            if hi[ax] == pl.position:
                hi[ax] = pos
        out[ax] = moved
    return lo, hi, out


def _extent(f: _Frame, angle: float):
    P = to_pose(f.S, angle, f.pivot)
    kw = {}
    if f.st_levels is not None:
        kw = dict(stations=to_pose(f.st_levels.stations, angle, f.pivot),
                  levels=(f.st_levels.floors, f.st_levels.ceilings))
    return robust_extent(P, f.p["plane_bin"], min_coverage=f.p["min_wall_area"],
                         rel_coverage=f.p["rel_wall_area"], horizontal=f.horizontal, **kw)


def _retrack_at(f: _Frame, angle: float, planes: dict, lo: np.ndarray, hi: np.ndarray):
    # the known walls re-measured after a small turn (see retrack)
    return retrack(to_pose(f.S, angle, f.pivot), planes, lo, hi, T.wide_band, f.margin)


def _hull_angle(f: _Frame, vp: np.ndarray, angle0: float, lo: np.ndarray, hi: np.ndarray) -> float:
    V = to_pose(vp, angle0, f.pivot)
    inroom = in_box(V, lo - T.hull_margin, hi + T.hull_margin)
    if inroom.sum() >= T.hull_min_points:
        # (no np.unique of the plan points first: the hull does not change, and
        # min_area_rectangle keeps only each x column's extremes before its own
        # unique; the row-wise unique of ~40 k points cost ~50 ms)
        rect = min_area_rectangle(np.compress(inroom, vp[:, :2], axis=0))
        # The minimum-area rectangle of a Manhattan room is aligned with its
        # walls except for unusual plans (e.g. a staircase-shaped footprint):
        # trust it only close to the histogram angle.
        turn = abs(fold_angle(rect.angle - angle0))
        # ... and only when the turn moves the farthest wall by less than hull_max_reach: the hull
        # is tilted by what lies just outside the walls (reveals, rooms seen through doorways), and
        # over a long corridor a wrong turn smears each wall beyond what the refinement's band catches
        reach = float(np.max(np.abs(np.stack([lo[:2], hi[:2]])))) * turn
        if turn < np.deg2rad(T.hull_max_turn) and reach < T.hull_max_reach:
            return rect.angle
    return angle0


def _refine(f: _Frame, angle: float, measured_at: float, lo, hi, planes):
    """The angle refined on the wall points; returns (angle, lo, hi, planes, steps)."""
    # The hull of 10 cm virtual points is good to about half a degree; a
    # wide band first, until the correction is small, then a tight one,
    # until it vanishes.  A wide band sees only the middle of a long wall
    # that is still turned, so each step undershoots: starting 1.5 degrees
    # off (a poor hull), it takes several wide steps, not a fixed two.
    # After a large correction the walls have moved (up to L * d about
    # the pivot): their positions are re-measured before going on.
    info = []
    tight = max(T.tight_band_sigmas * f.sigma, T.tight_band_min)
    wide = True
    for it in range(T.refine_steps):
        band = T.wide_band if wide else tight
        P = to_pose(f.S, angle, f.pivot)
        inside = in_box(P, lo - f.margin, hi + f.margin)
        d, used = refine_angle(np.compress(inside, P[:, :2], axis=0), [pl.position for pl in planes[0]],
                               [pl.position for pl in planes[1]], band)
        info.append((float(np.rad2deg(d)), used))
        angle += d
        if abs(d) > np.deg2rad(T.refine_search):
            lo, hi, planes = _extent(f, angle)
            measured_at = angle
        elif abs(d) > np.deg2rad(T.refine_retrack):
            # a small turn moves a wall by less than the band: re-measuring
            # the known walls where they now are is enough (and ~20x cheaper)
            lo, hi, planes = _retrack_at(f, angle, planes, lo, hi)
            measured_at = angle
        if wide:
            wide = it < 1 or abs(d) >= np.deg2rad(T.refine_retrack)
        elif abs(d) < np.deg2rad(T.refine_stop):
            break
    # Keep the reported rotation in (-45, 45] degrees (Manhattan ambiguity
    # resolved to the smallest |angle|) even when a refinement crossed 45.
    angle = float(fold_angle(angle))
    # Re-measured unless the angle is within the loop's 0.002 degree stop
    # criterion of the last measurement (walls move < 0.4 mm over 10 m); after
    # a turn of less than 0.05 degrees (< 9 mm over 10 m) the known walls
    # are re-measured in place rather than searched for again.
    turned = abs(angle - measured_at)
    if turned > np.deg2rad(T.refine_retrack):
        lo, hi, planes = _extent(f, angle)
    elif turned > np.deg2rad(T.refine_stop):
        lo, hi, planes = _retrack_at(f, angle, planes, lo, hi)
    return angle, lo, hi, planes, info


def pose_stage(m: Measured) -> Pose:
    """The pose about z and the extent of the room (see the module docstring)."""
    p, sigma, vp = m.p, m.sigma, m.vp
    pivot = np.array([float(np.median(vp[:, 0])), float(np.median(vp[:, 1])), 0.0])
    margin = max(T.extent_margin_sigmas * sigma,
                 T.extent_margin_cells * max(p["grid_xy"], p["grid_yz"], p["grid_xz"]), T.extent_margin_min)
    S = sample(m.xyz, T.sample_extent, m.seed)
    # Horizontal planes do not move under a rotation about Z (nor, with the
    # pivot at z = 0, in z): found once, with the floor and ceiling of the
    # stations (known or estimated).
    stations = m.stations
    if stations is not None:
        stations = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
        if not len(stations) or not np.isfinite(stations).all():
            raise InvalidParameter(f"stations must be a (k, 3) array of finite positions, got {stations.tolist()}")
    horizontal, st_levels = stages.levels_of(S, p, stations)
    f = _Frame(S, pivot, p, horizontal, st_levels, margin, sigma)

    angle0 = m.angle0
    lo, hi, planes = _extent(f, angle0)
    measured_at = angle0  # the angle at which the walls were last measured
    angle = angle_hull = _hull_angle(f, vp, angle0, lo, hi)
    # how far the turn to the hull's angle moves the room's farthest wall point
    reach = float(np.max(np.abs(np.stack([lo[:2], hi[:2]])))) * abs(angle_hull - angle0)
    if reach > T.hull_reach:
        lo, hi, planes = _extent(f, angle)
        measured_at = angle
    elif angle_hull != angle0:
        # the walls moved by less than half the 5 cm band: the known walls are
        # re-measured where they now are (as in the refinement below)
        lo, hi, planes = _retrack_at(f, angle, planes, lo, hi)
        measured_at = angle
    refine_info: list = []
    if p["refine_pose"]:
        angle, lo, hi, planes, refine_info = _refine(f, angle, measured_at, lo, hi, planes)
    return Pose(angle, angle0, angle_hull, pivot, margin, lo, hi, planes, refine_info, st_levels)
