"""What fills and surrounds a Manhattan room, drawn at random: furniture, rooms behind doors.

:func:`random_clutter` places desks, cabinets and partitions on the floor, clear of the
openings and stations (and, if asked, of the sight lines between them);
:func:`rooms_behind_doors` puts neighbour rooms behind the open doors.  Room frame.
"""

from __future__ import annotations

import numpy as np

from pcrecon.synth.scenes_spec import ClutterSpec, ManhattanSpec, _opening_box, _opening_centre


# ------------------------------------------------------------------ clutter
class _Placer:
    """Random, non-overlapping furniture placement on the floor of the interior."""

    def __init__(self, spec_boxes, openings, stations, rng, keep_views: bool = False):
        self.tmp = ManhattanSpec(spec_boxes, openings)
        self.rng = rng
        self.taken: list[tuple[np.ndarray, np.ndarray]] = []
        if keep_views:
            # squares along every station-to-opening sight line that stays inside the room
            for o in openings:
                c = _opening_centre(o)
                c[o.axis] += self.tmp.inward_sign(o) * 0.05
                for st in np.asarray(stations, float).reshape(-1, 3):
                    f = np.linspace(0.0, 1.0, max(int(np.linalg.norm(c[:2] - st[:2]) / 0.25), 2))
                    line = st[None, :2] + f[:, None] * (c[:2] - st[:2])[None, :]
                    pts = np.column_stack([line, np.full(len(line), st[2])])
                    if self.tmp.inside(pts).all():
                        self.taken += [(q - 0.45, q + 0.45) for q in line]
        for o in openings:  # keep the space in front of every opening free
            s = self.tmp.inward_sign(o)
            lo, hi = _opening_box(o, s, 0.0, 1.2)
            lo[1 - o.axis] -= 0.3
            hi[1 - o.axis] += 0.3
            self.taken.append((lo[:2], hi[:2]))
        for st in np.asarray(stations, float).reshape(-1, 3):
            self.taken.append((st[:2] - 0.7, st[:2] + 0.7))
        self.out: list[ClutterSpec] = []

    def fits(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        """Footprint [lo, hi] (3,) on one constant floor, under the ceiling by >= 0.3 m, free."""
        xs = np.linspace(lo[0], hi[0], 4)
        ys = np.linspace(lo[1], hi[1], 4)
        g = np.array([[x, y] for x in xs for y in ys])
        base = np.column_stack([g, np.full(len(g), lo[2] + 0.05)])
        below = np.column_stack([g, np.full(len(g), lo[2] - 0.01)])
        top = np.column_stack([g, np.full(len(g), hi[2] + 0.3)])
        if not (self.tmp.inside(base, eps=-0.02).all() and not self.tmp.inside(below).any()
                and self.tmp.inside(top).all()):
            return False
        return all(np.any(hi[:2] + 0.05 < a) or np.any(lo[:2] - 0.05 > b) for a, b in self.taken)

    def add(self, kind, boxes, rgb) -> bool:
        bx = np.asarray(boxes, float)
        lo, hi = bx[:, 0].min(axis=0), bx[:, 1].max(axis=0)
        if not self.fits(lo, hi):
            return False
        self.taken.append((lo[:2], hi[:2]))
        self.out.append(ClutterSpec(kind, tuple((tuple(a), tuple(b)) for a, b in bx), rgb))
        return True

    def _spot(self, box, w, d):
        lo, hi = np.asarray(box[0]), np.asarray(box[1])
        if hi[0] - lo[0] < w + 0.1 or hi[1] - lo[1] < d + 0.1:
            return None
        x = self.rng.uniform(lo[0] + 0.05, hi[0] - w - 0.05)
        y = self.rng.uniform(lo[1] + 0.05, hi[1] - d - 0.05)
        return np.array([x, y, lo[2]])

    def _box(self):
        bx = self.tmp.box_array()
        area = np.prod(bx[:, 1, :2] - bx[:, 0, :2], axis=1)
        return bx[self.rng.choice(len(bx), p=area / area.sum())]

    def desk(self, tries=40):
        for _ in range(tries):
            w, d = (1.4, 0.7) if self.rng.random() < 0.5 else (0.7, 1.4)
            p = self._spot(self._box(), w, d)
            if p is None:
                continue
            h = 0.74
            top = (p + [0, 0, h - 0.03], p + [w, d, h])
            if w > d:
                sides = [(p, p + [0.03, d, h - 0.03]), (p + [w - 0.03, 0, 0], p + [w, d, h - 0.03]),
                         (p + [0.03, d - 0.03, 0.3], p + [w - 0.03, d, h - 0.03])]
            else:
                sides = [(p, p + [w, 0.03, h - 0.03]), (p + [0, d - 0.03, 0], p + [w, d, h - 0.03]),
                         (p + [w - 0.03, 0.03, 0.3], p + [w, d - 0.03, h - 0.03])]
            if self.add("desk", [top] + sides, (0.62, 0.50, 0.36)):
                return True
        return False

    def cabinet(self, tries=60):
        """A tall cabinet 2 cm off a wall (it occludes the wall behind it)."""
        for _ in range(tries):
            b = self._box()
            lo, hi = np.asarray(b[0]), np.asarray(b[1])
            w, d, h = self.rng.uniform(0.8, 1.4), 0.45, self.rng.uniform(1.6, 2.1)
            side = self.rng.integers(4)
            ax = side // 2
            u = 1 - ax
            if hi[u] - lo[u] < w + 0.2:
                continue
            u0 = self.rng.uniform(lo[u] + 0.1, hi[u] - w - 0.1)
            a0 = lo[ax] + 0.02 if side % 2 == 0 else hi[ax] - 0.02 - d
            c_lo = np.zeros(3)
            c_hi = np.zeros(3)
            c_lo[ax], c_hi[ax] = a0, a0 + d
            c_lo[u], c_hi[u] = u0, u0 + w
            c_lo[2], c_hi[2] = lo[2], lo[2] + h
            # the face behind it must be a real wall
            behind = c_lo.copy()
            behind[ax] = (lo[ax] - 0.05) if side % 2 == 0 else (hi[ax] + 0.05)
            behind[u] = u0 + w / 2
            behind[2] = lo[2] + 1.0
            if self.tmp.inside(behind):
                continue
            if self.add("cabinet", [(c_lo, c_hi)], (0.45, 0.47, 0.52)):
                return True
        return False

    def partition(self, tries=40):
        for _ in range(tries):
            length, h = self.rng.uniform(1.0, 1.8), self.rng.uniform(1.4, 1.75)
            w, d = (length, 0.05) if self.rng.random() < 0.5 else (0.05, length)
            p = self._spot(self._box(), w, d)
            if p is None:
                continue
            if self.add("partition", [(p, p + [w, d, h])], (0.35, 0.42, 0.55)):
                return True
        return False


def random_clutter(boxes, openings, stations, rng: np.random.Generator, *, desks: int = 3,
                   cabinets: int = 2, partitions: int = 1, keep_views: bool = False) -> tuple:
    """Furniture placed at random on the floor, clear of the openings and the stations.

    ``keep_views=True`` also keeps clear the straight sight lines (0.9 m wide) from every
    station to every opening it faces inside the room.  Returns a tuple of
    :class:`ClutterSpec` (fewer than asked when the room is full).
    """
    pl = _Placer(tuple(boxes), tuple(openings), stations, rng, keep_views)
    for _ in range(cabinets):
        pl.cabinet()
    for _ in range(desks):
        pl.desk()
    for _ in range(partitions):
        pl.partition()
    return tuple(pl.out)


def rooms_behind_doors(boxes, openings, *, depth: float = 3.5, width: float = 3.2, height: float = 2.7,
                       wall_thickness: float = 0.2, slab_thickness: float = 0.25) -> tuple:
    """Neighbour-room boxes behind every open door (skipping those that would collide).

    Each room is ``width`` wide (centred on its door), ``depth`` deep, ``height`` high,
    on the door's floor, starting at the outer face of the wall.
    """
    spec = ManhattanSpec(tuple(boxes), tuple(openings), (), wall_thickness, slab_thickness)
    grow = np.array([wall_thickness, wall_thickness, slab_thickness])
    taken = [(np.asarray(lo) - grow, np.asarray(hi) + grow) for lo, hi in spec.boxes]
    out = []
    for o in spec.openings:
        if o.kind != "door" or o.closed:
            continue
        sign = spec.inward_sign(o)
        lo, hi = np.zeros(3), np.zeros(3)
        a, u = o.axis, 1 - o.axis
        ends = sorted([o.coord - sign * wall_thickness, o.coord - sign * (wall_thickness + depth)])
        lo[a], hi[a] = ends
        mid = 0.5 * (o.u0 + o.u1)
        lo[u], hi[u] = mid - width / 2, mid + width / 2
        lo[2], hi[2] = o.z0, o.z0 + height
        if any(np.all(lo < th - 1e-9) and np.all(hi > tl + 1e-9) for tl, th in taken):
            continue
        taken.append((lo - grow, hi + grow))
        out.append((tuple(lo), tuple(hi)))
    return tuple(out)
