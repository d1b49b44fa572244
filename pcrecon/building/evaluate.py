"""Scoring a whole-building reconstruction against exact truth (issue 18, "How it is measured").

:func:`score` compares a :class:`pcrecon.building.model.Building` with a
:class:`pcrecon.synth.building.BuildingTruth` (from the generator or from an IFC
model's IfcSpaces, :func:`pcrecon.synth.ifcscan.ifc_building_truth`), both in the
same local frame.  Nothing here is tuned on a method's output: every tolerance is
in :data:`TOLERANCES` with its reason.

* rooms are matched one-to-one (Hungarian, on plan footprint IoU, rooms whose
  floor-to-ceiling ranges overlap); a found room covering >= 2 true rooms
  (each more than half inside it) is a *merge*, a true room covered by >= 2 found
  rooms (each more than half inside it) is a *split*; unmatched true rooms not in a
  merge are *dropped*, unmatched found rooms not in a split *spurious*;
* per matched room: footprint IoU, corner RMSE (true corners to the nearest found
  corner within ``corner_match``), missed and spurious corners, floor and (highest)
  ceiling errors;
* walls (true walls with a room on at least one side): matched to found walls (same storey, parallel, axes within
  ``wall_axis``, overlapping > half the shorter) for thickness errors (partitions
  and exterior walls apart); volumetric IoU of the union of wall bodies (plan
  rectangle axis +- thickness/2, extruded bottom..top) against the true union
  (``wall_iou``) and against the true walls clipped to the floor..ceiling range of the
  rooms beside them (``wall_iou_visible``: what a scan can see);
* storeys matched in elevation order (nearest), elevation errors; slabs matched by
  storey and kind, thickness and top errors;
* openings matched one-to-one by plan centre distance (< ``opening_centre``,
  same storey) and the same rooms (through the room matching): precision and
  recall with and without the kind, width / height / sill errors of the matched ones;
  closed doors are not required (a found opening on one is neither a hit nor a false
  positive, counted apart);
* door adjacency: the room-door-room graph (through the room matching) vs truth;
* rooms without a station in the truth must come out ``observed == "partial"``, the others
  "full" (``observed_flag_errors``).

Beside it: stairs (:mod:`~pcrecon.building.evaluate_stairs`), runs over generated seeds
(:mod:`~pcrecon.building.evaluate_seeds`), the truth or a single-room result as a Building
(:mod:`~pcrecon.building.evaluate_truth`); their names stay importable from here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from pcrecon.building.model import OUTSIDE, Building
from pcrecon.building.slabs import wall_body

#: name -> (value, reason)
TOLERANCES = {
    "room_iou_min": (0.5, "a found room matches a true room only above this footprint IoU"),
    "cover_min": (0.5, "share of a room inside another for merge / split"),
    "corner_match": (0.10, "issue 18: corners matched within 10 cm"),
    "collinear": (1e-3, "vertices closer than this to the line of their neighbours are not corners (m)"),
    "wall_angle": (np.radians(5.0), "walls parallel within 5 degrees"),
    "wall_axis": (0.15, "axes of matched walls within 15 cm (more than a partition's thickness)"),
    "opening_centre": (0.3, "issue 18: openings matched by centre within 0.3 m"),
    "storey_match": (1.0, "storeys matched within 1 m of elevation"),
    "z_overlap": (0.5, "rooms compared when their height ranges overlap by half the shorter"),
}


#: issue 18's acceptance figures: name -> (comparison, target, reason)
TARGETS = {
    "rooms_merged_split_dropped_spurious": ("==", 0, "every room its own IfcSpace"),
    "min_room_iou": (">=", 0.95, "plan footprint IoU per room"),
    "max_corner_rmse": ("<=", 0.01, "corner RMSE per room (m)"),
    "spurious_corners": ("==", 0, "no spurious corners"),
    "max_partition_thickness_error": ("<=", 0.01, "partitions found with thickness within 1 cm"),
    "wall_iou": (">=", 0.90, "volumetric IoU of the wall bodies against the true walls"),
    "max_storey_elevation_error": ("<=", 0.01, "storey elevations within 1 cm"),
    "max_slab_thickness_error": ("<=", 0.01, "slab thickness within 1 cm"),
    "opening_precision_kind": ("==", 1.0, "doors and windows: precision 1 with the right kind"),
    "opening_recall_kind": ("==", 1.0, "doors and windows: recall 1 with the right kind"),
    "adjacency_exact": ("==", True, "room - door - room graph as the truth's"),
    "observed_flag_errors": ("==", 0, "rooms seen only through a doorway marked partial, the others not"),
}

#: overlay precision (m): GEOS overlays of polygons with near-collinear edges (1e-11 m
#: tessellation noise) can go wrong without a grid
GRID = 1e-6


def _tol(name: str) -> float:
    return float(TOLERANCES[name][0])


@dataclass(frozen=True)
class RoomScore:
    truth: int  # true room id
    found: int  # found room id, -1 when not matched
    name: str
    iou: float
    corner_rmse: float  # metres; nan when no corner matched
    corners_missed: int
    corners_spurious: int
    has_station: bool
    floor_error: float = float("nan")  # found - true, metres
    ceiling_error: float = float("nan")  # found - true (highest ceiling), metres


@dataclass(frozen=True)
class BuildingScore:
    """All figures of one comparison.

    Counts are ints, errors in metres (found - true), ratios in [0, 1].  ``rooms`` holds
    one :class:`RoomScore` per true room.  ``.as_dict()`` gives a JSON-able dict.
    """

    rooms_true: int
    rooms_found: int
    rooms_matched: int
    merged: int  # found rooms that cover several true rooms
    split: int  # true rooms cut into several found rooms
    dropped: int
    spurious: int
    rooms: tuple
    min_room_iou: float
    max_corner_rmse: float
    observed_flag_errors: int  # matched rooms whose "partial" flag disagrees with the truth's has_station
    spurious_corners: int
    missed_corners: int
    partition_thickness_errors: tuple
    exterior_thickness_errors: tuple
    walls_matched: int
    walls_true: int
    wall_iou: float  # against the true wall bodies (floor to slab underside)
    wall_iou_visible: float  # against their parts between the adjacent rooms' floors and ceilings
    storeys_true: int
    storeys_found: int
    storey_elevation_errors: tuple
    slab_thickness_errors: tuple
    slab_top_errors: tuple
    openings_true: int
    openings_found: int
    opening_precision: float
    opening_recall: float
    opening_precision_kind: float
    opening_recall_kind: float
    opening_recall_position: float  # matched by centre only, rooms not checked (diagnostic)
    closed_doors_found: int
    opening_width_errors: tuple  # found - true per matched opening (right kind), metres
    opening_height_errors: tuple
    opening_sill_errors: tuple
    adjacency_true: int
    adjacency_found: int
    adjacency_correct: int
    adjacency_exact: bool
    details: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["rooms"] = [asdict(r) for r in self.rooms]
        for k, v in list(d.items()):
            if isinstance(v, tuple):
                d[k] = list(v)
        return _clean(d)

    def targets(self) -> dict:
        """Issue 18's acceptance figures: ``{name: {"value", "target", "ok"}}`` (see :data:`TARGETS`)."""
        def worst(errs):
            return float(max((abs(e) for e in errs), default=float("nan")))

        values = {
            "rooms_merged_split_dropped_spurious": self.merged + self.split + self.dropped + self.spurious,
            "min_room_iou": self.min_room_iou,
            "max_corner_rmse": self.max_corner_rmse,
            "spurious_corners": self.spurious_corners,
            "max_partition_thickness_error": worst(self.partition_thickness_errors),
            "wall_iou": self.wall_iou,
            "max_storey_elevation_error": worst(self.storey_elevation_errors),
            "max_slab_thickness_error": worst(self.slab_thickness_errors),
            "opening_precision_kind": self.opening_precision_kind,
            "opening_recall_kind": self.opening_recall_kind,
            "adjacency_exact": self.adjacency_exact,
            "observed_flag_errors": self.observed_flag_errors,
        }
        out = {}
        for name, v in values.items():
            op, target, _why = TARGETS[name]
            if isinstance(v, float) and not np.isfinite(v):
                ok = False
            elif op == "<=":
                ok = v <= target
            elif op == ">=":
                ok = v >= target
            else:
                ok = v == target
            out[name] = {"value": _clean(v), "target": f"{op} {target}", "ok": bool(ok)}
        return out

    @property
    def perfect(self) -> bool:
        """Every issue-18 criterion met at 1e-6 (for the truth scored against itself)."""
        return (self.merged == self.split == self.dropped == self.spurious == 0
                and self.min_room_iou > 1 - 1e-6 and self.max_corner_rmse < 1e-6 and self.spurious_corners == 0
                and self.wall_iou > 1 - 1e-6 and self.opening_precision_kind == self.opening_recall_kind == 1.0
                and self.adjacency_exact and self.observed_flag_errors == 0)


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    return x


# ------------------------------------------------------------------ geometry
def _poly(p):
    from shapely.geometry import Polygon

    import shapely

    g = Polygon(np.asarray(p, float))
    g = g if g.is_valid else g.buffer(0)
    return shapely.set_precision(g, GRID)


def corners_of(poly: np.ndarray, tol: float | None = None) -> np.ndarray:
    """Vertices of a plan polygon that are corners (not collinear with their neighbours, not repeated)."""
    tol = _tol("collinear") if tol is None else tol
    p = np.asarray(poly, float).reshape(-1, 2)
    keep = []
    for _ in range(3):
        n = len(p)
        if n < 3:
            break
        keep = []
        for i in range(n):
            a, b, c = p[i - 1], p[i], p[(i + 1) % n]
            ab = c - a
            L = np.linalg.norm(ab)
            if np.linalg.norm(b - a) < tol:
                continue
            dist = abs(ab[0] * (b - a)[1] - ab[1] * (b - a)[0]) / L if L > 0 else 0.0
            if dist > tol:
                keep.append(i)
        if len(keep) == n:
            break
        p = p[keep]
    return p


def _corner_score(found: np.ndarray, true: np.ndarray, tol: float):
    """RMSE of true corners matched one-to-one to found corners within tol; missed; spurious."""
    from scipy.optimize import linear_sum_assignment

    f, t = corners_of(found), corners_of(true)
    if len(f) == 0 or len(t) == 0:
        return float("nan"), len(t), len(f)
    d = np.linalg.norm(t[:, None] - f[None], axis=2)
    cost = np.where(d <= tol, d, 1e6)
    ri, ci = linear_sum_assignment(cost)
    ok = d[ri, ci] <= tol
    m = int(ok.sum())
    rmse = float(np.sqrt(np.mean(d[ri, ci][ok] ** 2))) if m else float("nan")
    return rmse, len(t) - m, len(f) - m


def _z_overlap(a0, a1, b0, b1) -> bool:
    ov = min(a1, b1) - max(a0, b0)
    return ov >= _tol("z_overlap") * min(a1 - a0, b1 - b0)


def _wall_volume_iou(found: list, true: list) -> float:
    """Volumetric IoU of two sets of (plan polygon (k, 2), bottom, top) bodies (union vs union)."""
    import shapely

    zs = sorted({z for _, b, t in found + true for z in (b, t)})
    inter = union = 0.0
    for z0, z1 in zip(zs[:-1], zs[1:]):
        zm = 0.5 * (z0 + z1)
        fa = [_poly(p) for p, b, t in found if b < zm < t]
        ta = [_poly(p) for p, b, t in true if b < zm < t]
        fu = shapely.union_all(fa, grid_size=GRID) if fa else None
        tu = shapely.union_all(ta, grid_size=GRID) if ta else None
        if fu is None and tu is None:
            continue
        if fu is None or tu is None:
            union += (fu or tu).area * (z1 - z0)
            continue
        inter += fu.intersection(tu, grid_size=GRID).area * (z1 - z0)
        union += fu.union(tu, grid_size=GRID).area * (z1 - z0)
    return inter / union if union > 0 else float("nan")


def _walls_match(fw, tw, found_storey) -> bool:
    """``fw`` (found) lies on ``tw`` (true): storey ``found_storey`` (the true storey's match),
    parallel, axes close, overlapping more than half the shorter."""
    if fw.storey != found_storey:
        return False
    fa, ta = np.asarray(fw.axis, float), np.asarray(tw.axis, float)
    df, dt = fa[1] - fa[0], ta[1] - ta[0]
    lf, lt = np.linalg.norm(df), np.linalg.norm(dt)
    if lf == 0 or lt == 0:
        return False
    df, dt = df / lf, dt / lt
    if abs(df[0] * dt[1] - df[1] * dt[0]) > np.sin(_tol("wall_angle")):
        return False
    n = np.array([-dt[1], dt[0]])
    if abs(np.dot(0.5 * (fa[0] + fa[1]) - ta[0], n)) > _tol("wall_axis"):
        return False
    s = sorted([np.dot(fa[0] - ta[0], dt), np.dot(fa[1] - ta[0], dt)])
    ov = min(s[1], lt) - max(s[0], 0.0)
    return ov > 0.5 * min(lf, lt)


# ------------------------------------------------------------------ score
def score(building: Building, truth) -> BuildingScore:
    """Score ``building`` against ``truth`` (a :class:`pcrecon.synth.building.BuildingTruth`)."""
    T, F = list(truth.rooms), list(building.rooms)
    rm = _match_rooms(T, F)
    s_err, s_map = _match_storeys(list(truth.storeys), list(building.storeys))
    # walls (true walls with no room on either side are left out: nothing could see them)
    FW = list(building.walls)
    TW = [w for w in truth.walls if any(r != OUTSIDE for r in w.rooms)]
    walls = _wall_scores(TW, FW, T, s_map)
    slab_err, slab_top = _slab_errors(truth, building, s_map)
    op = _opening_scores(list(truth.openings), list(building.openings), TW, FW, s_map, rm.t2f)
    t_adj, f_adj, correct, exact = _adjacency(truth, building, rm.t2f)
    # rooms seen only through a doorway must say so ("partial"), the others must not
    partial_wrong = 0
    for i, j in rm.match.items():
        want = "full" if bool(getattr(T[i], "has_station", True)) else "partial"
        if getattr(F[j], "observed", "full") != want:
            partial_wrong += 1

    room_scores, match = rm.room_scores, rm.match
    ious = [r.iou for r in room_scores]
    rmses = [r.corner_rmse for r in room_scores if np.isfinite(r.corner_rmse)]
    return BuildingScore(
        rooms_true=len(T), rooms_found=len(F), rooms_matched=len(match), merged=len(rm.merged_f),
        split=len(rm.split_t), dropped=len(rm.dropped), spurious=len(rm.spurious), rooms=tuple(room_scores),
        min_room_iou=float(min(ious)) if ious else float("nan"),
        max_corner_rmse=float(max(rmses)) if rmses else float("nan"),
        observed_flag_errors=partial_wrong,
        spurious_corners=int(sum(r.corners_spurious for r in room_scores)),
        missed_corners=int(sum(r.corners_missed for r in room_scores)),
        partition_thickness_errors=tuple(walls["part_err"]), exterior_thickness_errors=tuple(walls["ext_err"]),
        walls_matched=walls["matched"], walls_true=len(TW), wall_iou=float(walls["iou"]),
        wall_iou_visible=float(walls["iou_visible"]),
        storeys_true=len(truth.storeys), storeys_found=len(building.storeys), storey_elevation_errors=tuple(s_err),
        slab_thickness_errors=tuple(slab_err), slab_top_errors=tuple(slab_top),
        **op, adjacency_true=len(t_adj), adjacency_found=len(f_adj),
        adjacency_correct=correct, adjacency_exact=bool(exact),
        details={"room_match": {int(T[i].id): int(F[j].id) for i, j in match.items()},
                 "merged_found_rooms": [int(F[j].id) for j in rm.merged_f],
                 "split_true_rooms": [int(T[i].id) for i in rm.split_t],
                 "dropped_true_rooms": [int(T[i].id) for i in rm.dropped],
                 "spurious_found_rooms": [int(F[j].id) for j in rm.spurious]},
    )


@dataclass(frozen=True, eq=False)
class _RoomMatch:
    # true rooms matched to found ones (one to one by footprint IoU) and what is left over
    match: dict  # true index -> found index
    merged_f: list  # found rooms holding two or more true ones
    split_t: list  # true rooms split into two or more found ones
    dropped: list
    spurious: list
    room_scores: list
    t2f: dict  # true room id -> found room id


def _match_rooms(T: list, F: list) -> _RoomMatch:
    from scipy.optimize import linear_sum_assignment

    tp = [_poly(r.footprint) for r in T]
    fp = [_poly(r.footprint) for r in F]
    iou = np.zeros((len(T), len(F)))
    inter = np.zeros((len(T), len(F)))
    for i, (tr, tg) in enumerate(zip(T, tp)):
        for j, (fr, fg) in enumerate(zip(F, fp)):
            if not _z_overlap(tr.floor, tr.ceiling, fr.floor, fr.ceiling):
                continue
            a = tg.intersection(fg, grid_size=GRID).area
            if a <= 0:
                continue
            inter[i, j] = a
            iou[i, j] = a / (tg.area + fg.area - a)
    match = {}
    if len(T) and len(F):
        ri, ci = linear_sum_assignment(-iou)
        for i, j in zip(ri, ci):
            if iou[i, j] >= _tol("room_iou_min"):
                match[int(i)] = int(j)
    tarea = np.array([g.area for g in tp])
    farea = np.array([g.area for g in fp])
    cover_t = inter / np.maximum(tarea[:, None], 1e-12)  # share of the true room in the found one
    cover_f = inter / np.maximum(farea[None, :], 1e-12)  # share of the found room in the true one
    merged_f = [j for j in range(len(F)) if (cover_t[:, j] > _tol("cover_min")).sum() >= 2]
    split_t = [i for i in range(len(T)) if (cover_f[i, :] > _tol("cover_min")).sum() >= 2]
    in_merge = {i for j in merged_f for i in np.flatnonzero(cover_t[:, j] > _tol("cover_min"))}
    in_split = {j for i in split_t for j in np.flatnonzero(cover_f[i, :] > _tol("cover_min"))}
    matched_f = set(match.values())
    dropped = [i for i in range(len(T)) if i not in match and i not in in_merge and i not in split_t]
    spurious = [j for j in range(len(F)) if j not in matched_f and j not in in_split and j not in merged_f]
    room_scores = []
    tol_c = _tol("corner_match")
    for i, tr in enumerate(T):
        j = match.get(i)
        if j is None:
            room_scores.append(RoomScore(tr.id, -1, tr.name, 0.0, float("nan"), len(corners_of(tr.footprint)), 0,
                                         bool(getattr(tr, "has_station", True))))
            continue
        rmse, miss, spur = _corner_score(F[j].footprint, tr.footprint, tol_c)
        room_scores.append(RoomScore(tr.id, F[j].id, tr.name, float(iou[i, j]), rmse, miss, spur,
                                     bool(getattr(tr, "has_station", True)), float(F[j].floor - tr.floor),
                                     float(F[j].ceiling - tr.ceiling)))
    t2f = {T[i].id: F[j].id for i, j in match.items()}
    return _RoomMatch(match, merged_f, split_t, dropped, spurious, room_scores, t2f)


def _match_storeys(TS: list, FS: list) -> tuple[list, dict]:
    # elevation errors of the matched storeys, true storey index -> found storey index
    s_err, s_map = [], {}
    for ts in TS:
        if not FS:
            break
        fs = min(FS, key=lambda s: abs(s.elevation - ts.elevation))
        if abs(fs.elevation - ts.elevation) <= _tol("storey_match"):
            s_err.append(float(fs.elevation - ts.elevation))
            s_map[ts.index] = fs.index
    return s_err, s_map


def _wall_scores(TW: list, FW: list, T: list, s_map: dict) -> dict:
    # thickness errors of the matched walls and the wall volume IoU (all, and the visible part)
    part_err, ext_err, wm = [], [], 0
    for tw in TW:
        cands = [fw for fw in FW if _walls_match(fw, tw, s_map.get(tw.storey, -1))]
        if not cands:
            continue
        wm += 1
        fw = min(cands, key=lambda w: abs(w.thickness - tw.thickness))
        (ext_err if OUTSIDE in tw.rooms else part_err).append(float(fw.thickness - tw.thickness))
    found_bodies = [(wall_body(w), w.bottom, w.top) for w in FW]
    wall_iou = _wall_volume_iou(found_bodies, [(wall_body(w), w.bottom, w.top) for w in TW])
    # the visible part: each true wall clipped to the floor..ceiling range of the rooms beside it
    # (a scan cannot see a wall above a suspended ceiling or inside a ceiling void)
    by_id = {r.id: r for r in T}
    vis = []
    for w in TW:
        rs = [by_id[r] for r in w.rooms if r in by_id]
        b = max(w.bottom, min(r.floor for r in rs))
        t_ = min(w.top, max(r.ceiling for r in rs))
        if t_ > b:
            vis.append((wall_body(w), b, t_))
    return {"part_err": part_err, "ext_err": ext_err, "matched": wm, "iou": wall_iou,
            "iou_visible": _wall_volume_iou(found_bodies, vis)}


def _slab_errors(truth, building: Building, s_map: dict) -> tuple[list, list]:
    # thickness and top errors of the true slabs matched (same kind, matched storey, nearest top)
    slab_err, slab_top = [], []
    for tsl in truth.slabs:
        fstorey = s_map.get(tsl.storey)
        c = [s for s in building.slabs if s.kind == tsl.kind and s.storey == fstorey]
        if not c:
            continue
        fsl = min(c, key=lambda s: abs(s.top - tsl.top))
        slab_err.append(float(fsl.thickness - tsl.thickness))
        slab_top.append(float(fsl.top - tsl.top))
    return slab_err, slab_top


def _opening_scores(TO: list, FO: list, TW: list, FW: list, s_map: dict, t2f: dict) -> dict:
    """The opening fields of :class:`BuildingScore`: matched by centre within the same
    storey, with (``opening_precision``...) and without (``..._position``) the rooms they join."""
    from scipy.optimize import linear_sum_assignment

    f_storey = {fwall.id: fwall.storey for fwall in FW}
    t_storey = {w.id: w.storey for w in TW}
    f2t = {v: k for k, v in t2f.items()}

    def f_rooms_in_truth(o):
        return frozenset(f2t.get(r, -99 - k) if r != OUTSIDE else OUTSIDE for k, r in enumerate(o.rooms))

    def assign(check_rooms: bool):
        cost = np.full((len(TO), len(FO)), 1e6)
        for i, to in enumerate(TO):
            for j, fo in enumerate(FO):
                ts_ = t_storey.get(to.wall)
                if ts_ is not None and s_map.get(ts_) != f_storey.get(fo.wall, s_map.get(ts_)):
                    continue
                d = float(np.linalg.norm(np.asarray(fo.centre, float) - np.asarray(to.centre, float)))
                if d <= _tol("opening_centre") and (not check_rooms or f_rooms_in_truth(fo) == frozenset(to.rooms)):
                    cost[i, j] = d
        if not (len(TO) and len(FO)):
            return []
        ri, ci = linear_sum_assignment(cost)
        return [(int(i), int(j)) for i, j in zip(ri, ci) if cost[i, j] < 1e6]

    pairs = assign(True)
    required = [i for i, o in enumerate(TO) if not (o.kind == "door" and o.closed)]
    pos_hit = [(i, j) for i, j in assign(False) if i in required]
    hit = [(i, j) for i, j in pairs if i in required]
    on_closed = [(i, j) for i, j in pairs if i not in required]
    hit_kind = [(i, j) for i, j in hit if FO[j].kind == TO[i].kind]
    op_err = {k: tuple(float(getattr(FO[j], k) - getattr(TO[i], k)) for i, j in hit_kind)
              for k in ("width", "height", "sill")}
    n_f = len(FO) - len(on_closed)
    none_found = 1.0 if not required else 0.0
    return dict(
        openings_true=len(required), openings_found=len(FO),
        opening_precision=float(len(hit) / n_f if n_f else none_found),
        opening_recall=float(len(hit) / len(required) if required else 1.0),
        opening_precision_kind=float(len(hit_kind) / n_f if n_f else none_found),
        opening_recall_kind=float(len(hit_kind) / len(required) if required else 1.0),
        opening_recall_position=float(len(pos_hit) / len(required) if required else 1.0),
        closed_doors_found=len(on_closed), opening_width_errors=op_err["width"],
        opening_height_errors=op_err["height"], opening_sill_errors=op_err["sill"])


def _adjacency(truth, building: Building, t2f: dict):
    # adjacency through doors (closed doors included on both sides when found), in true room ids
    t_adj = {tuple(sorted(p)) for p in truth.adjacency(closed=False)}
    t_adj_all = {tuple(sorted(p)) for p in truth.adjacency(closed=True)}
    f2t = {v: k for k, v in t2f.items()}
    f_adj = set()
    for a, _oid, b in building.adjacency:
        ta = OUTSIDE if a == OUTSIDE else f2t.get(a, -1000 - a)
        tb = OUTSIDE if b == OUTSIDE else f2t.get(b, -1000 - b)
        f_adj.add(tuple(sorted((ta, tb))))
    return t_adj, f_adj, len(f_adj & t_adj_all), t_adj <= f_adj <= t_adj_all


#: names whose code moved to topic modules (issue 20), still importable from here
_MOVED = {"truth_as_building": "evaluate_truth", "single_room_building": "evaluate_truth",
          "score_on_seeds": "evaluate_seeds", "aggregate": "evaluate_seeds",
          "STAIR_TOLERANCES": "evaluate_stairs", "StairScore": "evaluate_stairs", "score_stairs": "evaluate_stairs"}


def __getattr__(name: str):
    # lazily: the moved modules import this one (tolerances, overlay helpers, score)
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(f"pcrecon.building.{_MOVED[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
