"""Generated city blocks with known facades, for facade recognition (seed 004).

A block is a grid of lots; each lot holds one building of a random type -- a box, an
L-shape, a round tower (full cylinder), a box with a curved (cylindrical) front --
with a flat or gabled roof, optional balconies (slab + parapet), and its surroundings:
ground, trees (trunk + a cloud of leaf triangles), parked cars, free-standing garden
walls.  Everything is a triangle mesh in a :class:`pcrecon.synth.scene.Scene`, so the
scans are occlusion-correct ray casts:

* ``street``: terrestrial stations along the streets (:func:`pcrecon.synth.scanner.simulate`);
* ``airborne``: parallel flight lines in x and y with a +-25 degree across-track swath,
  cast here with Open3D (few points on walls, many on roofs -- as in ALS).

Ground truth: per point ``object_id`` and ``gt_facade`` (1 for the walls of buildings,
gable triangles included; 0 for roofs, balconies, ground, trees, cars, garden walls).
The footprints handed to the algorithm are the true ones displaced by up to
``displacement`` metres, rotated slightly and simplified, as open-data footprints are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter

FACADE_KIND = "facade"


@dataclass(frozen=True)
class CityBlock:
    """A generated block.

    Attributes
    ----------
    scene : pcrecon.synth.scene.Scene
    true_footprints : tuple of shapely.Polygon (scene frame = cloud local frame)
    footprints : pcrecon.facades.footprints.FootprintSet -- displaced / simplified
    cylinders : tuple of dict -- ``{"building", "centre" (2,), "radius"}`` of curved facades
    buildings : tuple of dict -- per building: type, height, roof
    """

    scene: object
    true_footprints: tuple
    footprints: object
    cylinders: tuple
    buildings: tuple


def _wall_quads(ring: np.ndarray, z0: float, z1: float):
    """Vertical quads along a closed ring (k, 2) between heights z0 and z1."""
    a, b = ring, np.roll(ring, -1, axis=0)
    k = len(ring)
    v = np.empty((4 * k, 3))
    v[0::4, :2], v[0::4, 2] = a, z0
    v[1::4, :2], v[1::4, 2] = b, z0
    v[2::4, :2], v[2::4, 2] = b, z1
    v[3::4, :2], v[3::4, 2] = a, z1
    base = 4 * np.arange(k)[:, None]
    t = np.vstack([base + [0, 1, 2], base + [0, 2, 3]])
    return v, t


def _cap(poly, z: float):
    """Horizontal triangulated polygon at height z."""
    import shapely

    tris = shapely.constrained_delaunay_triangles(poly)
    T = np.array([np.asarray(g.exterior.coords)[:3] for g in tris.geoms])
    v = np.concatenate([T.reshape(-1, 2), np.full((T.size // 2, 1), z)], axis=1)
    return v, np.arange(len(v)).reshape(-1, 3)


def _leaf_cloud(rng, centre, radius, n=1500, size=0.25):
    """Random small triangles filling a sphere: a canopy with chaotic normals."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = radius * rng.random(n) ** (1 / 3)
    c = np.asarray(centre) + d * r[:, None]
    v = c[:, None, :] + rng.normal(scale=size, size=(n, 3, 3))
    return v.reshape(-1, 3), np.arange(3 * n).reshape(-1, 3)


def _building(rng, kind: str, x0: float, y0: float, lot: float):
    """Footprint polygon, cylinder info and type of one building in a lot at (x0, y0)."""
    from shapely.geometry import Point, Polygon, box

    m = 4.0  # distance to the lot border
    w = rng.uniform(12, lot - 2 * m)
    d = rng.uniform(10, lot - 2 * m)
    cx, cy = x0 + lot / 2, y0 + lot / 2
    cyl = None
    if kind == "box":
        poly = box(cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2)
    elif kind == "L":
        a = box(cx - w / 2, cy - d / 2, cx + w / 2, cy - d / 2 + d * 0.45)
        b = box(cx - w / 2, cy - d / 2, cx - w / 2 + w * 0.45, cy + d / 2)
        poly = a.union(b)
    elif kind == "tower":
        r = rng.uniform(5, min(9, (lot - 2 * m) / 2))
        poly = Point(cx, cy).buffer(r, quad_segs=64)
        cyl = {"centre": np.array([cx, cy]), "radius": float(r)}
    elif kind == "curved":
        # A box whose +y side is replaced by a circular arc (segment of a big cylinder).
        r = rng.uniform(1.2, 2.0) * w / 2
        h = r - np.sqrt(r**2 - (w / 2) ** 2)  # sagitta of the arc
        core = box(cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2 - h)
        cc = np.array([cx, cy + d / 2 - r])
        disk = Point(*cc).buffer(r, quad_segs=128)
        cap = disk.intersection(box(cx - w / 2, cy, cx + w / 2, cy + d))
        poly = core.union(cap).buffer(0)
        cyl = {"centre": cc, "radius": float(r)}
    else:
        raise InvalidParameter(f"unknown building type {kind!r}")
    poly = Polygon(np.round(np.asarray(poly.exterior.coords), 6))
    return poly, cyl


def city_block(seed: int = 0, rows: int = 2, cols: int = 3, lot: float = 34.0,
               displacement: float = 1.0, simplify: float = 0.3, trees: int = 8, cars: int = 8,
               balconies: bool = True, types: tuple | None = None) -> CityBlock:
    """Generate a city block.

    Parameters
    ----------
    seed : int
    rows, cols : int
        Lots in y and x.
    lot : float
        Lot size (m); streets run along the lot borders.
    displacement : float
        Maximum footprint displacement (m) of the footprints given to the algorithm.
    simplify : float
        Douglas-Peucker tolerance (m) applied to those footprints.
    types : tuple of str, optional
        Building types in lot order (cycled); default a seeded mix that always holds
        a tower and a curved front.
    """
    from pcrecon.facades.footprints import make_footprints
    from pcrecon.synth.scene import scene_from_meshes

    if rows < 1 or cols < 1:
        raise InvalidParameter(f"need rows, cols >= 1, got {rows}, {cols}")
    rng = np.random.default_rng(seed)
    n = rows * cols
    if types is None:
        base = ["box", "tower", "L", "curved", "box", "L"]
        types = tuple(base[(i + seed) % len(base)] for i in range(n))
    meshes = []
    polys, cyls, binfo, fps = [], [], [], []
    for b in range(n):
        r, c = divmod(b, cols)
        x0, y0 = c * lot, r * lot
        kind = types[b % len(types)]
        poly, cyl = _building(rng, kind, x0, y0, lot)
        H = float(rng.uniform(7, 16))
        roof = "gabled" if kind == "box" and rng.random() < 0.6 else "flat"
        ring = np.asarray(poly.exterior.coords)[:-1]
        wv, wt = _wall_quads(ring, 0.0, H)
        meshes.append((f"facade:{b}", FACADE_KIND, wv, wt, (0.8, 0.7, 0.6)))
        meshes += _roof_meshes(rng, b, poly, H, roof)
        if balconies and kind in ("box", "L"):
            meshes += _balcony_meshes(rng, b, poly, H)
        polys.append(poly)
        binfo.append({"building": b, "type": kind, "height": H, "roof": roof})
        if cyl is not None:
            cyls.append({"building": b, **cyl})
        fps.append(_given_footprint(rng, poly, displacement, simplify))
    W, Hy = cols * lot, rows * lot
    # Ground slightly larger than the block, gently sloped (not perfectly flat).
    g = np.array([[-10, -10, -0.05], [W + 10, -10, 0.05], [W + 10, Hy + 10, 0.1], [-10, Hy + 10, 0.0]])
    meshes.append(("ground", "ground", g, np.array([[0, 1, 2], [0, 2, 3]]), (0.3, 0.3, 0.3)))
    meshes += _street_objects(rng, trees, cars, rows, cols, lot)
    scene = scene_from_meshes(meshes, _street_stations(rows, cols, lot), name=f"city_block_{seed}",
                              default_step_deg=0.5)
    footprints = make_footprints(fps, [str(i) for i in range(n)], source="synth")
    return CityBlock(scene, tuple(polys), footprints, tuple(cyls), tuple(binfo))


def _roof_meshes(rng, b: int, poly, H: float, roof: str) -> list:
    """Building b's roof: a flat cap, or a gabled roof (ridge along the longer side, 2.5-4.5 m
    high) with its two gable walls (facade kind)."""
    if roof == "flat":
        return [(f"roof:{b}", "roof", *_cap(poly, H), (0.5, 0.2, 0.2))]
    x_lo, y_lo, x_hi, y_hi = poly.bounds
    ridge = H + rng.uniform(2.5, 4.5)
    if x_hi - x_lo >= y_hi - y_lo:  # ridge along x
        ym = 0.5 * (y_lo + y_hi)
        s1 = np.array([[x_lo, y_lo, H], [x_hi, y_lo, H], [x_hi, ym, ridge], [x_lo, ym, ridge]])
        s2 = np.array([[x_hi, y_hi, H], [x_lo, y_hi, H], [x_lo, ym, ridge], [x_hi, ym, ridge]])
        g1 = np.array([[x_lo, y_lo, H], [x_lo, y_hi, H], [x_lo, ym, ridge]])
        g2 = np.array([[x_hi, y_lo, H], [x_hi, y_hi, H], [x_hi, ym, ridge]])
    else:
        xm = 0.5 * (x_lo + x_hi)
        s1 = np.array([[x_lo, y_lo, H], [x_lo, y_hi, H], [xm, y_hi, ridge], [xm, y_lo, ridge]])
        s2 = np.array([[x_hi, y_hi, H], [x_hi, y_lo, H], [xm, y_lo, ridge], [xm, y_hi, ridge]])
        g1 = np.array([[x_lo, y_lo, H], [x_hi, y_lo, H], [xm, y_lo, ridge]])
        g2 = np.array([[x_lo, y_hi, H], [x_hi, y_hi, H], [xm, y_hi, ridge]])
    q = np.array([[0, 1, 2], [0, 2, 3]])
    return [(f"roof:{b}", "roof", np.vstack([s1, s2]), np.vstack([q, q + 4]), (0.5, 0.2, 0.2)),
            (f"gable:{b}", FACADE_KIND, np.vstack([g1, g2]), np.array([[0, 1, 2], [3, 4, 5]]), (0.8, 0.7, 0.6))]


def _balcony_meshes(rng, b: int, poly, H: float) -> list:
    """Balconies on the -y side: slab and parapet, 1.3 m deep, per storey (none: [])."""
    from pcrecon.geometry.meshes import box_mesh, merge_meshes

    x_lo, y_lo, x_hi, _ = poly.bounds
    parts = []
    for z in np.arange(3.0, H - 2.0, 3.0):
        bx = x_lo + rng.uniform(1.0, max(1.5, (x_hi - x_lo) - 5.0))
        parts.append(box_mesh([bx, y_lo - 1.3, z], [bx + 3.5, y_lo - 0.001, z + 0.15]))
        parts.append(box_mesh([bx, y_lo - 1.3, z + 0.15], [bx + 3.5, y_lo - 1.22, z + 1.1]))
    return [(f"balcony:{b}", "balcony", *merge_meshes(parts), (0.6, 0.6, 0.6))] if parts else []


def _given_footprint(rng, poly, displacement: float, simplify: float):
    """What the algorithm gets: the footprint displaced, rotated, simplified."""
    from shapely import affinity

    ang = rng.uniform(0, 2 * np.pi)
    dxy = displacement * rng.uniform(0.5, 1.0) * np.array([np.cos(ang), np.sin(ang)])
    fp = affinity.rotate(poly, rng.uniform(-1.0, 1.0), origin="centroid")
    return affinity.translate(fp, *dxy).simplify(simplify)


def _street_objects(rng, trees: int, cars: int, rows: int, cols: int, lot: float) -> list:
    """Trees and cars along the streets (lot borders), garden walls inside lots."""
    from pcrecon.geometry.meshes import box_mesh, cylinder_mesh

    W = cols * lot
    meshes = []
    for t in range(trees):
        x = rng.uniform(0, W)
        y = lot * rng.integers(0, rows + 1) + rng.choice([-1.5, 1.5])
        meshes.append((f"tree_trunk:{t}", "tree", *cylinder_mesh([x, y, 0], 0.2, 3.5, 12),
                       (0.4, 0.3, 0.2)))
        meshes.append((f"tree_canopy:{t}", "tree",
                       *_leaf_cloud(rng, [x, y, 6.0], rng.uniform(2.0, 3.0)), (0.2, 0.6, 0.2)))
    for k in range(cars):
        y = lot * rng.integers(0, rows + 1) + rng.choice([-2.5, 2.5])
        x = rng.uniform(2, W - 6)
        meshes.append((f"car:{k}", "car", *box_mesh([x, y - 0.9, 0.3], [x + 4.5, y + 0.9, 1.5]),
                       (0.2, 0.2, 0.7)))
    for b in range(rows * cols):
        r, c = divmod(b, cols)
        x0, y0 = c * lot, r * lot
        meshes.append((f"garden_wall:{b}", "wall",
                       *box_mesh([x0 + 2.0, y0 + 1.6, 0], [x0 + lot - 2.0, y0 + 1.85, 1.8]),
                       (0.6, 0.5, 0.5)))
    return meshes


def _street_stations(rows: int, cols: int, lot: float) -> np.ndarray:
    """Street stations: on the street axes, every ~12 m."""
    W, Hy = cols * lot, rows * lot
    st = []
    for r in range(rows + 1):
        for x in np.arange(6, W, 12.0):
            st.append([x, r * lot, 1.8])
    for c in range(cols + 1):
        for y in np.arange(6, Hy, 12.0):
            st.append([c * lot, y, 1.8])
    return np.array(st)

def scan_block(block: CityBlock, mode: str = "street", seed: int = 0, step_deg: float = 0.5,
               spacing: float = 0.35, noise: float = 0.03, stations: int | None = None) -> PointCloud:
    """Scan a block; returns a cloud with ``object_id`` and ``gt_facade`` attributes.

    Parameters
    ----------
    mode : ``"street"`` (terrestrial stations) or ``"airborne"`` (flight lines)
    step_deg : float
        Angular step of the terrestrial scanner (degrees).
    spacing : float
        Ground spacing of the airborne pulses (m).
    noise : float
        Airborne range noise (m, standard deviation).
    stations : int, optional
        Use only the first ``stations`` street stations.
    """
    scene = block.scene
    if mode == "street":
        from pcrecon.synth.scanner import ScannerSettings, simulate

        st = scene.stations if stations is None else scene.stations[:stations]
        cloud = simulate(scene, st, ScannerSettings(step_deg=step_deg, max_range=60.0,
                                                    noise_a=0.005, noise_b=0.0002,
                                                    mixed_pixel_prob=0.2), seed=seed)
    elif mode == "airborne":
        cloud = _airborne(scene, spacing, noise, seed)
    else:
        raise InvalidParameter(f"scan mode must be 'street' or 'airborne', got {mode!r}")
    kinds = scene.kinds()
    obj = np.asarray(cloud.attributes["object_id"])
    gt = (kinds[obj] == FACADE_KIND).astype(np.uint8)
    return cloud.with_attributes(gt_facade=gt)


def _airborne(scene, spacing: float, noise: float, seed: int) -> PointCloud:
    """Flight lines along x and along y at 400 m, swath +-25 deg, pulses every ``spacing``."""
    import open3d as o3d

    rng = np.random.default_rng(seed)
    rc = o3d.t.geometry.RaycastingScene()
    lut = {}
    for i, o in enumerate(scene.objects):
        if len(o.triangles):
            gid = rc.add_triangles(o3d.core.Tensor(o.vertices.astype(np.float32)),
                                   o3d.core.Tensor(o.triangles.astype(np.uint32)))
            lut[int(gid)] = i
    allv = np.vstack([o.vertices for o in scene.objects])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    alt = 400.0
    tan = np.tan(np.radians(25))
    sw = alt * tan  # half swath on the ground
    P, O = [], []
    for along in (0, 1):  # lines along x, then along y
        a_lo, a_hi = lo[along], hi[along]
        c_lo, c_hi = lo[1 - along], hi[1 - along]
        for line_c in np.arange(c_lo - sw * 0.5, c_hi + sw * 0.5, sw * 0.8):
            a = np.arange(a_lo, a_hi, spacing) + rng.uniform(0, spacing)
            g = np.arange(line_c - sw, line_c + sw, spacing) + rng.uniform(0, spacing)
            A, G = np.meshgrid(a, g, indexing="ij")
            A = A.ravel() + rng.normal(0, spacing * 0.2, A.size)
            G = G.ravel() + rng.normal(0, spacing * 0.2, G.size)
            keep = (G >= c_lo - 2) & (G <= c_hi + 2)
            A, G = A[keep], G[keep]
            origin = np.zeros((len(A), 3))
            origin[:, along] = A
            origin[:, 1 - along] = line_c
            origin[:, 2] = alt
            target = np.zeros_like(origin)
            target[:, along] = A
            target[:, 1 - along] = G
            d = target - origin
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            P.append(origin)
            O.append(d)
    origin, d = np.vstack(P), np.vstack(O)
    rays = np.concatenate([origin, d], axis=1).astype(np.float32)
    ans = rc.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy().astype(np.float64)
    gid = ans["geometry_ids"].numpy().astype(np.int64)
    hit = np.isfinite(t)
    t = t[hit] + rng.normal(0, noise, hit.sum())
    p = origin[hit] + d[hit] * t[:, None]
    obj = np.array([lut.get(int(g), -1) for g in np.unique(gid[hit])])
    inv = np.searchsorted(np.unique(gid[hit]), gid[hit])
    obj = obj[inv].astype(np.int32)
    # Keep the block only (rays hit the ground around it too).
    m = (p[:, 0] >= lo[0]) & (p[:, 0] <= hi[0]) & (p[:, 1] >= lo[1]) & (p[:, 1] <= hi[1])
    return PointCloud(scene.to_local(p[m]), scene.offset, {"object_id": obj[m]},
                      source=f"synth:{scene.name}:airborne")


#: Wide ranges the street facades are drawn from (what real street scans show).
STREET_FACADE_RANGES = {
    "width": (10.0, 26.0),          # m
    "storey": (2.9, 3.6),           # m
    "storeys": (2, 4),
    "recess": (0.05, 0.30),         # m, glass behind the wall plane
    "frame_width": (0.04, 0.12),    # m
    "frame_protrusion": (0.0, 0.05),  # m, frames stand out of the wall plane
    "transmittance": (0.3, 0.95),   # share of pulses the glass lets through
    "distance": (6.0, 16.0),        # m, scanner to wall
    "spacing": (0.012, 0.045),      # m, point spacing on the wall
    "noise": (0.002, 0.008),        # m, range noise
    "interior": (1.5, 6.0),         # m, back wall behind the glass
}


@dataclass(frozen=True)
class StreetFacade:
    """A generated street facade and how it was drawn.

    ``scene`` objects have kinds ``facade`` (the wall face), ``window`` and ``door``
    (reveals, frames, mullions, glass), ``interior`` and ``ground``; ``openings`` holds
    one dict per opening (kind, x0, x1, z0, z1, recess) in the scene frame (wall face at
    y = 0, the street at y < 0); ``settings`` the values drawn from the ranges.
    """

    scene: object
    openings: tuple
    settings: dict


def _face_with_holes(x0, x1, z0, z1, holes):
    """Quads of the plane y = 0 over [x0, x1] x [z0, z1] minus rectangular holes."""
    from pcrecon.geometry.meshes import merge_meshes, quad_mesh

    xs = np.unique(np.concatenate([[x0, x1], [h[0] for h in holes], [h[1] for h in holes]]))
    zs = np.unique(np.concatenate([[z0, z1], [h[2] for h in holes], [h[3] for h in holes]]))
    parts = []
    for a, b in zip(xs[:-1], xs[1:]):
        for c, d in zip(zs[:-1], zs[1:]):
            xm, zm = 0.5 * (a + b), 0.5 * (c + d)
            if any(h[0] < xm < h[1] and h[2] < zm < h[3] for h in holes):
                continue
            parts.append(quad_mesh([[a, 0, c], [b, 0, c], [b, 0, d], [a, 0, d]]))
    return merge_meshes(parts)


def _opening_meshes(h, recess, fw, prot, rng):
    """Reveals, frame, mullion and glass of one opening ``h = (x0, x1, z0, z1)``."""
    from pcrecon.geometry.meshes import box_mesh, merge_meshes, quad_mesh

    x0, x1, z0, z1 = h
    r = recess
    solid = [
        quad_mesh([[x0, 0, z0], [x0, r, z0], [x0, r, z1], [x0, 0, z1]]),  # reveals
        quad_mesh([[x1, 0, z0], [x1, r, z0], [x1, r, z1], [x1, 0, z1]]),
        quad_mesh([[x0, 0, z1], [x1, 0, z1], [x1, r, z1], [x0, r, z1]]),
        quad_mesh([[x0, 0, z0], [x1, 0, z0], [x1, r, z0], [x0, r, z0]]),
        # frame: a ring of bars at the opening's border, standing out of the wall plane
        box_mesh([x0, -prot, z0], [x0 + fw, r, z1]),
        box_mesh([x1 - fw, -prot, z0], [x1, r, z1]),
        box_mesh([x0, -prot, z1 - fw], [x1, r, z1]),
        box_mesh([x0, -prot, z0], [x1, r, z0 + fw]),
    ]
    if x1 - x0 > 1.4:  # a mullion in the glass plane
        xm = 0.5 * (x0 + x1) + rng.uniform(-0.2, 0.2) * (x1 - x0)
        solid.append(box_mesh([xm - fw / 2, r - 0.06, z0], [xm + fw / 2, r, z1]))
    glass = quad_mesh([[x0, r, z0], [x1, r, z0], [x1, r, z1], [x0, r, z1]])
    return merge_meshes(solid), glass


def street_facade(seed: int = 0, ranges: dict | None = None) -> StreetFacade:
    """A street facade with shop fronts and windows, every setting drawn from ``ranges``.

    Ground floor: doors (shop fronts) from the ground; upper storeys: rows of windows in
    a regular arrangement.  Openings are recessed behind the wall plane, framed by bars
    that stand out of it, glazed with glass that returns part of the pulses and shows an
    interior behind.  Stations stand on the street in front.
    """
    from pcrecon.geometry.meshes import box_mesh
    from pcrecon.synth.scene import scene_from_meshes

    rg = dict(STREET_FACADE_RANGES, **(ranges or {}))
    rng = np.random.default_rng(seed)
    u = lambda k: float(rng.uniform(*rg[k]))  # noqa: E731
    W = u("width")
    n_st = int(rng.integers(rg["storeys"][0], rg["storeys"][1] + 1))
    hs = u("storey")
    H = n_st * hs + rng.uniform(0.4, 1.2)
    st = {k: u(k) for k in ("recess", "frame_width", "frame_protrusion", "transmittance",
                            "distance", "spacing", "noise", "interior")}
    holes = []
    for s in range(n_st):
        k = int(rng.integers(2, 6))
        bay = W / k
        ow = rng.uniform(0.35, 0.75) * bay
        for j in range(k):
            xc = (j + 0.5) * bay
            if s == 0:
                kind, z0, z1 = "door", 0.0, rng.uniform(2.2, min(3.0, hs - 0.3))
            else:
                kind = "window"
                z0 = s * hs + rng.uniform(0.7, 1.0)
                z1 = min(z0 + rng.uniform(1.0, 1.9), (s + 1) * hs - 0.25)
            holes.append((kind, xc - ow / 2, xc + ow / 2, z0, z1))
    meshes = []
    fv, ft = _face_with_holes(0.0, W, 0.0, H, [h[1:] for h in holes])
    meshes.append(("wall_face", FACADE_KIND, fv, ft, (0.8, 0.75, 0.7)))
    ops = []
    for i, (kind, *h) in enumerate(holes):
        rec = st["recess"] * rng.uniform(0.7, 1.3)
        solid, glass = _opening_meshes(h, rec, st["frame_width"], st["frame_protrusion"], rng)
        meshes.append((f"{kind}_frame:{i}", kind, *solid, (0.3, 0.3, 0.3)))
        meshes.append((f"{kind}_glass:{i}", kind, *glass, (0.5, 0.6, 0.7), 0.3,
                       st["transmittance"]))
        ops.append({"kind": kind, "x0": h[0], "x1": h[1], "z0": h[2], "z1": h[3], "recess": rec})
    back = st["interior"]
    meshes.append(("interior", "interior", *box_mesh([0.0, 0.35 + back, 0.0], [W, 0.6 + back, H]),
                   (0.6, 0.5, 0.4)))
    meshes.append(("interior_floors", "interior",
                   *_floors(W, back, n_st, hs), (0.5, 0.5, 0.5)))
    g = np.array([[-8, -30, 0.0], [W + 8, -30, 0.0], [W + 8, 0.0, 0.0], [-8, 0.0, 0.0]])
    meshes.append(("ground", "ground", g, np.array([[0, 1, 2], [0, 2, 3]]), (0.3, 0.3, 0.3)))
    D = st["distance"]
    n_sta = int(rng.integers(1, 4))
    stations = np.array([[W * (j + 0.5) / n_sta + rng.uniform(-1, 1), -D, rng.uniform(1.5, 1.9)]
                         for j in range(n_sta)])
    scene = scene_from_meshes(meshes, stations, rotation=float(rng.uniform(0, 2 * np.pi)),
                              name=f"street_facade_{seed}",
                              # a full-sphere scan finer than 0.15 deg costs minutes
                              default_step_deg=max(0.15, float(np.degrees(st["spacing"] / D))))
    return StreetFacade(scene, tuple(ops), st)


def _floors(W, back, n_st, hs):
    """Interior slabs of every storey behind the facade (seen through the glass)."""
    from pcrecon.geometry.meshes import box_mesh, merge_meshes

    return merge_meshes([box_mesh([0.0, 0.35, s * hs - 0.2], [W, 0.35 + back, s * hs])
                         for s in range(1, n_st + 1)])


def scan_street_facade(fac: StreetFacade, seed: int = 0) -> PointCloud:
    """Scan a street facade; attributes ``object_id``, ``gt_facade`` (1 wall face) and
    ``label`` as the NUIST data has it (0 wall, 1 window, 2 door, 3 anything else)."""
    from pcrecon.synth.scanner import ScannerSettings, simulate

    s = fac.settings
    cloud = simulate(fac.scene, settings=ScannerSettings(max_range=40.0, noise_a=s["noise"],
                                                         noise_b=0.0, mixed_pixel_prob=0.2,
                                                         elevation_min_deg=-30.0),
                     seed=seed)
    # cropped to the facade as a street-facade data set is: the wall, what is seen in
    # its openings, and the metre of street in front of it
    q = fac.scene.to_scene(cloud.xyz)
    W = max(o["x1"] for o in fac.openings) + 0.5
    cloud = cloud.subset(np.flatnonzero((q[:, 1] > -1.0) & (q[:, 0] > -0.5) & (q[:, 0] < W + 0.5)))
    kinds = fac.scene.kinds()[np.asarray(cloud.attributes["object_id"])]
    label = np.select([kinds == FACADE_KIND, kinds == "window", kinds == "door"], [0, 1, 2], 3)
    return cloud.with_attributes(gt_facade=(label == 0).astype(np.uint8),
                                 label=label.astype(np.uint8))
