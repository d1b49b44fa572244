"""Virtual points (seed 001 eq. 1) in memory and streamed from files."""

from __future__ import annotations

import numpy as np

from pcrecon import io
from pcrecon.cloud import PointCloud
from pcrecon.voxel import virtual_points, virtual_points_from_file


def test_virtual_point_is_the_rounded_voxel_centre_and_keeps_its_members():
    pts = np.array([[0.04, 0.0, 0.0], [0.06, 0.0, 0.0], [0.14, 0.0, 0.0], [-0.04, 0.0, 0.0]])
    vp = virtual_points(pts, 0.1)
    np.testing.assert_allclose(vp.centres, [[0.0, 0, 0], [0.1, 0, 0]])
    np.testing.assert_array_equal(vp.counts, [2, 2])
    np.testing.assert_array_equal(vp.members(0), [0, 3])
    np.testing.assert_array_equal(vp.members_of([1]), [1, 2])


def test_streamed_virtual_points_equal_the_in_memory_ones(tmp_path, rng):
    xyz = rng.uniform(-3, 3, (20000, 3)).round(4)
    cloud = PointCloud.from_global(xyz + [512000.0, 5400000.0, 30.0])
    path = io.write(tmp_path / "c.laz", cloud)
    back = io.read(path)
    mem = virtual_points(back.xyz, 0.25)
    streamed = virtual_points_from_file(path, 0.25, chunk_size=3000)
    np.testing.assert_allclose(streamed.centres, mem.centres)
    np.testing.assert_array_equal(streamed.inverse, mem.inverse)
    np.testing.assert_array_equal(streamed.counts, mem.counts)
    np.testing.assert_allclose(streamed.offset, back.offset)


def test_voxel_centres_equal_the_virtual_point_centres_also_for_a_huge_extent(rng):
    from pcrecon.voxel import voxel_centres

    xyz = rng.uniform(-3, 3, (20000, 3))
    np.testing.assert_array_equal(voxel_centres(xyz, 0.25), virtual_points(xyz, 0.25).centres)
    far = np.vstack([xyz, [[3e6, 0.0, 0.0]]])  # beyond 2^21 voxels: the row-wise fallback
    np.testing.assert_array_equal(voxel_centres(far, 0.25), virtual_points(far, 0.25).centres)


def test_unique_keys_equal_numpys_unique_for_keys_in_any_order(rng):
    from pcrecon.geometry.grids import unique_keys

    runs = np.repeat(rng.integers(0, 50, 400), rng.integers(1, 30, 400))  # scan order: runs of a voxel
    cases = [runs, rng.permutation(runs), np.sort(runs), np.full(7, 3), np.array([5]), np.array([], dtype=np.int64),
             rng.integers(-(1 << 40), 1 << 40, 1000),
             # beyond the size where a hash table thins the keys out before the sort
             rng.integers(0, 3000, 20_000), rng.integers(-(1 << 62), 1 << 62, 9000), np.repeat(runs, 3)]
    for keys in cases:
        u, inv = np.unique(keys, return_inverse=True)
        got_u, got_inv = unique_keys(keys, return_inverse=True)
        np.testing.assert_array_equal(got_u, u)
        np.testing.assert_array_equal(got_inv, inv)
        assert got_inv.dtype == inv.dtype and got_inv.shape == keys.shape
        np.testing.assert_array_equal(unique_keys(keys), u)
