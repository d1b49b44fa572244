"""`pcrecon-ifc info` on every format, and the one-line errors on bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcrecon import io
from pcrecon.cli import main
from pcrecon.cloud import PointCloud


@pytest.mark.parametrize("rel,count", [
    ("scans/room_scan1.pcd", 112586),
    ("scans/pumpAVisualReferenceImage.e57", 155201),
    ("scans/scan000_m_zup.xyz", 79879),
    ("facades/building_1_facade_1_labelled.ply", 54864),
    ("facades/ahn_2386_9702.laz", 43536),
])
def test_info_reports_count_bounds_and_spacing_of_real_files(shared_data, capsys, rel, count):
    assert main(["info", str(shared_data / rel), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["points"] == count
    assert 0.0 < d["spacing_m"] < 0.5
    assert all(a <= b for a, b in zip(d["bounds_min"], d["bounds_max"]))


def test_info_prints_georeferenced_offset_of_a_las_file(tmp_path, capsys, rng):
    xyz = np.c_[512345.25 + rng.uniform(0, 5, 500), 5403210.75 + rng.uniform(0, 5, 500), rng.uniform(0, 3, 500)]
    path = io.write(tmp_path / "utm.las", PointCloud.from_global(xyz, {"intensity": np.ones(500, np.float32)}))
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "points:      500" in out and "512345.000" in out and "intensity" in out


def _bad_inputs(tmp_path, rng):
    cases = {}
    cases["missing"] = tmp_path / "missing.laz"
    (tmp_path / "empty.las").write_bytes(b"")
    cases["empty"] = tmp_path / "empty.las"
    good = io.write(tmp_path / "good.laz", PointCloud(rng.uniform(0, 9, (4000, 3))))
    data = good.read_bytes()
    (tmp_path / "trunc.laz").write_bytes(data[: len(data) // 2])
    cases["truncated"] = tmp_path / "trunc.laz"
    (tmp_path / "scan.docx").write_text("x")
    cases["extension"] = tmp_path / "scan.docx"
    (tmp_path / "nan.xyz").write_text("1 2 3\ninf 2 3\n")
    cases["nan"] = tmp_path / "nan.xyz"
    (tmp_path / "garbage.txt").write_bytes(b"\x00\x01garbage" * 50)
    cases["garbage"] = tmp_path / "garbage.txt"
    import pye57

    e = pye57.E57(str(tmp_path / "nopoints.e57"), mode="w")
    e.close()
    cases["e57"] = tmp_path / "nopoints.e57"
    return cases


@pytest.mark.parametrize("case", ["missing", "empty", "truncated", "extension", "nan", "garbage", "e57"])
def test_bad_input_gives_one_line_naming_the_file_and_exit_2(tmp_path, capsys, rng, case):
    path = _bad_inputs(tmp_path, rng)[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pcrecon-ifc: error: ") and path.name in err[0]
    assert "Traceback" not in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_unknown_subcommand_and_no_subcommand_fail_with_usage(capsys):
    assert main([]) == 2
    assert main(["frobnicate"]) == 2
    assert "usage" in capsys.readouterr().err


def test_import_pcrecon_stays_light():
    import subprocess
    import sys

    code = "import sys, pcrecon, pcrecon.cli; bad = [m for m in ('open3d','ifcopenshell','cv2','bpy','manifold3d','scipy','laspy') if m in sys.modules]; print(bad)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_closed_stdout_pipe_gives_no_traceback(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    sample = Path(__file__).resolve().parents[1] / "samples" / "office.laz"
    proc = subprocess.Popen([sys.executable, "-m", "pcrecon.cli", "info", str(sample)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader goes away at once, as `| head -0` would
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipeError" not in err
    assert proc.returncode == 1
