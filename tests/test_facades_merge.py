"""Merging coplanar primitives (pcrecon.facades.merge): groups from pcrecon.geometry.graphs.components."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.facades.hough import hough_plane
from pcrecon.facades.merge import merge_primitives
from pcrecon.facades.recognize import FacadeParams


def _patch(rng, y0, y1, n=600, noise=0.01):
    """Points of the wall x = 0 between y0 and y1 (0-3 m high), normals +x."""
    P = np.column_stack([rng.normal(0, noise, n), rng.uniform(y0, y1, n), rng.uniform(0, 3, n)])
    return P, np.tile([1.0, 0, 0], (n, 1))


def test_chained_coplanar_patches_merge_into_one_group_listed_by_its_lowest_member(rng):
    # fits 0, 2, 3 lie on the wall x = 0: 0 and 2 are 4 m apart (too far to pair), 3 fills
    # the gap between them, so the three are one group only through 3; fit 1 is a ground
    # patch.  The old union-find listed the group under its root (fit 2), after fit 1.
    parts = [_patch(rng, 0, 4), None, _patch(rng, 8, 12), _patch(rng, 4.5, 7.5)]
    g = np.column_stack([rng.uniform(20, 24, 600), rng.uniform(0, 4, 600), rng.normal(0, 0.01, 600)])
    parts[1] = (g, np.tile([0, 0, 1.0], (600, 1)))
    P = np.vstack([p for p, _ in parts])
    N = np.vstack([n for _, n in parts])
    start = np.cumsum([0] + [len(p) for p, _ in parts])
    fits = []
    for k in range(4):
        m = np.arange(start[k], start[k + 1])
        fits.append(("plane", hough_plane(P[m], N[m], tol=0.05), m))
    out = merge_primitives(fits, P, N, 0.05, FacadeParams())
    assert len(out) == 2
    wall = np.concatenate([fits[i][2] for i in (0, 2, 3)])
    assert np.array_equal(out[0][2], np.sort(wall))  # the group of fit 0 comes first
    assert np.array_equal(out[1][2], fits[1][2])
    assert abs(out[0][1].normal[0]) == pytest.approx(1.0, abs=1e-3)  # refit on the merged wall
    assert np.abs(out[0][1].distance(P[wall])).max() < 0.06
