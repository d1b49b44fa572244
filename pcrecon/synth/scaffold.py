"""Generated scaffolded facades with exact ground truth (seed 002 test scenes).

A building wall with windows is wrapped in a two-row system scaffold as in
seed 002 (inner row 0.3-0.6 m, outer row 1.1-1.4 m from the wall): standards,
ledgers (deck level and guard rails), transoms, diagonal braces, planks,
toeboards and a ladder, standing on uneven ground with some clutter.  Surfaces
are sampled like a photogrammetric cloud: 1-2 cm noise varying over the scene,
density varying by a factor of about four, surfaces facing away from the
cameras thinned out, and patches of missing coverage.

Every point carries its ground truth: ``gt_class`` (the four classes of seed
002: 0 scatter, 1 plane, 2 toeboard, 3 tube), ``gt_part`` (finer:
:data:`PARTS`) and ``gt_element`` (index into ``tubes`` or, offset by
``len(tubes)``, into ``toeboards``; -1 for points of no target element).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InvalidParameter

#: seed 002's point classes
CLASSES = ("scatter", "plane", "toeboard", "tube")
SCATTER, PLANE, TOEBOARD, TUBE = range(4)

#: finer ground-truth parts; value -> (name, class)
PARTS = {
    0: ("clutter", SCATTER),
    1: ("wall", PLANE),
    2: ("window", PLANE),
    3: ("ground", PLANE),
    4: ("plank", PLANE),
    5: ("toeboard", TOEBOARD),
    6: ("standard", TUBE),
    7: ("ledger", TUBE),
    8: ("transom", TUBE),
    9: ("brace", TUBE),
    10: ("ladder", SCATTER),
}
PART_ID = {name: k for k, (name, _) in PARTS.items()}

#: outside diameter 48.3 mm of EN 39 scaffold tubes
TUBE_RADIUS = 0.02415


@dataclass(frozen=True, eq=False)
class TubeGT:
    """One scaffold tube: axis from ``start`` to ``end`` (3,) metres, ``radius`` metres.

    ``role`` is standard / ledger / transom / brace; ``row`` inner / outer / between.
    """

    start: np.ndarray
    end: np.ndarray
    radius: float
    role: str
    row: str

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.asarray(self.end) - self.start))


@dataclass(frozen=True, eq=False)
class ToeboardGT:
    """A toeboard cuboid: ``centre`` (3,), ``axes`` (3, 3) rows = length, height, thickness
    unit directions, ``size`` (3,) metres along those axes."""

    centre: np.ndarray
    axes: np.ndarray
    size: np.ndarray
    row: str


@dataclass(frozen=True, eq=False)
class ScaffoldScene:
    """A generated scan with its ground truth (all coordinates local to ``cloud``).

    ``wall_origin`` (3,) is a point of the wall surface at ground level, ``wall_u``
    (3,) the horizontal facade direction and ``wall_normal`` (3,) the outward normal;
    ``rows`` = (inner, outer) distances from the wall, metres; ``noise`` the range
    of the noise std (isotropic for photogrammetry, along the ray for a laser scan).
    """

    cloud: PointCloud
    tubes: tuple
    toeboards: tuple
    wall_origin: np.ndarray
    wall_u: np.ndarray
    wall_normal: np.ndarray
    rows: tuple
    noise: tuple
    params: dict = field(default_factory=dict)
    #: (k, 3) laser scanner stations (cloud's local frame); empty for photogrammetry
    stations: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


# ---------------------------------------------------------------- sampling


class _Sampler:
    """Collects surface samples (local scene frame u, v, z) with normals and labels."""

    def __init__(self, rng: np.random.Generator, density: float) -> None:
        self.rng = rng
        self.density = density
        #: (vertices, triangles) of the solid elements (boxes, cylinders): what can hide
        #: something from a laser scanner (wall, ground and windows lie behind everything)
        self.meshes: list[tuple[np.ndarray, np.ndarray]] = []
        self.pts: list[np.ndarray] = []
        self.nrm: list[np.ndarray] = []
        self.part: list[np.ndarray] = []
        self.elem: list[np.ndarray] = []
        self.rgb: list[np.ndarray] = []

    def _add(self, p, n, part, elem, rgb):
        m = len(p)
        self.pts.append(p)
        self.nrm.append(n)
        self.part.append(np.full(m, part, np.uint8))
        self.elem.append(np.full(m, elem, np.int32))
        c = np.clip(np.asarray(rgb, float) + self.rng.normal(0, 0.04, (m, 3)), 0, 1)
        self.rgb.append(c.astype(np.float32))

    def rect(self, origin, e1, e2, part, elem=-1, rgb=(0.6, 0.6, 0.6), factor=1.0,
             keep=None, toward=None):
        """Parallelogram origin + s e1 + t e2, s, t in [0, 1]; normal e1 x e2, flipped to
        point along ``toward`` when given."""
        origin, e1, e2 = (np.asarray(a, float) for a in (origin, e1, e2))
        area = np.linalg.norm(np.cross(e1, e2))
        m = self.rng.poisson(area * self.density * factor)
        st = self.rng.random((m, 2))
        p = origin + st[:, :1] * e1 + st[:, 1:] * e2
        if keep is not None:
            p = p[keep(p)]
        n = np.cross(e1, e2)
        if toward is not None and np.dot(n, toward) < 0:
            n = -n
        n = np.broadcast_to(n / np.linalg.norm(n), p.shape).copy()
        self._add(p, n, part, elem, rgb)

    def box(self, centre, axes, size, part, elem=-1, rgb=(0.6, 0.6, 0.6), faces=range(6)):
        """Oriented box; ``axes`` rows are unit directions, ``size`` full extents."""
        c = np.asarray(centre, float)
        ax = np.asarray(axes, float)
        h = np.asarray(size, float) / 2
        corners = np.array([c + (np.array([i, j, k]) * h) @ ax
                            for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        self.meshes.append((corners, _BOX_TRIANGLES))
        for f in faces:
            k, s = divmod(f, 2)
            sgn = 1.0 if s == 0 else -1.0
            i, j = [a for a in range(3) if a != k]
            e1, e2 = 2 * h[i] * ax[i], 2 * h[j] * ax[j]
            o = c + sgn * h[k] * ax[k] - h[i] * ax[i] - h[j] * ax[j]
            if np.dot(np.cross(e1, e2), sgn * ax[k]) < 0:
                o, e1 = o + e1, -e1
            self.rect(o, e1, e2, part, elem, rgb)

    def cylinder(self, a, b, r, part, elem=-1, rgb=(0.75, 0.75, 0.78)):
        a, b = np.asarray(a, float), np.asarray(b, float)
        d = b - a
        length = np.linalg.norm(d)
        d = d / length
        helper = np.array([0, 0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0, 0])
        e1 = np.cross(d, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        m = self.rng.poisson(2 * np.pi * r * length * self.density)
        t = self.rng.random(m) * length
        phi = self.rng.random(m) * 2 * np.pi
        n = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
        p = a + t[:, None] * d + r * n
        self._add(p, n, part, elem, rgb)
        ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        ring = r * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
        self.meshes.append((np.vstack([a + ring, b + ring]), _PRISM_TRIANGLES))

    def arrays(self):
        return (np.concatenate(self.pts), np.concatenate(self.nrm), np.concatenate(self.part),
                np.concatenate(self.elem), np.concatenate(self.rgb))


def _prism_triangles(k: int) -> np.ndarray:
    """Side triangles of a k-gon prism whose vertices are two rings of k."""
    i = np.arange(k)
    j = (i + 1) % k
    return np.vstack([np.column_stack([i, j, k + j]), np.column_stack([i, k + j, k + i])])


#: triangles of a box whose 8 corners are ordered by (i, j, k) in {-1, 1}^3 (k fastest)
_BOX_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                           [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
_PRISM_TRIANGLES = _prism_triangles(24)


def _smooth_field(rng: np.random.Generator, k: int = 4):
    """A smooth random function of (u, z) in [0, 1] (sum of a few sinusoids)."""
    freq = rng.uniform(0.15, 0.6, (k, 2))
    phase = rng.uniform(0, 2 * np.pi, k)

    def f(u, z):
        s = sum(np.sin(freq[i, 0] * u + freq[i, 1] * z + phase[i]) for i in range(k))
        return 0.5 + 0.5 * s / k

    return f


def _ground_relief(p: np.ndarray, part: np.ndarray) -> None:
    """Gently uneven ground, applied after sampling (so elements stand on z = 0), in place."""
    g = part == PART_ID["ground"]
    p[g, 2] += 0.03 * np.sin(1.3 * p[g, 0]) * np.cos(0.9 * p[g, 1])


def _photogrammetry(rng, p, n, part, elem, rgb, length, wall_h, bays, occlusion, noise):
    """Photogrammetric acquisition: view-dependent thinning, density field, holes,
    isotropic noise varying smoothly over the scene."""
    # two groups of cameras in front of the facade: on the ground looking slightly up
    # and on a crane looking down; a surface is seen as well as its best view allows
    views = np.array([[0.0, 1.0, -0.25], [0.0, 1.0, 0.8]])
    views /= np.linalg.norm(views, axis=1, keepdims=True)
    facing = np.clip((n @ views.T).max(axis=1), 0, 1)
    keep_p = 0.12 + 0.88 * np.sqrt(facing)
    dens = _smooth_field(rng)
    keep_p *= 0.3 + 0.7 * dens(p[:, 0], p[:, 2])
    if occlusion:
        # patches of missing coverage on the facade, everything behind them thinned
        for _ in range(int(rng.integers(2, 2 + bays))):
            c = np.array([rng.uniform(0, length), rng.uniform(0.5, wall_h - 0.5)])
            rad = rng.uniform(0.25, 0.6)
            inside = (p[:, 0] - c[0]) ** 2 + (p[:, 2] - c[1]) ** 2 < rad ** 2
            keep_p[inside] *= 0.25
    keep = rng.random(len(p)) < keep_p
    p, part, elem, rgb = p[keep], part[keep], elem[keep], rgb[keep]
    _ground_relief(p, part)
    sig_field = _smooth_field(rng)
    sigma = noise[0] + (noise[1] - noise[0]) * sig_field(p[:, 0] + 3.1, p[:, 2] - 1.7)
    p = p + rng.normal(size=p.shape) * sigma[:, None]
    return p, part, elem, rgb


#: laser scan densities are given at this range (points per m2 at normal incidence)
REFERENCE_RANGE = 25.0
#: a surface sample is kept with probability cos(incidence) (R_ref / range)^2 / this;
#: it bounds (R_ref / range)^2 for stations at least 18.5 m from the scaffold
_OVERSAMPLE = 1.9


def _stations(rng, stations, n, distance, length) -> np.ndarray:
    """Scanner stations in the facade frame (u along, v out of the wall, z up)."""
    if stations is not None:
        st = np.asarray(stations, float).reshape(-1, 3)
        if len(st) == 0 or np.any(st[:, 1] < 3.0):
            raise InvalidParameter(f"stations must stand at least 3 m in front of the wall, got {st.tolist()}")
        return st
    n = int(n if n is not None else rng.integers(1, 4))
    # spread along the facade (a street in front of it), tripod heights
    u = length * (np.arange(n) + rng.uniform(0.2, 0.8, n)) / n + rng.uniform(-0.15, 0.15) * length
    return np.column_stack([u, rng.uniform(*distance, n), rng.uniform(1.2, 2.0, n)])


def _laser_scan(rng, p, n, part, elem, rgb, meshes, st, thin, noise, angular_noise, mixed_pixels):
    """Terrestrial laser scan of surface samples from stations ``st``.

    Each sample is taken by one station (drawn uniformly); it is seen only when its
    surface faces that station (a tube shows its near half), with probability
    ``thin`` k cos(incidence) (R_ref / range)^2 (a scanner's fixed angular step; k
    stations share the samples, ``thin`` = wanted / sampled density), and when no
    solid element (``meshes``) lies on the ray before it.  The range gets Gaussian
    noise along the ray (std varying smoothly between ``noise``), the angles a small
    ``angular_noise`` (metres, across the ray); at grazing incidence on tubes and
    toeboards a fraction ``mixed_pixels`` of the pulses straddle the edge and return a
    point behind it (labelled clutter).
    """
    import open3d as o3d

    from pcrecon.geometry.meshes import merge_meshes

    k = rng.integers(0, len(st), len(p))
    ray = p - st[k]
    dist = np.linalg.norm(ray, axis=1)
    d = ray / dist[:, None]
    cosi = -np.einsum("ij,ij->i", n, d)
    prob = np.clip(cosi, 0, 1) * (REFERENCE_RANGE / dist) ** 2 * thin * len(st)
    keep = rng.random(len(p)) < prob
    V, F = merge_meshes(meshes)
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    idx = np.flatnonzero(keep)
    rays = np.hstack([st[k[idx]], d[idx]]).astype(np.float32)
    t_hit = rc.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    keep[idx[t_hit < dist[idx] - 0.005]] = False  # something solid in front of it
    p, d, dist, cosi = p[keep], d[keep], dist[keep], cosi[keep]
    part, elem, rgb = part[keep].copy(), elem[keep].copy(), rgb[keep]
    _ground_relief(p, part)
    field_ = _smooth_field(rng)
    sigma = noise[0] + (noise[1] - noise[0]) * field_(p[:, 0] + 3.1, p[:, 2] - 1.7)
    rng_err = rng.normal(size=len(p)) * sigma
    mixed = (np.isin(part, [PART_ID[x] for x in ("standard", "ledger", "transom", "brace", "toeboard")])
             & (cosi < 0.25) & (rng.random(len(p)) < mixed_pixels))
    rng_err[mixed] += rng.uniform(0.03, 0.5, int(mixed.sum()))
    part[mixed], elem[mixed] = PART_ID["clutter"], -1
    lat = rng.normal(size=p.shape) * angular_noise
    lat -= np.einsum("ij,ij->i", lat, d)[:, None] * d
    return p + rng_err[:, None] * d + lat, part, elem, rgb


def _sample_wall(S: _Sampler, length: float, wall_h: float) -> None:
    """The wall with its windows (recessed glass + reveals) and the ground in front of it."""
    win_w, win_h, sill, depth = 1.2, 1.4, 0.9, 0.2
    storey = 3.0
    windows = []
    for ks in range(int(wall_h // storey)):
        nwin = int((length - 1.0) // 2.5)
        for kw in range(nwin):
            cu = 0.5 + (length - 1.0) * (kw + 0.5) / nwin
            z0 = ks * storey + sill
            if z0 + win_h < wall_h - 0.3:
                windows.append((cu - win_w / 2, cu + win_w / 2, z0, z0 + win_h))
    win = np.array(windows) if windows else np.zeros((0, 4))

    def not_window(p):
        inside = np.zeros(len(p), bool)
        for a0, a1, z0, z1 in win:
            inside |= (p[:, 0] > a0) & (p[:, 0] < a1) & (p[:, 2] > z0) & (p[:, 2] < z1)
        return ~inside

    S.rect([0, 0, 0], [length, 0, 0], [0, 0, wall_h], PART_ID["wall"], rgb=(0.78, 0.72, 0.62),
           keep=not_window, toward=[0, 1, 0])
    for a0, a1, z0, z1 in win:
        S.rect([a0, -depth, z0], [a1 - a0, 0, 0], [0, 0, z1 - z0], PART_ID["window"],
               rgb=(0.3, 0.35, 0.4), factor=0.3, toward=[0, 1, 0])
        S.rect([a0, 0, z0], [a1 - a0, 0, 0], [0, -depth, 0], PART_ID["window"], rgb=(0.7, 0.7, 0.7),
               toward=[0, 0, 1])
        S.rect([a0, -depth, z1], [a1 - a0, 0, 0], [0, depth, 0], PART_ID["window"], rgb=(0.7, 0.7, 0.7),
               toward=[0, 0, -1])
        S.rect([a0, -depth, z0], [0, depth, 0], [0, 0, z1 - z0], PART_ID["window"], rgb=(0.7, 0.7, 0.7),
               toward=[1, 0, 0])
        S.rect([a1, 0, z0], [0, -depth, 0], [0, 0, z1 - z0], PART_ID["window"], rgb=(0.7, 0.7, 0.7),
               toward=[-1, 0, 0])

    # ---- ground (gently uneven) in front of the facade
    S.rect([-0.5, 0, 0], [length + 1.0, 0, 0], [0, 4.5, 0], PART_ID["ground"], rgb=(0.35, 0.32, 0.28),
           factor=0.5, toward=[0, 0, 1])


def _sample_tubes(S: _Sampler, us: np.ndarray, decks: np.ndarray, d_in: float, d_out: float,
                  top: float, transoms: str = "hung", overhang: tuple = (0.0, 0.0)) -> list[TubeGT]:
    """Standards, ledgers, guard rails, transoms and braces, in the order of their element ids.

    ``transoms``: "hung" (a system scaffold's, 6 cm under the ledger axis between the
    rows) or "on_ledgers" (tube and coupler: resting on the ledgers, axis two radii above
    theirs, running ``overhang`` = (inside, outside) metres past the rows)."""
    bays, lifts = len(us) - 1, len(decks)
    rows = {"inner": d_in, "outer": d_out}
    tubes: list[TubeGT] = []

    def tube(a, c, role, row):
        tubes.append(TubeGT(np.array(a, float), np.array(c, float), TUBE_RADIUS, role, row))
        S.cylinder(a, c, TUBE_RADIUS, PART_ID[role if role != "guardrail" else "ledger"], len(tubes) - 1)

    for row, v in rows.items():
        for u in us:
            tube([u, v, 0.05], [u, v, top], "standard", row)
    for z in decks:
        for k in range(bays):
            tube([us[k], d_in, z], [us[k + 1], d_in, z], "ledger", "inner")
            for dz in (0.0, 0.5, 1.0):
                tube([us[k], d_out, z + dz], [us[k + 1], d_out, z + dz], "ledger", "outer")
        for u in us:
            if transoms == "on_ledgers":
                zt = z + 2 * TUBE_RADIUS
                tube([u, d_in - overhang[0], zt], [u, d_out + overhang[1], zt], "transom", "between")
            else:
                tube([u, d_in, z - 0.06], [u, d_out, z - 0.06], "transom", "between")
    # a low ledger above the base jacks
    for row, v in rows.items():
        for k in range(bays):
            tube([us[k], v, 0.3], [us[k + 1], v, 0.3], "ledger", row)
    # diagonal braces in the outer plane, just outside the standards
    brace_bays = sorted({0, bays - 1} | set(range(0, bays, 3)))
    vb = d_out + 0.065
    for k in brace_bays:
        zs = np.concatenate([[0.3], decks])
        for j in range(lifts):
            lo, hi = zs[j], zs[j + 1]
            a, c = ([us[k], vb, lo], [us[k + 1], vb, hi]) if (j + k) % 2 == 0 else \
                ([us[k + 1], vb, lo], [us[k], vb, hi])
            tube(a, c, "brace", "outer")
    return tubes


def _sample_decks(S: _Sampler, us: np.ndarray, decks: np.ndarray, d_in: float, d_out: float,
                  n_tubes: int, transoms: str = "hung") -> list[ToeboardGT]:
    """Planks (deck top 7 cm above the ledger axis; on transoms resting on the ledgers, 4 cm
    above their top) and toeboards (element ids after the tubes)."""
    t_board, h_board = 0.03, 0.15
    boards: list[ToeboardGT] = []
    for z in decks:
        ztop = z + (3 * TUBE_RADIUS + 0.04 if transoms == "on_ledgers" else 0.07)
        for k in range(len(us) - 1):
            a0, a1 = us[k] + 0.04, us[k + 1] - 0.04
            # planks: 4 cm thick, top and edges visible (underside thinned by visibility)
            S.box([(a0 + a1) / 2, (d_in + d_out) / 2, ztop - 0.02], np.eye(3),
                  [a1 - a0, d_out - d_in - 0.06, 0.04], PART_ID["plank"], rgb=(0.55, 0.42, 0.25))
            for row, v in (("outer", d_out - 0.045), ("inner", d_in + 0.045)):
                if row == "inner" and d_in < 0.45:
                    continue  # inner toeboard only where the gap to the wall is wide
                c = np.array([(a0 + a1) / 2, v, ztop + h_board / 2])
                ax = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
                size = np.array([a1 - a0, h_board, t_board])
                boards.append(ToeboardGT(c, ax, size, row))
                S.box(c, ax, size, PART_ID["toeboard"], n_tubes + len(boards) - 1,
                      rgb=(0.85, 0.6, 0.15))
    return boards


def _sample_ladder(S: _Sampler, us: np.ndarray, decks: np.ndarray, d_in: float, d_out: float) -> None:
    """A ladder in the last bay from the ground to the first deck (rails + rungs), not a target."""
    vl = (d_in + d_out) / 2
    ua, ub = us[-1] - 0.3, us[-1] - 0.3 - 1.2
    za, zb = 0.0, decks[0] + 0.07
    d = np.array([ub - ua, 0, zb - za])
    L = np.linalg.norm(d)
    d /= L
    for dv in (-0.2, 0.2):
        c = np.array([(ua + ub) / 2, vl + dv, (za + zb) / 2])
        ax = np.array([d, [0, 1.0, 0], np.cross(d, [0, 1.0, 0])])
        S.box(c, ax, [L, 0.025, 0.065], PART_ID["ladder"], rgb=(0.8, 0.8, 0.82))
    for t in np.arange(0.25, L - 0.1, 0.28):
        p = np.array([ua, vl, za]) + t * d
        S.cylinder(p - [0, 0.2, 0], p + [0, 0.2, 0], 0.015, PART_ID["ladder"])


def _sample_clutter(S: _Sampler, rng: np.random.Generator, length: float, density: float) -> None:
    """A few boxes and irregular heaps on the ground away from the scaffold."""
    for _ in range(int(rng.integers(2, 5))):
        c = np.array([rng.uniform(0, length), rng.uniform(2.2, 4.0), 0])
        sz = rng.uniform([0.3, 0.3, 0.2], [1.2, 0.8, 1.0])
        c[2] = sz[2] / 2
        ang = rng.uniform(0, np.pi)
        ax = np.array([[np.cos(ang), np.sin(ang), 0], [-np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
        S.box(c, ax, sz, PART_ID["clutter"], rgb=(0.3, 0.5, 0.3), faces=range(5))  # no bottom face
    for _ in range(int(rng.integers(1, 4))):
        c = np.array([rng.uniform(0, length), rng.uniform(2.0, 4.2), 0.3])
        m = int(density * rng.uniform(0.5, 1.5))
        p = c + rng.normal(0, [0.35, 0.3, 0.25], (m, 3))
        p[:, 2] = np.abs(p[:, 2])
        n = rng.normal(size=(m, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        S._add(p, n, PART_ID["clutter"], -1, (0.2, 0.45, 0.15))


def _add_outliers(rng, p, part, elem, rgb, length: float, wall_h: float):
    """A few gross outliers (mismatched pixels, dust), one per 500 points."""
    m_out = max(1, len(p) // 500)
    out = np.column_stack([rng.uniform(-0.5, length + 0.5, m_out), rng.uniform(-1, 4.5, m_out),
                           rng.uniform(0, wall_h, m_out)])
    p = np.vstack([p, out])
    part = np.concatenate([part, np.full(m_out, PART_ID["clutter"], np.uint8)])
    elem = np.concatenate([elem, np.full(m_out, -1, np.int32)])
    rgb = np.vstack([rgb, rng.random((m_out, 3)).astype(np.float32)])
    return p, part, elem, rgb


def _place_scene(rng, p, part, elem, rgb, tubes, boards, st_local, yaw: float, origin, *,
                 seed, rows, noise, params) -> ScaffoldScene:
    """Shuffle the points (files are not ordered by element) and place the facade frame in the world."""
    cu, su = np.cos(yaw), np.sin(yaw)
    R = np.array([[cu, -su, 0], [su, cu, 0], [0, 0, 1.0]])  # columns: u, v, z in world
    o = np.asarray(origin, float)

    def world(q):
        return np.asarray(q) @ R.T + o

    order = rng.permutation(len(p))  # files are not ordered by element
    p, part, elem, rgb = p[order], part[order], elem[order], rgb[order]
    cls = np.array([PARTS[k][1] for k in range(len(PARTS))], np.uint8)[part]
    cloud = PointCloud.from_global(
        world(p),
        {"rgb": rgb, "gt_class": cls, "gt_part": part, "gt_element": elem},
        source=f"synthetic scaffold seed={seed}",
    )
    off = cloud.offset

    def loc(q):
        return world(q) - off

    tubes_w = tuple(TubeGT(loc(t.start), loc(t.end), t.radius, t.role, t.row) for t in tubes)
    boards_w = tuple(ToeboardGT(loc(t.centre), t.axes @ R.T, t.size, t.row) for t in boards)
    return ScaffoldScene(
        cloud=cloud,
        tubes=tubes_w,
        toeboards=boards_w,
        wall_origin=loc([0, 0, 0]),
        wall_u=R[:, 0].copy(),
        wall_normal=R[:, 1].copy(),
        rows=rows,
        noise=tuple(noise),
        params=params,
        stations=loc(st_local) if len(st_local) else np.zeros((0, 3)),
    )


def _check_scene_args(bays, lifts, density, noise, transoms, bay_lengths, acquisition) -> None:
    """Refuse settings no scaffold can have (:class:`InvalidParameter`)."""
    if bays < 1 or lifts < 1:
        raise InvalidParameter(f"need at least one bay and one lift, got bays={bays}, lifts={lifts}")
    if density <= 0 or noise[0] < 0 or noise[1] < noise[0]:
        raise InvalidParameter(f"density must be > 0 and noise a (low, high) range, got {density}, {noise}")
    if transoms not in ("hung", "on_ledgers"):
        raise InvalidParameter(f"transoms must be 'hung' or 'on_ledgers', got {transoms!r}")
    if bay_lengths is not None and (len(bay_lengths) != bays or min(bay_lengths) < 0.5):
        raise InvalidParameter(f"bay_lengths must be {bays} lengths of at least 0.5 m, got {bay_lengths}")
    if acquisition not in ("photogrammetry", "laser"):
        raise InvalidParameter(f"acquisition must be 'photogrammetry' or 'laser', got {acquisition!r}")


def make_scaffold_scene(
    seed: int = 0,
    bays: int = 3,
    lifts: int = 2,
    bay_length: float | None = None,
    lift_height: float = 2.0,
    density: float = 2500.0,
    noise: tuple = (0.01, 0.02),
    inner: float | None = None,
    outer: float | None = None,
    occlusion: bool = True,
    clutter: bool = True,
    ladder: bool = True,
    yaw: float | None = None,
    origin: tuple = (0.0, 0.0, 0.0),
    acquisition: str = "photogrammetry",
    stations=None,
    n_stations: int | None = None,
    station_distance: tuple = (20.0, 30.0),
    angular_noise: float = 0.002,
    mixed_pixels: float = 0.0,
    bay_lengths=None,
    transoms: str = "hung",
    transom_overhang: tuple = (0.0, 0.0),
) -> ScaffoldScene:
    """Generate a scaffolded facade.

    Parameters
    ----------
    seed : int
        Seed of every random choice; the same arguments give the same scene.
    bays, lifts : int
        Scaffold bays along the facade and storeys (decks) of the scaffold.
    bay_length : float or None
        Standard spacing, metres (default: one of 2.07, 2.57, 3.07 drawn).
    lift_height : float
        Height between decks, metres.
    density : float
        Points per square metre of surface facing the cameras at the densest.
    noise : (float, float)
        Range of the photogrammetric noise standard deviation, metres (varies
        smoothly over the scene).
    inner, outer : float or None
        Distance of the inner / outer scaffold row from the wall (default drawn in
        [0.3, 0.6] and [1.1, 1.4]).
    occlusion, clutter, ladder : bool
        Add missing-coverage patches, ground clutter, a ladder.
    yaw : float or None
        Facade direction in the xy plane, radians (default drawn).
    origin : (3,) float
        Global position of the facade's ground-level start (large values make a
        georeferenced cloud with an offset).
    acquisition : "photogrammetry" or "laser"
        Photogrammetric cloud (isotropic noise, thinned back faces, coverage holes) or
        a terrestrial laser scan (:func:`_laser_scan`): surfaces seen only from the
        stations' side, occlusion by the scaffold's own elements, ``noise`` along the
        ray, ``density`` points per m2 at normal incidence at 25 m per station.
    stations : (k, 3) float or None
        Laser stations in the facade frame (u along the facade from its start, v out
        of the wall, z up), metres; default ``n_stations`` (1-3 drawn) stations
        ``station_distance`` metres in front of the wall, spread along it.
    angular_noise : float
        Laser noise across the ray, metres (beam width, angular accuracy).
    mixed_pixels : float in [0, 1]
        Fraction of grazing laser pulses on tubes and toeboards that return a point behind.
    bay_lengths : sequence of ``bays`` floats or None
        Unequal bays (real scaffolds mix system lengths and shorten end bays), metres;
        default every bay ``bay_length``.
    transoms : "hung" or "on_ledgers"
        A system scaffold's transoms under the deck between the rows, or tube-and-coupler
        transoms resting on the ledgers (two radii higher, the deck on them) and running
        ``transom_overhang`` = (inside, outside) metres past the rows.
    """
    _check_scene_args(bays, lifts, density, noise, transoms, bay_lengths, acquisition)
    rng = np.random.default_rng(seed)
    b = float(bay_length or rng.choice([2.07, 2.57, 3.07]))
    d_in = float(inner if inner is not None else rng.uniform(0.3, 0.6))
    d_out = float(outer if outer is not None else rng.uniform(1.1, 1.4))
    if not 0.1 < d_in < d_out - 0.3:
        raise InvalidParameter(f"rows must satisfy 0.1 < inner < outer - 0.3, got {d_in}, {d_out}")
    yaw = float(rng.uniform(0, 2 * np.pi) if yaw is None else yaw)
    h = float(lift_height)
    margin = 0.8
    u0 = margin
    widths = np.full(bays, b) if bay_lengths is None else np.asarray(bay_lengths, float)
    length = 2 * margin + float(widths.sum())
    top = lifts * h + 1.0  # guard rail at the top deck
    wall_h = top + 1.5

    n_st = 1 if acquisition == "photogrammetry" else (
        len(np.asarray(stations).reshape(-1, 3)) if stations is not None else n_stations or 0)
    # a laser scene samples surfaces densely, then thins by range and incidence per station
    S = _Sampler(rng, density if acquisition == "photogrammetry" else density * _OVERSAMPLE * max(n_st, 3))
    _sample_wall(S, length, wall_h)
    us = u0 + np.concatenate([[0.0], np.cumsum(widths)])
    decks = h * np.arange(1, lifts + 1)
    tubes = _sample_tubes(S, us, decks, d_in, d_out, top, transoms, tuple(transom_overhang))
    boards = _sample_decks(S, us, decks, d_in, d_out, len(tubes), transoms)
    if ladder:
        _sample_ladder(S, us, decks, d_in, d_out)
    if clutter:
        _sample_clutter(S, rng, length, density)

    p, n, part, elem, rgb = S.arrays()
    if acquisition == "photogrammetry":
        p, part, elem, rgb = _photogrammetry(rng, p, n, part, elem, rgb, length, wall_h, bays,
                                             occlusion, noise)
        st_local = np.zeros((0, 3))
    else:
        st_local = _stations(rng, stations, n_st or None, station_distance, length)
        p, part, elem, rgb = _laser_scan(rng, p, n, part, elem, rgb, S.meshes, st_local,
                                         density / S.density, noise, angular_noise, mixed_pixels)
    p, part, elem, rgb = _add_outliers(rng, p, part, elem, rgb, length, wall_h)
    return _place_scene(rng, p, part, elem, rgb, tubes, boards, st_local, yaw, origin, seed=seed,
                        rows=(d_in, d_out), noise=noise,
                        params=dict(seed=seed, bays=bays, lifts=lifts, bay_length=b, lift_height=h,
                                    density=density, yaw=yaw, acquisition=acquisition,
                                    bay_lengths=[float(w) for w in widths], transoms=transoms))


#: seeds of the laser scenes the scaffold methods were tuned on (9000-9011 were held out
#: until session 11, whose tables showed them); the held-out ones (:data:`HELD_OUT_SEEDS`,
#: new in session 12) are only run for the final report
TUNING_SEEDS = tuple(range(3000, 3012)) + tuple(range(9000, 9012))
HELD_OUT_SEEDS = tuple(range(9031, 9036))


def random_laser_settings(seed: int, noise: float | None = None) -> dict:
    """Keyword arguments of :func:`make_scaffold_scene` for a laser-scanned scaffold
    with every setting drawn from a wide range (seeded): 2-5 bays of 1.6-3.1 m,
    1-4 lifts of 1.8-2.2 m, 1-3 stations 20-30 m away, 400-2500 points/m2 at 25 m
    (sparse: 2-5 cm spacing), range noise ``noise`` (default drawn in 0.5-1.5 cm),
    angular noise 1-3 mm, 0-15 % mixed pixels at grazing edges, random yaw and a
    georeferenced offset; half of the scaffolds with unequal bays (each 0.7-1.3 times the
    drawn length), half with tube-and-coupler transoms resting on the ledgers and running
    0-15 cm past the rows (drawn from a stream of their own: the other settings are
    those of earlier sessions)."""
    rng = np.random.default_rng([seed, 21])
    # the draws in the order of earlier sessions (same settings for the same seed)
    nb, lifts = int(rng.integers(2, 6)), int(rng.integers(1, 5))
    b, lift_h, density = float(rng.uniform(1.6, 3.1)), float(rng.uniform(1.8, 2.2)), float(rng.uniform(400, 2500))
    noise_r = (float(noise),) * 2 if noise is not None else tuple(sorted(rng.uniform(0.005, 0.015, 2)))
    n_st, ang, mixed = int(rng.integers(1, 4)), float(rng.uniform(0.001, 0.003)), float(rng.uniform(0, 0.15))
    origin = tuple(float(x) for x in rng.uniform([-5e5, -5e5, 0], [5e5, 5e5, 300]))
    extra = np.random.default_rng([seed, 22])
    transoms, over = "hung", (0.0, 0.0)
    if extra.random() < 0.5:
        transoms, over = "on_ledgers", tuple(float(x) for x in extra.uniform(0.0, 0.15, 2))
    uneven = extra.random() < 0.5
    scale = extra.uniform(0.7, 1.3, nb)
    return dict(seed=int(seed), bays=nb, lifts=lifts, bay_length=b, lift_height=lift_h, density=density,
                noise=noise_r, acquisition="laser", n_stations=n_st, angular_noise=ang, mixed_pixels=mixed,
                origin=origin, bay_lengths=[float(b * k) for k in scale] if uneven else None,
                transoms=transoms, transom_overhang=over)
