"""Point-in-polygon: the shared shapely test against the banded crossing-number test it replaced.

Run:  .venv/bin/python bench/bench_geometry.py [--points 1000000]

``pcrecon.geometry.polygons.points_in_polygon`` (shapely ``intersects_xy`` on a prepared
polygon) replaced ``pcrecon.facades.partition.points_in_polygon`` (a vectorised Franklin
crossing-number test over horizontal bands, kept below verbatim as the baseline).  Both run
here on the same points: a 60 m disc with a rectangular and a round hole (an RoI of a
city block), points uniform over its bounding square.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pcrecon.geometry.polygons import points_in_polygon


def franklin(xy: np.ndarray, polygon, band: float | None = None) -> np.ndarray:
    # baseline: pcrecon/facades/partition.py at e82faf8
    xy = np.asarray(xy, dtype=np.float64)
    n = len(xy)
    inside = np.zeros(n, bool)
    if n == 0 or polygon.is_empty:
        return inside
    rings = []
    geoms = polygon.geoms if polygon.geom_type == "MultiPolygon" else [polygon]
    for g in geoms:
        rings.append(np.asarray(g.exterior.coords))
        rings.extend(np.asarray(r.coords) for r in g.interiors)
    E = np.concatenate([np.stack([r[:-1], r[1:]], 1) for r in rings])  # (e, 2, 2)
    x1, y1, x2, y2 = E[:, 0, 0], E[:, 0, 1], E[:, 1, 0], E[:, 1, 1]
    keep = y1 != y2  # horizontal edges never count (half-open rule)
    x1, y1, x2, y2 = x1[keep], y1[keep], x2[keep], y2[keep]
    xmin, ymin, xmax, ymax = polygon.bounds
    cand = np.flatnonzero((xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin)
                          & (xy[:, 1] <= ymax))
    if len(cand) == 0:
        return inside
    px, py = xy[cand, 0], xy[cand, 1]
    h = ymax - ymin
    nb = max(1, min(4096, int(len(x1) / 4) + 1))
    if band is not None:
        nb = max(1, int(np.ceil(h / band)))
    bw = h / nb if h > 0 else 1.0
    pb = np.clip(((py - ymin) / bw).astype(np.int64), 0, nb - 1)
    order = np.argsort(pb, kind="stable")
    starts = np.searchsorted(pb[order], np.arange(nb + 1))
    elo = np.clip(((np.minimum(y1, y2) - ymin) / bw).astype(np.int64), 0, nb - 1)
    ehi = np.clip(((np.maximum(y1, y2) - ymin) / bw).astype(np.int64), 0, nb - 1)
    res = np.zeros(len(cand), bool)
    slope = (x2 - x1) / (y2 - y1)
    for b in range(nb):
        lo, hi = starts[b], starts[b + 1]
        if lo == hi:
            continue
        es = np.flatnonzero((elo <= b) & (ehi >= b))
        if len(es) == 0:
            continue
        pi = order[lo:hi]
        qx, qy = px[pi], py[pi]
        cnt = np.zeros(len(pi), np.int64)
        step = max(1, int(2_000_000 // max(len(pi), 1)))
        for s in range(0, len(es), step):
            e = es[s:s + step]
            Y = qy[:, None]
            cross = ((y1[e] > Y) != (y2[e] > Y)) & (qx[:, None] < slope[e] * (Y - y1[e]) + x1[e])
            cnt += cross.sum(axis=1)
        res[pi] = (cnt & 1).astype(bool)
    inside[cand] = res
    return inside


def main(argv=None) -> None:
    from shapely.geometry import Point, Polygon, box

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    args = ap.parse_args(argv)
    outer = Point(0, 0).buffer(60, quad_segs=64)
    poly = Polygon(outer.exterior.coords, [box(-20, -20, -5, 20).exterior.coords,
                                           Point(20, 10).buffer(8).exterior.coords])
    xy = np.random.default_rng(0).uniform(-65, 65, (args.points, 2))
    print(f"| method | {args.points:,} points (ms) |\n|---|---:|")
    got = {}
    for name, f in (("crossing number, bands (before)", franklin), ("shapely intersects_xy (after)", points_in_polygon)):
        f(xy[:1000], poly)
        t = time.perf_counter()
        got[name] = f(xy, poly)
        print(f"| {name} | {1000 * (time.perf_counter() - t):.0f} |")
    a, b = got.values()
    print(f"\nsame answer for {np.count_nonzero(a == b):,} of {len(a):,} points")


if __name__ == "__main__":
    main()
