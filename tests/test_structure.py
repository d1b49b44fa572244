"""The code's structure (issue 20): one parameter convention, baselines off the product path."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from pcrecon.errors import InvalidParameter
from pcrecon.params import Params, param

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class _Demo(Params):
    what = "demo"
    size: float = param(0.5, "m, why")
    mode: str = param("a", "one of a, b")

    def validate(self) -> None:
        self._positive("size", unit="m")
        self._one_of("mode", ("a", "b"))


def test_params_base_validates_when_made_and_builds_from_dicts():
    assert _Demo.from_dict(None) == _Demo() and _Demo.from_dict({"size": 2.0}).size == 2.0
    assert _Demo.coerce(_Demo(size=3.0)).size == 3.0 and _Demo.coerce({"mode": "b"}).mode == "b"
    assert list(_Demo(size=1.0).to_dict().items()) == [("size", 1.0), ("mode", "a")]
    assert _Demo.table() == [("size", 0.5, "m, why"), ("mode", "a", "one of a, b")]
    assert _Demo().replace(size=4.0).size == 4.0
    for bad in ({"size": 0.0}, {"size": float("nan")}, {"size": True}, {"mode": "c"}):
        with pytest.raises(InvalidParameter):
            _Demo(**bad)
    with pytest.raises(InvalidParameter, match=r"unknown demo parameter\(s\) \['sise'\]"):
        _Demo.from_dict({"sise": 1.0})
    with pytest.raises(InvalidParameter):
        _Demo().replace(size=-1.0)
    with pytest.raises(InvalidParameter):
        _Demo.coerce([("size", 1.0)])


def test_method_params_share_the_base():
    from pcrecon.deviation.registration import RegistrationParams
    from pcrecon.edges.pipeline import EdgeParams
    from pcrecon.facades.openings import OPENING_PARAMS, FacadeOpeningParams
    from pcrecon.facades.recognize import FacadeParams
    from pcrecon.manhattan.openings import DEFAULTS, OpeningParams

    assert OPENING_PARAMS["behind"] == 1.2 and OPENING_PARAMS["min_sides"] == 2
    for cls in (RegistrationParams, EdgeParams, FacadeParams, OpeningParams, FacadeOpeningParams):
        assert issubclass(cls, Params)
        cls()  # the defaults are valid
    # the openings' dict of defaults is the dataclass's, in the order the reports list them
    assert list(DEFAULTS)[:3] == ["buffer", "closed_leaf_depth", "grid"] and DEFAULTS["buffer"] == 0.20
    assert DEFAULTS == OpeningParams().to_dict() and DEFAULTS["seen_through"] is True
    for cls, bad in ((RegistrationParams, {"coarse": "4pcs"}), (RegistrationParams, {"fine": "ndt"}),
                     (RegistrationParams, {"fine_voxel": 0}), (RegistrationParams, {"trim_rounds": -1}),
                     (EdgeParams, {"voxel": -1.0}), (FacadeParams, {"tol": 0.0}),
                     (OpeningParams, {"grid": 0.001}), (OpeningParams, {"sides": "reveal"}),
                     (FacadeOpeningParams, {"max_solid": 1.5}), (FacadeOpeningParams, {"min_sides": 5})):
        with pytest.raises(InvalidParameter):
            cls(**bad)


def test_building_params_are_the_dict_of_defaults_and_split_reads_them():
    from pcrecon.building import params as bprm

    cls = bprm.BuildingParams
    assert issubclass(cls, Params) and cls().room_cell is None
    # the dict of defaults is the table of the dataclass, in field order (what the reports list)
    assert bprm.DEFAULTS == {n: (d, doc) for n, d, doc in cls.table()} and list(bprm.DEFAULTS)[0] == "level_bin"
    assert bprm.DEFAULTS["wall_band"][0] == (1.0, 2.0) and bprm.DEFAULTS["seed"] == (0, "seed of the sampling")
    bp, room = bprm.split({"wall_band": [0.5, 1.5], "level_bin": "0.03", "seed": 2, "grid_xy": 0.03, "room_cell": None})
    assert bp == dict(cls().to_dict(), wall_band=(0.5, 1.5), level_bin=0.03, seed=2) and room == {"seed": 2, "grid_xy": 0.03}
    assert cls.from_dict({"wall_band": [0.5, 1.5]}).wall_band == (0.5, 1.5)
    with pytest.raises(InvalidParameter, match="unknown building parameter"):
        cls.from_dict({"levelbin": 0.02})
    for bad, msg in (({"level_bin": -1}, "'level_bin' must be a positive number"),
                     ({"max_slab": "x"}, "'max_slab' must be a number"),
                     ({"wall_band": (2.0, 1.0)}, "0 <= low < high"), ({"seed": "x"}, "'seed' must be an integer")):
        with pytest.raises(InvalidParameter, match=msg):
            bprm.split(bad)
    for bad in ({"level_bin": None}, {"level_bin": True}, {"wall_band": [1.0, 2.0]}, {"seed": 1.5}):
        with pytest.raises(InvalidParameter):
            cls(**bad)


def test_register_rejects_unknown_options_before_any_work():
    from pcrecon.deviation.registration import register

    pts = np.zeros((10, 3))
    with pytest.raises(InvalidParameter, match="unknown registration parameter"):
        register(pts, pts, pts, coarse_voxels=0.2)
    with pytest.raises(InvalidParameter, match="coarse registration"):
        register(pts, pts, pts, params={"coarse": "4pcs"})


def test_openings_reject_unknown_parameters_by_name():
    from pcrecon.manhattan.openings import detect_openings

    with pytest.raises(InvalidParameter, match=r"unknown opening parameter\(s\) \['buffr'\]"):
        detect_openings(np.zeros((10, 3)), (), (), {"buffr": 0.1})


def test_paper_baselines_are_off_the_product_path():
    """Only bench/ and tests import pcrecon.deviation.baselines (4PCS 7/10, NDT 0/10 in our bench)."""
    users = []
    for f in sorted((ROOT / "pcrecon").rglob("*.py")):
        if f.name == "baselines.py":
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            if any(n.endswith("deviation.baselines") for n in names):
                users.append(str(f.relative_to(ROOT)))
    assert users == []
    assert (ROOT / "pcrecon" / "deviation" / "baselines.py").is_file()  # kept for the benchmark


def test_openings_is_a_package_of_stage_modules_of_moderate_size():
    pkg = ROOT / "pcrecon" / "manhattan" / "openings"
    sizes = {f.name: len(f.read_text().splitlines()) for f in pkg.glob("*.py")}
    assert {"pipeline.py", "passes.py", "image.py", "sides.py", "evidence.py", "index.py"} <= set(sizes)
    assert max(sizes.values()) <= 600
    for f in pkg.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                assert node.end_lineno - node.lineno + 1 <= 120, (f.name, node.name)


def test_one_outlier_filter_two_engines_agree_off_the_threshold():
    """The edges method's Open3D SOR is the geometry filter's second engine, not a twin."""
    from pcrecon.geometry.neighbourhoods import statistical_outlier_mask

    rng = np.random.default_rng(3)
    g = np.c_[rng.uniform(0, 2, (4000, 2)), rng.normal(0, 0.002, 4000)]  # a noisy plane
    gx, gy = np.meshgrid(np.arange(8) * 0.6, np.arange(5) * 0.6)
    far = np.c_[gx.ravel(), gy.ravel(), np.full(40, 1.5)]  # sparse points 0.6 m apart, well off it
    xyz = np.r_[g, far]
    a = statistical_outlier_mask(xyz, k=8, std_ratio=2.0)
    b = statistical_outlier_mask(xyz, k=8, std_ratio=2.0, engine="open3d")
    assert not a[4000:].any() and not b[4000:].any()  # both drop every far point
    assert a[:4000].mean() > 0.95 and b[:4000].mean() > 0.95
    assert (a == b).mean() > 0.97  # differences only at the threshold
    with pytest.raises(InvalidParameter):
        statistical_outlier_mask(xyz, engine="pcl")


_STAGE_MODULES = ("reconstruct", "measure", "orient", "outlines", "solid", "sampling")


def _functions(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node.end_lineno - node.lineno + 1


def test_reconstruct_is_a_sequence_of_small_stages_over_frozen_results():
    import dataclasses

    from pcrecon.manhattan.measure import Measured
    from pcrecon.manhattan.orient import Pose
    from pcrecon.manhattan.outlines import Outlines
    from pcrecon.manhattan.solid import Interior, Primitives

    for mod in _STAGE_MODULES:
        for name, n in _functions(ROOT / "pcrecon" / "manhattan" / f"{mod}.py"):
            assert n <= (80 if name == "reconstruct" else 120), (mod, name, n)
    for cls in (Measured, Pose, Outlines, Primitives, Interior):
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, cls


def test_reconstruct_thresholds_are_named_with_their_reasons():
    from pcrecon.manhattan import params as prm

    table = prm.Thresholds.table()
    assert len(table) >= 25 and all(len(doc) > 20 for _, _, doc in table)
    assert isinstance(prm.THRESHOLDS, Params)
    # fixed thresholds are not user parameters: the model's parameter record is unchanged
    assert not set(prm.Thresholds.names()) & set(prm.DEFAULTS)
    with pytest.raises(InvalidParameter):
        prm.Thresholds(refine_stop=0.0)
    with pytest.raises(InvalidParameter):
        prm.Thresholds(min_on_planes=1.5)


def test_the_stages_composed_by_hand_give_reconstructs_model():
    """The orchestrator adds nothing to its stages: run one by one on the office sample,
    they give its corners, and those are the sample's true corners."""
    import json

    from pcrecon import io
    from pcrecon.geometry.transforms import from_pose
    from pcrecon.manhattan import params as prm
    from pcrecon.manhattan.measure import measure_stage
    from pcrecon.manhattan.orient import pose_stage
    from pcrecon.manhattan.outlines import outline_stage
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.manhattan.solid import on_planes, primitive_stage, solid_stage

    cloud = io.read(ROOT / "samples" / "office.laz")
    gt = json.loads((ROOT / "samples" / "office.gt.json").read_text())
    model = reconstruct(cloud, {"openings": False})
    m = measure_stage(cloud.xyz, prm.validate({"openings": False}), None)
    pose = pose_stage(m)
    ol = outline_stage(m, pose)
    pr = primitive_stage(ol, m.p)
    inner = solid_stage(pr)
    assert on_planes(m, pose, ol, pr) == model.stats["points_on_model_planes"]
    np.testing.assert_array_equal(from_pose(inner.corners, pose.angle, pose.pivot), model.corners)
    assert pose.angle == model.rotation and len(inner.faces) == len(model.wall_faces) == len(gt["wall_faces"])
    # every true corner within 2 cm
    true = np.asarray(gt["corners"], dtype=np.float64)
    d = np.linalg.norm(true[:, None] - model.corners[None], axis=2)
    assert len(model.corners) == len(true) and d.min(axis=1).max() < 0.02


def test_manhattan_and_scaffold_params_share_the_base_with_keyword_only_options():
    import inspect

    from pcrecon.manhattan import params as prm
    from pcrecon.manhattan.reconstruct import reconstruct
    from pcrecon.scaffold.pipeline import ScaffoldParams, detect_scaffold

    assert issubclass(prm.ManhattanParams, Params) and issubclass(ScaffoldParams, Params)
    # the dict of defaults is the table of the dataclass (what the reports list)
    assert prm.DEFAULTS == {n: (d, doc) for n, d, doc in prm.ManhattanParams.table()}
    assert prm.DEFAULTS["min_element"] == (0.15, "smallest structural element to model, m (stair riser)")
    # an instance means its fields that differ from the defaults
    assert prm.validate(prm.ManhattanParams(grid_xy=0.03, openings=False)) == {"grid_xy": 0.03, "openings": False}
    assert prm.validate({"grid_xy": 0.03, "seed": 2.0}) == {"grid_xy": 0.03, "seed": 2}
    for bad in ({"grid_xy": -1.0}, {"grid_xy": True}, {"merge_angle": 95.0}, {"density_frac": 1.0},
                {"seed": "x"}, {"openings": 1}):
        with pytest.raises(InvalidParameter):
            prm.ManhattanParams(**bad)
    with pytest.raises(InvalidParameter, match="unknown reconstruction parameter 'gridxy'"):
        prm.validate({"gridxy": 0.03})
    assert ScaffoldParams.from_dict({"voxel": 0.05}).voxel == 0.05
    for bad in ({"voxel": 0.0}, {"pixel": float("inf")}, {"seed": 1.5}):
        with pytest.raises(InvalidParameter):
            ScaffoldParams(**bad)
    for fn, data, options in ((reconstruct, "cloud", {"progress", "stations"}),
                              (detect_scaffold, "cloud", {"model", "progress"})):
        sig = inspect.signature(fn).parameters
        assert list(sig)[0] == data
        assert {n for n, p in sig.items() if p.kind is p.KEYWORD_ONLY} == options


def test_no_library_function_over_120_lines():
    """Issue 20, the scene generators (pcrecon.synth) included: no exemptions left."""
    long = []
    for f in sorted((ROOT / "pcrecon").rglob("*.py")):
        rel = f.relative_to(ROOT / "pcrecon")
        long += [f"{rel}:{name} ({n} lines)" for name, n in _functions(f) if n > 120]
    assert long == []


def test_deprecation_warnings_fail_the_tests_and_none_is_hidden_wholesale():
    import tomllib
    import warnings

    filters = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["filterwarnings"]
    assert filters[0] == "error::DeprecationWarning"
    for f in filters[1:]:
        action, message, category, module = (f.split(":") + ["", "", "", ""])[:4]
        if action == "ignore" and "Deprecation" in category:
            # a library's own warning: named by its message and the module that raises it
            assert message.strip() and module.strip(), f
    # and it is in force here: a DeprecationWarning raised in a test is an error
    with pytest.raises(DeprecationWarning):
        warnings.warn("deprecated", DeprecationWarning, stacklevel=1)
