"""Optional engines: what the base install lacks is named, with the extra that brings it."""

from __future__ import annotations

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
    for name in ("dask", "scikit-learn", "trimesh"):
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
