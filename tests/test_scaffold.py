"""Scaffolding tubes and toeboards (seed 002) against generated scaffolded facades."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon.errors import InvalidParameter, InvalidPointCloud, ReconstructionError
from pcrecon.synth.scaffold import make_scaffold_scene
from pcrecon.synth.scaffold_parts import PART_ID, TUBE_RADIUS

#: evaluation scenes use seeds >= 1000; the shipped model was trained on seeds 1-10
SCENE = dict(seed=1001, bays=2, lifts=2, density=1500.0)


@pytest.fixture(scope="module")
def scene():
    return make_scaffold_scene(**SCENE)


@pytest.fixture(scope="module")
def result(scene):
    from pcrecon.scaffold.pipeline import detect_scaffold

    return detect_scaffold(scene.cloud)


# ------------------------------------------------------------------ generator


def test_generated_scene_has_two_rows_at_the_seed_distances_and_exact_element_labels(scene):
    inner, outer = scene.rows
    assert 0.3 <= inner <= 0.6 and 1.1 <= outer <= 1.4
    el = scene.cloud.attributes["gt_element"]
    nt = len(scene.tubes)
    for i in (0, nt // 2, nt - 1):  # tube points lie on their tube (plus noise)
        t = scene.tubes[i]
        p = scene.cloud.xyz[el == i]
        d = (t.end - t.start) / t.length
        r = p - t.start
        dist = np.linalg.norm(r - np.outer(r @ d, d), axis=1)
        assert len(p) > 20
        assert abs(np.median(dist) - t.radius) < 0.012
    b = scene.toeboards[0]
    rel = (scene.cloud.xyz[el == nt] - b.centre) @ b.axes.T
    assert np.all(np.median(np.abs(rel), axis=0) < b.size / 2 + 0.01)
    roles = {t.role for t in scene.tubes}
    assert roles == {"standard", "ledger", "transom", "brace"}
    assert (scene.cloud.attributes["gt_part"] == PART_ID["ladder"]).sum() > 50


def test_generator_rejects_impossible_rows():
    with pytest.raises(InvalidParameter):
        make_scaffold_scene(0, inner=1.0, outer=1.1)


# ------------------------------------------------------------------ stages


def test_main_body_selection_keeps_the_facade_and_drops_low_clutter(scene):
    from pcrecon.scaffold.filter import select_main_body, voxelise

    vox = voxelise(scene.cloud.xyz)
    body, image = select_main_body(vox)
    part = scene.cloud.attributes["gt_part"]
    ok = vox.inverse >= 0
    kept = body[vox.inverse[ok]]
    pk = part[ok]
    assert kept[pk == PART_ID["wall"]].mean() > 0.97
    assert kept[pk == PART_ID["standard"]].mean() > 0.9
    # boxes and heaps on the ground 2-4 m in front of the facade are not main body
    clutter = (pk == PART_ID["clutter"]) & (((scene.cloud.xyz[ok] - scene.wall_origin) @ scene.wall_normal) > 2.0)
    assert kept[clutter].mean() < 0.1
    assert image.selected.any() and image.pixel == 0.15


def test_vertical_ransac_groups_wall_inner_and_outer_row_at_their_true_distances(scene):
    from pcrecon.scaffold.filter import select_main_body, voxelise
    from pcrecon.scaffold.planes import group_facades, vertical_planes

    vox = voxelise(scene.cloud.xyz)
    body, _ = select_main_body(vox)
    pts = vox.centres[body]
    planes = vertical_planes(pts, min_inliers=max(150, len(pts) // 100))
    assert all(abs(p.normal[2]) < 1e-12 for p in planes)
    fac = group_facades(pts, planes)[0]
    assert np.degrees(np.arccos(min(1.0, fac.normal @ scene.wall_normal))) < 1.0
    assert abs((fac.origin - scene.wall_origin) @ scene.wall_normal) < 0.02
    assert abs(fac.inner - scene.rows[0]) < 0.05
    assert abs(fac.outer - scene.rows[1]) < 0.08


def test_cross_section_of_a_half_visible_noisy_tube_finds_centre_and_radius():
    from pcrecon.scaffold.sections import cross_section, em_centre

    rng = np.random.default_rng(3)
    r, sig = 0.024, 0.015
    phi = rng.uniform(-np.pi / 2, np.pi / 2, 400)  # seen from +x only
    xy = r * np.column_stack([np.cos(phi), np.sin(phi)]) + rng.normal(0, sig, (400, 2))
    sec = cross_section(xy, sig, np.array([1.0, 0.0]))
    assert abs(sec.r - r) < 0.25 * r
    c = em_centre(xy, sig, r, sec.view, sec.centre(r))
    # a plain circle fit lands about 1 cm towards the visible side; this does not
    assert np.linalg.norm(c) < 0.006


def test_rotating_calipers_find_the_minimum_rectangle_of_a_rotated_board():
    from pcrecon.geometry.polygons import min_area_rectangle
    from pcrecon.scaffold.toeboards import alpha_shape_points

    rng = np.random.default_rng(1)
    p = rng.random((800, 2)) * [2.0, 0.15]
    a = np.radians(25)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    q = p @ R.T
    q = np.vstack([q, [[5.0, 5.0]]])  # a stray point
    keep = alpha_shape_points(q, 0.1)
    assert len(q) - 1 not in keep
    rect = min_area_rectangle(q[keep])
    ang = -rect.angle
    size = np.sort(rect.size)
    assert np.allclose(size, [0.15, 2.0], atol=0.01)
    assert min(abs(ang - a) % (np.pi / 2), np.pi / 2 - abs(ang - a) % (np.pi / 2)) < np.radians(1)


def test_collinear_fragments_merge_and_ledgers_split_at_the_standards():
    from pcrecon.scaffold.tubes import _Seg, apply_constraints, merge

    z, u_, s_ = np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), 1.2
    std = [_Seg("z", np.array([u, s_, 0.0]), z, 0.0, 4.0, 100) for u in (0.0, 2.5, 5.0)]
    # a ledger seen in three occluded pieces across two bays, plus a parallel ledger 0.5 m up
    pieces = [_Seg("u", np.array([0, s_, 2.0]), u_, a, b, 30) for a, b in ((0.1, 1.6), (2.1, 3.0), (3.5, 4.9))]
    other = _Seg("u", np.array([0, s_, 2.5]), u_, 0.1, 4.9, 60)
    segs = merge(std + pieces + [other])
    ledgers = [s for s in segs if s.kind == "u"]
    assert len(ledgers) == 2
    out = apply_constraints(segs, (0.4, s_))
    bays = sorted((round(s.t0, 3), round(s.t1, 3), round(s.p[2], 2)) for s in out if s.kind == "u")
    assert bays == [(0.0, 2.5, 2.0), (0.0, 2.5, 2.5), (2.5, 5.0, 2.0), (2.5, 5.0, 2.5)]


def test_array_forest_predicts_exactly_like_scikit_learn():
    from sklearn.ensemble import RandomForestClassifier

    from pcrecon.scaffold.classify import from_sklearn

    rng = np.random.default_rng(0)
    X = rng.normal(size=(600, 5)).astype(np.float32)
    y = (X[:, 0] + X[:, 1] ** 2 > 1).astype(int) + (X[:, 2] > 1)
    rf = RandomForestClassifier(n_estimators=7, max_leaf_nodes=30, random_state=0).fit(X, y)
    f = from_sklearn(rf, "test")
    Xt = rng.normal(size=(300, 5)).astype(np.float32)
    assert np.allclose(f.predict_proba(Xt)[:, :3], rf.predict_proba(Xt), atol=2e-3)
    assert (f.predict(Xt) == rf.predict(Xt)).mean() > 0.99


def test_shipped_model_is_small_and_loads():
    from pcrecon.scaffold import classify

    assert classify.MODEL_PATH.stat().st_size < 3_000_000
    f = classify.load()
    assert f.n_features > 10 and len(f.roots) >= 10


def test_training_is_deterministic(tmp_path):
    from pcrecon.workflows.scaffold import train

    scenes = ((7, 1, 1, 800.0),)
    p1, _ = train(tmp_path / "a.npz", "geom", scenes, n_trees=3, max_leaf_nodes=50)
    p2, _ = train(tmp_path / "b.npz", "geom", scenes, n_trees=3, max_leaf_nodes=50)
    za, zb = np.load(p1), np.load(p2)
    for k in ("feature", "threshold", "left", "right", "value", "roots"):
        assert np.array_equal(za[k], zb[k])


# ------------------------------------------------------------------ whole pipeline


def test_scaffold_elements_are_reconstructed_as_in_the_goal(scene, result):
    from pcrecon.scaffold.evaluate import evaluate_toeboards, evaluate_tubes

    et = evaluate_tubes(result.tubes, scene.tubes)
    eb = evaluate_toeboards(result.toeboards, scene.toeboards)
    # seed 002 reached 63 % / 57 % (tubes) and 87 % / 40 % (toeboards)
    assert et.reconstructed_rate >= 0.95
    assert eb.reconstructed_rate >= 0.95
    assert et.well_rate >= 0.85
    assert eb.well_rate >= 0.85
    assert et.precision >= 0.9 and eb.precision >= 0.9


def test_every_standard_is_vertical_and_every_ledger_horizontal_with_the_tube_radius(result):
    roles = [t.role for t in result.tubes]
    assert roles.count("standard") == 6
    for t in result.tubes:
        d = (t.end - t.start) / t.length
        if t.role == "standard":
            assert abs(d[2]) > 1 - 1e-9
        if t.role in ("ledger", "transom"):
            assert abs(d[2]) < 1e-9
        assert abs(t.radius - TUBE_RADIUS) < 0.25 * TUBE_RADIUS


def test_point_classes_and_building_only_separation(scene, result):
    from pcrecon.scaffold.evaluate import point_accuracy

    gt = scene.cloud.attributes["gt_class"]
    acc = point_accuracy(result.seed_class, gt)
    assert acc["accuracy"] > 0.94
    assert np.all(acc["recall"] > 0.85)
    part = scene.cloud.attributes["gt_part"]
    scaffold = np.isin(part, [PART_ID[k] for k in ("standard", "ledger", "transom", "brace",
                                                   "toeboard", "plank")])
    removed = result.scaffold_mask
    assert removed[scaffold].mean() > 0.93
    assert removed[part == PART_ID["wall"]].mean() < 0.01


def test_no_facade_in_the_scan_is_a_reconstruction_error():
    from pcrecon.cloud import PointCloud
    from pcrecon.scaffold.pipeline import detect_scaffold

    rng = np.random.default_rng(0)
    flat = PointCloud(np.column_stack([rng.random((5000, 2)) * 10, rng.normal(0, 0.01, 5000)]))
    with pytest.raises(ReconstructionError):
        detect_scaffold(flat)
    with pytest.raises(InvalidPointCloud):
        detect_scaffold(PointCloud(np.zeros((10, 3))))


def test_a_facade_without_scaffold_yields_almost_no_tubes_and_keeps_the_wall(scene):
    from pcrecon.scaffold.pipeline import detect_scaffold

    part = scene.cloud.attributes["gt_part"]
    bare = scene.cloud.subset(np.isin(part, [PART_ID["wall"], PART_ID["window"], PART_ID["ground"]]))
    res = detect_scaffold(bare)
    assert len(res.tubes) <= 2 and len(res.toeboards) == 0
    assert res.scaffold_mask.mean() < 0.01


def test_a_real_street_facade_without_scaffold_loses_no_points(shared_data):
    """NUIST real facade scan (wall, windows, doors): window frames and sills in
    front of the wall must not pass for a scaffold row."""
    from pcrecon import io
    from pcrecon.scaffold.pipeline import detect_scaffold

    cloud = io.read(shared_data / "facades" / "building_1_facade_1_labelled.ply")
    res = detect_scaffold(cloud)
    assert res.facades and all(f.inner is None and f.outer is None for f in res.facades)
    assert len(res.tubes) == 0 and len(res.toeboards) == 0
    assert not res.scaffold_mask.any()
    # the empty result says what it rests on (never silently nothing)
    (note,) = res.stats["notes"]
    assert note.startswith("no scaffold tube or toeboard modelled") and f"{len(res.facades)} facade(s)" in note
