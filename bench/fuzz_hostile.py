"""Randomized hostile-input run: seeded mutations of valid files through the CLI.

Each case takes a valid file of one format (tests/hostile_cases.valid_files, or a
real IFC from ../shared/data), damages it at random (truncation, random bytes in
the header or the body, a header number set to an extreme value, junk lines in
text formats) and runs one subcommand on it in a fresh process.  A case passes
when the process exits 0 (the damage was harmless: e.g. a changed intensity) or
exits 2 with one stderr line naming the file, with no traceback, in under 10 s,
under the memory bound, leaving no file behind and the input unchanged.
Commands: info (1/3), build, edges, facades --serial, scaffold (1/6 each), and
sample-ifc for the damaged IFCs.

    python bench/fuzz_hostile.py --cases 300 --seed 1

Prints a summary and, with --markdown, the lines recorded in BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from hostile_cases import SHARED_DATA, TIME_LIMIT, digest, listing, refusal_problems, valid_files  # noqa: E402

MEMORY_LIMIT_MB = 2048  # peak RSS allowed per case (the small inputs need < 500 MB)
EXTREMES = [0, -1, 1, 2**31 - 1, 2**31, 2**32 - 1, 2**63 - 1, -(2**63), float("nan"), float("inf"),
            -float("inf"), 1e300, -1e300, 1e-300]
#: LAS header fields (offset, struct format) a mutation may set to an extreme value
LAS_FIELDS = [(94, "<H"), (96, "<I"), (100, "<I"), (104, "<B"), (105, "<H"), (107, "<I"), (131, "<d"),
              (139, "<d"), (147, "<d"), (155, "<d"), (163, "<d"), (171, "<d"), (179, "<d"), (187, "<d"),
              (24, "<B"), (25, "<B"), (247, "<Q")]


def _pack(fmt: str, value) -> bytes | None:
    try:
        if fmt[-1] in "BHIQ":
            if isinstance(value, float) and not np.isfinite(value):
                return None
            return struct.pack(fmt, int(value) % (1 << (8 * struct.calcsize(fmt))))
        return struct.pack(fmt, float(value))
    except (struct.error, OverflowError, ValueError):
        return None


def mutate(raw: bytes, kind: str, rng: np.random.Generator, is_las: bool, is_text: bool) -> tuple[bytes, str]:
    """One random damage of ``raw``: (new bytes, what was done)."""
    n = len(raw)
    if kind == "truncate":
        cut = int(rng.integers(0, max(1, n)))
        return raw[:cut], f"truncated at {cut}/{n}"
    if kind == "header_bytes":
        b = bytearray(raw)
        k = int(rng.integers(1, 9))
        for pos in rng.integers(0, min(n, 512), k):
            b[pos] = int(rng.integers(0, 256))
        return bytes(b), f"{k} random bytes in the first 512"
    if kind == "body_span":
        b = bytearray(raw)
        start = int(rng.integers(0, n))
        length = int(rng.integers(1, max(2, n // 4)))
        b[start:start + length] = rng.bytes(len(b[start:start + length]))
        return bytes(b), f"{length} random bytes at {start}"
    if kind == "field" and is_las:
        pos, fmt = LAS_FIELDS[int(rng.integers(len(LAS_FIELDS)))]
        value = EXTREMES[int(rng.integers(len(EXTREMES)))]
        packed = _pack(fmt, value)
        if packed is None or pos + len(packed) > n:
            return mutate(raw, "header_bytes", rng, is_las, is_text)
        return raw[:pos] + packed + raw[pos + len(packed):], f"LAS field at {pos} set to {value}"
    if kind == "field" and is_text:
        lines = raw.split(b"\n")
        junk = [b"nan 1 2", b"inf inf inf", b"1e400 0 0", b"a b c", b"1 2", b"1,2,3,4,5,6,7,8,9", b"\x00\x01",
                b"-" * 50, b"1e300 1e300 1e300"]
        for _ in range(int(rng.integers(1, 4))):
            lines.insert(int(rng.integers(0, len(lines) + 1)), junk[int(rng.integers(len(junk)))])
        return b"\n".join(lines), "junk lines inserted"
    # header numbers of the text headers (PLY, PCD): a number token replaced by an extreme
    head = raw[:600]
    tokens = [i for i, t in enumerate(head.split(b" ")) if t.strip(b"\n").isdigit()]
    if not tokens:
        return mutate(raw, "header_bytes", rng, is_las, is_text)
    parts = head.split(b" ")
    i = tokens[int(rng.integers(len(tokens)))]
    tail = b"\n" if parts[i].endswith(b"\n") else b""
    value = [b"0", b"-1", b"4294967296", b"99999999999999", b"nan", b"1e300"][int(rng.integers(6))]
    parts[i] = value + tail
    return b" ".join(parts) + raw[600:], f"header number -> {value.decode()}"


def run_case(args: list[str], cwd: Path, limit: float = 3 * TIME_LIMIT) -> tuple[int, str, float, float]:
    """(exit code, stderr, seconds, peak RSS MB) of one CLI run, killed after ``limit`` seconds."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.perf_counter()
    with tempfile.TemporaryFile() as errf:
        p = subprocess.Popen([sys.executable, "-m", "pcrecon.cli", *args], cwd=cwd, env=env,
                             stdout=subprocess.DEVNULL, stderr=errf)
        deadline = t + limit
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                pid, status, usage = os.wait4(p.pid, 0)
                break
            time.sleep(0.01)
        errf.seek(0)
        err = errf.read().decode(errors="replace")
    rc = os.waitstatus_to_exitcode(status)
    return rc, err, time.perf_counter() - t, usage.ru_maxrss / 1024.0


def aftermath_problems(rc: int, after: set, path: Path, before_hash: str, mb: float) -> list[str]:
    """What a run left wrong: files beside its outputs ("out*", only after exit 0), a changed
    input, a peak memory above the bound."""
    problems = []
    left = {p for p in after if not (rc == 0 and p.startswith("out"))}
    if left:
        problems.append(f"left {sorted(left)}")
    if digest(path) != before_hash:
        problems.append("input modified")
    if mb > MEMORY_LIMIT_MB:
        problems.append(f"peak memory {mb:.0f} MB")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--markdown", action="store_true", help="print the BENCHMARKS.md lines")
    ap.add_argument("--json", default=None, help="write every case's outcome here")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    work = Path(tempfile.mkdtemp(prefix="fuzz_hostile_"))
    try:
        bases = valid_files(work / "valid", np.random.default_rng(0))
        ifc = SHARED_DATA / "ifc" / "IFC-staal.ifc"
        if ifc.is_file():
            bases["ifc"] = ifc
        names = sorted(bases)
        outcomes, findings = Counter(), []
        rows = []
        t_all = time.perf_counter()
        for i in range(a.cases):
            name = names[int(rng.integers(len(names)))]
            base = bases[name]
            kind = ["truncate", "header_bytes", "body_span", "field"][int(rng.integers(4))]
            raw, what = mutate(base.read_bytes(), kind, rng, base.suffix in (".las", ".laz"),
                               base.suffix in (".xyz", ".pts", ".csv"))
            case_dir = work / f"case{i:04d}"
            case_dir.mkdir()
            path = case_dir / f"fuzz{base.suffix}"
            path.write_bytes(raw)
            if name == "ifc":
                cmd = ["sample-ifc", path.name, "-o", "out.ply", "--spacing", "0.1"]
            else:
                cmd = [["info", path.name], ["info", path.name], ["build", path.name, "-o", "out", "--quiet"],
                       ["edges", path.name, "-o", "out", "--no-png"],
                       ["facades", path.name, "-o", "out", "--serial"],
                       ["scaffold", path.name, "-o", "out", "--no-png"]][int(rng.integers(6))]
            before_hash, before = digest(path), listing(case_dir)
            rc, err, dt, mb = run_case(cmd, case_dir)
            after = listing(case_dir) - before
            problems = []
            if rc == 0:
                outcomes["accepted (exit 0)"] += 1
            else:
                problems = refusal_problems(rc, err, dt, [path.name])
                outcomes["refused (exit 2, one line)" if not problems else "FAILED"] += 1
            problems += aftermath_problems(rc, after, path, before_hash, mb)
            if dt > TIME_LIMIT and rc != 0:  # (refusals; a run that works may take its time)
                problems.append(f"took {dt:.1f} s")
            rows.append({"case": i, "base": name, "mutation": what, "command": cmd[0], "exit": rc,
                         "seconds": round(dt, 2), "peak_mb": round(mb), "problems": problems,
                         "stderr": err.strip()[-300:]})
            if problems:
                findings.append(rows[-1])
            shutil.rmtree(case_dir, ignore_errors=True)
        total = time.perf_counter() - t_all
    finally:
        shutil.rmtree(work, ignore_errors=True)
    by_cmd = Counter(r["command"] for r in rows)
    print(f"{a.cases} cases (seed {a.seed}) in {total:.0f} s: " + ", ".join(f"{v} {k}" for k, v in outcomes.items()))
    print("commands: " + ", ".join(f"{v} {k}" for k, v in sorted(by_cmd.items())))
    refusals = [r["seconds"] for r in rows if r["exit"] != 0] or [0.0]
    print(f"slowest refusal {max(refusals):.1f} s, slowest case {max(r['seconds'] for r in rows):.1f} s, "
          f"largest peak memory "
          f"{max(r['peak_mb'] for r in rows)} MB")
    for f in findings:
        print(f"FINDING case {f['case']} {f['base']} ({f['mutation']}) {f['command']}: exit {f['exit']}, "
              f"{'; '.join(f['problems'])} :: {f['stderr'][-200:]}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    if a.markdown:
        print()
        print(f"| {a.cases} | {a.seed} | {outcomes['accepted (exit 0)']} | "
              f"{outcomes['refused (exit 2, one line)']} | {len(findings)} | "
              f"{max(refusals):.1f} s | {max(r['peak_mb'] for r in rows)} MB |")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
