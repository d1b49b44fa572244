"""Collinear crease pieces bridged only where both faces of the crease span the gap."""

from __future__ import annotations

import numpy as np

from pcrecon.edges.bridge import bridge_creases
from pcrecon.edges.lines import Segment

VOX = 0.03


def _scene(gap_floor=True, wall_offset=0.0):
    """A wall (y = 0, normal +y) over a floor (z = 0, normal +z) along x 0..2.6; in the gap
    x 1..1.6 the floor may be missing and the wall may stand ``wall_offset`` behind (a recess)."""
    xs = np.arange(0.0, 2.6, VOX / 2)
    h = np.arange(VOX * 3, 0.4, VOX / 2)  # planar points start a few voxels off the crease
    X, H = np.meshgrid(xs, h)
    X, H = X.ravel(), H.ravel()
    gap = (X > 1.0) & (X < 1.6)
    wall = np.stack([X, np.where(gap, wall_offset, 0.0), H], 1)
    floor = np.stack([X, H, 0 * X], 1)[gap_floor | ~gap]
    pts = np.concatenate([wall, floor])
    nrm = np.concatenate([np.tile([0, 1.0, 0], (len(wall), 1)), np.tile([0, 0, 1.0], (len(floor), 1))])
    segs = [Segment(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), 60, 0.005, 0, "horizontal", True),
            Segment(np.array([1.6, 0, 0]), np.array([2.6, 0, 0]), 50, 0.005, 1, "horizontal", True)]
    return segs, pts, nrm, np.ones(len(pts), bool)


def test_a_crease_whose_faces_span_the_gap_is_one_segment():
    segs, pts, nrm, planar = _scene()
    out = bridge_creases(segs, pts, nrm, planar, VOX, tol=1.5 * VOX)
    assert len(out) == 1
    assert np.allclose(sorted([out[0].p0[0], out[0].p1[0]]), [0.0, 2.6], atol=1e-9)
    assert out[0].n_points == 110


def test_no_bridge_where_a_face_is_missing_or_recessed():
    for kw in ({"gap_floor": False}, {"wall_offset": 0.12}):
        segs, pts, nrm, planar = _scene(**kw)
        assert len(bridge_creases(segs, pts, nrm, planar, VOX, tol=1.5 * VOX)) == 2, kw


def test_no_bridge_beyond_the_longest_gap():
    segs, pts, nrm, planar = _scene()
    assert len(bridge_creases(segs, pts, nrm, planar, VOX, tol=1.5 * VOX, max_gap=0.5)) == 2
