"""DBSCAN of the edges method against scikit-learn, including where they differ by design."""

from __future__ import annotations

import numpy as np

from pcrecon.edges.cluster import dbscan


def _two_chains():
    # two 5-point chains (2 cm steps) and, between them, one point that is not core (3
    # neighbours within eps for min_samples 4) but lies within eps of both chains' ends:
    # 4.6 cm from chain A's end, 4.4 cm from chain B's start
    a = np.column_stack([np.arange(-0.08, 0.001, 0.02), np.zeros(5), np.zeros(5)])
    b = np.column_stack([np.arange(0.09, 0.171, 0.02), np.zeros(5), np.zeros(5)])
    return np.vstack([a, b, [[0.046, 0.0, 0.0]]])


def test_border_point_of_two_clusters_goes_to_its_nearest_core_point():
    xyz = _two_chains()
    lab = dbscan(xyz, eps=0.05, min_samples=4)
    assert len(set(lab[:5])) == 1 and len(set(lab[5:10])) == 1 and lab[0] != lab[5]
    assert lab[10] == lab[5]  # chain B's start (4.4 cm) is nearer than chain A's end (4.6 cm)


def test_core_points_and_noise_match_sklearn_border_points_may_not():
    from sklearn.cluster import DBSCAN

    xyz = _two_chains()
    ours = dbscan(xyz, eps=0.05, min_samples=4)
    ref = DBSCAN(eps=0.05, min_samples=4).fit(xyz)
    core = np.zeros(len(xyz), bool)
    core[ref.core_sample_indices_] = True
    # the same partition of the core points, the same noise
    pairs = [(i, j) for i in np.flatnonzero(core) for j in np.flatnonzero(core)]
    assert all((ours[i] == ours[j]) == (ref.labels_[i] == ref.labels_[j]) for i, j in pairs)
    assert np.array_equal(ours == -1, ref.labels_ == -1)
    # scikit-learn gives the border point to the cluster expanded first (chain A, listed
    # first); ours to the nearest core point (chain B): the documented difference
    assert ref.labels_[10] == ref.labels_[0] and ours[10] == ours[5]


def test_random_clouds_agree_with_sklearn_up_to_border_points(rng):
    from sklearn.cluster import DBSCAN

    xyz = rng.uniform(0, 1, (600, 3)) * [1, 1, 0.05]
    ours = dbscan(xyz, eps=0.06, min_samples=5)
    ref = DBSCAN(eps=0.06, min_samples=5).fit(xyz)
    core = ref.core_sample_indices_
    # core points: one-to-one cluster correspondence
    m = {}
    for i in core:
        assert m.setdefault(ref.labels_[i], ours[i]) == ours[i]
    assert len(set(m.values())) == len(m)
    assert np.array_equal(ours == -1, ref.labels_ == -1)
