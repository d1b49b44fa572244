"""Facade recognition end to end: generated city blocks, real scans, Dask, CLI (seed 004)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcrecon.cli import main
from pcrecon.facades.metrics import airborne_wall_proxy, point_scores
from pcrecon.synth.facades import city_block, scan_block
from pcrecon.workflows.facades import recognize_facades

PAPER_F1 = 0.696  # seed 004 on H3D


@pytest.fixture(scope="module")
def block():
    return city_block(seed=1, rows=1, cols=3, types=("tower", "curved", "L"), trees=4, cars=4)


@pytest.fixture(scope="module")
def airborne(block):
    cloud = scan_block(block, "airborne", spacing=0.5, seed=2)
    return cloud, recognize_facades(cloud, block.footprints, executor="serial")


@pytest.fixture(scope="module")
def street(block):
    cloud = scan_block(block, "street", step_deg=1.5, seed=3)
    return cloud, recognize_facades(cloud, block.footprints, executor="serial")


def _check_cylinders(block, res):
    """Every curved facade of the block is found with its radius within 5 %."""
    for cyl in block.cylinders:
        cands = [f for f in res.facades if f.kind == "cylinder"
                 and np.linalg.norm(f.surface.centre[:2] - cyl["centre"]) < 0.15 * cyl["radius"]]
        assert cands, f"no cylindrical facade found for building {cyl['building']}"
        best = max(cands, key=lambda f: f.n_points)
        assert best.surface.radius == pytest.approx(cyl["radius"], rel=0.05)


def test_airborne_block_facades_beat_the_paper_f1(airborne, block):
    cloud, res = airborne
    s = point_scores(res.facade, cloud.attributes["gt_facade"])
    assert s.f1 >= 0.90 > PAPER_F1
    assert s.precision >= 0.95
    _check_cylinders(block, res)


def test_street_block_facades_beat_the_paper_f1(street, block):
    cloud, res = street
    s = point_scores(res.facade, cloud.attributes["gt_facade"])
    assert s.f1 >= 0.90
    _check_cylinders(block, res)
    kinds = block.scene.kinds()[cloud.attributes["object_id"][res.facade]]
    # trees, cars and garden walls are not facades
    assert np.isin(kinds, ["tree", "car", "wall"]).mean() < 0.01


def test_every_facade_has_a_border_polygon_on_its_surface_and_lod1_attaches_it(street):
    cloud, res = street
    assert res.facades
    for f in res.facades:
        assert len(f.border) >= 3
        assert np.abs(f.surface.distance(f.border)).max() < 1e-6
    attached = {w for s in res.lod1 for w in s.wall_facades if w >= 0}
    big = {f.id for f in res.facades if f.n_points > 2000}
    assert big <= attached  # every large facade backs a LOD1 wall
    assert len(res.lod1) == 3
    for s in res.lod1:
        assert s.z0 == pytest.approx(0.0, abs=0.3)
        assert s.z1 > s.z0 + 5


def test_airborne_facades_are_filled_down_to_the_ground(airborne):
    cloud, res = airborne
    syn = res.resampled_synthetic == 1
    assert syn.sum() > 0
    assert res.resampled[syn, 2].min() < 0.5  # filled to the ground, which ALS barely sees
    for f in res.facades:
        pts = res.resampled[res.resampled_facade == f.id]
        assert np.abs(f.surface.distance(pts[res.resampled_synthetic[res.resampled_facade == f.id] == 1])
                      ).max() < 1e-6


def test_dask_local_cluster_gives_exactly_the_serial_result(airborne, block):
    cloud, serial = airborne
    res = recognize_facades(cloud, block.footprints, executor="local", workers=2, processes=False)
    assert res.executor == "local"
    assert np.array_equal(res.facade, serial.facade)
    assert np.array_equal(res.primitive, serial.primitive)
    assert np.array_equal(res.roi, serial.roi)
    assert [f.params for f in res.facades].__repr__() == [f.params for f in serial.facades].__repr__()


@pytest.mark.parametrize("building", [1, 2])
def test_nuist_street_facade_walls_are_recognized(shared_data, building):
    from pcrecon import io

    c = io.read(shared_data / "facades" / f"building_{building}_facade_1_labelled.ply")
    res = recognize_facades(c, None, executor="serial")
    s = point_scores(res.facade, c.attributes["label"] == 0)  # 0 wall, 1 window, 2 door
    assert s.precision >= 0.85 and s.recall >= 0.80, str(s)


def test_ahn_tile_facades_are_building_points_near_bag_walls(shared_data):
    from pcrecon import io
    from pcrecon.facades.footprints import read_footprints

    c = io.read(shared_data / "facades" / "ahn_2386_9702.laz")
    fs = read_footprints(shared_data / "facades" / "bag_buildings_demo.csv")
    res = recognize_facades(c, fs, executor="serial")
    cls = c.attributes["classification"]
    assert res.facade.sum() > 500
    assert (cls[res.facade] == 6).mean() >= 0.97  # facade points are building points
    proxy = airborne_wall_proxy(c.xyz, cls, [f.polygon for f in res.footprints.footprints])
    s = point_scores(res.facade, proxy)
    assert s.precision >= 0.70 and s.recall >= 0.20, str(s)


def test_cli_writes_every_output(tmp_path, airborne, block):
    from pcrecon import io
    from pcrecon.facades.footprints import write_geojson

    cloud, _ = airborne
    src = tmp_path / "block.laz"
    io.write(src, cloud.subset(np.arange(len(cloud))))
    write_geojson(tmp_path / "fp.geojson", block.footprints)
    out = tmp_path / "out"
    rc = main(["facades", str(src), "--footprints", str(tmp_path / "fp.geojson"), "-o", str(out),
               "--threads", "--workers", "2"])
    assert rc == 0
    lab = io.read(out / "labelled.laz")
    for dim in ("facade", "roi_id", "primitive_id", "primitive_type", "facade_id", "opening"):
        assert dim in lab.attributes
    s = point_scores(lab.attributes["facade"], cloud.attributes["gt_facade"])
    assert s.f1 >= 0.90
    assert not (np.asarray(lab.attributes["opening"], bool) & np.asarray(lab.attributes["facade"], bool)).any()
    doc = json.loads((out / "facades.json").read_text())
    assert doc["n_rois"] == 3 and len(doc["facades"]) >= 5
    f0 = doc["facades"][0]
    for key in ("buildings", "roi", "type", "border_polygon", "point_count", "fit_rms_m"):
        assert key in f0
    assert any(f["type"] == "cylinder" for f in doc["facades"])
    cj = json.loads((out / "lod1.city.json").read_text())
    assert cj["type"] == "CityJSON" and len(cj["CityObjects"]) == 3
    geom = next(iter(cj["CityObjects"].values()))["geometry"][0]
    assert geom["type"] == "Solid" and geom["lod"] == "1"
    sem = [s["type"] for s in geom["semantics"]["surfaces"]]
    assert sem[:2] == ["GroundSurface", "RoofSurface"] and "WallSurface" in sem
    assert any("facade_id" in s for s in geom["semantics"]["surfaces"])
    obj = (out / "lod1.obj").read_text()
    assert obj.count("\nf ") > 20 and "g building_0" in obj
    assert (out / "rois.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "facades_resampled.laz").exists()


def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, shared_data):
    laz = str(shared_data / "facades" / "ahn_2386_9702.laz")
    assert main(["facades", str(tmp_path / "nope.laz"), "-o", str(tmp_path / "o")]) == 2
    (tmp_path / "far.geojson").write_text(json.dumps({"type": "Polygon", "coordinates": [
        [[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]]}))
    capsys.readouterr()
    assert main(["facades", laz, "--footprints", str(tmp_path / "far.geojson"),
                 "-o", str(tmp_path / "o"), "--serial"]) == 2
    err = capsys.readouterr().err
    assert "same coordinate reference system" in err and err.count("\n") == 1
    assert main(["facades", laz, "--tolerance", "-1", "-o", str(tmp_path / "o")]) == 2
    assert main(["facades", laz, "--scheduler", "tcp://127.0.0.1:9", "-o", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()  # nothing half-written


def test_scheduler_address_runs_the_same_job_on_that_cluster(airborne, block):
    from dask.distributed import LocalCluster

    cloud, serial = airborne
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        res = recognize_facades(cloud, block.footprints, scheduler=cluster.scheduler_address)
    assert res.executor == "scheduler"
    assert np.array_equal(res.facade, serial.facade)
    assert np.array_equal(res.primitive, serial.primitive)
