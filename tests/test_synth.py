"""Tests of the synthetic scan generator against its own exact ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from pcrecon import synth
from pcrecon.synth.scanner import ScannerSettings

STEP = 1.0  # degrees: coarse and fast; the geometry checks do not need density


@pytest.fixture(scope="module")
def office_scan():
    return synth.scan(synth.office(seed=0), seed=0, step_deg=STEP)


@pytest.fixture(scope="module")
def hallway_scan():
    return synth.scan(synth.l_hallway(seed=0), seed=0, step_deg=STEP)


def _kinds(cloud, gt):
    return gt.object_kinds()[cloud.attributes["object_id"]]


def _clean(cloud):
    return cloud.attributes["outlier"] == synth.CLEAN


# ------------------------------------------------------------------ determinism
def test_same_seed_gives_the_same_points_and_another_seed_does_not():
    a, _ = synth.scan(synth.georef_room(seed=3), seed=5, step_deg=2.0)
    b, _ = synth.scan(synth.georef_room(seed=3), seed=5, step_deg=2.0)
    c, _ = synth.scan(synth.georef_room(seed=3), seed=6, step_deg=2.0)
    assert len(a) == len(b)
    np.testing.assert_array_equal(a.xyz, b.xyz)
    np.testing.assert_array_equal(a.attributes["object_id"], b.attributes["object_id"])
    assert len(a) != len(c) or not np.array_equal(a.xyz, c.xyz)


def test_scene_seed_changes_clutter_and_exterior_but_not_the_room():
    s0, s1 = synth.office(seed=0), synth.office(seed=1)
    g0, g1 = synth.ground_truth(s0), synth.ground_truth(s1)
    np.testing.assert_array_equal(g0.corners, g1.corners)
    c0 = [o.vertices.sum() for o in s0.objects if o.kind in ("clutter", "exterior")]
    c1 = [o.vertices.sum() for o in s1.objects if o.kind in ("clutter", "exterior")]
    assert c0 != c1


# ------------------------------------------------------------------ ground truth
def test_corner_counts_and_volumes_match_the_box_definitions():
    office = synth.ground_truth(synth.office())
    assert len(office.corners) == 14  # 6 floor corners (step in plan) + 4 + 4 ceiling corners
    assert office.interior_volume == pytest.approx(4.2 * 5.0 * 2.7 + 3.3 * 5.6 * 3.2)
    hall = synth.ground_truth(synth.l_hallway())
    assert len(hall.corners) == 12
    stair = synth.ground_truth(synth.stairway(n_steps=12))
    # side profile: 1 + 2 per riser + 1 + 2 ceiling corners, on both side walls
    assert len(stair.corners) == 2 * (1 + 2 * 12 + 1 + 2)
    floors = [lv for lv in stair.levels if lv.kind == "floor"]
    assert len(floors) == 13
    np.testing.assert_allclose(np.diff([lv.elevation for lv in floors]), 0.175, atol=1e-9)


def test_corners_have_no_collinear_or_coplanar_duplicates():
    gt = synth.ground_truth(synth.stairway())
    p = gt.to_room(gt.corners)
    # every corner must be where at least three boundary edges meet with 3 distinct directions
    e = gt.to_room(gt.edges)
    for c in p:
        touching = e[(np.linalg.norm(e[:, 0] - c, axis=1) < 1e-6) | (np.linalg.norm(e[:, 1] - c, axis=1) < 1e-6)]
        dirs = {int(np.argmax(np.abs(s[1] - s[0]))) for s in touching}
        assert dirs == {0, 1, 2}


def test_ground_truth_corners_lie_on_the_scanned_surfaces(office_scan):
    cloud, gt = office_scan
    from scipy.spatial import cKDTree

    surf = np.isin(_kinds(cloud, gt), ["wall", "floor", "ceiling"]) & _clean(cloud)
    d, _ = cKDTree(cloud.xyz[surf]).query(gt.corners)
    # clutter may hide a floor corner; every other corner has wall/floor/ceiling points within 10 cm
    assert (d < 0.10).mean() >= 0.85, d
    # and each corner lies exactly on the interior mesh (distance 0 up to float32 ray casting)
    import open3d as o3d

    scene = synth.office(seed=0)
    rc = o3d.t.geometry.RaycastingScene()
    for o in scene.objects:
        if o.kind in ("wall", "floor", "ceiling"):
            rc.add_triangles(o.vertices.astype(np.float32), o.triangles.astype(np.uint32))
    dist = rc.compute_distance(o3d.core.Tensor(gt.to_room(gt.corners).astype(np.float32))).numpy()
    assert dist.max() < 1e-5


def test_scanned_wall_points_lie_on_the_ground_truth_wall_faces(office_scan):
    cloud, gt = office_scan
    wall = (_kinds(cloud, gt) == "wall") & _clean(cloud)
    p = cloud.xyz[wall]
    best = np.full(len(p), np.inf)
    for f in gt.wall_faces:
        c = np.asarray(f.corners)
        n = np.asarray(f.normal)
        u = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        pu = (p - c[0]) @ u
        inside = (pu > -0.01) & (pu < f.width + 0.01) & (p[:, 2] > c[:, 2].min() - 0.01) & (p[:, 2] < c[:, 2].max() + 0.01)
        best = np.where(inside, np.minimum(best, np.abs((p - c[0]) @ n)), best)
    assert np.median(best) < 0.003
    assert np.quantile(best, 0.99) < 0.012


def test_wall_faces_and_openings_are_ordered_as_seen_from_inside():
    gt = synth.ground_truth(synth.office())
    for f in gt.wall_faces + gt.openings:
        c = np.asarray(f.corners)
        n = np.asarray(gt.wall_faces[f.wall_id].normal if hasattr(f, "wall_id") else f.normal)
        # bottom edge to the right seen from inside: (c1 - c0) x (c3 - c0) points into the room
        assert np.dot(np.cross(c[1] - c[0], c[3] - c[0]), n) > 0
        assert abs(c[0, 2] - c[1, 2]) < 1e-9 and abs(c[2, 2] - c[3, 2]) < 1e-9
    for o in gt.openings:
        w = gt.wall_faces[o.wall_id]
        assert abs(np.dot(np.asarray(o.corners)[0] - np.asarray(w.corners)[0], w.normal)) < 1e-9


def test_office_has_doors_reaching_the_floor_windows_with_sills_and_one_closed_door():
    gt = synth.ground_truth(synth.office())
    kinds = [o.kind for o in gt.openings]
    assert kinds.count("door") >= 1 and kinds.count("window") >= 2 and len(gt.openings) >= 3
    assert len(gt.closed_doors) == 1
    for info in gt.opening_info:
        if info["kind"] == "door":
            assert info["sill"] == pytest.approx(0.0, abs=1e-9)
        else:
            assert info["sill"] >= 0.5
    assert len(synth.ground_truth(synth.l_hallway()).openings) >= 6


def _in_opening(p, o, gt, inset, depth):
    c = np.asarray(o.corners)
    n = np.asarray(gt.wall_faces[o.wall_id].normal)
    u = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
    pu = (p - c[0]) @ u
    pn = (p - c[0]) @ n  # > 0: room side
    w = np.linalg.norm(c[1] - c[0])
    z0, z1 = c[:, 2].min(), c[:, 2].max()
    return (pu > inset) & (pu < w - inset) & (p[:, 2] > z0 + inset) & (p[:, 2] < z1 - inset) & \
        (pn > -depth) & (pn < depth)


def test_opening_rectangles_have_no_wall_points_and_are_framed_by_wall(hallway_scan):
    cloud, gt = hallway_scan
    k = _kinds(cloud, gt)
    p = cloud.xyz[_clean(cloud)]
    k = k[_clean(cloud)]
    wall = p[k == "wall"]
    for o in gt.openings:
        assert not _in_opening(wall, o, gt, inset=0.02, depth=0.1).any()
        # a band 15 cm around the opening on the wall plane does have wall points
        ring = _in_opening(wall, o, gt, inset=-0.15, depth=0.02) & ~_in_opening(wall, o, gt, inset=0.0, depth=0.1)
        assert ring.sum() > 10
    leaf = p[k == "door_leaf"]
    for o in gt.closed_doors:
        # the leaf fills the opening 3 cm behind the wall face: "wall" in the ground truth
        sel = _in_opening(leaf, o, gt, inset=0.05, depth=0.2)
        assert sel.sum() > 50
        n = np.asarray(gt.wall_faces[o.wall_id].normal)
        behind = (leaf[sel] - np.asarray(o.corners)[0]) @ n
        assert np.median(behind) == pytest.approx(-0.03, abs=0.004)


def test_points_seen_through_openings_lie_far_outside_the_room(office_scan):
    cloud, gt = office_scan
    k = _kinds(cloud, gt)
    outside = ~gt.inside(cloud.xyz, eps=0.5)
    assert outside.sum() > 500
    assert set(np.unique(k[outside])) <= {"exterior", "ground", "facade", "reveal", "door_leaf", "clutter", "wall",
                                          "floor", "ceiling"}
    ext = np.isin(k, ["exterior", "ground"]) & _clean(cloud)
    assert ext.sum() > 500 and not gt.inside(cloud.xyz[ext], eps=0.1).any()
    # some of them are metres away (other buildings, trees, ground)
    d = np.linalg.norm(gt.to_room(cloud.xyz[ext])[:, :2] - gt.boxes_room[:, :, :2].mean(axis=(0, 1)), axis=1)
    assert (d > 10).sum() > 50


def test_clutter_stands_on_the_floor_and_occludes_walls():
    scene = synth.office(seed=0)
    spec = scene.spec
    assert len(spec.clutter) >= 4
    for c in spec.clutter:
        b = np.asarray(c.boxes)
        assert b[:, 0, 2].min() == pytest.approx(0.0)
        assert b[:, 1, 2].max() < 2.7 - 0.3
    with_c, gt = synth.scan(scene, seed=0, step_deg=STEP)
    without, _ = synth.scan(synth.office(seed=0, clutter=False), seed=0, step_deg=STEP)
    nw = lambda cl: int((_kinds(cl, gt) == "wall").sum()) if cl is with_c else int(
        (synth.office(seed=0, clutter=False).kinds()[cl.attributes["object_id"]] == "wall").sum())
    assert nw(with_c) < 0.97 * nw(without)


# ------------------------------------------------------------------ scanner
def test_range_noise_matches_the_parameter():
    a, b = 0.003, 0.0005
    scene = synth.manhattan_scene([((0, 0, 0), (16.0, 6.0, 3.0))], stations=[[2.0, 3.0, 1.5]], exterior=False)
    st = ScannerSettings(step_deg=0.7, noise_a=a, noise_b=b, mixed_pixel_prob=0.0)
    cloud, gt = synth.scan(scene, settings=st, seed=1)
    p = gt.to_room(cloud.xyz)
    s = np.array([2.0, 3.0, 1.5])
    # points on the far end wall x = 16 and the near one x = 0: ranges 2-15 m
    sel = (np.abs(p[:, 0] - 16.0) < 0.05) | (np.abs(p[:, 0]) < 0.05)
    sel &= (p[:, 1] > 0.2) & (p[:, 1] < 5.8) & (p[:, 2] > 0.2) & (p[:, 2] < 2.8)
    q = p[sel]
    plane = np.where(q[:, 0] > 8, 16.0, 0.0)
    v = q - s
    r_meas = np.linalg.norm(v, axis=1)
    d = v / r_meas[:, None]
    r_true = (plane - s[0]) / d[:, 0]
    err = r_meas - r_true
    sigma = a + b * r_true
    assert len(err) > 2000
    z = err / sigma
    assert abs(z.mean()) < 0.1
    assert z.std() == pytest.approx(1.0, abs=0.06)
    far = r_true > 12
    assert err[far].std() == pytest.approx(a + b * r_true[far].mean(), rel=0.1)


def test_mixed_pixels_are_a_small_fraction_between_foreground_and_background(office_scan):
    cloud, gt = office_scan
    mixed = cloud.attributes["outlier"] == synth.MIXED_PIXEL
    assert 0 < mixed.mean() < 0.04
    # the mixed points float in free space between surfaces, away from every surface
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    for o in synth.office(seed=0).objects:
        rc.add_triangles(o.vertices.astype(np.float32), o.triangles.astype(np.uint32))
    dist = lambda q: rc.compute_distance(o3d.core.Tensor(gt.to_room(q).astype(np.float32))).numpy()
    assert np.median(dist(cloud.xyz[mixed])) > 0.05
    assert np.median(dist(cloud.xyz[~mixed])) < 0.003
    clean_finer, _ = synth.scan(synth.office(seed=0), seed=0, step_deg=0.5)
    assert (clean_finer.attributes["outlier"] == synth.MIXED_PIXEL).mean() < mixed.mean()


def test_intensity_falls_with_incidence_angle(office_scan):
    cloud, gt = office_scan
    sel = (_kinds(cloud, gt) == "ceiling") & _clean(cloud)
    p = gt.to_room(cloud.xyz[sel])
    st = gt.to_room(gt.stations)[cloud.attributes["scan_index"][sel]]
    v = p - st
    cosi = np.abs(v[:, 2]) / np.linalg.norm(v, axis=1)
    inten = cloud.attributes["intensity"][sel]
    assert np.median(inten[cosi > 0.9]) > 1.5 * np.median(inten[cosi < 0.4])
    rgb = cloud.attributes["rgb"]
    assert rgb.shape == (len(cloud), 3) and rgb.min() >= 0 and rgb.max() <= 1


def test_default_scans_have_between_a_third_and_one_and_a_half_million_points():
    # scanned at a coarse step and scaled by the ray density, (coarse / default)^2
    for f in (synth.office, synth.l_hallway, synth.stairway, synth.georef_room):
        scene = f()
        coarse = 1.5
        cloud, _ = synth.scan(scene, seed=0, step_deg=coarse)
        est = len(cloud) * (coarse / scene.default_step_deg) ** 2
        assert 0.3e6 <= est <= 1.5e6, (scene.name, est)


def test_scan_of_any_triangle_scene_reports_object_ids():
    from pcrecon.geometry.meshes import box_mesh

    v, t = box_mesh([-5, -5, -1], [5, 5, 3])
    v2, t2 = box_mesh([1, -0.5, -1], [2, 0.5, 1])
    scene = synth.scene_from_meshes([("room", "wall", v, t[:, ::-1]), ("pillar", "clutter", v2, t2)],
                                    stations=[[0, 0, 0.5]], rotation=0.3, translation=(10, 20, 0))
    cloud = synth.simulate(scene, step_deg=2.0, seed=0)
    ids = cloud.attributes["object_id"]
    assert set(np.unique(ids)) == {0, 1}
    # the pillar shadows part of the room
    p = scene.to_scene(cloud.xyz[ids == 1])
    assert (p[:, 0] > 0.99).all() and (p[:, 0] < 2.01).all()


def test_bad_scanner_settings_are_refused():
    from pcrecon.errors import InvalidParameter

    with pytest.raises(InvalidParameter):
        synth.scan(synth.georef_room(), step_deg=0.0)
    with pytest.raises(InvalidParameter):
        synth.scan(synth.georef_room(), settings=ScannerSettings(noise_a=-1))
    with pytest.raises(InvalidParameter):
        synth.manhattan_scene([((0, 0, 0), (3, 3, 3))], [synth.door(0, 1.5, 0.5)])  # not on a wall
    with pytest.raises(InvalidParameter):
        synth.manhattan_scene([((0, 0, 0), (3, 3, 3))], stations=[[5, 5, 1]])


# ------------------------------------------------------------------ files, georeference
def test_georeferenced_scan_keeps_millimetres_through_a_laz_file(tmp_path):
    scene = synth.georef_room(seed=0)
    cloud, gt = synth.scan(scene, seed=0, step_deg=1.5)
    assert np.all(cloud.offset == [512345.0, 5403210.0, 40.0])
    assert np.abs(cloud.xyz).max() < 200  # local coordinates stay small
    # the room-frame origin lands exactly on the requested translation
    np.testing.assert_allclose(gt.to_local(np.zeros(3)) + gt.offset, [512345.25, 5403210.75, 40.0], atol=1e-9)
    path = synth.write_scan(tmp_path / "georef.laz", cloud, gt, scale=0.001)
    back, gt2 = synth.read_scan(path)
    assert len(back) == len(cloud)
    err = np.abs(back.global_xyz() - cloud.global_xyz()).max()
    assert err <= 0.0005 + 1e-9
    # global wall points sit on the global ground-truth wall planes within the noise
    wall = (_kinds(back, gt2) == "wall") & (back.attributes["outlier"] == 0)
    gp = back.global_xyz()[wall]
    d = np.min([np.abs((gp - (np.asarray(f.corners)[0] + gt2.offset)) @ np.asarray(f.normal)) for f in gt2.wall_faces],
               axis=0)
    assert np.median(d) < 0.003
    np.testing.assert_array_equal(gt2.corners, gt.corners)


def test_ground_truth_json_round_trips_and_rejects_other_files(tmp_path):
    from pcrecon.errors import CorruptFile
    from pcrecon.synth.groundtruth import GroundTruth

    gt = synth.ground_truth(synth.stairway())
    back = GroundTruth.from_json(gt.to_json())
    np.testing.assert_array_equal(back.corners, gt.corners)
    assert [o.kind for o in back.openings] == [o.kind for o in gt.openings]
    assert back.levels[3].elevation == gt.levels[3].elevation
    assert back.interior_volume == gt.interior_volume
    (tmp_path / "x.json").write_text('{"format": "something else"}')
    with pytest.raises(CorruptFile):
        GroundTruth.from_json(tmp_path / "x.json")
    (tmp_path / "y.json").write_text("not json")
    with pytest.raises(CorruptFile):
        GroundTruth.from_json(tmp_path / "y.json")


def test_match_helpers_score_perfect_and_perturbed_answers():
    gt = synth.ground_truth(synth.office())
    m = gt.match_corners(gt.corners)
    assert m["recall"] == 1 and m["precision"] == 1 and m["rmse"] == 0
    rng = np.random.default_rng(0)
    noisy = gt.corners + rng.normal(0, 0.01, gt.corners.shape)
    m = gt.match_corners(np.vstack([noisy, [[1e3, 1e3, 1e3]]]))
    assert m["recall"] == 1 and m["precision"] < 1 and 0.005 < m["rmse"] < 0.03
    o = gt.match_openings(gt.openings)
    assert o["recall"] == 1 and o["precision"] == 1
    assert gt.match_openings(gt.openings[1:])["recall"] < 1


# ------------------------------------------------------------------ IFC
def test_ifc_scan_hits_walls_slabs_doors_and_windows_of_the_fzk_house(shared_data):
    ifc = shared_data / "ifc" / "AC20-FZK-Haus.ifc"
    cloud, info = synth.scan_ifc(ifc, step_deg=2.0, seed=0)
    assert len(info.stations) >= 5  # one per IfcSpace big enough to stand in
    cls = info.classes()[cloud.attributes["object_id"]]
    counts = {c: int((cls == c).sum()) for c in np.unique(cls)}
    for expected in ("IfcWallStandardCase", "IfcSlab", "IfcWindow", "IfcDoor"):
        assert counts.get(expected, 0) > 100, counts
    assert all(len(g) == 22 for g in info.guids())
    # every clean point lies on the element it is labelled with (IFC world coordinates)
    from pcrecon.synth.ifcscan import tessellate_ifc
    import open3d as o3d

    tess = tessellate_ifc(ifc)
    rng = np.random.default_rng(0)
    clean = np.flatnonzero(cloud.attributes["outlier"] == 0)
    pick = rng.choice(clean, 3000, replace=False)
    ids = cloud.attributes["object_id"][pick]
    g = cloud.global_xyz()[pick]
    d = np.empty(len(pick))
    for e in np.unique(ids):
        v, t = tess.meshes[e]
        rc = o3d.t.geometry.RaycastingScene()
        rc.add_triangles(v.astype(np.float32), t.astype(np.uint32))
        m = ids == e
        d[m] = rc.compute_distance(o3d.core.Tensor(g[m].astype(np.float32))).numpy()
    assert np.quantile(d, 0.99) < 0.012  # 2 mm noise, float32 ray casting
    lo = np.vstack([v for v, _ in tess.meshes]).min(axis=0)
    hi = np.vstack([v for v, _ in tess.meshes]).max(axis=0)
    assert (cloud.global_xyz()[clean] > lo - 0.05).all() and (cloud.global_xyz()[clean] < hi + 0.05).all()


def test_ifc_scan_of_a_missing_file_is_a_clear_error(tmp_path):
    from pcrecon.errors import PcreconError

    with pytest.raises(PcreconError, match="not found"):
        synth.scan_ifc(tmp_path / "nope.ifc")
    bad = tmp_path / "bad.ifc"
    bad.write_text("ISO-10303-21;\ngarbage\n")
    with pytest.raises(PcreconError):
        synth.scan_ifc(bad)


# ------------------------------------------------------------------ options
def test_rooms_behind_the_hallway_doors_are_seen_through_them_but_stay_outside():
    scene = synth.l_hallway(seed=0, rooms_behind=True)
    assert len(scene.spec.neighbours) >= 4
    cloud, gt = synth.scan(scene, seed=0, step_deg=STEP)
    k = _kinds(cloud, gt)
    nb = (k == "neighbour") & _clean(cloud)
    assert nb.sum() > 2000
    assert not gt.inside(cloud.xyz[nb], eps=0.15).any()
    # the neighbours' far walls are metres beyond the hallway walls
    assert (~gt.inside(cloud.xyz[nb], eps=2.5)).sum() > 200
    # their shells never block a door: no neighbour point on the door rectangles
    for o in gt.openings:
        assert not _in_opening(cloud.xyz[nb], o, gt, inset=0.02, depth=0.05).any()
    # ground truth of the hallway itself is unchanged
    np.testing.assert_array_equal(gt.corners, synth.ground_truth(synth.l_hallway(seed=0)).corners)


def test_registration_error_moves_later_stations_only():
    scene = synth.office(seed=0)
    base = ScannerSettings(step_deg=2.0)
    a, _ = synth.scan(scene, settings=base, seed=0)
    from dataclasses import replace

    b, _ = synth.scan(scene, settings=replace(base, registration_sigma=0.003, registration_angle_sigma=1e-4), seed=0)
    s = a.attributes["scan_index"]
    np.testing.assert_array_equal(a.xyz[s == 0], b.xyz[s == 0])
    shift = np.linalg.norm(a.xyz[s == 1] - b.xyz[s == 1], axis=1)
    assert 0.0005 < np.median(shift) < 0.02


@pytest.mark.parametrize("seed", [0, 5, 9])
def test_random_rooms_have_consistent_ground_truth_and_clear_openings(seed):
    scene = synth.random_room(seed)
    assert scene.name == f"random{seed}"
    cloud, gt = synth.scan(scene, seed=seed, step_deg=1.5)
    assert len(gt.openings) >= 3 and len(gt.closed_doors) == 1
    assert len(gt.corners) >= 8
    box_volume = np.prod(gt.boxes_room[:, 1] - gt.boxes_room[:, 0], axis=1).sum()
    assert gt.interior_volume == pytest.approx(box_volume)  # the boxes never overlap
    k = _kinds(cloud, gt)
    wall = cloud.xyz[(k == "wall") & _clean(cloud)]
    for o in gt.openings:
        assert not _in_opening(wall, o, gt, inset=0.02, depth=0.1).any()
    # every true corner is on the interior boundary: in the closed union, in no box's interior
    assert gt.inside(gt.corners, eps=1e-6).all()
    assert not gt.inside(gt.corners, eps=-1e-6).any()
    m = gt.match_corners(gt.corners + 1e-4)
    assert m["recall"] == 1.0


def test_surface_points_cover_the_interior_boundary_evenly():
    from pcrecon.synth.scene import manifold_boxes

    gt = synth.ground_truth(synth.office())
    s = 0.05
    pts = gt.surface_points(spacing=s)
    assert gt.inside(pts, eps=1e-6).all() and not gt.inside(pts, eps=-1e-6).any()
    area = manifold_boxes([(lo, hi) for lo, hi in gt.boxes_room]).surface_area()
    assert len(pts) * s * s == pytest.approx(area, rel=0.03)


def test_ifc_model_without_spaces_is_scanned_from_around_it_with_a_ground(shared_data):
    cloud, info = synth.scan_ifc(shared_data / "ifc" / "IFC-staal.ifc", step_deg=1.5, ground=True)
    assert len(info.stations) == 4
    cls = info.classes()[cloud.attributes["object_id"]]
    assert info.elements[-1]["ifc_class"] == "ground"
    assert (cls == "IfcBeam").sum() > 50 and (cls == "IfcColumn").sum() > 20
    g = cloud.xyz[(cls == "ground") & _clean(cloud)]
    assert np.quantile(np.abs(g[:, 2] - np.median(g[:, 2])), 0.99) < 0.02  # flat, mm noise


def test_opening_matching_ignores_corner_order_and_flags_wrong_kinds():
    from pcrecon.model import Opening

    gt = synth.ground_truth(synth.office())
    shuffled = [Opening(o.kind, o.wall_id, np.asarray(o.corners)[[2, 3, 0, 1]] + 0.01) for o in gt.openings]
    m = gt.match_openings(shuffled, tol=0.05)
    assert m["recall"] == 1 and m["precision"] == 1
    assert m["max_corner_error"] == pytest.approx(0.01 * np.sqrt(3))
    wrong = [Opening("door" if o.kind == "window" else "window", o.wall_id, o.corners) for o in gt.openings]
    m = gt.match_openings(wrong)
    assert m["recall"] == 0 and m["kind_errors"] == len(gt.openings)
    # a closed door reported as an opening is a false positive
    m = gt.match_openings(list(gt.openings) + list(gt.closed_doors))
    assert m["recall"] == 1 and m["precision"] < 1


def test_multi_station_e57_with_poses_reads_back_to_the_same_global_points(tmp_path):
    from pcrecon import io

    cloud, gt = synth.scan(synth.georef_room(seed=0).with_stations([[1.5, 1.5, 1.5], [3.5, 2.5, 1.4]]),
                           seed=0, step_deg=2.0)
    path = synth.write_scan(tmp_path / "room.e57", cloud, gt)
    back = io.read(path)
    assert len(back) == len(cloud)
    np.testing.assert_array_equal(back.attributes["scan_index"], cloud.attributes["scan_index"])
    err = np.abs(back.global_xyz() - cloud.global_xyz()).max()
    assert err < 1e-5  # float64 in the file; UTM-scale poses keep hundredths of a millimetre
    import pye57

    e = pye57.E57(str(path))
    assert e.scan_count == 2
    raw = e.read_scan_raw(0)
    # the stored points are in the scanner's frame: centred on the station
    assert np.abs(raw["cartesianX"]).max() < 150
    assert np.abs(np.asarray(e.get_header(1).translation) - (gt.stations[1] + gt.offset)).max() < 1e-9


def test_frames_sit_inside_the_openings_behind_the_wall_face():
    cloud, gt = synth.scan(synth.office(seed=0, frames=True), seed=0, step_deg=STEP)
    k = _kinds(cloud, gt)
    fr = cloud.xyz[(k == "frame") & _clean(cloud)]
    assert len(fr) > 200
    for o in gt.openings:
        n = np.asarray(gt.wall_faces[o.wall_id].normal)
        sel = _in_opening(fr, o, gt, inset=-0.001, depth=0.2)
        if sel.sum() < 10:
            continue
        behind = -((fr[sel] - np.asarray(o.corners)[0]) @ n)
        assert behind.min() > 0.05 and behind.max() < 0.13
    # the ground truth does not change with frames
    np.testing.assert_array_equal(gt.corners, synth.ground_truth(synth.office(seed=0)).corners)


def test_visibility_flags_corners_hidden_behind_a_cabinet():
    cab = synth.ClutterSpec("cabinet", (((0.02, 0.02, 0.0), (0.8, 0.6, 2.0)),))
    scene = synth.manhattan_scene([((0, 0, 0), (5.0, 4.0, 2.8))], [synth.window(1, 4.0, 2.0, 1.0)], [cab],
                                  stations=[[3.0, 2.5, 1.5]], exterior=False)
    gt = synth.ground_truth(scene)
    room = gt.to_room(gt.corners)
    hidden = np.all(np.abs(room - [0.0, 0.0, 0.0]) < 1e-9, axis=1)
    assert hidden.sum() == 1
    assert not gt.corner_visible[hidden].any() and gt.corner_visible[~hidden].all()
    assert gt.opening_info[0]["visible_fraction"] == 1.0
    assert (gt.wall_visible < 1).sum() == 2  # the two walls behind the cabinet
    back = synth.GroundTruth.from_json(gt.to_json())
    np.testing.assert_array_equal(back.corner_visible, gt.corner_visible)


def test_random_rooms_keep_every_opening_in_sight():
    for seed in range(4):
        gt = synth.ground_truth(synth.random_room(seed))
        assert all(i["visible_fraction"] > 0.95 for i in gt.opening_info)


def test_spurious_returns_come_before_the_surface_along_the_ray():
    scene = synth.georef_room(seed=0)
    cloud, gt = synth.scan(scene, settings=ScannerSettings(step_deg=1.5, spurious_fraction=0.01), seed=0)
    sp = cloud.attributes["outlier"] == synth.SPURIOUS
    assert 0.006 < sp.mean() < 0.014
    st = gt.stations[cloud.attributes["scan_index"][sp]]
    r = np.linalg.norm(cloud.xyz[sp] - st, axis=1)
    assert r.min() >= 0.4 - 0.05
    np.testing.assert_allclose(r, cloud.attributes["range"][sp], atol=1e-4)
    # between the scanner and the surface it hit: inside the room unless seen through a window
    assert gt.inside(cloud.xyz[sp], eps=0.01).mean() > 0.9


def test_window_glass_returns_a_few_pulses_and_lets_most_through():
    cloud, gt = synth.scan(synth.office(seed=0, glass=True), seed=0, step_deg=STEP)
    k = _kinds(cloud, gt)
    glass = cloud.xyz[(k == "glass") & _clean(cloud)]
    windows = [o for o in gt.openings if o.kind == "window"]
    on_pane = np.zeros(len(glass), bool)
    for o in windows:
        sel = _in_opening(glass, o, gt, inset=-0.001, depth=0.2)
        n = np.asarray(gt.wall_faces[o.wall_id].normal)
        behind = -((glass[sel] - np.asarray(o.corners)[0]) @ n)
        np.testing.assert_allclose(behind, 0.09, atol=0.015)
        on_pane |= sel
    assert on_pane.all() and len(glass) > 50
    # beyond the panes the scan still sees the world outside: transmittance 0.92
    plain, _ = synth.scan(synth.office(seed=0), seed=0, step_deg=STEP)
    n_out = lambda cl: int(np.isin(synth.office(seed=0).kinds()[cl.attributes["object_id"]], ["exterior", "ground"]).sum())
    n_glass_out = int(np.isin(k, ["exterior", "ground"]).sum())
    assert 0.75 * n_out(plain) < n_glass_out < n_out(plain)
    from pcrecon.errors import InvalidParameter

    with pytest.raises(InvalidParameter):
        synth.SceneObject("x", "glass", np.zeros((3, 3)), [[0, 1, 2]], transmittance=1.0)


# ------------------------------------------------------------------ samples
def test_bundled_samples_exist_and_are_what_the_generator_makes(tmp_path):
    from pathlib import Path

    from pcrecon.synth import samples

    root = Path(__file__).resolve().parents[1] / "samples"
    for name in samples.SAMPLES:
        cloud, gt = synth.read_scan(root / f"{name}.laz")
        assert len(cloud) == gt.scan["points"]
        assert {"intensity", "rgb", "scan_index", "object_id", "outlier"} <= set(cloud.attributes)
    total = sum(p.stat().st_size for p in root.iterdir() if p.is_file())
    assert total < 8e6
    # regenerating the smallest one reproduces the committed points: exactly, up to a few
    # coordinates one LAS step (1 mm) apart -- numpy's float64 sin/cos differ in the last
    # ulp between CPUs (AVX-512 SVML kernels vs libm), which flips the rounding of values
    # that fall on a half millimetre.  A stale sample differs in most points.
    fresh = samples.make_sample("georef", tmp_path)
    a, ga = synth.read_scan(fresh)
    b, gb = synth.read_scan(root / "georef.laz")
    assert a.global_xyz().shape == b.global_xyz().shape
    diff = np.abs(a.global_xyz() - b.global_xyz())
    assert diff.max() <= 0.001 + 1e-9
    assert np.count_nonzero(diff) <= 1e-4 * diff.size
    assert ga.to_dict() == gb.to_dict()


def test_samples_command_writes_one_custom_scan(tmp_path, capsys):
    from pcrecon.synth import samples

    assert samples.main(["--scan", "random", "--seed", "2", "--step", "2.0", "-o", str(tmp_path / "r.laz")]) == 0
    cloud, gt = synth.read_scan(tmp_path / "r.laz")
    assert gt.scene == "random2" and len(cloud) == gt.scan["points"]
    assert samples.main(["--scan", "nowhere", "-o", str(tmp_path / "x.laz")]) == 2
    assert "unknown scene" in capsys.readouterr().err
    assert not (tmp_path / "x.laz").exists()
