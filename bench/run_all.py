"""Run every benchmark in bench/ and assemble BENCHMARKS.md from bench/results/*.md.

Run:  make bench        (or .venv/bin/python bench/run_all.py [--only io,build] [--assemble-only])
Each bench_<name>.py writes bench/results/<name>.md with the command that reproduces it.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["io", "synth", "build", "openings", "writers", "ifc", "deviation", "m3c2", "edges", "facades", "scaffold"]


def cpu_model() -> str:
    """``model name, family F model M`` of /proc/cpuinfo ("AMD EPYC" alone does not say which
    generation the VM landed on: it varies by session)."""
    info: dict = {}
    try:
        for line in open("/proc/cpuinfo"):
            k, _, v = line.partition(":")
            info.setdefault(k.strip(), v.strip())
    except OSError:
        return "unknown CPU"
    return f"{info.get('model name', '?')}, family {info.get('cpu family', '?')} model {info.get('model', '?')}"


def assemble() -> None:
    res = ROOT / "bench" / "results"
    parts = sorted(res.glob("*.md"), key=lambda p: (ORDER.index(p.stem) if p.stem in ORDER else 99, p.stem))
    cpu = cpu_model()
    head = [
        "# Benchmarks", "",
        "Measured on the project's reference machine: 2 cores, 24 GiB "
        f"({cpu}; Python {platform.python_version()}). Each section names the command that reproduces it;",
        "`make bench` reruns them all. Figures are wall-clock seconds and peak resident memory of a fresh process.", "",
        "Each section gives the load average it was measured at (the machine has 2 cores and was often",
        "shared with other jobs). The build section (session 7) was measured in a quiet spell of the host (each run paired with one of the session-5 version, which ran as fast as in session 4's quiet spell; see its notes); the writers section is a session 6 run (load 1.3); the deviation section's registration tables are a session 4 run taken beside another job (load 2-3), its per-member tables a session 5 run (load 1-2); I/O (session 2) at load 0.5-1.5; openings and M3C2 (session 2) at load 1-5; IFC, edges, facades,",
        "scaffold and synth are session 1 figures taken at load up to 10, pessimistic by 2-4x in wall",
        "time where CPU time is also given. Rerun `make bench` on an idle machine for clean numbers.", "",
    ]
    body = [p.read_text().strip() + "\n" for p in parts]
    (ROOT / "BENCHMARKS.md").write_text("\n".join(head) + "\n" + "\n".join(body))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="")
    ap.add_argument("--assemble-only", action="store_true")
    args = ap.parse_args()
    if not args.assemble_only:
        only = [s for s in args.only.split(",") if s]
        for script in sorted((ROOT / "bench").glob("bench_*.py")):
            name = script.stem[len("bench_"):]
            if only and name not in only:
                continue
            print(f"== {script.name}", flush=True)
            subprocess.run([sys.executable, str(script)], cwd=ROOT, check=True)
    assemble()


if __name__ == "__main__":
    main()
