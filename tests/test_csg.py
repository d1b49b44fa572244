"""CSG of the plane solids, and the wireframe / faces / levels derived from it."""

import numpy as np
import pytest

from pcrecon.manhattan.csg import cell_solid, interior_solid
from pcrecon.manhattan.primitives import extrude, polygon_to_rectangles
from pcrecon.manhattan.wireframe import feature_edges, levels, solid_corners, wall_faces

# Office-like: plan L (x<2: y up to 2.2; x>=2: y up to 2.8), ceiling 2.7 for x<2, 3.2 beyond.
XY = np.array([(0, 0), (5, 0), (5, 2.8), (2, 2.8), (2, 2.2), (0, 2.2)], float)
YZ = np.array([(0, 0), (2.8, 0), (2.8, 3.2), (0, 3.2)], float)
XZ = np.array([(0, 0), (5, 0), (5, 3.2), (2, 3.2), (2, 2.7), (0, 2.7)], float)
LO, HI = np.array([-1, -1, -1.0]), np.array([6, 4, 4.0])


def _solid():
    polys = {"XY": XY, "YZ": YZ, "XZ": XZ}
    miss = {"XY": 2, "YZ": 0, "XZ": 1}
    per = {k: extrude(polygon_to_rectangles(v), k, LO[miss[k]], HI[miss[k]]) for k, v in polys.items()}
    ext = {k: (LO[miss[k]], HI[miss[k]]) for k in polys}
    return interior_solid(per, polys, ext), per


def test_intersection_of_the_three_plane_solids_has_the_true_volume():
    mesh, per = _solid()
    true = 2 * 2.2 * 2.7 + 3 * 2.8 * 3.2
    assert mesh.volume == pytest.approx(true, rel=1e-9)
    xs, ys, zs = np.array([-1, 0, 2, 5, 6.0]), np.array([-1, 0, 2.2, 2.8, 4.0]), np.array([-1, 0, 2.7, 3.2, 4.0])
    cells = cell_solid(xs, ys, zs, per)
    vol = sum(np.prod([xs[i + 1] - xs[i], ys[j + 1] - ys[j], zs[k + 1] - zs[k]]) for i, j, k in np.argwhere(cells))
    assert vol == pytest.approx(true)


def test_cuboid_union_and_prism_agree():
    mesh_prism, per = _solid()
    mesh_union = interior_solid(per)
    assert mesh_union.volume == pytest.approx(mesh_prism.volume, rel=1e-9)


def test_the_solid_is_closed_and_every_edge_has_two_triangles():
    mesh, _ = _solid()
    f = np.asarray(mesh.faces)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all()


def test_corners_are_exactly_the_vertices_where_three_orientations_meet():
    mesh, _ = _solid()
    c = solid_corners(mesh)
    expected = {(0, 0, 0), (0, 0, 2.7), (0, 2.2, 0), (0, 2.2, 2.7), (2, 0, 2.7), (2, 0, 3.2), (2, 2.2, 0),
                (2, 2.2, 2.7), (2, 2.8, 0), (2, 2.8, 3.2), (5, 0, 0), (5, 0, 3.2), (5, 2.8, 0), (5, 2.8, 3.2)}
    assert {tuple(np.round(x, 9)) for x in c} == expected


def test_wireframe_edges_are_maximal_segments_where_the_normal_changes():
    mesh, _ = _solid()
    e = feature_edges(mesh)
    total = np.linalg.norm(e[:, 1] - e[:, 0], axis=1).sum()
    # 21 edges: floor outline (6), lower ceiling outline (4), upper ceiling (4), 7 vertical
    # (4 room corners, the plan step's concave corner, its outer corner and the riser end);
    # the riser and the wall above the plan step are coplanar, so no edge between them
    floor = 5 + 2.8 + 3 + 0.6 + 2 + 2.2
    lower = 2.2 + 2 + 2 + 2.2
    upper = 2 * (3 + 2.8)
    vertical = 2.7 + 2.7 + 3.2 + 3.2 + 3.2 + 2.7 + 0.5
    assert len(e) == 21
    assert total == pytest.approx(floor + lower + upper + vertical)


def test_wall_faces_are_rectangles_with_inward_normals_and_l_shaped_walls_are_split():
    mesh, _ = _solid()
    faces = wall_faces(mesh)
    area = sum(f.width * f.height for f in faces)
    true_area = 2.2 * 2.7 + 2.8 * 3.2 + 2 * 2.7 + 3 * 3.2 + 2 * 2.7 + 0.6 * 2.7 + 3 * 3.2 + 2.2 * 0.5 + 0.6 * 0.5
    assert area == pytest.approx(true_area)
    for f in faces:
        c = np.asarray(f.corners)
        centre = c.mean(axis=0)
        inside = centre + 0.01 * np.asarray(f.normal)
        assert 0 < inside[0] < 5 and 0 < inside[1] < 2.8
        assert c[0, 2] == c[1, 2] < c[2, 2] == c[3, 2]  # BL, BR, TR, TL
        # counter-clockwise seen from inside: (BR - BL) x (TL - BL) points to the viewer
        assert np.dot(np.cross(c[1] - c[0], c[3] - c[0]), f.normal) > 0
    # the wall x = 2 (riser of the ceiling and the plan step) is L-shaped -> 2 rectangles
    assert sum(1 for f in faces if abs(f.corners[0][0] - 2) < 1e-9 and abs(f.corners[1][0] - 2) < 1e-9) == 2


def test_levels_give_one_floor_and_two_ceilings():
    mesh, _ = _solid()
    lv = levels(mesh)
    assert [(x.kind, x.elevation) for x in lv] == [("floor", 0.0), ("ceiling", 2.7), ("ceiling", 3.2)]
    areas = []
    for x in lv:
        (p,) = x.polygons
        xy = p[:, :2]
        a = 0.5 * (np.dot(xy[:, 0], np.roll(xy[:, 1], -1)) - np.dot(np.roll(xy[:, 0], -1), xy[:, 1]))
        areas.append(a)
    assert areas == pytest.approx([2 * 2.2 + 3 * 2.8, 2 * 2.2, 3 * 2.8])  # positive: counter-clockwise
