"""A face seen at grazing incidence that ends in free space: its scan rows cross the edge at a
slant, 6 cm apart, and the boundary voxels are short streaks, one per row
(edges.pipeline.SPARSE_EPS_VOXELS).  The door's outer floor edge of generated offices."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.edges.cluster import dbscan
from pcrecon.edges.evaluate import covered_fraction
from pcrecon.edges.lines import fit_segments
from pcrecon.edges.pipeline import _sparse_lines
from pcrecon.synth.edges import box_union_edges

from edge_offices import office_edges

VOXEL = 0.03
EPS = 2 * VOXEL  # the pipeline's default DBSCAN radius
EDGE = np.array([[1.02, -0.322, 0.0], [1.78, -0.322, 0.0]])


def _streaks(seed=0, row_gap=0.06, slant_deg=34.0):
    # as the floor seen through the door of office 10: scan rows on the floor at 34 degrees to
    # the edge, 6 cm apart; voxel centroids 2.4 cm apart along a row; the last 4 voxels of each
    # row before the edge are boundary points (a streak from 4.3 cm inside to the edge)
    rng = np.random.default_rng(seed)
    a = np.radians(slant_deg)
    d = np.array([np.cos(a), -np.sin(a), 0.0])
    pts = []
    for x0 in np.arange(1.03, 1.76, row_gap / np.sin(a)):
        end = np.array([x0, -0.322 + rng.uniform(0.0, 0.008), 0.0])
        for k in range(4):
            pts.append(end - (3 - k) * 0.024 * d)
    return np.array(pts) + rng.normal(0.0, 0.0015, (len(pts), 3)) * [1, 1, 0]


def test_streaks_of_a_grazing_face_end_become_one_line():
    xyz = _streaks()
    lab = dbscan(xyz, EPS, 4)
    # what went wrong: fragments too small for a line (min_points 8) or none at all
    assert np.bincount(lab[lab >= 0]).max(initial=0) < 8
    lab = _sparse_lines(xyz, lab, EPS, np.ones(len(xyz), bool), 8, 0.3, VOXEL)[0]
    ok = lab >= 0
    segs = fit_segments(xyz[ok], lab[ok], axes=np.eye(3), tol=VOXEL, min_points=8,
                        min_length=0.18, max_gap=8 * VOXEL, boundary=np.ones(int(ok.sum()), bool))
    hits = [np.array([s.p0, s.p1]) for s in segs if covered_fraction(np.array([s.p0, s.p1]), EDGE, 0.03) >= 0.9]
    assert hits
    assert max(covered_fraction(EDGE, h, 0.03) for h in hits) >= 0.8  # most of the 0.76 m edge


def test_isolated_boundary_points_and_long_clusters_keep_their_labels():
    rng = np.random.default_rng(1)
    noise = []
    while len(noise) < 30:  # stray returns at least 15 cm from each other
        p = rng.uniform([2.0, 0.0, 0.0], [6.0, 4.0, 2.5])
        if all(np.linalg.norm(p - q) > 0.15 for q in noise):
            noise.append(p)
    line = np.column_stack([np.linspace(0.0, 1.0, 40), np.zeros(40), np.zeros(40)])
    xyz = np.vstack([line, noise])
    lab = np.full(len(xyz), -1)
    lab[:40] = 0
    out = _sparse_lines(xyz, lab, EPS, np.ones(len(xyz), bool), 8, 0.3, VOXEL)[0]
    assert (out[:40] == 0).all()  # a cluster long and big enough is left alone
    assert (out[40:] < 0).all()  # points 15 cm apart are no line at 3 voxels either


@pytest.fixture(scope="module")
def office20():
    return office_edges(20)


def test_the_door_outer_floor_edge_is_found(office20):
    # the floor slab ends at the wall's outer face (y = -0.378) under the door (x 1.0-1.9);
    # main split its boundary voxels into 4 clusters of 4-11 points and found no line
    sc, gt, res = office20
    t = float(sc.boxes[0, 0, 1])  # the floor slab's outer face
    truth = [g for g in gt if abs(g[0, 1] - t) < 0.01 and abs(g[0, 2]) < 0.01
             and abs(g[1, 0] - g[0, 0]) > 0.5]
    assert len(truth) == 1
    hits = [s for s in res.segment_array()
            if covered_fraction(s, truth[0], 0.05) >= 0.5 and covered_fraction(truth[0], s, 0.05) >= 0.5]
    assert hits
    s = hits[0]
    assert np.all(np.abs(s[:, 1] - t) < 0.03) and np.all(np.abs(s[:, 2]) < 0.02)


def test_every_segment_at_the_door_lies_on_an_edge_of_the_boxes(office20):
    sc, _, res = office20
    boxes = box_union_edges(sc.boxes)
    near = [s for s in res.segment_array()
            if s[:, 1].max() < 0.05 and s[:, 0].min() > 0.8 and s[:, 0].max() < 2.1]
    assert near
    for s in near:
        assert any(covered_fraction(s, e, 0.05) >= 0.9 for e in boxes), s.round(3).tolist()


def _plane(ys, x1=1.2, step=0.03):
    xs = np.arange(0.0, x1 + 1e-9, step)
    pts = np.array([[x, y, 0.0] for y in ys for x in xs])
    return pts, np.tile([0.0, 0.0, 1.0], (len(pts), 1)), np.ones(len(pts), bool)


def test_a_line_between_scan_rows_is_dropped_and_a_face_end_kept():
    from pcrecon.edges.lines import Segment
    from pcrecon.edges.pipeline import _face_ends_along

    st = np.array([[0.6, 2.0, 1.5]])
    seg = lambda y, c: Segment(np.array([0.1, y, 0.0]), np.array([1.1, y, 0.0]), 20, 0.0, c,
                               "horizontal", True, "boundary")
    # a ceiling seen from afar: rows 15 cm apart, a line drawn along the middle row
    pts, nrm, flat = _plane(np.arange(0.0, 0.61, 0.15))
    out = _face_ends_along([seg(0.30, 7), seg(0.30, 3)], np.array([7]), pts, nrm, flat, np.eye(3),
                           VOXEL, VOXEL, st)
    assert [s.cluster for s in out] == [3]  # the promoted one goes, an ordinary cluster stays
    # a face that ends: points on one side only
    pts, nrm, flat = _plane(np.arange(0.0, 0.61, 0.03))
    out = _face_ends_along([seg(0.0, 7)], np.array([7]), pts, nrm, flat, np.eye(3), VOXEL, VOXEL, st)
    assert len(out) == 1
    # the same line crossing the middle of the face: points on both sides
    out = _face_ends_along([seg(0.30, 7)], np.array([7]), pts, nrm, flat, np.eye(3), VOXEL, VOXEL, st)
    assert out == []
    # off the frame: a row's slant
    diag = Segment(np.array([0.1, 0.0, 0.0]), np.array([1.0, 0.5, 0.0]), 20, 0.0, 7, "horizontal",
                   False, "boundary")
    assert _face_ends_along([diag], np.array([7]), pts, nrm, flat, np.eye(3), VOXEL, VOXEL, st) == []
