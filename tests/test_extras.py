"""Optional engines: what the base install lacks is named, with the extra that brings it."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pcrecon.errors import MissingDependency

ROOT = Path(__file__).resolve().parents[1]


def test_the_base_requirements_leave_the_single_use_engines_to_extras():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    base = " ".join(project["dependencies"])
    extras = project["optional-dependencies"]
    for name in ("dask", "scikit-learn", "trimesh", "numba"):
        assert name not in base
    assert "dask" in " ".join(extras["cluster"]) and "scikit-learn" in " ".join(extras["train"])
    assert "trimesh" in " ".join(extras["test"]) and "numba" in " ".join(extras["deviation"])


def test_a_local_cluster_without_dask_names_the_extra_and_the_serial_way(monkeypatch):
    from pcrecon.facades.distributed import run_chunks

    monkeypatch.setitem(sys.modules, "dask", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(MissingDependency, match=r"pcrecon\[cluster\].*--serial"):
        run_chunks([()], executor="local", workers=1)


def test_training_without_scikit_learn_names_the_train_extra(monkeypatch):
    from pcrecon.scaffold.classify import fit

    monkeypatch.setitem(sys.modules, "sklearn", None)
    monkeypatch.setitem(sys.modules, "sklearn.ensemble", None)
    with pytest.raises(MissingDependency, match=r"pcrecon\[train\]"):
        fit(np.zeros((4, 2)), np.array([0, 1, 0, 1]), "geom")


def test_m3c2_without_numba_names_the_deviation_extra(monkeypatch):
    from pcrecon.deviation import m3c2

    monkeypatch.setattr(m3c2, "_KERNELS", {})
    monkeypatch.setitem(sys.modules, "numba", None)
    with pytest.raises(MissingDependency, match=r"pcrecon\[deviation\]"):
        m3c2._kernel("cylinders")


#: top-level modules of the extras' engines (not of the base install)
EXTRAS_ONLY = ("numba", "llvmlite", "sklearn", "dask", "distributed", "trimesh", "ifctester")


@pytest.mark.parametrize("engine", ["numba", "open3d"])
def test_the_cli_refuses_deviation_in_one_line_naming_the_extra_before_any_work(engine, monkeypatch, tmp_path,
                                                                                 capsys):
    from pcrecon.cli import main

    monkeypatch.setitem(sys.modules, engine, None)  # as if not installed: importing it fails
    design = tmp_path / "design.ifc"
    design.write_text("not an IFC file")  # read first, it would be refused as corrupt instead
    out = tmp_path / "out"
    rc = main(["deviation", str(design), str(ROOT / "samples" / "office.laz"), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "pcrecon[deviation]" in err[0] and engine in err[0] and "design.ifc" not in err[0]
    assert not out.exists()


def test_the_deviation_workflow_names_the_extra_without_numba(monkeypatch):
    from pcrecon.workflows.deviation import analyse

    monkeypatch.setitem(sys.modules, "numba", None)
    with pytest.raises(MissingDependency, match=r"numba.*pip install 'pcrecon\[deviation\]'"):
        analyse(np.zeros((0, 3)), np.zeros((0, 3)))


def test_the_base_install_builds_a_laz_and_a_pcd_scan(tmp_path):
    # a fresh interpreter in which no extra's engine can be imported (what `pip install pcrecon`
    # gives), and no Open3D either (Blender 5.1's Python has no wheels of it)
    import laspy

    las = laspy.read(ROOT / "samples" / "office.laz")
    xyz = np.stack([las.x, las.y, las.z], 1)
    pcd = tmp_path / "office.pcd"
    header = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {len(xyz)}\n"
              f"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(xyz)}\nDATA binary\n")
    pcd.write_bytes(header.encode() + np.ascontiguousarray(xyz, "<f8").tobytes())
    code = (f"import sys\nfor m in {EXTRAS_ONLY + ('open3d',)!r}: sys.modules[m] = None\n"
            "from pcrecon.cli import main\n"
            f"assert main(['info', {str(ROOT / 'samples' / 'office.laz')!r}]) == 0\n"
            f"sys.exit(main(['build', {str(pcd)!r}, '-o', {str(tmp_path / 'out')!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    import json

    # the office's ground truth: its walls, openings and volume
    truth = json.loads((ROOT / "samples" / "office.gt.json").read_text())
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["counts"]["wall_faces"] == len(truth["wall_faces"])
    assert report["counts"]["doors"] + report["counts"]["windows"] == len(truth["openings"])
    assert report["solid"]["volume_m3"] == pytest.approx(truth["interior_volume"], rel=0.02)
    assert (tmp_path / "out" / "model.ifc").stat().st_size > 0
