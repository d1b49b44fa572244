"""pcrecon's whole-building reconstruction beside Cloud2BIM on the same generated buildings (issue 18,
"Speed and scale"), both scored by :func:`pcrecon.building.evaluate.score` against the exact truth.

Run (Cloud2BIM checked out in /tmp/cloud2bim and its requirements in the venv /tmp/venv-c2b, see
BENCHMARKS.md for the set-up):

    PYTHONPATH=$PWD .venv/bin/python bench/bench_cloud2bim.py [--step-deg 1.0] [--cases all|quick]
        [--c2b /tmp/cloud2bim] [--c2b-python /tmp/venv-c2b/bin/python] [--slab-share 0.4]
        [--pc-resolution 0.002] [--no-pcrecon] [--work /tmp/c2b-bench]

Cases: a one-storey 7-room building (tuning seed 0) and a default two-storey building (tuning
seed 2); held-out seeds 1000 (one storey, 7 rooms) and 1001 (two storeys), reported apart.
Each is generated (:func:`pcrecon.synth.building.random_building`), scanned
(:func:`~pcrecon.synth.building.scan_building`, stations known), written as the ASCII ``.xyz``
Cloud2BIM reads (header line, ``x y z`` in the scan's local frame, mm: Cloud2BIM rounds to 3
decimals anyway), and Cloud2BIM's ``cloud2entities.py`` is run on it as a subprocess of its own
venv with a generated ``config.yaml`` (timed: wall clock of the whole process, reading the
text file included, as its users run it).  Its IFC is read back by :func:`cloud2bim_building`
and scored; pcrecon's :func:`pcrecon.building.reconstruct.reconstruct_building` runs on the same
cloud in the same process (when that module exists on the branch) and is scored by the same code.

Cloud2BIM is run from a *patched copy* (``<work>/cloud2bim-patched``), never edited in place;
the patches are the ones issue 18 documents, printed with the results:

* ``aux_functions.identify_slabs``: the horizontal-surface threshold ``0.6 * max(n_points_array)``
  -> ``--slab-share`` (0.4): at 0.6 no floor is found on these scans;
* ``plt.rc('text', usetex=True)`` -> False everywhere (no LaTeX on this machine), plots to the
  Agg backend (``MPLBACKEND=Agg``; Cloud2BIM draws its diagnostics in any case).

Prints a markdown table and writes ``bench/results/cloud2bim.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pcrecon.building.evaluate import score  # noqa: E402
from pcrecon.building.model import Building, Room, Slab, Storey  # noqa: E402
from pcrecon.synth.building import HELD_OUT_SEEDS, TUNING_SEEDS, random_building, scan_building  # noqa: E402

#: (set, seed, random_building options)
CASES = (
    ("tuning", TUNING_SEEDS[0], {"storeys": 1, "rooms": 7}),
    ("tuning", TUNING_SEEDS[2], {}),
    ("held-out", HELD_OUT_SEEDS[0], {"storeys": 1, "rooms": 7}),
    ("held-out", HELD_OUT_SEEDS[1], {"storeys": 2}),
)
QUICK = CASES[:1]

#: Cloud2BIM's config.yaml values we do not change (its repository's defaults), and why some are set
C2B_CONFIG = {
    "e57_input": False,
    "dilute": False,  # every point, as pcrecon gets them
    "dilution_factor": 10,
    "exterior_scan": False,  # an interior survey
    "grid_coefficient": 5,
    "bfs_thickness": 0.3,
    "tfs_thickness": 0.4,
    "min_wall_length": 0.10,
    "min_wall_thickness": 0.05,
    "max_wall_thickness": 0.75,
    "exterior_walls_thickness": 0.3,  # (identify_walls is called with 0.45 hard-coded in cloud2entities.py)
    "ifc_project_name": "bench", "ifc_project_long_name": "pcrecon bench", "ifc_project_version": "1",
    "ifc_author_name": "bench", "ifc_author_surname": "bench", "ifc_author_organization": "pcrecon",
    "ifc_building_name": "generated", "ifc_building_type": "office", "ifc_building_phase": "survey",
    "ifc_site_latitude": [50, 5, 0], "ifc_site_longitude": [4, 22, 0], "ifc_site_elevation": 0.0,
    "material_for_objects": "Concrete",
}
C2B_THRESHOLD = "0.6 * max(n_points_array)"


# ------------------------------------------------------------------ Cloud2BIM set-up and run
def patched_copy(src: Path, dst: Path, slab_share: float) -> list[str]:
    """Copy Cloud2BIM's sources to ``dst`` and apply issue 18's patches; returns what was changed."""
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".git", "images", "output_*", "input_*", "*.png"))
    notes = []
    aux = dst / "aux_functions.py"
    text = aux.read_text()
    if text.count(C2B_THRESHOLD) != 1:
        raise SystemExit(f"{aux}: expected one '{C2B_THRESHOLD}' (Cloud2BIM changed?)")
    aux.write_text(text.replace(C2B_THRESHOLD, f"{slab_share} * max(n_points_array)"))
    notes.append(f"aux_functions.identify_slabs: 0.6 * max(n_points_array) -> {slab_share} * max(n_points_array)")
    n_tex = 0
    for py in sorted(dst.glob("*.py")):
        t = py.read_text()
        k = t.count("usetex=True")
        if k:
            py.write_text(t.replace("usetex=True", "usetex=False"))
            n_tex += k
    notes.append(f"plt.rc('text', usetex=True) -> False ({n_tex} places); MPLBACKEND=Agg")
    return notes


def write_xyz(path: Path, xyz: np.ndarray) -> None:
    """Cloud2BIM's ASCII cloud: one header line (skipped by its reader), then ``x y z`` per line."""
    with open(path, "w") as fh:
        fh.write("//X\tY\tZ\n")
        np.savetxt(fh, np.asarray(xyz, float), fmt="%.3f", delimiter="\t")


def run_cloud2bim(c2b: Path, python: str, xyz_path: Path, work: Path, pc_resolution: float) -> dict:
    """Run ``cloud2entities.py`` on one cloud in ``work``; returns seconds, exit code, IFC path, log tail."""
    import yaml

    for d in ("images/pdf", "images/wall_outputs_images", "output_xyz", "output_IFC"):  # as in its repository
        (work / d).mkdir(parents=True, exist_ok=True)
    ifc = work / "cloud2bim.ifc"
    if ifc.exists():
        ifc.unlink()
    cfg = dict(C2B_CONFIG, xyz_files=[str(xyz_path)], output_ifc=str(ifc), pc_resolution=float(pc_resolution))
    (work / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    env = dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1", PYTHONWARNINGS="ignore")
    env.pop("PYTHONPATH", None)
    import resource

    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(work / "cloud2bim.log", "w") as log:
        proc = subprocess.run([python, str(c2b / "cloud2entities.py"), str(work / "config.yaml")], cwd=work,
                              stdout=log, stderr=subprocess.STDOUT, env=env)
    seconds = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    tail = (work / "cloud2bim.log").read_text(errors="replace").strip().splitlines()[-3:]
    out = {"seconds": seconds, "cpu_seconds": cpu, "returncode": proc.returncode,
           "ifc": str(ifc) if ifc.exists() else None, "log_tail": tail, "finished": time.strftime("%H:%M UTC")}
    (work / "cloud2bim.run.json").write_text(json.dumps(out, indent=1))
    return out


def reuse_cloud2bim(work: Path) -> dict | None:
    """The record of an earlier :func:`run_cloud2bim` in ``work`` (``--reuse-cloud2bim``), None if absent."""
    p = work / "cloud2bim.run.json"
    if not p.is_file():
        return None
    rec = json.loads(p.read_text())
    rec["reused"] = True
    return rec


# ------------------------------------------------------------------ Cloud2BIM's IFC as a Building
def cloud2bim_building(ifc_path: Path, offset=None) -> Building:
    """Bench adapter (not product code): Cloud2BIM's IFC read as a :class:`pcrecon.building.model.Building`.

    The IFC is read by :func:`pcrecon.synth.ifcscan.ifc_building_truth`, the reader every IFC is
    scored with (:func:`~pcrecon.synth.ifcscan.ifc_as_building`) (IfcSpace bodies as rooms, IfcWall bodies as walls: axis = long side of their plan
    rectangle, thickness = short side; IfcDoor / IfcWindow from the IfcOpeningElement they fill;
    horizontal IfcSlabs; IfcBuildingStorey ``Elevation``), then mapped to what Cloud2BIM means:

    * Cloud2BIM writes one IfcBuildingStorey per *slab*, the top (roof / top ceiling) slab
      included, whose ``Elevation`` is the slab's top; the storey of the top slab holds nothing
      else.  That storey is dropped and its slab becomes the ``roof`` slab of the storey below
      (pcrecon's and the truth's convention); storey heights are recomputed floor to floor;
    * its IfcSpaces are the polygons between wall *axes* (its zones), not the rooms' interior
      faces: scored as they are (their footprint IoU shows it);
    * it cannot say a room was only partly observed: every room is ``observed="full"``;
    * no door adjacency is written beyond the opening's host wall: the adjacency is the one the
      reader derives from each door's rooms on both sides (as for any IFC);
    * every IfcWall is kept, with or without an IfcSpace beside it (the truth reader drops those).

    ``offset``: the truth's offset when the cloud given to Cloud2BIM was in global coordinates;
    None (zeros) when it was the local frame, as here.
    """
    from dataclasses import replace

    from pcrecon.building.evaluate_truth import truth_as_building
    from pcrecon.building.model import BuildingOpening, Wall
    from pcrecon.synth.ifcscan import ifc_building_truth, model_frame

    # ifcscan.ifc_as_building (= truth_as_building of ifc_building_truth) leaves out walls with no
    # IfcSpace on either side (right for a truth: nothing saw them); Cloud2BIM often writes no
    # IfcSpace, so its walls and openings are taken from the IFC reading directly, all of them
    off = np.zeros(3) if offset is None else np.asarray(offset, dtype=np.float64).reshape(3)
    t = ifc_building_truth(ifc_path, np.zeros((0, 3)), off - model_frame(ifc_path))
    b = truth_as_building(t)
    walls = tuple(Wall(w.id, w.storey, np.asarray(w.axis, float), float(w.thickness), float(w.bottom),
                       float(w.top), tuple(w.rooms), "two faces") for w in t.walls)
    openings = tuple(BuildingOpening(o.id, o.kind, o.wall, tuple(o.rooms), np.asarray(o.centre, float),
                                     float(o.width), float(o.height), float(o.sill), float(o.depth))
                     for o in t.openings)
    b = replace(b, walls=walls, openings=openings)
    storeys = sorted(b.storeys, key=lambda s: s.elevation)
    slabs = list(b.slabs)
    if len(storeys) >= 2 and not storeys[-1].rooms:
        top = storeys[-1]
        if not any(w.storey == top.index for w in b.walls):
            storeys = storeys[:-1]
            slabs = [replace(s, storey=storeys[-1].index, kind="roof") if s.storey == top.index else s
                     for s in slabs]
    new = []
    for i, s in enumerate(storeys):
        rooms = [r for r in b.rooms if r.storey == s.index]
        h = (storeys[i + 1].elevation - s.elevation) if i + 1 < len(storeys) else \
            max((r.ceiling for r in rooms), default=s.elevation + s.height) - s.elevation
        new.append(Storey(s.index, s.name, s.elevation, float(h), s.rooms))
    rooms = tuple(Room(r.id, r.name, r.storey, r.footprint, r.floor, r.ceiling, None, r.stations, "full")
                  for r in b.rooms)
    slabs = tuple(Slab(s.id, s.storey, s.kind, s.footprint, s.bottom, s.top, True) for s in slabs)
    return replace(b, storeys=tuple(new), rooms=rooms, slabs=slabs,
                   parameters={"source": f"Cloud2BIM IFC {Path(ifc_path).name}"})


# ------------------------------------------------------------------ pcrecon
def pcrecon_method():
    """``reconstruct_building`` when this branch has it, else None (and why)."""
    try:
        from pcrecon.building.reconstruct import reconstruct_building
    except ImportError as exc:
        return None, f"pcrecon.building.reconstruct not importable ({exc})"
    return reconstruct_building, ""


# ------------------------------------------------------------------ figures
def figures(sc, seconds: float, points: int, cpu: float = float("nan")) -> dict:
    def worst(e):
        return float(max((abs(x) for x in e), default=float("nan")))

    ious = [r.iou for r in sc.rooms if r.found >= 0]
    return {
        "rooms": f"{sc.rooms_found} / {sc.rooms_true}",
        "matched": sc.rooms_matched, "merged": sc.merged, "split": sc.split, "dropped": sc.dropped,
        "spurious": sc.spurious,
        "median_iou": float(np.median(ious)) if ious else float("nan"),
        "min_iou": sc.min_room_iou,
        "partition_err": worst(sc.partition_thickness_errors),
        "partitions_matched": len(sc.partition_thickness_errors),
        "exterior_err": worst(sc.exterior_thickness_errors),
        "walls_matched": f"{sc.walls_matched} / {sc.walls_true}",
        "wall_iou": sc.wall_iou, "wall_iou_visible": sc.wall_iou_visible,
        "openings": f"{sc.openings_found} / {sc.openings_true}",
        "op_p": sc.opening_precision_kind, "op_r": sc.opening_recall_kind,
        "op_r_pos": sc.opening_recall_position,
        "storeys": f"{sc.storeys_found} / {sc.storeys_true}",
        "storey_err": worst(sc.storey_elevation_errors),
        "slab_err": worst(sc.slab_thickness_errors),
        "seconds": seconds, "s_per_mpt": seconds / (points / 1e6), "cpu_seconds": cpu,
    }


HEAD = ("| set | seed | storeys x rooms | points | method | rooms found / true | merged | split | dropped | "
        "spurious | footprint IoU median (min) | partition thickness err cm (matched) | exterior err cm | "
        "walls matched | wall IoU (visible) | openings found / true | openings P / R (kind) | recall by position | "
        "storeys found / true | storey elev err cm | slab thickness err cm | s | CPU s | s / M pts |")


def fmt(x, k=2, scale=1.0):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x * scale:.{k}f}"


def row(case, method, f, extra=""):
    s, seed, shape, pts = case
    if f is None:
        return f"| {s} | {seed} | {shape} | {pts} | {method} | {extra} |" + " |" * (HEAD.count("|") - 7)
    return (f"| {s} | {seed} | {shape} | {pts} | {method} | {f['rooms']} | {f['merged']} | {f['split']} | "
            f"{f['dropped']} | {f['spurious']} | {fmt(f['median_iou'])} ({fmt(f['min_iou'])}) | "
            f"{fmt(f['partition_err'], 1, 100)} ({f['partitions_matched']}) | {fmt(f['exterior_err'], 1, 100)} | "
            f"{f['walls_matched']} | {fmt(f['wall_iou'])} ({fmt(f['wall_iou_visible'])}) | {f['openings']} | "
            f"{fmt(f['op_p'])} / {fmt(f['op_r'])} | {fmt(f['op_r_pos'])} | {f['storeys']} | "
            f"{fmt(f['storey_err'], 1, 100)} | {fmt(f['slab_err'], 1, 100)} | {fmt(f['seconds'], 1)} | "
            f"{fmt(f['cpu_seconds'], 1)} | "
            f"{fmt(f['s_per_mpt'], 1)} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step-deg", type=float, default=1.0)
    ap.add_argument("--cases", choices=("all", "quick"), default="all")
    ap.add_argument("--c2b", type=Path, default=Path("/tmp/cloud2bim"))
    ap.add_argument("--c2b-python", default="/tmp/venv-c2b/bin/python")
    ap.add_argument("--slab-share", type=float, default=0.4)
    ap.add_argument("--pc-resolution", type=float, default=0.002,
                    help="Cloud2BIM's pc_resolution (its config default 0.002 m)")
    ap.add_argument("--no-pcrecon", action="store_true")
    ap.add_argument("--only", nargs="*", default=None, help="cases as SEED (e.g. 0 1000)")
    ap.add_argument("--tag", default="", help="suffix of the results files")
    ap.add_argument("--reuse-cloud2bim", action="store_true",
                    help="take Cloud2BIM's IFC and times from an earlier run in --work (said in the table)")
    ap.add_argument("--work", type=Path, default=Path("/tmp/c2b-bench"))
    a = ap.parse_args(argv)
    if not (a.c2b / "cloud2entities.py").is_file():
        print(f"{a.c2b}: no Cloud2BIM checkout (see BENCHMARKS.md)", file=sys.stderr)
        return 2
    a.work.mkdir(parents=True, exist_ok=True)
    c2b = a.work / "cloud2bim-patched"
    notes = patched_copy(a.c2b, c2b, a.slab_share)
    method, why = (None, "--no-pcrecon") if a.no_pcrecon else pcrecon_method()
    lines = [HEAD, "|" + "---|" * (HEAD.count("|") - 1)]
    results = []
    print("Cloud2BIM patches (copy in %s): %s" % (c2b, "; ".join(notes)), flush=True)
    print(f"pc_resolution {a.pc_resolution} m, scan step {a.step_deg} deg", flush=True)
    cases = QUICK if a.cases == "quick" else CASES
    if a.only:
        cases = [c for c in CASES if str(c[1]) in a.only]
    for set_name, seed, opts in cases:
        b = random_building(int(seed), **opts)
        t0 = time.perf_counter()
        cloud, st = scan_building(b, seed=0, step_deg=a.step_deg)
        t_scan = time.perf_counter() - t0
        s = b.truth.summary()
        per = [len(b.truth.rooms_of(k)) for k in range(s["storeys"])]
        case = (set_name, seed, f"{s['storeys']} x {'+'.join(map(str, per))}", len(cloud))
        wd = a.work / f"{set_name}-{seed}"
        wd.mkdir(parents=True, exist_ok=True)
        xyz = wd / "scan.xyz"
        rec = {"set": set_name, "seed": int(seed), "options": opts, "points": len(cloud), "scan_s": t_scan}
        run = reuse_cloud2bim(wd) if a.reuse_cloud2bim else None
        if run is None:
            write_xyz(xyz, cloud.xyz)
            run = run_cloud2bim(c2b, a.c2b_python, xyz, wd, a.pc_resolution)
        rec["cloud2bim"] = dict(run)
        c2b_name = "Cloud2BIM" + (f" (run {run['finished']})" if run.get("reused") else "")
        if run["ifc"] is None:
            lines.append(row(case, c2b_name, None, f"failed (exit {run['returncode']}): "
                                                       f"{' / '.join(run['log_tail'])[-160:]}"))
        else:
            fb = cloud2bim_building(run["ifc"])
            f = figures(score(fb, b.truth), run["seconds"], len(cloud), run["cpu_seconds"])
            rec["cloud2bim"]["figures"] = f
            lines.append(row(case, c2b_name, f))
        print(lines[-1], flush=True)
        if method is not None:
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                pb = method(cloud, stations=np.asarray(st, float) - cloud.offset)
                sec, cpu = time.perf_counter() - t0, time.process_time() - c0
                f = figures(score(pb, b.truth), sec, len(cloud), cpu)
                rec["pcrecon"] = {"seconds": sec, "figures": f}
                lines.append(row(case, "pcrecon", f))
            except Exception as exc:  # a failure is a result here, reported in the table
                rec["pcrecon"] = {"error": f"{type(exc).__name__}: {exc}"}
                lines.append(row(case, "pcrecon", None, f"failed: {type(exc).__name__}: {str(exc)[:120]}"))
            print(lines[-1], flush=True)
        results.append(rec)
    if method is None:
        lines.append(f"\npcrecon not run: {why}")
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    text = "\n".join([f"Cloud2BIM patches: {'; '.join(notes)}", f"pc_resolution {a.pc_resolution} m, "
                      f"scan step {a.step_deg} deg", ""] + lines) + "\n"
    (out / f"cloud2bim{a.tag}.md").write_text(text)
    (out / f"cloud2bim{a.tag}.json").write_text(json.dumps({"notes": notes, "pc_resolution": a.pc_resolution,
                                                     "step_deg": a.step_deg, "results": results}, indent=1,
                                                    default=str))
    print("\n" + text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
