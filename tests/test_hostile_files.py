"""Hostile files of every format: refused with exit 2, one line naming the file, quickly.

Every case of :func:`hostile_cases.hostile_files` is damaged on purpose (a LAS header
followed by random bytes, a PCD whose POINTS disagree with WIDTH, a float64 body under
SIZE 4, an IFC cut in half, ...).  Each must be refused by every reader: the CLI with
exit 2 and one stderr line naming the file, the Python API with a ``PcreconError``
that is also the matching built-in, and the fast paths (build's memory-mapped LAS,
the voxel stage's chunks) with the same message as ``info``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from hostile_cases import digest, hostile_files, hostile_ifcs, listing, refusal_problems
from pcrecon.cli import main
from pcrecon.errors import PcreconError


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    return d, hostile_files(d)


def _refused(argv, path, capsys, expect=2):
    before = digest(path)
    t = time.perf_counter()
    rc = main(argv)
    dt = time.perf_counter() - t
    err = capsys.readouterr().err
    problems = refusal_problems(rc, err, dt, [path.name], expect)
    if digest(path) != before:
        problems.append("the input was modified")
    return problems, err.strip()


def test_there_are_cases_of_every_format(cases):
    _, files = cases
    exts = {p.suffix for p in files.values()}
    assert {".las", ".laz", ".ply", ".pcd", ".xyz", ".pts", ".csv", ".e57"} <= exts
    assert len(files) >= 50


def test_info_refuses_every_hostile_file_in_one_line(cases, capsys):
    d, files = cases
    before = listing(d)
    problems = {}
    for name, path in files.items():
        p, _ = _refused(["info", str(path)], path, capsys)
        if p:
            problems[name] = p
    assert not problems, problems
    assert listing(d) == before  # nothing written


def test_the_api_raises_typed_errors_that_are_also_builtins(cases):
    from pcrecon import io

    _, files = cases
    wrong = {}
    for name, path in files.items():
        for xyz_only in (False, True):
            try:
                io.read(path, xyz_only=xyz_only)
            except PcreconError as exc:
                if not isinstance(exc, (ValueError, OSError)):
                    wrong[name] = f"{type(exc).__name__} is no built-in error class"
                if path.name not in str(exc):
                    wrong[name] = f"message does not name the file: {exc}"
            except Exception as exc:  # noqa: BLE001 - what the test looks for
                wrong[name] = f"{type(exc).__name__}: {exc}"
            else:
                wrong[name] = "returned a cloud"
    assert not wrong, wrong


def test_build_fast_path_refuses_like_info_with_the_same_message(cases, capsys, tmp_path):
    _, files = cases
    problems = {}
    for name, path in files.items():
        if path.suffix not in (".las", ".laz", ".pcd", ".ply") or name.startswith("ply_ascii"):
            continue
        _, info_err = _refused(["info", str(path)], path, capsys)
        out = tmp_path / f"out_{name}"
        p, err = _refused(["build", str(path), "-o", str(out), "--quiet"], path, capsys)
        if err != info_err:
            p.append(f"build says {err!r}, info says {info_err!r}")
        if out.exists():
            p.append("an output folder was left")
        if p:
            problems[name] = p
    assert not problems, problems
    assert not list(tmp_path.iterdir())  # no temporaries, no lock files


def test_voxel_streaming_checks_las_headers_like_every_reader(cases):
    from pcrecon import io
    from pcrecon.voxel import virtual_points_from_file

    _, files = cases
    wrong = {}
    for name, path in files.items():
        if path.suffix not in (".las", ".laz"):
            continue
        try:
            io.read(path)
        except PcreconError as exc:
            expected = str(exc)
        try:
            virtual_points_from_file(path, 0.1)
        except PcreconError as exc:
            if name.startswith(("las_", "las14_")) and str(exc) != expected and "truncat" not in expected:
                wrong[name] = f"{exc} != {expected}"
        except Exception as exc:  # noqa: BLE001
            wrong[name] = f"{type(exc).__name__}: {exc}"
        else:
            wrong[name] = "accepted"
    assert not wrong, wrong


def test_edges_refuses_one_hostile_file_of_each_format(cases, capsys, tmp_path):
    _, files = cases
    picked = {}
    for name, path in files.items():
        picked.setdefault(path.suffix, (name, path))
    problems = {}
    for name, path in picked.values():
        out = tmp_path / f"e_{name}"
        p, _ = _refused(["edges", str(path), "-o", str(out), "--no-png"], path, capsys)
        if out.exists():
            p.append("an output folder was left")
        if p:
            problems[name] = p
    assert not problems, problems


def test_damaged_ifc_files_are_refused_without_crashing_the_process(tmp_path, capsys):
    ifcs = hostile_ifcs(tmp_path)
    if not ifcs:
        pytest.skip("no shared IFC data")
    problems = {}
    for name, path in ifcs.items():
        out = tmp_path / "o" / "design.ply"
        p, _ = _refused(["sample-ifc", str(path), "-o", str(out)], path, capsys)
        if out.parent.exists() and list(out.parent.iterdir()):
            p.append("outputs left")
        if p:
            problems[name] = p
    assert not problems, problems


def test_a_parser_crash_is_reported_as_a_corrupt_file(tmp_path, monkeypatch):
    # ifcopenshell segfaults on some damaged files; the guarded open parses in a
    # forked child first and turns the child's death into our error
    import os
    import signal

    import ifcopenshell

    from pcrecon.errors import IfcError
    from pcrecon.io.validate import guarded_ifc_open

    def crash(path):
        os.kill(os.getpid(), signal.SIGSEGV)

    monkeypatch.setattr(ifcopenshell, "open", crash)
    with pytest.raises(IfcError, match="crashed"):
        guarded_ifc_open(tmp_path / "x.ifc")


def test_identical_points_take_info_well_under_the_time_limit(tmp_path, capsys):
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    path = io.write(tmp_path / "same.las", PointCloud(np.ones((300_000, 3))))
    t = time.perf_counter()
    assert main(["info", str(path)]) == 0
    assert time.perf_counter() - t < 5.0
    assert "spacing:     0.0 mm" in capsys.readouterr().out


def test_spherical_e57_scans_drop_the_points_flagged_invalid(tmp_path, monkeypatch):
    # pye57 writes Cartesian scans only: the spherical scan comes from a stand-in of
    # pye57.E57 with the fields libE57 gives for one (a real E57 file is still opened
    # and its header checked first)
    import pye57

    from pcrecon import io

    n = 100
    rng = np.random.default_rng(3)
    r, az, el = rng.uniform(1, 5, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(-1, 1, n)
    invalid = (np.arange(n) % 4 == 0).astype(np.int8)  # every 4th direction gave no return
    # the Cartesian flag says "valid" everywhere: testing it would keep the invalid points
    raw = {"sphericalRange": r, "sphericalAzimuth": az, "sphericalElevation": el,
           "sphericalInvalidState": invalid, "cartesianInvalidState": np.zeros(n, np.int8)}

    class Header:
        point_fields = list(raw)
        rotation_matrix = np.eye(3)
        translation = np.array([1.0, 2.0, 3.0])

    class SphericalE57:
        scan_count = 1

        def __init__(self, path, mode="r"):
            pass

        def get_header(self, i):
            return Header()

        def read_scan_raw(self, i):
            return raw

    path = tmp_path / "sph.e57"
    e = pye57.E57(str(path), mode="w")
    e.write_scan_raw({"cartesianX": np.zeros(3), "cartesianY": np.zeros(3), "cartesianZ": np.zeros(3)})
    e.close()
    monkeypatch.setattr(pye57, "E57", SphericalE57)
    cloud = io.read(path)
    keep = invalid == 0
    assert len(cloud) == keep.sum() == 75
    local = np.c_[r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)]
    np.testing.assert_allclose(cloud.global_xyz(), local[keep] + [1.0, 2.0, 3.0], atol=1e-9)


def test_one_reader_of_e57_scan_poses_for_every_caller(tmp_path):
    import pye57

    from pcrecon import io
    from pcrecon.errors import CorruptFile
    from pcrecon.workflows import deviation, edges

    path = tmp_path / "two.e57"
    e = pye57.E57(str(path), mode="w")
    for t in ((0.0, 0.0, 0.0), (10.0, 5.0, 1.0)):
        e.write_scan_raw({"cartesianX": np.arange(4.0), "cartesianY": np.zeros(4), "cartesianZ": np.zeros(4)},
                         translation=np.array(t))
    e.close()
    np.testing.assert_array_equal(io.scan_stations(path), [[0, 0, 0], [10, 5, 1]])
    assert edges.e57_stations is io.scan_stations
    assert not hasattr(deviation, "e57_stations")
    bad = tmp_path / "bad.e57"
    bad.write_bytes(path.read_bytes()[:3000])
    with pytest.raises(CorruptFile, match="bad.e57"):
        io.scan_stations(bad)
    assert io.scan_stations(tmp_path / "x.ply") is None
