"""Readers and writers against real files and exact synthetic ones."""

from __future__ import annotations

import struct

import laspy
import numpy as np
import pytest

from pcrecon import io
from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile, InputFileNotFound, InvalidPointCloud, UnsupportedFormat
from pcrecon.io.pcd import lzf_decompress


# ---------------------------------------------------------------- real files
def test_pcl_room_scans_decode_binary_compressed_with_header_point_count(shared_data):
    for name, expected in (("room_scan1.pcd", 112586), ("room_scan2.pcd", 112624)):
        cloud = io.read(shared_data / "scans" / name)
        assert len(cloud) == expected
        lo, hi = cloud.bounds()
        # a room: a few metres tall, tens of metres across at most
        assert 2.0 < hi[2] - lo[2] < 5.0
        assert (hi - lo)[:2].max() < 40


def test_pcl_room_scan_matches_open3d_reader_exactly(shared_data):
    import open3d as o3d

    path = shared_data / "scans" / "room_scan1.pcd"
    ref = np.asarray(o3d.io.read_point_cloud(str(path)).points)
    assert np.array_equal(io.read(path).xyz, ref)


def test_e57_pump_scan_has_header_count_intensity_and_colour(shared_data):
    import pye57

    path = shared_data / "scans" / "pumpAVisualReferenceImage.e57"
    cloud = io.read(path)
    e57 = pye57.E57(str(path))  # keep the file object alive while the header is used
    assert len(cloud) == e57.get_header(0).point_count == 155201
    assert cloud.has("intensity") and cloud.has("rgb") and cloud.has("scan_index")
    assert cloud.attributes["rgb"].shape == (len(cloud), 3)
    assert 0.0 <= cloud.attributes["rgb"].min() and cloud.attributes["rgb"].max() <= 1.0


def test_3dtk_corridor_ascii_reads_every_line(shared_data):
    path = shared_data / "scans" / "scan000_m_zup.xyz"
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    cloud = io.read(path)
    assert len(cloud) == len(lines) == 79879
    first = np.array(lines[1].split(), dtype=float)
    np.testing.assert_allclose(cloud.global_xyz()[1], first[:3])


def test_labelled_facade_ply_keeps_labels_and_instances(shared_data):
    for name in ("building_1_facade_1_labelled.ply", "building_2_facade_1_labelled.ply"):
        path = shared_data / "facades" / name
        header = path.read_bytes()[:2000].decode("latin-1")
        count = int(header.split("element vertex")[1].split()[0])
        cloud = io.read(path)
        assert len(cloud) == count
        assert set(np.unique(cloud.attributes["label"])) <= {0, 1, 2}
        assert cloud.has("instance") and cloud.has("intensity")


def test_ahn_laz_tile_keeps_classes_and_exact_global_coordinates(shared_data):
    path = shared_data / "facades" / "ahn_2386_9702.laz"
    ref = laspy.read(str(path))
    cloud = io.read(path)
    assert len(cloud) == ref.header.point_count
    # local coordinates are small, global ones exact
    assert np.abs(cloud.xyz).max() < 100
    assert np.abs(cloud.global_xyz() - np.c_[ref.x, ref.y, ref.z]).max() < 1e-9
    assert 6 in set(np.unique(cloud.attributes["classification"]))  # buildings


# ---------------------------------------------------------------- round trips
@pytest.fixture
def utm_cloud(rng):
    n = 2000
    xyz = np.c_[512345.25 + rng.uniform(0, 30, n), 5403210.75 + rng.uniform(0, 20, n), 40 + rng.uniform(0, 3, n)]
    xyz = np.round(xyz, 4)  # what a 0.1 mm LAS can hold
    return PointCloud.from_global(
        xyz,
        {"intensity": rng.uniform(0, 4000, n).round().astype(np.float32),
         "rgb": (rng.integers(0, 256, (n, 3)) / 255.0).astype(np.float32),
         "label": rng.integers(0, 5, n).astype(np.int32),
         "normals": rng.normal(size=(n, 3)).astype(np.float32)},
    )


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_round_trip_keeps_utm_coordinates_to_a_tenth_of_a_millimetre(tmp_path, utm_cloud, suffix):
    path = io.write(tmp_path / f"c{suffix}", utm_cloud)
    back = io.read(path)
    assert len(back) == len(utm_cloud)
    assert np.abs(back.global_xyz() - utm_cloud.global_xyz()).max() < 1e-6
    np.testing.assert_array_equal(back.attributes["intensity"], utm_cloud.attributes["intensity"])
    np.testing.assert_array_equal(back.attributes["label"], utm_cloud.attributes["label"])
    np.testing.assert_allclose(back.attributes["normals"], utm_cloud.attributes["normals"])
    assert np.abs(back.attributes["rgb"] - utm_cloud.attributes["rgb"]).max() < 1e-4


@pytest.mark.parametrize("suffix", [".las", ".laz"])
@pytest.mark.parametrize("point_format", [2, 3, 7])
def test_xyz_only_read_gives_the_same_coordinates_as_the_full_read(tmp_path, utm_cloud, suffix, point_format):
    path = io.write(tmp_path / f"c{suffix}", utm_cloud, point_format=point_format,
                    version="1.2" if point_format < 6 else "1.4")
    full, fast = io.read(path), io.read(path, xyz_only=True)
    np.testing.assert_array_equal(fast.xyz, full.xyz)
    np.testing.assert_array_equal(fast.offset, full.offset)
    assert fast.attributes == {} and fast.crs == full.crs
    assert np.abs(fast.global_xyz() - utm_cloud.global_xyz()).max() < 1e-6


def test_xyz_only_read_of_the_ahn_tile_is_exact(shared_data):
    path = shared_data / "facades" / "ahn_2386_9702.laz"
    ref = laspy.read(str(path))
    cloud = io.read(path, xyz_only=True)
    assert np.abs(cloud.global_xyz() - np.c_[ref.x, ref.y, ref.z]).max() < 1e-9


def test_las_rewrite_reproduces_the_stored_integers(tmp_path, shared_data):
    src = shared_data / "facades" / "ahn_2386_9702.laz"
    cloud = io.read(src)
    out = io.write(tmp_path / "copy.laz", cloud, scale=0.001)
    a, b = laspy.read(str(src)), laspy.read(str(out))
    shift = np.round((b.header.offsets - a.header.offsets) / 0.001).astype(np.int64)
    np.testing.assert_array_equal(np.c_[a.X, a.Y, a.Z] - shift, np.c_[b.X, b.Y, b.Z])
    assert np.abs(np.c_[a.x, a.y, a.z] - np.c_[b.x, b.y, b.z]).max() < 1e-9


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip_keeps_double_coordinates_and_attributes(tmp_path, utm_cloud, binary):
    path = io.write(tmp_path / "c.ply", utm_cloud, binary=binary)
    back = io.read(path)
    assert np.abs(back.global_xyz() - utm_cloud.global_xyz()).max() < 1e-9
    np.testing.assert_array_equal(back.attributes["label"], utm_cloud.attributes["label"])
    np.testing.assert_allclose(back.attributes["normals"], utm_cloud.attributes["normals"], atol=1e-6)


def test_las_chunks_cover_the_file_once(tmp_path, utm_cloud):
    path = io.write(tmp_path / "c.laz", utm_cloud)
    chunks = list(io.iter_chunks(path, chunk_size=300))
    assert [len(c) for c in chunks] == [300] * 6 + [200]
    glob = np.concatenate([c.global_xyz() for c in chunks])
    assert np.abs(glob - utm_cloud.global_xyz()).max() < 1e-6


# ---------------------------------------------------------------- PCD variants
def _pcd_header(fields, sizes, types, n, data):
    return (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS " + " ".join(fields) + "\nSIZE " + " ".join(map(str, sizes))
        + "\nTYPE " + " ".join(types) + "\nCOUNT " + " ".join("1" for _ in fields)
        + f"\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    ).encode()


def _lzf_literal(data: bytes) -> bytes:
    # A valid LZF stream made of literal runs only (max 32 bytes each).
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


@pytest.fixture
def pcd_points(rng):
    xyz = rng.uniform(-5, 5, (50, 3)).astype(np.float32)
    inten = rng.uniform(0, 1, 50).astype(np.float32)
    return xyz, inten


@pytest.mark.parametrize("kind", ["ascii", "binary", "binary_compressed"])
def test_pcd_ascii_binary_and_compressed_give_the_same_points(tmp_path, pcd_points, kind):
    xyz, inten = pcd_points
    head = _pcd_header(["x", "y", "z", "intensity"], [4] * 4, ["F"] * 4, len(xyz), kind)
    table = np.c_[xyz, inten].astype(np.float32)
    if kind == "ascii":
        body = "\n".join(" ".join(repr(float(v)) for v in row) for row in table).encode() + b"\n"
    elif kind == "binary":
        body = table.tobytes()
    else:
        raw = np.ascontiguousarray(table.T).tobytes()  # column-major, as PCL stores it
        comp = _lzf_literal(raw)
        body = struct.pack("<II", len(comp), len(raw)) + comp
    path = tmp_path / f"p_{kind}.pcd"
    path.write_bytes(head + body)
    cloud = io.read(path)
    np.testing.assert_array_equal(cloud.xyz, xyz.astype(np.float64))
    np.testing.assert_array_equal(cloud.attributes["intensity"], inten)


def test_lzf_back_references_including_overlapping_runs_decode():
    # "abc" literal, then a back-reference of length 9 at distance 3 (overlapping).
    stream = bytes([2]) + b"abc" + bytes([(7 << 5) | 0, 0, 2])  # len field 7 -> 7+0+2=9
    assert lzf_decompress(stream, 12) == b"abcabcabcabc"


# ---------------------------------------------------------------- text variants
@pytest.mark.parametrize("suffix,text", [
    (".csv", "X,Y,Z,Intensity\n1,2,3,10\n4,5,6,20\n"),
    (".txt", "1;2;3\n4;5;6\n"),
    (".xyz", "1 2 3 255 0 0\n4 5 6 0 255 0\n"),
    (".pts", "2\n1 2 3 10 255 0 0\n4 5 6 20 0 255 0\n"),
    (".txt", "1\t2\t3\n4\t5\t6\n"),
])
def test_text_formats_detect_delimiter_header_and_columns(tmp_path, suffix, text):
    path = tmp_path / f"p{suffix}"
    path.write_text(text)
    cloud = io.read(path)
    np.testing.assert_array_equal(cloud.global_xyz(), [[1, 2, 3], [4, 5, 6]])
    if "10" in text:
        np.testing.assert_array_equal(cloud.attributes["intensity"], [10, 20])
    if "255" in text:
        np.testing.assert_allclose(cloud.attributes["rgb"][0], [1, 0, 0])


# ---------------------------------------------------------------- bad input
def _truncated_las(tmp_path, suffix, rng):
    cloud = PointCloud(rng.uniform(0, 10, (5000, 3)))
    path = io.write(tmp_path / f"t{suffix}", cloud)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    return path


def test_missing_file_is_named_in_the_error():
    with pytest.raises(InputFileNotFound, match="nope.las"):
        io.read("nope.las")


def test_empty_file_is_reported_as_empty(tmp_path):
    (tmp_path / "e.las").write_bytes(b"")
    with pytest.raises(CorruptFile, match="empty"):
        io.read(tmp_path / "e.las")


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_truncated_las_and_laz_are_reported(tmp_path, rng, suffix):
    path = _truncated_las(tmp_path, suffix, rng)
    with pytest.raises(CorruptFile, match=path.name):
        io.read(path)
    with pytest.raises(CorruptFile, match=path.name):
        io.read(path, xyz_only=True)


def test_unknown_extension_lists_the_supported_ones(tmp_path):
    (tmp_path / "a.foo").write_text("1 2 3\n")
    with pytest.raises(UnsupportedFormat, match=r"\.las"):
        io.read(tmp_path / "a.foo")


def test_nan_coordinates_are_rejected(tmp_path):
    (tmp_path / "n.xyz").write_text("1 2 3\nnan 1 2\n")
    with pytest.raises(InvalidPointCloud, match="NaN"):
        io.read(tmp_path / "n.xyz")


def test_garbage_text_is_not_a_point_file(tmp_path):
    (tmp_path / "g.txt").write_text("hello world\nthis is not\na point cloud at all\n")
    with pytest.raises(CorruptFile, match="g.txt"):
        io.read(tmp_path / "g.txt")


def test_e57_without_points_is_reported(tmp_path):
    import pye57

    e = pye57.E57(str(tmp_path / "empty.e57"), mode="w")
    e.close()
    with pytest.raises(InvalidPointCloud, match="no scans"):
        io.read(tmp_path / "empty.e57")


def test_e57_scans_are_merged_with_their_poses(tmp_path):
    import pye57

    path = tmp_path / "two.e57"
    e = pye57.E57(str(path), mode="w")
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])  # 90 degrees about z
    for t in ((0.0, 0.0, 0.0), (10.0, 5.0, 1.0)):
        e.write_scan_raw({"cartesianX": np.arange(4.0), "cartesianY": np.zeros(4), "cartesianZ": np.zeros(4)},
                         rotation=q, translation=np.array(t))
    e.close()
    cloud = io.read(path)
    expected = np.r_[np.c_[np.zeros(4), np.arange(4.0), np.zeros(4)], np.c_[np.full(4, 10.0), 5 + np.arange(4.0), np.ones(4)]]
    np.testing.assert_allclose(cloud.global_xyz(), expected, atol=1e-12)
    np.testing.assert_array_equal(cloud.attributes["scan_index"], [0] * 4 + [1] * 4)


def test_writing_leaves_no_temporary_file_when_it_fails(tmp_path):
    bad = PointCloud(np.array([[0.0, 0, 0], [1e9, 0, 0]]))
    with pytest.raises(InvalidPointCloud):
        io.write(tmp_path / "x.las", bad)
    assert list(tmp_path.iterdir()) == []


def test_las_keeps_its_crs_through_a_round_trip_and_info_prints_it(tmp_path, capsys, rng):
    from pcrecon.cli import main

    cloud = PointCloud.from_global(rng.uniform(0, 5, (200, 3)) + [119000.0, 485000.0, 0.0], crs="EPSG:28992")
    path = io.write(tmp_path / "rd.laz", cloud)
    assert io.read(path).crs == "EPSG:28992"
    assert main(["info", str(path)]) == 0
    assert "EPSG:28992" in capsys.readouterr().out


@pytest.mark.parametrize("version,point_format", [("1.2", 1), ("1.2", 3), ("1.3", 3), ("1.4", 6), ("1.4", 7)])
@pytest.mark.parametrize("crs", [None, "EPSG:25832", "EPSG:4326"])
def test_plain_las_header_reader_agrees_with_laspy(tmp_path, rng, version, point_format, crs):
    from pcrecon.io import las

    n = 3000
    xyz = np.c_[512345.25 + rng.uniform(0, 30, n), 5403210.75 + rng.uniform(0, 20, n), 40 + rng.uniform(0, 3, n)]
    if crs == "EPSG:4326":
        xyz = np.c_[7.5 + rng.uniform(0, 1e-3, n), 47.5 + rng.uniform(0, 1e-3, n), rng.uniform(0, 3, n)]
    cloud = PointCloud.from_global(np.round(xyz, 4), {"intensity": rng.uniform(0, 100, n).astype(np.float32)},
                                   crs=crs)
    path = io.write(tmp_path / "c.las", cloud, point_format=point_format, version=version,
                    scale=1e-7 if crs == "EPSG:4326" else 1e-4)
    plain = las._plain_header(path)
    assert plain is not None  # the fast path is taken for these files
    via_laspy = io.read(path)
    fast = io.read(path, xyz_only=True)
    np.testing.assert_array_equal(fast.xyz, via_laspy.xyz)
    np.testing.assert_array_equal(fast.offset, via_laspy.offset)
    assert fast.crs == via_laspy.crs == crs


def test_plain_las_header_reader_leaves_laz_and_odd_files_to_laspy(tmp_path, rng):
    from pcrecon.io import las

    cloud = PointCloud(rng.uniform(0, 10, (500, 3)))
    assert las._plain_header(io.write(tmp_path / "c.laz", cloud)) is None
    (tmp_path / "junk.las").write_bytes(b"LASF" + b"\0" * 100)
    assert las._plain_header(tmp_path / "junk.las") is None
    with pytest.raises(CorruptFile, match="junk.las"):
        io.read(tmp_path / "junk.las", xyz_only=True)


@pytest.mark.parametrize("scale", [float("nan"), 1e305])
def test_las_with_a_scale_that_makes_coordinates_nan_or_infinite_is_refused(tmp_path, rng, scale):
    # the coordinate fast path trusts integers times a finite scale; a corrupt
    # header's scale goes through the full check of the cloud
    cloud = PointCloud(np.round(rng.uniform(0, 30, (200, 3)), 4))
    path = io.write(tmp_path / "c.las", cloud, version="1.2", point_format=1)
    raw = bytearray(path.read_bytes())
    struct.pack_into("<d", raw, 131, scale)  # x scale factor of the public header
    path.write_bytes(bytes(raw))
    with pytest.raises(InvalidPointCloud, match="NaN or infinite"):
        io.read(path, xyz_only=True)


def test_las_fast_path_cloud_is_read_only_and_checked_like_any_other(tmp_path, rng):
    cloud = PointCloud(np.round(rng.uniform(-5, 30, (300, 3)), 4), np.array([1000.0, 2000.0, 0.0]))
    path = io.write(tmp_path / "c.las", cloud, version="1.4", point_format=6)
    fast = io.read(path, xyz_only=True)
    assert not fast.xyz.flags.writeable and not fast.offset.flags.writeable
    np.testing.assert_allclose(fast.xyz, cloud.xyz, atol=1e-9)
    np.testing.assert_array_equal(fast.offset, cloud.offset)
    assert fast.source == str(path) and fast.attributes == {}


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_with_zero_offset_and_utm_integers_reads_small_local_coordinates_exactly(tmp_path, rng, suffix):
    # a zero header offset and UTM-sized integers: the reader shifts the
    # integers by whole metres (local frame); the coordinate fast path must give
    # the same local coordinates and offset as the full reader, and the file's
    # global coordinates
    header = laspy.LasHeader(point_format=1, version="1.2")
    header.offsets = np.zeros(3)
    header.scales = np.array([0.01, 0.01, 0.01])
    las = laspy.LasData(header)
    g = np.c_[512345.25 + rng.uniform(0, 30, 500), 5403210.75 + rng.uniform(0, 20, 500), rng.uniform(0, 3, 500)]
    las.x, las.y, las.z = g[:, 0], g[:, 1], g[:, 2]
    path = tmp_path / f"utm0{suffix}"
    las.write(str(path))
    ref = laspy.read(str(path))
    full = io.read(path)
    fast = io.read(path, xyz_only=True)
    assert np.abs(fast.offset).max() > 1e5 and np.abs(fast.xyz).max() < 1e3
    np.testing.assert_array_equal(fast.xyz, full.xyz)
    np.testing.assert_array_equal(fast.offset, full.offset)
    np.testing.assert_allclose(fast.global_xyz(), np.c_[ref.x, ref.y, ref.z], rtol=0, atol=1e-6)
