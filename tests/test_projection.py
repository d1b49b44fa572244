"""Dominant planes, robust extent, occupancy images."""

import numpy as np
import pytest

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan.extent import dominant_planes, patch_area, robust_extent
from pcrecon.manhattan.projection import column_fill, occupancy, plan_occupancy, project


def _box_surface(lo, hi, n, rng, noise=0.002):
    """Points on the six faces of a box (area-weighted)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    size = hi - lo
    areas = np.array([size[1] * size[2]] * 2 + [size[0] * size[2]] * 2 + [size[0] * size[1]] * 2)
    k = rng.multinomial(n, areas / areas.sum())
    out = []
    for face, m in enumerate(k):
        ax, side = divmod(face, 2)
        p = lo + rng.random((m, 3)) * size
        p[:, ax] = (hi if side else lo)[ax] + rng.normal(0, noise, m)
        out.append(p)
    return np.vstack(out)


def test_dominant_planes_finds_the_walls_of_a_box_at_millimetre_precision():
    rng = np.random.default_rng(0)
    p = _box_surface([0, 0, 0], [5, 4, 2.7], 200_000, rng)
    for ax, (a, b) in enumerate([(0, 5), (0, 4), (0, 2.7)]):
        pl = dominant_planes(p, ax, 0.005)
        pos = sorted(x.position for x in pl if x.coverage > 5)
        assert pos == pytest.approx([a, b], abs=0.002)


def test_patch_area_counts_a_wall_but_not_a_floor_crossing_line():
    rng = np.random.default_rng(1)
    wall = rng.random((20000, 2)) * [4, 2.5]
    line = np.c_[rng.random(5000) * 4, rng.normal(0, 0.002, 5000)]
    assert patch_area(wall, 0.1) == pytest.approx(10.0, rel=0.2)
    assert patch_area(line, 0.1) < 0.1


def test_robust_extent_is_not_enlarged_by_exterior_points_seen_through_a_window():
    rng = np.random.default_rng(2)
    room = _box_surface([0, 0, 0], [6, 4, 2.7], 250_000, rng)
    # ground 12 cm below the floor and a facade 10 m away, seen through a window in x = 6
    ground = np.c_[6 + rng.random(30000) * 12, 1 + rng.random(30000) * 3, np.full(30000, -0.12)]
    facade = np.c_[np.full(20000, 16.0), rng.random(20000) * 8 - 2, rng.random(20000) * 6]
    outliers = rng.random((3000, 3)) * [30, 20, 8] - [10, 8, 2]
    p = np.vstack([room, ground, facade, outliers])
    lo, hi, planes = robust_extent(p, 0.005)
    assert lo == pytest.approx([0, 0, 0], abs=0.003)
    assert hi == pytest.approx([6, 4, 2.7], abs=0.003)


def test_robust_extent_refuses_a_single_wall():
    rng = np.random.default_rng(3)
    wall = np.c_[rng.random(50000) * 5, rng.normal(0, 0.002, 50000), rng.random(50000) * 2.7]
    with pytest.raises(ReconstructionError, match="Manhattan"):
        robust_extent(wall, 0.005)


def test_robust_extent_refuses_points_without_planes():
    p = np.random.default_rng(4).random((50000, 3)) * 5
    with pytest.raises(ReconstructionError):
        robust_extent(p, 0.005)


def test_occupancy_drops_isolated_outlier_pixels_and_fills_holes():
    counts = np.zeros((60, 80), np.int32)
    counts[10:50, 10:70] = 5
    counts[25:30, 30:35] = 0  # occlusion hole inside
    counts[55, 75] = 3  # stray outlier outside, isolated
    counts[5, 40] = 2  # one outlier pixel next to the boundary (2 px away)
    img = occupancy(counts)
    assert img[25:30, 30:35].all()
    assert not img[55, 75] and not img[5, 40]
    assert img.sum() == 40 * 60


def test_project_puts_row_zero_at_the_lowest_second_coordinate():
    p = np.array([[0.05, 0.05, 0.0], [0.95, 0.45, 0.0]])
    counts, origin = project(p, "XY", 0.1, np.zeros(3), np.array([1.0, 0.5, 0.0]), pad=0)
    assert counts[0, 0] == 1 and counts[4, 9] == 1


def test_plan_occupancy_removes_the_reveal_notch_of_an_open_door():
    # all points: room 40x60 px plus a door reveal sticking out 4 px below the door tops
    full = np.zeros((60, 90), np.int32)
    full[10:50, 10:70] = 5
    full[20:30, 70:74] = 5  # reveal + what is seen through the door
    high = np.zeros_like(full)
    high[10:50, 10:70] = 2  # ceiling-level points: the room only (door header is continuous)
    high[20:30, 75:80] = 1  # the next room's ceiling seen through the door, a wall thickness away
    img, used = plan_occupancy(full, high, coarse=2)
    assert used
    assert not img[20:30, 70:74].any()
    assert img[10:50, 10:70].all()


def test_column_fill_closes_sparse_side_views_but_keeps_a_stepped_profile():
    img = np.zeros((10, 6), bool)
    img[0, :] = True  # floor row
    img[[9, 9, 9], [0, 1, 2]] = True  # high ceiling on the left
    img[6, 3:] = True  # lower ceiling on the right
    img[4, 1] = True  # a stray wall point in between
    out = column_fill(img)
    assert out[:, :3].all() and out[:7, 3:].all() and not out[7:, 3:].any()


@pytest.mark.parametrize("plane", ["XY", "YZ", "XZ"])
def test_project_many_counts_what_project_counts_on_the_filtered_points(plane):
    from pcrecon.manhattan.projection import project_many

    rng = np.random.default_rng(7)
    P = rng.uniform(-1, 6, (300_000, 3))
    P[:50] = np.round(P[:50], 2)  # points on pixel edges and on the box faces
    lo, hi = np.zeros(3), np.array([5.0, 4.0, 3.0])
    box_lo, box_hi = np.array([0.5, 0.0, 0.2]), np.array([4.0, 3.5, 3.0])
    got = project_many(P, [dict(plane=plane, grid=0.01, lo=lo, hi=hi),
                           dict(plane=plane, grid=0.037, lo=lo, hi=hi, box_lo=box_lo, box_hi=box_hi, zmin=1.0)])
    inside = np.all((P >= lo) & (P <= hi), axis=1)
    want = project(P[inside], plane, 0.01, lo, hi)
    sub = np.all((P >= box_lo) & (P <= box_hi), axis=1) & inside & (P[:, 2] > 1.0)
    want2 = project(P[sub], plane, 0.037, lo, hi)
    for (c, o), (wc, wo) in zip(got, (want, want2)):
        np.testing.assert_array_equal(c, wc)
        np.testing.assert_array_equal(o, wo)
    assert got[0][0].sum() == inside.sum() and got[1][0].sum() == sub.sum() > 0


def test_project_many_reads_coordinate_columns_like_the_point_array():
    from pcrecon.manhattan.projection import project_many

    rng = np.random.default_rng(8)
    P = rng.uniform(-1, 6, (200_000, 3))
    rq = [dict(plane="YZ", grid=0.02, lo=np.zeros(3), hi=np.array([5.0, 4.0, 3.0]))]
    (a, oa), = project_many(P, rq)
    (b, ob), = project_many(tuple(np.ascontiguousarray(P[:, k]) for k in range(3)), rq)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(oa, ob)


def test_plan_occupancy_with_a_ceiling_image_beside_the_silhouette_keeps_the_silhouette():
    """The ceiling-level image's largest piece lies beside the all-points silhouette (a 60 m corridor
    whose far ceiling is rings apart, tuning seed 6): the plain silhouette, not "no points fall into
    the room's extent"."""
    from pcrecon.manhattan.projection import plan_occupancy

    counts = np.zeros((40, 200), dtype=np.int64)
    counts[10:30, 5:120] = 5
    high = np.zeros_like(counts)
    high[12:28, 150:195] = 9  # (a piece of its own, away from the silhouette)
    img, used_high = plan_occupancy(counts, high, 0.05, 1)
    assert not used_high and img[10:30, 5:120].all() and not img[:, 130:].any()
