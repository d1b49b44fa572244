"""Ground-truth scenes for the line-frame (edges) method, seed 000.

Scenes are unions of solid axis-aligned boxes (slabs, wall pieces around the
openings, door leaves, beams, pillars) around an empty room; they are scanned by
a terrestrial-laser-scanner model (a regular azimuth/elevation grid of rays from
one or more stations, nearest-hit raycasting, range noise, a few outliers).
Because every solid is a box, the true edges are exact: the creases of the
union's boundary found on the rectilinear grid of all box coordinates
(:func:`box_union_edges`).  An edge counts as ground truth when a station can
see it (:func:`visible_edges`): only what a scan can contain can be asked of a
method.

The cases mirror the paper's (Table 1): (A) a room wall with one open and one
closed door, (B) a wall with three windows of different sizes and a beam, (C) a
wall with two doors and a pillar between them, plus a full room with openings
on three walls, a beam and a free-standing pillar.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter

#: wall and slab thickness of every scene, metres
THICKNESS = 0.2


@dataclass(frozen=True, eq=False)
class BoxScene:
    """A room made of solid boxes, with its scanner stations.

    Parameters
    ----------
    name : str
    boxes : (b, 2, 3) float64, metres
        ``boxes[i] = [lo, hi]`` of each solid box.
    scanners : (s, 3) float64, metres
        Scanner stations (all inside the empty room).
    room : (2, 3) float64, metres
        Interior of the room ``[lo, hi]``.
    crop : (2, 3) float64 or None, metres
        Region the case keeps (the paper's cases are crops of a floor scan).
    outside : (o, 2, 3) float64 or None, metres
        Boxes of the world outside (ground, neighbouring buildings) that the scan sees
        through the openings; scanned, but their edges are not asked of the method.
    """

    name: str
    boxes: np.ndarray
    scanners: np.ndarray
    room: np.ndarray
    crop: np.ndarray | None = None
    outside: np.ndarray | None = None


def _room_shell(size, openings=(), t: float = THICKNESS):
    """Boxes of floor, ceiling and four walls of a room ``[0, L] x [0, W] x [0, H]``.

    ``openings`` is a list of ``(wall, u0, u1, z0, z1)`` cut through a wall, where
    wall is one of ``"y0", "y1", "x0", "x1"`` and ``u`` runs along the wall (x for
    the y walls, y for the x walls).
    """
    L, W, H = size
    boxes = [
        [[-t, -t, -t], [L + t, W + t, 0.0]],  # floor slab
        [[-t, -t, H], [L + t, W + t, H + t]],  # ceiling slab
    ]
    walls = {
        "y0": ("x", (0.0, L), (-t, 0.0)),
        "y1": ("x", (0.0, L), (W, W + t)),
        "x0": ("y", (-t, W + t), (-t, 0.0)),
        "x1": ("y", (-t, W + t), (L, L + t)),
    }
    for name, (axis, (a0, a1), (n0, n1)) in walls.items():
        cuts = sorted((o[1], o[2], o[3], o[4]) for o in openings if o[0] == name)
        # split the wall into vertical strips at every opening's sides, then each
        # strip into the pieces below and above the openings that cross it
        us = sorted({a0, a1, *[c[0] for c in cuts], *[c[1] for c in cuts]})
        for u0, u1 in zip(us[:-1], us[1:]):
            mid = 0.5 * (u0 + u1)
            zs = [0.0]
            for c in cuts:
                if c[0] < mid < c[1]:
                    zs += [c[2], c[3]]
            zs.append(H)
            for z0, z1 in zip(zs[0::2], zs[1::2]):
                if z1 - z0 <= 1e-9:
                    continue
                if axis == "x":
                    boxes.append([[u0, n0, z0], [u1, n1, z1]])
                else:
                    boxes.append([[n0, u0, z0], [n1, u1, z1]])
    return boxes


def case_a() -> BoxScene:
    """(A) room wall with one open door and one closed door (leaf recessed 12 cm)."""
    L, W, H = 5.0, 4.0, 2.7
    boxes = _room_shell((L, W, H), [("y1", 1.0, 1.9, 0.0, 2.1), ("y1", 3.2, 4.1, 0.0, 2.1)])
    boxes.append([[3.2, W + 0.12, 0.0], [4.1, W + 0.16, 2.1]])  # closed door leaf
    scanners = [[1.6, 1.5, 1.5], [3.5, 1.1, 1.6]]
    return BoxScene("A", np.array(boxes, float), np.array(scanners, float),
                    np.array([[0, 0, 0], [L, W, H]], float),
                    np.array([[-0.3, W - 1.2, -0.3], [L + 0.3, W + 0.3, H + 0.3]]))


def case_b() -> BoxScene:
    """(B) wall with three windows of different sizes and a beam across the room."""
    L, W, H = 6.0, 4.5, 3.0
    boxes = _room_shell((L, W, H), [("y1", 0.6, 1.4, 0.9, 2.1), ("y1", 2.2, 3.8, 1.0, 2.3),
                                    ("y1", 4.5, 5.3, 1.3, 1.9)])
    boxes.append([[0.0, W - 1.6, H - 0.45], [L, W - 1.3, H]])  # beam under the ceiling
    scanners = [[1.8, 1.4, 1.5], [4.3, 1.2, 1.5]]
    return BoxScene("B", np.array(boxes, float), np.array(scanners, float),
                    np.array([[0, 0, 0], [L, W, H]], float),
                    np.array([[-0.3, W - 2.0, -0.3], [L + 0.3, W + 0.3, H + 0.3]]))


def case_c() -> BoxScene:
    """(C) wall with an open and a closed door and a pillar between them."""
    L, W, H = 5.5, 4.0, 2.7
    boxes = _room_shell((L, W, H), [("y1", 0.8, 1.7, 0.0, 2.1), ("y1", 3.8, 4.7, 0.0, 2.1)])
    boxes.append([[3.8, W + 0.12, 0.0], [4.7, W + 0.16, 2.1]])  # closed door leaf
    boxes.append([[2.5, W - 0.4, 0.0], [3.0, W, H]])  # pillar against the wall
    scanners = [[1.5, 1.4, 1.5], [4.0, 1.2, 1.5]]
    return BoxScene("C", np.array(boxes, float), np.array(scanners, float),
                    np.array([[0, 0, 0], [L, W, H]], float),
                    np.array([[-0.3, W - 1.2, -0.3], [L + 0.3, W + 0.3, H + 0.3]]))


def full_room() -> BoxScene:
    """A full room: closed door, open door and window on three walls, beam, free pillar."""
    L, W, H = 6.0, 5.0, 2.8
    boxes = _room_shell((L, W, H), [("y0", 1.0, 1.9, 0.0, 2.1), ("y1", 3.6, 4.5, 0.0, 2.1),
                                    ("x1", 1.5, 3.0, 0.9, 2.0)])
    boxes.append([[1.0, -0.16, 0.0], [1.9, -0.12, 2.1]])  # closed door leaf
    boxes.append([[2.8, 0.0, H - 0.4], [3.1, W, H]])  # beam along y
    boxes.append([[1.6, 3.2, 0.0], [2.0, 3.6, H]])  # free-standing pillar
    scanners = [[4.2, 1.6, 1.5], [1.5, 1.3, 1.6], [4.0, 3.7, 1.5]]
    return BoxScene("room", np.array(boxes, float), np.array(scanners, float),
                    np.array([[0, 0, 0], [L, W, H]], float))


def office(seed: int = 0) -> BoxScene:
    """An office with deep window reveals and the outside world seen through the windows.

    Walls 0.3-0.45 m thick (the reveals of every opening are that deep), 2-3 windows on
    one long wall, one on a short wall, an open door, a beam; outside: the ground below
    the sills and a neighbouring building 4-9 m away, seen through the glassless windows.
    Sizes drawn from ``seed``.
    """
    rng = np.random.default_rng(seed)
    L, W, H = rng.uniform(6.0, 9.0), rng.uniform(4.5, 6.0), rng.uniform(2.7, 3.2)
    t = float(rng.uniform(0.3, 0.45))
    k = int(rng.integers(2, 4))
    ops = []
    for j in range(k):
        c = L * (j + 0.5) / k
        w = rng.uniform(0.8, min(1.8, L / k - 0.6))
        ops.append(("y1", c - w / 2, c + w / 2, rng.uniform(0.8, 1.0), rng.uniform(2.0, H - 0.35)))
    ops.append(("x1", W / 2 - 0.6, W / 2 + 0.6, 0.9, 2.1))
    ops.append(("y0", 1.0, 1.9, 0.0, 2.1))
    boxes = _room_shell((L, W, H), ops, t)
    boxes.append([[L * 0.6, 0.0, H - 0.4], [L * 0.6 + 0.3, W, H]])  # beam across
    d = rng.uniform(4.0, 9.0)
    outside = [
        [[-15.0, -15.0, -0.6], [L + 15.0, W + 25.0, -0.5]],  # ground outside, below the floor
        [[-5.0, W + d, -0.5], [L + 5.0, W + d + 8.0, 9.0]],  # the building across the street
        [[L + d, -5.0, -0.5], [L + d + 6.0, W + 5.0, 6.0]],
    ]
    scanners = [[L * 0.3, W * 0.4, 1.5], [L * 0.72, W * 0.6, 1.6]]
    return BoxScene(f"office{seed}", np.array(boxes, float), np.array(scanners, float),
                    np.array([[0, 0, 0], [L, W, H]], float), None, np.array(outside, float))


CASES = {"A": case_a, "B": case_b, "C": case_c, "room": full_room, "office": office}


# --------------------------------------------------------------------- scanning
def _ray_boxes(origin: np.ndarray, dirs: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance along each unit ray to the nearest box entry (inf when none), (r,)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(dirs) < 1e-12, 1e-12, dirs)
    best = np.full(len(dirs), np.inf)
    for lo, hi in boxes:
        t0 = (lo - origin) * inv
        t1 = (hi - origin) * inv
        tn = np.minimum(t0, t1).max(axis=1)
        tf = np.maximum(t0, t1).min(axis=1)
        hit = (tn <= tf) & (tn > 1e-6)
        best = np.where(hit & (tn < best), tn, best)
    return best


def scan(
    scene: BoxScene,
    n_points: int = 200_000,
    *,
    range_noise: float = 0.002,
    outlier_fraction: float = 0.001,
    elevation: tuple[float, float] = (-60.0, 89.9),
    backend: str = "auto",
    seed: int = 0,
) -> PointCloud:
    """Terrestrial-laser-scan the scene from each of its stations.

    The scan is the project's scanner simulator
    (:func:`pcrecon.synth.scanner.simulate`: Open3D raycasting, range noise
    growing with range, mixed pixels at depth jumps); ``backend`` is kept for
    callers ("auto" and "tls" mean the same).

    Parameters
    ----------
    scene : BoxScene
    n_points : int
        Approximate number of returned points over all stations.
    range_noise : float, metres
        Unused (the simulator's range noise applies); kept for callers.
    outlier_fraction : float
        Fraction of extra points scattered uniformly in the room (for SOR to remove).
        When the scene has a ``crop`` box only returns inside it are kept, as the
        paper's cases are crops of a floor scan: the angular step is chosen so
        that about ``n_points`` land in the box (a dense scan, cropped), and only
        rays towards the box are cast.
    elevation : (float, float), degrees
        Vertical field of view of the scanner.
    seed : int

    Returns
    -------
    PointCloud
        With attribute ``scan_index`` (int32, station of each point).
    """
    if n_points < 1000:
        raise InvalidParameter(f"n_points must be at least 1000, got {n_points}")
    if backend not in ("auto", "tls"):
        raise InvalidParameter(f"backend must be 'auto' or 'tls', got {backend!r}")
    return _scan_tls(scene, n_points, elevation, outlier_fraction, seed)


def box_meshes(scene: BoxScene) -> list[tuple]:
    """The scene's boxes as ``(name, kind, vertices, triangles)`` meshes (12 triangles each)."""
    from pcrecon.geometry.meshes import hexahedron_mesh

    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    out = []
    for i, (lo, hi) in enumerate(scene.boxes):
        out.append((f"box{i}", "wall", *hexahedron_mesh(lo + corners * (hi - lo))))
    for i, (lo, hi) in enumerate(() if scene.outside is None else scene.outside):
        out.append((f"outside{i}", "outside", *hexahedron_mesh(lo + corners * (hi - lo))))
    return out


def _scan_tls(scene: BoxScene, n_points: int, elevation, outlier_fraction: float,
              seed: int) -> PointCloud:
    from pcrecon.synth.scanner import ScannerSettings, simulate
    from pcrecon.synth.scene import scene_from_meshes

    sc = scene_from_meshes(box_meshes(scene), scene.scanners, name=f"edges-{scene.name}")
    settings = ScannerSettings(elevation_min_deg=float(elevation[0]),
                               elevation_max_deg=float(elevation[1]))
    box = None if scene.crop is None else np.asarray(scene.crop, float)

    def run(step):
        c = simulate(sc, settings=settings, seed=seed, step_deg=step)
        if box is not None:
            c = c.subset(np.all((c.xyz >= box[0]) & (c.xyz <= box[1]), axis=1))
        return c

    # the number of returns scales with 1 / step^2: measure it at a coarse step
    coarse = 1.0
    n1 = max(len(run(coarse)), 1)
    cloud = run(coarse * np.sqrt(n1 / n_points))
    rng = np.random.default_rng(seed + 1)
    n_out = int(round(outlier_fraction * len(cloud)))
    if n_out == 0:
        return PointCloud(cloud.xyz, attributes={"scan_index": cloud.attributes["scan_index"]},
                          source=f"synth:edges:{scene.name}")
    lo, hi = scene.room if box is None else (np.maximum(scene.room[0], box[0]),
                                             np.minimum(scene.room[1], box[1]))
    xyz = np.concatenate([cloud.xyz, rng.uniform(lo, hi, (n_out, 3))])
    sidx = np.concatenate([cloud.attributes["scan_index"],
                           rng.integers(0, len(scene.scanners), n_out).astype(np.int32)])
    return PointCloud(xyz, attributes={"scan_index": sidx}, source=f"synth:edges:{scene.name}")


# ----------------------------------------------------------------- ground truth
def box_union_edges(boxes: np.ndarray, return_faces: bool = False):
    """Crease edges of the boundary of a union of axis-aligned boxes.

    On the rectilinear grid of all box coordinates, a grid edge is a crease when
    the four cells around it are not a flat configuration (1 or 3 solid, or 2
    diagonal); consecutive crease grid edges along a line with the same
    configuration are merged.

    Parameters
    ----------
    boxes : (b, 2, 3) float64, metres
    return_faces : bool
        Also return the faces that meet at each edge.

    Returns
    -------
    edges : (m, 2, 3) float64
        Segment endpoints, metres, in a stable order.
    faces : list of (f, 2, 3) float64, only with ``return_faces``
        Per edge, each boundary face touching it as ``[normal, side]``: the
        outward unit normal (into empty space) and the unit direction from the
        edge into the face.
    concave : (m,) bool, only with ``return_faces``
        True for concave (re-entrant) edges: three of the four cells are solid.
    """
    boxes = np.asarray(boxes, float)
    g = [np.unique(boxes[:, :, a]) for a in range(3)]
    solid = np.zeros([len(c) - 1 for c in g], bool)
    for lo, hi in boxes:
        i0 = [int(np.searchsorted(g[a], lo[a])) for a in range(3)]
        i1 = [int(np.searchsorted(g[a], hi[a])) for a in range(3)]
        solid[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]] = True
    pad = np.pad(solid, 1)  # cell (i, j, k) is pad[i+1, j+1, k+1]
    eye = np.eye(3)
    out, faces, concave = [], [], []
    for a in range(3):
        b, c = [x for x in range(3) if x != a]
        # move axis a first: p[i, j, k] with i along a, j along b, k along c
        p = np.moveaxis(pad, (a, b, c), (0, 1, 2))[1:-1]
        # grid line (j, k) of axes b, c sits between cells j-1, j and k-1, k (padded j, j+1);
        # cNM: cell on the -/+ side of b (N) and of c (M)
        c00, c10 = p[:, :-1, :-1], p[:, 1:, :-1]
        c01, c11 = p[:, :-1, 1:], p[:, 1:, 1:]
        cnt = c00.astype(int) + c10 + c01 + c11
        diag = (cnt == 2) & (c00 == c11)
        crease = (cnt == 1) | (cnt == 3) | diag
        code = c00 + 2 * c10.astype(int) + 4 * c01 + 8 * c11
        n_i, n_j, n_k = crease.shape
        for j in range(n_j):
            for k in range(n_k):
                col = crease[:, j, k]
                if not col.any():
                    continue
                cc = np.where(col, code[:, j, k], -1)
                change = np.flatnonzero(np.diff(np.concatenate([[-1], cc, [-1]])) != 0)
                for s, e in zip(change[:-1], change[1:]):
                    if cc[s] < 0:
                        continue
                    p0 = np.zeros(3)
                    p1 = np.zeros(3)
                    p0[a], p1[a] = g[a][s], g[a][e]
                    p0[b] = p1[b] = g[b][j]
                    p0[c] = p1[c] = g[c][k]
                    out.append([p0, p1])
                    m = int(cc[s])
                    s00, s10, s01, s11 = bool(m & 1), bool(m & 2), bool(m & 4), bool(m & 8)
                    f = []
                    # (first, second, normal axis, side direction) of each cell pair sharing a face
                    for x0, x1, ax, side in ((s00, s10, b, -eye[c]), (s01, s11, b, eye[c]),
                                             (s00, s01, c, -eye[b]), (s10, s11, c, eye[b])):
                        if x0 != x1:
                            f.append([eye[ax] if x0 else -eye[ax], side])
                    faces.append(np.array(f, float).reshape(-1, 2, 3))
                    concave.append(s00 + s10 + s01 + s11 == 3)
    edges = np.array(out, float).reshape(-1, 2, 3)
    return (edges, faces, np.array(concave, bool)) if return_faces else edges


def clip_axis_segments(edges: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Clip axis-parallel segments (m, 2, 3) to a box (2, 3); NaN rows for those outside."""
    out = []
    for e in np.asarray(edges, float):
        lo, hi = np.minimum(e[0], e[1]), np.maximum(e[0], e[1])
        a, b = np.maximum(lo, box[0]), np.minimum(hi, box[1])
        out.append([a, b] if np.all(a <= b + 1e-12) else np.full((2, 3), np.nan))
    return np.array(out, float).reshape(-1, 2, 3)


#: an edge of min_length made of generated coordinates may come out shorter by rounding
#: (0.6 L + 0.3 - 0.6 L = 0.29999999999999982): lengths are compared with this slack, metres
LENGTH_ROUNDING = 1e-9


def visible_edges(
    scene: BoxScene,
    edges: np.ndarray,
    faces: list,
    concave: np.ndarray | None = None,
    *,
    step: float = 0.02,
    min_length: float = 0.3,
    max_incidence_deg: float = 75.0,
    steps: np.ndarray | None = None,
    max_spacing: float = 0.06,
    bridge: float = 0.1,
    elevation: tuple[float, float] = (-60.0, 89.9),
) -> np.ndarray:
    """The parts of edges a station sees well.

    A face is seen at a sample of an edge when, from some station inside its
    vertical field of view, it is in line of sight right next to the edge (the
    ray to a point 1 cm into the face meets no box first) at an incidence angle
    of at most ``max_incidence_deg`` (beyond, scan lines are too far apart along
    the face to place the edge within centimetres).  A convex edge is seen
    where one of its faces is (the face ends in free space there); a concave
    edge needs one face seen and the other at least in sight below 85 degrees
    (one face alone ends in the other's shadow, which looks like any occlusion).  Exact,
    from the scene geometry: what a scan can show, independent of any detector.

    Parameters
    ----------
    scene : BoxScene
    edges : (m, 2, 3) float64, metres
    faces : list of (f, 2, 3) float64
        From :func:`box_union_edges` (``return_faces=True``).
    concave : (m,) bool or None
        Concave edges (all faces needed), from the same call.
    step : float, metres
    min_length : float, metres
        Shorter visible parts are not evaluated (a wall's thickness, a leaf's recess).
    max_incidence_deg : float, degrees
    steps : (s,) float64 or None, radians
        Angular step of each station; with it a face is seen well only where
        its scan lines are at most ``max_spacing`` apart (range x step / cos
        incidence): an edge cannot be placed closer than the samples around it.
    max_spacing : float, metres
    bridge : float, metres
        Unseen gaps shorter than this do not split a visible part.
    elevation : (float, float), degrees

    Returns
    -------
    (k, 2, 3) float64
        Each edge's maximal seen parts.
    """
    out = []
    el0, el1 = np.radians(elevation)
    cos_inc = np.cos(np.radians(max_incidence_deg))
    cos_glimpse = np.cos(np.radians(85.0))
    for ei, (e, fc) in enumerate(zip(np.asarray(edges, float), faces)):
        length = float(np.linalg.norm(e[1] - e[0]))
        if not np.isfinite(length) or length < min_length - LENGTH_ROUNDING:
            continue
        m = max(2, int(np.ceil(length / step)))
        s = e[0] + ((np.arange(m) + 0.5) / m)[:, None] * (e[1] - e[0])
        seen = np.zeros((len(fc), m), bool)  # in sight at most max_incidence_deg
        glimpsed = np.zeros((len(fc), m), bool)  # in sight at any incidence below 85 deg
        for fi, (normal, side) in enumerate(fc):
            f = s + 0.01 * side + 0.001 * normal
            for oi, o in enumerate(scene.scanners):
                rel = f - o
                r = np.linalg.norm(rel, axis=1)
                d = rel / r[:, None]
                cos = -d @ normal
                ok = (cos >= cos_glimpse) & (np.arcsin(d[:, 2]) >= el0)
                ok &= np.arcsin(d[:, 2]) <= el1
                if not ok.any():
                    continue
                t = _ray_boxes(o, d[ok], scene.boxes)
                v = np.zeros(m, bool)
                v[ok] = t >= r[ok] - 1e-4
                glimpsed[fi] |= v
                good = cos >= cos_inc
                if steps is not None:
                    # scan lines on the face no farther apart than max_spacing
                    good &= r * steps[oi] / np.maximum(cos, 1e-6) <= max_spacing
                seen[fi] |= v & good
        is_concave = concave is not None and bool(concave[ei])
        if is_concave:
            vis = seen.any(axis=0) & glimpsed.all(axis=0)
        else:
            vis = seen.any(axis=0)
        # visible runs, bridging gaps shorter than `bridge` (sampling flicker)
        gap = int(round(bridge / (length / m)))
        v = vis.copy()
        idx = np.flatnonzero(vis)
        if len(idx):
            for i0, i1 in zip(idx[:-1], idx[1:]):
                if 1 < i1 - i0 <= gap + 1:
                    v[i0:i1] = True
        d = np.diff(np.concatenate([[0], v.astype(int), [0]]))
        for r0, r1 in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
            a0, a1 = r0 / m, r1 / m
            if (a1 - a0) * length >= min_length - LENGTH_ROUNDING:
                out.append([e[0] + a0 * (e[1] - e[0]), e[0] + a1 * (e[1] - e[0])])
    return np.array(out, float).reshape(-1, 2, 3)


def ground_truth(scene: BoxScene, cloud: PointCloud | None = None, min_length: float = 0.3,
                 max_spacing: float = 0.06) -> np.ndarray:
    """True edges of ``scene`` a scan can show, (k, 2, 3) metres.

    Creases of the boxes, clipped to the crop, cut to the parts a station sees
    well (:func:`visible_edges`); with ``cloud`` (a scan of the scene with
    ``scan_index``), also where the scan lines are dense enough on the faces.
    """
    edges, faces, concave = box_union_edges(scene.boxes, return_faces=True)
    if scene.crop is not None:
        edges = clip_axis_segments(edges, np.asarray(scene.crop, float))
    steps = None
    if cloud is not None:
        steps = scan_steps(scene, cloud)
    return visible_edges(scene, edges, faces, concave, min_length=min_length, steps=steps,
                         max_spacing=max_spacing)


def scan_steps(scene: BoxScene, cloud: PointCloud, sample: int = 20000, seed: int = 0) -> np.ndarray:
    """Angular step of each station's scan (radians): the median spacing of its
    points in (azimuth, elevation), measured from the cloud and its ``scan_index``."""
    from scipy.spatial import cKDTree

    sidx = cloud.attributes.get("scan_index")
    if sidx is None:
        raise InvalidParameter("the cloud has no scan_index attribute; cannot tell the stations apart")
    rng = np.random.default_rng(seed)
    xyz = np.asarray(cloud.xyz)
    out = []
    for i, o in enumerate(scene.scanners):
        rel = xyz[np.asarray(sidx) == i] - o
        if len(rel) < 10:
            out.append(np.inf)
            continue
        r = np.linalg.norm(rel, axis=1)
        ae = np.column_stack([np.arctan2(rel[:, 1], rel[:, 0]), np.arcsin(rel[:, 2] / r)])
        sel = np.arange(len(ae)) if len(ae) <= sample else rng.choice(len(ae), sample, replace=False)
        d, _ = cKDTree(ae).query(ae[sel], k=2)
        out.append(float(np.median(d[:, 1])))
    return np.array(out)
