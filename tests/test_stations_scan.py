"""Scanner stations through the one scan type, :func:`pcrecon.io.read_scan` (issue 20).

A PCD file's VIEWPOINT is its station, in the cloud's frame like E57 poses and
stations files; PCL's default ``0 0 0 1 0 0 0`` counts only where the points show a
scanner at the origin.  Ground truth: the synthetic samples' stations
(samples/*.gt.json) and PCL's real room scans, taken in the scanner's own frame.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from pcrecon import io
from pcrecon.errors import CorruptFile, InvalidParameter

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


def _sample(name):
    """The sample cloud (global coordinates) and its true stations (global)."""
    cloud = io.read(SAMPLES / f"{name}.laz")
    gt = json.loads((SAMPLES / f"{name}.gt.json").read_text())
    return cloud, np.asarray(gt["stations"], float) + np.asarray(gt["offset"], float)


def write_pcd(path, xyz, viewpoint, scan_index=None):
    """A binary PCD of float64 coordinates (and an int32 ``scan_index``) with this VIEWPOINT."""
    xyz = np.asarray(xyz, np.float64)
    fields, sizes, types = ["x", "y", "z"], ["8"] * 3, ["F"] * 3
    dt = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if scan_index is not None:
        fields, sizes, types, dt = fields + ["scan_index"], sizes + ["4"], types + ["I"], dt + [("scan_index", "<i4")]
    rec = np.zeros(len(xyz), dtype=dt)
    rec["x"], rec["y"], rec["z"] = xyz.T
    if scan_index is not None:
        rec["scan_index"] = scan_index
    head = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS {' '.join(fields)}\nSIZE {' '.join(sizes)}\n"
            f"TYPE {' '.join(types)}\nCOUNT {' '.join('1' for _ in fields)}\nWIDTH {len(xyz)}\nHEIGHT 1\n"
            f"VIEWPOINT {' '.join(repr(float(v)) for v in viewpoint)}\nPOINTS {len(xyz)}\nDATA binary\n")
    Path(path).write_bytes(head.encode() + rec.tobytes())
    return path


def _pose(station, yaw_deg):
    """A VIEWPOINT (tx ty tz qw qx qy qz) at ``station``, turned ``yaw_deg`` about z."""
    h = np.radians(yaw_deg) / 2
    return [*np.asarray(station, float), np.cos(h), 0.0, 0.0, np.sin(h)]


def test_a_pcd_viewpoint_round_trips_with_the_readers_offset(tmp_path):
    cloud, truth = _sample("georef")  # UTM-scale coordinates: the reader picks an offset
    path = write_pcd(tmp_path / "georef.pcd", cloud.global_xyz(), _pose(truth[0], 30.0))
    sc = io.read_scan(path)
    assert sc.stations_from == "pcd viewpoint" and sc.cloud.offset[0] > 5e5
    np.testing.assert_allclose(sc.global_stations(), truth, atol=1e-9)  # the file's coordinates
    np.testing.assert_allclose(sc.stations, truth - sc.cloud.offset, atol=1e-9)  # the cloud's frame
    np.testing.assert_allclose(sc.cloud.global_xyz(), cloud.global_xyz(), atol=1e-9)
    np.testing.assert_allclose(io.scan_stations(path), truth, atol=1e-9)
    # given stations win over the file's; False ignores them
    assert io.read_scan(path, truth + 1.0).stations_from == "given"
    assert io.read_scan(path, False).stations is None


def test_build_uses_a_pcd_viewpoint_as_the_known_station(tmp_path):
    from pcrecon.workflows.build import build

    cloud, truth = _sample("georef")
    path = write_pcd(tmp_path / "georef.pcd", cloud.global_xyz(), _pose(truth[0], -75.0))
    model = build(path, write=False)
    st = model.stats["stations"]
    assert st["estimated"] is False and st["from"] == "pcd viewpoint"
    offset = io.read_scan(path, xyz_only=True).cloud.offset
    np.testing.assert_allclose(np.asarray(st["positions"]) + offset, truth, atol=1e-3)
    # the room it stands in: floor at z = 40.0 and ceiling at 42.8 (samples/georef.gt.json, global)
    assert abs(st["floors"][0] + offset[2] - 40.0) < 0.02 and abs(st["ceilings"][0] + offset[2] - 42.8) < 0.02


def test_pcls_default_viewpoint_is_the_station_of_its_real_room_scans(shared_data):
    # PCL's tutorial scans are in the scanner's frame: floor 1.3 m below the origin, ceiling
    # 1.7 m above, the tripod's floor shadow and the densest ceiling around it (see
    # pcrecon.io.pcd.stations); the method's own estimate lands within 0.13 m of it
    # (test_build_independent.test_the_stations_of_a_real_scan_are_found_where_its_viewpoint_is)
    from pcrecon.io.stations import seen_from

    for name in ("room_scan1.pcd", "room_scan2.pcd"):
        sc = io.read_scan(shared_data / "scans" / name)
        assert sc.stations_from == "pcd viewpoint"
        np.testing.assert_array_equal(sc.stations, [[0.0, 0.0, 0.0]])
        behind, sector = seen_from(sc.cloud.xyz, np.zeros(3))
        assert behind < 0.005 and sector > 0.1


def test_pcls_default_viewpoint_is_no_station_where_no_scanner_stood(tmp_path):
    cloud, truth = _sample("office")  # two stations
    g = cloud.global_xyz()
    sidx = np.asarray(cloud.attributes["scan_index"])
    ident = [0, 0, 0, 1, 0, 0, 0]
    # the scan in the frame of its first station: station 0's own points seen from there...
    one = write_pcd(tmp_path / "one.pcd", g[sidx == 0] - truth[0], ident)
    np.testing.assert_array_equal(io.read_scan(one).stations, [[0.0, 0.0, 0.0]])
    # ... but both stations' points are not one scan seen from the origin
    both = write_pcd(tmp_path / "both.pcd", g - truth[0], ident)
    assert io.read_scan(both).stations is None and io.read_scan(both).stations_from == "none"
    # ... nor when the file says which scan each point came from (one viewpoint, two scans)
    idx = write_pcd(tmp_path / "idx.pcd", g[sidx == 0] - truth[0], ident, np.where(np.arange((sidx == 0).sum()) % 2, 1, 0))
    assert io.read_scan(idx).stations is None
    # a scan in the site's frame: the origin lies kilometres outside it
    site = write_pcd(tmp_path / "site.pcd", g[sidx == 0], ident)
    assert io.scan_stations(site) is None
    # a station seen from elsewhere in the room: the points there are not seen from the origin
    off = write_pcd(tmp_path / "off.pcd", g[sidx == 0] - truth[0] - [2.0, 1.0, 0.0], ident)
    assert io.read_scan(off).stations is None


def test_a_viewpoint_that_is_not_seven_finite_numbers_is_refused(tmp_path):
    xyz = np.random.default_rng(0).uniform(-3, 3, (200, 3))
    for vp in ([0, 0, 0, 1, 0, 0], [0, 0, float("nan"), 1, 0, 0, 0]):
        path = write_pcd(tmp_path / "bad.pcd", xyz, vp)
        with pytest.raises(CorruptFile, match="VIEWPOINT"):
            io.read_scan(path)


def test_a_scan_id_attribute_is_the_station_of_each_point(shared_data, tmp_path):
    # the real three-station corridor scan says which station saw each point in `scan_id`
    path = shared_data / "scans" / "corridor_3stations_m_zup.ply"
    sc = io.read_scan(path)
    assert sc.stations is None and sc.indexed_stations() is None  # no positions: the index alone is no station
    np.testing.assert_array_equal(np.unique(sc.station_index), [0, 1, 2])
    f = tmp_path / "st.txt"
    f.write_text("0 0 0\n5 0 0\n10 0 0\n")
    sc = io.read_scan(path, f)
    assert sc.stations_from == "stations file" and len(sc.stations) == 3
    np.testing.assert_array_equal(sc.indexed_stations(), np.asarray(sc.cloud.attributes["scan_id"]))
    f.write_text("0 0 0\n5 0 0\n")
    with pytest.raises(InvalidParameter, match="runs 0..2 but 2 scanner"):
        io.read_scan(path, f)


def test_edges_take_a_pcd_viewpoint_as_their_station(tmp_path):
    from pcrecon.workflows.edges import run_edges

    cloud, truth = _sample("georef")
    path = write_pcd(tmp_path / "georef.pcd", cloud.global_xyz()[::4], _pose(truth[0], 10.0))
    run = run_edges(path, tmp_path / "edges", png=False)
    payload = json.loads((tmp_path / "edges" / "segments.json").read_text())
    np.testing.assert_allclose(payload["stations"], truth, atol=1e-9)
    assert len(run.result.segments) > 0


def test_the_edges_command_reads_a_stations_file_like_build_and_deviation(tmp_path):
    from pcrecon.cli import main

    cloud, truth = _sample("georef")
    path = write_pcd(tmp_path / "georef.pcd", cloud.global_xyz()[::8], [0, 0, 0, 1, 0, 0, 0])  # site frame: no station
    f = tmp_path / "st.txt"
    f.write_text(" ".join(repr(float(v)) for v in truth[0]) + "\n")
    assert main(["edges", str(path), "-o", str(tmp_path / "e"), "--stations", str(f), "--no-png"]) == 0
    payload = json.loads((tmp_path / "e" / "segments.json").read_text())
    np.testing.assert_allclose(payload["stations"], truth, atol=1e-9)
    assert main(["edges", str(path), "-o", str(tmp_path / "n"), "--no-png"]) == 0
    assert "stations" not in json.loads((tmp_path / "n" / "segments.json").read_text())
    assert main(["edges", str(path), "--stations", str(f), "--scanner", "1,2,3"]) == 2


def test_build_and_edges_see_the_same_station_of_a_pcd_marked_as_several_scans(tmp_path):
    # build reads coordinates only: the file's scan index still rules the default viewpoint out
    cloud, truth = _sample("office")
    g = cloud.global_xyz()
    sidx = np.asarray(cloud.attributes["scan_index"])
    sel = sidx == 0
    path = write_pcd(tmp_path / "idx.pcd", g[sel] - truth[0], [0, 0, 0, 1, 0, 0, 0], np.arange(sel.sum()) % 2)
    assert io.read_scan(path, xyz_only=True).stations is None
    assert io.read_scan(path).stations is None
    assert io.scan_stations(path) is None
