"""Two copies of a LAZ scan side by side, streamed chunk by chunk: a big scan from a smaller one.

Run:  python bench/laz_twice.py SRC.laz DST.laz [--dx 60]

The second copy's X integers are shifted by ``dx`` metres (a whole number of the file's X scale),
so both copies keep their exact coordinates; memory stays that of one 2 M point chunk.  Used for the
87.6 M point run of BENCHMARKS.md ("Peak memory of build, cut per point", session 11).
"""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    import laspy

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--dx", type=float, default=60.0)
    a = ap.parse_args(argv)
    with laspy.open(a.src) as r:
        h = r.header
        out = laspy.LasHeader(point_format=h.point_format, version=h.version)
        out.offsets, out.scales = h.offsets, h.scales
        for v in h.vlrs:
            out.vlrs.append(v)
        shift = int(round(a.dx / h.scales[0]))
    with laspy.open(a.dst, mode="w", header=out, laz_backend=laspy.LazBackend.LazrsParallel) as w:
        for k in range(2):
            with laspy.open(a.src) as r:
                for pts in r.chunk_iterator(2_000_000):
                    if k:
                        pts.X = pts.X + shift
                    w.write_points(pts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
