"""Tests of pcrecon.export.plan: a PNG with the projections and the model drawn over them."""

import numpy as np
import pytest

from pcrecon.export.plan import COLOURS, write_plan
from models import box_model as _box_model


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
