"""Short segments checked against the faces around them (edges.faces.validate_segments)."""

from __future__ import annotations

import numpy as np

from pcrecon.edges.faces import validate_segments
from pcrecon.edges.lines import Segment

VOXEL = 0.03


def _corner():
    """A floor (z = 0, x in 0..1) meeting a wall (x = 0) on the line x = z = 0, sampled every
    voxel; the points within two voxels of the crease are edge candidates (not planar)."""
    g = np.arange(0.0, 1.0 + 1e-9, VOXEL)
    a, b = np.meshgrid(g, g, indexing="ij")
    floor = np.column_stack([a.ravel(), b.ravel(), np.zeros(a.size)])
    wall = np.column_stack([np.zeros(a.size), b.ravel(), a.ravel()])[a.ravel() > 0]
    pts = np.vstack([floor, wall])
    normals = np.vstack([np.tile([0.0, 0.0, 1.0], (len(floor), 1)),
                         np.tile([1.0, 0.0, 0.0], (len(wall), 1))])
    planar = np.hypot(pts[:, 0], pts[:, 2]) > 2.2 * VOXEL
    return pts, normals, planar


def _seg(p0, p1) -> Segment:
    p0, p1 = np.array(p0, float), np.array(p1, float)
    return Segment(p0, p1, 10, 0.0, 0, "horizontal", True, "crease")


def _kept(segs, pts, normals, planar, **kw) -> list[bool]:
    out = validate_segments(segs, pts, normals, planar, VOXEL, **kw)
    return [any(np.allclose(s.p0, o.p0) and np.allclose(s.p1, o.p1) for o in out) for s in segs]


def test_a_short_line_on_a_face_that_runs_on_to_the_crease_is_dropped():
    pts, normals, planar = _corner()
    segs = [
        _seg([0.10, 0.30, 0.0], [0.10, 0.65, 0.0]),  # 10 cm off the crease, on the floor
        _seg([0.0, 0.30, 0.0], [0.0, 0.65, 0.0]),  # the crease itself
        _seg([1.0, 0.30, 0.0], [1.0, 0.65, 0.0]),  # where the floor ends in free space
    ]
    # the floor's planar points lie on one side of the first line only (the crease's
    # candidates hide the other side), but the floor's points run on across it
    assert _kept(segs, pts, normals, planar) == [False, True, True]


def test_a_short_line_with_no_face_around_it_is_dropped_only_when_short():
    pts, normals, planar = _corner()
    # a line of edge candidates only, 0.5 m above the floor in the open (no face near)
    line = np.column_stack([np.full(12, 0.6), np.linspace(0.3, 0.65, 12), np.full(12, 0.5)])
    pts = np.vstack([pts, line])
    normals = np.vstack([normals, np.tile([0.0, 0.6, 0.8], (12, 1))])
    planar = np.concatenate([planar, np.zeros(12, bool)])
    segs = [_seg([0.6, 0.3, 0.5], [0.6, 0.65, 0.5])]
    assert _kept(segs, pts, normals, planar) == [True]  # default: no evidence, kept
    assert _kept(segs, pts, normals, planar, faceless_below=0.6) == [False]
    assert _kept(segs, pts, normals, planar, faceless_below=0.3) == [True]


def test_a_short_copy_of_an_edge_a_few_centimetres_off_is_dropped():
    from pcrecon.edges.pipeline import _drop_duplicates

    long_ = _seg([0.0, 0.0, 2.7], [4.0, 0.0, 2.7])  # a wall-ceiling crease
    copy = _seg([1.1, 0.066, 2.7], [1.45, 0.066, 2.7])  # 6.6 cm off it, 0.35 m
    across = _seg([1.0, 0.0, 2.7], [1.0, 0.35, 2.7])  # a depth edge meeting it
    far = _seg([1.1, 0.15, 2.7], [1.45, 0.15, 2.7])  # 15 cm off: another edge
    leaf = [_seg([0.0, 1.0, 0.0], [0.0, 1.0, 2.0]), _seg([0.0, 1.04, 0.0], [0.0, 1.04, 2.0])]
    segs = [long_, copy, across, far, *leaf]
    out = _drop_duplicates(segs, VOXEL, 0.3, np.radians(8.0))
    # the copy goes; the perpendicular edge, the one 5 voxels off and the two long faces of a
    # thin leaf 4 cm apart stay
    assert [any(o is s for o in out) for s in segs] == [True, False, True, True, True, True]
