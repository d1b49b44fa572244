"""Storey levels of a building do not depend on how densely it was scanned (issue 17).

Two storeys of three rooms side by side whose ceilings are 12 cm apart (2.80, 2.92,
3.04 m; upper floor 3.40 m).  Every wall crosses the heights of the neighbours'
ceilings: before the storey stage counted only surface cells of a level, those
wall lines made two neighbouring ceilings look like the faces of a slab at some
densities, a room ceiling became an upper storey's floor and the ground storey's
rooms lost their ceilings (six rooms of ``random_building(5, storeys=2)`` not
modelled at a 0.375 degree step, modelled at 1 degree).
"""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.building import params as bprm
from pcrecon.building.storeys import find_storeys

CEILINGS = ((0.0, (2.80, 2.92, 3.04)), (3.40, (6.10, 6.22, 6.34)))
ROOM_W, ROOM_D, PARTITION = 2.0, 4.0, 0.12


def _rect(rng, x0, x1, y0, y1, z, sp):
    n = int((x1 - x0) * (y1 - y0) / sp ** 2)
    return np.c_[rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), np.full(n, z)]


def _wall(rng, a, b, z0, z1, sp):
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = int(np.linalg.norm(b - a) * (z1 - z0) / sp ** 2)
    t = rng.uniform(0, 1, n)
    return np.c_[a + t[:, None] * (b - a), rng.uniform(z0, z1, n)]


def _building(spacing: float, seed: int) -> np.ndarray:
    # floors and ceilings at ``spacing``, walls at twice it (a scanner at head height
    # sees the floor and ceiling around it more densely than the walls), 2 mm noise
    rng = np.random.default_rng(seed)
    pts = []
    for floor, ceilings in CEILINGS:
        for r, c in enumerate(ceilings):
            x0 = r * (ROOM_W + PARTITION)
            x1 = x0 + ROOM_W
            pts += [_rect(rng, x0, x1, 0, ROOM_D, floor, spacing), _rect(rng, x0, x1, 0, ROOM_D, c, spacing)]
            for a, b in (((x0, 0), (x1, 0)), ((x1, 0), (x1, ROOM_D)), ((x1, ROOM_D), (x0, ROOM_D)), ((x0, ROOM_D), (x0, 0))):
                pts.append(_wall(rng, a, b, floor, c, 2 * spacing))
    P = np.vstack(pts)
    P += rng.normal(0, 0.002, P.shape)
    if len(P) > 300_000:  # (the storey stage's sample size)
        P = P[rng.choice(len(P), 300_000, replace=False)]
    return P


@pytest.mark.parametrize("seed", [0, 1])
def test_storeys_same_at_any_density(seed):
    bp, _ = bprm.split(None)
    for spacing in (0.015, 0.03, 0.05, 0.06, 0.08):
        st = find_storeys(_building(spacing, seed), bp)
        assert len(st) == 2, spacing
        for s, (floor, ceilings) in zip(st, CEILINGS):
            # one floor per storey (no room ceiling taken for a split-level floor), at the truth
            assert len(s.floors) == 1 and abs(s.floors[0] - floor) < 0.01, (spacing, s)
            assert len(s.ceilings) == 3 and np.allclose(s.ceilings, ceilings, atol=0.01), (spacing, s)
        # the cut between them lies between the highest ground ceiling and the upper floor
        assert max(CEILINGS[0][1]) < st[0].z_hi < CEILINGS[1][0], (spacing, st[0])
        assert st[1].slab_below is not None and abs(st[1].slab_below - max(CEILINGS[0][1])) < 0.01
