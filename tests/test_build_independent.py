"""`build` on scans whose geometry the method's authors did not design (issue 17).

* the real PCL room scans (no ground truth: the wall faces must be supported by
  wall points, and lie on them);
* scans simulated in an outside world at other heights (ground 0.5-2 m below the
  floor, a closed world whose top lies metres above the ceiling): the floor and
  ceiling are the planes the scanner stations stand between;
* thinned scans and scans without a ceiling are refused with a clear message.
"""

from dataclasses import replace

import numpy as np
import pytest

from pcrecon import synth
from pcrecon.errors import ReconstructionError
from pcrecon.manhattan.evaluate import face_support, surface_scores, wall_support
from pcrecon.manhattan.reconstruct import reconstruct

_REAL: dict = {}


def _real(shared_data, name):
    from pcrecon import io

    if name not in _REAL:
        cloud = io.read(shared_data / "scans" / name)
        _REAL[name] = (cloud, reconstruct(cloud))
    return _REAL[name]


@pytest.mark.parametrize("name,before", [("room_scan1.pcd", 17), ("room_scan2.pcd", 40)])
def test_real_room_scans_get_few_wall_faces_on_dense_wall_points(shared_data, name, before):
    # before the support regularisation: 17 and 40 faces following occlusion shadows;
    # the room (one rectangle with an open end in each scan) has at most 7 faces
    cloud, model = _real(shared_data, name)
    fs = face_support(model, cloud.xyz)
    assert fs["faces"] <= 7 < before
    assert wall_support(model, cloud.xyz)["median"] < 0.02
    # most of the faces (and all of the large ones the walls give) are supported
    assert len(fs["supported"]) >= 3


@pytest.mark.parametrize("name", ["room_scan1.pcd", "room_scan2.pcd"])
def test_real_room_scans_have_no_unsupported_wall_face(shared_data, name):
    # one far end of each scan is sparse (6-8 m from the scanner, points 20-30 cm apart):
    # its wall covers few 10 cm cells, but the rays from the scanner (the PCD's VIEWPOINT,
    # the origin) through it end on it; a face short of it would let them through
    cloud, model = _real(shared_data, name)
    fs = face_support(model, cloud.xyz, stations=-np.asarray(cloud.offset)[None])
    assert fs["unsupported"] == [] and fs["hidden"] == []
    # without the stations only the dense faces count: the sparse far wall is one face
    assert len(face_support(model, cloud.xyz)["unsupported"]) <= 1


@pytest.mark.parametrize("name", ["room_scan1.pcd", "room_scan2.pcd"])
def test_real_room_scans_have_no_unsupported_wall_face_whatever_the_seed(shared_data, name):
    # with the PCD's viewpoint as the station, a short line kept because clutter hides
    # it used to cut a 10-15 cm strip across the plan whose far-corner end nobody saw
    # (seeds 0 and 3 of room_scan2: a slot of 4 unsupported faces); the same faces on
    # every seed, all supported
    from pcrecon import io

    cloud = io.read(shared_data / "scans" / name)
    st = -np.asarray(cloud.offset)[None]
    counts = []
    for seed in range(4):
        model = reconstruct(cloud, {"seed": seed}, stations=st)
        fs = face_support(model, cloud.xyz, stations=st)
        assert fs["unsupported"] == [] and fs["hidden"] == [], (seed, fs["cover"], fs["sight"])
        assert wall_support(model, cloud.xyz)["median"] < 0.02
        counts.append(fs["faces"])
    assert len(set(counts)) == 1 and counts[0] <= 7, counts


def test_the_sparse_far_wall_of_a_real_scan_is_found_where_the_rays_end(shared_data):
    # room_scan1's end wall is ~8 m from the scanner (pose x ~ 7.35 m, measured by hand
    # on the scan: the plane where the rays through the room's cross-section end); its
    # ceiling footprint breaks up at 4.5 m, where the model used to end
    cloud, model = _real(shared_data, "room_scan1.pcd")
    assert model.stats["extent_pose"]["size"][0] > 10.0
    assert model.stats["sides"] == {"open": [], "far_walls": ["xmax"]}
    assert any("sparse far end" in n for n in model.stats["notes"])
    # the face at the footprint's old edge is refuted by the rays: they end 3 m behind it
    from pcrecon.geometry.sight import sight_counts

    far = max(model.wall_faces, key=lambda f: np.asarray(f.corners)[:, 0].mean())
    c = np.asarray(far.corners, dtype=np.float64)
    hits, _, beyond = sight_counts(cloud.xyz, np.zeros(3), c, far.normal, 0.05, 0.15, 0.05)
    assert hits > beyond
    short = c.copy()
    short[:, 0] -= 3.0
    hits, _, beyond = sight_counts(cloud.xyz, np.zeros(3), short, far.normal, 0.05, 0.15, 0.05)
    assert beyond > 10 * max(hits, 1)


def test_the_stations_of_a_real_scan_are_found_where_its_viewpoint_is(shared_data):
    # the PCL scans are in the scanner's frame (VIEWPOINT 0 0 0): the station is the origin
    cloud, model = _real(shared_data, "room_scan2.pcd")
    st = model.stats["stations"]
    assert st["estimated"] and len(st["positions"]) == 1
    assert np.hypot(*st["positions"][0][:2]) < 0.3
    assert st["floors"][0] < 0 < st["ceilings"][0]


def _in_outside_world(scene, seed):
    from pcrecon.synth.wild import _outside_objects

    settings: dict = {}
    extra = _outside_objects(scene.spec, np.random.default_rng([seed, 3]), settings)
    return replace(scene, objects=scene.objects + tuple(extra)), settings


@pytest.mark.parametrize("factory,step", [("l_hallway", 1.0), ("office", 1.0)])
def test_ground_below_and_a_world_above_the_room_are_not_its_floor_and_ceiling(factory, step):
    scene, settings = _in_outside_world(getattr(synth, factory)(seed=0), seed=4)
    assert settings["ground_drop"] > 0.5 and settings["world_top"] > 2.0
    cloud, gt = synth.scan(scene, seed=0, step_deg=step)
    model = reconstruct(cloud)
    r = gt.match_corners(model.corners, tol=0.10)
    assert r["recall"] == 1.0 and r["precision"] == 1.0 and r["rmse"] <= 0.01
    s = surface_scores(model.solid, gt.surface_points(0.02), tol=0.05)
    assert s["completeness"] >= 0.98 and s["correctness"] >= 0.98
    # the estimated stations stand where the scanner stood
    st = np.asarray(model.stats["stations"]["positions"])
    true = np.asarray(gt.stations)
    d = np.linalg.norm(st[:, None, :2] - true[None, :, :2], axis=2)
    assert len(st) == len(true) and d.min(axis=1).max() < 0.5


def test_known_stations_without_a_ceiling_above_them_are_refused():
    cloud, gt = synth.scan(synth.georef_room(seed=0), seed=0, step_deg=1.0)
    kinds = gt.object_kinds()[np.asarray(cloud.attributes["object_id"])]
    open_top = cloud.xyz[kinds != "ceiling"]
    with pytest.raises(ReconstructionError, match="no ceiling"):
        reconstruct(open_top, stations=gt.stations)


def test_a_scan_thinned_to_10_cm_is_refused_as_too_sparse(shared_data):
    from pcrecon import io
    from pcrecon.voxel import voxel_centres

    cloud = io.read(shared_data / "scans" / "room_scan1.pcd")
    with pytest.raises(ReconstructionError, match="too sparse"):
        reconstruct(voxel_centres(cloud.xyz, 0.10))


def test_a_room_in_a_world_whose_top_is_above_its_ceiling_is_not_refused():
    # synth.wild seed 100: an L-shaped two-height room, 20 cm reveals, the outside ground
    # 1.55 m below the floor and the outside world's top 4.45 m above the ceiling, a
    # bookcase, a thin panel, open door leaves, 0.1 % mixed pixels.  Before the station
    # levels it was refused: "found 1 dominant plane(s) perpendicular to x" (the world's
    # top was taken for the ceiling).
    from pcrecon.synth.wild import scan_wild

    cloud, gt, settings = scan_wild(100)
    assert settings["ground_drop"] > 1.0 and settings["world_top"] > 4.0
    model = reconstruct(cloud)
    r = gt.match_corners(model.corners, tol=0.10)
    assert r["recall"] == 1.0 and r["precision"] == 1.0 and r["rmse"] <= 0.01
    s = surface_scores(model.solid, gt.surface_points(0.02), tol=0.05)
    assert s["completeness"] >= 0.98 and s["correctness"] >= 0.98


def test_openings_in_deep_reveals_and_with_open_leaves_are_found_and_their_reveal_measured():
    # synth.wild seed 101: walls 0.36 m thick (every opening in a 36 cm reveal), open door
    # leaves, a bookcase over half a wall, a thin panel, 0.1 % mixed pixels
    from pcrecon.synth.wild import scan_wild

    cloud, gt, settings = scan_wild(101)
    model = reconstruct(cloud)
    m = gt.match_openings(model.openings, tol=0.10)
    assert m["recall"] == 1.0 and m["precision"] == 1.0 and m["kind_errors"] == 0
    for ti, fj, _ in m["pairs"]:
        tc = np.asarray(gt.openings[ti].corners)
        st = model.stats["openings"][fj]
        assert abs(st["width"] - np.linalg.norm(tc[1] - tc[0])) < 0.02
        assert abs(st["height"] - np.ptp(tc[:, 2])) < 0.02
        assert abs(st["reveal_depth"] - settings["wall_thickness"]) < 0.02


def test_build_takes_the_stations_in_the_scan_frame_and_reports_them(tmp_path):
    from pcrecon.workflows.build import build

    scene = synth.georef_room(seed=0)
    cloud, gt = synth.scan(scene, seed=0, step_deg=1.0)
    glob = np.asarray(gt.stations) + cloud.offset  # stations are given in the global frame
    model = build(cloud, write=False, stations=glob)
    st = model.stats["stations"]
    assert not st["estimated"]
    assert np.allclose(st["positions"], gt.stations, atol=1e-3)
    assert gt.match_corners(model.corners)["recall"] == 1.0
    f = tmp_path / "stations.txt"
    f.write_text("\n".join(" ".join(f"{v:.4f}" for v in row) for row in glob))
    assert not build(cloud, write=False, stations=str(f)).stats["stations"]["estimated"]


@pytest.mark.parametrize("factory,tilt,azimuth", [("office", 2.5, 30.0), ("l_hallway", 1.0, 200.0)])
def test_a_tilted_scan_is_levelled_and_modelled_in_the_levelled_frame(factory, tilt, azimuth):
    # a scanner set up 1-2.5 degrees out of level: 4-11 cm over 2.6 m of wall, 10-25 cm
    # over 6 m of floor; levelled, the room's corners stay within 1 cm (taken back into
    # the scan frame by the model's level_rotation / level_centre)
    from pcrecon.synth.wild import tilt_cloud

    cloud, gt = synth.scan(getattr(synth, factory)(seed=0), seed=0, step_deg=1.0)
    tilted, R, c = tilt_cloud(cloud, tilt, azimuth)
    model = reconstruct(tilted)
    lv = model.stats["levelling"]
    assert lv["applied"] and abs(lv["tilt_deg"] - tilt) < 0.02
    Rl, cl = model.level_rotation, model.level_centre
    in_scan = (np.asarray(model.corners) - cl) @ Rl + cl
    r = gt.match_corners((in_scan - c) @ R + c, tol=0.10)
    assert r["recall"] == 1.0 and r["precision"] == 1.0 and r["max"] <= 0.01
    # the scan's up, levelled, is z: the walls are vertical in the model
    up = Rl @ (R @ np.array([0.0, 0.0, 1.0]))
    assert np.degrees(np.arccos(min(1.0, up[2]))) < 0.02
    assert max(abs(np.asarray(f.normal)[2]) for f in model.wall_faces) < 1e-12
    # a level scan is left as it is (the same model as without levelling)
    level = reconstruct(cloud)
    assert not level.stats["levelling"]["applied"]
    assert np.array_equal(level.corners, reconstruct(cloud, params={"level": False}).corners)


def test_a_door_whose_reveals_were_not_seen_is_found_by_what_was_seen_through_it():
    # synth.wild seed 8: a sparse scan (1.04 degree step, 39 k points), a door whose leaf
    # stands open beside it: its jamb hidden, its reveals barely sampled (support 0.08,
    # under min_behind_support): before, rejected as an occlusion shadow.  The sight
    # lines from the stations to the ground and world seen behind the wall cross the
    # doorway, and end at its jambs (the leaf's shadow merged with it is trimmed off).
    from pcrecon.synth.wild import scan_wild

    cloud, gt, settings = scan_wild(8)
    without = reconstruct(cloud, params={"openings_seen_through": False})
    assert not [o for o in without.openings if o.kind == "door"]
    model = reconstruct(cloud)  # (on by default since the in-sight test keeps shadows out)
    m = gt.match_openings(model.openings, tol=0.10)
    assert m["precision"] == 1.0 and m["kind_errors"] == 0
    doors = [ti for ti, _, _ in m["pairs"] if gt.openings[ti].kind == "door"]
    assert len(doors) == sum(o.kind == "door" for o in gt.openings) == 1
    ti, fj = [(ti, fj) for ti, fj, _ in m["pairs"] if ti in doors][0]
    tc = np.asarray(gt.openings[ti].corners)
    st = model.stats["openings"][fj]
    assert abs(st["width"] - np.linalg.norm(tc[1] - tc[0])) < 0.02
    assert abs(st["height"] - np.ptp(tc[:, 2])) < 0.05  # (the top: from the sparse wall's edge)
