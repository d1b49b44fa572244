"""Tests of pcrecon.export.plan: a PNG with the projections and the model drawn over them."""

from dataclasses import replace

import cv2
import numpy as np
import pytest

from pcrecon.export.plan import COLOURS, layout, render_plan, to_pose, write_plan
from models import box_model as _box_model


def _rgb(hex_colour):
    return np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])


def _mask_of(img, hex_colour, tol=0.06):
    return np.abs(img[..., :3].astype(float) / 255.0 - _rgb(hex_colour) / 255.0).max(axis=-1) < tol


def _pixels_of(img, hex_colour, tol=0.06):
    return int(_mask_of(img, hex_colour, tol).sum())


def _read(path):
    bgr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert bgr is not None and bgr.dtype == np.uint8 and bgr.ndim == 3
    return bgr[..., ::-1]  # RGB


def _offset_boundary_model():
    """The box model with an XY boundary traced 0.5 m inside the polygon, so it shows on its own."""
    model = _box_model()
    b = np.array([[0.5, 0.5], [4.5, 0.5], [4.5, 3.5], [0.5, 3.5]])
    projs = tuple(replace(p, boundary=b) if p.plane == "XY" else p for p in model.projections)
    return replace(model, projections=projs)


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    write_plan(d / "plan.png", _box_model())
    write_plan(d / "bare.png", _box_model(with_openings=False))
    return d, _read(d / "plan.png"), _read(d / "bare.png")


def test_plan_is_a_png_of_the_expected_size_and_nothing_else_is_left(plans):
    d, img, _ = plans
    assert img.shape == (1100, 1540, 3)  # 14 x 10 inches at 110 dpi
    assert (d / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in d.iterdir()) == ["bare.png", "plan.png"]


def test_the_png_holds_exactly_the_rendered_image_and_is_deterministic(plans, tmp_path):
    d, img, _ = plans
    np.testing.assert_array_equal(img, render_plan(_box_model())[..., ::-1])
    write_plan(tmp_path / "again.png", _box_model())
    assert (tmp_path / "again.png").read_bytes() == (d / "plan.png").read_bytes()


def test_the_png_encoder_is_lossless_for_any_image_and_readers(rng):
    # (plan.py writes its PNG itself; OpenCV and Pillow must read back the exact pixels)
    import io

    from PIL import Image

    from pcrecon.export.plan import _png

    for h, w in ((1, 1), (7, 13), (300, 201)):
        bgr = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        data = _png(bgr)
        np.testing.assert_array_equal(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED), bgr)
        with Image.open(io.BytesIO(data)) as im:
            assert im.mode == "RGB" and im.size == (w, h)
            np.testing.assert_array_equal(np.asarray(im), bgr[..., ::-1])


def test_dpi_scales_the_image(tmp_path):
    write_plan(tmp_path / "p.png", _box_model(), dpi=55)
    assert _read(tmp_path / "p.png").shape == (550, 770, 3)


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


def _near(mask, uv, r=2):
    u, v = int(round(uv[0])), int(round(uv[1]))
    return bool(mask[v - r : v + r + 1, u - r : u + r + 1].any())


def test_the_traced_boundary_is_drawn_where_it_lies_and_nowhere_else(tmp_path):
    model = _offset_boundary_model()
    write_plan(tmp_path / "p.png", model)
    img = _read(tmp_path / "p.png")
    _, panels, _ = layout(model)
    xy = panels["XY"]
    orange = _mask_of(img, COLOURS["boundary"])
    # every sampled point of the known boundary rectangle has boundary-coloured pixels next to it
    b = np.array([[0.5, 0.5], [4.5, 0.5], [4.5, 3.5], [0.5, 3.5], [0.5, 0.5]])
    samples = np.vstack([np.linspace(b[k], b[k + 1], 25) for k in range(4)])
    assert all(_near(orange, uv) for uv in xy.px(samples))
    # ... and nowhere else in the XY panel: every orange pixel there lies on that rectangle
    x0, y0, x1, y1 = xy.box
    vv, uu = np.nonzero(orange[y0 : y1 + 1, x0 : x1 + 1])
    assert len(vv) > 4 * 25
    (u0, v0), (u1, v1) = xy.px([0.5, 3.5]) - [x0, y0], xy.px([4.5, 0.5]) - [x0, y0]
    d = np.minimum.reduce([np.abs(uu - u0), np.abs(uu - u1), np.abs(vv - v0), np.abs(vv - v1)])
    assert d.max() <= 2
    assert ((uu >= u0 - 2) & (uu <= u1 + 2) & (vv >= v0 - 2) & (vv <= v1 + 2)).all()


def test_the_polygon_and_the_occupancy_image_are_drawn_in_the_plane_frame(plans):
    _, img, _ = plans
    _, panels, _ = layout(_box_model())
    blue = _mask_of(img, COLOURS["polygon"], tol=0.15)
    grey = _mask_of(img, COLOURS["occupied"], tol=0.02)
    for plane, (w, h) in {"XY": (5, 4), "XZ": (5, 3), "YZ": (4, 3)}.items():
        pn = panels[plane]
        # polygon corners (0,0)..(w,h): blue where the wireframe does not cover it (edge midpoints
        # are covered by the black wireframe, so look a little inside along the edge)
        for p in ([0.3 * w, 0], [w, 0.15 * h], [0.7 * w, h], [0, 0.85 * h]):  # clear of the openings
            assert _near(blue, pn.px(p), r=3), (plane, p)
        # occupancy image: pixels 2..47 (x) and 2..37 (y) of 0.11 m from origin (-0.25, -0.2) -> grey
        assert grey[tuple(np.rint(pn.px([0.5, 0.5])[::-1]).astype(int))]
        # outside the occupied pixels (left of x = -0.25 + 2 * 0.11): white or grid
        u, v = np.rint(pn.px([-0.24, 0.5])).astype(int)
        assert not grey[v, u]


def test_the_model_is_drawn_in_the_pose_frame_over_the_projection(tmp_path):
    """The solid, rotated by 0.3 rad in the local frame, must land axis-aligned on the XY panel."""
    model = _box_model(rotation=0.3)
    pose = to_pose(np.asarray(model.solid.vertices), model.rotation, model.pivot)
    np.testing.assert_allclose(pose.min(axis=0), [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(pose.max(axis=0), [5, 4, 3], atol=1e-9)
    bare = replace(model, projections=())  # only the model is drawn: black lines of the wireframe
    img = render_plan(bare)[..., ::-1]
    _, panels, _ = layout(bare)
    black = _mask_of(img, COLOURS["room"], tol=0.1)
    xy = panels["XY"]
    # edges of the axis-aligned 5 x 4 rectangle, not of a rotated one
    for p in ([2.5, 0], [5, 3.0], [2.5, 4], [0, 2], [0.2, 0], [5, 3.8]):
        assert _near(black, xy.px(p), r=1), p
    assert not _near(black, xy.px([2.5, 2.0]), r=10)


def test_a_model_without_projections_still_gets_a_plan(tmp_path):
    write_plan(tmp_path / "p.png", replace(_box_model(), projections=()))
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_a_big_projection_is_downsampled_to_the_panel(tmp_path):
    """A 2000 x 2500 occupancy image (2.2 mm grid) is area-averaged to the panel's size.

    (How fast is measured by bench/bench_writers.py, not here.)
    """
    model = _box_model()
    big = np.zeros((2000, 2500), bool)
    big[100:1900, 100:2400] = True
    projs = tuple(replace(p, image=big, grid=0.0022) if p.plane == "XY" else p for p in model.projections)
    model = replace(model, projections=projs)
    write_plan(tmp_path / "p.png", model)
    img = _read(tmp_path / "p.png")
    assert img.shape == (1100, 1540, 3)
    _, panels, _ = layout(model)
    assert _mask_of(img, COLOURS["occupied"], tol=0.02)[tuple(np.rint(panels["XY"].px([1.0, 1.0])[::-1]).astype(int))]


def test_the_plan_needs_no_matplotlib(tmp_path):
    """matplotlib costs seconds per plan (import and rendering); OpenCV draws it in milliseconds."""
    import subprocess
    import sys
    from pathlib import Path

    tests = Path(__file__).resolve().parent
    code = ("import sys; sys.path.insert(0, sys.argv[2]); from models import box_model; "
            "from pcrecon.export.plan import write_plan; write_plan(sys.argv[1], box_model()); "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "p.png"), str(tests)], check=True,
                         timeout=120, capture_output=True, text=True).stdout
    assert out.strip().splitlines()[-1] == "False"
    assert (tmp_path / "p.png").stat().st_size > 10_000
