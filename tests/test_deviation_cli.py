"""End to end: simulated as-built scan of the real IFC-staal design -> ``pcrecon-ifc deviation``.

One scan (known rigid pose, known member moves and a bent member, 30 % of the
members unbuilt, 2 mm range noise, ground and outliers) is processed once by the
command; the tests compare every output with the ground truth.
"""

from __future__ import annotations

import csv
import json
import shutil
import subprocess

import numpy as np
import pytest

from pcrecon.cli import main

TOL = 0.01


def _moves(design):
    """Four beams moved perpendicular to their axis by 20-40 mm (known ground truth)."""
    beams = [i for i, e in enumerate(design.elements) if e.ifc_class == "IfcBeam"]
    beams = sorted(beams, key=lambda i: -design.elements[i].area())[:12:3]
    out = {}
    for k, i in enumerate(beams):
        v = design.elements[i].vertices
        c = v - v.mean(axis=0)
        ax = np.linalg.eigh(c.T @ c)[1][:, -1]
        side = np.cross(ax, [0, 0, 1.0])
        side /= np.linalg.norm(side)
        d = [side, -side, np.array([0, 0, 1.0]), side * 0.6 + np.array([0, 0, 0.8])][k]
        out[i] = (d / np.linalg.norm(d) * (0.02 + 0.0067 * 3 * k / 2), np.eye(3))
    return out


@pytest.fixture(scope="module")
def run(shared_data, tmp_path_factory):
    from pcrecon.cloud import PointCloud
    from pcrecon.deviation.sample_ifc import load_design
    from pcrecon.io import write
    from pcrecon.synth.scanner import write_e57
    from pcrecon.synth.steel import simulate_steel_scan

    ifc = shared_data / "ifc" / "IFC-staal.ifc"
    d = load_design(ifc)
    sim = simulate_steel_scan(d, seed=7, density=350, n_bent=1, moved=_moves(d))
    tmp = tmp_path_factory.mktemp("dev")
    # an E57 file, one scan per station with its pose, as a terrestrial scanner delivers it:
    # the command takes the stations from the poses
    cloud = PointCloud.from_global(sim.xyz, {"scan_index": sim.station_index})
    scan = tmp / "scan.e57"
    write_e57(scan, cloud, sim.scan_stations - cloud.offset)
    write(tmp / "scan.laz", PointCloud.from_global(sim.xyz))  # for the bad-input tests
    out = tmp / "out"
    code = main(["deviation", str(ifc), str(scan), "-o", str(out), "--tolerance", str(TOL)])
    return {"code": code, "out": out, "sim": sim, "design": d, "ifc": ifc, "tmp": tmp}


def test_deviation_command_succeeds_and_writes_every_output(run):
    assert run["code"] == 0
    names = {p.name for p in run["out"].iterdir()}
    assert {"registration.json", "deviation.laz", "deviation.ply", "members.csv", "members.json",
            "deviation.ifc", "deviation.bcf", "report.html", "heatmap.png", "histogram.png"} <= names


def test_registration_recovers_the_pose_within_3_mm(run):
    reg = json.loads((run["out"] / "registration.json").read_text())
    # the E57 poses gave the stations, and every point its station
    assert reg["stations"]["n"] == len(run["sim"].stations) and reg["stations"]["per_point"]
    est = np.array(reg["stations"]["design_frame"])
    assert np.abs(est - run["sim"].stations).max() < 0.01
    T = np.array(reg["transform"])
    sim = run["sim"]
    p = sim.xyz[sim.element >= 0]
    truth = p @ sim.scan_to_design()[:3, :3].T + sim.scan_to_design()[:3, 3]
    est = p @ T[:3, :3].T + T[:3, 3]
    rms = float(np.sqrt(np.mean(np.sum((est - truth) ** 2, axis=1))))
    assert rms <= 0.003, rms
    assert reg["fitness"] > 0.5 and reg["method"].endswith("icp") and reg["time"] > 0


def _rows(run):
    return json.loads((run["out"] / "members.json").read_text())["members"]


def test_moved_members_are_recovered_within_2_mm_and_flagged(run):
    rows = _rows(run)
    sim = run["sim"]
    moved = [m for m in sim.members if m.status == "moved"]
    assert len(moved) == 4
    for m in moved:
        r = rows[m.index]
        assert r["status"] == "out of tolerance", (m.index, r)
        est = np.array([r["dx"], r["dy"], r["dz"]])
        w = np.array(r["weak_directions"]).reshape(-1, 3)
        truth = m.translation - w.T @ (w @ m.translation)  # an unconstrained direction is reported as 0
        assert np.linalg.norm(est - truth) <= 0.002, (m.index, est, truth)


def test_unmoved_members_stay_within_2_mm_of_zero_and_are_not_flagged(run):
    rows = _rows(run)
    sim = run["sim"]
    for m in sim.members:
        r = rows[m.index]
        if m.status != "nominal" or r["status"] == "not scanned":
            continue
        assert r["status"] == "within tolerance", (m.index, r)
        if r["n_points"] >= 200 and r["coverage"] >= 0.5:
            assert r["displacement"] <= 0.002, (m.index, r)


def test_bent_member_is_flagged_and_unbuilt_members_are_not_scanned(run):
    rows = _rows(run)
    sim = run["sim"]
    bent = [m for m in sim.members if m.status == "bent"]
    assert bent and all(rows[m.index]["status"] == "out of tolerance" for m in bent if m.sag > TOL)
    unbuilt = [m for m in sim.members if m.status == "unbuilt"]
    missing = sum(rows[m.index]["status"] == "not scanned" for m in unbuilt)
    assert missing >= 0.8 * len(unbuilt)


def test_csv_laz_ifc_and_bcf_carry_the_member_results(run):
    import ifcopenshell
    import laspy
    from bcf.v3.bcfxml import BcfXml

    rows = _rows(run)
    with open(run["out"] / "members.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(csv_rows) == len(run["design"].elements) == len(rows)
    las = laspy.read(run["out"] / "deviation.laz")
    dims = set(las.point_format.dimension_names)
    assert {"deviation", "uncertainty", "element"} <= dims
    dev = np.asarray(las["deviation"])
    assert np.nanmedian(np.abs(dev)) < 0.004  # 2 mm noise, most members nominal
    f = ifcopenshell.open(str(run["out"] / "deviation.ifc"))
    import ifcopenshell.util.element as ue

    out = [r for r in rows if r["status"] == "out of tolerance"]
    ps = ue.get_psets(f.by_guid(out[0]["guid"]))["Pcrecon_Deviation"]
    assert ps["Status"] == "out of tolerance"
    # results in the design's length unit (IFC-staal: millimetres), pcrecon the owning application
    import ifcopenshell.util.unit

    scale = ifcopenshell.util.unit.calculate_unit_scale(f)
    assert ps["MaxAbsDeviation"] * scale == pytest.approx(out[0]["max_abs"], abs=1e-9)
    pset = [p for p in f.by_type("IfcPropertySet") if p.Name == "Pcrecon_Deviation"][0]
    assert pset.OwnerHistory.OwningApplication.ApplicationIdentifier == "pcrecon"
    assert f.header.file_name.originating_system.startswith("pcrecon project - ")
    # every flag says what raised it, in the JSON, the CSV and the pset alike
    assert all(r["flagged_by"] for r in out) and not any(r["flagged_by"] for r in rows if r["status"] != "out of tolerance")
    assert ps["FlaggedBy"] == " ".join(out[0]["flagged_by"]) == csv_rows[out[0]["index"]]["flagged_by"]
    bcf = BcfXml.load(run["out"] / "deviation.bcf")
    assert len(bcf.topics) == len(out)


def test_report_html_renders_in_headless_chromium_without_console_errors(run):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium is not installed (Debian package chromium)")
    html = run["out"] / "report.html"
    text = html.read_text()
    assert "http://" not in text and "https://" not in text  # self-contained
    p = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr",
                        "--v=0", "--virtual-time-budget=3000", "--dump-dom", html.as_uri()],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "<table" in p.stdout and "Members" in p.stdout
    console = [ln for ln in p.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]
    assert not console, console


def test_scan_that_does_not_overlap_the_design_fails_cleanly(run, capsys):
    from pcrecon.cloud import PointCloud
    from pcrecon.io import write

    rng = np.random.default_rng(0)
    # a scan of something else: a random box room
    pts = np.concatenate([np.c_[rng.uniform(0, 8, 20000), rng.uniform(0, 6, 20000), np.zeros(20000)],
                          np.c_[rng.uniform(0, 8, 20000), np.zeros(20000), rng.uniform(0, 3, 20000)],
                          rng.uniform(0, 8, (3000, 3))])
    scan = run["tmp"] / "other.laz"
    write(scan, PointCloud.from_global(pts + 100.0))
    out = run["tmp"] / "bad_out"
    code = main(["deviation", str(run["ifc"]), str(scan), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "does not" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("case", ["unsupported", "no_elements"])
def test_bad_design_fails_cleanly(run, shared_data, capsys, case):
    ifc = shared_data / "ifc" / "unsupported" / "ifc4rc4.ifc" if case == "unsupported" else run["ifc"]
    extra = ["--classes", "IfcWindow"] if case == "no_elements" else []
    out = run["tmp"] / f"bad_{case}"
    code = main(["deviation", str(ifc), str(run["tmp"] / "scan.laz"), "-o", str(out)] + extra)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("pcrecon-ifc: error:")
    assert not out.exists()


def test_stations_options_exclude_each_other(run, capsys):
    out = run["tmp"] / "bad_stations"
    st = run["tmp"] / "stations.txt"
    st.write_text("0 0 0\n")
    code = main(["deviation", str(run["ifc"]), str(run["tmp"] / "scan.laz"), "-o", str(out),
                 "--stations", str(st), "--no-stations"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--no-stations" in err[0]
    assert not out.exists()
