"""As-built simulator for steel structures (scan-vs-BIM ground truth).

Takes a design (:class:`pcrecon.deviation.sample_ifc.Design`, from an IFC file or
from :func:`steel_frame`), perturbs chosen members by known amounts (rigid moves
of 10-50 mm with small rotations, or bends with a known sag), leaves a fraction
of the members unbuilt, samples the built surfaces area-uniformly, keeps only the
points a scanner station can see (Open3D ray casting against the as-built
meshes, so members occlude each other), adds range noise along the ray, a ground
patch and a few outliers, and finally places the whole scan with an arbitrary
rigid transform (any yaw, a few degrees of tilt, tens of metres of translation).

Ground truth: the 4x4 design->scan transform and per member its status,
centroid displacement (design frame), rotation and sag.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True)
class MemberTruth:
    """What was done to one design element.

    Attributes
    ----------
    index : int, element index in the design
    status : "nominal" | "moved" | "bent" | "unbuilt"
    translation : (3,) float64, metres: displacement of the member's centroid (design frame)
    rotation : (3, 3) float64: rotation applied about the centroid
    sag : float, metres: mid-span bending deflection (bent members)
    max_displacement : float, metres: largest displacement of any point of the member
    """

    index: int
    status: str
    translation: np.ndarray
    rotation: np.ndarray
    sag: float
    max_displacement: float


@dataclass(frozen=True, eq=False)
class SteelScan:
    """A simulated as-built scan with its ground truth.

    Attributes
    ----------
    xyz : (n, 3) float64, scan frame (global coordinates)
    element : (n,) int32, element of each point, -1 for ground/outliers
    design_xyz : (n, 3) float64, the same points (noise included) in the design frame
    transform : (4, 4) design -> scan
    members : tuple of MemberTruth, one per design element
    stations : (k, 3) design-frame scanner positions
    noise : float, range noise sigma, metres
    station_index : (n,) int32, the station each point was scanned from (ground and outliers
        get a random station: in a real scan every point has one), or None
    """

    xyz: np.ndarray
    element: np.ndarray
    design_xyz: np.ndarray
    transform: np.ndarray
    members: tuple
    stations: np.ndarray
    noise: float
    meta: dict = field(default_factory=dict)
    station_index: np.ndarray | None = None

    @property
    def scan_stations(self) -> np.ndarray:
        """(k, 3) scanner positions in the scan frame (moved with the scan's random pose), metres.

        What a registered scan file carries (an E57 scan pose's translation), as opposed to
        :attr:`stations`, which are in the design frame.
        """
        T = self.transform
        return self.stations @ T[:3, :3].T + T[:3, 3]

    def scan_to_design(self) -> np.ndarray:
        """(4, 4) the transform registration must recover."""
        return np.linalg.inv(self.transform)

    def cloud(self):
        from pcrecon.cloud import PointCloud

        return PointCloud.from_global(self.xyz, source="synthetic steel scan")


def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation, (3, 3)."""
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def random_pose(rng: np.random.Generator, max_tilt_deg: float = 5.0,
                offset_range: tuple[float, float] = (50.0, 100.0)) -> np.ndarray:
    """Any yaw, tilt up to ``max_tilt_deg`` about a random horizontal axis, offset of given length."""
    yaw = rng.uniform(-np.pi, np.pi)
    tilt = np.deg2rad(rng.uniform(0, max_tilt_deg))
    a = rng.uniform(0, 2 * np.pi)
    R = rotation_matrix([np.cos(a), np.sin(a), 0.0], tilt) @ rotation_matrix([0, 0, 1.0], yaw)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = d * rng.uniform(*offset_range)
    return T


def _principal_axis(v: np.ndarray) -> np.ndarray:
    c = v - v.mean(axis=0)
    w, vec = np.linalg.eigh(c.T @ c)
    return vec[:, -1]


def _area_sample(tri: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a = 0.5 * np.linalg.norm(cr, axis=1)
    ok = a > 0
    tri, cr, a = tri[ok], cr[ok], a[ok]
    k = rng.choice(len(tri), size=n, p=a / a.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    p = (1 - s)[:, None] * tri[k, 0] + (s * (1 - r2))[:, None] * tri[k, 1] + (s * r2)[:, None] * tri[k, 2]
    nrm = cr[k] / np.linalg.norm(cr[k], axis=1)[:, None]
    return p, nrm


def simulate_steel_scan(design, *, seed: int = 0, density: float = 2500.0, noise: float = 0.002,
                        n_moved: int = 5, n_bent: int = 2, unbuilt_fraction: float = 0.3,
                        move_range: tuple[float, float] = (0.015, 0.05),
                        sag_range: tuple[float, float] = (0.02, 0.05),
                        max_rot_deg: float = 0.1, stations: np.ndarray | None = None,
                        ground: bool = True, outliers: float = 0.002,
                        transform: np.ndarray | None = None, max_tilt_deg: float = 5.0,
                        offset_range: tuple[float, float] = (50.0, 100.0),
                        moved: dict | None = None, extra_parts: tuple = (),
                        region: tuple | None = None) -> SteelScan:
    """Simulate an as-built scan of ``design``.

    Parameters
    ----------
    design : Design (pcrecon.deviation.sample_ifc)
    seed : RNG seed (everything is deterministic given it)
    density : sampled points per square metre of built surface, before visibility
    noise : range noise sigma in metres (along the scanner ray)
    n_moved, n_bent : how many members to move rigidly / to bend
    unbuilt_fraction : fraction of the members left out (not built or not scanned)
    move_range : norm range of the rigid translations, metres
    sag_range : mid-span deflection range of bent members, metres
    max_rot_deg : largest rotation of a moved member about its centroid, degrees
    stations : (k, 3) design-frame scanner positions; default 4 around the structure
    ground : add a ground patch under the structure (clutter the extraction removes)
    outliers : fraction of uniformly scattered outliers
    transform : (4, 4) design->scan; default a :func:`random_pose`
    moved : optional explicit ``{element index: (translation (3,), rotation (3,3))}``
    extra_parts : DesignElements that are built but not in the design (props, stairs, a
        neighbour's steel: :func:`extra_parts`); they occlude and are scanned, label -2
    region : optional ``(lo (3,), hi (3,))`` design-frame box: only the points inside it are
        kept (a scan that shows part of the structure); ground and outliers are kept inside too
    """
    import open3d as o3d

    rng = np.random.default_rng(seed)
    m = len(design.elements)
    # extra (undesigned) parts are built like any member, after the design's own ones
    els = tuple(design.elements) + tuple(extra_parts)
    if m < 3:
        raise InvalidParameter(f"the design needs at least 3 elements to simulate a scan, got {m}")
    lo, hi = design.bounds()
    centre = (lo + hi) / 2
    size = hi - lo
    n_unbuilt, unbuilt, moved_idx, bent_idx = _pick_deviations(rng, m, unbuilt_fraction, n_moved, n_bent, moved)
    truths, perturbed_tris, bend = _perturb_members(rng, els, m, unbuilt, moved_idx, bent_idx, moved,
                                                    move_range, max_rot_deg, sag_range)
    if stations is None:
        r = 0.5 * np.linalg.norm(size[:2]) + 4.0
        ang = rng.uniform(0, 2 * np.pi) + np.arange(4) * np.pi / 2 + rng.uniform(-0.3, 0.3, 4)
        stations = np.stack([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang),
                             np.full(4, lo[2] + 1.6)], axis=1)
    stations = np.asarray(stations, float).reshape(-1, 3)

    # ray casting scene: built, non-bent members in their as-built pose (a bent member's
    # mesh is not bent, so it is left out of the occluders; its own points get a facing test)
    scene = o3d.t.geometry.RaycastingScene()
    built = [i for i in range(len(els)) if i not in unbuilt]
    occ = [i for i in built if i not in bend]
    if occ:
        tri = np.concatenate([perturbed_tris[i] for i in occ]) - centre
        V = tri.reshape(-1, 3).astype(np.float32)
        F = np.arange(len(V), dtype=np.uint32).reshape(-1, 3)
        scene.add_triangles(o3d.core.Tensor(V), o3d.core.Tensor(F))

    P, N, L = _sample_built(rng, els, m, built, truths, bend, density)
    P, L, sidx = _scan_from_stations(rng, P, N, L, stations, scene if occ else None, centre, noise)
    P, L, sidx = _add_ground_and_outliers(rng, P, L, sidx, lo, hi, noise, ground, outliers, seed, len(stations))
    perm = rng.permutation(len(P))
    P, L, sidx = P[perm], L[perm], sidx[perm]
    if region is not None:
        inside = np.all((P >= np.asarray(region[0], float)) & (P <= np.asarray(region[1], float)), axis=1)
        P, L, sidx = P[inside], L[inside], sidx[inside]
    T = random_pose(rng, max_tilt_deg, offset_range) if transform is None else np.asarray(transform, float)
    xyz = P @ T[:3, :3].T + T[:3, 3]
    return SteelScan(xyz, L, P, T, tuple(truths), stations, noise,
                     {"seed": seed, "density": density, "n_unbuilt": n_unbuilt,
                      "n_extra": len(extra_parts)}, sidx)


def _pick_deviations(rng, m: int, unbuilt_fraction: float, n_moved: int, n_bent: int, moved: dict | None):
    """Which members are left unbuilt, moved and bent: ``(n_unbuilt, unbuilt set, moved, bent)``."""
    order = rng.permutation(m)
    n_unbuilt = int(round(unbuilt_fraction * m))
    unbuilt = set(order[:n_unbuilt].tolist())
    rest = [int(i) for i in order[n_unbuilt:]]
    if moved is None:
        moved_idx = rest[:n_moved]
        bent_idx = rest[n_moved:n_moved + n_bent]
    else:
        moved_idx = [i for i in moved]
        unbuilt -= set(moved_idx)
        rest = [i for i in range(m) if i not in unbuilt and i not in moved_idx]
        bent_idx = rest[:n_bent]
    return n_unbuilt, unbuilt, moved_idx, bent_idx


def _perturb_members(rng, els, m, unbuilt, moved_idx, bent_idx, moved, move_range, max_rot_deg, sag_range):
    """Per design member its truth (status, rigid motion, sag), the as-built triangles of every
    element and the bend of each bent member ``{i: (centre, axis, s0, s1, direction, sag)}``."""
    truths = []
    perturbed_tris = {}
    bend = {}
    for i, el in enumerate(els):
        if i >= m:  # an extra part: as it stands
            perturbed_tris[i] = el.triangles()
            continue
        c = el.centroid()
        R, t, sag, st = np.eye(3), np.zeros(3), 0.0, "nominal"
        if i in unbuilt:
            st = "unbuilt"
        elif i in moved_idx:
            st = "moved"
            if moved is not None:
                t, R = np.asarray(moved[i][0], float), np.asarray(moved[i][1], float)
            else:
                d = rng.normal(size=3)
                t = d / np.linalg.norm(d) * rng.uniform(*move_range)
                R = rotation_matrix(rng.normal(size=3), np.deg2rad(rng.uniform(0, max_rot_deg)))
        elif i in bent_idx:
            st = "bent"
            sag = float(rng.uniform(*sag_range))
            ax = _principal_axis(el.vertices)
            # deflect perpendicular to the axis: down for beams, sideways for columns
            perp = np.array([0, 0, -1.0]) if abs(ax[2]) < 0.7 else np.cross(ax, [1.0, 0, 0])
            perp -= perp.dot(ax) * ax
            perp /= np.linalg.norm(perp)
            s = (el.vertices - c) @ ax
            bend[i] = (c, ax, s.min(), s.max(), perp, sag)
        v = (el.vertices - c) @ R.T + c + t
        perturbed_tris[i] = v[el.faces]
        maxd = float(np.linalg.norm(v - el.vertices, axis=1).max()) if st == "moved" else sag
        truths.append(MemberTruth(i, st, t, R, sag, maxd))
    return truths, perturbed_tris, bend


def _sample_built(rng, els, m, built, truths, bend, density):
    """Surface samples of the built elements in their as-built pose: points, normals, labels
    (element index; -2 for an extra part)."""
    pts, nrm, lab = [], [], []
    for i in built:
        el = els[i]
        tri = el.triangles()
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
        n = max(int(rng.poisson(area * density)), 1)
        p, nn = _area_sample(tri, n, rng)
        tr = truths[i] if i < m else None
        c = el.centroid()
        if tr is None:
            pass
        elif tr.status == "moved":
            p = (p - c) @ tr.rotation.T + c + tr.translation
            nn = nn @ tr.rotation.T
        elif tr.status == "bent":
            c0, ax, s0, s1, perp, sag = bend[i]
            u = np.clip(((p - c0) @ ax - s0) / max(s1 - s0, 1e-9), 0, 1)
            p = p + (4 * sag * u * (1 - u))[:, None] * perp
        pts.append(p)
        nrm.append(nn)
        lab.append(np.full(len(p), i if i < m else -2, np.int32))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(lab)


def _scan_from_stations(rng, P, N, L, stations, scene, centre, noise):
    """Keep the samples a station sees (each from the first station, in a random order per point,
    that sees it: facing it and not occluded by ``scene``, None for no occluders), with range
    noise along its ray; returns points, labels, station indices."""
    import open3d as o3d

    seen = np.zeros(len(P), bool)
    origin = np.zeros((len(P), 3))
    sidx = np.full(len(P), -1, np.int32)
    st_order = np.argsort(rng.random((len(P), len(stations))), axis=1)
    for k in range(len(stations)):
        todo = np.flatnonzero(~seen)
        if not len(todo):
            break
        S = stations[st_order[todo, k]]
        d = P[todo] - S
        dist = np.linalg.norm(d, axis=1)
        dirs = d / dist[:, None]
        facing = np.einsum("ij,ij->i", N[todo], -dirs) > 0.05
        rays = np.concatenate([S - centre, dirs], axis=1).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64) \
            if scene is not None else np.full(len(todo), np.inf)
        vis = facing & (hit >= dist - 0.003)
        seen[todo[vis]] = True
        origin[todo[vis]] = S[vis]
        sidx[todo[vis]] = st_order[todo, k][vis]
    P, L, origin, sidx = P[seen], L[seen], origin[seen], sidx[seen]
    d = P - origin
    d /= np.linalg.norm(d, axis=1)[:, None]
    P = P + rng.normal(0, noise, len(P))[:, None] * d
    return P, L, sidx


def _add_ground_and_outliers(rng, P, L, sidx, lo, hi, noise, ground, outliers, seed, n_stations):
    """Append a ground patch (label -1) and uniform outliers (label -1) to the scan."""
    extra, extra_lab = [], []
    if ground:
        # ground patch under the structure, sparser than the steel (a cropped site)
        ng = int(0.15 * len(P))
        g = np.stack([rng.uniform(lo[0] - 2, hi[0] + 2, ng), rng.uniform(lo[1] - 2, hi[1] + 2, ng),
                      np.full(ng, lo[2] - 0.05) + rng.normal(0, noise, ng)], axis=1)
        extra.append(g)
        extra_lab.append(np.full(ng, -1, np.int32))
    if outliers > 0:
        no = int(outliers * len(P))
        extra.append(rng.uniform(lo - 1, hi + 1, (no, 3)))
        extra_lab.append(np.full(no, -1, np.int32))
    if extra:
        P = np.concatenate([P] + extra)
        L = np.concatenate([L] + extra_lab)
        # a separate stream, so that adding station indices left every other draw (and so
        # every seeded scan) as it was
        n_extra = sum(len(e) for e in extra)
        sidx = np.concatenate([sidx, np.random.default_rng([seed, 1]).integers(0, n_stations, n_extra)
                               .astype(np.int32)])
    return P, L, sidx

# ----------------------------------------------------------- generated frames
def _i_section(p0: np.ndarray, p1: np.ndarray, h: float, b: float, tw: float, tf: float,
               up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed I-section prism from p0 to p1 (three boxes: two flanges and a web)."""
    ax = (p1 - p0) / np.linalg.norm(p1 - p0)
    up = up - up.dot(ax) * ax
    up /= np.linalg.norm(up)
    side = np.cross(ax, up)
    Lm = np.linalg.norm(p1 - p0)
    parts = [((-b / 2, h / 2 - tf), (b / 2, h / 2)), ((-b / 2, -h / 2), (b / 2, -h / 2 + tf)),
             ((-tw / 2, -h / 2 + tf), (tw / 2, h / 2 - tf))]
    V, F = [], []
    for (s0, u0), (s1, u1) in parts:
        corners = []
        for a in (0.0, Lm):
            for s, u in ((s0, u0), (s1, u0), (s1, u1), (s0, u1)):
                corners.append(p0 + a * ax + s * side + u * up)
        base = len(V) * 8
        V.extend([np.array(corners)])
        f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
        F.append(f + base)
    V = np.concatenate(V)
    F = np.concatenate(F)
    # orient outward: flip faces whose normal points to the box centre
    T = V[F]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    box = np.repeat(np.arange(3), 12)
    cen = np.stack([V[b * 8:(b + 1) * 8].mean(axis=0) for b in range(3)])[box]
    flip = np.einsum("ij,ij->i", n, T.mean(axis=1) - cen) < 0
    F[flip] = F[flip][:, ::-1]
    return V, F


def steel_frame(bays_x=(6.0, 4.5, 7.0), bays_y=(5.0, 6.5), storeys=(4.0, 3.5), seed: int = 0,
                col=(0.30, 0.30, 0.011, 0.019), beam=(0.40, 0.18, 0.0086, 0.0135)):
    """A generated, deliberately asymmetric steel frame as a Design (I-sections).

    Columns HEB-like (default 0.3 x 0.3 m), beams IPE-like (default 0.4 x 0.18 m) in both
    directions on every level, one diagonal brace per outer bay of the first storey on two
    sides.  ``col`` and ``beam``: (height, width, web, flange) of the sections, metres.
    """
    from pcrecon.deviation.sample_ifc import Design, DesignElement

    xs = np.concatenate([[0], np.cumsum(bays_x)])
    ys = np.concatenate([[0], np.cumsum(bays_y)])
    zs = np.concatenate([[0], np.cumsum(storeys)])
    els = []

    def add(cls, name, p0, p1, sec, up):
        V, F = _i_section(np.asarray(p0, float), np.asarray(p1, float), *sec, np.asarray(up, float))
        guid = f"synth{len(els):04d}".ljust(22, "_")
        els.append(DesignElement(guid, cls, name, V, F))

    brace = (0.20, 0.10, 0.0056, 0.0085)
    for x in xs:
        for y in ys:
            add("IfcColumn", f"C {x:.1f},{y:.1f}", (x, y, zs[0]), (x, y, zs[-1]), col, (1, 0, 0))
    for z in zs[1:]:
        zc = z - beam[0] / 2
        for y in ys:
            for x0, x1 in zip(xs[:-1], xs[1:]):
                add("IfcBeam", f"B x {x0:.1f}-{x1:.1f} y{y:.1f} z{z:.1f}", (x0 + col[1] / 2, y, zc),
                    (x1 - col[1] / 2, y, zc), beam, (0, 0, 1))
        for x in xs:
            for y0, y1 in zip(ys[:-1], ys[1:]):
                add("IfcBeam", f"B y {y0:.1f}-{y1:.1f} x{x:.1f} z{z:.1f}", (x, y0 + col[0] / 2, zc),
                    (x, y1 - col[0] / 2, zc), beam, (0, 0, 1))
    # braces on the y=0 side (first bay) and on the x=max side (last bay): breaks symmetry
    add("IfcMember", "brace south", (xs[0] + 0.2, ys[0], 0.3), (xs[1] - 0.2, ys[0], zs[1] - 0.5), brace, (0, 1, 0))
    add("IfcMember", "brace east", (xs[-1], ys[-1] - 0.2, 0.3), (xs[-1], ys[-2] + 0.2, zs[1] - 0.5), brace, (1, 0, 0))
    return Design(tuple(els), "synthetic", f"steel_frame(seed={seed})")


# ------------------------------------------------------- test-protocol helpers
def random_frame(rng: np.random.Generator, min_members: int = 500):
    """A steel frame with settings drawn from wide ranges, at least ``min_members`` members.

    Bay widths 3-9 m, storey heights 3-5 m, column sections 0.2-0.4 m, beam depths 0.24-0.6 m
    (widths half the depth), bay and storey counts grown until the frame has ``min_members``.
    """
    nx, ny, nz = int(rng.integers(4, 8)), int(rng.integers(3, 6)), int(rng.integers(3, 6))

    def count(nx, ny, nz):
        return (nx + 1) * (ny + 1) + nz * ((ny + 1) * nx + (nx + 1) * ny) + 2

    while count(nx, ny, nz) < min_members:
        k = int(rng.integers(3))
        nx, ny, nz = nx + (k == 0), ny + (k == 1), nz + (k == 2)
    hc = float(rng.uniform(0.2, 0.4))
    hb = float(rng.uniform(0.24, 0.6))
    col = (hc, hc, 0.04 * hc, 0.065 * hc)
    beam = (hb, hb / 2, 0.025 * hb, 0.035 * hb)
    return steel_frame(tuple(rng.uniform(3, 9, nx)), tuple(rng.uniform(3, 9, ny)), tuple(rng.uniform(3, 5, nz)),
                       seed=int(rng.integers(1 << 31)), col=col, beam=beam)


def array_design(design, offsets, yaws=None):
    """Copies of a design's members, copy ``k`` turned by ``yaws[k]`` (radians, about its own
    centre) and moved by ``offsets[k]`` (metres): a multi-bay, multi-storey structure built from
    real members.  GlobalIds stay unique (copy number in the last characters)."""
    from pcrecon.deviation.sample_ifc import Design, DesignElement

    lo, hi = design.bounds()
    c = (lo + hi) / 2
    c[2] = lo[2]
    els = []
    for k, off in enumerate(np.asarray(offsets, float).reshape(-1, 3)):
        R = rotation_matrix([0, 0, 1.0], 0.0 if yaws is None else float(yaws[k]))
        for e in design.elements:
            v = (e.vertices - c) @ R.T + c + off
            guid = (e.guid[:18] + f"{k:04d}")[:22]
            els.append(DesignElement(guid, e.ifc_class, f"{e.name} #{k}", v, e.faces))
    return Design(tuple(els), design.schema, f"{design.source} x{len(els) // max(len(design.elements), 1)}")


def extra_parts(design, n: int, rng: np.random.Generator):
    """``n`` built parts that are not in the design: props, a stair stringer, a neighbour's
    column (boxes 0.1-0.4 m across, 1-6 m long, upright or lying), placed at random in and
    around the design's bounding box (a metre beyond it).  DesignElements with class "extra"."""
    from pcrecon.deviation.sample_ifc import DesignElement

    lo, hi = design.bounds()
    out = []
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    for k in range(n):
        w = rng.uniform(0.1, 0.4, 2)
        length = rng.uniform(1, 6)
        size = np.array([w[0], w[1], length]) if rng.random() < 0.5 else np.array([length, w[0], w[1]])
        p = rng.uniform(lo - 1, hi + 1)
        p[2] = rng.uniform(lo[2], max(lo[2], hi[2] - size[2]))
        v = np.array([[x, y, z] for z in (0, size[2]) for y in (0, size[1]) for x in (0, size[0])]) - size / 2
        R = rotation_matrix([0, 0, 1.0], rng.uniform(0, np.pi))
        v = v @ R.T + p + size / 2 * [0, 0, 1]
        t = v[f]
        nrm = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        ff = f.copy()
        flip = np.einsum("ij,ij->i", nrm, t.mean(axis=1) - v.mean(axis=0)) < 0
        ff[flip] = ff[flip][:, ::-1]
        out.append(DesignElement(f"extra{k:04d}".ljust(22, "_"), "extra", f"extra {k}", v, ff))
    return tuple(out)


def site_stations(design, rng: np.random.Generator, n_around: int = 6, n_inside: int = 3,
                  arc: float = 2 * np.pi) -> np.ndarray:
    """(k, 3) scanner stations: ``n_around`` on a ring 3-8 m outside the footprint, spread over
    ``arc`` radians (less than 2 pi: a scan from one side), and ``n_inside`` inside the
    footprint on random storey levels (1.6 m above a floor height drawn from the design)."""
    lo, hi = design.bounds()
    c = (lo + hi) / 2
    r = 0.5 * np.linalg.norm((hi - lo)[:2]) + rng.uniform(3, 8, n_around)
    a0 = rng.uniform(0, 2 * np.pi)
    ang = a0 + np.sort(rng.uniform(0, arc, n_around))
    around = np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang), np.full(n_around, lo[2] + 1.6)], axis=1)
    if n_inside:
        # inside stations in the part of the footprint the ring faces (all of it for a full ring)
        u = rng.uniform(0.15, 0.85, (n_inside, 2))
        xy = lo[:2] + u * (hi - lo)[:2]
        if arc < 2 * np.pi:
            mid = a0 + arc / 2
            xy = c[:2] + 0.5 * (xy - c[:2]) + 0.25 * (hi - lo)[:2] * [np.cos(mid), np.sin(mid)]
        z = lo[2] + 1.6 + rng.uniform(0, 1, n_inside) * max(hi[2] - lo[2] - 3.0, 0.0)
        inside = np.concatenate([xy, z[:, None]], axis=1)
        return np.concatenate([around, inside])
    return around


def simulate_site_scan(design, seed: int, *, density: float = 400.0, noise: float = 0.002,
                       partial: bool | None = None, n_moved: int = 10, max_tilt_deg: float = 5.0,
                       offset_range: tuple[float, float] = (0.0, 1000.0)) -> SteelScan:
    """The deviation test protocol: one site scan of ``design`` with every setting drawn from
    the seed.

    10-30 % of the members unbuilt, 2-10 built parts not in the design, ``n_moved`` members
    moved 10-60 mm (rotations up to 0.1 deg), stations around (4-8) and inside (1-3), a pose
    with any yaw, tilt up to ``max_tilt_deg`` and an offset in ``offset_range`` (metres).
    ``partial`` (default: every third seed) scans from one side only, keeping the half of the
    structure that side faces.
    """
    rng = np.random.default_rng([seed, 21])
    partial = bool(seed % 3 == 2) if partial is None else partial
    lo, hi = design.bounds()
    arc = np.pi if partial else 2 * np.pi
    st = site_stations(design, rng, int(rng.integers(4, 9)), int(rng.integers(1, 4)), arc)
    region = None
    if partial:
        # the half of the footprint on the stations' side (the far half is neither scanned nor cut)
        c = (lo + hi) / 2
        d = st[:, :2].mean(axis=0) - c[:2]
        ax = int(np.argmax(np.abs(d) / (hi - lo)[:2]))
        r_lo, r_hi = lo - 5.0, hi + 5.0
        if d[ax] > 0:
            r_lo[ax] = c[ax]
        else:
            r_hi[ax] = c[ax]
        region = (r_lo, r_hi)
    extras = extra_parts(design, int(rng.integers(2, 11)), rng)
    T = random_pose(rng, max_tilt_deg, offset_range)
    return simulate_steel_scan(design, seed=int(rng.integers(1 << 31)), density=density, noise=noise,
                               n_moved=n_moved, n_bent=0, unbuilt_fraction=float(rng.uniform(0.1, 0.3)),
                               move_range=(0.01, 0.06), stations=st, transform=T, extra_parts=extras,
                               region=region)
