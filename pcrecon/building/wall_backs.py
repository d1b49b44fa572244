"""Two rooms' faces back to back, less than a wall apart: one of them is not a wall side (issue 18).

:func:`pcrecon.building.wall_runs.pair_runs` pairs two rooms' faces ``min_partition`` to
``max_partition`` apart.  Two opposite faces of two rooms that lie nearer (within
``min_partition``, either way) cannot both be the room sides of one wall.  On the
scans this happens where a room's outline was not fitted by its own method:

* a room pushed out to its free-space region (:func:`pcrecon.building.room_extent.extend_room`,
  ``Room.pushed``) took the *far* face of a partition for its wall (the partition's far
  face, seen through the doorway, is denser than its near face), so its outline lies on
  the neighbour's face: the wall is on the pushed room's side of the neighbour's face;
* two pieces of one space cut apart by the room split (a corridor split at a neck), or
  a room seen only through a doorway (no model: its footprint edges stand for its
  faces), meet along the region's edge: both outlines on one line (``cut_tol``), no
  wall between them at all.

Left as they were, each face became an exterior wall of the reveals' thickness on its
own side: two wrong walls.  Here, per such section (the overlap of two leftover pieces):

* both faces unseen and on one line: no wall (noted);
* one face unseen: a partition on that side of the seen face, as thick as the median
  of the storey's measured partitions (two faces), else of the building's, else the
  default; ``thickness_source`` "partitions" (not measured on this wall);
* both seen (or both unseen, apart): the face seen from a markedly nearer station is
  the wall's (``near_ratio``), the partition on the other side; else a partition of
  that thickness centred between them, noted as undecided.

Frames: local metres, z up, plan geometry in (x, y).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from pcrecon.building.wall_runs import _span_of, _subtract, _to_other

#: name -> (default, reason).  Lengths in metres.
BACK_PARAMS: dict = {
    "near_ratio": (1.5, "two faces back to back: the one seen from a station this many times nearer is the "
                        "wall's (density ~ 1 / range^2: 2.25 times the points); less, undecided"),
    "tilt_angle": (np.deg2rad(0.15), "a face turned more than this from the one line of the faces across it is "
                                     "misfit (faces are fitted to 0.05 deg where their room's rotation is right)"),
    "tilt_gap": (0.02, "... when its gap to them changes by more than this along it (a partition's thickness "
                       "is wanted within 1 cm)"),
    "line_cover": (0.6, "the faces across a turned face that lie on one line must make this share of their length "
                        "(the others: recesses, furniture, a wall that steps)"),
    "cut_tol": (0.02, "two unseen outlines this close along the whole section are one line: the room split's "
                      "cut (the region's cell is 5 cm; both outlines come from the same cell edge)"),
}


def _unseen(run, rooms_by_id: dict, lo: float, hi: float) -> bool:
    """Every face of ``run`` over ``lo..hi`` was placed without being fitted by the room's own method."""
    room = rooms_by_id[run.room]
    pushed = set(getattr(room, "pushed", ()) or ())
    fs = _span_of(run, lo, hi)
    return bool(fs) and all(f < 0 or f in pushed for f in fs)


def _nearer(a, b, by_id: dict, lo: float, hi: float, p: dict):
    """0 or 1: which of two rooms' faces over a section was seen from a station markedly nearer
    (``near_ratio``): a face's point density falls with the square of the range and at grazing
    angles, where a partition's far face seen through a doorway is taken for its near face.
    None: no stations, or about as near."""
    mid = a.point(0.5 * (lo + hi))
    d = []
    for r in (a, b):
        st = np.asarray(by_id[r.room].stations, dtype=np.float64).reshape(-1, 3)
        if not len(st):
            return None
        d.append(float(np.min(np.linalg.norm(st[:, :2] - mid, axis=1))))
    if max(d) < p["near_ratio"] * min(d):
        return None
    return int(np.argmin(d))


def _confirmed(i: int, j: int, runs: list, pairs: list, across: dict):
    """(0 or 1, thickness or None): which of runs ``i``, ``j`` (two rooms' faces back to back) is the
    wall's face by the other faces around it, else None.

    * the one whose run pairs elsewhere along its line with a face of the other room (a measured wall
      between the same two rooms: the other room's face here is a jog onto the partition's far face,
      a stretch of its outline on the neighbour's side); thickness: that wall's.  (Which of the two
      is wrong is not always this: on tuning seed 3 the single face is a corridor's on the far face,
      paired with a cabinet front of the room; comparing the two faces' lengths got seeds 0 and 8 wrong);
    * else the one of a room met back to back by one room only, when the other run is met so by two or
      more rooms along it: their independent fits on one line outweigh the one long face (a corridor
      model that took the partitions' far faces along all the rooms off it)."""
    rooms = (runs[i].room, runs[j].room)
    for k, (x, y) in enumerate(((i, j), (j, i))):
        mine = [d for a, b, lo, hi, d in pairs if x in (a, b) and runs[b if a == x else a].room == rooms[1 - k]]
        if mine:
            return k, float(np.median(mine))
    ni, nj = len(across.get(i, ())), len(across.get(j, ()))
    if ni == 1 and nj >= 2:
        return 0, None
    if nj == 1 and ni >= 2:
        return 1, None
    return None


def _gaps(a, b, lo: float, hi: float) -> list:
    """Distances (a's face to b's face along a's normal into a) at ``lo`` and ``hi`` (a's coordinates)."""
    return [a.c - float(b.point(_to_other(s, a, b)) @ a.n) for s in (lo, hi)]


def _candidates(runs: list, left: list, rooms_by_id: dict, p: dict) -> list:
    """(max |gap|, piece a, piece b, lo, hi) of leftover pieces of two rooms facing each other within
    ``min_partition`` (either way), or, when exactly one of the two was placed by a push, crossing or
    nearer than ``max_partition`` (a pushed face refitted half a degree off crosses the wall)."""
    cos_tol = np.cos(p["parallel_angle"])
    out = []
    for ka, (i, lo, hi) in enumerate(left):
        a = runs[i]
        for kb in range(ka + 1, len(left)):
            j, lo2, hi2 = left[kb]
            b = runs[j]
            if b.room == a.room or b.band != a.band or float(a.n @ b.n) > -cos_tol:
                continue
            if min(a.z1, b.z1) - max(a.z0, b.z0) < p["min_height_overlap"]:
                continue
            sb = sorted(float(b.point(s) @ a.u) for s in (lo2, hi2))
            x0, x1 = max(lo, sb[0]), min(hi, sb[1])
            if x1 - x0 < p["min_overlap"]:
                continue
            g = _gaps(a, b, x0, x1)
            near = max(abs(x) for x in g) < p["min_partition"]
            if not near and -p["min_partition"] < min(g) and max(g) <= p["max_partition"]:
                bs = sorted(_to_other(s, a, b) for s in (x0, x1))
                near = _unseen(a, rooms_by_id, x0, x1) != _unseen(b, rooms_by_id, *bs)
            if near:
                out.append((max(abs(x) for x in g), ka, kb, x0, x1))
    return sorted(out, key=lambda c: (round(c[0], 4), c[1], c[2]))


def partition_thickness(pairs: list, runs: list, band: int, default: float) -> float:
    """Median thickness of the measured partitions (two faces) of ``band``, else of all bands, else ``default``."""
    mine = [d for i, j, lo, hi, d in pairs if runs[i].band == band]
    every = [d for *_, d in pairs]
    return float(np.median(mine)) if mine else float(np.median(every)) if every else float(default)


def _sheet_side(a, b, lo: float, hi: float, t0: float, t1: float, sheets):
    """(0 or 1, thickness): which of two faces back to back is the wall's by the scan's points: the other
    has a sheet of points in front of it, inside its own room (the partition's near face:
    :func:`pcrecon.building.face_sheets.sheet_in_front`), at the partition's thickness; None when
    neither or both have one, or no points were given."""
    if sheets is None:
        return None
    da, db = sheets(a, lo, hi), sheets(b, t0, t1)
    if (da is None) == (db is None):
        return None
    return (1, da) if da is not None else (0, db)


def backs(runs: list, pairs: list, left: list, rooms: Sequence, p: dict, default_thickness: float,
          sheets=None, behind=None) -> tuple:
    """Leftover pieces back to back with another room's: (drafts of the partitions there, remaining
    leftover pieces, notes).  See the module doc.  ``sheets(run, lo, hi)``: the distance of a sheet of
    points in front of that section of the run (None: none), or None without points; ``behind`` the
    same behind it (the wall's other face): a partition put on one side of the seen face with no
    measured thickness is given that distance when there is one."""
    p = {**{k: v[0] for k, v in BACK_PARAMS.items()}, **p}
    by_id = {r.id: r for r in rooms}
    free = {k: [(lo, hi)] for k, (_, lo, hi) in enumerate(left)}
    drafts, notes, cut = [], [], {}
    cands = _candidates(runs, left, by_id, p)
    across: dict = {}  # run -> rooms whose faces meet it back to back
    for _, ka, kb, _, _ in cands:
        i, j = left[ka][0], left[kb][0]
        across.setdefault(i, set()).add(runs[j].room)
        across.setdefault(j, set()).add(runs[i].room)
    for _, ka, kb, x0, x1 in cands:
        i, j = left[ka][0], left[kb][0]
        a, b = runs[i], runs[j]
        for y0, y1 in list(free[ka]):
            s0, s1 = max(x0, y0), min(x1, y1)
            if s1 - s0 < p["min_overlap"]:
                continue
            bs = sorted(_to_other(s, a, b) for s in (s0, s1))
            for z0, z1 in list(free[kb]):
                t0, t1 = max(bs[0], z0), min(bs[1], z1)
                if t1 - t0 < p["min_overlap"]:
                    continue
                lo, hi = sorted(_to_other(t, b, a) for t in (t0, t1))
                g = _gaps(a, b, lo, hi)
                ua, ub = _unseen(a, by_id, lo, hi), _unseen(b, by_id, t0, t1)
                free[ka] = _subtract(free[ka], (lo, hi))
                free[kb] = _subtract(free[kb], (t0, t1))
                if ua and ub and max(abs(x) for x in g) <= p["cut_tol"]:
                    key = tuple(sorted((a.room, b.room)))
                    cut[key] = cut.get(key, 0.0) + (hi - lo)
                    continue
                t = partition_thickness(pairs, runs, a.band, default_thickness)
                conf = None if ua != ub else _confirmed(i, j, runs, pairs, across)
                sheet = None if ua != ub or conf is not None else _sheet_side(a, b, lo, hi, t0, t1, sheets)
                if sheet is not None:  # the sheet's distance is from the wrong face; the wall from the other
                    conf = (sheet[0], sheet[1] + float(np.mean(g)))
                near = None if ua != ub or conf is not None else _nearer(a, b, by_id, lo, hi, p)
                measured = None
                if ua != ub or conf is not None or near is not None:
                    if ua != ub:
                        seen, s_lo, s_hi = (b, t0, t1) if ua else (a, lo, hi)
                    elif conf is not None:
                        seen, s_lo, s_hi = (a, lo, hi) if conf[0] == 0 else (b, t0, t1)
                        t = conf[1] if conf[1] is not None else t
                        notes.append(f"rooms {a.room} and {b.room}: faces {float(np.mean(g)) * 100:.1f} cm apart over "
                                     f"{hi - lo:.2f} m: room {seen.room}'s face, "
                                     + ("the other having the partition's near face in front of it in the points"
                                        if sheet is not None else "on the line of their measured wall"
                                        if conf[1] is not None else "met by one room only (the other face by several)")
                                     + f", taken for the wall's; a partition of {t:.3f} m on the other side")
                    else:
                        seen, s_lo, s_hi = (a, lo, hi) if near == 0 else (b, t0, t1)
                        notes.append(f"rooms {a.room} and {b.room}: faces {float(np.mean(g)) * 100:.1f} cm apart over "
                                     f"{hi - lo:.2f} m: room {seen.room}'s face, seen from the nearer station, taken "
                                     f"for the wall's; a partition of {t:.3f} m on the other side")
                    if behind is not None and (ua != ub or conf is None or conf[1] is None) and sheet is None:
                        measured = behind(seen, s_lo, s_hi)  # its other face in the points, seen from behind
                    if measured is not None:
                        t = measured
                        notes.append(f"rooms {a.room} and {b.room}: the partition's other face {t:.3f} m behind "
                                     f"room {seen.room}'s face in the points: its thickness, measured")
                    off = 0.5 * t  # the seen face is the wall's face; the wall stands on the other side
                else:
                    seen, s_lo, s_hi = a, lo, hi
                    off = 0.5 * float(np.mean(g))  # between the two faces
                    notes.append(f"rooms {a.room} and {b.room}: faces {float(np.mean(g)) * 100:.1f} cm apart over "
                                 f"{hi - lo:.2f} m, neither placed by a push: a partition of {t:.3f} m centred "
                                 "between them (which face is the wall's was not decided)")
                axis = np.array([seen.point(s) - seen.n * off for s in (s_lo, s_hi)])
                other = a if seen is b else b
                rooms_ = (seen.room, other.room)
                if rooms_[1] < rooms_[0]:
                    axis, rooms_ = axis[::-1].copy(), rooms_[::-1]
                faces = sorted([(a.room, f) for f in _span_of(a, lo, hi) if f >= 0]
                               + [(b.room, f) for f in _span_of(b, t0, t1) if f >= 0])
                drafts.append({"axis": axis, "t": float(t), "rooms": rooms_,
                               "source": "two faces" if sheet is not None or measured is not None else "partitions",
                               "faces": faces, "z0": min(a.z0, b.z0), "z1": max(a.z1, b.z1), "run": i,
                               "lo": lo, "hi": hi, "band": a.band})
    for (ra, rb), length in sorted(cut.items()):
        notes.append(f"rooms {ra} and {rb}: outlines on one line over {length:.2f} m, neither a fitted face "
                     "(the room split's cut through one space, or a room seen only through a doorway): no wall there")
    rest = [(left[k][0], lo, hi) for k in sorted(free) for lo, hi in free[k] if hi - lo > p["max_partition"]]
    return drafts, rest, notes


def _opposite(runs: list, i: int, p: dict) -> list:
    """Runs of other rooms across run ``i`` within ``max_partition`` (either way) over ``min_overlap``:
    [(j, lo, hi)] with lo..hi in run i's coordinates."""
    a = runs[i]
    cos_tol = np.cos(p["parallel_angle"])
    out = []
    for j, b in enumerate(runs):
        if b.room == a.room or b.band != a.band or float(a.n @ b.n) > -cos_tol:
            continue
        sb = sorted(_to_other(s, b, a) for s in (b.s0, b.s1))
        lo, hi = max(a.s0, sb[0]), min(a.s1, sb[1])
        if hi - lo < p["min_overlap"]:
            continue
        if all(abs(x) <= p["max_partition"] for x in _gaps(a, b, lo, hi)):
            out.append((j, lo, hi))
    return out


def _common_line(a, runs: list, opp: list, p: dict):
    """(alpha, beta, s of the ends used): the line y = alpha + beta s (a's frame, y along a.n) the faces
    across ``a`` lie on within ``same_plane``, the farthest face dropped while that fails (a recess, a
    face of furniture), as long as faces of two rooms covering ``line_cover`` of their length remain;
    None otherwise."""
    keep = list(opp)
    total = sum(hi - lo for _, lo, hi in opp)
    while len({runs[j].room for j, _, _ in keep}) >= 2 and sum(hi - lo for _, lo, hi in keep) >= p["line_cover"] * total:
        S = np.array([s for _, lo, hi in keep for s in (lo, hi)])
        Y = np.array([a.c - _gaps(a, runs[j], s, s)[0] for j, lo, hi in keep for s in (lo, hi)])
        A = np.c_[np.ones_like(S), S]
        (alpha, beta), *_ = np.linalg.lstsq(A, Y, rcond=None)
        res = np.abs(A @ [alpha, beta] - Y).reshape(-1, 2).max(axis=1)
        if res.max() <= p["same_plane"]:
            return float(alpha), float(beta), S
        keep.pop(int(np.argmax(res)))
    return None


def refit_tilted(runs: list, pairs: list, p: dict, default_thickness: float) -> tuple:
    """Runs turned against the faces of two or more other rooms across them, refitted parallel to those.

    A long face (a corridor's side along several rooms) from a room model whose rotation is off by
    half a degree crosses the partition over 20-30 m: its gaps to the rooms across run from more than
    the wall to less than nothing.  When the faces across (two or more rooms) lie on one line
    (``same_plane``) and the run is turned from it by more than ``tilt_angle``, with the gap changing
    by more than ``tilt_gap`` along it, those independent fits outweigh the one run: it is moved onto
    the line parallel to theirs, the storey's median partition thickness away (its pairs then say
    "partitions").  Returns (runs, {refitted run: the thickness it was set at}, notes).
    """
    p = {**{k: v[0] for k, v in BACK_PARAMS.items()}, **p}
    out, fixed, notes = list(runs), {}, []
    for i, a in enumerate(runs):
        opp = _opposite(runs, i, p)
        if len({runs[j].room for j, _, _ in opp}) < 2:
            continue
        line = _common_line(a, runs, opp, p)
        if line is None:
            continue  # the faces across are no one line: nothing to trust more than the run
        alpha, beta, S = line
        span = float(S.max() - S.min())
        if abs(np.arctan(beta)) <= p["tilt_angle"] or abs(beta) * span <= p["tilt_gap"]:
            continue
        t = partition_thickness([q for q in pairs if i not in q[:2] and q[0] not in fixed], runs, a.band,
                                default_thickness)
        # the line across: y = alpha + beta s; its normal into a's room, a's new plane t beyond it
        u_new = (a.u + beta * a.n) / np.hypot(1.0, beta)
        n_new = np.array([-u_new[1], u_new[0]])
        if float(n_new @ a.n) < 0:
            n_new = -n_new
        p0 = alpha * a.n  # the point of the line across at s = 0
        c_new = float(n_new @ p0) + t
        ends = [a.point(s) for s in (a.s0, a.s1)]
        u2 = np.array([n_new[1], -n_new[0]])
        s_new = sorted(float(e @ u2) for e in ends)
        out[i] = replace_run(a, n_new, c_new, s_new)
        fixed[i] = t
        notes.append(f"room {a.room}: its face over {a.s1 - a.s0:.2f} m is turned {np.degrees(np.arctan(abs(beta))):.2f} "
                     f"deg from the faces of rooms {sorted({runs[j].room for j, _, _ in opp})} across it (one line "
                     f"within {p['same_plane'] * 100:.0f} cm): refitted parallel to them, {t:.3f} m away (the "
                     "storey's median partition)")
    return out, fixed, notes


def replace_run(a, n, c: float, s: list):
    """Run ``a`` on the plane ``n . x = c`` over ``s[0]..s[1]``, its faces' spans mapped by position."""
    scale = (s[1] - s[0]) / max(a.s1 - a.s0, 1e-12)
    spans = tuple((f, s[0] + (x0 - a.s0) * scale, s[0] + (x1 - a.s0) * scale, z0, z1) for f, x0, x1, z0, z1 in a.spans)
    return replace(a, n=np.asarray(n, dtype=np.float64), c=float(c), s0=float(s[0]), s1=float(s[1]), spans=spans)
