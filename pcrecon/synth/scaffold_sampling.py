"""Stage 1 of :func:`pcrecon.synth.scaffold.make_scaffold_scene`: the scene's surfaces sampled.

:class:`_Sampler` collects labelled surface samples with their normals (rectangles, boxes,
cylinders) and the solid meshes a laser scan is occluded by; the wall with its windows and
the ground, the tubes, the decks and toeboards, the ladder and the ground clutter are
sampled into it, in the order of their element ids (local facade frame: u along the wall,
v out of it, z up).
"""

from __future__ import annotations

import numpy as np

from pcrecon.synth.scaffold_parts import PART_ID, TUBE_RADIUS, ToeboardGT, TubeGT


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
