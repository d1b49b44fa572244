"""Sides of a hole where the wall surface beside it is shadowed or ends on the reveal's own
points (issue 17, open24): the truth is the position the points were drawn from."""

import numpy as np

from pcrecon.manhattan.openings.sides import locate_side

G = 0.05  # m, the wall image pixel of a sparse wall (the automatic cap)
SIGMA = 0.002


def _columns(s0, s1, t0, t1, ds, dt, rng):
    """Wall-surface points in scan columns ``ds`` apart, ``dt`` apart in each column (a
    random phase per column, as a terrestrial scanner's rows meet a wall)."""
    s, t = [], []
    for c in np.arange(s0, s1, ds):
        tt = np.arange(t0 + rng.uniform(0, dt), t1, dt)
        s.append(np.full(len(tt), c))
        t.append(tt)
    s, t = np.concatenate(s), np.concatenate(t)
    return s + rng.normal(0, SIGMA, len(s)), t + rng.normal(0, SIGMA, len(t))


def test_a_sill_whose_own_first_centimetre_ends_the_wall_gets_no_sampling_gap():
    # a sparse wall (8 cm samples) under a sill at t = 0.80; the sill seen across from
    # above returns points at the edge within the surface tolerance (its first cm)
    rng = np.random.default_rng(0)
    S, T = _columns(0.0, 1.2, 0.0, 0.80, 0.08, 0.08, rng)
    edge_s = np.arange(0.01, 1.2, 0.02)
    S = np.r_[S, edge_s]
    T = np.r_[T, np.full(len(edge_s), 0.80) + rng.normal(0, SIGMA, len(edge_s))]
    empty = np.zeros(0)
    # side -1: the wall lies below (smaller t); a = t across the side, b = s along it
    t0 = locate_side(T, S, empty, empty, 0.80, 0.0, 1.2, G, SIGMA, -1, rd=empty)
    assert abs(t0 - 0.80) < 0.01, t0  # main: 0.85 (the capped density gap added to the edge)


def test_a_sampled_sill_keeps_its_gap():
    # the same wall without the edge's own points: its last rows end 0-8 cm below the sill
    rng = np.random.default_rng(1)
    S, T = _columns(0.0, 1.2, 0.0, 0.80, 0.08, 0.08, rng)
    empty = np.zeros(0)
    t0 = locate_side(T, S, empty, empty, 0.80, 0.0, 1.2, G, SIGMA, -1, rd=empty)
    assert abs(t0 - 0.80) < 0.025, t0


def _jamb_case(depth_lo, depth_hi):
    # a door jamb at s = 0.75 (the wall at smaller s); the wall surface from 0.62 to 0.75
    # lies in an open leaf's shadow, so the surface ends 13 cm before the jamb
    rng = np.random.default_rng(2)
    S, T = _columns(0.0, 0.62, 0.0, 2.05, 0.02, 0.02, rng)
    n = 200
    RB = rng.uniform(0.05, 2.0, n)
    RA = 0.75 + rng.normal(0, SIGMA, n)
    RD = -rng.uniform(depth_lo, depth_hi, n)
    return locate_side(S, T, RA, RB, 0.65, 0.0, 2.05, G, SIGMA, -1, columns=True, rd=RD)


def test_a_jamb_behind_a_shadowed_surface_edge_is_the_side():
    s0 = _jamb_case(0.005, 0.25)  # the jamb runs from the surface through the wall
    assert abs(s0 - 0.75) < 0.005, s0  # main: 0.61, the shadow's edge (a door 14 cm too wide)


def test_a_frame_set_behind_a_recess_is_not_taken_for_the_jamb():
    s0 = _jamb_case(0.06, 0.12)  # a frame's side 6 cm behind the surface
    assert 0.60 < s0 < 0.64, s0  # the surface edge (0.62 + half a column), as before


def test_a_step_of_the_wall_beside_the_jamb_is_no_shadow():
    # the room-side face steps back 1.5 cm over the 4 cm before the jamb (a lining, a
    # plaster stop): points behind the surface fill the strip, so it is no shadow
    rng = np.random.default_rng(3)
    S, T = _columns(0.0, 0.71, 0.0, 2.05, 0.02, 0.02, rng)
    n = 200
    RB = rng.uniform(0.05, 2.0, n)
    RA = 0.75 + rng.normal(0, SIGMA, n)
    RD = -rng.uniform(0.005, 0.25, n)
    SB, ST = _columns(0.712, 0.745, 0.0, 2.05, 0.01, 0.02, rng)
    RA, RB, RD = np.r_[RA, SB], np.r_[RB, ST], np.r_[RD, np.full(len(SB), -0.015)]
    s0 = locate_side(S, T, RA, RB, 0.72, 0.0, 2.05, G, SIGMA, -1, columns=True, rd=RD)
    assert s0 < 0.725, s0  # the wall surface's edge (0.71 + half a column), not the plane at 0.75
