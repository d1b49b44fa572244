"""Sloped ceilings (issue 19): the tilted planes of a pitched roof seen from inside a room.

A room under a pitched roof is its plan outline extruded up to a ceiling made of
horizontal and tilted planar pieces: a 2.5D height field ``z(x, y) = min over the
ceiling planes`` (a gable roof of two slopes, a one-sided lean-to, a slope meeting a
flat collar ceiling).  The Manhattan method (:mod:`pcrecon.manhattan.reconstruct`)
models boxes; this module finds the tilted pieces so that

* :func:`sloped_ceilings` reports each one (pitch, the plan direction it falls
  towards, its area and height range), and
* :func:`clip_to_ceilings` cuts a room's vertical prism by them (the solid under
  the roof), which :func:`sloped_room` applies to a Manhattan model of the room
  below the slopes (walls, floor, openings).

Detection: 5 cm voxel representatives, a normal per point from its 16 nearest
neighbours (:func:`pcrecon.geometry.neighbourhoods.neighbourhood_pca`), points whose
normal is tilted 15-60 degrees from the vertical (with a margin, :data:`SLOPES`)
and planar; the densest normal direction among them, the peak of its plane offsets,
a least-squares plane through its inliers, kept when its inliers cover enough area
on a plane grid and lie above the stations (seen from below: a ceiling, not a ramp
or a desk's slanted top).  Repeated on what is left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError

#: name -> (value, reason)
SLOPES = {
    "voxel": (0.05, "points are thinned to one per voxel this size (m): the scanner's density near the "
                    "station must not outweigh the far slope"),
    "knn": (16, "neighbours of a point's normal: a 20-40 cm patch at 5 cm voxels, flat on a roof slope"),
    "planarity": (0.02, "smallest / sum of the neighbourhood eigenvalues above this: not planar "
                        "(edges, clutter), no normal"),
    "min_pitch": (12.0, "degrees; the issue's pitched roofs are 15-60, minus a margin for the normal noise; "
                        "flatter is a horizontal ceiling to the Manhattan method"),
    "max_pitch": (63.0, "degrees; steeper is a wall leaning in, not a roof slope (60 + margin)"),
    "normal_cone": (6.0, "degrees; points whose normal is within this of the candidate's are on its plane"),
    "seeds": (400, "candidate normals tried for the densest direction (seeded)"),
    "offset_bin": (0.02, "m; histogram bin of the plane offsets along a candidate normal"),
    "inlier": (0.03, "m; a point this close to the plane is on it (noise 2-5 mm + voxel representative)"),
    "cell": (0.10, "m; grid cell on the plane for its covered area"),
    "min_area": (1.0, "m^2; a sloped ceiling covers at least this much (a desk top or a stair's "
                      "slanted stringer does not)"),
    "above_station": (0.2, "m; a ceiling piece's median height is this far above the highest station"),
    "below_margin": (0.5, "m; points this far below the ceiling limit still enter (the lower edge of a "
                          "slope's patch keeps its neighbours)"),
    "quick_voxel": (0.10, "m; voxels of the quick reject (a box room's check stays a small fraction of its build)"),
    "quick_points": (12000, "points the quick reject thins at most (every k-th of the scan's)"),
    "quick_knn": (10, "neighbours of a normal in the quick reject (a 30 cm patch at 10 cm voxels)"),
    "max_planes": (6, "planes tried at most (a hip roof has 4 slopes, dormers add 2)"),
}

#: m; a box model's sloped ceilings are looked for this far around its plan extent (a box under
#: the ridge of a gable roof is narrower than the slopes over the room)
SLOPE_REACH = 1.0
#: m; points of a sloped ceiling's plane this far below its 5th-percentile height are lifted too
#: (the slope's lowest strip, down to the knee wall)
LIFT_BELOW = 0.6
#: m; below that, the plane's points are lifted as far down as their heights follow each other without a
#: larger gap: the slope's far, grazing strip (its 5th percentile is set by the dense part near the station:
#: wide-building 408's 36-degree slope, 5th percentile 0.84 m above its foot, its strip's points 1-2 mm apart
#: in height down to the knee wall's top; left unlifted, the box's ceiling-level outline ended 0.33 m short and
#: took a clutter box's front for the wall).  Under the slope's foot nothing of the room lies on the plane (it
#: goes on outside, beyond the knee wall): the next points on it are at least a knee wall's height lower
LIFT_GAP = 0.1
#: m; the lifted points go this far above the sloped ceilings' highest points (95th percentile):
#: above any ridge, which the planes' cut then makes (a ridge 2 m wide at 30 degrees is 0.6 m above
#: its slopes' 95th-percentile points)
LIFT_ABOVE = 1.0
#: m; a collar ceiling lies at most this far above the slopes' highest point (they meet it; the
#: points on the slope just under it are within a few centimetres of its plane)
COLLAR_ABOVE = 0.10
#: points of a scan the quick reject of a box model starts from (every k-th)
QUICK_SAMPLE = 100_000
#: m; the quick reject of a box model keeps this clear of its plan extent's edges (its walls)
SLOPE_WALL_CLEAR = 0.3
#: m^2; a sloped ceiling beyond an open side of a box model (no wall found there: the box ends where
#: the ceiling points end) is taken from this area on, not :data:`SLOPES` ``min_area``: a slope over
#: the rest of the room seen only in a patch (a hatch's view, a glazed or dark slope) is the reason
#: the box found no wall there, and the box is not the room (attic seed 6 with its slope cut to a
#: patch: a 62.8 m^3 box under the collar for the 78.7 m^3 room, exit 0).  sloped_model then refuses
#: it by coverage; nothing of a box room's own ceiling is looked at with this area
OPEN_SIDE_MIN_AREA = 0.2
#: m; a sloped plane whose low end (5th-percentile height) lies this far above the box model's
#: highest level ceiling is not the room's: the scanner saw it over that ceiling, through an
#: opening in it (FZK-Haus Wohnen, ceiling 2.5 m, the roof's slopes from 3.5 m through the
#: Galerie's stair opening); a box that took a ridge or a collar for its ceiling has the slopes
#: starting below it (the Galerie: 4.1 m under a 5.9 m ridge strip)
SLOPE_OVER_CEILING = 0.3


@dataclass(frozen=True)
class SlopedCeiling:
    """A tilted planar piece of a room's ceiling.

    Parameters
    ----------
    normal : (3,) float64
        Unit normal pointing up (``normal[2] > 0``); the plane is ``normal . p = offset``.
    offset : float, metres
    pitch_deg : float
        Angle between the plane and the horizontal (degrees).
    falls_towards_deg : float
        Plan direction the slope goes down to, counter-clockwise from the frame's +x (degrees, [0, 360)).
    area : float, square metres
        Area its points cover on the plane (10 cm cells).
    z_range : (2,) float64, metres
        5th and 95th percentile height of its points.
    points : int
        Voxel representatives on it.
    rms : float, metres
        Root-mean-square distance of those points to the plane.
    """

    normal: np.ndarray
    offset: float
    pitch_deg: float
    falls_towards_deg: float
    area: float
    z_range: np.ndarray
    points: int
    rms: float

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Height of the plane above the plan points ``xy`` ((m, 2) metres)."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        return (self.offset - xy @ self.normal[:2]) / self.normal[2]

    def describe(self) -> str:
        """One line for notes and error messages."""
        return (f"sloped ceiling pitched {self.pitch_deg:.1f} deg, falling towards {self.falls_towards_deg:.0f} deg "
                f"(plan, from +x), {self.area:.1f} m^2 between {self.z_range[0]:.2f} and {self.z_range[1]:.2f} m")


class SlopedCeilingError(ReconstructionError):
    """A room under sloped ceilings the box model cannot represent; ``ceilings`` lists them."""

    def __init__(self, message: str, ceilings: tuple):
        super().__init__(message)
        self.ceilings = tuple(ceilings)


def _thin(xyz: np.ndarray, size: float) -> np.ndarray:
    from pcrecon.geometry.grids import packed_keys, unique_keys

    # the first point of each voxel (deterministic: scan order)
    keys = packed_keys(xyz, size)
    _, inv = unique_keys(keys, return_inverse=True)
    _, first = np.unique(inv, return_index=True)
    return xyz[np.sort(first)]


def _normals(p: np.ndarray, k: int, planarity: float) -> tuple[np.ndarray, np.ndarray]:
    from pcrecon.geometry.neighbourhoods import knn, knn_tree, neighbourhood_pca

    k = min(k, len(p))
    _, idx = knn(knn_tree(p), p, k)
    ev, vec = neighbourhood_pca(p, np.asarray(idx).reshape(len(p), k))
    n = vec[:, :, 0]
    n = n * np.where(n[:, 2:3] < 0, -1.0, 1.0)  # up
    flat = ev[:, 0] / np.maximum(ev.sum(axis=1), 1e-12) < planarity
    return n, flat


def sloped_ceilings(xyz: np.ndarray, stations: np.ndarray | None = None, seed: int = 0,
                    params: dict | None = None, quick: np.ndarray | None = None) -> tuple:
    """The sloped ceiling pieces of a scan (levelled frame: z up), largest first.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    stations : (k, 3) float64, optional
        Scanner positions: a ceiling piece lies above the highest; without them, above the
        median height of the thinned scan.
    seed : int
    params : dict, optional
        Overrides of :data:`SLOPES` values.
    quick : (m, 3) float64, optional
        The points of the quick reject (default ``xyz``): a subset where any sloped ceiling
        must show (a box model's interior under its ceiling).

    Returns
    -------
    tuple of SlopedCeiling
    """
    p = {k: v[0] for k, v in SLOPES.items()}
    p.update(params or {})
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) < 100:
        return ()
    if stations is not None and len(np.asarray(stations).reshape(-1, 3)):
        z_min = float(np.asarray(stations, float).reshape(-1, 3)[:, 2].max()) + p["above_station"]
    else:
        z_min = float(np.median(_thin(xyz, p["quick_voxel"])[:, 2]))
    # only what lies above the stations (less the margin) can be a ceiling: the floor and the
    # furniture never enter the normals
    xyz = xyz[xyz[:, 2] >= z_min - p["below_margin"]]
    quick = xyz if quick is None else np.asarray(quick, dtype=np.float64).reshape(-1, 3)
    if not _maybe_sloped(quick[quick[:, 2] >= z_min], p):
        return ()
    pts = _thin(xyz, p["voxel"])
    if len(pts) < p["knn"] * 4:
        return ()
    n, flat = _normals(pts, int(p["knn"]), p["planarity"])
    tilt = np.degrees(np.arccos(np.clip(n[:, 2], -1.0, 1.0)))
    cand = np.flatnonzero(flat & (tilt >= p["min_pitch"]) & (tilt <= p["max_pitch"]))
    rng = np.random.default_rng(seed)
    cos_cone = np.cos(np.radians(p["normal_cone"]))
    out = []
    left = cand
    cell_area = p["cell"] ** 2
    for _ in range(int(p["max_planes"])):
        if len(left) < 50:
            break
        trial = left if len(left) <= p["seeds"] else rng.choice(left, int(p["seeds"]), replace=False)
        agree = (n[trial] @ n[left].T) >= cos_cone
        best = trial[int(np.argmax(agree.sum(axis=1)))]
        near = left[(n[left] @ n[best]) >= cos_cone]
        nn = n[near].mean(axis=0)
        nn /= np.linalg.norm(nn)
        d = pts[near] @ nn
        b = p["offset_bin"]
        h, edges = np.histogram(d, bins=max(1, int(np.ceil(np.ptp(d) / b)) + 1))
        d0 = 0.5 * (edges[np.argmax(h)] + edges[np.argmax(h) + 1])
        on = near[np.abs(d - d0) < p["inlier"]]
        normal, off = nn, d0
        for _it in range(2):  # least squares, then its inliers again (the plane from the points, not the histogram)
            if len(on) < 3:
                break
            c = pts[on].mean(axis=0)
            _, _, vt = np.linalg.svd(pts[on] - c, full_matrices=False)
            normal = vt[2] if vt[2, 2] > 0 else -vt[2]
            off = float(normal @ c)
            on = near[np.abs(pts[near] @ normal - off) < p["inlier"]]
        left = np.setdiff1d(left, near if len(on) < 3 else np.union1d(on, near), assume_unique=True)
        if len(on) < 3:
            continue
        area = _covered(pts[on], normal, p["cell"]) * cell_area
        zs = pts[on, 2]
        pitch = float(np.degrees(np.arccos(np.clip(normal[2], -1.0, 1.0))))
        if area < p["min_area"] or np.median(zs) < z_min or not (p["min_pitch"] <= pitch <= p["max_pitch"]):
            continue
        res = pts[on] @ normal - off
        fall = float(np.degrees(np.arctan2(normal[1], normal[0])) % 360.0)
        out.append(SlopedCeiling(normal.copy(), off, pitch, fall, float(area),
                                 np.percentile(zs, [5, 95]), int(len(on)), float(np.sqrt(np.mean(res ** 2)))))
    return tuple(sorted(out, key=lambda s: -s.area))


def _maybe_sloped(xyz: np.ndarray, p: dict) -> bool:
    # quick reject on coarse voxels (a box room's check costs a small fraction of its build):
    # fewer tilted planar cells than half the smallest ceiling's area
    # (every k-th point first, k fixed by the count: what a 10 cm voxel needs is still there)
    q = _thin(xyz[::max(1, len(xyz) // int(p["quick_points"]))], p["quick_voxel"])
    if len(q) < p["quick_knn"] * 4:
        return False
    n, flat = _normals(q, int(p["quick_knn"]), p["planarity"])
    tilt = np.degrees(np.arccos(np.clip(n[:, 2], -1.0, 1.0)))
    k = np.count_nonzero(flat & (tilt >= p["min_pitch"]) & (tilt <= p["max_pitch"]))
    return k * p["quick_voxel"] ** 2 >= 0.5 * p["min_area"]


def _covered(q: np.ndarray, normal: np.ndarray, cell: float) -> int:
    # cells of a grid on the plane that hold a point
    u = np.cross(normal, [0.0, 0.0, 1.0]) if abs(normal[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ij = np.floor(np.column_stack([q @ u, q @ v]) / cell).astype(np.int64)
    return int(len(np.unique(ij, axis=0)))


def sloped_over_model(model, xyz: np.ndarray, seed: int = 0) -> tuple:
    """The sloped ceilings over a box model's plan extent (+ :data:`SLOPE_REACH`), above its stations.

    ``xyz`` is the scan (local frame); a levelled model's rotation is applied first.  The extent
    is the model's box in its pose frame (the frame its walls follow).  Beyond a side where the
    box found no wall (``stats["sides"]["open"]``: bounded by the extent of its ceiling points)
    the search runs on over the whole scan, and a slope there counts from :data:`OPEN_SIDE_MIN_AREA`:
    the room may go on under a slope the scan saw only in part.
    """
    from pcrecon.geometry.transforms import to_pose

    v = np.asarray(model.solid.vertices, dtype=np.float64)
    st = (model.stats.get("stations") or {}).get("positions")
    st = np.asarray(st, dtype=np.float64).reshape(-1, 3) if st else None
    if not len(v) or st is None or not len(st):
        return ()
    z_min = float(st[:, 2].max()) + SLOPES["above_station"][0]
    R, c = np.asarray(model.level_rotation, float), np.asarray(model.level_centre, float)
    levelled = not np.allclose(R, np.eye(3))
    vp = to_pose(v, model.rotation, model.pivot)[:, :2]
    lo, hi = vp.min(axis=0), vp.max(axis=0)
    inner_lo, inner_hi = lo + SLOPE_WALL_CLEAR, hi - SLOPE_WALL_CLEAR
    near_lo, near_hi = lo - SLOPE_REACH, hi + SLOPE_REACH
    opened = [s for s in (model.stats.get("sides") or {}).get("open") or () if s[0] in "xy"]
    for side in opened:  # (no wall there: the room's extent beyond is not known)
        ax = "xy".index(side[0])
        for a in ((inner_lo, near_lo) if side[1:] == "min" else (inner_hi, near_hi)):
            a[ax] = -np.inf if side[1:] == "min" else np.inf

    def above(q, z):
        q = np.asarray(q, dtype=np.float64)
        q = (q - c) @ R.T + c if levelled else q
        return q[q[:, 2] >= z]

    # the quick reject first, on every k-th point under the ceiling, clear of the walls (a box
    # room's check is then a small fraction of its build)
    sub = above(np.asarray(xyz)[::max(1, len(xyz) // QUICK_SAMPLE)], z_min)
    sp = to_pose(sub, model.rotation, model.pivot)[:, :2]
    inner = sub[np.all((sp >= inner_lo) & (sp <= inner_hi), axis=1)]
    p = {k: val[0] for k, val in SLOPES.items()}
    beyond = None
    if opened:  # (the part of the search region outside the box, where a small patch counts)
        beyond = np.any((sp < lo) | (sp > hi), axis=1) & np.all((sp >= inner_lo) & (sp <= inner_hi), axis=1)
    small = {**p, "min_area": OPEN_SIDE_MIN_AREA}
    if not _maybe_sloped(inner, p) and (beyond is None or not _maybe_sloped(sub[beyond], small)):
        return ()
    q = above(xyz, z_min - SLOPES["below_margin"][0])
    qp = to_pose(q, model.rotation, model.pivot)[:, :2]
    near = q[np.all((qp >= near_lo) & (qp <= near_hi), axis=1)]
    found = sloped_ceilings(near, st, seed)
    if not found and opened:
        out = np.any((qp < lo) | (qp > hi), axis=1) & np.all((qp >= near_lo) & (qp <= near_hi), axis=1)
        found = sloped_ceilings(q[out], st, seed, params={"min_area": OPEN_SIDE_MIN_AREA})
    tops = [lv.elevation for lv in model.levels if lv.kind == "ceiling"]
    if tops:  # (the level ceiling the stations stand under comes first)
        found = tuple(f for f in found if f.z_range[0] < max(tops) + SLOPE_OVER_CEILING)
    if not found:
        return ()
    # reported whole: the same planes found on the whole scan above the stations (the box covers a strip)
    cone = np.cos(np.radians(SLOPES["normal_cone"][0]))
    whole = [w for w in sloped_ceilings(q, st, seed)
             if any(w.normal @ f.normal >= cone and abs(w.offset - f.offset) < SLOPES["inlier"][0] for f in found)]
    return tuple(whole) if len(whole) >= len(found) else found


def clip_to_ceilings(solid, ceilings: tuple, flat_top: float | None = None):
    """A solid cut by sloped ceilings: what lies below every plane (and below ``flat_top``).

    Parameters
    ----------
    solid : pcrecon.model.Mesh, closed
    ceilings : tuple of SlopedCeiling (or objects with ``normal`` and ``offset``)
    flat_top : float, optional
        A horizontal ceiling at this height (a collar ceiling between the slopes).

    Returns
    -------
    pcrecon.model.Mesh
    """
    import manifold3d as m3d

    from pcrecon.geometry.meshes import manifold_to_mesh
    from pcrecon.model import Mesh

    # (copies: manifold3d takes writable arrays only, a mesh it made holds read-only views)
    v = np.array(solid.vertices, dtype=np.float64, order="C")
    f = np.array(solid.faces, dtype=np.uint64, order="C")
    body = m3d.Manifold(m3d.Mesh64(vert_properties=v, tri_verts=f))
    for c in ceilings:
        n = np.asarray(c.normal, dtype=np.float64)
        body = body.trim_by_plane(tuple(float(a) for a in -n), -float(c.offset))  # keeps n . p <= offset
    if flat_top is not None:
        body = body.trim_by_plane((0.0, 0.0, -1.0), -float(flat_top))
    vv, tt = manifold_to_mesh(body)
    if not len(tt):
        raise ReconstructionError("the sloped ceilings leave nothing of the room's solid")
    return Mesh(vv, tt)


@dataclass(frozen=True, eq=False)
class SlopedRoom:
    """A room under sloped ceilings: the box model of its walls and floor, cut by the slopes.

    Parameters
    ----------
    solid : pcrecon.model.Mesh
        The interior solid (local frame of the scan): the outline extruded up to the ceiling
        height field ``z(x, y) = min over the ceilings``.
    ceilings : tuple of SlopedCeiling
    box : pcrecon.model.BuildingModel
        The Manhattan model of the scan with the sloped ceilings' points lifted to the
        highest one (walls, floor, outline; its ceiling is that virtual flat top).
    flat_top : float or None
        The horizontal ceiling the slopes meet (a collar ceiling), or None: the sloped
        points were lifted to it.
    """

    solid: object
    ceilings: tuple
    box: object
    flat_top: float | None


def sloped_room(cloud, stations: np.ndarray | None = None, seed: int = 0) -> SlopedRoom:
    """Model a single room under sloped ceilings (a measurement; ``build`` refuses such rooms).

    The points on the sloped ceilings are lifted vertically to the highest of them, so the
    scan looks like a box room to :func:`pcrecon.manhattan.reconstruct.reconstruct` (its
    outline, floor and walls; openings off: the knee walls end where the slopes begin, the
    missing wall above them is no opening); that box is then cut by the sloped planes
    (:func:`clip_to_ceilings`).  A horizontal ceiling lower than the ridge over part of the
    room (a collar ceiling: the largest horizontal plane above the stations up to the slopes'
    highest point) bounds it too: the sloped points are lifted to it instead.

    Raises
    ------
    ReconstructionError
        No sloped ceiling in the scan, or the box model of the lifted scan fails.
    """
    from pcrecon.manhattan.reconstruct import _input

    xyz, offset, crs = _input(cloud)
    return room_under(xyz, offset, crs, sloped_ceilings(xyz, stations, seed), stations, {"seed": int(seed)})


def room_under(xyz: np.ndarray, offset, crs, ceilings: tuple, stations, overrides: dict) -> SlopedRoom:
    """:func:`sloped_room` of a scan's points (``xyz``, local frame) under the ``ceilings`` found on
    it, the box model made with the parameter ``overrides`` (openings off)."""
    from pcrecon.manhattan.reconstruct import _reconstruct

    if not ceilings:
        raise ReconstructionError("no sloped ceiling in the scan")
    on = np.zeros(len(xyz), dtype=bool)
    tol = SLOPES["inlier"][0]
    for c in ceilings:
        near = np.abs(xyz @ c.normal - c.offset) < tol
        on |= near & (xyz[:, 2] >= _slope_foot(xyz[near, 2], c.z_range[0] - LIFT_BELOW))
    flat_top = _collar(xyz[~on], float(xyz[on, 2].max()) if on.any() else 0.0, ceilings, stations)
    # lifted to the collar, the slopes' points extend its plane (the box's ceiling there is the
    # collar, the slopes cut it); with none, above the ridge (the slopes' cut makes the ridge)
    top = flat_top if flat_top is not None else float(max(c.z_range[1] for c in ceilings)) + LIFT_ABOVE
    lifted = xyz.copy()
    lifted[on, 2] = top
    box = _reconstruct(lifted, offset, crs, {**overrides, "openings": False}, None, stations, 0.0)
    return SlopedRoom(clip_to_ceilings(box.solid, ceilings), ceilings, box, flat_top)


def _slope_foot(z: np.ndarray, lo: float) -> float:
    # the lowest height a sloped plane's points (heights ``z``) are lifted from: ``lo``, or lower while the
    # points below it follow each other within LIFT_GAP (the slope's own far strip, down to its foot)
    below = np.sort(z[z < lo])[::-1]
    if not below.size:
        return lo
    start = float(np.min(z[z >= lo])) if np.any(z >= lo) else lo  # (the lowest point lifted already)
    gaps = -np.diff(np.r_[start, below])
    big = np.flatnonzero(gaps > LIFT_GAP)
    stop = int(big[0]) if big.size else len(below)  # (the points before the first larger gap)
    return float(below[stop - 1]) if stop else lo


def _collar(rest: np.ndarray, slope_top: float, ceilings: tuple, stations) -> float | None:
    # the largest horizontal plane above the stations and up to the slopes' highest point (where
    # a collar meets them), among the points not on the slopes (the ridge's strip of slope points
    # is no plane then)
    from pcrecon.manhattan.extent import dominant_planes

    z_lo = (float(np.asarray(stations, float).reshape(-1, 3)[:, 2].max()) if stations is not None
            and len(np.asarray(stations).reshape(-1, 3)) else float(min(c.z_range[0] for c in ceilings)))
    z_hi = slope_top + COLLAR_ABOVE
    q = rest[(rest[:, 2] > z_lo + SLOPES["above_station"][0]) & (rest[:, 2] < z_hi)]
    if len(q) < 100:
        return None
    planes = dominant_planes(q, 2, SLOPES["offset_bin"][0], min_coverage=SLOPES["min_area"][0], cell=SLOPES["cell"][0])
    return float(max(planes, key=lambda pl: pl.coverage).position) if planes else None


def refusal(ceilings: tuple, reason: str = "") -> SlopedCeilingError:
    """The error of a room under sloped ceilings that is not modelled: names each ceiling and its pitch."""
    lines = "; ".join(c.describe() for c in ceilings)
    why = f" ({reason})" if reason else ""
    return SlopedCeilingError(
        f"the room is under {len(ceilings)} sloped ceiling(s) that the box model cannot represent{why}: {lines}. "
        "build writes a room under sloped ceilings only when the scan shows each slope over at least half of "
        "its face in the model and the slopes close the room (pcrecon.manhattan.slopes.sloped_room gives the "
        "solid for a measurement); it does not write it as a box.", ceilings)
