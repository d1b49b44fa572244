"""Tests of pcrecon.export.dxf: R2010, metres, one layer per class, lines equal the wireframe;
the template writer gives the bytes of the ezdxf reference writer."""

import shutil
import subprocess

import numpy as np
import pytest

from pcrecon.export.dxf import write_dxf, write_dxf_ezdxf
from models import box_model as _box_model


def _expected(model):
    """(layer, start, end) of every wireframe edge in global coordinates."""
    layer = {"room": "ROOM_EDGES", "door": "DOORS", "window": "WINDOWS"}
    wf = np.asarray(model.wireframe) + model.offset
    return [(layer[k], a, b) for (a, b), k in zip(wf, model.wireframe_kinds)]


def test_dxf_is_r2010_in_metres_and_passes_the_ezdxf_audit(tmp_path):
    import ezdxf

    out = tmp_path / "wireframe.dxf"
    write_dxf(out, _box_model())
    doc = ezdxf.readfile(out)
    assert doc.dxfversion == "AC1024"  # R2010
    assert doc.header["$INSUNITS"] == 6
    auditor = doc.audit()
    assert not auditor.has_errors, [str(e) for e in auditor.errors]
    assert {"ROOM_EDGES", "DOORS", "WINDOWS"} <= {layer.dxf.name for layer in doc.layers}
    # the command-line auditor says the same
    import sys

    cli = subprocess.run([sys.executable, "-m", "ezdxf", "audit", str(out)], capture_output=True, text=True)
    assert "No errors found" in cli.stdout + cli.stderr, cli.stdout + cli.stderr


def test_lines_read_back_equal_the_wireframe_in_global_coordinates(tmp_path):
    import ezdxf

    model = _box_model(offset=(500000.0, 5400000.0, 120.0))
    out = tmp_path / "wireframe.dxf"
    write_dxf(out, model)
    lines = [e for e in ezdxf.readfile(out).modelspace() if e.dxftype() == "LINE"]
    exp = _expected(model)
    assert len(lines) == len(exp) == 12 + 4 + 4
    for e, (layer, a, b) in zip(lines, exp):
        assert e.dxf.layer == layer
        np.testing.assert_allclose(np.array(e.dxf.start), a, atol=1e-7, rtol=0)
        np.testing.assert_allclose(np.array(e.dxf.end), b, atol=1e-7, rtol=0)
    per_layer = {k: sum(1 for e in lines if e.dxf.layer == k) for k in ("ROOM_EDGES", "DOORS", "WINDOWS")}
    assert per_layer == {"ROOM_EDGES": 12, "DOORS": 4, "WINDOWS": 4}


@pytest.mark.skipif(shutil.which("ogr2ogr") is None, reason="GDAL (Debian package gdal-bin) not installed")
def test_gdal_reads_every_line_with_its_layer_and_coordinates(tmp_path):
    model = _box_model(offset=(500000.0, 5400000.0, 120.0))
    out = tmp_path / "wireframe.dxf"
    write_dxf(out, model)
    csv = tmp_path / "lines.csv"
    subprocess.run(["ogr2ogr", "-f", "CSV", str(csv), str(out), "-lco", "GEOMETRY=AS_WKT"],
                   check=True, capture_output=True)
    import csv as csvmod

    rows = list(csvmod.DictReader(open(csv, encoding="utf-8")))
    assert len(rows) == 20
    got = []
    for r in rows:
        wkt = r["WKT"]
        assert wkt.startswith("LINESTRING Z")
        xyz = np.array([[float(t) for t in p.split()] for p in wkt[wkt.index("(") + 1 : -1].split(",")])
        got.append((r["Layer"], xyz))
    for (layer, xyz), (elayer, a, b) in zip(got, _expected(model)):
        assert layer == elayer
        np.testing.assert_allclose(xyz, [a, b], atol=1e-6, rtol=0)
    info = subprocess.run(["ogrinfo", "-ro", "-so", "-al", str(out)], check=True, capture_output=True, text=True)
    assert "Feature Count: 20" in info.stdout


def test_empty_wireframe_still_gives_a_valid_dxf(tmp_path):
    import ezdxf
    from dataclasses import replace

    model = replace(_box_model(), wireframe=np.zeros((0, 2, 3)), wireframe_kinds=np.array([], dtype=str))
    out = tmp_path / "w.dxf"
    write_dxf(out, model)
    doc = ezdxf.readfile(out)
    assert not doc.audit().has_errors
    assert len(list(doc.modelspace())) == 0


def test_mismatched_kinds_raise_and_write_nothing(tmp_path):
    from dataclasses import replace

    from pcrecon.errors import InvalidParameter

    model = replace(_box_model(), wireframe_kinds=np.array(["room"]))
    with pytest.raises(InvalidParameter):
        write_dxf(tmp_path / "w.dxf", model)
    assert list(tmp_path.iterdir()) == []


def test_the_same_model_gives_the_same_dxf_bytes(tmp_path):
    import ezdxf

    model = _box_model()
    before = ezdxf.options.write_fixed_meta_data_for_testing
    for writer in (write_dxf, write_dxf_ezdxf):
        writer(tmp_path / "a.dxf", model)
        writer(tmp_path / "b.dxf", model)
        assert (tmp_path / "a.dxf").read_bytes() == (tmp_path / "b.dxf").read_bytes()
    # the reference writer fixes ezdxf's metadata for its own document only
    assert ezdxf.options.write_fixed_meta_data_for_testing == before


def _wireframes():
    """Models whose DXF the two writers must agree on."""
    from dataclasses import replace

    rng = np.random.default_rng(3)
    box = _box_model()
    many = rng.normal(size=(300, 2, 3)) * 50.0
    return {
        "box": box,
        "georeferenced box": _box_model(offset=(500000.0, 5400000.0, 120.0)),
        "empty": replace(box, wireframe=np.zeros((0, 2, 3)), wireframe_kinds=np.array([], dtype=str)),
        # kinds beyond room/door/window get layers of their own, handles beyond two hex digits
        "other kinds, 300 lines": replace(box, wireframe=many, offset=np.zeros(3),
                                          wireframe_kinds=rng.choice(["room", "door", "window", "stair",
                                                                      "Beam"], len(many))),
    }


def _content(path):
    """What a CAD reader sees: header units and extents, layers, lines; and the audit."""
    import ezdxf

    doc = ezdxf.readfile(path)
    msp = doc.modelspace()
    lines = [(e.dxf.layer, tuple(e.dxf.start), tuple(e.dxf.end), e.dxf.handle) for e in msp]
    return {"version": doc.dxfversion, "units": doc.header["$INSUNITS"],
            "extents": (tuple(doc.header["$EXTMIN"]), tuple(doc.header["$EXTMAX"]),
                        tuple(msp.dxf.extmin), tuple(msp.dxf.extmax)),
            "layers": sorted((la.dxf.name, la.dxf.color) for la in doc.layers),
            "lines": lines, "errors": [str(e) for e in doc.audit().errors]}


@pytest.mark.parametrize("name", list(_wireframes()))
def test_the_template_writer_writes_what_ezdxf_writes(tmp_path, name):
    import ezdxf

    from pcrecon.export.dxf import template_meta

    model = _wireframes()[name]
    write_dxf(tmp_path / "fast.dxf", model)
    write_dxf_ezdxf(tmp_path / "ezdxf.dxf", model)
    fast, ref = _content(tmp_path / "fast.dxf"), _content(tmp_path / "ezdxf.dxf")
    assert fast == ref
    assert fast["errors"] == []
    assert len({h for *_, h in fast["lines"]}) == len(fast["lines"])
    if ezdxf.__version__ == template_meta()["ezdxf_version"]:
        # byte for byte with the ezdxf the template was made with (another version may
        # order or add header variables differently; what a reader sees is compared above)
        assert (tmp_path / "fast.dxf").read_bytes() == (tmp_path / "ezdxf.dxf").read_bytes()


def test_the_template_is_what_the_installed_ezdxf_makes():
    import ezdxf

    from pcrecon.export.dxf import TEMPLATE_NAME, make_template, template_meta

    stored = template_meta()
    if ezdxf.__version__ != stored["ezdxf_version"]:
        pytest.skip(f"template made with ezdxf {stored['ezdxf_version']}, ezdxf {ezdxf.__version__} installed: "
                    "regenerate with python -m pcrecon.export.dxf")
    from importlib.resources import files

    text, meta = make_template()
    assert meta == stored
    assert text == files("pcrecon.export").joinpath("data", TEMPLATE_NAME + ".dxf").read_text(encoding="utf-8")


def test_the_extents_are_the_wireframes_bounding_box_in_global_coordinates(tmp_path):
    model = _box_model(offset=(500000.0, 5400000.0, 120.0))
    write_dxf(tmp_path / "w.dxf", model)
    ext = _content(tmp_path / "w.dxf")["extents"]
    g = (np.asarray(model.wireframe) + model.offset).reshape(-1, 3)
    for lo, hi in (ext[:2], ext[2:]):  # header, then the model space layout
        np.testing.assert_allclose(lo, g.min(axis=0), atol=1e-9, rtol=0)
        np.testing.assert_allclose(hi, g.max(axis=0), atol=1e-9, rtol=0)


def test_writing_the_dxf_does_not_load_ezdxf(tmp_path):
    # what the template writer is for: ezdxf's import is ~0.3 s of CPU in every build
    import os
    import sys

    code = ("import sys; sys.path.insert(0, sys.argv[2]); from models import box_model; "
            "from pcrecon.export.dxf import write_dxf; write_dxf(sys.argv[1], box_model()); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('ezdxf', 'fontTools', 'pyparsing')))")
    here = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "w.dxf"), here], check=True,
                         capture_output=True, text=True).stdout
    assert out.strip() == "[]"
    assert (tmp_path / "w.dxf").stat().st_size > 10_000


def test_the_dxf_bytes_do_not_depend_on_the_interpreters_hash_seed(tmp_path):
    # ezdxf collects its CLASS entries in a set: without a fixed order, two runs of the same
    # build could write different files (hash seeds 0 and 4 did)
    import os
    import subprocess
    import sys

    code = ("import sys; sys.path.insert(0, sys.argv[2]); from models import box_model; "
            "from pcrecon.export.dxf import write_dxf; write_dxf(sys.argv[1], box_model())")
    here = os.path.dirname(os.path.abspath(__file__))
    out = []
    for seed in ("0", "4", "7"):
        f = tmp_path / f"h{seed}.dxf"
        subprocess.run([sys.executable, "-c", code, str(f), here], check=True,
                       env={**os.environ, "PYTHONHASHSEED": seed})
        out.append(f.read_bytes())
    assert out[0] == out[1] == out[2]


@pytest.mark.parametrize("kind", ["a<b", "two\nlines", "pipe|name", ""])
def test_a_kind_that_is_no_valid_layer_name_raises_and_writes_nothing(tmp_path, kind):
    from dataclasses import replace

    from pcrecon.errors import InvalidParameter

    box = _box_model()
    kinds = np.array(list(box.wireframe_kinds[:-1]) + [kind], dtype=object)
    with pytest.raises(InvalidParameter, match="DXF does not allow"):
        write_dxf(tmp_path / "w.dxf", replace(box, wireframe_kinds=kinds))
    assert list(tmp_path.iterdir()) == []
