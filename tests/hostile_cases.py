"""Hostile inputs of every format, and the checks every refusal must pass.

Shared by ``tests/test_hostile_*.py`` (a fixed set of cases, each designed to be
refused) and ``bench/fuzz_hostile.py`` (random mutations of valid files, seeded).
A refusal passes when: exit code 2, exactly one stderr line that names the file,
no traceback, under the time limit, no file or folder left behind, every input
unchanged.
"""

from __future__ import annotations

import hashlib
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
TIME_LIMIT = 10.0  # seconds per case (the "no hang")


# ------------------------------------------------------------------ valid bases
def base_cloud(rng: np.random.Generator, n: int = 3000):
    """A small valid cloud: two boxes' faces, with intensity."""
    from pcrecon.cloud import PointCloud

    xyz = rng.uniform(0, 10, (n, 3))
    xyz[: n // 2, 2] = 0.0
    return PointCloud.from_global(np.round(xyz, 3) + [1000.0, 2000.0, 0.0],
                                  {"intensity": rng.uniform(0, 100, n).astype(np.float32)})


def _pcd_text(fields, sizes, types, counts, width, height, points, data):
    return ("# .PCD v0.7\nVERSION 0.7\nFIELDS " + " ".join(fields) + "\nSIZE " + " ".join(map(str, sizes))
            + "\nTYPE " + " ".join(types) + "\nCOUNT " + " ".join(map(str, counts))
            + f"\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA {data}\n").encode()


def valid_files(d: Path, rng: np.random.Generator) -> dict[str, Path]:
    """One valid file per format (the bases the mutations start from)."""
    from pcrecon import io

    d.mkdir(parents=True, exist_ok=True)
    c = base_cloud(rng)
    out = {
        "las12": io.write(d / "v12.las", c, version="1.2", point_format=1),
        "las14": io.write(d / "v14.las", c, version="1.4", point_format=6),
        "laz": io.write(d / "v.laz", c),
        "ply_bin": io.write(d / "vb.ply", c),
        "ply_ascii": io.write(d / "va.ply", c, binary=False),
    }
    g = c.global_xyz().astype(np.float32)
    n = len(g)
    (d / "vb.pcd").write_bytes(_pcd_text("xyz", [4] * 3, "FFF", [1] * 3, n, 1, n, "binary") + g.tobytes())
    (d / "va.pcd").write_bytes(_pcd_text("xyz", [4] * 3, "FFF", [1] * 3, n, 1, n, "ascii")
                               + "\n".join(" ".join(f"{v:.3f}" for v in r) for r in g).encode() + b"\n")
    out["pcd_bin"], out["pcd_ascii"] = d / "vb.pcd", d / "va.pcd"
    text = "\n".join(" ".join(f"{v:.3f}" for v in r) for r in c.global_xyz())
    (d / "v.xyz").write_text(text + "\n")
    (d / "v.pts").write_text(f"{n}\n" + text + "\n")
    (d / "v.csv").write_text("x,y,z\n" + text.replace(" ", ",") + "\n")
    out["xyz"], out["pts"], out["csv"] = d / "v.xyz", d / "v.pts", d / "v.csv"
    try:
        import pye57

        e = pye57.E57(str(d / "v.e57"), mode="w")
        xyz = c.global_xyz()
        e.write_scan_raw({"cartesianX": xyz[:, 0], "cartesianY": xyz[:, 1], "cartesianZ": xyz[:, 2]})
        e.close()
        out["e57"] = d / "v.e57"
    except ImportError:  # pragma: no cover - pye57 is a dependency
        pass
    return out


# ------------------------------------------------------------------ hostile files
def _patch(raw: bytes, fmt: str, pos: int, *values) -> bytes:
    b = bytearray(raw)
    struct.pack_into(fmt, b, pos, *values)
    return bytes(b)


def _las_cases(v: dict, rng) -> dict[str, bytes]:
    raw = v["las12"].read_bytes()
    raw14 = v["las14"].read_bytes()
    off = struct.unpack_from("<I", raw, 96)[0]
    laz = v["laz"].read_bytes()
    return {
        "las_random_body.las": raw[:off] + rng.bytes(len(raw) - off),
        "las14_random_body.las": raw14[:375] + rng.bytes(len(raw14) - 375),
        "las_offset_into_header.las": _patch(raw, "<I", 96, 100),
        "las_offset_past_end.las": _patch(raw, "<I", 96, len(raw) + 1000),
        "las_record_length_0.las": _patch(raw, "<H", 105, 0),
        "las_scale_1e300.las": _patch(raw, "<d", 131, 1e300),
        "las_scale_0.las": _patch(raw, "<d", 139, 0.0),
        "las_offset_nan.las": _patch(raw, "<d", 163, float("nan")),
        "las_coordinates_1e300.las": _patch(raw, "<d", 155, 1e300),
        "las_truncated.las": raw[: off + (len(raw) - off) // 2],
        "las_cut_in_header.las": raw[:150],
        "las_count_huge.las": _patch(raw, "<I", 107, 2**32 - 1),
        "las14_count_huge.las": _patch(raw14, "<Q", 247, 2**40),
        "las_version_9.las": _patch(raw, "<B", 24, 9),
        "las_format_63.las": _patch(raw, "<B", 104, 63),
        "las_vlrs_huge.las": _patch(raw, "<I", 100, 10**6),
        "las_garbage.las": rng.bytes(4000),
        "las_empty.las": b"",
        "laz_truncated.laz": laz[: len(laz) // 2],
        "laz_random_body.laz": laz[:500] + rng.bytes(len(laz) - 500),
        "laz_count_huge.laz": _patch(laz, "<Q", 247, 2**40),
    }


def _ply_cases(v: dict, rng) -> dict[str, bytes]:
    b = v["ply_bin"].read_bytes()
    a = v["ply_ascii"].read_bytes()
    hb = b.index(b"end_header\n") + len(b"end_header\n")
    return {
        "ply_bin_truncated.ply": b[: hb + (len(b) - hb) // 2],
        "ply_ascii_truncated.ply": a[: len(a) // 2],
        "ply_negative_count.ply": b.replace(b"element vertex 3000", b"element vertex -5", 1),
        "ply_count_huge.ply": b.replace(b"element vertex 3000", b"element vertex 999999999999", 1),
        "ply_no_xyz.ply": b.replace(b"property double x\n", b"property double q\n", 1),
        "ply_no_end_header.ply": b.replace(b"end_header", b"end_hdr", 1),
        "ply_ascii_words.ply": a[: a.index(b"end_header\n") + 11] + b"one two three four\n" * 3000,
        "ply_ascii_nan.ply": a[: a.index(b"end_header\n") + 11] + b"nan 1 2 3\n" * 3000,
        "ply_garbage.ply": b"ply\n" + rng.bytes(2000),
        "ply_duplicate_x.ply": b.replace(b"property double y\n", b"property double x\n", 1),
    }


def _pcd_cases(v: dict, rng) -> dict[str, bytes]:
    g = rng.uniform(0, 10, (200, 3)).astype(np.float32)
    body = g.tobytes()
    nan = g.copy()
    nan[5] = np.nan
    inf = g.copy()
    inf[7, 1] = np.inf
    ascii_body = "\n".join(" ".join(f"{x:.3f}" for x in r) for r in g).encode() + b"\n"
    return {
        "pcd_negative_points.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, -200, 1, -200, "binary") + body,
        "pcd_points_width_mismatch.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 100, 1, 200, "binary") + body,
        "pcd_float64_body_size4.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "binary")
        + g.astype(np.float64).tobytes(),
        "pcd_field_count_mismatch.pcd": _pcd_text("xyz", [4] * 2, "FF", [1] * 2, 200, 1, 200, "binary") + body,
        "pcd_no_z.pcd": _pcd_text("xyw", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "binary") + body,
        "pcd_nan_rows.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "binary") + nan.tobytes(),
        "pcd_inf_rows.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "binary") + inf.tobytes(),
        "pcd_huge_compressed.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "binary_compressed")
        + struct.pack("<II", 8, 4_200_000_000) + b"\x1f" * 8,
        "pcd_huge_points.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 350_000_000, 1, 350_000_000,
                                         "binary_compressed") + struct.pack("<II", 8, 4_200_000_000) + b"\0" * 8,
        "pcd_truncated.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "binary") + body[:1000],
        "pcd_ascii_columns.pcd": _pcd_text("xyzi", [4] * 4, "FFFF", [1] * 4, 200, 1, 200, "ascii") + ascii_body,
        "pcd_unknown_data.pcd": _pcd_text("xyz", [4] * 3, "FFF", [1] * 3, 200, 1, 200, "zipped") + body,
        "pcd_size_type_bad.pcd": _pcd_text("xyz", [3] * 3, "FFF", [1] * 3, 200, 1, 200, "binary") + body,
        "pcd_no_data_line.pcd": b"VERSION 0.7\nFIELDS x y z\n" + body,
    }


def _text_cases(v: dict, rng) -> dict[str, bytes]:
    rows = v["xyz"].read_bytes()
    return {
        "pts_wrong_count.pts": b"5000\n" + rows,
        "xyz_nan.xyz": rows + b"nan 1 2\n",
        "xyz_inf.xyz": b"inf 1 2\n" + rows,
        "xyz_binary.xyz": rng.bytes(3000),
        "xyz_two_columns.xyz": b"1 2\n3 4\n5 6\n",
        "csv_words.csv": b"x,y,z\n1,2,3\na,b,c\n",
        "xyz_ragged.xyz": b"1 2 3\n4 5\n6 7 8\n",
    }


def _e57_cases(v: dict, rng) -> dict[str, bytes]:
    if "e57" not in v:
        return {}
    raw = v["e57"].read_bytes()
    return {
        "e57_truncated.e57": raw[: len(raw) // 2],
        "e57_garbage.e57": rng.bytes(5000),
        "e57_length_lie.e57": _patch(raw, "<Q", 16, len(raw) * 3),
        "e57_xml_offset_lie.e57": _patch(raw, "<Q", 24, len(raw) + 10),
        "e57_random_pages.e57": raw[:1024] + rng.bytes(len(raw) - 1024),
    }


def hostile_files(d: Path, seed: int = 0) -> dict[str, Path]:
    """Every point-cloud hostile case, written into ``d``: name -> path."""
    rng = np.random.default_rng(seed)
    v = valid_files(d / "valid", rng)
    cases = {}
    for make in (_las_cases, _ply_cases, _pcd_cases, _text_cases, _e57_cases):
        cases.update(make(v, rng))
    return _write_cases(d, cases)


def hostile_ifcs(d: Path) -> dict[str, Path]:
    """Damaged copies of a real IFC (from ../shared/data, made by others); {} without it."""
    src = SHARED_DATA / "ifc" / "IFC-staal.ifc"
    if not src.is_file():
        return {}
    raw = src.read_bytes()
    cases = {
        "ifc_half.ifc": raw[: len(raw) // 2],
        "ifc_garbage.ifc": np.random.default_rng(1).bytes(5000),
        "ifc_no_end.ifc": raw.replace(b"END-ISO-10303-21;", b""),
        "ifc_header_only.ifc": raw[: raw.index(b"DATA;")] + b"END-ISO-10303-21;\n",
        "ifc_empty.ifc": b"",
        "ifc_binary_tail.ifc": raw[:2000] + np.random.default_rng(2).bytes(3000) + b"\nENDSEC;\nEND-ISO-10303-21;\n",
    }
    return _write_cases(d, cases)


# ------------------------------------------------------------------ running and checking
def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "-"


def listing(d: Path) -> set[str]:
    """Every file and folder below ``d`` (hidden ones too), relative names."""
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def run_cli(args: list[str], timeout: float = 60.0, cwd: Path | None = None,
            env: dict | None = None) -> tuple[int, str, str, float]:
    """``pcrecon-ifc ARGS`` in a fresh interpreter: (exit code, stdout, stderr, seconds)."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    e.update(env or {})
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "pcrecon.cli", *args], capture_output=True, text=True,
                       timeout=timeout, cwd=cwd, env=e)
    return p.returncode, p.stdout, p.stderr, time.perf_counter() - t


def refusal_problems(rc: int, err: str, seconds: float, names: list[str], expect: int = 2) -> list[str]:
    """What is wrong with a refusal (empty when it is as promised)."""
    problems = []
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    if rc != expect:
        problems.append(f"exit {rc}, expected {expect}")
    if "Traceback" in err:
        problems.append("traceback on stderr")
    if len(lines) != 1:
        problems.append(f"{len(lines)} stderr lines")
    elif expect == 2 and names and not any(n in lines[0] for n in names):
        problems.append(f"message does not name {names[0]}: {lines[0][:120]}")
    if seconds > TIME_LIMIT:
        problems.append(f"took {seconds:.1f} s")
    return problems


def _write_cases(d: Path, cases: dict) -> dict[str, Path]:
    """Write each case's bytes into ``d``; {name: path}."""
    out = {}
    for name, data in cases.items():
        out[name] = d / name
        out[name].write_bytes(data)
    return out
