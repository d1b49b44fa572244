"""Benchmark of the steel deviation job (seed 003): registration and per-member answers.

Run:  .venv/bin/python bench/bench_deviation.py [--seeds 10] [--quick] [--members-only]
        .venv/bin/python bench/bench_deviation.py --protocol [--designs staal,example,frame] [--seeds 10]
Writes bench/results/deviation.md (+ .json) and prints the same markdown; --members-only reruns
the per-member section alone (about 4 minutes) and replaces it in both files.  --protocol runs
the site-scan protocol of issue 21 (:func:`pcrecon.synth.steel.simulate_site_scan`) on the
held-out seeds 100-109 and writes bench/results/deviation_protocol_<designs>.md (+ .json).
The M3C2 comparison with py4dgeo is bench/bench_m3c2.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
IFC = ROOT.parent / "shared" / "data" / "ifc"

from pcrecon.deviation import baselines, registration as reg  # noqa: E402
from pcrecon.geometry.fitting import se3  # noqa: E402
from pcrecon.deviation.sample_ifc import load_design, sample_design  # noqa: E402
from pcrecon.synth.steel import simulate_steel_scan  # noqa: E402


def centred(sim, s):
    cs, cd = sim.xyz.mean(axis=0), s.xyz.mean(axis=0)
    Tin, Tout = np.eye(4), np.eye(4)
    Tin[:3, 3], Tout[:3, 3] = -cs, cd
    Tg = np.linalg.inv(Tout) @ sim.scan_to_design() @ np.linalg.inv(Tin)
    return sim.xyz - cs, s.xyz - cd, Tg


def rms_err(S, good, T, Tg):
    p = S[good]
    return float(np.sqrt(np.mean(np.sum((reg.apply(T, p) - reg.apply(Tg, p)) ** 2, axis=1))))


def bench_registration(name, seeds, density, methods=True):
    d = load_design(IFC / name)
    s = sample_design(d, 0.02)
    rows = []
    for seed in seeds:
        sim = simulate_steel_scan(d, seed=seed, density=density)
        S, D, Tg = centred(sim, s)
        good = sim.element >= 0
        row = {"seed": seed, "n": len(S)}
        if methods:
            cv = 0.3
            Sc, Dc = reg._voxel_down(S, cv), reg._voxel_down(D, cv)
            Sc = Sc[~reg.dominant_plane_mask(Sc, cv)]
            t = time.perf_counter()
            T4, _ = baselines.coarse_4pcs(Sc, Dc, delta=cv, seed=seed)
            row["4pcs"] = (rms_err(S, good, T4, Tg), time.perf_counter() - t)
            t = time.perf_counter()
            from scipy.spatial import cKDTree

            tree = cKDTree(Dc)
            best, Tf = -1, np.eye(4)
            for k in range(12):  # the same restarts as register()
                Tk = reg.coarse_fpfh_ransac(Sc, Dc, voxel=cv, seed=seed * 1000 + k)
                fk = reg.evaluate(Tk, Sc, tree, 1.5 * cv)[0]
                if fk > best:
                    best, Tf = fk, Tk
                if best >= 0.85:
                    break
            row["fpfh"] = (rms_err(S, good, Tf, Tg), time.perf_counter() - t)
            t1 = time.perf_counter()
            T1 = se3(np.zeros(3), np.zeros(3)) @ Tf  # fine stages from the FPFH pose
            Sf = reg._voxel_down(S, 0.05)
            sub = np.random.default_rng(0).permutation(len(D))[:400000]
            Dn, Nn = D[sub], s.normals[sub].astype(float)
            t = time.perf_counter()
            Tn = baselines.fine_ndt(Sf, reg._voxel_down(D, 0.02), T1, cell_sizes=(1.2, 0.6, 0.3, 0.2))
            row["ndt"] = (rms_err(S, good, Tn, Tg), time.perf_counter() - t)
            t = time.perf_counter()
            Ti = reg.fine_icp(reg._voxel_down(S, 0.15), Dn[:60000], Nn[:60000], T1, distances=(0.9, 0.3, 0.09))
            Ti = reg.fine_icp(Sf, Dn, Nn, Ti, distances=(0.05, 0.02, 0.012))
            row["icp"] = (rms_err(S, good, Ti, Tg), time.perf_counter() - t)
            t = time.perf_counter()
            Tgi = reg.fine_icp(reg._voxel_down(S, 0.15), Dn[:60000], Nn[:60000], T1, distances=(0.9, 0.3, 0.09),
                               method="gicp")
            Tgi = reg.fine_icp(Sf, Dn, Nn, Tgi, distances=(0.05, 0.02, 0.012), method="gicp")
            row["gicp"] = (rms_err(S, good, Tgi, Tg), time.perf_counter() - t)
            del t1
        t = time.perf_counter()
        # a scan without stations gets them estimated (what analyse() does)
        for key, kw in (("pipeline", {"design_triangles": [e.triangles() for e in d.elements]}),
                        ("pipeline_stations", {"stations": sim.scan_stations, "station_index": sim.station_index})):
            t = time.perf_counter()
            try:
                r = reg.register(sim.xyz, s.xyz, s.normals, seed=seed, design_element=s.element, **kw)
                row[key] = (rms_err(sim.xyz, good, r.transform, sim.scan_to_design()), time.perf_counter() - t,
                            r.method)
            except Exception as exc:  # noqa: BLE001 - a failure is a result here
                row[key] = (float("inf"), time.perf_counter() - t, f"failed: {exc}")
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def bench_members(name, seeds, density, stations=True, design=None, per_point=True):
    """Per-member answers against the simulated truth.

    ``stations``: give the analysis the scanner positions and (``per_point``) the station of
    every point (what an E57 file carries; without ``per_point``: a stations file), or nothing
    (a bare LAS/PLY cloud).  A flag is wrong when the status
    disagrees with "the member moved (or bent) by more than the tolerance"; a missed flag whose
    move, minus its part along the directions the analysis reports as weak (not constrained by
    any visible face), stays within the tolerance is counted apart as "unobservable".
    """
    from pcrecon.workflows.deviation import analyse

    d = design if design is not None else load_design(IFC / name)
    out = []
    for seed in seeds:
        sim = simulate_steel_scan(d, seed=seed, density=density)
        kw = {"stations": sim.scan_stations} if stations else {}
        if stations and per_point:
            kw["station_index"] = sim.station_index
        t = time.perf_counter()
        res = analyse(d, sim.xyz, tolerance=0.01, seed=seed, **kw)
        dt = time.perf_counter() - t
        em, en, false_alarm, missed, unobservable, n_moved, n_nom = [], [], 0, 0, 0, 0, 0
        weak_only, seen_through = [], []
        unbuilt_reported = 0
        for m in res.members:
            tr = sim.members[m.index]
            truth = tr.max_displacement > 0.01
            # a member not built is "not scanned"; "within tolerance" would say it is there
            unbuilt_reported += tr.status == "unbuilt" and m.status != "not scanned"
            if m.status == "not scanned":
                if truth:
                    missed += 1
                continue
            W = m.weak_directions
            obs = tr.translation - W.T @ (W @ tr.translation)
            e = float(np.linalg.norm(m.displacement - obs))
            flagged = m.status == "out of tolerance"
            if flagged and truth and tr.status == "moved" and np.linalg.norm(obs) <= 0.01 and len(W):
                # a move the fit cannot see, flagged by the rays seen through the member
                how = (f"{m.see_through} rays, >= {m.vacated * 1000:.0f} mm vacated" if m.see_through >= 3 else
                       "by the shift measured along a weak direction")
                seen_through.append(f"{d.elements[m.index].name} moved "
                                    f"({', '.join(f'{v * 1000:.1f}' for v in tr.translation)}) mm: {how}")
            if flagged and not truth:
                false_alarm += 1
            elif truth and not flagged:
                if tr.status == "moved" and np.linalg.norm(obs) <= 0.01 and len(W):
                    unobservable += 1
                    weak_only.append(f"{d.elements[m.index].name} moved "
                                     f"({', '.join(f'{v * 1000:.1f}' for v in tr.translation)}) mm, "
                                     f"{len(W)} weak direction(s), {np.linalg.norm(obs) * 1000:.1f} mm observable")
                else:
                    missed += 1
            if tr.status == "moved":
                em.append(e)
                n_moved += 1
            elif tr.status == "nominal":
                en.append(e)
                n_nom += 1
        p = sim.xyz[sim.element >= 0]
        T, Tg = res.registration.transform, sim.scan_to_design()
        reg_err = float(np.sqrt(np.mean(np.sum((reg.apply(T, p) - reg.apply(Tg, p)) ** 2, axis=1))))
        row = {"seed": seed, "stations": stations, "per_point": bool(stations and per_point), "density": density,
               "time": dt, "timings": res.timings, "moved": n_moved,
               "nominal": n_nom, "registration_mm": reg_err * 1000,
               "moved_err_med": float(np.median(em)) if em else None, "moved_err_max": float(np.max(em)) if em else None,
               "moved_le_2mm": int(np.sum(np.array(em) <= 0.002)),
               "nominal_err_med": float(np.median(en)), "nominal_err_max": float(np.max(en)),
               "nominal_le_2mm": int(np.sum(np.array(en) <= 0.002)),
               "false_alarms": false_alarm, "missed": missed, "unobservable": unobservable,
               "wrong_flags": false_alarm + missed + unobservable, "weak_only": weak_only,
               "unbuilt": sum(t.status == "unbuilt" for t in sim.members), "unbuilt_reported": int(unbuilt_reported),
               "seen_through": seen_through}
        out.append(row)
        print(json.dumps(row), flush=True)
    return out


def member_table(rows):
    lines = ["| seed | registration err (mm) | moved <= 2 mm | max err moved (mm) | nominal <= 2 mm | max err nominal (mm) "
             "| wrong flags | of which: false alarms / missed / missed, move along weak directions only "
             "| unbuilt members not reported \"not scanned\" | time s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['registration_mm']:.2f} | {r['moved_le_2mm']}/{r['moved']} | "
                     f"{r['moved_err_max'] * 1000:.2f} | {r['nominal_le_2mm']}/{r['nominal']} | "
                     f"{r['nominal_err_max'] * 1000:.2f} | {r['wrong_flags']} | {r['false_alarms']} / {r['missed']} / "
                     f"{r['unobservable']} | {r['unbuilt_reported']} of {r['unbuilt']} | {r['time']:.0f} |")
    return lines


def bench_frame_registration(seeds, density):
    """Default pipeline on the generated steel frame (pcrecon.synth.steel.steel_frame)."""
    from pcrecon.synth.steel import steel_frame

    d = steel_frame()
    s = sample_design(d, 0.02)
    rows = []
    for seed in seeds:
        sim = simulate_steel_scan(d, seed=seed, density=density)
        good = sim.element >= 0
        row = {"seed": seed}
        for key, kw in (("bare", {"design_triangles": [e.triangles() for e in d.elements]}),
                        ("stations", {"stations": sim.scan_stations, "station_index": sim.station_index})):
            t = time.perf_counter()
            r = reg.register(sim.xyz, s.xyz, s.normals, seed=seed, design_element=s.element, **kw)
            row[key] = {"err": rms_err(sim.xyz, good, r.transform, sim.scan_to_design()),
                        "time": time.perf_counter() - t, "method": r.method}
        rows.append(row)
        print(json.dumps(rows[-1]), flush=True)
    return rows


#: the per-member runs: (key in deviation.json, density points/m^2, stations given, station of every point)
MEMBER_RUNS = (("members", 800, True, True), ("members_without_stations", 800, False, False),
               ("members_2500", 2500, True, True), ("members_2500_stations_only", 2500, True, False),
               ("members_2500_without_stations", 2500, False, False))


def member_runs(seeds):
    """Every run of :data:`MEMBER_RUNS` on IFC-staal.ifc: dict key -> rows of :func:`bench_members`."""
    return {key: bench_members("IFC-staal.ifc", seeds, dens, stations=st, per_point=pp)
            for key, dens, st, pp in MEMBER_RUNS}


def _what(r):
    if r["per_point"]:
        return "with the stations and the station of every point"
    return "with the stations only (a stations file)" if r["stations"] else "without stations (estimated)"


def member_section(runs):
    """Markdown lines of the per-member section (``runs``: :func:`member_runs`)."""
    lines = ["### Per-member answers, IFC-staal.ifc (tolerance 10 mm)", "",
             "Displacement errors are measured in the directions the visible faces constrain: a direction "
             "carried by fewer than 20 points' worth of information, or with a standard error above 0.6 mm "
             "(a beam whose ends are hidden cannot show an axial shift), is reported as zero and listed as a "
             "weak direction.  The member fit is point-to-plane inside a design face and point-to-surface "
             "beyond its outline: the underside of a flat bar moved across its width overhangs its design "
             "edge, which measures the move once the scan reaches the face's opposite edge too (an edge held "
             "from one side only, or points that another member's face in line explains, count for "
             "nothing).  A weak direction that 8 to 20 points constrain (the 8 mm side of a flat bar seen "
             "by a dozen points) is still measured for the flag: beyond the tolerance by three standard "
             "errors, it flags the member, without entering the reported displacement.  A member whose "
             "points other members' design faces explain as well (a flat bar not built, its underside in "
             "line with the flange beside it) is \"not scanned\".  Registration error as above (whole "
             "pipeline, scan -> design).", "",
             "Scanner rays (`pcrecon.deviation.visibility`): with the station of every point (as an E57 scan "
             "carries them), a member is also flagged when 3 or more rays pass through its design faces "
             "more than the tolerance + 6 mm inside their outline and end on a member surface farther behind "
             "than a member within tolerance could be.  With the stations only, a point's rays are followed "
             "only when no station sees it (nothing of the design in front but its own member), and it counts "
             "when every station's ray crosses the same member.  Stations estimated from a bare scan are used to match points to the faces turned "
             "towards a scanner, never for rays (they stand near the true ones, not at them: followed, "
             "their rays gave 16-22 false flags per scan).  A false alarm is a member flagged that did not "
             "move (an unbuilt member included); the simulated density is before occlusion: 800 points/m^2 "
             "is a 35 mm spacing, 2500 (the simulator's default) 20 mm; a terrestrial scanner at 20 m gives "
             "a few millimetres.", ""]
    for key, dens, st, pp in MEMBER_RUNS:
        rows = runs[key]
        lines += [f"{dens} points/m^2, {_what(rows[0])}:", ""]
        lines += member_table(rows)
        caught = [f"seed {r['seed']}: " + ", ".join(r["seen_through"]) for r in rows if r.get("seen_through")]
        if caught:
            lines += ["", "Moves the fit does not report (beyond the tolerance only along weak directions), "
                      "flagged all the same: " + "; ".join(caught) + ".  The vacated depth is the deepest "
                      "crossing inside the face, a lower bound of the move in the face's plane."]
        weak = [f"seed {r['seed']}: " + ", ".join(r["weak_only"]) for r in rows if r["weak_only"]]
        if weak:
            lines += ["", "Misses whose move lies (beyond the tolerance) only along weak directions: "
                      + "; ".join(weak) + "."]
        lines.append("")
    lines += ["The seed-0 stripstaal at 800 points/m^2 lies level with the bottom flange of an HEA180, one long "
              "edge on the flange's edge, and moved towards it (-18.7 mm) and along its axis (26.4 mm): the part "
              "of its underside that would overhang the design edge is inside the flange (hidden), its free 8 mm "
              "side holds one point at this density (a dozen at 2500, which flag it with the station of every "
              "point; with the stations only, or none, the move stays weak), the strip it left along its free edge is crossed by too few rays that reach a surface behind it (an empty strip without "
              "such rays is no evidence: it may be occluded), and the scan reaches one of its ends.  The report "
              "lists the weak directions of every member so that an inspector knows what was not measured."]
    return lines


#: protocol designs: name -> (design spacing m, scan density points/m^2 before occlusion)
PROTOCOL = {"staal": ("IFC-staal.ifc", 0.02, 400.0), "example": ("example.ifc", 0.02, 400.0),
            "frame": (None, 0.04, 100.0)}
#: seeds never looked at while tuning (0-9 were the development set)
HELD_OUT = tuple(range(100, 110))


def previous_register():
    """``register`` of the commit before the level/yaw coarse stage (the FPFH-first pipeline),
    loaded from git into a private module, for its time beside the new one's."""
    import importlib.util
    import subprocess
    import tempfile

    src = subprocess.run(["git", "-C", str(ROOT), "show", "c6f8c2a:pcrecon/deviation/registration.py"],
                         check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "registration_prev.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("registration_prev", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["registration_prev"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod.register


def protocol_design(key, seed):
    """The design of one protocol pose: a real IFC, or for "frame" a generated frame of 500+
    members whose settings are drawn from the seed."""
    from pcrecon.synth.steel import random_frame

    name = PROTOCOL[key][0]
    return load_design(IFC / name) if name else random_frame(np.random.default_rng([seed, 500]))


def member_scores(res, sim, tol=0.01):
    """Per-member answers of an analysis against the simulated truth (see :func:`bench_members`)."""
    moved_err, moved_flagged, n_moved, false_flags, unbuilt_bad, unobs, moved_seen = [], 0, 0, [], 0, 0, 0
    for m in res.members:
        tr = sim.members[m.index]
        flagged = m.status == "out of tolerance"
        if tr.status == "unbuilt":
            unbuilt_bad += m.status != "not scanned"
            continue
        if tr.status == "moved":
            n_moved += 1
            moved_flagged += flagged
            if m.status != "not scanned":
                moved_seen += 1
                W = m.weak_directions
                obs = tr.translation - W.T @ (W @ tr.translation)
                moved_err.append(float(np.linalg.norm(m.displacement - obs)))
                unobs += (not flagged) and np.linalg.norm(obs) <= tol and len(W) > 0
        elif flagged:
            false_flags.append({"index": int(m.index), "name": res.design.elements[m.index].name,
                                "flagged_by": list(getattr(m, "flagged_by", ()))})
    return {"moved": n_moved, "moved_scanned": moved_seen, "moved_flagged": int(moved_flagged), "moved_unobservable_unflagged": int(unobs),
            "moved_le_2mm": int(np.sum(np.array(moved_err) <= 0.002)), "moved_measured": len(moved_err),
            "moved_err_max_mm": float(np.max(moved_err) * 1000) if moved_err else None,
            "false_flags": len(false_flags), "false_flag_members": false_flags, "unbuilt": sum(t.status == "unbuilt" for t in sim.members),
            "unbuilt_not_reported_missing": int(unbuilt_bad)}


def bench_protocol(keys, seeds, members=True, previous=3, log=None):
    """The issue-21 protocol: per pose the registration error, evidence, sigma and (``members``)
    the per-member answers; the previous version's registration on the first ``previous`` poses.
    ``log``: a path each pose's row is appended to as one JSON line when it is done."""
    from pcrecon.errors import PcreconError
    from pcrecon.synth.steel import simulate_site_scan
    from pcrecon.workflows.deviation import analyse

    prev = previous_register() if previous else None
    rows = []
    for key in keys:
        _, spacing, density = PROTOCOL[key]
        for k, seed in enumerate(seeds):
            d = protocol_design(key, seed)
            s = sample_design(d, spacing)
            sim = simulate_site_scan(d, seed, density=density)
            good = sim.element >= 0
            row = {"design": key, "seed": seed, "members_in_design": len(d.elements), "scan_points": len(sim.xyz),
                   "partial": seed % 3 == 2, "tilt_deg": float(np.degrees(np.arccos(sim.transform[2, 2]))),
                   "offset_m": float(np.linalg.norm(sim.transform[:3, 3]))}
            t = time.perf_counter()
            try:
                if members:
                    res = analyse(d, sim.xyz, tolerance=0.01, seed=seed, spacing=spacing)
                    r = res.registration
                    row.update(member_scores(res, sim))
                else:
                    r = reg.register(sim.xyz, s.xyz, s.normals, seed=seed, design_element=s.element,
                                     design_triangles=[e.triangles() for e in d.elements])
                row.update(reg_mm=rms_err(sim.xyz, good, r.transform, sim.scan_to_design()) * 1000,
                           reg_time=r.time, fitness=r.fitness, sigma=r.sigma,
                           members_seen=r.evidence.get("members", {}).get("members_seen"),
                           members_agreeing=r.evidence.get("members", {}).get("members_agreeing"), error=None)
            except PcreconError as exc:
                row.update(reg_mm=float("inf"), error=str(exc))
            row["time"] = time.perf_counter() - t
            if prev is not None and k < previous:
                t = time.perf_counter()
                try:
                    rp = prev(sim.xyz, s.xyz, s.normals, seed=seed, design_element=s.element,
                              design_triangles=[e.triangles() for e in d.elements])
                    row["prev_reg_mm"] = rms_err(sim.xyz, good, rp.transform, sim.scan_to_design()) * 1000
                except PcreconError as exc:
                    row["prev_reg_mm"], row["prev_error"] = float("inf"), str(exc)
                row["prev_time"] = time.perf_counter() - t
            rows.append(row)
            print(json.dumps(row, default=str), flush=True)
            if log is not None:
                with open(log, "a") as f:
                    f.write(json.dumps(row, default=str) + "\n")
    return rows


def protocol_section(rows):
    lines = ["## Steel deviation: site-scan protocol (issue 21), held-out seeds 100-109", "",
             "`pcrecon.synth.steel.simulate_site_scan`: 10-30 % of the members unbuilt, 2-10 built parts not in "
             "the design, 10 members moved 10-60 mm, 4-8 stations around and 1-3 inside (every third seed: from "
             "one side, half the structure scanned), 2 mm noise, any yaw, tilt 0-5 deg, offset 0-1000 m.  "
             "IFC-staal and example.ifc are real designs; \"frame\" is a generated frame of 500+ members whose "
             "bays, storeys and sections are drawn from wide ranges per seed.  Registration error: RMS over the "
             "true scan points of |T_est p - T_true p|; sigma: the reported 1-sigma translation (max axis).  "
             "Moved: flagged / scanned (a moved member in the unscanned half of a partial scan is \"not scanned\"), "
             "within 2 mm of the truth (along the directions the faces constrain) / measured.  "
             "Previous version (commit c6f8c2a, FPFH first) on the first poses of each design, same run.", "",
             "| design | seed | members | scan pts | partial | tilt deg | offset m | reg err mm | sigma mm | "
             "members agreeing | moved flagged | moved <= 2 mm | false flags | unbuilt not 'not scanned' | "
             "moved err max mm | time s | previous: err mm / time s |", "|" + "---|" * 17]
    for r in rows:
        sig = max(r["sigma"]["translation_m"]) * 1000 if r.get("sigma") else float("nan")
        prev = (f"{r['prev_reg_mm']:.2f} / {r['prev_time']:.0f}" if "prev_time" in r else "")
        mv = f"{r.get('moved_flagged', '-')}/{r.get('moved_scanned', '-')}"
        le = f"{r.get('moved_le_2mm', '-')}/{r.get('moved_measured', '-')}"
        lines.append(f"| {r['design']} | {r['seed']} | {r['members_in_design']} | {r['scan_points']} | "
                     f"{'yes' if r['partial'] else ''} | {r['tilt_deg']:.1f} | {r['offset_m']:.0f} | "
                     f"{r['reg_mm']:.2f} | {sig:.3f} | {r.get('members_agreeing')}/{r.get('members_seen')} | {mv} | {le} | "
                     f"{r.get('false_flags', '-')} | {r.get('unbuilt_not_reported_missing', '-')} | "
                     f"{'-' if r.get('moved_err_max_mm') is None else format(r['moved_err_max_mm'], '.2f')} | "
                     f"{r['time']:.0f} | {prev} |")
    for key in sorted({r["design"] for r in rows}):
        rr = [r for r in rows if r["design"] == key]
        ok = sum(r["reg_mm"] <= 3 for r in rr)
        lines += ["", f"{key}: registration <= 3 mm in {ok}/{len(rr)} poses"
                  + "".join(f"; seed {r['seed']}: {r['error']}" for r in rr if r.get("error"))]
    return lines


def protocol_main(a):
    keys = [k.strip() for k in a.designs.split(",")]
    seeds = [int(x) for x in a.seed_list.split(",")] if a.seed_list else list(HELD_OUT[: a.seeds])
    out = ROOT / "bench" / "results" / f"deviation_protocol_{'_'.join(keys)}.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = bench_protocol(keys, seeds, members=not a.registration_only, previous=a.previous,
                          log=out.with_suffix(".jsonl"))
    text = "\n".join(protocol_section(rows)) + "\n"
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1, default=str))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--protocol", action="store_true", help="the issue-21 site-scan protocol (held-out seeds)")
    ap.add_argument("--designs", default="staal,example,frame")
    ap.add_argument("--registration-only", action="store_true", help="protocol: no member analysis")
    ap.add_argument("--previous", type=int, default=3, help="protocol: poses per design also run on the previous version")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-list", default=None,
                    help="protocol: comma-separated seeds instead of the first --seeds held-out ones")
    ap.add_argument("--quick", action="store_true", help="3 seeds, no method comparison on example.ifc")
    ap.add_argument("--members-only", action="store_true",
                    help="rerun only the per-member section (seeds 0-4) and replace it in the results")
    a = ap.parse_args(argv)
    if a.protocol:
        return protocol_main(a)
    seeds = list(range(3 if a.quick else a.seeds))
    if a.members_only:
        return members_only()
    lines = ["## Steel deviation (seed 003)", "",
             "Simulated as-built scans of real IFC designs (`../shared/data/ifc`): 30 % of the members unbuilt, "
             "5 members moved 15-50 mm (rotations up to 0.1 deg), 2 bent (sag 20-50 mm), 2 mm range noise, "
             "ray-cast occlusion from 4 stations, a ground patch and outliers, then a random rigid pose "
             "(any yaw, tilt up to 5 deg, 50-100 m offset). Error = RMS over the true scan points of "
             "|T_est p - T_true p|. Machine: 2 cores shared with other jobs "
             "(load average 2-10), so times vary by a factor of about 3.", ""]
    reg_rows = bench_registration("IFC-staal.ifc", seeds, 800)
    def col(k, i):
        return np.array([r[k][i] for r in reg_rows])
    lines += ["### Registration, IFC-staal.ifc (77 members), %d seeded poses" % len(seeds), "",
              "| stage | method | success (err < 0.5 m coarse / < 3 mm fine) | median error | max error | median time s |",
              "|---|---|---|---|---|---|"]
    for k, stage, lim, unit in (("4pcs", "coarse", 0.5, "m"), ("fpfh", "coarse", 0.5, "m"),
                                ("ndt", "fine (from FPFH)", 0.003, "mm"), ("icp", "fine (from FPFH)", 0.003, "mm"),
                                ("gicp", "fine (from FPFH)", 0.003, "mm"), ("pipeline", "default: auto+icp+member consensus, stations estimated", 0.003, "mm"),
                                ("pipeline_stations", "default, with the scanner stations", 0.003, "mm")):
        e, t = col(k, 0), col(k, 1)
        sc = 1000 if unit == "mm" else 1
        name = {"4pcs": "4PCS + LCP (ours)", "fpfh": "FPFH + RANSAC (Open3D, 12 restarts)", "ndt": "3D-NDT coarse-to-fine (ours)",
                "icp": "point-to-plane ICP (Open3D)", "gicp": "GICP (Open3D)", "pipeline": "register()",
                "pipeline_stations": "register(stations=..., station_index=...)"}[k]
        lines.append(f"| {stage} | {name} | {int(np.sum(e < lim))}/{len(e)} | {np.median(e) * sc:.3g} {unit} | "
                     f"{np.max(e) * sc:.3g} {unit} | {np.median(t):.1f} |")
    lines += ["", "Paper (seed 003): coarse 0.261 m (skylight) and 0.068 m (station roof), fine 3D-NDT 7.2 mm.", ""]
    ex = bench_registration("example.ifc", seeds[:3], 400, methods=False)
    e = np.array([r["pipeline"][0] for r in ex])
    lines += [f"example.ifc (85 elements incl. slabs/walls excluded by class: 43 beams, 42 columns), default pipeline: "
              f"{int(np.sum(e < 0.003))}/{len(e)} within 3 mm, median {np.median(e) * 1000:.2f} mm, "
              f"median time {np.median([r['pipeline'][1] for r in ex]):.1f} s.", ""]
    fr = bench_frame_registration(seeds[:5], 250)
    from pcrecon.synth.steel import steel_frame

    for key, what in (("bare", "default pipeline (stations estimated from the scan)"),
                      ("stations", "with the scanner stations")):
        e = np.array([r[key]["err"] for r in fr])
        lines += [f"Generated steel frame (`pcrecon.synth.steel.steel_frame`, {len(steel_frame().elements)} I-section "
                  f"members, same simulation at 250 points/m^2), {what}: {int(np.sum(e < 0.003))}/{len(e)} within 3 mm, "
                  f"median {np.median(e) * 1000:.2f} mm, max {np.max(e) * 1000:.2f} mm "
                  f"({', '.join(f'{v * 1000:.2f}' for v in e)}), median time "
                  f"{np.median([r[key]['time'] for r in fr]):.1f} s.", ""]
    off = [f"seed {r['seed']}: {r['bare']['err'] * 1000:.1f} mm" for r in fr if r["bare"]["err"] >= 0.003]
    if off:
        lines += [f"Without stations ({'; '.join(off)}) the scan settles about one flange thickness off (the "
                  "frame's beam flanges are 13.5 mm plates; with a sparse scan point-to-plane ICP is as happy on "
                  "their far faces).  With the stations the fine stage ends with a point-to-plane ICP in which a "
                  "point only matches design faces turned towards its scanner (`registration.facing_icp`).", ""]
    else:
        lines += ["Repetitive flanges a plate thickness apart let plain point-to-plane ICP settle the whole scan "
                  "one flange thickness off (13.5 mm on seed 4 of the frame, before the stations were estimated): "
                  "the fine stage ends with a point-to-plane ICP in which a point only matches design faces "
                  "turned towards a scanner (`registration.facing_icp`), given or estimated.", ""]
    runs = member_runs(seeds[:5])
    lines += member_section(runs)
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "bench" / "results" / "deviation.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    (ROOT / "bench" / "results" / "deviation.json").write_text(json.dumps(
        {"registration": reg_rows, "example": ex, "frame": fr, **runs},
        indent=1, default=str))


def members_only():
    """Rerun the per-member section and put it in place of the one in bench/results/deviation.md (+ .json)."""
    out = ROOT / "bench" / "results" / "deviation.md"
    js = ROOT / "bench" / "results" / "deviation.json"
    head = out.read_text().split("### Per-member answers")[0]
    runs = member_runs(list(range(5)))
    text = head + "\n".join(member_section(runs)) + "\n"
    print(text)
    out.write_text(text)
    data = json.loads(js.read_text())
    data.update(runs)
    js.write_text(json.dumps(data, indent=1, default=str))


if __name__ == "__main__":
    main()
