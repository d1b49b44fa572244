"""Tests of pcrecon.export.plan: a PNG with the projections and the model drawn over them."""

import numpy as np
import pytest

from pcrecon.export.plan import COLOURS, write_plan


def _box_model(offset=(500000.0, 5400000.0, 120.0), with_openings=True, rotation=0.3):
    """A 5 x 4 x 3 m room (pose frame [0,5]x[0,4]x[0,3]) with a door and a window, by hand."""
    import trimesh

    from pcrecon.model import BuildingModel, Cuboid, Level, Mesh, Opening, Projection, WallFace

    pivot = np.array([2.0, -1.0, 0.0])
    c, s = np.cos(rotation), np.sin(rotation)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def local(p):  # pose-normalised -> local, inverse of R @ (p - pivot)
        return np.asarray(p, float) @ R + pivot

    box = trimesh.creation.box(bounds=[[0, 0, 0], [5, 4, 3]])
    solid = Mesh(local(box.vertices), np.asarray(box.faces, dtype=np.int64))
    corners = local([[x, y, z] for x in (0, 5) for y in (0, 4) for z in (0, 3)])
    # walls: south (y=0, normal +y, runs along -x), east, north, west
    walls = []
    for wid, (p0, p1, n) in enumerate([((5, 0), (0, 0), (0, 1, 0)), ((5, 4), (5, 0), (-1, 0, 0)),
                                        ((0, 4), (5, 4), (0, -1, 0)), ((0, 0), (0, 4), (1, 0, 0))]):
        q = [[*p0, 0], [*p1, 0], [*p1, 3], [*p0, 3]]
        walls.append(WallFace(wid, local(q), np.asarray(n, float) @ R))
    openings = []
    if with_openings:
        door = [[3.9, 0, 0], [3.0, 0, 0], [3.0, 0, 2.1], [3.9, 0, 2.1]]
        win = [[5, 1.0, 0.9], [5, 2.5, 0.9], [5, 2.5, 2.1], [5, 1.0, 2.1]]
        openings = [Opening("door", 0, local(door)), Opening("window", 1, local(win))]
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            pa, pb = corners[a], corners[b]
            qa, qb = (pa - pivot) @ R.T, (pb - pivot) @ R.T
            if np.sum(np.abs(qa - qb) > 1e-9) == 1:
                edges.append((pa, pb))
    kinds = ["room"] * len(edges)
    for op in openings:
        cc = np.asarray(op.corners)
        for k in range(4):
            edges.append((cc[k], cc[(k + 1) % 4]))
            kinds.append(op.kind)
    img = np.zeros((40, 50), bool)
    img[2:38, 2:48] = True
    projs = (
        Projection("XY", img, np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]]),
                   np.array([[0, 0], [5, 0], [5, 4], [0, 4.0]])),
        Projection("XZ", img[:30], np.array([-0.25, -0.2]), 0.11, np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]]),
                   np.array([[0, 0], [5, 0], [5, 3], [0, 3.0]])),
        Projection("YZ", img[:30, :40], np.array([-0.2, -0.2]), 0.11, np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]]),
                   np.array([[0, 0], [4, 0], [4, 3], [0, 3.0]])),
    )
    return BuildingModel(
        solid=solid,
        cuboids=(Cuboid(np.zeros(3), np.array([5.0, 4.0, 3.0])),),
        rotation=rotation,
        pivot=pivot,
        corners=corners,
        wall_faces=tuple(walls),
        openings=tuple(openings),
        levels=(Level("floor", 0.0, (local([[0, 0, 0], [5, 0, 0], [5, 4, 0], [0, 4, 0]]),)),
                Level("ceiling", 3.0, (local([[0, 0, 3], [5, 0, 3], [5, 4, 3], [0, 4, 3]]),))),
        wireframe=np.array(edges, dtype=float),
        wireframe_kinds=np.array(kinds),
        offset=np.asarray(offset, float),
        crs="EPSG:25832",
        parameters={"grid_xy": 0.02, "wall_buffer": 0.2, "openings": {"grid": {0: 0.0225}}},
        stats={"timing": {"pose": 0.0123456789, "csg": 0.5}, "points": {"input": 1234567, "virtual": 4567}},
        projections=projs,
    )


def _pixels_of(img, hex_colour, tol=0.06):
    rgb = np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)]) / 255.0
    return int((np.abs(img[..., :3] - rgb).max(axis=-1) < tol).sum())


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    import matplotlib.image as mpimg

    d = tmp_path_factory.mktemp("plan")
    write_plan(d / "plan.png", _box_model())
    write_plan(d / "bare.png", _box_model(with_openings=False))
    return d, mpimg.imread(d / "plan.png"), mpimg.imread(d / "bare.png")


def test_plan_is_a_png_of_the_expected_size_and_nothing_else_is_left(plans):
    d, img, _ = plans
    assert img.shape[:2] == (1100, 1540)  # 14 x 10 inches at 110 dpi
    assert sorted(p.name for p in d.iterdir()) == ["bare.png", "plan.png"]


def test_doors_and_windows_are_drawn_in_their_colours(plans):
    _, img, bare = plans
    assert _pixels_of(img, COLOURS["door"]) > 100
    assert _pixels_of(img, COLOURS["window"]) > 100
    assert _pixels_of(bare, COLOURS["door"]) == 0
    assert _pixels_of(bare, COLOURS["window"]) == 0


def test_boundary_polygon_and_wireframe_are_drawn(plans):
    _, img, _ = plans
    assert _pixels_of(img, COLOURS["polygon"], tol=0.15) > 2000  # under the black wireframe
    assert _pixels_of(img, COLOURS["room"], tol=0.1) > 500


def test_the_model_is_drawn_in_the_pose_frame_over_the_projection(tmp_path):
    """The solid, rotated by 0.3 rad in the local frame, must land axis-aligned on the XY panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pcrecon.export.plan import to_pose

    model = _box_model(rotation=0.3)
    pose = to_pose(np.asarray(model.solid.vertices), model.rotation, model.pivot)
    np.testing.assert_allclose(pose.min(axis=0), [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(pose.max(axis=0), [5, 4, 3], atol=1e-9)
    write_plan(tmp_path / "p.png", model)
    plt.close("all")


def test_a_model_without_projections_still_gets_a_plan(tmp_path):
    from dataclasses import replace

    write_plan(tmp_path / "p.png", replace(_box_model(), projections=()))
    assert (tmp_path / "p.png").stat().st_size > 10_000
