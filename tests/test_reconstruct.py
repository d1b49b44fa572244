"""The whole Manhattan reconstruction on generated scans with exact ground truth.

Scenes from :mod:`pcrecon.synth`: 2-3 mm range noise, clutter, mixed-pixel outliers,
points seen through doors and windows (ground, facades, trees), arbitrary rotation
and offset.  Default parameters everywhere.  Coarse angular steps keep the suite fast
(the stairway needs 0.5 degrees: at 1 degree its upper risers are barely sampled).
"""

import numpy as np
import pytest

from pcrecon import synth
from pcrecon.errors import InvalidParameter, ReconstructionError
from pcrecon.manhattan.evaluate import surface_scores, wall_support
from pcrecon.manhattan.pose import fold_angle
from pcrecon.manhattan.reconstruct import reconstruct

STEPS = {"office": 1.0, "l_hallway": 1.0, "stairway": 0.5, "georef_room": 1.0}
_CACHE: dict = {}


def _run(name):
    if name not in _CACHE:
        cloud, gt = synth.scan(getattr(synth, name)(seed=0), seed=0, step_deg=STEPS[name])
        _CACHE[name] = (cloud, gt, reconstruct(cloud))
    return _CACHE[name]


@pytest.mark.parametrize("name", list(STEPS))
def test_every_true_corner_is_found_within_10_cm_without_spurious_corners(name):
    cloud, gt, model = _run(name)
    r = gt.match_corners(model.corners, tol=0.10)
    assert r["recall"] == 1.0
    assert r["precision"] == 1.0
    assert len(model.corners) == len(gt.corners)
    assert r["rmse"] <= 0.01


@pytest.mark.parametrize("name", list(STEPS))
def test_surfaces_are_complete_and_correct_at_5_cm(name):
    cloud, gt, model = _run(name)
    s = surface_scores(model.solid, gt.surface_points(0.02), tol=0.05)
    assert s["completeness"] >= 0.98
    assert s["correctness"] >= 0.98


@pytest.mark.parametrize("name", list(STEPS))
def test_rotation_is_the_inverse_of_the_scene_rotation_and_the_volume_is_right(name):
    cloud, gt, model = _run(name)
    assert abs(fold_angle(model.rotation + gt.rotation)) < np.deg2rad(0.02)
    assert model.solid.volume == pytest.approx(gt.interior_volume, rel=0.005)


def test_office_openings_are_found_with_the_right_kind():
    cloud, gt, model = _run("office")
    m = gt.match_openings(model.openings, tol=0.10)
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0


def test_stairway_has_a_floor_level_per_tread_and_landing():
    cloud, gt, model = _run("stairway")
    floors = sorted(lv.elevation for lv in model.levels if lv.kind == "floor")
    true = sorted(lv.elevation for lv in gt.levels if lv.kind == "floor")
    assert len(floors) == len(true) >= 13
    assert np.abs(np.array(floors) - np.array(true)).max() < 0.01


def test_georeferenced_room_keeps_the_global_offset_and_millimetres():
    cloud, gt, model = _run("georef_room")
    assert np.abs(model.offset).max() > 1e5
    assert np.array_equal(model.offset, cloud.offset)
    g = np.asarray(model.corners) + model.offset
    assert g[:, 0].min() > 5e5 and g[:, 1].min() > 5e6
    assert gt.match_corners(model.corners)["max"] < 0.005


def test_model_stays_in_the_scan_frame_and_records_parameters_and_timings():
    cloud, gt, model = _run("office")
    lo, hi = cloud.xyz.min(axis=0), cloud.xyz.max(axis=0)
    v = np.asarray(model.solid.vertices)
    assert (v >= lo - 0.01).all() and (v <= hi + 0.01).all()
    for k in ("grid_xy", "grid_yz", "grid_xz", "dp_xy", "snap", "noise", "spacing", "wall_buffer"):
        assert model.parameters[k] is not None
    assert 0.0015 < model.parameters["noise"] < 0.004
    assert set(model.stats["timing"]) >= {"measure", "pose", "boundary", "wireframe", "openings", "total"}
    assert {p.plane for p in model.projections} == {"XY", "YZ", "XZ"}
    kinds = set(model.wireframe_kinds)
    assert kinds == {"room", "door", "window"}
    assert len(model.wireframe) == len(model.wireframe_kinds)


def test_parameter_overrides_are_used_and_recorded():
    cloud, gt, _ = _run("georef_room")
    model = reconstruct(cloud, {"grid_xy": 0.03, "openings": False})
    assert model.parameters["grid_xy"] == 0.03
    assert model.parameters["openings"] is False
    assert model.openings == ()
    assert gt.match_corners(model.corners)["recall"] == 1.0


def test_unknown_or_invalid_parameters_are_refused():
    cloud, _, _ = _run("georef_room")
    with pytest.raises(InvalidParameter, match="unknown"):
        reconstruct(cloud, {"gridxy": 0.03})
    with pytest.raises(InvalidParameter):
        reconstruct(cloud, {"grid_xy": -1})


def test_100_points_are_refused_with_a_clear_message():
    p = np.random.default_rng(0).random((100, 3))
    with pytest.raises(ReconstructionError, match="at least"):
        reconstruct(p)


def test_a_single_wall_is_refused():
    rng = np.random.default_rng(1)
    wall = np.c_[rng.random(60000) * 5, rng.normal(0, 0.002, 60000), rng.random(60000) * 2.7]
    with pytest.raises(ReconstructionError, match="Manhattan"):
        reconstruct(wall)


def test_a_sphere_is_not_manhattan():
    rng = np.random.default_rng(2)
    d = rng.normal(size=(80000, 3))
    sphere = 3 * d / np.linalg.norm(d, axis=1, keepdims=True)
    with pytest.raises(ReconstructionError):
        reconstruct(sphere)


def test_a_few_repeated_positions_are_refused_not_a_crash():
    # 5000 points on 50 distinct positions: no cell holds a planar patch; this was an IndexError
    rng = np.random.default_rng(0)
    spots = rng.uniform(0.0, 5.0, (50, 3))
    with pytest.raises(ReconstructionError, match="no surface found"):
        reconstruct(spots[rng.integers(0, 50, 5000)])


@pytest.mark.parametrize("name", ["room_scan1.pcd", "room_scan2.pcd", "scan000_m_zup.xyz"])
def test_real_scans_give_walls_that_lie_on_dense_wall_points(shared_data, name):
    from pcrecon import io

    # (shared_data: a skip outside CI, an error in CI, where the data must be present)
    cloud = io.read(shared_data / "scans" / name)
    model = reconstruct(cloud)
    ws = wall_support(model, cloud.xyz)
    assert ws["points"] > 1000
    assert ws["median"] < 0.02
    size = np.asarray(model.stats["extent_pose"]["size"])
    assert (size > 1.0).all() and (size < 15.0).all()  # a room, not the world outside


@pytest.mark.parametrize("deg", [44.9, -170.0])
def test_any_rotation_and_offset_gives_the_same_corners_and_a_folded_angle(deg):
    scene = synth.office(seed=0, rotation=np.deg2rad(deg), translation=(3.3, -2.1, 0.5))
    cloud, gt = synth.scan(scene, seed=1, step_deg=1.0)
    model = reconstruct(cloud)
    r = gt.match_corners(model.corners)
    assert r["recall"] == 1.0 and r["precision"] == 1.0 and r["rmse"] <= 0.01
    assert -45.0 < model.stats["rotation_deg"] <= 45.0
    assert abs(fold_angle(model.rotation + np.deg2rad(deg))) < np.deg2rad(0.05)


def test_cuboids_are_extruded_with_the_room_extent_and_intersect_to_the_solid():
    from pcrecon.manhattan.csg import cell_solid
    from pcrecon.manhattan.pose import to_pose

    cloud, gt, model = _run("office")
    v = to_pose(model.solid.vertices, model.rotation, model.pivot)
    lo = np.min([c.lo for c in model.cuboids], axis=0)
    hi = np.max([c.hi for c in model.cuboids], axis=0)
    assert lo == pytest.approx(v.min(axis=0), abs=1e-9) and hi == pytest.approx(v.max(axis=0), abs=1e-9)
    from pcrecon.manhattan.primitives import polygon_to_rectangles

    per, k = {}, 0
    for pr in model.projections:  # cuboids are stored plane by plane, in the projections' order
        n = len(polygon_to_rectangles(pr.polygon))
        per[pr.plane] = list(model.cuboids[k:k + n])
        k += n
    assert k == len(model.cuboids)
    for c in per["XY"]:
        assert c.lo[2] == pytest.approx(lo[2]) and c.hi[2] == pytest.approx(hi[2])
    xs, ys, zs = (np.unique(np.r_[[c.lo[a] for c in model.cuboids], [c.hi[a] for c in model.cuboids]])
                  for a in range(3))
    cells = cell_solid(xs, ys, zs, per)
    vol = sum((xs[i + 1] - xs[i]) * (ys[j + 1] - ys[j]) * (zs[k + 1] - zs[k]) for i, j, k in np.argwhere(cells))
    assert vol == pytest.approx(model.solid.volume, rel=1e-6)


def test_samples_are_seeded_nested_read_only_and_follow_the_scan():
    import gc

    from pcrecon.manhattan import sampling as rec

    xyz = np.random.default_rng(5).random((2_500_000, 3))
    u = np.random.default_rng(3).random(len(xyz), dtype=np.float32)
    for m in (120_000, 400_000, 1_000_000, 120_000, 1_500_000):
        s = rec.sample(xyz, m, 3)
        # exactly the points whose seeded draw is below the rate, in input order
        np.testing.assert_array_equal(s, xyz[u < m / len(xyz)])
        if m <= rec._SAMPLE_CAP:
            assert not s.flags.writeable  # shared between callers
    assert rec.sample(xyz, 120_000, 3) is rec.sample(xyz, 120_000, 3)
    # another array of the same length (the scan rotated): the same points of it
    other = xyz[:, ::-1].copy()
    np.testing.assert_array_equal(rec.sample(other, 150_000, 3), other[u < 150_000 / len(xyz)])
    # the rows cached for a scan go with the scan
    rows = rec._UNIFORM[(len(xyz), 3)][3]
    del xyz, s
    gc.collect()
    assert rows[1] is None and not rows[2]
