"""A real scan that is not level is refused for its tilt, not for a missing wall (issue 17).

The real three-station 3DTK corridor (``../shared/data/scans/corridor_3stations_m_zup.ply``,
a mobile robot's rotating scanner, registered with its frames) is tilted 2-3 degrees about
its y axis: over the 10 m seen its ceiling falls 0.45 m.  Its floor and ceiling are then no
horizontal planes and the box search found no wall ("0 dominant planes perpendicular to y").
The levelling measures the tilt but leaves it: each station's floor and ceiling disagree by
1.8-4.0 degrees (a distorted sensor, no single tilt).  The refusal names that.
"""

import re

import numpy as np
import pytest

from pcrecon.errors import ReconstructionError

CORRIDOR = "corridor_3stations_m_zup.ply"


def _ceiling_tilt_deg(xyz: np.ndarray) -> float:
    # the corridor's ceiling (2.0 -> 1.55 m over x = 0..10 m, |y| < 1 m) found by a seeded RANSAC
    # (the plane through 3 points holding the most points within 1 cm) and refitted by total least
    # squares on those points: independent of the levelling's normals and height peaks
    sel = (xyz[:, 0] > 0) & (xyz[:, 0] < 12) & (np.abs(xyz[:, 1]) < 1) & (xyz[:, 2] > 1.4) & (xyz[:, 2] < 2.2)
    P = xyz[sel]
    rng = np.random.default_rng(0)
    best = (0, None)
    for _ in range(300):
        a, b, c = P[rng.choice(len(P), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-9:
            continue
        on = np.abs((P - a) @ (n / np.linalg.norm(n))) < 0.01
        if on.sum() > best[0]:
            best = (int(on.sum()), on)
    Q = P[best[1]] - P[best[1]].mean(axis=0)
    normal = np.linalg.eigh(Q.T @ Q)[1][:, 0]
    return float(np.rad2deg(np.arccos(abs(normal[2]))))


def test_the_real_corridor_is_refused_for_its_measured_tilt(shared_data):
    from pcrecon import io
    from pcrecon.manhattan.reconstruct import reconstruct

    cloud = io.read(shared_data / "scans" / CORRIDOR)
    with pytest.raises(ReconstructionError, match="the scan is not level") as info:
        reconstruct(cloud)
    msg = str(info.value)
    assert "dominant plane(s) perpendicular to" in msg  # what the box search then found, said after the cause
    tilt = float(re.search(r"tilted ([0-9.]+) degrees", msg).group(1))
    truth = _ceiling_tilt_deg(cloud.xyz)
    assert 2.0 < truth < 3.5
    assert abs(tilt - truth) < 0.5
    drift = float(re.search(r"drifts ([0-9.]+) m", msg).group(1))
    assert drift == pytest.approx(10 * np.tan(np.deg2rad(tilt)), abs=0.02)
    assert float(re.search(r"disagree on the up direction by ([0-9.]+)", msg).group(1)) > 0.15


@pytest.mark.parametrize("mode", [[], ["--single-room"]])
def test_build_refuses_the_corridor_in_one_line_naming_the_file_and_the_tilt(shared_data, tmp_path, capsys, mode):
    from pcrecon.cli import main

    path = shared_data / "scans" / CORRIDOR
    out = tmp_path / "out"
    assert main(["build", str(path), "-o", str(out), "--quiet", *mode]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "the scan is not level" in err
    assert not out.exists()


def test_a_level_scan_that_fails_keeps_the_box_search_refusal():
    # a single level wall on a level floor strip: the levelling finds one plane (no tilt evidence)
    from pcrecon.manhattan.reconstruct import reconstruct

    rng = np.random.default_rng(3)
    wall = np.c_[rng.random(40000) * 5, rng.normal(0, 0.002, 40000), rng.random(40000) * 2.7]
    floor = np.c_[rng.random(20000) * 5, rng.random(20000) * 2, rng.normal(0, 0.002, 20000)]
    with pytest.raises(ReconstructionError, match="Manhattan") as info:
        reconstruct(np.r_[wall, floor])
    assert "not level" not in str(info.value)


def test_a_tilt_on_a_single_plane_is_no_reason(monkeypatch):
    # one "plane" (a table top, a patch of a distorted floor) is no evidence of the scan's up
    from pcrecon.errors import ReconstructionError as E
    from pcrecon.manhattan import levelling as lv

    exc = E("found 0 dominant plane(s) perpendicular to y in the pose-normalised scan")
    tilted = lv.Levelling(np.eye(3), np.zeros(3), np.array([0.04, 0.0, 1.0]) / np.hypot(0.04, 1.0),
                          np.arctan(0.04), False, "planes", 1, np.deg2rad(0.8))
    assert lv.refuse_tilted(np.zeros((10, 3)), tilted, 0, 0.002, exc) is exc
    two = lv.Levelling(*[getattr(tilted, f) for f in ("rotation", "centre", "up", "tilt", "applied", "source")], 2,
                       tilted.disagreement)
    named = lv.refuse_tilted(np.zeros((10, 3)), two, 0, 0.002, exc)
    assert isinstance(named, E) and "tilted 2.3 degrees" in str(named) and "0.80 degrees" in str(named)


def test_a_tilted_scan_the_levelling_corrects_is_refused_for_what_it_lacks():
    # a floor and a ceiling 2.5 m apart, both tilted 2.3 degrees, no walls: levelled (one tilt),
    # then refused for the missing walls, not for the tilt
    from pcrecon.manhattan.reconstruct import reconstruct

    rng = np.random.default_rng(4)
    a, b = rng.random((20000, 2)) * 6, rng.random((20000, 2)) * 6
    planes = np.r_[np.c_[a, 0.04 * a[:, 0]], np.c_[b, 2.5 + 0.04 * b[:, 0]]]
    with pytest.raises(ReconstructionError, match="perpendicular to y") as info:
        reconstruct(planes)
    assert "not level" not in str(info.value)
