"""Free-space evidence: scanner rays that pass through where a member should be.

A scan point is a surface the scanner's ray reached: everything on the segment from the
scanner to the point is empty.  When that segment crosses a member's design face well inside
the face's outline and ends on a surface some way behind it, the member is not where the
design puts it.  This is the evidence a member moved within the plane of its visible faces
leaves (the rigid fit cannot see it: a flat bar shifted across its width, an angle shifted
along its axis): the part of the design face it vacated is seen through.  Occlusion can only
remove points, never put one behind a face, so missing points are never counted; only rays
that reached a surface behind the face.

A member within ``tolerance`` of its design (every point of it moved by at most that much)
still covers every point of its design face deeper than ``tolerance`` inside the face's
outline, and a ray through such a point meets its as-built surface within
``tolerance / |cos(incidence)|`` behind the design face.  A ray that crosses deeper and goes
on farther (plus the range-noise gate) is therefore impossible for a member within tolerance.
To keep outliers and mixed pixels out, only rays ending on a point that the analysis gave to a
member (a confirmed surface return on the design) are used, and a member needs ``min_rays``
of them.

Seed 003 and the per-member fit use scan points only where they are; the paper has no such
test.  Needs the scanner position of every point (E57 scan poses or a station index), or all
the stations (a stations file without the index: :func:`see_through_stations` then follows a
point's rays only when no station sees it); not stations estimated from a bare scan, which
stand near the true ones, not at them (on IFC-staal their rays gave 16-22 false flags a scan).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import require


@dataclass(frozen=True)
class SeeThrough:
    """Rays through one member's design faces (design frame, metres).

    Attributes
    ----------
    n_rays : rays that cross a design face of the member deeper than the tolerance inside its
        outline and end on a member surface farther behind it than a member within tolerance
        could be
    depth : the deepest of those crossings inside its face, metres (0 without any): the member
        left at least this much of that face (a lower bound of its move in the face's plane)
    """

    n_rays: int
    depth: float


def _scene(vertices: np.ndarray, centre: np.ndarray):
    """Open3D ray-casting scene of triangle corners ``vertices`` ((3t, 3), metres), about ``centre``.

    Float32 inside Open3D: about a local centre it is sub-micrometre at tens of metres.
    """
    o3d = require("open3d", "pcrecon[deviation]")
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor((vertices - centre).astype(np.float32)),
                        o3d.core.Tensor(np.arange(len(vertices), dtype=np.uint32).reshape(-1, 3)))
    return scene


def see_through(points: np.ndarray, origin: np.ndarray, element: np.ndarray, outlines: dict,
                tolerance: float, gate: float, min_depth: float | None = None) -> dict:
    """Count, per member, the scanner rays that pass through its design faces.

    Parameters
    ----------
    points : (n, 3) scan points, design frame, metres
    origin : (n, 3) the scanner position each point was seen from (NaN rows: unknown)
    element : (n,) member of each point (-1: none); only rays ending on a member's point count
    outlines : dict member index -> :class:`pcrecon.deviation.members.MemberOutline` of the
        members that are built (present in the scan); rays stop at their design faces only
    tolerance : metres, the member tolerance
    gate : metres, range-noise allowance behind a face (about three noise sigmas)
    min_depth : metres, how deep inside a face's outline a crossing must be (default
        ``tolerance + gate``: a member within tolerance covers that part of its face)

    Returns
    -------
    dict member index -> SeeThrough (members in ``outlines`` only)
    """
    out = {e: SeeThrough(0, 0.0) for e in outlines}
    use = np.flatnonzero((element >= 0) & np.isfinite(origin).all(axis=1))
    if not len(use) or not outlines:
        return out
    rays = _Rays(outlines, tolerance, gate, min_depth)
    _, e_hit, deep, depth = rays.cast(points[use], origin[use])
    return _counted(out, e_hit[deep], depth[deep])


def see_through_stations(points: np.ndarray, stations: np.ndarray, element: np.ndarray, outlines: dict,
                         tolerance: float, gate: float, min_depth: float | None = None) -> dict:
    """:func:`see_through` when the stations are known but not which point each one saw.

    A point that some station sees with nothing of the design in front of it but its own
    member is explained.  Otherwise it counts against a member when every station's ray
    crosses that same member's design face the way :func:`see_through` counts (deep inside the
    outline, ending far behind it); a ray stopped by another member, or not deep, is no
    evidence.  The stations must be all the scan's stations: a point seen from one not among
    them could be counted.  Stations estimated from a bare scan are not: they stand near, not at, the true
    ones, and a few of the rays they imply cross members that the true rays pass beside.

    Parameters
    ----------
    stations : (k, 3) scanner positions, design frame, metres
    points, element, outlines, tolerance, gate, min_depth : as :func:`see_through`

    Returns
    -------
    dict member index -> SeeThrough (members in ``outlines`` only)
    """
    out = {e: SeeThrough(0, 0.0) for e in outlines}
    stations = np.asarray(stations, np.float64).reshape(-1, 3)
    use = np.flatnonzero(element >= 0)
    if not len(use) or not outlines or not len(stations):
        return out
    rays = _Rays(outlines, tolerance, gate, min_depth)
    own = element[use]
    member = np.full(len(use), -2, np.int64)  # -2: no informative station yet, -1: no evidence
    depth = np.zeros(len(use))
    P = points[use]
    for s in stations:
        hit, e_hit, deep, d = rays.cast(P, np.broadcast_to(s, (len(use), 3)))
        # A ray stopped by the point's own member explains it too: range noise along a grazing
        # ray, or the far side of a plate.  Telling the two apart by the face's normal fails at
        # edges and corners (a point there lies on two faces), and a station taken for one on
        # the far side while it saw the point turns the others' crossings into false evidence
        seen = ~hit | (e_hit == own)
        member[seen] = -1
        counts = deep & ~seen
        other = hit & ~seen & ~counts  # stopped by another member, or not deep
        member[other] = -1
        agree = counts & ((member == -2) | (member == e_hit))
        member[counts & ~agree] = -1
        member[agree] = e_hit[agree]
        depth[agree] = np.maximum(depth[agree], d[agree])
    ok = member >= 0
    return _counted(out, member[ok], depth[ok])


def _counted(out: dict, e_hit: np.ndarray, depth: np.ndarray) -> dict:
    for e in np.unique(e_hit):
        m = e_hit == e
        out[int(e)] = SeeThrough(int(np.count_nonzero(m)), float(depth[m].max()))
    return out


class _Rays:
    """The design faces of the present members as a ray-casting scene, and the crossing test."""

    def __init__(self, outlines: dict, tolerance: float, gate: float, min_depth: float | None):
        self.o3d = require("open3d", "pcrecon[deviation]")
        self.outlines = outlines
        self.tolerance, self.gate = tolerance, gate
        self.min_depth = tolerance + gate if min_depth is None else min_depth
        keys = sorted(outlines)
        tri = [outlines[e].tri for e in keys]
        self.owner = np.concatenate([np.full(len(t), e, np.int64) for e, t in zip(keys, tri)])
        self.local = np.concatenate([np.arange(len(t)) for t in tri])
        self.tri = np.concatenate(tri)
        self.c0 = self.tri.reshape(-1, 3).mean(axis=0)
        self.scene = _scene(self.tri.reshape(-1, 3), self.c0)

    def cast(self, P: np.ndarray, S: np.ndarray):
        """Rays from ``S`` to ``P`` ((n, 3) each).

        Returns
        -------
        hit : (n,) bool, a design face lies on the ray more than ``gate`` before its point
        e_hit : (n,) int64, the member of the first such face (-1: none)
        deep : (n,) bool, that crossing is deeper than ``min_depth`` inside its face's outline
            and the point lies farther behind than a member within tolerance could be
        depth : (n,) metres, the crossing's depth inside the outline (0 where not ``deep``)
        """
        n = len(P)
        hit = np.zeros(n, bool)
        e_out = np.full(n, -1, np.int64)
        deep_out = np.zeros(n, bool)
        depth_out = np.zeros(n)
        d = P - S
        dist = np.linalg.norm(d, axis=1)
        ok = np.flatnonzero(dist > 0)
        if not len(ok):
            return hit, e_out, deep_out, depth_out
        dirs = d[ok] / dist[ok, None]
        gate, tol = self.gate, self.tolerance
        res = self.scene.cast_rays(self.o3d.core.Tensor(
            np.concatenate([S[ok] - self.c0, dirs], axis=1).astype(np.float32)))
        th = res["t_hit"].numpy().astype(np.float64)
        pid = res["primitive_ids"].numpy().astype(np.int64)
        sel = np.flatnonzero(np.isfinite(th) & (th < dist[ok] - gate))
        if not len(sel):
            return hit, e_out, deep_out, depth_out
        rows = ok[sel]
        hit[rows] = True
        t_idx = pid[sel]
        e_hit, k_hit = self.owner[t_idx], self.local[t_idx]
        e_out[rows] = e_hit
        T = self.tri[t_idx]
        nrm = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        dv = dirs[sel]
        cos = np.abs(np.einsum("ij,ij->i", nrm, dv))
        # a member within tolerance, moved away from the scanner along the face normal, is met
        # within tolerance / cos behind its design face
        behind = dist[rows] - th[sel]
        far = behind > tol / np.maximum(cos, 0.1) + gate
        h = S[rows] + th[sel, None] * dv
        depth = np.full(len(sel), -np.inf)
        for e in np.unique(e_hit[far]):
            m = np.flatnonzero(far & (e_hit == e))
            ol = self.outlines[e]
            face = ol.tri_face[k_hit[m]]
            segs = ol.face_seg[face]  # (m, S) outline segments of each hit's face (-1: none)
            valid = segs >= 0
            a = ol.seg[np.maximum(segs, 0), 0]
            b = ol.seg[np.maximum(segs, 0), 1]
            ab = b - a
            q = h[m, None, :] - a
            u = np.clip(np.einsum("mkj,mkj->mk", q, ab) / np.maximum(np.einsum("mkj,mkj->mk", ab, ab), 1e-300), 0, 1)
            dd = np.linalg.norm(q - u[..., None] * ab, axis=2)
            depth[m] = np.where(valid, dd, np.inf).min(axis=1)
        deep = far & (depth > self.min_depth) & np.isfinite(depth)
        deep_out[rows] = deep
        depth_out[rows[deep]] = depth[deep]
        return hit, e_out, deep_out, depth_out


def estimate_stations(points: np.ndarray, triangles: np.ndarray, *, n_max: int = 8, spacing: float = 1.5,
                      heights=(1.5,), reach: float = 6.0, gate: float = 0.004, min_gain: float = 0.03,
                      sample: int = 20000, seed: int = 0) -> np.ndarray:
    """Scanner positions that explain a scan without them (a bare LAS/PLY cloud), design frame.

    A point on a plate's face can only have been seen from the side of that face: the ray from
    a scanner on the other side meets the plate's opposite face first.  Candidate positions on a
    grid around the structure (at ``heights`` above its lowest point) are scored by how many
    scan points they see with nothing of the design in front of them (ray cast against the
    built members' design triangles), and chosen greedily: each new station must explain at
    least ``min_gain`` of the points that the chosen ones do not.

    Parameters
    ----------
    points : (n, 3) scan points on the design (extracted), design frame, metres
    triangles : (t, 3, 3) design triangles of the members found in the scan, metres
    n_max : most stations returned
    spacing : metres between candidate positions; heights : metres above the design's lowest
        point; reach : metres around the design's footprint
    gate : metres; a ray whose first design hit lies more than this before its point is blocked
    min_gain : fraction of the sampled points a new station must explain
    sample : points used (seeded sample)

    Returns
    -------
    (k, 3) float64 station positions (k = 0 when nothing explains the points)
    """
    o3d = require("open3d", "pcrecon[deviation]")
    pts = np.asarray(points, np.float64)
    tri = np.asarray(triangles, np.float64)
    if not len(pts) or not len(tri):
        return np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    if len(pts) > sample:
        pts = pts[np.sort(rng.choice(len(pts), sample, replace=False))]
    V = tri.reshape(-1, 3)
    lo, hi = V.min(axis=0), V.max(axis=0)
    c0 = 0.5 * (lo + hi)
    scene = _scene(V, c0)
    # at most ~600 positions per height (a large site gets a coarser grid: the side of a
    # plate is what matters, not the metre)
    spacing = max(spacing, float(np.sqrt((hi[0] - lo[0] + 2 * reach) * (hi[1] - lo[1] + 2 * reach) / 600)))
    gx = np.arange(lo[0] - reach, hi[0] + reach + 1e-9, spacing)
    gy = np.arange(lo[1] - reach, hi[1] + reach + 1e-9, spacing)
    cand = np.array([[x, y, lo[2] + h] for h in heights for y in gy for x in gx])
    seen = np.zeros((len(cand), len(pts)), bool)
    P = (pts - c0).astype(np.float32)
    for k, s in enumerate(cand - c0):
        d = P - s.astype(np.float32)
        dist = np.linalg.norm(d, axis=1)
        rays = np.concatenate([np.broadcast_to(s.astype(np.float32), d.shape), d / dist[:, None]], axis=1)
        th = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
        seen[k] = th >= dist - gate
    chosen = []
    left = np.ones(len(pts), bool)
    while len(chosen) < n_max:
        gain = (seen & left).sum(axis=1)
        k = int(np.argmax(gain))
        if gain[k] < min_gain * len(pts):
            break
        chosen.append(k)
        left &= ~seen[k]
    return cand[chosen]


#: share of the sampled points a further estimated station must explain in the member stage
#: (:func:`estimate_stations`' ``min_gain``).  With its default (3 %), IFC-staal protocol pose 103
#: got 4 stations for 10 true ones, two of them high up: the underside and outer leg of a landing
#: angle ("hoeklijn bordes") were then seen only from above, through the angle itself, and matched
#: to its far faces (253 points on the wrong side of their plate, a false flag); the fifth and
#: sixth candidates (2.5 and 1.6 % of the points: ground stations) bring that to 55, none on it.
#: A station explaining 1 % (200 sampled points) is still a real view, not noise.
MEMBER_STATION_MIN_GAIN = 0.01


def member_stations(points: np.ndarray, point_element: np.ndarray, triangles: list, min_points: int,
                    seed: int = 0, heights=(1.5,), min_gain: float = 0.03) -> np.ndarray:
    """:func:`estimate_stations` on the members a scan shows.

    Parameters
    ----------
    points : (n, 3) scan points, design frame, metres
    point_element : (n,) the design element nearest to each point (-1: none; those are left out)
    triangles : list of (t_e, 3, 3) design triangles of every element, design frame, metres
    min_points : points an element needs to count as built (an unbuilt one stops no ray)
    heights : metres above the design's lowest point where candidate stations stand (see
        :func:`estimate_stations`; :func:`station_heights` for a multi-storey structure)
    min_gain : see :func:`estimate_stations` (:data:`MEMBER_STATION_MIN_GAIN` in the member stage)

    Returns
    -------
    (k, 3) station positions, design frame (k = 0: none)
    """
    on = point_element >= 0
    cnt = np.bincount(point_element[on], minlength=len(triangles))
    built = [e for e in np.flatnonzero(cnt >= min_points) if len(triangles[e])]
    if not built:
        return np.zeros((0, 3))
    return estimate_stations(points[on], np.concatenate([triangles[e] for e in built]), heights=heights, seed=seed,
                             min_gain=min_gain)


#: metres between the candidate station heights of :func:`station_heights`: scanners inside a
#: structure stand on its storeys (about 3 m apart in steel frames) or on lifts; a candidate
#: every 2.5 m puts one within about a metre of any of them, enough to tell the side of a plate
STATION_LEVEL_STEP_M = 2.5
#: metres above the lowest point of the design of the first candidate height (a tripod)
STATION_BASE_HEIGHT_M = 1.5


def station_heights(lo_z: float, hi_z: float, step: float = STATION_LEVEL_STEP_M,
                    base: float = STATION_BASE_HEIGHT_M) -> tuple:
    """Candidate station heights above ``lo_z`` for :func:`estimate_stations` on a structure
    spanning ``lo_z``..``hi_z`` (metres): ``base``, then every ``step`` below the top.

    With tripod heights only, the top faces of the upper storeys' members face no candidate,
    and their points were matched to the plates' undersides (a 16 mm flange read as moved
    16 mm, M3C2 p95 15-18 mm on members that had not moved, in the issue-21 protocol).
    """
    return tuple(float(h) for h in np.arange(base, max(hi_z - lo_z, base) + 1e-9, step)) or (base,)


def seeing_station(points: np.ndarray, triangles: np.ndarray, stations: np.ndarray,
                   gate: float = 0.004, chunk: int = 500_000, point_element: np.ndarray | None = None,
                   triangle_element: np.ndarray | None = None, normals: np.ndarray | None = None) -> np.ndarray:
    """(n,) index of the nearest station in ``stations`` from which each point is seen, -1: none
    or no single side.

    Seen: the ray from the station meets no design triangle more than ``gate`` metres before
    the point.  Estimated stations (:func:`estimate_stations`) stand near the true ones, on the
    right side of the plates; "faces some station" is a weak test once candidates stand at
    several heights (each face of a plate then faces one), "faces a station that sees the
    point" is not: a ray from below a plate to a point on its top face meets the underside
    first.  With ``point_element`` (n,) and ``triangle_element`` (t,), a point's own member
    does not block its rays (a beam moved 53 mm up hides its underside's points behind its
    own design flange); with ``normals`` (n, 3), the plane of the design face nearest to each
    point, a point seen from stations on both sides of that plane gets -1 (which face it is on
    is then not known).  ``points``, ``triangles`` ((t, 3, 3)) and ``stations`` ((k, 3)) in
    one frame, metres.
    """
    o3d = require("open3d", "pcrecon[deviation]")
    pts = np.asarray(points, np.float64)
    st = np.asarray(stations, np.float64).reshape(-1, 3)
    out = np.full(len(pts), -1, np.int64)
    tri = np.asarray(triangles, np.float64)
    if not len(pts) or not len(st) or not len(tri):
        return out
    V = tri.reshape(-1, 3)
    c0 = 0.5 * (V.min(axis=0) + V.max(axis=0))
    scene = _scene(V, c0)
    best = np.full(len(pts), np.inf)
    side = np.zeros((len(pts), 2), bool)
    for k, s in enumerate(st):
        for a in range(0, len(pts), chunk):
            b = slice(a, a + chunk)
            d = pts[b] - s
            dist = np.linalg.norm(d, axis=1)
            rays = np.concatenate([np.broadcast_to(s - c0, d.shape), d / np.maximum(dist, 1e-12)[:, None]], axis=1)
            hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
            th = hit["t_hit"].numpy()
            seen = th >= dist - gate
            if point_element is not None and triangle_element is not None:
                pid = hit["primitive_ids"].numpy().astype(np.int64)
                own = np.isfinite(th) & (pid < len(triangle_element))
                own[own] = triangle_element[pid[own]] == point_element[b][own]
                seen |= own
            if normals is not None:
                up = np.einsum("ij,ij->i", normals[b], -d) > 0
                side[b][seen & up, 0] = True
                side[b][seen & ~up, 1] = True
            near = seen & (dist < best[b])
            out[b][near] = k
            best[b][near] = dist[near]
    if normals is not None:
        out[side.all(axis=1)] = -1
    return out
