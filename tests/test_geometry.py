"""pcrecon.geometry against ground truth and against the copies it replaced (issue 20).

The replaced implementations are kept here, verbatim in substance, as oracles: the shared
function must give what each caller got before (or what it documents where it differs).
"""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.errors import InvalidParameter, ReconstructionError


# ------------------------------------------------------------------ polygons
def _old_toeboard_rectangle(xy):
    # scaffold/toeboards.min_area_rectangle before the shared one
    from scipy.spatial import ConvexHull

    hull = xy[ConvexHull(xy).vertices]
    e = np.roll(hull, -1, axis=0) - hull
    best = None
    for a in np.unique(np.mod(np.arctan2(e[:, 1], e[:, 0]), np.pi / 2)):
        R = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        r = hull @ R.T
        lo, hi = r.min(axis=0), r.max(axis=0)
        if best is None or np.prod(hi - lo) < best[0]:
            best = (np.prod(hi - lo), a, lo, hi)
    return best


@pytest.mark.parametrize("seed", range(5))
def test_min_area_rectangle_matches_the_replaced_toeboard_copy(seed):
    from pcrecon.geometry.polygons import min_area_rectangle

    rng = np.random.default_rng(seed)
    a = rng.uniform(-np.pi, np.pi)
    p = rng.random((300, 2)) * [rng.uniform(0.5, 3), rng.uniform(0.1, 0.4)]
    q = p @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    area, ang, lo, hi = _old_toeboard_rectangle(q)
    r = min_area_rectangle(q)
    assert r.area == pytest.approx(area, rel=1e-9)
    assert np.sort(r.size) == pytest.approx(np.sort(hi - lo), rel=1e-9)
    d = np.mod(-r.angle - ang, np.pi / 2)  # the toeboard used the negated angle, modulo a quarter turn
    assert min(d, np.pi / 2 - d) < 1e-9


def test_min_area_rectangle_refuses_collinear_points():
    from pcrecon.geometry.polygons import min_area_rectangle

    with pytest.raises(ReconstructionError):
        min_area_rectangle(np.c_[np.arange(5.0), 2 * np.arange(5.0)])


def test_points_in_polygon_agrees_with_the_even_odd_test_off_the_boundary_and_holds_it():
    from matplotlib.path import Path as MplPath
    from shapely.geometry import Polygon

    from pcrecon.geometry.polygons import points_in_polygon

    L = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    xy = np.random.default_rng(3).uniform(-0.5, 2.5, (20000, 2))
    on = Polygon(L).boundary.distance(__import__("shapely").points(xy)) < 1e-9
    ours = points_in_polygon(xy, L)
    assert np.array_equal(ours[~on], MplPath(L).contains_points(xy)[~on])
    assert 5000 < ours.sum() < 15000
    # vertices and edges count as inside, unless boundary=False
    assert points_in_polygon(L, L).all()
    assert not points_in_polygon(L, Polygon(L), boundary=False).any()


def test_to_pose_takes_any_leading_shape_and_is_the_rotation_about_the_pivot():
    from pcrecon.geometry.transforms import from_pose, rotation_matrix, to_pose

    p = np.random.default_rng(0).normal(size=(4, 2, 3))
    piv = np.array([1.0, -2.0, 0.5])
    got = to_pose(p, 0.4, piv)
    assert got.shape == (4, 2, 3)
    np.testing.assert_allclose(got, (p - piv) @ rotation_matrix(0.4).T, atol=1e-12)
    np.testing.assert_allclose(from_pose(got, 0.4, piv), p, atol=1e-12)


def _old_shoelace(p):
    # building.model.polygon_area before the shared one (the three _ccw copies called it)
    p = np.asarray(p, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _old_ccw_obj(p):  # export/obj_building._ccw
    p = np.asarray(p, float).reshape(-1, 2)
    return p if _old_shoelace(p) > 0 else p[::-1]


def _old_ccw_ifc(poly):  # export/ifc_building._ccw
    p = np.asarray(poly, float)[:, :2]
    return p if _old_shoelace(p) > 0 else p[::-1]


def _old_ccw_walls(p):  # synth/building_walls._ccw
    p = np.asarray(p, float)
    return p if _old_shoelace(p) > 0 else p[::-1].copy()


def test_polygon_area_is_the_signed_area_of_known_shapes():
    from pcrecon.geometry.polygons import polygon_area

    rect = np.array([[1.0, 2.0], [4.0, 2.0], [4.0, 4.5], [1.0, 4.5]])  # 3 x 2.5, counter-clockwise
    assert polygon_area(rect) == pytest.approx(7.5)
    assert polygon_area(rect[::-1]) == pytest.approx(-7.5)
    tri = np.array([[0.0, 0.0, 9.0], [2.0, 0.0, 9.0], [0.0, 3.0, 9.0]])  # z is ignored
    assert polygon_area(tri) == pytest.approx(3.0)
    assert polygon_area([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]) == 0.0


@pytest.mark.parametrize("seed", range(5))
def test_counter_clockwise_gives_what_each_replaced_copy_gave(seed):
    from pcrecon.geometry.polygons import counter_clockwise, polygon_area

    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 7))
    star = np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(1, 5, (7, 1)) + rng.uniform(-1e5, 1e5, 2)
    cases = [star, star[::-1], star[:2], star[:1], np.zeros((0, 2)), np.repeat(star[:1], 3, 0),
             [[0, 0], [1, 0], [2, 0]], [[0, 0], [1, 1], [1, 0], [0, 1]], [[0, 0], [np.nan, 0], [1, 1]]]
    for c in cases:
        got = counter_clockwise(c)
        assert got.dtype == np.float64 and got.flags.c_contiguous
        for old in (_old_ccw_obj, _old_ccw_ifc, _old_ccw_walls):
            np.testing.assert_array_equal(got, old(c))
    assert polygon_area(counter_clockwise(star[::-1])) > 0
    np.testing.assert_array_equal(counter_clockwise(star[::-1]), star)


def test_counter_clockwise_takes_the_plan_of_3d_rings_copies_and_refuses_other_shapes():
    from pcrecon.geometry.polygons import counter_clockwise

    cw = np.array([[0.0, 0.0, 3.0], [0.0, 1.0, 3.0], [1.0, 1.0, 3.0], [1.0, 0.0, 3.0]])
    np.testing.assert_array_equal(counter_clockwise(cw), cw[::-1, :2])
    ccw = cw[::-1, :2].copy()
    out = counter_clockwise(ccw)
    out[0] = 99.0  # a copy: the caller's footprint is not changed through it
    assert ccw[0, 0] == 1.0
    for bad in ([0.0, 0.0, 1.0, 1.0], np.zeros((3, 1))):
        with pytest.raises(InvalidParameter):
            counter_clockwise(bad)


# ------------------------------------------------------------------ graphs
def test_components_label_the_islands_of_a_graph_in_order_of_their_lowest_node():
    from pcrecon.geometry.graphs import components

    n, lab = components(7, np.array([[5, 6], [0, 2], [2, 4]]))
    assert n == 4
    assert lab.tolist() == [0, 1, 0, 2, 0, 3, 3]
    assert components(3, np.zeros((0, 2), int))[1].tolist() == [0, 1, 2]


def test_face_components_split_a_mesh_into_its_vertex_connected_parts():
    from pcrecon.geometry.graphs import face_components
    from pcrecon.geometry.meshes import box_mesh, merge_meshes

    v, f = merge_meshes([box_mesh([0, 0, 0], [1, 1, 1]), box_mesh([3, 0, 0], [4, 1, 1])])
    parts = face_components(f[::-1], len(v))  # the second box's triangles come first
    assert [len(p) for p in parts] == [12, 12]
    assert parts[0].min() >= 8 and parts[1].max() < 8


# ------------------------------------------------------------------ grids
def test_pack_raises_instead_of_clipping_and_unpack_inverts_it():
    from pcrecon.geometry.grids import pack, unpack

    k = np.array([[-(1 << 20), 0, (1 << 20) - 1], [3, -7, 12]])
    np.testing.assert_array_equal(unpack(pack(k)), k)
    with pytest.raises(InvalidParameter):
        pack(np.array([[1 << 20, 0, 0]]))


def _old_occupied(scan, design, cell, dilate):
    # deviation/extract.occupied_mask before the shared packer (it clipped keys at 2^21)
    def keys(xyz, origin):
        k = np.clip(np.floor((xyz - origin) / cell).astype(np.int64) + (1 << 20), 0, (1 << 21) - 1)
        return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]

    origin = np.floor(design.min(axis=0) / cell) * cell - 4 * cell
    r = np.arange(-dilate, dilate + 1)
    off = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    kd = np.unique(np.floor((design - origin) / cell).astype(np.int64), axis=0)
    allk = np.clip((kd[:, None, :] + off[None]).reshape(-1, 3) + (1 << 20), 0, (1 << 21) - 1)
    occ = np.unique((allk[:, 0] << 42) | (allk[:, 1] << 21) | allk[:, 2])
    ks = keys(scan, origin)
    return occ[np.clip(np.searchsorted(occ, ks), 0, len(occ) - 1)] == ks


def test_occupied_mask_matches_the_replaced_copy_and_refuses_a_design_it_cannot_key():
    from pcrecon.deviation.extract import occupied_mask

    rng = np.random.default_rng(1)
    design = rng.uniform(0, 5, (3000, 3))
    scan = np.vstack([rng.uniform(-2, 7, (5000, 3)), [[1e6, 0, 0]]])  # one point 1000 km away
    for dilate in (0, 1):
        got = occupied_mask(scan, design, cell=0.2, dilate=dilate)
        np.testing.assert_array_equal(got, _old_occupied(scan, design, 0.2, dilate))
    assert not got[-1]
    with pytest.raises(InvalidParameter):
        occupied_mask(scan, np.array([[0.0, 0, 0], [1e6, 0, 0]]), cell=0.2)


# ------------------------------------------------------------------ neighbourhoods
def test_neighbourhood_pca_is_the_eigen_decomposition_of_each_neighbourhood_covariance():
    from pcrecon.geometry.neighbourhoods import knn, knn_tree, neighbourhood_pca

    rng = np.random.default_rng(2)
    p = np.c_[rng.uniform(0, 1, (500, 2)), 0.001 * rng.normal(size=500)]  # a noisy plane z = 0
    _, idx = knn(knn_tree(p), p, 12)
    w, v = neighbourhood_pca(p, idx, chunk=64)
    for i in (0, 99, 499):
        c = np.cov(p[idx[i]].T, bias=True)
        np.testing.assert_allclose(w[i], np.linalg.eigvalsh(c), atol=1e-15)
    assert np.median(np.abs(v[:, 2, 0])) > 0.99  # the normal (smallest eigenvalue) is z



@pytest.mark.parametrize("engine", ["scipy", "open3d"])
def test_outlier_filter_takes_read_only_points_and_drops_the_far_ones(engine):
    # a PointCloud's xyz is read-only; Open3D's Vector3dVector refuses such an array
    from pcrecon.geometry.neighbourhoods import statistical_outlier_mask

    rng = np.random.default_rng(4)
    plane = np.c_[rng.uniform(0, 2, (3000, 2)), rng.normal(0, 0.002, 3000)]
    far = np.array([[0.5, 0.5, 1.0], [1.5, 1.5, -1.0], [1.0, 0.2, 2.0]])
    xyz = np.r_[plane, far]
    ro = xyz.copy()
    ro.flags.writeable = False
    keep = statistical_outlier_mask(ro, k=8, std_ratio=2.0, engine=engine)
    assert keep.shape == (len(xyz),) and not keep[3000:].any() and keep[:3000].mean() > 0.95
    np.testing.assert_array_equal(keep, statistical_outlier_mask(xyz, k=8, std_ratio=2.0, engine=engine))

# ------------------------------------------------------------------ meshes, OBJ
def test_obj_lines_write_named_objects_with_one_based_polygons():
    from pcrecon.io.obj import obj_lines

    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.5]])
    tri = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]])
    text = "".join(obj_lines([("a", quad, [(0, 1, 2, 3)]), (None, tri, [(0, 1, 2)]), ("b", tri, [(2, 1, 0)])],
                             comments=["hello"], decimals=2, tags=("o", "g")))
    assert text == ("# hello\no a\ng a\n"
                    "v 0.00 0.00 0.00\nv 1.00 0.00 0.00\nv 1.00 1.00 0.00\nv 0.00 1.00 0.50\nf 1 2 3 4\n"
                    "v 0.00 0.00 1.00\nv 1.00 0.00 1.00\nv 0.00 1.00 1.00\nf 5 6 7\n"
                    "o b\ng b\nv 0.00 0.00 1.00\nv 1.00 0.00 1.00\nv 0.00 1.00 1.00\nf 10 9 8\n")


@pytest.mark.parametrize("mesh", ["box", "hexahedron", "tube", "cylinder"])
def test_closed_primitives_face_outwards_and_enclose_their_volume(mesh):
    from pcrecon.geometry import meshes as m

    if mesh == "box":
        (v, f), vol = m.box_mesh([0, 0, 0], [1, 2, 3]), 6.0
    elif mesh == "hexahedron":
        c = np.array([[i, j, k] for i in (0, 2.0) for j in (0, 1.0) for k in (0, 0.5)])
        (v, f), vol = m.hexahedron_mesh(c), 1.0
    elif mesh == "tube":
        (v, f), vol = m.tube_mesh([0, 0, 0], [1, 1, 1], 0.1, sides=64), np.pi * 0.01 * np.sqrt(3)
    else:
        (v, f), vol = m.cylinder_mesh([0, 0, 0], 0.5, 2.0, 64), np.pi * 0.25 * 2
    t = v[np.asarray(f)]
    signed = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6
    assert signed == pytest.approx(vol, rel=0.01)  # positive: triangles face outwards


# ------------------------------------------------------------------ fitting
def test_one_point_to_plane_step_recovers_a_small_rigid_motion_between_three_planes():
    from pcrecon.geometry.fitting import apply, point_to_plane_system, se3, solve_damped

    rng = np.random.default_rng(4)
    n = np.repeat(np.eye(3), 200, axis=0)  # points on the planes x = 0, y = 0, z = 0
    p = rng.uniform(-1, 1, (600, 3)) * (1 - n)
    T = se3(np.array([0.002, -0.001, 0.003]), np.array([0.01, -0.02, 0.005]))
    q = apply(np.linalg.inv(T), p)  # moved off the planes; the fit must move them back
    r = -np.einsum("ij,ij->i", q, n)  # signed distance to the plane through the origin along n
    x = solve_damped(*point_to_plane_system(q, n, r))
    np.testing.assert_allclose(se3(x[:3], x[3:]), T, atol=2e-5)


def test_weld_mesh_merges_nanometre_twins_and_drops_the_slivers_they_leave():
    from pcrecon.geometry.meshes import box_mesh, weld_mesh
    from pcrecon.model import Mesh

    v, f = box_mesh([0, 0, 0], [2, 1, 3])
    # a twin of vertex 0 a nanometre off, used by a sliver triangle and by one of the box's own
    v2 = np.vstack([v, v[0] + 1e-9])
    f2 = np.vstack([f, [[0, len(v), 1]]])
    f2[0] = np.where(f2[0] == 0, len(v), f2[0])
    w, g = weld_mesh(v2, f2)
    assert len(w) == len(v) and len(g) == len(f)
    assert Mesh(w, g).volume == pytest.approx(6.0)
    # every edge used by exactly two triangles again (a closed shell)
    e = np.sort(np.concatenate([g[:, [0, 1]], g[:, [1, 2]], g[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all()
    # vertices a millimetre apart are distinct walls' corners: kept
    w3, g3 = weld_mesh(np.vstack([v, v[0] + 1e-3]), np.vstack([f, [[0, len(v), 1]]]))
    assert len(w3) == len(v) + 1 and len(g3) == len(f) + 1
