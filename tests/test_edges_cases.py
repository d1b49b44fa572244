"""Segment-level F1 of the line frame on the paper's three cases (seed 000, Table 3).

Each case is a simulated terrestrial scan (two stations, ~224 k points in the
crop like the paper's Case A) of a room made of solid boxes; the ground truth
is the exact set of crease edges of the boxes, cut to the parts the stations
see well.  A predicted segment matches a true one when each lies within 5 cm
of the other over at least half its length (one-to-one).  The paper reports
F1 = 0.79 / 0.79 / 0.93; we require 0.95.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from pcrecon.cloud import PointCloud
from pcrecon.edges.evaluate import segment_scores
from pcrecon.edges.pipeline import EdgeParams, extract_edges
from pcrecon.synth.edges import CASES, ground_truth, scan

N_POINTS = 224_000


@functools.lru_cache(maxsize=None)
def _scan(name, n=N_POINTS, seed=0):
    # scans and ground truth are shared by the tests of this module (they are the slow part)
    sc = CASES[name]()
    cloud = scan(sc, n, seed=seed)
    return sc, cloud, ground_truth(sc, cloud)


@functools.lru_cache(maxsize=None)
def _result(name, n=N_POINTS, **params):
    sc, cloud, gt = _scan(name, n)
    res = extract_edges(cloud.xyz, EdgeParams(**params), stations=sc.scanners,
                        scan_index=cloud.attributes["scan_index"], crop=sc.crop)
    return res, segment_scores(res.segment_array(), gt)


def _run(name, n=N_POINTS, **params):
    sc, cloud, gt = _scan(name, n)
    res, s = _result(name, n, **params)
    return sc, cloud, gt, res, s


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_line_frame_of_each_paper_case_has_f1_of_at_least_095(name):
    sc, cloud, gt, res, s = _run(name)
    assert len(gt) >= 20  # room edges, opening frames, beam / pillar edges
    assert s.f1 >= 0.95, (name, s.as_dict())
    assert s.precision >= 0.95
    # every segment is a straight axis-parallel CAD line of this Manhattan room
    assert res.axes is not None and all(seg.snapped for seg in res.segments)


def test_case_b_finds_all_three_window_outlines_on_the_wall():
    sc, cloud, gt, res, s = _run("B")
    W = 4.5
    windows = [(0.6, 1.4, 0.9, 2.1), (2.2, 3.8, 1.0, 2.3), (4.5, 5.3, 1.3, 1.9)]
    segs = [(seg.p0, seg.p1) for seg in res.segments]
    for x0, x1, z0, z1 in windows:
        sides = [((x0, W, z0), (x1, W, z0)), ((x0, W, z1), (x1, W, z1)),
                 ((x0, W, z0), (x0, W, z1)), ((x1, W, z0), (x1, W, z1))]
        for a, b in sides:
            g = np.array([a, b], float)
            assert segment_scores(np.array(segs), g[None]).tp == 1, (a, b)


def test_rotated_and_georeferenced_scan_gives_the_same_line_frame():
    # case C turned 30 degrees about z and moved to UTM-like coordinates: the frame is
    # found from the data, and local coordinates keep millimetres
    sc, cloud, gt = _scan("C")
    th = np.radians(30.0)
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1.0]])
    shift = np.array([512_345.25, 5_403_210.75, 40.0])
    g = PointCloud.from_global(cloud.xyz @ R.T + shift, attributes=dict(cloud.attributes))
    off = g.offset
    # the crop box is axis-aligned in the room frame: local @ R = room + R^T (shift - offset)
    crop = sc.crop + R.T @ (shift - off)
    res = extract_edges(g.xyz, EdgeParams(), stations=sc.scanners @ R.T + shift - off,
                        scan_index=g.attributes["scan_index"], crop=crop, crop_axes=R.T)
    pred = res.segment_array() + off - shift  # back to the room frame
    pred = pred @ R  # inverse rotation
    s = segment_scores(pred, gt)
    assert s.f1 >= 0.95, s.as_dict()
    assert abs(abs(res.axes[0] @ R[:, 0]) - 1.0) < 1e-4 or abs(abs(res.axes[0] @ R[:, 1]) - 1.0) < 1e-4


def test_full_room_line_frame_reaches_f1_of_085():
    # the full room (three stations, openings on three walls, a beam, a free-standing
    # pillar) is harder: reveal back edges seen at grazing angles are still missed
    sc, cloud, gt, res, s = _run("room", n=400_000)
    assert len(gt) >= 45
    assert s.f1 >= 0.85, s.as_dict()
    assert s.precision >= 0.88


def test_paper_mean_thresholds_alone_miss_the_opening_outlines():
    # the paper's recipe (mean thresholds, creases only) on case B: window edges where
    # the wall simply ends are not creases, so recall drops -- the boundary test is needed
    sc, cloud, gt, res, s = _run("B", mode="mean", boundaries="off")
    _, _, _, _, ours = _run("B")
    assert s.recall < ours.recall - 0.1
