"""Doors and windows in the walls of a generated attic (issue 19): gable, knee-wall and door openings.

:func:`draw_openings` draws them for :func:`pcrecon.synth.attic.attic_scene` (``openings=True``),
from a random stream of its own (``(seed, 19)``), so the attic of a seed without openings is
unchanged.  In the scene's own frame (room ``[0, L] x [0, W]``, floor at 0, walls 0 / 1 along x at
y = 0 / W, walls 2 / 3 along y at x = 0 / L) the ceiling over the wall's interior face is
``h(y)`` (walls 2, 3: the gable) or a constant (walls 0, 1: the knee walls, or a lean-to's high wall):

* each gable wall gets a window, the first one with its head above the eaves (the knee height:
  in the gable triangle, under the ridge), or a door where the gable is high enough;
* a knee wall of at least :data:`ATTIC_OPENINGS` ``knee_window`` gets a low window;
* a lean-to's high wall gets a window.

Every opening keeps ``clear`` from the ceiling over it, from the wall's ends and from the others,
and is not put behind a clutter box (a survey's door is not blocked).  :func:`wall_pieces` cuts the
wall boxes around the holes (no leaf, no glass: the survey sees the hole and its reveals).
"""

from __future__ import annotations

import numpy as np

#: name -> (value, reason)
ATTIC_OPENINGS = {
    "clear": (0.12, "m; an opening's frame keeps this from the ceiling over it, the wall's ends and the others"),
    "knee_window": (1.0, "m; a knee wall lower than this gets no window (a 0.3 m window needs a sill and a lintel)"),
    "clutter_gap": (0.6, "m; no opening behind a clutter box nearer the wall than this (a survey's door is free)"),
}


def _fits(h, a0, a1, z1, c):
    # the ceiling over the span [a0, a1] of the wall clears the head z1 by c (h: along -> height)
    s = np.linspace(a0 - c, a1 + c, 25)
    return bool(np.all(h(s) >= z1 + c))


def _place(rng, h, length, taken, blocked, w, sill, height, c, tries=60):
    # an along-wall position for a (w x height) opening at ``sill``, or None
    for _ in range(tries):
        a0 = rng.uniform(c, length - w - c)
        a1 = a0 + w
        if not _fits(h, a0, a1, sill + height, c):
            continue
        if any(a0 < b1 + c and a1 > b0 - c for b0, b1 in taken + blocked):
            continue
        return a0
    return None


def ceiling_over(knee: float, W: float, p1: float, p2: float | None, collar: float | None):
    """The attic's ceiling height over the floor at y (vectorised): the slopes (pitches in radians,
    ``p2`` None for a lean-to) and a collar ceiling."""
    def h(y):
        z = knee + y * np.tan(p1)
        z = np.minimum(z, knee + (W - y) * np.tan(p2)) if p2 is not None else z
        return np.minimum(z, collar) if collar is not None else z

    return h


def draw_openings(seed: int, L: float, W: float, knee: float, h_of_y, k: int, clutter: list) -> list:
    """The openings of an attic (scene frame): dicts ``kind, wall, a0, a1, z0, z1, above_eaves``.

    ``h_of_y``: the ceiling height over the floor at y (vectorised); ``k``: slopes (1 lean-to, 2 gable);
    ``clutter``: (lo, hi) boxes on the floor.
    """
    rng = np.random.default_rng([int(seed), 19])
    c = ATTIC_OPENINGS["clear"][0]
    gap = ATTIC_OPENINGS["clutter_gap"][0]
    # (the ceiling over walls 0 and 1 is level along them: the knee, or a lean-to's high wall)
    top1 = float(h_of_y(np.array([W]))[0])
    walls = {2: (W, h_of_y), 3: (W, h_of_y), 0: (L, lambda a: np.full(np.shape(a), knee)),
             1: (L, lambda a: np.full(np.shape(a), top1))}

    def blocked(wall):
        out = []
        for lo, hi in clutter:
            near = {0: lo[1] < gap, 1: hi[1] > W - gap, 2: lo[0] < gap, 3: hi[0] > L - gap}[wall]
            if near:
                out.append((lo[0], hi[0]) if wall in (0, 1) else (lo[1], hi[1]))
        return out

    out = []
    for wall in (2, 3, 0, 1):
        length, h = walls[wall]
        taken: list = []
        plans = []
        if wall in (2, 3):
            if wall == 3 and rng.random() < 0.6:
                plans.append(("door", rng.uniform(0.8, 0.95), 0.0, rng.uniform(1.95, 2.1)))
            else:
                # the first gable window reaches above the eaves (its head in the gable triangle)
                ht = rng.uniform(0.7, 1.3)
                sill = rng.uniform(max(0.4, knee + 0.15 - ht), max(0.45, knee - 0.1)) if wall == 2 else rng.uniform(0.5, 1.0)
                plans.append(("window", rng.uniform(0.5, 1.2), sill, ht))
        elif (wall == 0 or k == 2) and knee >= ATTIC_OPENINGS["knee_window"][0] and rng.random() < 0.7:
            ht = rng.uniform(0.3, knee - 0.35 - c)
            plans.append(("window", rng.uniform(0.5, 1.0), rng.uniform(0.2, knee - c - ht), ht))
        elif wall == 1 and k == 1 and rng.random() < 0.7:
            ht = rng.uniform(0.7, 1.2)
            plans.append(("window", rng.uniform(0.6, 1.2), rng.uniform(0.6, 1.0), ht))
        for kind, w, sill, ht in plans:
            a0 = _place(rng, h, length, taken, blocked(wall), w, sill, ht, c)
            if a0 is None:
                continue
            taken.append((a0, a0 + w))
            out.append(dict(kind=kind, wall=wall, a0=float(a0), a1=float(a0 + w), z0=float(sill),
                            z1=float(sill + ht), above_eaves=bool(sill + ht > knee)))
    return out


def wall_pieces(lo, hi, along: int, holes: list) -> list:
    """The (lo, hi) boxes of the wall box ``lo..hi`` less the ``holes`` ((a0, a1, z0, z1), ``along``
    the axis the wall runs on): strips between the holes' sides, each less the holes it crosses."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    cuts = sorted({lo[along], hi[along], *[x for a0, a1, _, _ in holes for x in (a0, a1)]})
    out = []
    for s0, s1 in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (s0 + s1)
        zs = sorted((z0, z1) for a0, a1, z0, z1 in holes if a0 < mid < a1)
        z = lo[2]
        for z0, z1 in zs + [(hi[2], hi[2])]:
            if z0 > z:
                a, b = lo.copy(), hi.copy()
                a[along], b[along], a[2], b[2] = s0, s1, z, z0
                out.append((a, b))
            z = max(z, z1)
    return out
