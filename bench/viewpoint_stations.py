"""Is PCL's default VIEWPOINT (0 0 0, identity) a scanner station?  The test of pcrecon.io.pcd.stations (issue 20).

Run:  PYTHONPATH=. python bench/viewpoint_stations.py   (about a minute; needs ../shared/data)

Prints, for single scans seen from their own station and for merged clouds or scans seen
from elsewhere, the share of points behind a nearer return and the thinnest 45-degree plan
sector (:func:`pcrecon.io.stations.seen_from`), and the verdict of the thresholds.
Tuned on: the PCL room scans, the first station of office/hallway/stairway; the rest is
held out (the other stations, georef, random_room seeds 100-103, pumpA).
"""

import json
from pathlib import Path

import numpy as np

from pcrecon import io, synth
from pcrecon.io.stations import seen_from
from pcrecon.io.pcd import VIEWPOINT_MAX_BEHIND, VIEWPOINT_MIN_SECTOR

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "scans"


def verdict(xyz, origin) -> str:
    behind, sector = seen_from(xyz, origin)
    ok = behind <= VIEWPOINT_MAX_BEHIND and sector >= VIEWPOINT_MIN_SECTOR
    return f"behind {behind * 100:.2f} % sector {sector * 100:.1f} % -> {'station' if ok else 'none'}"


def main() -> None:
    for name in ("room_scan1.pcd", "room_scan2.pcd"):
        c = io.read(DATA / name)
        print(name, "from its origin:", verdict(c.xyz, np.zeros(3)), "| from (3, 1, 0):",
              verdict(c.xyz, np.array([3.0, 1.0, 0.0])))
    sc = io.read_scan(DATA / "pumpAVisualReferenceImage.e57")
    print("pumpA E57 from its pose", sc.global_stations().tolist(), ":", verdict(sc.cloud.xyz, sc.stations[0]))
    for name in ("office", "hallway", "stairway", "georef"):
        c = io.read(ROOT / "samples" / f"{name}.laz")
        st = np.asarray(json.loads((ROOT / "samples" / f"{name}.gt.json").read_text())["stations"])
        si = np.asarray(c.attributes["scan_index"])
        for k in range(len(st)):
            print(name, "station", k, "alone:", verdict(c.xyz[si == k], st[k]),
                  "| merged:" if len(st) > 1 else "", verdict(c.xyz, st[k]) if len(st) > 1 else "")
    for seed in (100, 101, 102, 103):
        cloud, gt = synth.scan(synth.scenes.random_room(seed), seed=seed, step_deg=1.0)
        st, si = np.asarray(gt.stations), np.asarray(cloud.attributes["scan_index"])
        print("random_room", seed, f"({len(st)} stations) station 0 alone:", verdict(cloud.xyz[si == 0], st[0]),
              "| merged:", verdict(cloud.xyz, st[0]) if len(st) > 1 else "-",
              "| alone from 1.9 m away:", verdict(cloud.xyz[si == 0], st[0] + [1.5, 1.2, 0.0]))


if __name__ == "__main__":
    main()
