"""Spacing, outlier removal, voxel down-sampling and crops on exact inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon import preprocess as pp
from pcrecon.errors import InvalidParameter


def grid(step=0.01, n=60):
    u, v = np.meshgrid(np.arange(n) * step, np.arange(n) * step)
    return np.c_[u.ravel(), v.ravel(), np.zeros(u.size)]


def test_spacing_of_a_regular_grid_is_its_step():
    assert pp.estimate_spacing(grid(0.01)) == pytest.approx(0.01, rel=1e-9)


def test_spacing_ignores_exact_duplicates():
    g = grid(0.02)
    assert pp.estimate_spacing(np.r_[g, g]) == pytest.approx(0.02, rel=1e-9)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_spacing_is_the_median_kth_distinct_neighbour_among_the_nearest_ten(rng, k):
    # brute force: the k-th distance above 1e-9 among the k + 9 nearest, for
    # points with no, one and up to eleven exact copies (some with no distinct
    # neighbour left among the nearest: dropped)
    a = rng.random((300, 3))
    xyz = np.r_[a, a[:150], a[:40].repeat(11, axis=0), a[:5].repeat(3, axis=0)]
    d = np.linalg.norm(xyz[:, None] - xyz[None], axis=2)
    d.sort(axis=1)
    d = d[:, : k + 9]
    d = np.where(d > 1e-9, d, np.inf)
    d.sort(axis=1)
    kth = d[:, k - 1]
    expected = float(np.median(kth[np.isfinite(kth)]))
    assert pp.estimate_spacing(xyz, k=k, sample=len(xyz)) == pytest.approx(expected, rel=1e-12)


def test_knn_finds_the_exact_neighbours_at_the_distances_scipy_finds(rng):
    from scipy.spatial import cKDTree

    # a scan-like set: a plane with noise, exact duplicates and a far cluster
    xyz = np.c_[rng.uniform(0, 4, (5000, 2)), rng.normal(0, 0.002, 5000)]
    xyz = np.r_[xyz, xyz[:300], rng.normal(30, 0.5, (200, 3))]
    q = xyz[rng.choice(len(xyz), 800, replace=False)]
    for k in (1, 2, 16):
        d, i = pp.knn(pp.knn_tree(xyz), q, k)
        d_ref, i_ref = cKDTree(xyz).query(q, k=k)
        np.testing.assert_array_equal(d, d_ref)
        assert i.dtype == np.intp and i.shape == i_ref.shape
        # where distances tie (duplicates) the two may name different points: the distance
        # of the point named must be the distance reported
        got = np.linalg.norm(xyz[i.reshape(len(q), -1)] - q[:, None, :], axis=2)
        np.testing.assert_allclose(got, d.reshape(len(q), -1), rtol=0, atol=1e-12)
        assert pp.knn(cKDTree(xyz), q, k)[0].shape == d.shape  # a scipy tree is accepted as well


def test_without_pykdtree_the_measurements_use_scipys_tree_with_the_same_results(rng, monkeypatch):
    import sys

    from pcrecon.manhattan.params import local_stats

    xyz = np.c_[rng.uniform(0, 4, (20000, 2)), rng.normal(0, 0.002, 20000)]
    with_pykdtree = (pp.estimate_spacing(xyz), local_stats(xyz))
    monkeypatch.setitem(sys.modules, "pykdtree", None)  # as on macOS, where it is not installed
    monkeypatch.setitem(sys.modules, "pykdtree.kdtree", None)
    tree = pp.knn_tree(xyz)
    assert type(tree).__module__.startswith("scipy")
    assert (pp.estimate_spacing(xyz), local_stats(xyz)) == with_pykdtree


def test_outlier_filter_removes_isolated_points_and_keeps_the_surface(rng):
    g = grid(0.01)
    far = rng.uniform(5, 6, (20, 3))
    keep = pp.statistical_outlier_mask(np.r_[g, far], k=8, std_ratio=2.0)
    assert keep[: len(g)].mean() > 0.99
    assert not keep[len(g):].any()


def test_voxel_downsample_gives_centroids_per_voxel():
    pts = np.array([[0.01, 0.01, 0.01], [0.03, 0.03, 0.03], [0.11, 0.0, 0.0]])
    cent, inv = pp.voxel_downsample(pts, 0.1)
    np.testing.assert_allclose(cent, [[0.02, 0.02, 0.02], [0.11, 0.0, 0.0]])
    np.testing.assert_array_equal(inv, [0, 0, 1])


def test_voxel_size_must_be_positive():
    with pytest.raises(InvalidParameter, match="voxel size"):
        pp.voxel_downsample(grid(), 0.0)


def test_box_crop_with_open_sides():
    pts = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 5.0]])
    np.testing.assert_array_equal(pp.crop_box_mask(pts, [0.5, 0.5, None], [None, None, 2]), [False, True, False])


def test_polygon_crop_keeps_points_inside_an_l_shape():
    L = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    pts = np.array([[0.5, 0.5, 0], [1.5, 0.5, 0], [1.5, 1.5, 0], [0.5, 1.5, 3]], float)
    np.testing.assert_array_equal(pp.crop_polygon_mask(pts, L), [True, True, False, True])
    np.testing.assert_array_equal(pp.crop_polygon_mask(pts, L, z_range=(-1, 1)), [True, True, False, False])
