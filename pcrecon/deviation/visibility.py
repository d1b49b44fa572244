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
test.  Needs the scanner position of every point (E57 scan poses or a station index).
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
    o3d = require("open3d")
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
    keys = sorted(outlines)
    if not len(use) or not keys:
        return out
    o3d = require("open3d")
    min_depth = tolerance + gate if min_depth is None else min_depth
    tri = [outlines[e].tri for e in keys]
    owner = np.concatenate([np.full(len(t), e, np.int64) for e, t in zip(keys, tri)])
    local = np.concatenate([np.arange(len(t)) for t in tri])
    tri = np.concatenate(tri)
    c0 = tri.reshape(-1, 3).mean(axis=0)
    scene = _scene(tri.reshape(-1, 3), c0)
    S, P = origin[use], points[use]
    d = P - S
    dist = np.linalg.norm(d, axis=1)
    ok = dist > 0
    use, S, d, dist = use[ok], S[ok], d[ok], dist[ok]
    dirs = d / dist[:, None]
    hit = scene.cast_rays(o3d.core.Tensor(np.concatenate([S - c0, dirs], axis=1).astype(np.float32)))
    th = hit["t_hit"].numpy().astype(np.float64)
    pid = hit["primitive_ids"].numpy().astype(np.int64)
    cand = np.flatnonzero(np.isfinite(th) & (th < dist - gate))
    if not len(cand):
        return out
    t_idx = pid[cand]
    e_hit, k_hit = owner[t_idx], local[t_idx]
    T = tri[t_idx]
    nrm = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    cos = np.abs(np.einsum("ij,ij->i", nrm, dirs[cand]))
    # a member within tolerance, moved away from the scanner along the face normal, is met
    # within tolerance / cos behind its design face
    behind = dist[cand] - th[cand]
    cand_ok = behind > tolerance / np.maximum(cos, 0.1) + gate
    h = S[cand] + th[cand, None] * dirs[cand]
    depth = np.full(len(cand), -np.inf)
    for e in np.unique(e_hit[cand_ok]):
        sel = np.flatnonzero(cand_ok & (e_hit == e))
        ol = outlines[e]
        face = ol.tri_face[k_hit[sel]]
        segs = ol.face_seg[face]  # (m, S) outline segments of each hit's face (-1: none)
        valid = segs >= 0
        a = ol.seg[np.maximum(segs, 0), 0]
        b = ol.seg[np.maximum(segs, 0), 1]
        ab = b - a
        q = h[sel, None, :] - a
        u = np.clip(np.einsum("mkj,mkj->mk", q, ab) / np.maximum(np.einsum("mkj,mkj->mk", ab, ab), 1e-300), 0, 1)
        dd = np.linalg.norm(q - u[..., None] * ab, axis=2)
        depth[sel] = np.where(valid, dd, np.inf).min(axis=1)
    deep = cand_ok & (depth > min_depth) & np.isfinite(depth)
    for e in np.unique(e_hit[deep]):
        m = deep & (e_hit == e)
        out[int(e)] = SeeThrough(int(np.count_nonzero(m)), float(depth[m].max()))
    return out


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
    o3d = require("open3d")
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


def member_stations(points: np.ndarray, point_element: np.ndarray, triangles: list, min_points: int,
                    seed: int = 0) -> np.ndarray:
    """:func:`estimate_stations` on the members a scan shows.

    Parameters
    ----------
    points : (n, 3) scan points, design frame, metres
    point_element : (n,) the design element nearest to each point (-1: none; those are left out)
    triangles : list of (t_e, 3, 3) design triangles of every element, design frame, metres
    min_points : points an element needs to count as built (an unbuilt one stops no ray)

    Returns
    -------
    (k, 3) station positions, design frame (k = 0: none)
    """
    on = point_element >= 0
    cnt = np.bincount(point_element[on], minlength=len(triangles))
    built = [e for e in np.flatnonzero(cnt >= min_points) if len(triangles[e])]
    if not built:
        return np.zeros((0, 3))
    return estimate_stations(points[on], np.concatenate([triangles[e] for e in built]), seed=seed)
