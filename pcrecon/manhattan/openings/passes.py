"""The point passes of the opening stage, as stages over frozen per-wall results.

1. :func:`gather` reads the scan once (threaded chunks) and keeps, per wall plane, the
   wall coordinates (s, t, d) of the points in its neighbourhood and a fine histogram
   of d (:class:`WallPoints`);
2. :func:`~.surface.fit_surface` measures the wall surface from the histogram
   (:class:`~.surface.SurfaceFit`);
3. :func:`split_parts` splits the points into surface / band / behind-the-wall
   points (:class:`~.surface.WallParts`);
4. :func:`measure_grid` counts the wall spacing and chooses the image pixel
   (:class:`WallGrid`);
5. :func:`wall_image` rasterises the band into the occupancy image.

:func:`wall_evidence` runs them for all planes and returns one :class:`WallEvidence` per
plane that has enough points; the image analysis (:mod:`.image`) takes it from there.
Each pass runs its per-part jobs on the threads of :class:`~.index.Runner`; results do
not depend on the chunking or the number of threads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.manhattan.openings import index
from pcrecon.manhattan.openings.frame import WallPlane
from pcrecon.manhattan.openings.index import CellTable, halves, ranges
from pcrecon.manhattan.openings.surface import (SPACING_CELL, DistanceHistogram, SurfaceFit, WallParts, auto_grid,
                                                fit_surface, spacing_from_counts, split)

MIN_WALL_POINTS = 100  # a wall plane with fewer points in its neighbourhood is not examined
MIN_SPACING_POINTS = 50  # fewer surface points: the spacing is not counted (DEFAULT_SPACING)
MAX_IMAGE_PIXELS = 50_000_000  # a wall image larger than this is a grid too fine for the wall
IMAGE_MARGIN = 0.05  # m, padding of the rasterised band beyond the outline (its neighbourhood margin)


@dataclass(frozen=True, eq=False)
class WallPoints:
    """The points of one wall plane's neighbourhood: one ``(s, t, d, hist)`` per task.

    s, t, d : (m,) float64 wall coordinates (m); hist : counts of d in the bins of the
    stage's :class:`~.surface.DistanceHistogram`.
    """

    chunks: tuple

    @property
    def n(self) -> int:
        return sum(len(c[0]) for c in self.chunks)

    def hist(self) -> np.ndarray:
        h = self.chunks[0][3].copy()
        for c in self.chunks[1:]:
            h += c[3]
        return h


@dataclass(frozen=True)
class WallGrid:
    """The wall image of one plane: pixel ``g`` (m), ``W`` x ``H`` pixels, ``pad`` pixels of
    margin while rasterising; ``spacing``: the measured sparse point spacing (m)."""

    spacing: float
    g: float
    W: int
    H: int
    pad: int


@dataclass(frozen=True, eq=False)
class WallEvidence:
    """Everything the image analysis of one wall plane needs.

    occ : (H, W) uint8, 1 where a pixel holds a point of the band (surface or in front
    of it up to ``buffer``, behind it up to ``closed_leaf_depth``).
    """

    plane: WallPlane
    fit: SurfaceFit
    parts: WallParts
    grid: WallGrid
    occ: np.ndarray


def gather(cloud, planes: list, spec: DistanceHistogram, runner) -> list:
    """:class:`WallPoints` (or None: no point) per plane; raises on NaN/inf coordinates."""
    table = CellTable(planes) if planes else None

    def task(span):
        # one task: CHUNK points in sub-chunks of SUB (their temporaries stay in L2);
        # per plane, the selected points of the task are kept as one part
        acc: list = [[] for _ in planes]
        for a in range(span[0], span[1], index.SUB):
            X, Y, Z = cloud.chunk(a, min(a + index.SUB, span[1]))
            zlo, zhi = Z.min(), Z.max()
            if not (np.isfinite(zlo) and np.isfinite(zhi)):
                return None
            if table is None:
                if not (np.isfinite(X).all() and np.isfinite(Y).all()):
                    return None
                continue
            code = table.codes(X, Y)
            if code is None:
                return None
            _select_runs(planes, table, code, X, Y, Z, zlo, zhi, acc)
        out = []
        for parts in acc:
            if not parts:
                out.append(None)
                continue
            s, t, d = (parts[0][k] if len(parts) == 1 else np.concatenate([q[k] for q in parts]) for k in range(3))
            out.append((s, t, d, spec.counts(d)))
        return out

    spans = [(a, min(cloud.n, a + index.CHUNK)) for a in range(0, cloud.n, index.CHUNK)]
    res = runner.map(task, spans)
    if any(r is None for r in res):
        raise InvalidPointCloud("detect_openings got NaN/inf coordinates; drop them before calling")
    out = []
    for gi in range(len(planes)):
        chunks = tuple(r[gi] for r in res if r[gi] is not None)
        out.append(WallPoints(chunks) if chunks else None)
    return out


def _select_runs(planes, table, code, X, Y, Z, zlo, zhi, acc) -> None:
    """Append to ``acc[gi]`` the (s, t, d) of the sub-chunk's points in plane gi's neighbourhood."""
    # runs of equal code (scans are stored in scan order: long runs), and
    # per plane the runs whose cells are inside / on the border of its rectangle
    chg = np.flatnonzero(code[1:] != code[:-1])
    rs = np.empty(len(chg) + 1, dtype=np.intp)
    rs[0] = 0
    np.add(chg, 1, out=rs[1:])
    re_ = np.empty_like(rs)
    re_[:-1] = rs[1:]
    re_[-1] = len(code)
    status = table.status[:, code[rs]]  # (planes, runs): 0 outside, 1 border, 2 inside
    for gi, G in enumerate(planes):
        col = status[gi]
        if not col.any():
            continue
        ri = np.flatnonzero(col == 2)
        rb = np.flatnonzero(col == 1)
        idx = ranges(np.concatenate([rs[ri], rs[rb]]), np.concatenate([re_[ri], re_[rb]]))
        n_in = int((re_[ri] - rs[ri]).sum())
        std = G.select(X, Y, Z, idx, n_in, zlo, zhi)
        if len(std[0]):
            acc[gi].append(std)


def split_parts(points: dict, fits: dict, p, runner) -> dict:
    """``{gi: WallParts}``: each plane's points split at its measured surface (threaded per part)."""
    buffer = float(p.buffer)
    back = float(p.closed_leaf_depth)
    thick = float(p.max_wall_thickness)
    rdepth = float(p.reveal_depth)
    jobs = [(gi, c) for gi in points for c in points[gi].chunks]

    def job(j):
        f = fits[j[0]]
        # seen-into-the-wall points: -reveal_depth < dr < -1.5 max(tol, 1 cm)
        return split(*j[1][:3], f.d0, f.tol, back, buffer, max(thick, rdepth), -rdepth, -max(f.tol, 0.01) * 1.5)

    pieces = runner.map(job, jobs)
    return {gi: WallParts.from_pieces([q for (g_, _), q in zip(jobs, pieces) if g_ == gi]) for gi in points}


def measure_grid(planes: list, parts: dict, p, runner) -> dict:
    """``{gi: WallGrid}``: the sparse point spacing of each plane (counted on SPACING_CELL
    cells, threaded) and the image pixel from it (or ``p.grid``)."""
    c10 = SPACING_CELL
    cells: dict = {}
    jobs = []
    for gi, P in parts.items():
        if P.nS >= MIN_SPACING_POINTS:
            cells[gi] = (int(np.floor((P.smax - P.smin) / c10)) + 1, int(np.floor((P.tmax - P.tmin) / c10)) + 1)
            jobs += halves(gi, [ci for ci in range(len(P.S)) if len(P.S[ci])])

    def count(j):
        P = parts[j[0]]
        ni, nj = cells[j[0]]
        c = np.zeros(ni * nj, dtype=np.int64)
        for ci in j[1]:
            q = P.S[ci] - P.smin
            q /= c10
            i = q.astype(np.intp)
            q = P.T[ci] - P.tmin
            q /= c10
            i *= nj
            i += q.astype(np.intp)
            c += np.bincount(i, minlength=ni * nj)
        return c

    counted = runner.map(count, jobs)
    out = {}
    for gi in parts:
        counts = sum(c for (g_, _), c in zip(jobs, counted) if g_ == gi) if gi in cells else None
        spacing = spacing_from_counts(counts)
        G = planes[gi]
        g = float(p.grid) if p.grid is not None else auto_grid(spacing)
        W = int(np.ceil((G.smax - G.smin) / g)) + 1
        H = int(np.ceil((G.tmax - G.tmin) / g)) + 1
        if W * H > MAX_IMAGE_PIXELS:
            raise InvalidParameter(f"opening grid {g} m gives a {W}x{H} wall image; use a larger grid")
        pad = int(np.ceil(IMAGE_MARGIN / g)) + 2
        out[gi] = WallGrid(spacing, g, W, H, pad)
    return out


def wall_image(planes: list, parts: dict, grids: dict, runner) -> dict:
    """``{gi: (H, W) uint8}``: pixels holding a point of the band (threaded per part)."""
    jobs = [j for gi in parts for j in halves(gi, list(range(len(parts[gi].S))))]

    def job(j):
        G, P, gr = planes[j[0]], parts[j[0]], grids[j[0]]
        g, pad = gr.g, gr.pad
        wp, hp = gr.W + 2 * pad, gr.H + 2 * pad

        def flat(ss, tt):
            qs = ss - G.smin
            qs /= g
            np.floor(qs, out=qs)
            qt = tt - G.tmin
            qt /= g
            np.floor(qt, out=qt)
            qt *= wp
            qt += qs
            qt += pad * wp + pad
            return qt.astype(np.intp)

        occ = np.zeros(wp * hp, dtype=np.uint8)
        for ci in j[1]:
            S, T, sb = P.S[ci], P.T[ci], P.SB[ci]
            if sb is not None:
                S, T = S[sb], T[sb]
            occ[flat(S, T)] = 1
            if len(P.BS[ci]):
                occ[flat(P.BS[ci], P.BT[ci])] = 1
        return occ

    images = runner.map(job, jobs)
    out = {}
    for gi, gr in grids.items():
        pad, W, H = gr.pad, gr.W, gr.H
        occ = None
        for (g_, _), oj in zip(jobs, images):
            if g_ == gi:
                occ = oj if occ is None else np.maximum(occ, oj, out=occ)
        out[gi] = np.ascontiguousarray(occ.reshape(H + 2 * pad, W + 2 * pad)[pad : pad + H, pad : pad + W])
    return out


def wall_evidence(cloud, planes: list, p, runner) -> dict:
    """``{gi: WallEvidence}`` of the planes with at least MIN_WALL_POINTS points."""
    spec = DistanceHistogram(float(p.buffer), float(p.max_wall_thickness))
    gathered = gather(cloud, planes, spec, runner)
    points = {gi: w for gi, w in enumerate(gathered) if w is not None and w.n >= MIN_WALL_POINTS}
    del gathered
    fits = {gi: fit_surface(spec, w.hist(), p.surface_tol) for gi, w in points.items()}
    parts = split_parts(points, fits, p, runner)
    del points
    grids = measure_grid(planes, parts, p, runner)
    images = wall_image(planes, parts, grids, runner)
    return {gi: WallEvidence(planes[gi], fits[gi], parts[gi], grids[gi], images[gi]) for gi in parts}
