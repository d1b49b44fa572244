"""A room face on the far side of a partition, told by the scan's points in front of it (issue 18).

A room model may put a stretch of its outline on the *far* face of a partition (the
neighbour's face): its points took in what its station saw through a doorway or over a
low partition top, or the room split gave it the partition's other side.  In the walls
stage that face then meets the neighbour's face back to back (no gap: which one is the
wall's?), or is left unpaired (a wall placed behind it, reaching into the room behind).

The scan tells which: a face on the far side has the partition's *near* face in front of
it, inside its own room: a sheet of points parallel to it, ``min_partition`` to
``sheet_max`` nearer the room, over most of the face's length and height (the room's own
station sees that face straight on).  A face that is the room side of its wall has no such
sheet in front (furniture stands lower than the ceiling and covers part of the length; a
doorway's other side lies behind the face, not in front).  :func:`sheet_in_front` returns
that sheet's distance: the partition's thickness, measured, and its near face.

Frames: local metres, z up, plan geometry in (x, y).
"""

from __future__ import annotations

import numpy as np

#: name -> (default, reason).  Lengths in metres.
SHEET_PARAMS: dict = {
    "sheet_max": (0.35, "farthest sheet in front of a face taken for the partition's near face (partitions are "
                        "0.07-0.30 m; a sheet farther in front is furniture or a second wall)"),
    "sheet_tol": (0.015, "points this close to a plane are on it (laser noise 3-5 mm, a face's fit 1 cm)"),
    "sheet_cell": (0.25, "cell of the face's (along, up) grid the sheet's cover is counted on (point spacing "
                         "on a face 5-10 cm at 1 deg from a few metres)"),
    "sheet_margin": (0.25, "kept off the section's ends, floor and ceiling (crossing walls, skirting, the "
                           "ceiling's edge lie there)"),
    "sheet_cover": (0.6, "share of the cells a sheet must cover: the partition's near face with a door in it "
                         "(0.9 of >= 2 m) and a cabinet before it; furniture alone covers less (not up to the "
                         "ceiling)"),
    "face_reach": (0.03, "points this close to a model face are looked at for where its surface lies in the section "
                         "(the faces of a room's model lie within 1 cm of their points, a long face turned by "
                         "0.2 deg 2-3 cm off at a 10 m section; a partition's other face is >= 5 cm away)"),
    "face_refine": (0.005, "a face whose surface lies this far or more from it in the section is moved onto it "
                           "(less: within the face's fit and the 3 mm laser noise; left as fitted)"),
}


#: points a chunk while the plan index computes its cell keys (bounds its float temporaries to ~50 MB)
INDEX_CHUNK = 1 << 21


class PlanIndex:
    """Points binned by plan cell (``cell`` m) for strip queries."""

    def __init__(self, xyz: np.ndarray, cell: float = 1.0):
        self.xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        self.cell = float(cell)
        n = len(self.xyz)
        if not n:
            self.lo, self.w = np.zeros(2, np.int64), 1
            self.order, self.keys, self.starts, self.ends = (np.zeros(0, np.int64),) * 4
            return
        # cell keys a chunk at a time into the narrowest integer that holds them, the runs of equal
        # keys read off the sorted keys (no second sort): this index is built over the whole scan,
        # and whole-scan float and int64 temporaries cost ~50 B a point at its peak (9 GB at 100 M)
        self.lo = np.floor(self.xyz[:, :2].min(axis=0) / self.cell).astype(np.int64)
        top = np.floor(self.xyz[:, :2].max(axis=0) / self.cell).astype(np.int64) - self.lo
        self.w = int(top[1]) + 1
        key = np.empty(n, np.int32 if (int(top[0]) + 1) * self.w < 2**31 else np.int64)
        for a in range(0, n, INDEX_CHUNK):
            ij = np.floor(self.xyz[a:a + INDEX_CHUNK, :2] / self.cell).astype(np.int64) - self.lo
            key[a:a + INDEX_CHUNK] = ij[:, 0] * self.w + ij[:, 1]
        order = np.argsort(key, kind="stable")
        # (4 bytes a point kept: the index lives through the walls stage beside the whole scan)
        self.order = order.astype(np.int32) if n < 2**31 else order
        del order
        key = key[self.order]
        self.starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        self.keys = key[self.starts].astype(np.int64)
        self.ends = np.r_[self.starts[1:], n]
        del key

    def in_box(self, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        """Indices of the points whose plan cell meets the box."""
        if not len(self.xyz):
            return np.zeros(0, np.int64)
        i0, j0 = np.floor(np.array([x0, y0]) / self.cell).astype(np.int64) - self.lo
        i1, j1 = np.floor(np.array([x1, y1]) / self.cell).astype(np.int64) - self.lo
        out = []
        for i in range(max(i0, 0), i1 + 1):
            k0, k1 = i * self.w + max(j0, 0), i * self.w + min(j1, self.w - 1)
            if k1 < k0:
                continue
            a, b = np.searchsorted(self.keys, [k0, k1 + 1])
            for s, e in zip(self.starts[a:b], self.ends[a:b]):
                out.append(self.order[s:e])
        return np.concatenate(out) if out else np.zeros(0, np.int64)


def sheet_in_front(index: PlanIndex, n: np.ndarray, c: float, lo: float, hi: float, z0: float, z1: float,
                   p: dict, holes=()):
    """Distance (``min_partition``..``sheet_max``) of the sheet of points parallel in front of the face
    ``n . x = c`` (n into its room) over ``lo..hi`` along ``u = (n_y, -n_x)`` and ``z0..z1``, covering
    ``sheet_cover`` of the face's cells; None when there is none (or the section is too small to tell).
    ``holes``: (s0, s1, z0, z1) rectangles (openings) whose cells are not counted (nor their points)."""
    q = {k: v[0] for k, v in SHEET_PARAMS.items()}
    q.update({k: v for k, v in p.items() if k in SHEET_PARAMS or k == "min_partition"})
    n = np.asarray(n, dtype=np.float64)
    u = np.array([n[1], -n[0]])
    m, cell = q["sheet_margin"], q["sheet_cell"]
    s0, s1, h0, h1 = lo + m, hi - m, z0 + m, z1 - m
    if s1 - s0 < 2 * cell or h1 - h0 < 2 * cell:
        return None
    reach = q["sheet_max"] + q["sheet_tol"]
    ends = np.array([c * n + s * u + y * n for s in (s0, s1) for y in (0.0, reach)])
    idx = index.in_box(*ends.min(axis=0), *ends.max(axis=0))
    P = index.xyz[idx]
    s, y, z = P[:, :2] @ u, P[:, :2] @ n - c, P[:, 2]
    keep = (s >= s0) & (s < s1) & (z >= h0) & (z < h1) & (y > q["min_partition"] - q["sheet_tol"]) & (y < reach)
    s, y, z = s[keep], y[keep], z[keep]
    ns, nz = int((s1 - s0) // cell), int((h1 - h0) // cell)
    cs = np.minimum(((s - s0) // cell).astype(np.int64), ns - 1)
    cells = cs * nz + np.minimum(((z - h0) // cell).astype(np.int64), nz - 1)
    solid = _solid_cells(s0, h0, ns, nz, cell, holes)
    keep = solid[cells]
    y, cells = y[keep], cells[keep]
    total = int(solid.sum())
    if total < 4:
        return None
    best = None
    for y0 in np.arange(q["min_partition"], q["sheet_max"] + 1e-9, 0.005):
        on = np.abs(y - y0) <= q["sheet_tol"]
        cover = len(np.unique(cells[on])) / total
        if cover >= q["sheet_cover"] and (best is None or cover > best[0]):
            best = (cover, y0)
    if best is None:
        return None
    on = np.abs(y - best[1]) <= q["sheet_tol"]
    return float(np.median(y[on]))


def _solid_cells(s0: float, h0: float, ns: int, nz: int, cell: float, holes) -> np.ndarray:
    """(ns * nz,) bool: the cells of a face's grid whose centre lies in none of ``holes`` grown by half
    a cell (an opening's reveal and frame points lie around it)."""
    sc = s0 + (np.arange(ns) + 0.5) * cell
    zc = h0 + (np.arange(nz) + 0.5) * cell
    S, Z = np.meshgrid(sc, zc, indexing="ij")
    solid = np.ones((ns, nz), dtype=bool)
    g = 0.5 * cell
    for a, b, za, zb in holes:
        solid &= ~((S > a - g) & (S < b + g) & (Z > za - g) & (Z < zb + g))
    return solid.ravel()


def sheet_behind(index: PlanIndex, n: np.ndarray, c: float, lo: float, hi: float, z0: float, z1: float,
                 p: dict, holes=()):
    """Distance of the sheet of points parallel *behind* the face ``n . x = c`` (n into its room), the
    same way as :func:`sheet_in_front`: the wall's other face, scanned from its other side (a partition's
    far face seen from the room or corridor behind it), so the wall's thickness, measured.  Cells in the
    face's openings (``holes``, in the face's (along, up) frame) are not counted: points seen through an
    opening from the room itself (reveals, what lies beyond) are no face of the wall; behind the solid
    part only a station on the other side sees anything."""
    flipped = [(-b, -a, za, zb) for a, b, za, zb in holes]  # u of the flipped plane is -u
    return sheet_in_front(index, -np.asarray(n, dtype=np.float64), -c, -hi, -lo, z0, z1, p, flipped)


def face_offset(index: PlanIndex, n: np.ndarray, c: float, lo: float, hi: float, z0: float, z1: float, p: dict):
    """Where the surface of the face ``n . x = c`` (n into its room) lies over the section ``lo..hi``,
    ``z0..z1``: the median offset along ``n`` of the points within ``face_reach`` of it, taken again within
    ``sheet_tol`` of that, when they cover ``sheet_cover`` of the section's cells; else None.  A long face
    fitted as one plane (a corridor's side) is off by a few centimetres at one room's section when its
    room's model is turned a fraction of a degree; its own points there say by how much."""
    q = {k: v[0] for k, v in SHEET_PARAMS.items()}
    q.update({k: v for k, v in p.items() if k in SHEET_PARAMS})
    n = np.asarray(n, dtype=np.float64)
    u = np.array([n[1], -n[0]])
    m, cell, reach = q["sheet_margin"], q["sheet_cell"], q["face_reach"]
    s0, s1, h0, h1 = lo + m, hi - m, z0 + m, z1 - m
    if s1 - s0 < 2 * cell or h1 - h0 < 2 * cell:
        return None
    ends = np.array([c * n + s * u + y * n for s in (s0, s1) for y in (-reach, reach)])
    P = index.xyz[index.in_box(*ends.min(axis=0), *ends.max(axis=0))]
    s, y, z = P[:, :2] @ u, P[:, :2] @ n - c, P[:, 2]
    keep = (s >= s0) & (s < s1) & (z >= h0) & (z < h1) & (np.abs(y) <= reach)
    s, y, z = s[keep], y[keep], z[keep]
    if not len(y):
        return None
    on = np.abs(y - np.median(y)) <= q["sheet_tol"]
    ns, nz = int((s1 - s0) // cell), int((h1 - h0) // cell)
    cells = np.minimum(((s[on] - s0) // cell).astype(np.int64), ns - 1) * nz + np.minimum(
        ((z[on] - h0) // cell).astype(np.int64), nz - 1)
    if len(np.unique(cells)) < q["sheet_cover"] * ns * nz:
        return None
    return float(np.median(y[on]))
