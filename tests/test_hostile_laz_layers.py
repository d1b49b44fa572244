"""LAZ damage confined to the fields build does not read (issue 24, the coordinate fast path).

build decodes only the X, Y and Z layers of a layered LAZ (point formats 6-10), so a
damaged intensity layer is not seen there, and cannot change its result (each layer
is compressed on its own).  Every reader of all fields must refuse the file, saying
that the coordinates are intact and that build accepts it.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from hostile_cases import base_cloud, digest, refusal_problems
from pcrecon.cli import main
from pcrecon.errors import CorruptFile

LAYERS = ["xy", "z", "classification", "flags", "intensity", "scan_angle", "user_data", "point_source",
          "gps_time"]  # the layer order of a LAS 1.4 point-format-6 chunk (LAZ 1.4, "POINT14" v3)


def _damaged_layer(tmp_path, layer: str):
    import laspy

    from pcrecon import io

    good = io.write(tmp_path / "good.laz", base_cloud(np.random.default_rng(5), 20000))
    raw = bytearray(good.read_bytes())
    with laspy.open(str(good)) as r:
        assert r.header.point_format.id == 6
        start = r.header.offset_to_point_data + 8 + r.header.point_format.size  # chunk table offset, first point
    count, = struct.unpack_from("<I", raw, start)
    sizes = struct.unpack_from(f"<{len(LAYERS)}I", raw, start + 4)
    assert count == 20000 and sizes[LAYERS.index(layer)] > 1000
    pos = start + 4 + 4 * len(LAYERS) + sum(sizes[:LAYERS.index(layer)])
    raw[pos + 200:pos + 216] = np.random.default_rng(6).bytes(16)
    bad = tmp_path / "bad.laz"
    bad.write_bytes(bytes(raw))
    return good, bad


def test_damage_in_the_intensity_layer_leaves_build_coordinates_exact_and_other_readers_refuse(tmp_path, capsys):
    from pcrecon import io
    from pcrecon.io.las import read_xyz

    good, bad = _damaged_layer(tmp_path, "intensity")
    a, b = read_xyz(good), read_xyz(bad)
    assert np.array_equal(a.global_xyz(), b.global_xyz())  # what build reads is unchanged, bit for bit
    with pytest.raises(CorruptFile, match="X, Y and Z layers decode") as exc:
        io.read(bad)
    assert "build" in str(exc.value) and "bad.laz" in str(exc.value)
    h = digest(bad)
    for argv in (["info", str(bad)], ["edges", str(bad), "-o", str(tmp_path / "e"), "--no-png"]):
        rc = main(argv)
        err = capsys.readouterr().err
        assert not refusal_problems(rc, err, 0.0, ["bad.laz"]), (argv[0], err)
        assert "only X, Y and Z" in err
    assert digest(bad) == h and sorted(p.name for p in tmp_path.iterdir()) == ["bad.laz", "good.laz"]


def test_damage_in_the_coordinate_layer_is_refused_by_both_paths_without_the_fast_path_note(tmp_path):
    from pcrecon import io
    from pcrecon.io.las import read_xyz

    _, bad = _damaged_layer(tmp_path, "xy")
    with pytest.raises(CorruptFile) as full:
        io.read(bad)
    assert "X, Y and Z layers decode" not in str(full.value)
    with pytest.raises(CorruptFile):
        read_xyz(bad)
