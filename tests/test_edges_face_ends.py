"""A crease whose second face is seen at grazing incidence (edges.face_ends)."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.edges.evaluate import covered_fraction
from pcrecon.edges.pipeline import EdgeParams, extract_edges

H = 2.8


def _wall_and_grazing_ceiling(rng, wall_step=0.015):
    """A wall (y = 0) sampled every 1.5 cm up to the ceiling (z = H) and the ceiling as a scanner
    sees it from 3.5 m away at grazing incidence: rows along x 9 cm apart, the first 10 cm off
    the wall (0.5 cm apart along a row)."""
    xs, zs = np.meshgrid(np.arange(0.0, 3.0, wall_step), np.arange(0.0, H, wall_step))
    wall = np.column_stack([xs.ravel(), np.zeros(xs.size), zs.ravel()])
    rows = 0.10 + 0.09 * np.arange(26)
    xc = np.arange(0.0, 3.0, 0.005)
    ceiling = np.column_stack([np.tile(xc, len(rows)), np.repeat(rows, len(xc)),
                               np.full(len(rows) * len(xc), H)])
    pts = np.vstack([wall, ceiling])
    return pts + rng.normal(0.0, 0.001, pts.shape)


@pytest.fixture(scope="module")
def result():
    return extract_edges(_wall_and_grazing_ceiling(np.random.default_rng(0)), EdgeParams())


def test_the_crease_under_a_grazing_ceiling_is_found(result):
    # the wall's top row has only wall points among its 10 neighbours (PCA: flat, no
    # candidate); the main code found no segment at all here
    crease = np.array([[0.0, 0.0, H], [3.0, 0.0, H]])
    best = max((covered_fraction(crease, np.array([s.p0, s.p1]), 0.05) for s in result.segments),
               default=0.0)
    assert best >= 0.9
    # and it lies on the crease, not on the first ceiling row 10 cm off it
    on = [s for s in result.segments if covered_fraction(np.array([s.p0, s.p1]), crease, 0.05) >= 0.9]
    assert on and all(abs(s.p0[1]) < 0.03 and abs(s.p0[2] - H) < 0.03 for s in on)


def test_no_line_between_the_grazing_rows(result):
    # the gaps between the ceiling's rows are not face ends: no perpendicular face runs
    # through them
    for s in result.segments:
        mid = 0.5 * (s.p0 + s.p1)
        assert not (mid[1] > 0.06 and abs(mid[2] - H) < 0.05), (s.p0, s.p1)
