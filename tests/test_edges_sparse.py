"""Edges seen from afar: a single row of boundary voxels spaced more than eps / 2 apart."""

from __future__ import annotations

import numpy as np

from pcrecon.edges.cluster import dbscan
from pcrecon.edges.evaluate import covered_fraction
from pcrecon.edges.lines import fit_segments
from pcrecon.edges.pipeline import _sparse_lines

VOXEL = 0.03
EPS = 2 * VOXEL  # the pipeline's default DBSCAN radius


def _far_edge_and_noise(seed=0):
    # the outer vertical edge of a window reveal seen through the window from 4 m: one
    # voxel every 4.6 cm over 1.35 m (as on the office, seed 0), 2 mm jitter; plus 40
    # isolated boundary points at least 15 cm from everything (stray returns)
    rng = np.random.default_rng(seed)
    z = np.arange(0.92, 2.27, 0.046)
    row = np.column_stack([np.full_like(z, 1.12), np.full_like(z, 5.21), z]) + rng.normal(0, 0.002, (len(z), 3))
    noise = []
    while len(noise) < 40:
        p = rng.uniform([2.0, 0.0, 0.0], [6.0, 4.0, 2.5])
        if all(np.linalg.norm(p - q) > 0.15 for q in noise):
            noise.append(p)
    return row, np.array(noise)


def test_a_sparse_row_of_boundary_voxels_becomes_its_edge_and_stray_points_do_not():
    row, noise = _far_edge_and_noise()
    xyz = np.vstack([row, noise])
    lab = dbscan(xyz, EPS, 4)
    assert (lab[: len(row)] < 0).all()  # what went wrong: the whole row is DBSCAN noise at min_samples 4
    lab = _sparse_lines(xyz, lab, EPS, np.ones(len(xyz), bool))[0]
    assert (lab[len(row):] < 0).all()  # isolated points stay noise
    segs = fit_segments(xyz[lab >= 0], lab[lab >= 0], axes=np.eye(3), tol=VOXEL, min_points=8,
                        min_length=0.18, max_gap=8 * VOXEL)
    assert len(segs) == 1
    truth = np.array([[1.12, 5.21, 0.92], [1.12, 5.21, 2.27]])
    seg = np.array([segs[0].p0, segs[0].p1])
    assert covered_fraction(truth, seg, 0.02) >= 0.95  # the whole 1.35 m edge, within 2 cm
    assert covered_fraction(seg, truth, 0.02) == 1.0


def test_crease_leftovers_are_not_reclustered():
    row, _ = _far_edge_and_noise()
    lab = dbscan(row, EPS, 4)
    out = _sparse_lines(row, lab, EPS, np.zeros(len(row), bool))[0]
    assert (out < 0).all()
