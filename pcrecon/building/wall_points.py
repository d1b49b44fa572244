"""The scan's points where the rooms' models leave a wall's thickness unmeasured or wrong (issue 18).

Each wall of :mod:`pcrecon.building.walls` is first placed from the rooms' model faces.  The
scan (the ``points`` of :func:`pcrecon.building.walls.walls_between_rooms`) then says more:

* *the other face behind* (:func:`measured_behind`, :func:`refit_measured`, and
  :func:`pcrecon.building.wall_backs.backs`): a wall put on one side of a face with no
  measured thickness (the storey's median partition, the exterior reveals' depth) has its
  other face in the points when a station on the other side saw it: a sheet of points parallel
  behind the face (:func:`pcrecon.building.face_sheets.sheet_behind`; the face's openings left
  out).  Its distance is the thickness ("two faces");
* *faces off their points* (:func:`faces_on_points`): a long face fitted as one plane (a
  corridor's side along several rooms, its model turned a fraction of a degree) lies a few
  centimetres off its own points at one room's section; each face of a pair is moved onto them;
* *furniture fronts* (:func:`furniture_fronts`): a model face on the front of a bookcase or
  cabinet against the wall pairs with the neighbour's face 0.4-0.6 m away.  A wall's face reaches
  the ceiling, furniture does not: under the ceiling the front's own points are missing and the
  wall's face is seen behind it.

Frames: local metres, z up, plan geometry in (x, y).
"""

from __future__ import annotations

import numpy as np

from pcrecon.building.wall_runs import _to_other

#: name -> (default, reason).  Lengths in metres.
POINT_PARAMS: dict = {
    "top_band": (1.0, "the band below a room's ceiling looked at for a wall face behind a furniture front (the "
                      "sheet test keeps 0.25 m off its ends: 0.25-0.75 m below the ceiling; bookcases are <= 2.0 m "
                      "high, rooms >= 2.25 m)"),
}


def holes(room, run) -> list:
    """(s0, s1, z0, z1) along ``run`` of its room's openings in the run's faces."""
    if room is None or room.model is None:
        return []
    out = []
    for o in room.model.openings:
        if int(o.wall_id) in run.faces:
            c = np.asarray(o.corners, dtype=np.float64)
            s = c[:, :2] @ run.u
            out.append((float(s.min()), float(s.max()), float(c[:, 2].min()), float(c[:, 2].max())))
    return out


def faces_on_points(runs: list, pairs: list, drafts: list, fixed: dict, index, p: dict) -> list:
    """Walls measured from two faces, each face moved onto its surface in the points over the wall's
    section when it lies ``face_refine`` or more off (:func:`pcrecon.building.face_sheets.face_offset`): the
    thickness and axis follow.  Returns notes."""
    if index is None:
        return []
    from pcrecon.building.face_sheets import face_offset

    notes = []
    for (i, j, lo, hi, d), w in zip(pairs, drafts):
        if i in fixed or j in fixed or w.get("moved"):
            continue
        a, b = runs[i], runs[j]
        bl, bh = sorted(_to_other(x, a, b) for x in (lo, hi))
        ya = face_offset(index, a.n, a.c, lo, hi, max(a.z0, b.z0), min(a.z1, b.z1), p)
        yb = face_offset(index, b.n, b.c, bl, bh, max(a.z0, b.z0), min(a.z1, b.z1), p)
        if ya is None or yb is None or max(abs(ya), abs(yb)) < p["face_refine"]:
            continue
        t = float(d + ya + yb)
        if not p["min_partition"] <= t <= p["max_partition"]:
            continue
        w["t"] = t
        w["axis"] = w["axis"] + a.n * (0.5 * (ya - yb))
        notes.append(f"rooms {a.room} and {b.room}: their faces lie {ya * 100:+.1f} / {yb * 100:+.1f} cm off their "
                     f"surfaces in the points over the wall's {hi - lo:.2f} m: a wall of {t:.3f} m (was {d:.3f})")
    return notes


def refit_measured(runs: list, q: tuple, d: dict, fixed: dict, behind) -> list:
    """A pair one of whose runs was refitted onto the line of the faces across it (at the storey's median
    partition): the thickness measured behind the other run's face (its own fit, on the line) when the
    wall's other face is in the points, the axis half of it behind that face.  Returns notes."""
    if behind is None or (q[0] in fixed and q[1] in fixed):
        return []
    i, j, lo, hi = q[:4]
    k = j if i in fixed else i
    r = runs[k]
    if k != i:
        lo, hi = sorted(_to_other(x, runs[i], r) for x in (lo, hi))
    t = behind(r, lo, hi)
    if t is None:
        return []
    d["t"], d["source"] = t, "two faces"
    d["axis"] = np.array([e + r.n * ((r.c - 0.5 * t) - float(e @ r.n)) for e in d["axis"]])
    return [f"room {r.room}: the wall's other face {t:.3f} m behind its face in the points, where room "
            f"{runs[i if k == j else j].room}'s refitted face stands: a wall of {t:.3f} m, measured"]


def sheet_pieces(runs: list, ext: list, probe, side: float, say) -> list:
    """Unpaired pieces (drafts) with a sheet of points ``probe(run, lo, hi)`` away from their face: the wall
    is between the face and the sheet, as thick as their distance ("two faces"); ``side`` +1: the sheet is
    in front of the face (in its room), -1: behind it.  ``say(room, faces, t)``: the note.  Returns notes."""
    notes = []
    if probe is None:
        return notes
    for d in ext:
        r = runs[d["run"]]
        t = probe(r, d["lo"], d["hi"])
        if t is None:
            continue
        d["t"], d["source"] = t, "two faces"
        d["axis"] = np.array([r.point(s) + side * r.n * (0.5 * t) for s in (d["lo"], d["hi"])])
        if d["rooms"][0] != r.room:
            d["axis"] = d["axis"][::-1].copy()
        notes.append(say(r.room, [f for _, f in d["faces"]], t))
    return notes


def measured_behind(runs: list, ext: list, behind) -> list:
    """Unpaired pieces whose wall's other face is in the points (a sheet behind them: the far face of a
    partition to a room not modelled there or not found, seen from its side): their thickness is that
    distance, the axis in the middle, instead of the reveals' or the storey's median partition."""
    return sheet_pieces(runs, ext, behind, -1.0, lambda room, faces, t: (
        f"room {room}: faces {faces} have the wall's other face {t:.3f} m behind them in the points: a wall of "
        f"{t:.3f} m, measured"))


def furniture_fronts(runs: list, pairs: list, drafts: list, fixed: dict, index, rooms, p: dict) -> list:
    """Walls measured from two faces one of which is the front of furniture against the wall: under its
    room's ceiling (``top_band``) that face has none of its own points and a sheet of points stands behind
    it, nearer the other face by at least ``min_partition`` (the wall's face above the bookcase, seen from
    the room): the face is moved onto that sheet, the wall as thick as what is left.  Returns notes."""
    if index is None:
        return []
    from pcrecon.building.face_sheets import face_offset, sheet_behind

    q = {**{k: v[0] for k, v in POINT_PARAMS.items()}, **p}
    by_id = {r.id: r for r in rooms}
    notes = []
    for (i, j, lo, hi, _), w in zip(pairs, drafts):
        if i in fixed or j in fixed or w["t"] < 2 * q["min_partition"]:
            continue
        a, b = runs[i], runs[j]
        for r, (s0, s1) in ((a, (lo, hi)), (b, sorted(_to_other(x, a, b) for x in (lo, hi)))):
            top = min(float(by_id[r.room].ceiling), r.z1)
            z0 = top - q["top_band"]
            if face_offset(index, r.n, r.c, s0, s1, z0, top, q) is not None:
                continue  # its own points reach the ceiling: a wall's face
            y = sheet_behind(index, r.n, r.c, s0, s1, z0, top, {**q, "sheet_max": w["t"] - q["min_partition"]},
                             holes(by_id[r.room], r))
            if y is None:
                continue
            t = float(w["t"] - y)
            w["axis"] = w["axis"] - r.n * (0.5 * y)
            notes.append(f"room {r.room}: faces {list(r.faces)} stand {y:.3f} m in front of the wall's face under the "
                         f"ceiling (no points of their own there: furniture): a wall of {t:.3f} m (was {w['t']:.3f})")
            w["t"], w["moved"] = t, True
            break
    return notes
