"""I/O benchmark: read speed per format, and 50 M point LAS/LAZ straight to virtual points.

Run:  .venv/bin/python bench/bench_io.py [--points 50000000] [--read-points 2000000]
Writes bench/results/io.md.  Each measurement runs in a fresh subprocess so that
its peak RSS (ru_maxrss) is its own.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CHILD = r"""
import json, resource, sys, time
import numpy as np
kind, path = sys.argv[1], sys.argv[2]
t = time.perf_counter()
if kind == "pcrecon":
    from pcrecon import io
    n = len(io.read(path))
elif kind == "pcrecon-xyz":
    from pcrecon import io
    n = len(io.read(path, xyz_only=True))
elif kind == "laspy":
    import laspy
    las = laspy.read(path); xyz = np.c_[las.x, las.y, las.z]; n = len(xyz)
elif kind == "open3d":
    import open3d as o3d
    n = len(o3d.io.read_point_cloud(path).points)
elif kind == "numpy-loadtxt":
    n = len(np.loadtxt(path))
elif kind == "virtual":
    from pcrecon.voxel import virtual_points_from_file
    vp = virtual_points_from_file(path, float(sys.argv[3])); n = len(vp.inverse)
dt = time.perf_counter() - t
# VmHWM: ru_maxrss survives execve, so it would report the parent's peak
hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM"))
print(json.dumps({"n": n, "s": dt, "rss_mb": hwm / 1024}))
"""


def child(kind: str, path: Path, *extra: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, kind, str(path), *extra], capture_output=True,
                         text=True, check=True, cwd=ROOT).stdout
    return json.loads(out.strip().splitlines()[-1])


def baseline_rss() -> float:
    code = "import resource, numpy, pcrecon.io, pcrecon.voxel, laspy, scipy.spatial; print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss/1024)"
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout)


def make_files(tmp: Path, n: int) -> dict:
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    rng = np.random.default_rng(0)
    xyz = np.c_[rng.uniform(0, 30, n), rng.uniform(0, 20, n), rng.uniform(0, 3, n)].round(4)
    cloud = PointCloud(xyz, [512000.0, 5400000.0, 30.0], {"intensity": rng.uniform(0, 4000, n).astype(np.float32)})
    files = {}
    for ext in (".las", ".laz", ".ply"):
        files[ext] = io.write(tmp / f"read{ext}", cloud)
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    for kind, comp in (("binary", False), ("binary_compressed", True)):
        p = tmp / f"read_{kind}.pcd"
        o3d.io.write_point_cloud(str(p), pc, write_ascii=False, compressed=comp)
        files[f".pcd ({kind})"] = p
    p = tmp / "read.xyz"
    np.savetxt(p, xyz[: n // 4] + cloud.offset, fmt="%.4f")
    files[".xyz (1/4 of the points)"] = p
    return files


def make_big(tmp: Path, n: int, ext: str) -> Path:
    """Write an n point LAS/LAZ in chunks (never holds it whole)."""
    import laspy

    header = laspy.LasHeader(point_format=6, version="1.4")
    header.offsets = [512000.0, 5400000.0, 30.0]
    header.scales = [0.0001] * 3
    path = tmp / f"big{ext}"
    rng = np.random.default_rng(1)
    with laspy.open(str(path), mode="w", header=header) as w:
        chunk = 5_000_000
        for start in range(0, n, chunk):
            m = min(chunk, n - start)
            rec = laspy.ScaleAwarePointRecord.zeros(m, header=header)
            # a 40 x 25 x 3 m building: points on 6 walls-ish planes plus noise
            rec.x = header.offsets[0] + rng.uniform(0, 40, m)
            rec.y = header.offsets[1] + rng.uniform(0, 25, m)
            rec.z = header.offsets[2] + rng.uniform(0, 3, m)
            w.write_points(rec)
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=50_000_000)
    ap.add_argument("--read-points", type=int, default=2_000_000)
    ap.add_argument("--voxel", type=float, default=0.10)
    args = ap.parse_args()
    rows, big_rows = [], []
    base = baseline_rss()
    with tempfile.TemporaryDirectory(dir=ROOT / "build" if (ROOT / "build").exists() else None) as td:
        tmp = Path(td)
        files = make_files(tmp, args.read_points)
        for label, path in files.items():
            r = child("pcrecon", path)
            peer_kind = "laspy" if label in (".las", ".laz") else ("open3d" if label.startswith((".ply", ".pcd")) else "numpy-loadtxt")
            p = child(peer_kind, path)
            rows.append((label, r["n"], r["n"] / r["s"], p["n"] / p["s"], peer_kind, r["rss_mb"]))
            print(rows[-1], flush=True)
            if label in (".las", ".laz"):  # what `build` reads: coordinates only
                r = child("pcrecon-xyz", path)
                rows.append((f"{label} (xyz only, as build reads it)", r["n"], r["n"] / r["s"], p["n"] / p["s"],
                             peer_kind, r["rss_mb"]))
                print(rows[-1], flush=True)
        for ext in (".las", ".laz"):
            path = make_big(tmp, args.points, ext)
            r = child("virtual", path, str(args.voxel))
            raw_mb = args.points * 24 / 2**20
            big_rows.append((ext, r["n"], r["s"], r["n"] / r["s"], r["rss_mb"], r["rss_mb"] - base, raw_mb))
            print(big_rows[-1], flush=True)
            path.unlink()
    lines = [
        "## I/O", "",
        f"Command: `.venv/bin/python bench/bench_io.py --points {args.points} --read-points {args.read_points}`", "",
        f"Whole-file reads of {args.read_points:,} points (xyz + intensity), points per second, vs the peer library "
        "(laspy: `laspy.read` + x, y, z); the `xyz only` rows are `io.read(path, xyz_only=True)`, what `build` "
        "reads; peak RSS is VmHWM of the reading process:", "",
        "| format | points | pcrecon pts/s | peer pts/s | peer | pcrecon peak RSS MB |", "|---|---|---|---|---|---|",
    ]
    lines += [f"| {a} | {b:,} | {c:,.0f} | {d:,.0f} | {e} | {f:,.0f} |" for a, b, c, d, e, f in rows]
    lines += ["", f"Streaming a {args.points:,} point file straight into {args.voxel} m virtual points "
              "(seed 001 eq. 1, with the per-point index map kept):", "",
              "| format | points | seconds | pts/s | peak RSS MB | RSS above imports MB | raw xyz MB | ratio to raw xyz |",
              "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {a} | {b:,} | {c:.1f} | {d:,.0f} | {e:,.0f} | {f:,.0f} | {g:,.0f} | {f / g:.2f} |" for a, b, c, d, e, f, g in big_rows]
    out = ROOT / "bench" / "results" / "io.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
