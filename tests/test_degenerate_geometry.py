"""Valid files whose geometry no method can model: refused by name, not a crash or a hang.

The cases ``bench/fuzz_geometry.py`` found (seed 1): a cloud spanning 1e7 m at UTM
offsets made ``build`` allocate 7 GB in the pose histograms (killed after 60 s) and
``scaffold`` end in a ValueError traceback (its ground-image index overflowed int64).
Each must now exit 2 with one stderr line naming the file, leaving nothing behind,
while a room with 20 stray points 1 km away (its central 98 % is the room) is still
modelled at its true size.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from hostile_cases import digest, listing, refusal_problems
from pcrecon.cli import main
from pcrecon.errors import ReconstructionError
from pcrecon.manhattan.reconstruct import reconstruct


def _extent_1e7(n: int = 5000) -> np.ndarray:
    # uniform in a 1e7 m cube at UTM-like offsets: every reader accepts it (below the 1e8 m limit)
    rng = np.random.default_rng(1)
    return rng.uniform([5e5, 5e6, 0.0], [5e5 + 1e7, 5e6 + 1e7, 1e7], (n, 3))


@pytest.fixture(scope="module")
def huge_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("degenerate")
    path = d / "extent_1e7.xyz"
    np.savetxt(path, _extent_1e7(), fmt="%.12g")
    return path


@pytest.mark.parametrize("argv", [["build", "--quiet"], ["build", "--quiet", "--single-room"],
                                  ["scaffold", "--no-png"]])
def test_a_cloud_spanning_1e7_m_is_refused_in_one_line(huge_file, capsys, argv):
    out = huge_file.parent / f"out_{argv[0]}"
    before, listed = digest(huge_file), listing(huge_file.parent)
    t = time.perf_counter()
    rc = main([argv[0], str(huge_file), "-o", str(out), *argv[1:]])
    err = capsys.readouterr().err
    assert refusal_problems(rc, err, time.perf_counter() - t, [huge_file.name]) == []
    assert ("98 %" in err) if argv[0] == "build" else ("ground image" in err)
    assert listing(huge_file.parent) == listed and digest(huge_file) == before


def test_the_extent_refusal_quotes_the_span_before_any_work():
    t = time.perf_counter()
    with pytest.raises(ReconstructionError, match=r"spans 9\.\d+e\+06 x .* more than the 2000 m"):
        reconstruct(_extent_1e7())
    assert time.perf_counter() - t < 5.0  # (was minutes and 7 GB)


def test_twenty_points_1_km_away_do_not_hide_the_room():
    from pcrecon import synth

    scene = synth.manhattan_scene([((0.0, 0.0, 0.0), (5.0, 4.0, 2.7))], exterior=False, rotation=0.4)
    cloud, _ = synth.scan(scene, seed=0, step_deg=1.0)
    far = np.random.default_rng(2).normal(size=(20, 3))
    xyz = np.r_[cloud.xyz, cloud.xyz.mean(axis=0) + 1000.0 * far / np.linalg.norm(far, axis=1, keepdims=True)]
    size = np.sort(reconstruct(xyz).stats["extent_pose"]["size"])
    assert np.abs(size - [2.7, 4.0, 5.0]).max() < 0.05


def test_fifty_repeated_positions_are_no_facade():
    # 5000 points on 50 spots in a 5 m cube: a few spots near one vertical plane made a
    # 2.5 m "facade" of 859 points (exit 0); they are a handful of positions, not a surface
    from pcrecon.facades.recognize import recognize_chunk

    rng = np.random.default_rng(0)
    spots = rng.uniform(0, 5, (50, 3))
    res = recognize_chunk(spots[rng.integers(0, 50, 5000)])
    assert not res.facade.any()
    assert not any(p.is_facade for p in res.primitives)
    assert any("distinct positions" in p.reason for p in res.primitives)
