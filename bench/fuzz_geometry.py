"""Valid point files with degenerate or hostile GEOMETRY through every subcommand.

``bench/fuzz_hostile.py`` damages files; this one writes files that every reader
accepts (.xyz text, binary PLY and LAS through the project's writers, the format
drawn by the seed) whose points cannot be a room, a facade or a scaffold: all
points identical, 1-3 points, collinear points, a floor only, two parallel planes,
one wall, 50 repeated positions, a sphere, a 1e7 m extent at UTM offsets, a room
scaled to 1 mm, a room with 20 points 1 km away, a room with 90 % of its points
duplicated, a 2 cm thick slab, coordinates of 1e30, and a small generated room
(:mod:`pcrecon.synth`) as the positive control.  Each runs through ``build``,
``build --single-room``, ``edges``, ``facades --serial``, ``scaffold``, ``info``
and (the small degenerate clouds) ``deviation`` against a real IFC of
../shared/data/ifc, each in a fresh process (:func:`fuzz_hostile.run_case`).

A case passes when it exits 2 with one stderr line naming the file, no traceback,
nothing left behind (the checks of tests/hostile_cases.py), or exits 0 with a
plausible output: every OBJ vertex finite and inside the scan's bounds (plus a
margin), no NaN/Infinity in a JSON output, no facade, tube or edge segment found in
points that hold no surface (NO_SURFACE), and from ``build`` a model only where
the scan holds the 5 x 4 x 2.7 m room, of that size within 10 cm.  The control
must exit 0.  Every case must end within CASE_LIMIT seconds.

    nice -n 10 python bench/fuzz_geometry.py --seed 1

Prints a summary and, with --markdown, the table row recorded in BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from fuzz_hostile import aftermath_problems, run_case  # noqa: E402
from hostile_cases import SHARED_DATA, digest, listing, refusal_problems  # noqa: E402

CASE_LIMIT = 60.0  # s: a room of 50 k points builds in ~5 s here; 12x that is a hang
ROOM = (5.0, 4.0, 2.7)  # interior of the generated room, metres
ROOM_TOL = 0.10  # m: a model of the room must have its size within this
#: cases whose points hold no surface at all (a handful of positions, a line, random points
#: kilometres apart): an exit 0 there must report no facade and no scaffold tube, nor (but
#: for the line) an edge segment
NO_SURFACE = {"identical", "one_point", "two_points", "three_points", "collinear", "repeated_50",
              "extent_1e7_utm", "values_1e30"}
#: output file -> its list of found elements
FOUND = {"facades.json": "facades", "scaffold.json": "tubes", "segments.json": "segments"}
DESIGN = SHARED_DATA / "ifc" / "example.ifc"  # real steel IFC (Revit), for `deviation`
COMMANDS = {
    "build": ["build", "{f}", "-o", "out", "--quiet"],
    "build1": ["build", "{f}", "-o", "out", "--quiet", "--single-room"],
    "edges": ["edges", "{f}", "-o", "out", "--no-png"],
    "facades": ["facades", "{f}", "-o", "out", "--serial"],
    "scaffold": ["scaffold", "{f}", "-o", "out", "--no-png"],
    "info": ["info", "{f}"],
    "deviation": ["deviation", str(DESIGN), "{f}", "-o", "out"],
}


def room_scan(seed: int) -> np.ndarray:
    """A generated 5 x 4 x 2.7 m room with one door, 1-degree scan (~50 k points), global xyz."""
    from pcrecon import synth

    rng = np.random.default_rng([seed, 11])
    scene = synth.manhattan_scene([((0.0, 0.0, 0.0), ROOM)], [synth.door(0, 0.0, 1.0)], exterior=False,
                                  rotation=float(rng.uniform(0, np.pi)), seed=seed,
                                  translation=tuple(rng.uniform(-50, 50, 3).round(2)))
    cloud, _ = synth.scan(scene, seed=seed, step_deg=1.0)
    return cloud.global_xyz()


def geometries(rng: np.random.Generator, room: np.ndarray) -> dict[str, tuple[np.ndarray, bool]]:
    """name -> (global xyz, holds the room): the cases of the module doc."""
    u = lambda n, lo, hi: rng.uniform(lo, hi, (n, len(lo)))  # noqa: E731
    p0 = rng.uniform(-100, 100, 3)
    n = 5000
    plane = np.c_[u(n, [0, 0], [5, 4]), rng.normal(0, 0.001, n)]
    sphere = rng.normal(size=(n, 3))
    far = rng.normal(size=(20, 3))
    twice = room[rng.choice(len(room), 9 * len(room) // 10, replace=False)]  # 90 % of the points again
    huge = np.c_[u(n, [-1e30] * 3, [1e30] * 3)]
    return {
        "control_room": (room, True),
        "identical": (np.tile(p0, (3000, 1)), False),
        "one_point": (p0[None], False),
        "two_points": (p0 + u(2, [0] * 3, [3] * 3), False),
        "three_points": (p0 + u(3, [0] * 3, [3] * 3), False),
        "collinear": (p0 + np.outer(rng.uniform(0, 6, n), [0.6, 0.48, 0.64]), False),
        "floor_only": (plane, False),
        "two_planes": (np.r_[plane, plane + [0, 0, 2.7]], False),
        "single_wall": (plane[:, [2, 0, 1]] * [1, 1, 2.7 / 4], False),
        "repeated_50": (u(50, [0] * 3, [5] * 3)[rng.integers(0, 50, n)], False),
        "sphere": (2.5 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True) + [0, 0, 1.5], False),
        "extent_1e7_utm": (u(n, [5e5, 5e6, 0], [5e5 + 1e7, 5e6 + 1e7, 1e7]), False),
        "room_at_utm": (room - room.min(axis=0) + [512345.0, 5403210.0, 40.0], True),
        "room_1mm": ((room - room.mean(axis=0)) * (1e-3 / ROOM[0]), False),
        "room_plus_20_at_1km": (np.r_[room, room.mean(axis=0) + 1000.0 * far / np.linalg.norm(far, axis=1,
                                                                                               keepdims=True)], True),
        "room_90pct_duplicates": (np.r_[room, twice][rng.permutation(len(room) + len(twice))], True),
        "slab_2cm": (np.c_[u(n, [0, 0], [5, 4]), rng.uniform(0, 0.02, n)], False),
        "values_1e30": (huge, False),
        "room_plus_5_at_1e30": (np.r_[room, huge[:5]], False),
    }


def write_cloud(path: Path, xyz: np.ndarray) -> Path:
    """``xyz`` as a valid file of ``path``'s format (LAS/PLY through pcrecon.io, .xyz as text)."""
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    if path.suffix == ".xyz":
        np.savetxt(path, xyz, fmt="%.12g")
        return path
    io.write(path, PointCloud.from_global(xyz))
    return path


def obj_vertices(path: Path) -> np.ndarray:
    """Global vertices of an OBJ written by pcrecon (``# offset x y z`` header line when local)."""
    offset, rows = np.zeros(3), []
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("# offset"):
            offset = np.array([float(v) for v in line.split()[2:5]])
        elif line.startswith("v "):
            rows.append([float(v) for v in line.split()[1:4]])
    return np.array(rows).reshape(-1, 3) + offset


def output_problems(out: Path, command: str, name: str, xyz: np.ndarray, has_room: bool) -> list[str]:
    """What is implausible in the outputs of a run that exited 0 (empty when plausible)."""
    problems = []
    for f, key in FOUND.items():
        found = json.loads((out / f).read_text()).get(key, []) if (out / f).is_file() else []
        if found and name in NO_SURFACE and not (f == "segments.json" and name == "collinear"):
            problems.append(f"{len(found)} {key} in {f} from points that hold no surface")
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    margin = max(1.0, 0.1 * float(np.linalg.norm(hi - lo)))
    for f in sorted(out.rglob("*.json")):
        if re.search(r"\bNaN\b|\bInfinity\b", f.read_text(errors="replace")):
            problems.append(f"{f.name} holds NaN/Infinity")
    for f in sorted(out.rglob("*.obj")):
        v = obj_vertices(f)
        if len(v) and not (np.isfinite(v).all() and (v >= lo - margin).all() and (v <= hi + margin).all()):
            problems.append(f"{f.name}: vertices outside the scan's bounds")
    if command.startswith("build"):
        problems += build_problems(out, has_room)
    return problems


def build_problems(out: Path, has_room: bool) -> list[str]:
    """A model only of the room, of its size (report.json of a room or of a building)."""
    report = out / "report.json"
    if not report.is_file():
        return ["no report.json"]
    rep = json.loads(report.read_text())
    sizes = [rep["extent"]["size"]] if "extent" in rep else [r.get("size") for r in rep.get("rooms", [])]
    if not has_room:
        return [f"a model ({len(sizes)} room(s)) from a scan without a room"]
    if len(sizes) != 1 or sizes[0] is None:
        return [f"{len(sizes)} rooms modelled, expected 1"]
    err = np.abs(np.sort(sizes[0]) - np.sort(ROOM)).max()
    return [] if err <= ROOM_TOL else [f"room size {np.round(sizes[0], 3).tolist()}, expected {list(ROOM)}"]


def run_one(case_dir: Path, path: Path, command: str, name: str, xyz: np.ndarray, has_room: bool) -> dict:
    """Run one command on one file and judge it."""
    cmd = [a.replace("{f}", path.name) for a in COMMANDS[command]]
    before_hash, before = digest(path), listing(case_dir)
    rc, err, dt, mb = run_case(cmd, case_dir, limit=CASE_LIMIT)
    after = listing(case_dir) - before
    problems = []
    if rc == 0:
        problems = output_problems(case_dir / "out", command, name, xyz, has_room) if command != "info" else []
    else:
        problems = refusal_problems(rc, err, 0.0, [path.name])
        if name == "control_room":
            problems.append("the control was refused")
    problems += aftermath_problems(rc, after, path, before_hash, mb)
    if dt >= CASE_LIMIT:
        problems.append(f"killed after {dt:.0f} s")
    shutil.rmtree(case_dir / "out", ignore_errors=True)
    return {"command": command, "exit": rc, "seconds": round(dt, 2), "peak_mb": round(mb),
            "problems": problems, "stderr": err.strip()[-300:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", default=None, help="comma-separated case names (default: all)")
    ap.add_argument("--commands", default=",".join(COMMANDS), help="comma-separated, of " + ",".join(COMMANDS))
    ap.add_argument("--markdown", action="store_true", help="print the BENCHMARKS.md row")
    ap.add_argument("--json", default=None, help="write every run's outcome here")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    commands = a.commands.split(",")
    work = Path(tempfile.mkdtemp(prefix="fuzz_geometry_"))
    rows, t_all = [], time.perf_counter()
    try:
        cases = geometries(rng, room_scan(a.seed))
        for name in (a.only.split(",") if a.only else cases):
            xyz, has_room = cases[name]
            suffix = str(rng.choice([".xyz", ".ply", ".las"]))
            case_dir = work / name
            case_dir.mkdir()
            try:
                path = write_cloud(case_dir / f"{name}{suffix}", xyz)
            except Exception as exc:  # a format that cannot hold these numbers (1e30 in LAS): text
                print(f"({name}: {suffix} not writable, {type(exc).__name__}; written as .xyz)")
                path = write_cloud(case_dir / f"{name}.xyz", xyz)
            for command in commands:
                if command == "deviation" and (len(xyz) > 10_000 or not DESIGN.is_file()):
                    continue  # the design's registration on a 50 k point room takes ~100 s: small clouds only
                row = run_one(case_dir, path, command, name, xyz, has_room)
                rows.append({"case": name, "file": path.name, **row})
                mark = "FAIL" if row["problems"] else "ok"
                print(f"{mark:4} {name:22} {path.suffix:4} {command:9} exit {row['exit']:3} {row['seconds']:5.1f} s"
                      + (f"  {'; '.join(row['problems'])} :: {row['stderr'][-160:]}" if row["problems"] else ""),
                      flush=True)
            shutil.rmtree(case_dir, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    total = time.perf_counter() - t_all
    failed = [r for r in rows if r["problems"]]
    exits = Counter("exit 0" if r["exit"] == 0 else "refused" if r["exit"] == 2 else f"exit {r['exit']}" for r in rows)
    print(f"{len(rows)} runs of {len({r['case'] for r in rows})} cases (seed {a.seed}) in {total:.0f} s: "
          f"{len(rows) - len(failed)} pass, {len(failed)} fail; " + ", ".join(f"{v} {k}" for k, v in exits.items()))
    print(f"slowest run {max(r['seconds'] for r in rows):.1f} s, largest peak memory "
          f"{max(r['peak_mb'] for r in rows)} MB")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    if a.markdown:
        print(f"\n| {a.seed} | {len({r['case'] for r in rows})} | {len(rows)} | {len(rows) - len(failed)} | "
              f"{len(failed)} | {max(r['seconds'] for r in rows):.1f} s | {max(r['peak_mb'] for r in rows)} MB |")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
