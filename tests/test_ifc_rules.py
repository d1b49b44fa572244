"""buildingSMART's validation rules, the header policy and GlobalId stability (issue 22).

The rules (``../shared/tools/ifc-gherkin-rules``, the ones the official validation service runs)
need ifcopenshell 0.8.x in a venv of their own, made by ``make bsi-venv`` (``make test`` makes it):
in CI its absence is an error, elsewhere a skip.  They take 5-70 s per file, so they run on a
representative set of outputs of every command: ``build`` of the office sample in IFC4 and
IFC2X3, of the stairway (a stair, two storeys of slabs) with ``--crs`` (georeferenced) and of
the real room scan, ``scaffold`` of a generated facade, and deviation.ifc written on a design
made by others (Bonsai's project0-openings.ifc) compared with the design's own outcomes.
Every writer runs under ``-W error::DeprecationWarning``.
"""

from __future__ import annotations

import collections
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT.parent / "shared" / "tools"
RULES = TOOLS / "ifc-gherkin-rules"
BSI_PY = ROOT / ".venv-bsi" / "bin" / "python"
SAMPLES = ROOT / "samples"

#: the header policy of buildingSMART/validate (validate_header)
_ORIGINATING = re.compile(r"^[^-]+?\s-\s[^-]+?\s-\s\d+([.,;|]\d+)*$")
_STAMP = re.compile(r"^\d{4}-\d{2}-\d{2}T(?:[01]\d|2[0-3]):[0-5]\d:[0-5]\d(?:\.\d+)?(?:Z|[+-][01]\d:[0-5]\d)?$")
_VIEWS = {"IFC4": "ViewDefinition [ReferenceView_V1.2]", "IFC2X3": "ViewDefinition [CoordinationView_V2.0]"}


def _cli(*args, cwd):
    """pcrecon-ifc in a fresh interpreter that turns every DeprecationWarning into an error."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-m", "pcrecon.cli", *map(str, args)],
                          cwd=str(cwd), env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


@pytest.fixture(scope="module")
def outputs(tmp_path_factory, shared_data):
    """IFC outputs of every command: name -> path."""
    d = tmp_path_factory.mktemp("rules")
    out = {}
    for name, scan, extra in (("office_IFC4", SAMPLES / "office.laz", ()),
                              ("office_IFC2X3", SAMPLES / "office.laz", ("--schema", "IFC2X3")),
                              ("stairway_crs_IFC4", SAMPLES / "stairway.laz", ("--crs", "EPSG:25832")),
                              ("real_room_IFC2X3", shared_data / "scans" / "room_scan2.pcd", ("--schema", "IFC2X3"))):
        _cli("build", scan, "-o", d / name, "--quiet", *extra, cwd=d)
        out[name] = d / name / "model.ifc"
    from pcrecon import io
    from pcrecon.synth.scaffold import make_scaffold_scene

    scene = make_scaffold_scene(1002, bays=2, lifts=1, density=1200.0, origin=(691000.0, 5335000.0, 510.0))
    io.write(d / "facade.laz", scene.cloud)
    _cli("scaffold", d / "facade.laz", "-o", d / "scaffold", "--no-png", cwd=d)
    out["scaffold"] = d / "scaffold" / "scaffold.ifc"
    out["deviation"] = _deviation_ifc(shared_data / "ifc" / "project0-openings.ifc", d)
    return out


def _deviation_ifc(design, d):
    """deviation.ifc of measured walls of a design made by others (under -W error::DeprecationWarning)."""
    code = f"""
import sys, numpy as np, ifcopenshell
from pathlib import Path
from pcrecon.deviation.members import MemberDeviation
from pcrecon.deviation.report import write_deviation_ifc
f = ifcopenshell.open({str(design)!r})
ms = []
for i, w in enumerate(sorted(f.by_type("IfcWall"), key=lambda e: e.GlobalId)):
    d = 0.004 * (i + 1)
    ms.append(MemberDeviation(i, w.GlobalId, "IfcWall", w.Name or "", 500 + i, 0.8, d, 0.002, d + 0.003,
              d + 0.005, np.array([d, 0.0, 0.0]), np.zeros(3), d, 0.002, np.zeros(3),
              "out of tolerance" if d > 0.01 else "within tolerance", flagged_by=("p95",) if d > 0.01 else ()))
write_deviation_ifc({str(design)!r}, Path(sys.argv[1]), ms, source={str(design)!r})
"""
    path = d / "deviation.ifc"
    subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code, str(path)], check=True,
                   env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=300)
    return path


@pytest.fixture(scope="module")
def rules(tmp_path_factory):
    """run(ifc) -> the rules' outcomes (bsi_rules.py's JSON)."""
    ok = RULES.is_dir() and BSI_PY.is_file() and (ROOT / ".venv-bsi" / ".installed").is_file()
    if not ok:
        msg = f"the buildingSMART rules need {RULES} and the venv {BSI_PY.parent.parent} (make bsi-venv)"
        if os.environ.get("CI"):
            raise RuntimeError(msg)
        pytest.skip(msg)
    copy = tmp_path_factory.mktemp("bsi") / "rules"
    shutil.copytree(RULES, copy)  # the rules write into their folder

    def run(ifc):
        out = Path(str(ifc) + ".rules.json")
        env = dict(os.environ, BSI_RULES=str(copy), GHERKIN_PY=str(BSI_PY))
        subprocess.run([str(BSI_PY), str(TOOLS / "bsi_rules.py"), str(ifc), str(out)], env=env, check=True,
                       capture_output=True, timeout=900)
        return json.loads(out.read_text())

    return run


def _fails(result):
    return {f["code"]: f["failures"][:3] for f in result["features"] if f["status"] == "FAIL"}


def _outcomes(result):
    """Multiset of ERROR outcomes without instance ids (to compare a copy with its original)."""
    c = collections.Counter()
    for f in result["features"]:
        for o in f["failures"]:
            if o["severity"] == "ERROR":
                c[(f["code"], str(o.get("expected")), re.sub(r"#\d+", "#", str(o.get("observed"))))] += 1
    return c


@pytest.mark.parametrize("name", ["office_IFC4", "office_IFC2X3", "stairway_crs_IFC4", "real_room_IFC2X3", "scaffold"])
def test_every_command_output_passes_the_buildingsmart_rules(outputs, rules, name):
    result = rules(outputs[name])
    assert _fails(result) == {}
    ran = [f["code"] for f in result["features"] if f["status"] == "PASS"]
    assert len(ran) >= 20, ran  # the rules did run (and found something to check)
    # an exception means a rule did not check: only GEM004 on IFC2X3 (a resource the repository lacks)
    exc = [f["code"] for f in result["features"] if f["status"] == "EXCEPTION"]
    assert exc in ([], ["GEM004"]), exc


def test_deviation_ifc_adds_no_failure_the_design_did_not_have(outputs, rules, shared_data):
    design = rules(shared_data / "ifc" / "project0-openings.ifc")
    dev = rules(outputs["deviation"])
    added = _outcomes(dev) - _outcomes(design)
    assert added == collections.Counter()


@pytest.mark.parametrize("name", ["office_IFC4", "office_IFC2X3", "stairway_crs_IFC4", "scaffold", "deviation"])
def test_header_policy(outputs, name):
    import ifcopenshell

    f = ifcopenshell.open(str(outputs[name]))
    h = f.header
    assert _ORIGINATING.match(h.file_name.originating_system), h.file_name.originating_system
    assert h.file_description.description == (_VIEWS[f.schema],)
    assert _STAMP.match(h.file_name.time_stamp)
    org = h.file_name.organization[0]
    assert org and org.lower() != "unknown" and not re.fullmatch(r"[a-zA-Z]+", org)
    assert re.match(r"^(?!None$)(?!Unknown$).*[a-zA-Z].*\d.*$", h.file_name.preprocessor_version)
    # the real date: the input file's modification time, not 2000-01-01
    assert not h.file_name.time_stamp.startswith("2000-01-01")


def test_georeferencing_only_when_the_crs_is_known(outputs):
    import ifcopenshell
    import ifcopenshell.util.element as ue

    geo = ifcopenshell.open(str(outputs["stairway_crs_IFC4"]))
    (mc,) = geo.by_type("IfcMapConversion")
    assert mc.TargetCRS.Name == "EPSG:25832"
    local = ifcopenshell.open(str(outputs["office_IFC4"]))
    assert not local.by_type("IfcMapConversion") and not local.by_type("IfcProjectedCRS")
    frame = ue.get_pset(local.by_type("IfcSite")[0], "Pcrecon_LocalFrame")
    assert "local engineering frame" in frame["Frame"]
    report = json.loads((outputs["office_IFC4"].parent / "report.json").read_text())
    assert report["extra"]["ifc"]["crs"] is None and "local engineering frame" in report["extra"]["ifc"]["georeferencing"]


def test_storeys_on_the_datum_named_like_a_schedule(outputs, tmp_path):
    import ifcopenshell

    f = ifcopenshell.open(str(outputs["office_IFC4"]))
    (st,) = f.by_type("IfcBuildingStorey")
    assert (st.Name, st.Elevation) == ("00 Ground floor", 0.0)
    assert f.by_type("IfcSpace")[0].Name == "0.01"
    _cli("build", SAMPLES / "office.laz", "-o", tmp_path / "d", "--quiet", "--datum", "12.5", "--no-openings",
         cwd=tmp_path)
    g = ifcopenshell.open(str(tmp_path / "d" / "model.ifc"))
    assert g.by_type("IfcBuildingStorey")[0].Elevation == pytest.approx(12.5)
    # the same walls, lifted: the floor slab's top is at the datum in the world frame
    import ifcopenshell.geom

    s = ifcopenshell.geom.settings()
    s.set("use-world-coords", True)
    (slab,) = [e for e in g.by_type("IfcSlab") if e.PredefinedType == "FLOOR"][:1]
    z = np.array(ifcopenshell.geom.create_shape(s, slab).geometry.verts).reshape(-1, 3)[:, 2]
    assert z.max() == pytest.approx(12.5, abs=1e-6)


def _wall_ids(path):
    import ifcopenshell

    return {e.GlobalId for e in ifcopenshell.open(str(path)).by_type("IfcWall")}


def test_walls_keep_their_globalids_across_seeds_and_a_scan_thinned_by_half(outputs, tmp_path):
    import laspy

    base = _wall_ids(outputs["office_IFC4"])
    assert len(base) >= 6
    _cli("build", SAMPLES / "office.laz", "-o", tmp_path / "s1", "--quiet", "--seed", "1", cwd=tmp_path)
    las = laspy.read(str(SAMPLES / "office.laz"))
    half = laspy.LasData(las.header)
    half.points = las.points[::2].copy()
    half.write(str(tmp_path / "half.laz"))
    _cli("build", tmp_path / "half.laz", "-o", tmp_path / "half", "--quiet", cwd=tmp_path)
    assert _wall_ids(tmp_path / "s1" / "model.ifc") == base
    assert _wall_ids(tmp_path / "half" / "model.ifc") == base
    # another building shares none of them (nor any other id)
    import ifcopenshell

    a = {e.GlobalId for e in ifcopenshell.open(str(outputs["office_IFC4"])).by_type("IfcRoot")}
    b = {e.GlobalId for e in ifcopenshell.open(str(outputs["stairway_crs_IFC4"])).by_type("IfcRoot")}
    assert not a & b


def test_two_scaffold_files_share_no_globalid(outputs, tmp_path):
    import ifcopenshell

    from pcrecon import io
    from pcrecon.synth.scaffold import make_scaffold_scene

    scene = make_scaffold_scene(1003, bays=2, lifts=1, density=1200.0, origin=(691000.0, 5335000.0, 510.0))
    io.write(tmp_path / "facade.laz", scene.cloud)
    _cli("scaffold", tmp_path / "facade.laz", "-o", tmp_path / "s", "--no-png", cwd=tmp_path)
    a = {e.GlobalId for e in ifcopenshell.open(str(outputs["scaffold"])).by_type("IfcRoot")}
    b = {e.GlobalId for e in ifcopenshell.open(str(tmp_path / "s" / "scaffold.ifc")).by_type("IfcRoot")}
    assert len(a) > 50 and len(b) > 50 and not a & b


def test_web_ifc_reads_every_output_without_an_error_line(outputs):
    node = shutil.which("node")
    mod = ROOT / "tests" / "webifc" / "node_modules" / "web-ifc"
    if node is None or not mod.is_dir():
        if os.environ.get("CI"):
            raise RuntimeError("web-ifc is not installed (npm install --prefix tests/webifc)")
        pytest.skip("web-ifc not installed")
    script = ROOT / "tests" / "webifc" / "check.mjs"
    for name, path in outputs.items():
        proc = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, timeout=300,
                              cwd=str(ROOT / "tests" / "webifc"))
        lines = (proc.stdout + proc.stderr).splitlines()
        assert proc.returncode == 0 and not [ln for ln in lines if "error" in ln.lower()], (name, lines[-5:])


def test_deviation_ifc_is_deterministic_and_pcrecons_own(outputs, shared_data, tmp_path):
    import ifcopenshell

    design = shared_data / "ifc" / "project0-openings.ifc"
    again = _deviation_ifc(design, tmp_path)
    assert again.read_bytes() == outputs["deviation"].read_bytes()
    f, d = ifcopenshell.open(str(again)), ifcopenshell.open(str(design))
    ids = [e.GlobalId for e in f.by_type("IfcRoot")]
    assert len(set(ids)) == len(ids)
    new = [e for e in f.by_type("IfcRoot") if e.GlobalId not in {x.GlobalId for x in d.by_type("IfcRoot")}]
    assert new and all(e.OwnerHistory.OwningApplication.ApplicationIdentifier == "pcrecon" for e in new)
    # the design's own entities keep their owner history (the architect's authoring tool)
    walls = f.by_type("IfcWall")
    assert all(w.OwnerHistory is None or w.OwnerHistory.OwningApplication.ApplicationIdentifier != "pcrecon"
               for w in walls)
    assert {p.Name for p in f.by_type("IfcPropertySet")} >= {"Pcrecon_Deviation"}
