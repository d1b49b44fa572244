"""Walls as building elements: the faces of neighbouring rooms paired into walls (issue 18).

Each room's own reconstruction (:class:`pcrecon.model.BuildingModel`) gives the
room side of its walls (:class:`pcrecon.model.WallFace`).  A partition is seen
from both rooms as two parallel faces with opposite normals, a few centimetres
apart; the wall between them has the faces' distance as thickness and its axis
in the middle.  A face that no other room's face pairs with is an exterior wall
(or one whose other side was not scanned): its thickness comes from the depth
of its window and door reveals (:mod:`pcrecon.manhattan.reveals`) when they
were measured, else from the default, and the wall says which.

Method (nothing assumes walls along the axes; planes are compared by their
normals with an angle tolerance):

1. *Runs*: the faces of one room on one plane (parallel, same side, offsets
   within ``same_plane``), merged along the line where they touch, per storey
   band (a storey's floor to its slab's underside: walls span that, and a stair
   shaft's faces reaching the storey above pair per storey).  Faces lower than
   ``min_wall_height`` (soffits, risers) are no wall sides.  A room with no model
   (seen only through a doorway) gives runs from its footprint edges.
2. *Pairs*: two runs of different rooms pair when they are parallel, face each
   other and are ``min_partition``..``max_partition`` apart, overlapping along
   the line and in height.  Candidates are taken nearest first; the part of a run
   an earlier (nearer) pair took is not given again, so a corridor face along
   several rooms is split into one wall per room.
   A long face turned against the one line of the faces of two or more rooms across
   it (a corridor model's rotation off by half a degree) is refitted parallel to them
   first (:func:`pcrecon.building.wall_backs.refit_tilted`); two rooms' faces back to
   back, nearer than a wall (a pushed outline on the far face of a partition, the room
   split's cut through one space), are resolved by :func:`pcrecon.building.wall_backs.backs`.
3. *Exterior pieces*: what is left of a run after the pairs, longer than
   ``max_partition`` (shorter leftovers are the ends of crossing walls, closed
   by the junctions).  Thickness: the median reveal depth of the openings on its
   facade plane (``min_reveals`` of them), else of all exterior openings, else
   the default; a piece with another room's footprint right behind it is a wall
   between the two (noted: that room's face was not found).
4. *Junctions*: wall ends closer than half the sum of their thicknesses (plus
   ``join_tol``) meet at one node.  At a node two collinear walls run through
   (both end where the crossing walls' axes cross theirs) and the others stop at
   the through walls' body; with no collinear pair (a corner) the thicker wall
   reaches the outer side of the other and the other stops at it.  Wall bodies
   (axis +- thickness/2 rectangles) so meet without gaps or overlaps (exactly at
   right angles; at other angles with a sliver below ``overlap_tol``).  A free
   end against another wall's side (a T onto an unsplit wall) stops at its body.
5. *Openings* (:mod:`pcrecon.building.wall_openings`) and *slabs*
   (:mod:`pcrecon.building.slabs`).

With the scan's points (``points=``), thicknesses the faces leave unmeasured or wrong are taken from
the points (:mod:`pcrecon.building.wall_points`): the wall's other face seen behind a face, a face
fitted off its points, a face on a furniture front.

Stages 1 and 2 are :mod:`pcrecon.building.wall_runs`, stage 4 :mod:`pcrecon.building.wall_joins`;
this module holds the parameters, stage 3 and the whole stage (:func:`walls_between_rooms`).

Frames: local metres of the input cloud, z up, plan geometry in (x, y).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pcrecon.building.model import OUTSIDE, Wall
from pcrecon.building.wall_joins import _normal, join_walls
from pcrecon.building.wall_runs import _span_of, _to_other, pair_runs, room_runs, storey_bands
from pcrecon.errors import InvalidParameter

#: name -> (default, reason).  Lengths in metres, angles in radians.
WALL_PARAMS: dict = {
    "parallel_angle": (np.deg2rad(3.0), "faces within this angle are parallel (a room's fitted faces are within "
                                        "0.5 deg of their true direction; walls at other angles differ by more)"),
    "min_partition": (0.05, "thinnest wall between two faces (a board partition is >= 7 cm; nearer faces are "
                            "one surface seen twice)"),
    "max_partition": (0.60, "thickest wall between two faces (the reveals are looked for as deep; farther faces "
                            "are two walls with a gap or a shaft); also the shortest exterior piece kept"),
    "same_plane": (0.03, "faces of one room whose planes are this close are one run (face fit error: mm; a "
                         "jog in a wall is deeper than the 15 cm smallest element)"),
    "run_gap": (0.05, "collinear faces of one room this close along the line are one run (faces split at a "
                      "ceiling step touch; a gap is a pillar or a notch)"),
    "min_wall_height": (1.0, "a face lower than this is a soffit, bulkhead or stair riser of the room, not "
                             "the side of a wall (a wall face spans floor to ceiling: >= 1.8 m)"),
    "min_overlap": (0.20, "two faces pair when they overlap this much along the wall (less: two rooms touching "
                          "at a corner)"),
    "min_height_overlap": (0.50, "two faces pair when they overlap this much in height (less: rooms of two "
                                 "storeys meeting at a slab)"),
    "join_tol": (0.05, "wall ends this much farther apart than half the sum of their thicknesses still meet at "
                       "one junction (face ends are found to a few cm)"),
    "overlap_tol": (0.01, "largest overlap area of two wall bodies accepted, m^2 (angled corners of rectangles "
                          "overlap by a sliver)"),
    "opening_match": (0.30, "openings of two rooms on one wall whose centres are this close along the wall are "
                            "one doorway (half the narrowest door)"),
    "opening_agree": (0.05, "two rooms' views of one opening whose widths and heights differ less than this "
                            "are averaged; more: the hole is their intersection (a view took in a dark patch)"),
    "door_sill": (0.10, "an opening whose bottom is this close to its wall's floor is a door (a window sill is "
                        ">= 0.3 m up; a door seen from a lower floor, e.g. a stair shaft, looks like a window)"),
    "min_reveals": (3, "reveal depths a facade plane needs for its own exterior thickness (their median); with "
                       "fewer, the building's median (one reveal seen at a grazing angle ends short)"),
    "reveal_bias": (0.005, "subtracted from a measured reveal depth: reveals.reveal_depth returns the far end "
                           "of its last filled 1 cm bin, half a bin beyond the face on average"),
    "behind_probe": (0.30, "how far behind a wall the other side of an opening is looked for in the rooms' "
                           "footprints"),
}


def wall_params(params: dict | None = None) -> dict:
    """Defaults of :data:`WALL_PARAMS` with ``params`` overrides (negative or non-numeric values refused)."""
    from pcrecon.building.face_sheets import SHEET_PARAMS
    from pcrecon.building.slabs import SLAB_PARAMS
    from pcrecon.building.wall_backs import BACK_PARAMS
    from pcrecon.building.wall_points import POINT_PARAMS

    table = {**WALL_PARAMS, **SLAB_PARAMS, **BACK_PARAMS, **SHEET_PARAMS, **POINT_PARAMS}
    out = {k: v[0] for k, v in table.items()}
    for k, v in (params or {}).items():
        if k not in table:
            continue  # the pipeline passes one dict to every stage; others' names are theirs
        if not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
            raise InvalidParameter(f"wall parameter {k!r} must be a number >= 0, got {v!r}")
        out[k] = float(v)
    return out


@dataclass(frozen=True, eq=False)
class WallsResult:
    """Walls, openings, adjacency and slabs of a set of rooms.

    Parameters
    ----------
    walls : tuple of :class:`~pcrecon.building.model.Wall`, ordered by id
    openings : tuple of :class:`~pcrecon.building.model.BuildingOpening`, ordered by id
    adjacency : tuple of (room a, opening id, room b), a door between two spaces (b may be OUTSIDE)
    slabs : tuple of :class:`~pcrecon.building.model.Slab`
    notes : tuple of str
        Default thicknesses, unpaired faces with a room behind, partially observed rooms.
    parameters : dict
        The parameters used.
    """

    walls: tuple
    openings: tuple
    adjacency: tuple
    slabs: tuple
    notes: tuple
    parameters: dict


# -- drafts: wall axes before the junctions ------------------------------------------


def _paired_draft(runs: list, piece: tuple) -> dict:
    i, j, lo, hi, d = piece
    a, b = runs[i], runs[j]
    ends = []
    for s in (lo, hi):
        pa = a.point(s)
        pb = b.point(_to_other(s, a, b))
        ends.append(0.5 * (pa + pb))
    fa = _span_of(a, lo, hi)
    bl, bh = sorted(_to_other(s, a, b) for s in (lo, hi))
    fb = _span_of(b, bl, bh)
    axis = np.array(ends)
    rooms = (a.room, b.room)
    if b.room < a.room:
        axis, rooms = axis[::-1].copy(), (b.room, a.room)
    faces = [(a.room, f) for f in fa if f >= 0] + [(b.room, f) for f in fb if f >= 0]
    return {"axis": axis, "t": float(d), "rooms": rooms, "source": "two faces", "faces": sorted(faces),
            "z0": min(a.z0, b.z0), "z1": max(a.z1, b.z1), "run": i, "lo": lo, "hi": hi, "band": a.band}


def _reveals(rooms: Sequence, p: dict) -> dict:
    """(room id, face id) -> [(plan centre (2,), reveal depth, kind)] of the openings whose reveal was measured."""
    out: dict = {}
    for r in rooms:
        if r.model is None:
            continue
        stats = r.model.stats.get("openings") or []
        for o, st in zip(r.model.openings, stats):
            dep = st.get("reveal_depth") if isinstance(st, dict) else None
            if dep:
                dep = float(dep) - p["reveal_bias"]
                ctr = np.asarray(o.corners, dtype=np.float64)[:, :2].mean(axis=0)
                out.setdefault((r.id, int(o.wall_id)), []).append((ctr, float(dep), o.kind))
    return out


def _exterior_drafts(runs: list, left: list, reveals: dict, p: dict, default_thickness: float) -> tuple:
    """Drafts of the unpaired pieces with their thickness: the median reveal depth of their facade plane
    (a single reveal may end short where its far part was seen at a grazing angle), else of the building,
    else the default.  Windows' reveals are used when there are any (doors' only otherwise)."""
    drafts, notes = [], []
    found = [(i, lo, hi, ctr, dep, kind) for i, lo, hi in left for f in _span_of(runs[i], lo, hi)
             for ctr, dep, kind in reveals.get((runs[i].room, f), ())
             if lo <= float(ctr @ runs[i].u) <= hi and p["min_partition"] <= dep <= p["max_partition"]]
    # windows' reveals when there are any: a door's is often interrupted (frame, threshold, porch step)
    use = "window" if any(x[5] == "window" for x in found) else "door"
    for i, lo, hi in left:
        r = runs[i]
        fs = _span_of(r, lo, hi)
        deps = [x[4] for x in found if x[:3] == (i, lo, hi) and x[5] == use]
        drafts.append({"run": i, "lo": lo, "hi": hi, "deps": deps, "z0": r.z0, "z1": r.z1, "band": r.band,
                       "faces": sorted((r.room, f) for f in fs if f >= 0), "rooms": (r.room, OUTSIDE)})
    cos_tol = np.cos(p["parallel_angle"])
    everything = [dep for d in drafts for dep in d["deps"]]
    for d in drafts:
        r = runs[d["run"]]
        facade = [dep for e in drafts for dep in e["deps"] if float(runs[e["run"]].n @ r.n) > cos_tol
                  and abs(runs[e["run"]].c - r.c) < p["same_plane"]]  # a facade plane spans the storeys
        if len(facade) >= p["min_reveals"] or (facade and len(everything) < p["min_reveals"]):
            d["t"], d["source"] = float(np.median(facade)), "reveals"
            if not d["deps"]:
                notes.append(("the median of the reveals on its facade plane", d["t"], r.room))
        elif everything:
            d["t"], d["source"] = float(np.median(everything)), "reveals"
            notes.append(("the median of the building's exterior reveals", d["t"], r.room))
        else:
            d["t"], d["source"] = float(default_thickness), "default"
            notes.append(("the default (no reveal measured)", d["t"], r.room))
    summary = {}
    for how, t, room in notes:
        summary.setdefault((how, round(t, 3)), set()).add(room)
    notes = [f"exterior walls of rooms {sorted(rs)}: {t:.3f} m thick, {how}"
             for (how, t), rs in summary.items()]
    for d in drafts:
        r = runs[d["run"]]
        d["axis"] = np.array([r.point(s) - r.n * (0.5 * d["t"]) for s in (d["lo"], d["hi"])])
    return drafts, notes


# -- junctions: pcrecon.building.wall_joins (stage 4) ------------------------------------


# -- the whole stage -------------------------------------------------------------------


def _room_behind(runs: list, d: dict, rooms: Sequence, p: dict):
    """A room whose footprint lies within ``max_partition`` behind an unpaired piece, else None."""
    from shapely.geometry import Polygon

    r = runs[d["run"]]
    a, b = r.point(d["lo"]), r.point(d["hi"])
    off = r.n * p["max_partition"]
    strip = Polygon([a, b, b - off, a - off])
    best = None
    for o in rooms:
        if o.id == r.room or len(o.footprint) < 3 or o.floor >= d["z1"] or o.ceiling <= d["z0"]:
            continue
        area = strip.intersection(Polygon(np.asarray(o.footprint)[:, :2]).buffer(0)).area
        if area > p["min_overlap"] * p["min_partition"] and (best is None or area > best[0]):
            best = (area, o.id)
    return None if best is None else best[1]


def _drop_shadowed(runs: list, left: list, paired: list, p: dict) -> tuple[list, list]:
    """Unpaired pieces standing in front of a paired wall (furniture, a lower part of the room) left out.

    A piece is shadowed when a paired wall of its storey runs parallel behind it, within
    ``max_partition``, along at least half of it: the wall is already there.  So is a piece
    of one of that wall's own rooms lying inside the wall's body or on its far face (up to
    ``same_plane`` beyond): the room's model took the neighbour's face of the partition for
    part of its height (a face split at a height, its upper part on the far face), and the
    wall measured from the two near faces is already there.
    """
    cos_tol = np.cos(p["parallel_angle"])
    keep, notes = [], []
    for piece in left:
        i, lo, hi = piece
        r = runs[i]
        hit = None
        for w in paired:
            if w["band"] != r.band or abs(float(_normal(w["axis"]) @ r.n)) < cos_tol:
                continue
            behind = r.c - float(np.mean(w["axis"], axis=0) @ r.n)
            gap = behind - 0.5 * w["t"]  # > 0: in front of the body; -t..0: inside it or on its far face
            lo_gap = -w["t"] - p["same_plane"] if r.room in w["rooms"] else 0.0
            if not lo_gap < gap <= p["max_partition"]:
                continue
            sw = sorted(float(x @ r.u) for x in w["axis"])
            if min(hi, sw[1]) - max(lo, sw[0]) >= 0.5 * (hi - lo):
                hit = (w, behind - 0.5 * w["t"])
                break
        if hit is None:
            keep.append(piece)
        else:
            where = (f"stand {hit[1]:.2f} m in front of the wall of rooms {hit[0]['rooms']} (furniture or a lower part)"
                     if hit[1] > 0 else f"lie on the far side of the wall of rooms {hit[0]['rooms']} (the neighbour's "
                     "face of the partition)")
            notes.append(f"room {r.room}: faces {[f for f in _span_of(r, lo, hi) if f >= 0]} {where}, no wall of their own")
    return keep, notes


def _drop_unseen_edges(runs: list, left: list, rooms: Sequence) -> tuple[list, list]:
    """Unpaired pieces of rooms seen only through a doorway and not modelled left out.

    Such a room's outline is the free space seen through the doorway: where no room's face lies
    across it, it ends where the view ended (often outside the building, through an exterior door),
    not at a wall face; a wall there would be a guess of its place and thickness.  Its edges that
    pair with a neighbour's face are kept (that face is seen)."""
    unseen = {r.id for r in rooms if r.model is None and r.observed == "partial"}
    keep = [x for x in left if runs[x[0]].room not in unseen]
    dropped = sorted({runs[x[0]].room for x in left if runs[x[0]].room in unseen})
    notes = [f"room {r}: seen only through a doorway and not modelled: its outline's edges with no room's face "
             "across them give no wall (the view ended there, no wall face was seen)" for r in dropped]
    return keep, notes


def _finish(drafts: list) -> tuple:
    """Wall objects with stable ids (by storey, rooms, position)."""

    def key(d):
        m = d["axis"].mean(axis=0)
        return (int(d["band"]), tuple(d["rooms"]), round(float(m[0]), 3), round(float(m[1]), 3))

    out = []
    for k, d in enumerate(sorted(drafts, key=key)):
        out.append(Wall(id=k, storey=key(d)[0], axis=np.asarray(d["axis"], dtype=np.float64),
                        thickness=float(d["t"]), bottom=float(d["z0"]), top=float(d["z1"]),
                        rooms=tuple(int(x) for x in d["rooms"]), thickness_source=d["source"],
                        faces=tuple((int(a), int(b)) for a, b in d["faces"])))
    return tuple(out)


def body_overlaps(walls: Sequence, tol: float) -> list:
    """(wall a, wall b, area m^2) of every two wall bodies overlapping by more than ``tol``."""
    from shapely.geometry import Polygon
    from shapely.strtree import STRtree

    from pcrecon.building.slabs import wall_body

    polys = [Polygon(wall_body(w)) for w in walls]
    tree = STRtree(polys)
    out = []
    for i, q in enumerate(polys):
        for j in tree.query(q):
            j = int(j)
            if j > i and walls[i].storey == walls[j].storey:
                area = q.intersection(polys[j]).area
                if area > tol:
                    out.append((walls[i].id, walls[j].id, float(area)))
    return out


def _sheets_of(points, p: dict, rooms: Sequence = ()):
    """``(run, lo, hi) -> distance or None`` of the sheet of points in front of a run's section
    (:func:`pcrecon.building.face_sheets.sheet_in_front`), the same behind it (the wall's other face:
    :func:`~pcrecon.building.face_sheets.sheet_behind`, the openings of the run's faces left out), and the
    points' :class:`~pcrecon.building.face_sheets.PlanIndex`; (None, None, None) without points."""
    if points is None:
        return None, None, None
    from pcrecon.building.face_sheets import PlanIndex, sheet_behind, sheet_in_front
    from pcrecon.building.wall_points import holes

    index = PlanIndex(points)
    by_id = {r.id: r for r in rooms}

    def sheet(run, lo: float, hi: float):
        return sheet_in_front(index, run.n, run.c, lo, hi, run.z0, run.z1, p)

    def behind(run, lo: float, hi: float):
        return sheet_behind(index, run.n, run.c, lo, hi, run.z0, run.z1, p, holes(by_id.get(run.room), run))

    return sheet, behind, index


def _far_face_pieces(runs: list, ext: list, sheets) -> list:
    """Unpaired pieces on the far face of a partition, moved onto its near face's side: a sheet of the
    scan's points stands in front of the piece inside its room (the partition's near face), so the wall
    is between the two, as thick as their distance (measured, "two faces").  Returns notes."""
    from pcrecon.building.wall_points import sheet_pieces

    return sheet_pieces(runs, ext, sheets, 1.0, lambda room, faces, t: (
        f"room {room}: faces {faces} lie on the far face of a partition (its near face {t:.3f} m in front of "
        f"them in the points): a wall of {t:.3f} m between the two"))


def walls_between_rooms(rooms: Sequence, storeys: Sequence, params: dict | None = None, *,
                        default_thickness: float = 0.2, points: np.ndarray | None = None) -> WallsResult:
    """Walls, openings, adjacency and slabs of a building from its reconstructed rooms.

    Parameters
    ----------
    rooms : sequence of :class:`~pcrecon.building.model.Room`
        With ``model`` (their own reconstruction, local frame) or None (seen only
        through a doorway: their footprint stands for their faces).
    storeys : sequence of :class:`~pcrecon.building.model.Storey`
    params : dict, optional
        Overrides of :data:`WALL_PARAMS` and :data:`pcrecon.building.slabs.SLAB_PARAMS`
        (other names are ignored: they belong to other stages).
    default_thickness : float, metres
        Thickness of an exterior wall with no reveal measured (``--wall-thickness``).
    points : (m, 3) float64, optional
        The scan (local frame): two rooms' faces back to back and unpaired faces are checked for the
        partition's near face in front of them (:mod:`pcrecon.building.face_sheets`).

    Returns
    -------
    WallsResult
    """
    from pcrecon.building.slabs import floor_slabs
    from pcrecon.building.wall_backs import backs, partition_thickness, refit_tilted
    from pcrecon.building.wall_openings import wall_openings
    from pcrecon.building.wall_points import faces_on_points, furniture_fronts, measured_behind, refit_measured

    if not np.isfinite(default_thickness) or default_thickness <= 0:
        raise InvalidParameter(f"default wall thickness must be a positive number of metres, got {default_thickness}")
    p = wall_params(params)
    rooms = sorted(rooms, key=lambda r: r.id)
    runs = [run for r in rooms for run in room_runs(r, p, storey_bands(rooms, storeys))]
    pairs, left = pair_runs(runs, p)
    runs, fixed, notes = refit_tilted(runs, pairs, p, default_thickness)
    if fixed:
        pairs, left = pair_runs(runs, p)
    drafts = [_paired_draft(runs, x) for x in pairs]
    sheets, behind, points_index = _sheets_of(points, p, rooms)
    for q, d in zip(pairs, drafts):
        if q[0] in fixed or q[1] in fixed:  # one of its faces was refitted to the other's line
            d["source"], d["t"] = "partitions", fixed.get(q[0], fixed.get(q[1]))
            notes += refit_measured(runs, q, d, fixed, behind)
    notes += furniture_fronts(runs, pairs, drafts, fixed, points_index, rooms, p)
    notes += faces_on_points(runs, pairs, drafts, fixed, points_index, p)
    # faces of two rooms nearer than a wall: one is a pushed outline or the room split's cut
    back, left, bnotes = backs(runs, pairs, left, rooms, p, default_thickness, sheets, behind)
    drafts += back
    notes += bnotes
    left, snotes = _drop_shadowed(runs, left, drafts, p)
    notes += snotes
    left, unotes = _drop_unseen_edges(runs, left, rooms)
    notes += unotes
    ext, enotes = _exterior_drafts(runs, left, _reveals(rooms, p), p, default_thickness)
    notes += enotes
    for d in ext:
        other = _room_behind(runs, d, rooms, p)
        if other is not None:
            # a wall between two rooms is a partition: as thick as the storey's measured ones (the
            # exterior reveals' depth made it 0.25-0.5 m, reaching into the room behind)
            r = runs[d["run"]]
            d["t"], d["source"] = partition_thickness(pairs, runs, r.band, default_thickness), "partitions"
            d["axis"] = np.array([r.point(s) - r.n * (0.5 * d["t"]) for s in (d["lo"], d["hi"])])
            d["rooms"] = tuple(sorted((r.room, other)))
            if d["rooms"][0] != r.room:
                d["axis"] = d["axis"][::-1].copy()
            notes.append(f"room {r.room}: faces {[f for _, f in d['faces']]} pair with no face of room {other} behind "
                         f"them: a partition of {d['t']:.3f} m (the storey's median partition)")
    notes += measured_behind(runs, ext, behind)
    notes += _far_face_pieces(runs, ext, sheets)
    walls = _finish(join_walls(drafts + ext, p))
    for a, b, area in body_overlaps(walls, p["overlap_tol"]):
        notes.append(f"walls {a} and {b} overlap by {area:.3f} m^2 at their junction")
    for r in rooms:
        if r.observed == "partial" or r.model is None:
            notes.append(f"room {r.id} ({r.name}) is partially observed: "
                         + ("its footprint stands for its faces" if r.model is None else "modelled as far as seen"))
    openings, adjacency, onotes = wall_openings(rooms, walls, p)
    slabs, snotes = floor_slabs(rooms, storeys, walls, p)
    notes = list(dict.fromkeys(notes + onotes + snotes))
    return WallsResult(walls=walls, openings=openings, adjacency=adjacency, slabs=slabs,
                       notes=tuple(notes), parameters=dict(p, default_thickness=float(default_thickness)))
