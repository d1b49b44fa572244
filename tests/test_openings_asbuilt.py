"""Openings as they are built (issue 17): reveal depth of doors over a floor that runs on, jamb
edges half shadowed by an occluder, on constructed point sets with known answers (fast)."""

import numpy as np

from pcrecon.manhattan.openings.sides import refine_side
from pcrecon.manhattan.reveals import reveal_depth


def _door_in_wall(T=0.24, floor_beyond=True, walls_beyond=False, s=0.01, seed=0):
    """A wall y=0 (room at y > 0, normal +y), a door 0.9 x 2.0 m at x 1..1.9, jambs and lintel
    T deep (y from 0 to -T), the floor z=0 in front (the room) and, if ``floor_beyond``, running
    on behind the wall 1 m into the next room; ``walls_beyond``: the next room is a corridor as
    wide as the door, its walls flush with the jambs; points every ``s`` m plus 1 mm noise."""
    rng = np.random.default_rng(seed)
    pts = []
    g = np.arange(0, 1, s)
    # the wall face around the door
    X, Z = np.meshgrid(np.arange(0, 2.9, s), np.arange(0, 2.6, s))
    X, Z = X.ravel(), Z.ravel()
    out = ~((X > 1.0) & (X < 1.9) & (Z < 2.0))
    pts.append(np.c_[X[out], np.zeros(out.sum()), Z[out]])
    # jambs (x = 1.0 and 1.9) and lintel (z = 2.0), T deep
    D, Z = np.meshgrid(np.arange(0, T, s), np.arange(0, 2.0, s))
    for x in (1.0, 1.9):
        pts.append(np.c_[np.full(D.size, x), -D.ravel(), Z.ravel()])
    D, X = np.meshgrid(np.arange(0, T, s), np.arange(1.0, 1.9, s))
    pts.append(np.c_[X.ravel(), -D.ravel(), np.full(D.size, 2.0)])
    if walls_beyond:
        D, Z = np.meshgrid(np.arange(T, 1.0, s), np.arange(0, 2.0, s))
        for x in (1.0, 1.9):
            pts.append(np.c_[np.full(D.size, x), -D.ravel(), Z.ravel()])
    # the floor: in front of the wall and through the doorway
    X, Y = np.meshgrid(np.arange(0, 2.9, s), np.arange(-(1.0 if floor_beyond else T), 1.5, s))
    X, Y = X.ravel(), Y.ravel()
    keep = (Y >= 0) | ((X > 1.0) & (X < 1.9))
    pts.append(np.c_[X[keep], Y[keep], np.zeros(keep.sum())])
    del g
    P = np.vstack(pts)
    P += rng.normal(0, 0.001, P.shape)
    corners = np.array([[1.0, 0, 0], [1.9, 0, 0], [1.9, 0, 2.0], [1.0, 0, 2.0]])
    return P, corners


def _cols(P):
    return tuple(np.ascontiguousarray(P[:, k]) for k in range(3))


def test_a_doors_reveal_is_the_wall_thickness_though_the_floor_runs_on_through_it():
    # FZK-Haus: interior doors came out 0.80 m deep (MAX_DEPTH) in 0.24 m walls: the floor
    # of the next room, seen through the door, continues the threshold's run
    for T in (0.12, 0.24, 0.4):
        for beyond in (False, True):  # (and a corridor beyond, its walls flush with the jambs)
            P, c = _door_in_wall(T, walls_beyond=beyond)
            d = reveal_depth(_cols(P), c, np.array([0.0, 1.0, 0.0]))
            assert d is not None and abs(d - T) <= 0.02, (T, beyond, d)


def test_a_window_reveal_keeps_its_sill():
    # the floor test leaves a sill out only when its plane crosses the wall: a window whose
    # jambs were not seen (sill and lintel only) still gets its depth
    T, s = 0.3, 0.01
    rng = np.random.default_rng(1)
    D, X = np.meshgrid(np.arange(0, T, s), np.arange(1.0, 2.0, s))
    sill = np.c_[X.ravel(), -D.ravel(), np.full(D.size, 0.9)]
    lintel = np.c_[X.ravel(), -D.ravel(), np.full(D.size, 2.1)]
    X, Z = np.meshgrid(np.arange(0, 3, s), np.arange(0, 2.6, s))
    X, Z = X.ravel(), Z.ravel()
    out = ~((X > 1.0) & (X < 2.0) & (Z > 0.9) & (Z < 2.1))
    wall = np.c_[X[out], np.zeros(out.sum()), Z[out]]
    P = np.vstack([wall, sill, lintel]) + rng.normal(0, 0.001, (len(wall) + 2 * len(sill), 3))
    c = np.array([[1.0, 0, 0.9], [2.0, 0, 0.9], [2.0, 0, 2.1], [1.0, 0, 2.1]])
    d = reveal_depth(_cols(P), c, np.array([0.0, 1.0, 0.0]))
    assert d is not None and abs(d - T) <= 0.02


def test_a_jamb_edge_half_shadowed_by_an_occluder_is_where_the_unshadowed_columns_end():
    # synth.wild seed 0: a sparse thinned scan, the lower half of a window's jamb in the shadow
    # of a desk: the median of the per-bin edges fell 11 cm into the wall
    rng = np.random.default_rng(2)
    edge = 1.95  # the jamb; the wall lies at a > edge (side +1)
    cols = edge + 0.004 + np.arange(0, 0.4, 0.03)  # scan columns every 3 cm
    a, b = [], []
    for x in cols:
        z = np.arange(1.0, 1.95, 0.02)
        z = z[rng.random(len(z)) < 0.35]  # a dark wall: a third of the points return
        if x < edge + 0.11:
            z = z[z > 1.5]  # the shadow of the desk on the lower half
        a.append(np.full(len(z), x) + rng.normal(0, 0.001, len(z)))
        b.append(z)
    a, b = np.concatenate(a), np.concatenate(b)
    pos, reliable, gap = refine_side(a, b, 2.0, 0.95, 1.95, 0.05, +1, columns=True, noise=0.0015)
    assert reliable
    assert abs(pos - edge) <= 0.02, pos
