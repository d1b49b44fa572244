"""The real storey scan (../shared/data/scans/multiroom_floor_sample2.ply): rooms counted, plan drawn (issue 18).

    PYTHONPATH=. python bench/eval_real_storey.py [--png /tmp/real_storey.png]

No ground truth exists for this scan: the regions of the free-space map (``plan_building``, no
room models) are listed with their areas and drawn over the map's evidence, to be inspected by eye
(rooms coloured and numbered; white: wall evidence below the ceiling; grey: free space left out).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

SCAN = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "scans" / "multiroom_floor_sample2.ply"


def main(argv=None) -> int:
    import cv2

    from pcrecon.building import params as bprm
    from pcrecon.building.reconstruct import plan_building
    from pcrecon.building.rooms import free_space
    from pcrecon.building.storeys import split_by_storey
    from pcrecon.io import read

    ap = argparse.ArgumentParser()
    ap.add_argument("--png", default="/tmp/real_storey.png")
    a = ap.parse_args(argv)
    c = read(SCAN)
    t = time.perf_counter()
    plan = plan_building(c.xyz, None, None)
    print(f"{len(c.xyz)} points, plan cell {plan.cell:.3f} m, {time.perf_counter() - t:.1f} s, "
          f"{len(plan.storeys)} storey(s)")
    bp, _ = bprm.split(None)
    of = split_by_storey(c.xyz[:, 2], plan.storeys)
    for k, (s, sp) in enumerate(zip(plan.storeys, plan.splits)):
        areas = [np.count_nonzero(sp.labels == r) * sp.grid.cell ** 2 for r in range(1, sp.count + 1)]
        print(f"storey {k}: floor {s.elevation:.2f} m, ceilings {s.ceilings}, {sp.count} regions: "
              + ", ".join(f"{r + 1}: {x:.1f} m2" for r, x in enumerate(areas)))
        for n in sp.notes:
            print("  note:", n)
        if not sp.count:
            continue
        fs = free_space(c.xyz[of == k], s, bp, plan.cell)
        lut = np.random.default_rng(1).integers(60, 255, (sp.count + 1, 3)).astype(np.uint8)
        img = lut[sp.labels]
        img[sp.labels == 0] = 0
        img[(sp.labels == 0) & fs.free] = 90
        img[fs.rim & (sp.labels == 0)] = 255
        ii, jj = np.nonzero(sp.labels > 0)
        box = (slice(max(ii.min() - 15, 0), ii.max() + 15), slice(max(jj.min() - 15, 0), jj.max() + 15))
        img = np.ascontiguousarray(img[box])
        for r in range(1, sp.count + 1):
            a_, b_ = np.nonzero(sp.labels[box] == r)
            cv2.putText(img, str(r), (int(b_.mean()), int(a_.mean())), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        path = a.png if k == 0 else a.png.replace(".png", f"_{k}.png")
        cv2.imwrite(path, cv2.resize(img, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
        print("  plan:", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
