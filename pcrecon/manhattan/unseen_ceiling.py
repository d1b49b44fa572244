"""A box room whose floor goes on beyond a side with no wall, under nothing seen (issue 19).

The box model bounds a side where it found no wall by the extent of its ceiling points ("open"
side, a note).  When the ceiling over the rest of the room was not scanned at all (a roof slope
glazed, dark or hidden: no point on it), the box is the part of the room under the ceiling that
was seen, and it was written with exit 0 (attic seed 6, its 40-degree lean-to slope removed: a
54.1 m^3 box under the collar for the 78.7 m^3 room, IoU 0.67).

The evidence that the room goes on is in the scan itself: beyond such a side its floor is seen
(the scanner saw it past the ceiling's end), and over that floor nothing is seen above the
scanner's head, at any height.  A room that really ends there has no floor beyond, or its floor
goes on under a ceiling that was seen (a neighbour's, higher or lower); open sky over a floor
seen from inside a room is a ceiling the scan missed.  :func:`unseen_ceiling` names such a side;
:func:`pcrecon.manhattan.reconstruct.reconstruct` then refuses the room (exit 2).
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import ReconstructionError

#: name -> (value, reason)
UNSEEN = {
    "cell": (0.25, "m; plan cells of the floor beyond a side and of what is seen over it (a ceiling seen at "
                   "grazing incidence 5 m away is sampled every ~15 cm at 0.4 deg)"),
    "clear": (0.3, "m; the strip beyond an open side keeps this clear of the box's two side walls (their own "
                   "points, and a neighbour seen past a corner)"),
    "floor_band": (0.05, "m; a point this close to the box's floor height is on its floor (noise + a cell's tilt)"),
    "min_depth": (0.5, "m; floor seen at least this far beyond the side (in one cell column) counts there: "
                       "less is the floor's edge under the wall's foot, or a door's threshold"),
    "min_share": (0.5, "share of the side's length (cell columns) where the floor goes on: a neighbour's floor "
                       "seen through a door is a short stretch of it"),
    "above_station": (0.2, "m; what lies this far above the highest station is over the scanner's head (a "
                           "ceiling, a slope, a beam); lower is furniture or a knee wall"),
    "wall_rows": (2, "cells; a floor cell this near its column's farthest floor cell is not judged: the wall there "
                     "(a knee wall rising above the station's head) shows over it, and is no ceiling"),
    "wall_band": (0.05, "m; a point this close to a side wall's plane (beyond the open side) is on it"),
    "wall_low": (0.1, "m; side-wall points this far above the floor (not the floor's own edge)"),
    "walls_on": (0.5, "share of the floor's depth beyond the side along which a side wall of the box goes on: "
                      "a room that continues there keeps its walls (an attic's gables run on to the knee wall); "
                      "ground seen through a floor-level window or door has none (the walls end at the "
                      "facade; found by CI: a 4.8 m window with an 8 cm sill onto ground at floor level)"),
    "max_roofed": (0.1, "share of the floor cells beyond with something seen over them at most: a ceiling "
                        "seen there covers most of them, a knee wall's top or a stray point a few"),
}


class UnseenCeilingError(ReconstructionError):
    """A room whose floor goes on beyond a side of its box with no ceiling seen over it."""


def unseen_ceiling(model, xyz: np.ndarray) -> list:
    """The open sides of a box model beyond which its floor goes on under nothing seen.

    Returns ``[(side, depth_m, share, roofed_share), ...]`` (pose frame side names as in
    ``stats["sides"]["open"]``); empty when the box found a wall on every side, or when the
    floor beyond is short, narrow, or under a ceiling that was seen.
    """
    from pcrecon.geometry.transforms import to_pose
    from pcrecon.manhattan.sloped_model import levelled_points

    opened = [s for s in (model.stats.get("sides") or {}).get("open") or () if s[0] in "xy"]
    st = (model.stats.get("stations") or {}).get("positions")
    ext = model.stats.get("extent_planes")
    if not opened or not st or not ext:
        return []
    p = {k: v[0] for k, v in UNSEEN.items()}
    q = to_pose(levelled_points(xyz, model), model.rotation, model.pivot)
    lo, hi = np.asarray(ext["lo"], float), np.asarray(ext["hi"], float)
    head = float(np.asarray(st, float).reshape(-1, 3)[:, 2].max()) + p["above_station"]
    floor = float(lo[2])
    out = []
    for side in opened:
        ax, other = "xy".index(side[0]), 1 - "xy".index(side[0])
        sign = -1.0 if side[1:] == "min" else 1.0
        d = sign * (q[:, ax] - (lo[ax] if sign < 0 else hi[ax]))  # (distance beyond the side, outwards)
        strip = (d > 0) & (q[:, other] > lo[other] + p["clear"]) & (q[:, other] < hi[other] - p["clear"])
        on_floor = strip & (np.abs(q[:, 2] - floor) < p["floor_band"])
        if not on_floor.any():
            continue
        cell = p["cell"]
        ij = np.floor(np.column_stack([d, q[:, other]]) / cell).astype(np.int64)
        col = ij[on_floor, 1]
        cols = np.unique(col)
        n_cols = max(1, int(np.ceil((hi[other] - lo[other] - 2 * p["clear"]) / cell)))
        deep = [cc for cc in cols if d[on_floor][col == cc].max() >= p["min_depth"]]
        share = min(len(deep) / n_cols, 1.0)
        if share < p["min_share"]:
            continue
        # (from min_depth on: the seen ceiling's own edge lies within a cell or two of the side)
        fcells = np.unique(ij[on_floor & (d >= p["min_depth"])], axis=0)
        # (a wall standing at the floor's far end, rising above the head (a knee wall taller than the
        # station), is no ceiling over it: only floor cells with floor further out, by ``wall_rows``,
        # are judged)
        far = np.full(int(col.max() - col.min()) + 1, -1, np.int64)
        np.maximum.at(far, col - col.min(), ij[on_floor, 0])
        if len(fcells):
            fcells = fcells[fcells[:, 0] <= far[fcells[:, 1] - col.min()] - p["wall_rows"]]
        if not len(fcells):
            continue
        depth = float(np.percentile(d[on_floor], 95))
        if _walls_go_on(q, d, lo, hi, other, floor, depth, p) < p["walls_on"]:
            continue  # (the room's walls end at the side: what lies beyond is outside)
        over = np.unique(ij[strip & (q[:, 2] > head)], axis=0)
        roofed = _shared(fcells, over) / max(len(fcells), 1)
        if roofed <= p["max_roofed"]:
            out.append((side, depth, float(share), float(roofed)))
    return out


def _walls_go_on(q, d, lo, hi, other: int, floor: float, depth: float, p: dict) -> float:
    """Largest share of the floor's depth beyond the side (``min_depth`` .. ``depth``, ``cell`` rows) along
    which one of the box's two side walls (planes ``lo`` / ``hi`` on axis ``other``) has points."""
    n = max(1, int(np.ceil((depth - p["min_depth"]) / p["cell"])))
    near = (d >= p["min_depth"]) & (d <= depth) & (q[:, 2] > floor + p["wall_low"])
    best = 0.0
    for edge in (lo[other], hi[other]):
        on = near & (np.abs(q[:, other] - edge) < p["wall_band"])
        best = max(best, len(np.unique(np.floor(d[on] / p["cell"]))) / n)
    return best


def _shared(a: np.ndarray, b: np.ndarray) -> int:
    # rows of ``a`` that are also rows of ``b`` (integer cell keys)
    if not len(a) or not len(b):
        return 0
    key = np.concatenate([a, b]).astype(np.int64)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return int(np.count_nonzero(cnt[np.asarray(inv).reshape(-1)[:len(a)]] > 1))


def refuse_unseen(model, xyz: np.ndarray, source: str = "the scan") -> None:
    """Raise :class:`UnseenCeilingError` naming each side :func:`unseen_ceiling` finds (one line)."""
    found = unseen_ceiling(model, xyz)
    if not found:
        return
    sides = "; ".join(f"at {s} its floor goes on {dep:.1f} m beyond the box over {sh:.0%} of that side, with "
                      f"{ro:.0%} of it under anything seen above the stations" for s, dep, sh, ro in found)
    raise UnseenCeilingError(
        f"{source}: the room's ceiling was not seen over all of its floor ({sides}; pose frame): the room goes on "
        "under a ceiling or roof slope with no points on it (glazed, dark or unscanned), its extent and roof "
        "there are not decided; build does not write the box under the part that was seen")
