"""Peak resident memory of each stage of ``build`` (in-process), as BENCHMARKS.md's per-stage figures.

Run:  PYTHONPATH=. .venv/bin/python bench/build_stage_memory.py SCAN OUTDIR

The kernel's peak (VmHWM) is reset (``/proc/self/clear_refs`` 5, Linux) at every new progress
stage, so each line is (stage, peak MB during it, RSS MB at its end, seconds).  Room stages are
merged per "room k of n" report; the read stage also holds the storey and room planning and the
point assignment (they report no progress of their own).
"""

from __future__ import annotations

import sys
import time


def _status(key: str) -> int:
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) // 1024
    return 0


def _reset() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError as exc:  # pragma: no cover - not Linux
        print("peak not reset:", exc)


def main(argv=None) -> int:
    from pcrecon.workflows.build import build

    scan, out = (argv or sys.argv[1:])[:2]
    last = ["start", time.time()]

    def prog(stage: str, frac: float) -> None:
        st = stage.split(" of ")[0] if stage.startswith("building: room ") and "modelled" in stage else stage
        if st != last[0]:
            print((last[0], _status("VmHWM:"), _status("VmRSS:"), round(time.time() - last[1], 1)), flush=True)
            _reset()
            last[:] = [st, time.time()]

    _reset()
    m = build(scan, out, progress=prog, processes=False)
    prog("end", 1.0)
    print("points", m.stats.get("points"), "rooms", m.stats.get("rooms_modelled"), "of", m.stats.get("rooms_found"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
