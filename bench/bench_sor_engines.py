"""The edges method's statistical outlier filter on its two engines (issue 20: is Open3D needed?).

    PYTHONPATH=. python bench/bench_sor_engines.py [office0 office1 A B C] [real:PATH ...] [time2.6e6]

Per case, the edges method (:func:`pcrecon.edges.pipeline.extract_edges`, default parameters) runs
twice, its filter (:func:`pcrecon.geometry.neighbourhoods.statistical_outlier_mask`) forced to the
Open3D engine (what it uses) and to the scipy engine: points each removes, points kept by one and
not the other, segment F1 against the generator's truth (none for real scans), segments.
``office<seed>``: bench_edges' office of that seed (400 k points); ``A``, ``B``, ``C``: the paper's
cases at its point counts; ``real:PATH``: a scan file; ``time<n>``: the filter alone on an office
scan of ``n`` points, each engine twice (wall and process CPU seconds).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pcrecon.geometry.neighbourhoods as nb  # noqa: E402
from bench_edges import PAPER, synth_case  # noqa: E402
from pcrecon.edges.evaluate import segment_scores  # noqa: E402
from pcrecon.edges.pipeline import EdgeParams, extract_edges  # noqa: E402
from pcrecon.synth.edges import ground_truth, office, scan  # noqa: E402

_FILTER = nb.statistical_outlier_mask
_ENGINE = ["open3d"]
_MASKS: list = []


def _forced(xyz, k=16, std_ratio=2.0, *, engine="scipy"):
    m = _FILTER(xyz, k=k, std_ratio=std_ratio, engine=_ENGINE[0])
    _MASKS.append(m)
    return m


def compare(name, xyz, gt, **kw) -> dict:
    """Both engines through the whole method on one cloud."""
    nb.statistical_outlier_mask = _forced  # edges.preprocess imports it inside the function
    out = {}
    try:
        for e in ("open3d", "scipy"):
            _ENGINE[0] = e
            _MASKS.clear()
            res = extract_edges(xyz, EdgeParams(), **kw)
            f1 = None if gt is None else round(segment_scores(res.segment_array(), gt).f1, 4)
            out[e] = (_MASKS[0], f1, len(res.segments))
    finally:
        nb.statistical_outlier_mask = _FILTER
    a, b = out["open3d"][0], out["scipy"][0]
    return dict(case=name, points=len(a), removed_open3d=int((~a).sum()), removed_scipy=int((~b).sum()),
                differ=int((a != b).sum()), f1_open3d=out["open3d"][1], f1_scipy=out["scipy"][1],
                segments_open3d=out["open3d"][2], segments_scipy=out["scipy"][2])


def main(argv) -> int:
    for w in argv or ["office0", "office1", "A", "B", "C"]:
        if w.startswith("office"):
            seed = int(w[6:])
            sc = office(seed)
            cloud = scan(sc, 400_000, seed=seed)
            row = compare(w, np.array(cloud.xyz), ground_truth(sc, cloud), stations=sc.scanners,
                          scan_index=cloud.attributes["scan_index"])
        elif w in PAPER:
            sc, cloud, gt = synth_case(w, PAPER[w][0])
            row = compare(w, np.array(cloud.xyz), gt, stations=sc.scanners,
                          scan_index=cloud.attributes["scan_index"], crop=sc.crop)
        elif w.startswith("real:"):
            from pcrecon.io import read

            row = compare(w, np.array(read(w[5:]).xyz), None)
        elif w.startswith("time"):
            cloud = scan(office(0), int(float(w[4:])), seed=0)
            xyz = np.array(cloud.xyz)
            for e in ("open3d", "scipy", "open3d", "scipy"):
                t, c = time.perf_counter(), time.process_time()
                m = _FILTER(xyz, k=16, std_ratio=2.0, engine=e)
                print(json.dumps(dict(engine=e, points=len(xyz), wall_s=round(time.perf_counter() - t, 2),
                                      cpu_s=round(time.process_time() - c, 2), removed=int((~m).sum()))), flush=True)
            continue
        else:
            raise SystemExit(f"unknown case {w!r}")
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
