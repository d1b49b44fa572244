"""Wall openings (doors and windows) from wall points (seed 001, section 2.4.2).

The method of the paper, per vertical face of the interior solid:

1. wall points = points in a buffer zone around the face (paper: 20 cm);
2. project them to the wall's 2D frame (s along the wall, t up) on a grid
   (paper: 2-2.5 cm) and build the *inverse* binary image (empty pixel = 1)
   inside the wall outline;
3. connected components of the empty pixels (OpenCV), small ones dropped;
4. rectangularity test on the row and column histograms of each component
   (enough rows/columns must exceed half of the histogram peak);
5. the four sides refined, corners from their intersections, back to 3D;
6. only openings inside the wall outline are kept (this drops the duplicates
   that protruding frames create on neighbouring faces).

What a product needs beyond the paper, and how it is done here:

* **Automatic parameters.**  The wall surface offset and its noise are measured
  per wall (robust mode + MAD of the point-to-face distances), the surface
  tolerance follows from the noise, the grid from the point spacing on the
  wall (it must exceed the largest gap between neighbouring points, or a
  solid wall looks porous).  Every value used is returned.
* **Asymmetric buffer.**  In front of the face (room side) the buffer is the
  paper's 20 cm: clutter standing against the wall (radiators, shelves) then
  counts as "wall" instead of leaving a hole-shaped shadow.  Behind the face
  it is only a few cm (``closed_leaf_depth``): a closed door leaf sits within a
  few cm of the wall plane and fills its doorway (closed doors are wall), while
  what the scanner sees *through* an opening (the next room, the outdoors, the
  far part of the reveals) does not fill it.
* **Holes versus occlusion shadows.**  Clutter (a cabinet, a partition) in front
  of a wall leaves an empty, often rectangular region on the wall image that
  reaches the floor like a door.  A real opening is pierced: the scanner sees
  *into* the wall there.  Right behind the wall surface (between
  ``surface_tol`` and ``reveal_depth``, a few cm, less than any wall is
  thick) a solid wall has no surface a scanner could measure; a hole has its
  reveals (jambs, sill, lintel: planes across the wall at its border, seen
  from any station inside the room, at least one of them) and frames.  A
  candidate is kept only if enough of its footprint (dilated by two pixels,
  so reveals that project onto its border count) holds such points.  Deeper
  points are no evidence: what is seen through an opening (the next room, the
  outdoors) projects orthogonally onto the wall far from the hole it was seen
  through (behind a cabinet's shadow, say); and a surface parallel to the wall
  inside its thickness that covers the footprint is the wall's own back face
  (seen from outside through another opening), so it is dropped too.
* **Precise sides.**  The pixel outline is only a starting value: each side is
  re-estimated on the ORIGINAL points.  Two estimates: (a) the edge of the
  wall surface (per bin along the side, the last surface point before the
  hole; median over bins; plus half the scan-column spacing, since a
  terrestrial scanner samples a vertical wall in vertical columns), good to
  half a point spacing; (b) the reveal planes across the wall next to it
  (jamb, sill, lintel; the mode of the points behind the surface that spread
  over the side's length and over depth), exact to the noise where the scan
  saw them.  A plane that touches or agrees with the surface edge wins; a
  plane well inside the hole is a frame set into it and is ignored.  Corners
  come out within a few millimetres at usual densities (the paper: about 3 cm).
  Manhattan openings in vertical walls have two vertical and two horizontal
  sides, so the "Hough" line fit of the paper reduces to one offset per side.
* **Coplanar faces.**  The reconstruction may split one wall plane into several
  face rectangles (ceiling steps); they are processed as one image whose
  outline is the union of the rectangles, so a door across a split is found
  once.

Doors reach the floor (the nearest floor :class:`~pcrecon.model.Level` or the
bottom of the face), windows do not.

Limits: an opening must keep a few centimetres (``max(3 px, 6 cm)``) from the
side and top outline of its wall (one that reaches it continues beyond the
face, or sits in a reflex corner whose perpendicular wall closes the image), so
a door jammed into a corner or a window up to the ceiling is not reported.
Sides are located to about half the point spacing where no reveal was seen;
at very coarse scans (spacing of several cm on the walls) corner errors grow
accordingly, and the seen-into-the-wall support of small openings may drop
under ``min_behind_support``.  Windows subdivided by mullions, glass that
returns points, and curtains are not handled (the paper's limits too).
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.model import Level, Opening, WallFace

#: Default parameters.  ``None`` means "chosen automatically from the data".
DEFAULTS: dict = {
    "buffer": 0.20,  # m, wall band in front of the face (room side), paper: 20 cm
    "closed_leaf_depth": 0.05,  # m, wall band behind the face: a closed leaf (recessed a few cm)
    "grid": None,  # m, wall image pixel; auto: from point spacing (paper 2-2.5 cm)
    "surface_tol": None,  # m, |distance| to the wall surface of "surface" points; auto: 4 sigma
    "min_width": 0.25,  # m, smallest opening side kept
    "min_height": 0.25,
    "min_door_width": 0.5,  # m
    "min_door_height": 1.5,  # m, a hole reaching the floor lower than this is not a door
    "door_floor_tol": None,  # m, bottom within this of a floor = door; auto: max(6 cm, 3 grid)
    "rectangularity": 0.75,  # fraction of rows and of columns above half the histogram peak
    "min_fill": 0.70,  # component area / bounding-box area
    "max_wall_thickness": 0.6,  # m, reveals (jambs, sills, lintels) are looked for this deep
    "reveal_depth": 0.08,  # m, seen-into-the-wall evidence is looked for this far behind the surface
    "min_behind_support": 0.2,  # fraction of the perimeter with points seen inside the wall (reveals)
    "sides": "auto",  # "auto": reveal planes and wall-surface edge; "surface": the edge only
    # a candidate without reveal support is kept when the stations' sight lines cross it
    # (seen_through; needs stations).  Off by default: on the held-out synth.wild seeds
    # 500-507 it found no missed opening and added two spurious ones (tuning seeds 0-11:
    # two more openings found, none spurious)
    "seen_through": False,
}


@dataclass(frozen=True)
class Candidate:
    """One empty region of a wall image and why it was kept or rejected (for reports)."""

    wall_id: int
    s: tuple  # (s0, s1) metres along the wall
    t: tuple  # (t0, t1) metres above the face origin
    kind: str | None
    accepted: bool
    reason: str
    support: float  # fraction of the perimeter with reveal points (see min_behind_support)


@dataclass(frozen=True)
class OpeningResult:
    """Openings plus what was used to find them.

    Attributes
    ----------
    openings : tuple of Opening
    parameters : dict
        The parameters used (automatic ones with their chosen values; per-wall
        values as ``{wall_id: value}``).
    candidates : tuple of Candidate
        Every examined empty region with its verdict.
    supports : tuple of float
        Seen-into-the-wall support of each opening: the fraction of its
        perimeter where points just behind the wall surface (reveals) were
        measured; ``min_behind_support`` is the threshold.
    """

    openings: tuple
    parameters: dict = field(default_factory=dict)
    candidates: tuple = ()
    supports: tuple = ()


def detect_openings(
    points: np.ndarray | None,
    wall_faces: tuple,
    levels: tuple = (),
    params: dict | None = None,
    *,
    columns: tuple | None = None,
    stations: np.ndarray | None = None,
) -> tuple:
    """Find doors and windows in the wall faces of an interior solid.

    Parameters
    ----------
    points : (n, 3) float64 or float32, metres, or None
        The scan (original points, or at least all points near the walls and
        the points seen through the openings), in the same frame as the faces.
        The whole scan can be passed: the points near each wall are selected
        here, in one chunked pass (no copy of the cloud is made).
    wall_faces : tuple of WallFace
        Vertical faces of the interior solid, normals into the room.
    levels : tuple of Level, optional
        Floors are used to decide what "reaches the floor" means.
    params : dict, optional
        Overrides of :data:`DEFAULTS`.
    columns : (x, y, z) tuple of 1-D arrays, optional (keyword only)
        The scan as three coordinate columns of equal length (float64 or
        float32; contiguous ones are read without any copy) instead of
        ``points``; pass ``points=None`` then.
    stations : (k, 3) float64, optional (keyword only)
        Scanner positions in the frame of the faces: a candidate whose reveals
        were not seen (a sparse scan, a jamb hidden by an open leaf) is still a
        hole when the scan saw *through* it (:func:`seen_through`).

    Returns
    -------
    tuple of Opening
        Sorted by wall id, then by position along the wall.
    """
    return detect_openings_detailed(points, wall_faces, levels, params, columns=columns,
                                    stations=stations).openings


def detect_openings_detailed(
    points: np.ndarray | None,
    wall_faces: tuple,
    levels: tuple = (),
    params: dict | None = None,
    *,
    columns: tuple | None = None,
    stations: np.ndarray | None = None,
) -> OpeningResult:
    """As :func:`detect_openings`, also returning parameters and candidates."""
    p = _check_params(params)
    cloud = _Cloud(points, columns)
    if p["seen_through"] and stations is not None and len(stations) and cloud.n:
        # (internal, not a parameter: the sample and stations of the seen-through test)
        p["_through"] = (_through_sample(cloud), np.asarray(stations, dtype=np.float64).reshape(-1, 3))
    faces = tuple(wall_faces)
    for f in faces:
        if not isinstance(f, WallFace):
            raise InvalidParameter(f"wall_faces must hold WallFace objects, got {type(f).__name__}")
    floors = sorted(float(lv.elevation) for lv in levels if isinstance(lv, Level) and lv.kind == "floor")

    used: dict = {k: v for k, v in p.items()
                  if k not in ("grid", "surface_tol", "door_floor_tol") and not k.startswith("_")}
    used.update(_empty_info())
    groups = [[faces[i] for i in g] for g in _coplanar_groups(faces)] if cloud.n else []
    results = _run(cloud, groups, floors, p)  # also rejects NaN/inf coordinates
    if cloud.n == 0 or not faces:
        return OpeningResult((), used, ())

    openings: list = []
    supports: list = []
    cands: list = []
    for found, cs, info in results:
        for k, v in info.items():
            used[k].update(v)
        for op, sup in found:
            openings.append(op)
            supports.append(sup)
        cands.extend(cs)

    # Duplicates across groups (protruding frames, faces meeting at a reveal):
    # keep the better-supported one of two openings with nearly the same corners.
    order = np.argsort(-np.asarray(supports, dtype=float), kind="stable")
    kept: list = []
    for i in order:
        ci = np.asarray(openings[i].corners).mean(axis=0)
        dup = False
        for j in kept:
            cj = np.asarray(openings[j].corners).mean(axis=0)
            if np.linalg.norm(ci - cj) < 0.15 and abs(openings[i].width - openings[j].width) < 0.15:
                dup = True
                break
        if not dup:
            kept.append(i)
    kept.sort(key=lambda i: (openings[i].wall_id, _along(openings[i])))
    cands.sort(key=lambda c: (c.wall_id, c.s[0], c.t[0]))
    return OpeningResult(
        tuple(openings[i] for i in kept), used, tuple(cands), tuple(float(supports[i]) for i in kept)
    )


# --------------------------------------------------------------------------- helpers


def _empty_info() -> dict:
    """The per-wall parameter tables of a result, empty (``{name: {wall_id: value}}``)."""
    return {"grid": {}, "surface_tol": {}, "surface_offset": {}, "noise_sigma": {}, "door_floor_tol": {}}


def _check_params(params: dict | None) -> dict:
    p = dict(DEFAULTS)
    if params:
        unknown = set(params) - set(DEFAULTS)
        if unknown:
            raise InvalidParameter(
                f"unknown opening parameter(s) {sorted(unknown)}; expected some of {sorted(DEFAULTS)}"
            )
        p.update({k: v for k, v in params.items()})
    for k in ("buffer", "closed_leaf_depth", "reveal_depth", "max_wall_thickness", "min_width", "min_height"):
        if not (isinstance(p[k], (int, float)) and p[k] > 0):
            raise InvalidParameter(f"opening parameter {k!r} must be a positive number of metres, got {p[k]!r}")
    for k in ("grid", "surface_tol", "door_floor_tol"):
        if p[k] is not None and not (isinstance(p[k], (int, float)) and p[k] > 0):
            raise InvalidParameter(f"opening parameter {k!r} must be positive (metres) or None for auto, got {p[k]!r}")
    if p["grid"] is not None and not (0.002 <= p["grid"] <= 0.5):
        raise InvalidParameter(f"opening grid must be between 0.002 and 0.5 m, got {p['grid']}")
    if p["sides"] not in ("auto", "surface"):
        raise InvalidParameter(f"opening parameter 'sides' must be 'auto' or 'surface', got {p['sides']!r}")
    if not isinstance(p["seen_through"], bool):
        raise InvalidParameter(f"opening parameter 'seen_through' must be True or False, got {p['seen_through']!r}")
    for k in ("rectangularity", "min_fill", "min_behind_support"):
        if not (0 <= p[k] <= 1):
            raise InvalidParameter(f"opening parameter {k!r} must be in [0, 1], got {p[k]!r}")
    return p


def _along(o: Opening) -> float:
    c = np.asarray(o.corners)
    return float(c[0, 0] * 1e3 + c[0, 1])


def _face_frame(face: WallFace) -> tuple:
    """Unit vectors (u along the wall, v up, n into the room) and the origin corner."""
    c = np.asarray(face.corners, dtype=np.float64)
    n = np.asarray(face.normal, dtype=np.float64).copy()
    n[2] = 0.0
    n /= np.linalg.norm(n)
    v = np.array([0.0, 0.0, 1.0])
    u = c[1] - c[0]
    u = u - n * (u @ n)
    u[2] = 0.0
    if np.linalg.norm(u) < 1e-9:
        u = np.cross(v, n)
    u /= np.linalg.norm(u)
    return u, v, n, c[0]


def _coplanar_groups(faces: tuple) -> list:
    """Indices of faces grouped by plane (same normal, same offset within 3 cm)."""
    groups: list = []
    keys: list = []
    for i, f in enumerate(faces):
        u, v, n, o = _face_frame(f)
        off = float(o @ n)
        for g, (gn, goff) in zip(groups, keys):
            if gn @ n > 0.9999 and abs(goff - off) < 0.03:
                g.append(i)
                break
        else:
            groups.append([i])
            keys.append((n, off))
    return groups


def _robust_surface(d: np.ndarray, buffer: float) -> tuple:
    """Offset of the wall surface from the face and its noise sigma (robust)."""
    dd = d[np.abs(d) < buffer]
    if len(dd) < 20:
        return 0.0, 0.003
    bins = np.arange(-buffer, buffer + 0.005, 0.005)
    h, e = np.histogram(dd, bins=bins)
    # smooth a little so that one noisy bin does not win
    hs = np.convolve(h, [1, 2, 1], mode="same")
    peak = 0.5 * (e[np.argmax(hs)] + e[np.argmax(hs) + 1])
    near = dd[np.abs(dd - peak) < 0.015]
    if len(near) < 10:
        return float(peak), 0.003
    d0 = float(np.median(near))
    near = dd[np.abs(dd - d0) < 0.02]
    sigma = float(1.4826 * np.median(np.abs(near - np.median(near))))
    return float(np.median(near)), max(sigma, 1e-4)


def _wall_spacing(s: np.ndarray, t: np.ndarray) -> float:
    """Point spacing in the sparse parts of a wall, metres.

    The density is counted on 10 cm cells (one pass, no sorting); the sparse
    parts are the 25th percentile of the occupied cells (partly covered cells
    at holes and shadows read as sparse, so not lower), whose spacing is
    ``1 / sqrt(density)``.
    """
    if len(s) < 50:
        return 0.0125
    c = 0.10
    i = np.floor((s - s.min()) / c).astype(np.int64)
    j = np.floor((t - t.min()) / c).astype(np.int64)
    counts = np.bincount(i * (int(j.max()) + 1) + j)
    counts = counts[counts > 0]
    rho = float(np.percentile(counts, 25)) / (c * c)
    return float(1.0 / np.sqrt(max(rho, 1.0)))


def _auto_grid(spacing: float) -> float:
    """Wall image pixel: twice the sparse point spacing, within 1.5 .. 5 cm (paper: 2 - 2.5 cm).

    The pixel must exceed the gaps between neighbouring points in the sparse
    parts of the wall, or a solid wall looks porous.
    """
    return float(np.clip(2.0 * spacing, 0.015, 0.05))




# --------------------------------------------------------------------------- point passes
#
# Speed (the stage sees whole scans: millions of points).  The cloud is read
# once, in chunks of _CHUNK points on a few threads (numpy's kernels release
# the GIL), so the temporaries stay in cache and no copy of the cloud is made.
# A chunk point is assigned to the wall groups whose neighbourhood it may fall
# in by one look-up in a small 2D table on the walls' common frame (a rotation
# about z that makes them axis-parallel), and only those candidates get the
# exact tests of the method.  A group keeps its points' wall coordinates
# (s, t, d) and a fine histogram of d; the later passes over its points (in the
# same chunks, threaded) split them into wall surface / band / behind-the-wall
# points, count the wall-spacing cells and count points per pixel for the wall
# image.  The sides of a candidate are refined on the original surface points
# within a few pixels of it, found through bounding boxes of blocks of points
# (scans are stored in scan order, so blocks are compact on the wall).

_CHUNK = 1 << 18  # cloud points per task (the later passes work on a group's part of a task)
_SUB = 1 << 16  # cloud points per sub-chunk (its temporaries stay in L2)
_BLOCK = 64  # points per bounding box of the local queries
_HBIN = 1e-4  # m, bin of the distance histogram (surface offset and noise)


def _workers() -> int:
    """Threads to use: the CPUs this process may run on (at most 8)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    return max(1, min(8, n))


class _Runner:
    """``map`` on a few threads (in order); serial for one worker or one item.

    The threads are the process's shared pool (:func:`pcrecon.parallel.executor`):
    no threads are started and joined per call.
    """

    def __init__(self, nw: int):
        from pcrecon.parallel import executor

        self._ex = executor(nw) if nw > 1 else None

    def map(self, fn, items) -> list:
        items = list(items)
        if self._ex is None or len(items) < 2:
            return [fn(it) for it in items]
        return list(self._ex.map(fn, items))

    def close(self) -> None:
        pass  # (the shared pool stays for the next pass)


class _Cloud:
    """The scan as three coordinate columns, read chunk by chunk as contiguous float64."""

    def __init__(self, points, columns):
        if columns is not None:
            if points is not None:
                raise InvalidParameter("detect_openings: pass points or columns=(x, y, z), not both")
            cols = [np.asarray(c) for c in columns]
            if len(cols) != 3 or any(c.ndim != 1 for c in cols) or len({len(c) for c in cols}) != 1:
                raise InvalidPointCloud("detect_openings expects columns=(x, y, z): three 1-D arrays of one length")
            self.cols = [c if c.dtype in (np.float64, np.float32) else np.asarray(c, dtype=np.float64) for c in cols]
            self.pts = None
            self.n = len(cols[0])
            return
        pts = np.asarray(points)
        if pts.dtype not in (np.float64, np.float32):
            pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InvalidPointCloud(f"detect_openings expects points of shape (n, 3), got {pts.shape}")
        self.pts = pts
        self.n = len(pts)

    def chunk(self, a: int, b: int) -> tuple:
        if self.pts is not None:
            out = np.empty((3, b - a))
            np.copyto(out, self.pts[a:b].T)  # de-interleave (and widen float32)
            return out[0], out[1], out[2]
        return tuple(c[a:b] if (c.dtype == np.float64 and c.strides[0] == 8)
                     else np.ascontiguousarray(c[a:b], dtype=np.float64) for c in self.cols)


def _exact_axis(w: np.ndarray):
    """k when ``w`` is exactly +-e_k (k = 0, 1): then a dot product with it is one difference."""
    for k in (0, 1):
        if abs(w[k]) == 1.0 and w[1 - k] == 0.0 and w[2] == 0.0:
            return k
    return None


class _Group:
    """One wall plane (its coplanar faces): frame, outline and the tests of its neighbourhood."""

    def __init__(self, faces: list, p: dict):
        self.faces = faces
        u, v, n, o = _face_frame(faces[0])
        self.u, self.v, self.n, self.o = u, v, n, o
        rects = []
        for f in faces:
            c = np.asarray(f.corners, dtype=np.float64) - o
            s_ = c @ u
            t_ = c @ v
            rects.append((float(s_.min()), float(s_.max()), float(t_.min()), float(t_.max()), f.id))
        self.rects = rects
        self.smin = min(r[0] for r in rects)
        self.smax = max(r[1] for r in rects)
        self.tmin = min(r[2] for r in rects)
        self.tmax = max(r[3] for r in rects)
        buffer = float(p["buffer"])
        depth = float(p["max_wall_thickness"])
        margin = 0.05
        # the room-side half space in front of / behind the plane, cut to the group's extent
        self.dlo, self.dhi = -depth - 0.1, buffer + 0.1
        self.slo, self.shi = self.smin - margin, self.smax + margin
        self.tlo, self.thi = self.tmin - margin, self.tmax + margin
        self.nax = _exact_axis(n)
        self.uax = _exact_axis(u)

    def select(self, X, Y, Z, idx, n_inside: int, zlo: float, zhi: float) -> tuple:
        """(s, t, d) of the chunk points ``idx`` in the neighbourhood: d = (p - o).n, ...

        The first ``n_inside`` points are known to pass the tests on d and s;
        ``zlo``, ``zhi``: the chunk's height range (the t test is skipped when
        it lies inside).
        """
        o, n, u = self.o, self.n, self.u
        t = Z[idx]
        t -= o[2]  # v = +z
        if self.nax is not None and self.uax is not None:
            C = (X, Y)
            d = C[self.nax][idx]
            d -= o[self.nax]
            if n[self.nax] < 0:
                np.negative(d, out=d)
            s = C[self.uax][idx]
            s -= o[self.uax]
            if u[self.uax] < 0:
                np.negative(s, out=s)
        else:
            dx = X[idx] - o[0]
            dy = Y[idx] - o[1]
            d = dx * n[0] + dy * n[1]
            s = dx * u[0]
            dy *= u[1]
            s += dy
        keep = None
        if not (zlo - o[2] > self.tlo and zhi - o[2] < self.thi):
            keep = (t > self.tlo) & (t < self.thi)
        if n_inside < len(idx):
            db, sb = d[n_inside:], s[n_inside:]
            kb = (db > self.dlo) & (db < self.dhi) & (sb > self.slo) & (sb < self.shi)
            if keep is None:
                keep = np.ones(len(idx), dtype=bool)
                keep[n_inside:] = kb
            else:
                keep[n_inside:] &= kb
        if keep is not None and not keep.all():
            k = np.flatnonzero(keep)
            s, t, d = s[k], t[k], d[k]
        return s, t, d

    def region_xy(self) -> np.ndarray:
        """The four xy corners of the selected neighbourhood (a rectangle in plan)."""
        o, n, u = self.o[:2], self.n[:2], self.u[:2]
        return np.array([o + s * u + d * n for s in (self.slo, self.shi) for d in (self.dlo, self.dhi)])


class _Table:
    """Which groups a point may belong to: one look-up on its cell of the walls' common frame.

    The frame is z-rotated so that the walls are axis-parallel; each group's
    neighbourhood is then a rectangle (for a wall off the frame: its bounding
    rectangle), and a cell holds the *combination* of groups whose rectangles
    it touches, and for each whether the cell lies inside the rectangle (its
    points need only the height test) or on its border (all exact tests).
    Conservative: every point of a neighbourhood gets its group.
    """

    def __init__(self, groups: list):
        n0 = groups[0].n
        ang = float(np.arctan2(n0[1], n0[0]))
        ang = (ang + np.pi / 4) % (np.pi / 2) - np.pi / 4
        self.rot = abs(ang) > 1e-12
        self.c, self.s = (float(np.cos(ang)), float(np.sin(ang))) if self.rot else (1.0, 0.0)
        boxes, inner = [], []
        for G in groups:
            xy = G.region_xy()
            a = self.c * xy[:, 0] + self.s * xy[:, 1]
            b = self.c * xy[:, 1] - self.s * xy[:, 0]
            eps = 1e-6 + 1e-9 * float(np.abs(xy).max())
            boxes.append((a.min() - eps, a.max() + eps, b.min() - eps, b.max() + eps))
            # a wall on the frame: its rectangle is exact, cells well inside need no test
            na_ = self.c * G.n[0] + self.s * G.n[1]
            nb_ = self.c * G.n[1] - self.s * G.n[0]
            on = min(abs(na_), abs(nb_)) <= 1e-12
            inner.append((a.min() + eps, a.max() - eps, b.min() + eps, b.max() - eps) if on else None)
        boxes = np.asarray(boxes)
        alo, ahi = boxes[:, 0].min(), boxes[:, 1].max()
        blo, bhi = boxes[:, 2].min(), boxes[:, 3].max()
        h = max(0.01, np.sqrt((ahi - alo) * (bhi - blo) / float(1 << 20)), (ahi - alo) / 30000.0,
                (bhi - blo) / 30000.0)
        self.inv = 1.0 / h
        # one empty cell below and above the range (clipped points land there)
        self.a0, self.b0 = alo - h, blo - h
        self.na = int(np.floor((ahi - self.a0) * self.inv)) + 2
        self.nb = int(np.floor((bhi - self.b0) * self.inv)) + 2

        def classes(ax, x0, nc):
            # per cell and group: 0 outside, 1 border, 2 inside
            m = np.zeros((nc, len(groups)), dtype=np.int8)
            for gi in range(len(groups)):
                lo, hi = boxes[gi, 2 * ax], boxes[gi, 2 * ax + 1]
                i0 = max(int(np.floor((lo - x0) * self.inv)), 0)
                i1 = min(int(np.floor((hi - x0) * self.inv)), nc - 1)
                m[i0 : i1 + 1, gi] = 1
                if inner[gi] is not None:
                    j0 = max(int(np.ceil((inner[gi][2 * ax] - x0) * self.inv)), 0)
                    j1 = min(int(np.floor((inner[gi][2 * ax + 1] - x0) * self.inv)) - 1, nc - 1)
                    if j1 >= j0:
                        m[j0 : j1 + 1, gi] = 2
            return np.unique(m, axis=0, return_inverse=True)

        ua, ca = classes(0, self.a0, self.na)
        ub, cb = classes(1, self.b0, self.nb)
        pairs = np.minimum(ua[:, None, :], ub[None, :, :]).reshape(-1, len(groups))
        combos, pc = np.unique(pairs, axis=0, return_inverse=True)
        # combo 0 = no group (sorted first; the padding cells make it present)
        assert not combos[0].any() and combos[1:].any(axis=1).all()
        self.ncombo = len(combos)
        dt = np.uint8 if self.ncombo <= 256 else (np.uint16 if self.ncombo <= 65536 else np.int32)
        pc = pc.reshape(len(ua), len(ub)).astype(dt)
        self.table = pc[ca.reshape(-1)[:, None], cb.reshape(-1)[None, :]].reshape(-1)
        self.status = np.ascontiguousarray(combos.T.astype(np.int8))  # (group, combo) -> 0 / 1 / 2
        # per group: combos where its cells are inside, combos where they are on the border
        self.combos_of = [(np.flatnonzero(combos[:, gi] == 2).tolist(), np.flatnonzero(combos[:, gi] == 1).tolist())
                          for gi in range(len(groups))]

    def _cells(self, A, x0, nc, q, out):
        """Cell index along one axis into ``out`` (scratch ``q``); None for NaN/inf."""
        np.subtract(A, x0, out=q)
        q *= self.inv
        lo, hi = q.min(), q.max()
        if not (np.isfinite(lo) and np.isfinite(hi)) and not np.isfinite(A).all():
            return None
        if lo < 0:
            np.maximum(q, 0, out=q)
        if hi > nc - 1:
            np.minimum(q, nc - 1, out=q)
        np.copyto(out, q, casting="unsafe")  # truncation: floor of non-negative values
        return out

    def codes(self, X, Y):
        """Combination code of every point, or None when a coordinate is NaN/inf."""
        m = len(X)
        sc = _scratch(m)
        if self.rot:
            A = np.multiply(X, self.c, out=sc["a"][:m])
            A += np.multiply(Y, self.s, out=sc["q"][:m])
            B = np.multiply(Y, self.c, out=sc["b"][:m])
            B -= np.multiply(X, self.s, out=sc["q"][:m])
        else:
            A, B = X, Y
        ia = self._cells(A, self.a0, self.na, sc["q"][:m], sc["ia"][:m])
        ib = self._cells(B, self.b0, self.nb, sc["q"][:m], sc["ib"][:m]) if ia is not None else None
        if ib is None:
            return None
        ia *= self.nb
        ia += ib
        return self.table[ia]


_SCRATCH = threading.local()


def _scratch(m: int) -> dict:
    """Per-thread work arrays of at least m elements (reused: no page faults per chunk)."""
    sc = getattr(_SCRATCH, "arrays", None)
    if sc is None or len(sc["q"]) < m:
        sc = {"q": np.empty(m), "a": np.empty(m), "b": np.empty(m),
              "ia": np.empty(m, dtype=np.intp), "ib": np.empty(m, dtype=np.intp)}
        _SCRATCH.arrays = sc
    return sc


class _HistSpec:
    """Fine histogram of the distances d to the face over the whole selected range.

    The selected points have -max_wall_thickness - 0.1 < d < buffer + 0.1, so with
    two spare bins at each end no point falls outside (no clipping); a bin edge
    lies exactly at -buffer.
    """

    def __init__(self, buffer: float, depth: float):
        self.buffer = buffer
        self.w = _HBIN
        self.k_lo = int(np.ceil((depth + 0.1 - buffer) / self.w)) + 2  # bins below -buffer
        self.e0 = -buffer - self.k_lo * self.w
        self.nh = self.k_lo + int(np.ceil((2 * buffer + 0.1) / self.w)) + 2

    def counts(self, d):
        q = d - self.e0
        q *= 1.0 / self.w
        return np.bincount(q.astype(np.intp), minlength=self.nh)

    def surface(self, h) -> tuple:
        """:func:`_robust_surface` from the histogram (medians to a fraction of a bin)."""
        buffer, w = self.buffer, self.w
        k0 = self.k_lo
        k1 = k0 + int(round(2 * buffer / w))
        hin = h[k0:k1].astype(np.float64)
        if hin.sum() < 20:
            return 0.0, 0.003
        bins = np.arange(-buffer, buffer + 0.005, 0.005)
        nbc = len(bins) - 1
        f = int(round(0.005 / w))
        m = min(nbc, len(hin) // f)
        hc = np.zeros(nbc)
        hc[:m] = hin[: m * f].reshape(m, f).sum(axis=1)
        if m < nbc:
            hc[m] = hin[m * f :].sum()
        hs = np.convolve(hc, [1, 2, 1], mode="same")
        peak = 0.5 * (bins[np.argmax(hs)] + bins[np.argmax(hs) + 1])
        edges = -buffer + np.arange(len(hin) + 1) * w
        cum = np.concatenate([[0.0], np.cumsum(hin)])

        def median(lo, hi):
            clo, chi = np.interp([lo, hi], edges, cum)
            return float(np.interp(0.5 * (clo + chi), cum, edges)), chi - clo

        d0, nn = median(max(peak - 0.015, -buffer), min(peak + 0.015, buffer))
        if nn < 10:
            return float(peak), 0.003
        lo2, hi2 = max(d0 - 0.02, -buffer), min(d0 + 0.02, buffer)
        med, n2 = median(lo2, hi2)
        r = np.arange(0.0, 0.04 + w, 0.25 * w)
        G = np.interp(np.minimum(med + r, hi2), edges, cum) - np.interp(np.maximum(med - r, lo2), edges, cum)
        sigma = 1.4826 * float(np.interp(0.5 * n2, G, r))
        return med, max(sigma, 1e-4)


class _Blocks:
    """Points kept in parts (columns s, t, ...), found by box queries.

    Bounding boxes of runs of _BLOCK consecutive points: a scan is stored in
    scan order, so a block is a short piece of a scan line, compact on the wall.
    """

    def __init__(self, parts: list):
        self.parts = [q for q in parts if len(q[0])]
        self.ncol = len(parts[0]) if parts else 2
        boxes, refs, starts, ends = [], [], [], []
        for ci, q in enumerate(self.parts):
            s, t = q[0], q[1]
            st = np.arange(0, len(s), _BLOCK)
            boxes.append(np.stack([np.minimum.reduceat(s, st), np.maximum.reduceat(s, st),
                                   np.minimum.reduceat(t, st), np.maximum.reduceat(t, st)]))
            refs.append(np.full(len(st), ci))
            starts.append(st)
            ends.append(np.minimum(st + _BLOCK, len(s)))
        cat = lambda x, shape: np.concatenate(x, axis=-1) if x else np.zeros(shape)  # noqa: E731
        self.box = cat(boxes, (4, 0))
        self.ref = cat(refs, (0,)).astype(np.intp)
        self.start = cat(starts, (0,)).astype(np.intp)
        self.end = cat(ends, (0,)).astype(np.intp)

    def query(self, s0: float, s1: float, t0: float, t1: float) -> tuple:
        """The columns of the points with s0 <= s <= s1 and t0 <= t <= t1."""
        b = self.box
        hit = np.flatnonzero((b[1] >= s0) & (b[0] <= s1) & (b[3] >= t0) & (b[2] <= t1))
        if len(hit) == 0:
            return tuple(np.zeros(0) for _ in range(self.ncol))
        ref = self.ref[hit]
        cut = np.flatnonzero(np.diff(ref)) + 1
        cols: list = [[] for _ in range(self.ncol)]
        for hs in np.split(hit, cut):
            q = self.parts[self.ref[hs[0]]]
            idx = _ranges(self.start[hs], self.end[hs])
            for k in range(self.ncol):
                cols[k].append(q[k][idx])
        out = [np.concatenate(c) if len(c) > 1 else c[0] for c in cols]
        m = (out[0] >= s0) & (out[0] <= s1) & (out[1] >= t0) & (out[1] <= t1)
        return tuple(c[m] for c in out)


class _Parts:
    """A group's points after the split at the measured surface, part by part."""

    def __init__(self, pieces: list):
        self.S = [q[0] for q in pieces]  # surface points (s, t)
        self.T = [q[1] for q in pieces]
        self.SB = [q[2] for q in pieces]  # which surface points are in the band (None: all)
        self.BS = [q[3] for q in pieces]  # band points off the surface
        self.BT = [q[4] for q in pieces]
        self.deep = _Blocks([q[5] for q in pieces])  # behind the surface: (s, t, dr)
        cat = lambda k: np.concatenate([q[6][k] for q in pieces]) if pieces else np.zeros(0)  # noqa: E731
        self.HS, self.HT, self.HR = cat(0), cat(1), cat(2)  # just behind it (seen-into-the-wall)
        self.surf = _Blocks([(q[0], q[1]) for q in pieces])
        self.nS = sum(len(x) for x in self.S)
        ne = [len(x) > 0 for x in self.S]
        self.smin = min((x.min() for x, e in zip(self.S, ne) if e), default=0.0)
        self.smax = max((x.max() for x, e in zip(self.S, ne) if e), default=0.0)
        self.tmin = min((x.min() for x, e in zip(self.T, ne) if e), default=0.0)
        self.tmax = max((x.max() for x, e in zip(self.T, ne) if e), default=0.0)

    def strip(self, s0: float, s1: float, t0: float, t1: float, tol: float, thick: float) -> tuple:
        """Surface points (s, t) and reveal points (s, t, depth) of a box."""
        S, T = self.surf.query(s0, s1, t0, t1)
        RS, RT, DR = self.deep.query(s0, s1, t0, t1)
        r = (DR < -tol) & (DR > -thick)
        return S, T, RS[r], RT[r], -DR[r]


def _split(s, t, d, d0, tol, back, buffer, deep, hlo, hhi):
    """Surface / band / behind-the-surface points of one part of a group."""
    dr = d - d0
    surf = np.abs(dr) <= tol
    k = np.flatnonzero(surf)
    S, T = s[k], t[k]
    band = (dr > -back) & (dr < buffer)
    sb = None if (tol < back and tol < buffer) else band[k]
    band &= ~surf
    k = np.flatnonzero(band)
    BS, BT = s[k], t[k]
    k = np.flatnonzero((dr < -tol) & (dr > -deep))
    DS, DT, DR = s[k], t[k], dr[k]
    # seen-into-the-wall points (hlo < dr < hhi), a subset of the deep ones
    k = np.flatnonzero((DR < hhi) & (DR > hlo))
    return S, T, sb, BS, BT, (DS, DT, DR), (DS[k], DT[k], DR[k])


def _ranges(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(a, b)`` for the ranges (a, b), in order."""
    ln = ends - starts
    total = int(ln.sum())
    if len(ln) == 1:
        return np.arange(starts[0], ends[0])
    off = np.cumsum(ln) - ln  # first output position of each range
    out = np.ones(total, dtype=np.intp)
    nz = ln > 0
    st, of = starts[nz], off[nz]
    if len(st) == 0:
        return out[:0]
    out[0] = st[0]
    # at the first position of range k: jump from the end of range k-1 to its start
    out[of[1:]] = st[1:] - (st[:-1] + ln[nz][:-1] - 1)
    return np.cumsum(out, out=out)


def _halves(gi: int, items: list) -> list:
    """Jobs ``(gi, items)`` for two threads: the items in two halves (one job when few)."""
    if len(items) < 4:
        return [(gi, items)] if items else []
    h = len(items) // 2
    return [(gi, items[:h]), (gi, items[h:])]


def _run(cloud: _Cloud, group_faces: list, floors: list, p: dict) -> list:
    """``[(found, candidates, info)]`` per group; rejects NaN/inf coordinates."""
    groups = [_Group(gf, p) for gf in group_faces]
    # A wall plane lower or narrower than the smallest opening (a stair riser,
    # a short return) cannot hold one inside its outline: its points are not
    # even selected (on a stairway scan most wall planes are risers).
    fits = [G.smax - G.smin >= p["min_width"] and G.tmax - G.tmin >= p["min_height"] for G in groups]
    runner = _Runner(_workers())
    try:
        found = iter(_run_groups(cloud, [G for G, ok in zip(groups, fits) if ok], floors, p, runner))
    finally:
        runner.close()
    return [next(found) if ok else ([], [], _empty_info()) for ok in fits]


def _run_groups(cloud, groups, floors, p, runner) -> list:
    table = _Table(groups) if groups else None
    spec = _HistSpec(float(p["buffer"]), float(p["max_wall_thickness"]))

    def gather(span):
        # one task: _CHUNK points in sub-chunks of _SUB (their temporaries stay in L2);
        # per group, the selected points of the task are kept as one part
        acc: list = [[] for _ in groups]
        for a in range(span[0], span[1], _SUB):
            X, Y, Z = cloud.chunk(a, min(a + _SUB, span[1]))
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
            # runs of equal code (scans are stored in scan order: long runs), and
            # per group the runs whose cells are inside / on the border of its rectangle
            chg = np.flatnonzero(code[1:] != code[:-1])
            rs = np.empty(len(chg) + 1, dtype=np.intp)
            rs[0] = 0
            np.add(chg, 1, out=rs[1:])
            re_ = np.empty_like(rs)
            re_[:-1] = rs[1:]
            re_[-1] = len(code)
            status = table.status[:, code[rs]]  # (groups, runs): 0 outside, 1 border, 2 inside
            for gi, G in enumerate(groups):
                col = status[gi]
                if not col.any():
                    continue
                ri = np.flatnonzero(col == 2)
                rb = np.flatnonzero(col == 1)
                idx = _ranges(np.concatenate([rs[ri], rs[rb]]), np.concatenate([re_[ri], re_[rb]]))
                n_in = int((re_[ri] - rs[ri]).sum())
                std = G.select(X, Y, Z, idx, n_in, zlo, zhi)
                if len(std[0]):
                    acc[gi].append(std)
        out = []
        for parts in acc:
            if not parts:
                out.append(None)
                continue
            s, t, d = (parts[0][k] if len(parts) == 1 else np.concatenate([q[k] for q in parts]) for k in range(3))
            out.append((s, t, d, spec.counts(d)))
        return out

    spans = [(a, min(cloud.n, a + _CHUNK)) for a in range(0, cloud.n, _CHUNK)]
    res = runner.map(gather, spans)
    if any(r is None for r in res):
        raise InvalidPointCloud("detect_openings got NaN/inf coordinates; drop them before calling")
    if not groups:
        return []

    buffer = float(p["buffer"])
    back = float(p["closed_leaf_depth"])
    thick = float(p["max_wall_thickness"])
    rdepth = float(p["reveal_depth"])
    out: list = [None] * len(groups)
    state: dict = {}
    for gi, G in enumerate(groups):
        chunks = [r[gi] for r in res if r[gi] is not None]
        if sum(len(c[0]) for c in chunks) < 100:
            out[gi] = ([], [], _empty_info())
            continue
        h = chunks[0][3].copy()
        for c in chunks[1:]:
            h += c[3]
        d0, sigma = spec.surface(h)
        tol = float(p["surface_tol"]) if p["surface_tol"] is not None else float(np.clip(4.0 * sigma, 0.01, 0.04))
        state[gi] = {"chunks": chunks, "d0": d0, "sigma": sigma, "tol": tol}
    del res

    # split at the measured surface
    jobs = [(gi, c) for gi in state for c in state[gi]["chunks"]]
    split = runner.map(lambda j: _split(*j[1][:3], state[j[0]]["d0"], state[j[0]]["tol"], back, buffer,
                                        max(thick, rdepth), -rdepth, -max(state[j[0]]["tol"], 0.01) * 1.5), jobs)
    for gi in state:
        state[gi]["parts"] = _Parts([q for (g_, _), q in zip(jobs, split) if g_ == gi])
        del state[gi]["chunks"]
    del jobs, split

    # wall spacing (sparse parts, 10 cm cells) -> grid
    c10 = 0.10
    cjobs = []
    for gi, st in state.items():
        P = st["parts"]
        if P.nS >= 50:
            st["cells"] = (int(np.floor((P.smax - P.smin) / c10)) + 1, int(np.floor((P.tmax - P.tmin) / c10)) + 1)
            cjobs += _halves(gi, [ci for ci in range(len(P.S)) if len(P.S[ci])])

    def cells(j):
        P = state[j[0]]["parts"]
        ni, nj = state[j[0]]["cells"]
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

    ccounts = runner.map(cells, cjobs)
    for gi, st in state.items():
        if "cells" in st:
            counts = sum(c for (g_, _), c in zip(cjobs, ccounts) if g_ == gi)
            counts = counts[counts > 0]
            rho = float(np.percentile(counts, 25)) / (c10 * c10)
            st["spacing"] = float(1.0 / np.sqrt(max(rho, 1.0)))
        else:
            st["spacing"] = 0.0125
        G = groups[gi]
        g = float(p["grid"]) if p["grid"] is not None else _auto_grid(st["spacing"])
        W = int(np.ceil((G.smax - G.smin) / g)) + 1
        H = int(np.ceil((G.tmax - G.tmin) / g)) + 1
        if W * H > 50_000_000:
            raise InvalidParameter(f"opening grid {g} m gives a {W}x{H} wall image; use a larger grid")
        pad = int(np.ceil(0.05 / g)) + 2
        st.update(g=g, W=W, H=H, pad=pad)
    del cjobs, ccounts

    # the wall image: pixels holding a point of the band
    pjobs = [j for gi in state for j in _halves(gi, list(range(len(state[gi]["parts"].S))))]

    def pixels(j):
        st = state[j[0]]
        G, P, g, pad = groups[j[0]], st["parts"], st["g"], st["pad"]
        wp, hp = st["W"] + 2 * pad, st["H"] + 2 * pad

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

    pocc = runner.map(pixels, pjobs)
    for gi, st in state.items():
        pad, W, H = st["pad"], st["W"], st["H"]
        occ = None
        for (g_, _), oj in zip(pjobs, pocc):
            if g_ == gi:
                occ = oj if occ is None else np.maximum(occ, oj, out=occ)
        st["occ"] = np.ascontiguousarray(occ.reshape(H + 2 * pad, W + 2 * pad)[pad : pad + H, pad : pad + W])
    del pjobs, pocc

    done = runner.map(lambda gi: _finish_group(groups[gi], state[gi], floors, p), list(state))
    for gi, r in zip(state, done):
        out[gi] = r
    return out


def _detect_in_group(pts: np.ndarray, faces: list, floors: list, p: dict) -> tuple:
    """Openings of one group of coplanar faces from an (n, 3) cloud: ``(found, candidates, info)``."""
    return _run(_Cloud(pts, None), [list(faces)], floors, p)[0]


def _finish_group(G: _Group, st: dict, floors: list, p: dict) -> tuple:
    """Wall image -> components -> tests -> refined sides, for one group."""
    import cv2

    u, v, o = G.u, G.v, G.o
    rects = G.rects
    smin, tmin = G.smin, G.tmin
    ids = [r[4] for r in rects]
    P = st["parts"]
    d0, sigma, tol, g, W, H = st["d0"], st["sigma"], st["tol"], st["g"], st["W"], st["H"]
    spacing = st["spacing"]
    buffer = float(p["buffer"])  # noqa: F841
    info = _empty_info()
    # perimeter segments for the seen-into-the-wall support: long enough to hold
    # a point of a reveal at the measured spacing
    seg_px = max(3, int(np.ceil(max(0.10, 2.5 * spacing) / g)))
    door_tol = float(p["door_floor_tol"]) if p["door_floor_tol"] is not None else max(0.06, 3.0 * g)
    for i in ids:
        info["grid"][i] = g
        info["surface_tol"][i] = tol
        info["surface_offset"][i] = d0
        info["noise_sigma"][i] = sigma
        info["door_floor_tol"][i] = door_tol

    def pix(ss, tt):
        c = np.floor((ss - smin) / g).astype(np.int64)
        r = np.floor((tt - tmin) / g).astype(np.int64)
        return r, c

    # outline mask: union of the face rectangles (pixel centres inside)
    cc = smin + (np.arange(W) + 0.5) * g
    rr = tmin + (np.arange(H) + 0.5) * g
    inside = np.zeros((H, W), dtype=bool)
    for (s0, s1, t0, t1, _) in rects:
        inside[np.ix_((rr > t0) & (rr < t1), (cc > s0) & (cc < s1))] = True

    # closing fills gaps of one pixel between points but keeps holes' straight sides
    occ = cv2.morphologyEx(st["occ"], cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    inv = (inside & (occ == 0)).astype(np.uint8)

    # seen-into-the-wall points: just behind the wall surface
    br, bc = pix(P.HS, P.HT)
    okb = (br >= 0) & (br < H) & (bc >= 0) & (bc < W)
    br, bc, bd = br[okb], bc[okb], P.HR[okb]
    thick = float(p["max_wall_thickness"])
    # reveal candidates: the jambs, sill and lintel of a hole cut through a thick wall
    # are planes across the wall (behind the surface, -thick < dr < -tol); their points
    # fix a side exactly, whatever the density
    how = p["sides"]

    # outside pixels that are allowed to touch an opening: below the outline (doors)
    col_has = inside.any(axis=0)
    col_bottom = np.where(col_has, inside.argmax(axis=0), H)
    rows = np.arange(H)[:, None]
    forbidden = (~inside) & (rows >= col_bottom[None, :])
    # pixels outside the image count as forbidden on the sides/top, allowed below
    # a hole must keep a margin from the side and top outline: a component that
    # reaches it continues beyond the face (a gap of the model, a reflex corner
    # whose perpendicular wall closes the image), so it is not this wall's opening
    mrg = max(3, int(np.ceil(0.06 / g)))
    pad_forbidden = np.pad(forbidden, mrg, constant_values=True)
    pad_forbidden[:mrg, :] = False  # below the image

    nlab, lab, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
    min_w = float(p["min_width"])
    min_h = float(p["min_height"])
    min_px = (min_w * min_h) / (g * g) * 0.5
    found: list = []
    cands: list = []
    kernel = np.ones((2 * mrg + 1, 2 * mrg + 1), np.uint8)
    for k in range(1, nlab):
        x0, y0, w, h, area = (int(v_) for v_ in stats[k])
        if area < min_px or w * g < 0.6 * min_w or h * g < 0.6 * min_h:
            continue  # small: noise, gaps, pictures' shadows (not reported)
        s_c = (smin + x0 * g, smin + (x0 + w) * g)
        t_c = (tmin + y0 * g, tmin + (y0 + h) * g)
        wall_id = _owner(rects, 0.5 * sum(s_c), 0.5 * sum(t_c))

        def reject(reason, sup=0.0, kind=None):
            cands.append(Candidate(wall_id, s_c, t_c, kind, False, reason, float(sup)))

        sub = (lab[y0 : y0 + h, x0 : x0 + w] == k)
        # inside the wall outline: the component may not touch outside pixels (but below)
        ys, xs = slice(y0, y0 + h + 2 * mrg), slice(x0, x0 + w + 2 * mrg)
        subp = np.pad(sub, mrg).astype(np.uint8)
        dil = cv2.dilate(subp, kernel).astype(bool)
        if (dil & pad_forbidden[ys, xs]).any():
            reject("touches the wall outline (not enclosed by this wall)")
            continue
        # rectangularity (paper Fig. 11): rows and columns above half the peak
        rowh = sub.sum(axis=1)
        colh = sub.sum(axis=0)
        frac_r = float(np.mean(rowh > 0.5 * rowh.max()))
        frac_c = float(np.mean(colh > 0.5 * colh.max()))
        fill = area / float(w * h)
        if min(frac_r, frac_c) < p["rectangularity"] or fill < p["min_fill"]:
            # An occlusion shadow (an open door leaf, furniture) merged with a hole
            # makes the region irregular; the hole is where its reveals are: the
            # box of the points just behind the surface, if that box is empty.
            core = _reveal_core(br, bc, bd, (x0, x0 + w, y0, y0 + h), float(p["reveal_depth"]),
                                0.6 * min_w / g, 0.6 * min_h / g)
            if core is None or inv[core[2]:core[3], core[0]:core[1]].mean() < MERGED_HOLE_EMPTY:
                reject(f"not rectangular (rows {frac_r:.2f}, columns {frac_c:.2f}, fill {fill:.2f})")
                continue
            X0, X1, Y0, Y1 = core
        else:
            # core rectangle: columns, then rows within them, above half the peak
            cols = np.flatnonzero(colh > 0.5 * colh.max())
            ca, cb = int(cols.min()), int(cols.max()) + 1
            rowh2 = sub[:, ca:cb].sum(axis=1)
            rws = np.flatnonzero(rowh2 > 0.5 * (cb - ca))
            if len(rws) == 0:
                reject("empty core rectangle")
                continue
            ra, rb = int(rws.min()), int(rws.max()) + 1
            X0, X1, Y0, Y1 = x0 + ca, x0 + cb, y0 + ra, y0 + rb
        # seen-through support in the footprint dilated by two pixels
        fy0, fy1 = max(Y0 - 2, 0), min(Y1 + 2, H)
        fx0, fx1 = max(X0 - 2, 0), min(X1 + 2, W)
        support = _support(br, bc, bd, fy0, fy1, fx0, fx1, (X0, X1, Y0, Y1), thick, seg_px)
        s0c, s1c = smin + X0 * g, smin + X1 * g
        t0c, t1c = tmin + Y0 * g, tmin + Y1 * g
        # refine the sides on the original surface points
        # each side is refined on the original points of a strip around it (every
        # selection of the refinement lies within 4 pixels across and inside the side's
        # extent along it)
        def across_s(a_c):
            return P.strip(a_c - 4.5 * g, a_c + 4.5 * g, t0c - g, t1c + g, tol, thick)

        def across_t(a_c, b0, b1):
            S_, T_, RS_, RT_, RD_ = P.strip(b0 - g, b1 + g, a_c - 4.5 * g, a_c + 4.5 * g, tol, thick)
            return T_, S_, RT_, RS_, RD_

        a_, b_, ra, rb, rd = across_s(s0c)
        s0 = _side(a_, b_, ra, rb, s0c, t0c, t1c, g, sigma, -1, how, columns=True, rd=rd)
        a_, b_, ra, rb, rd = across_s(s1c)
        s1 = _side(a_, b_, ra, rb, s1c, t0c, t1c, g, sigma, +1, how, columns=True, rd=rd)
        a_, b_, ra, rb, rd = across_t(t1c, s0, s1)
        t1 = _side(a_, b_, ra, rb, t1c, s0, s1, g, sigma, +1, how, rd=rd)
        floor_t = _floor_below(floors, o[2], t0c, rects, 0.5 * (s0 + s1), door_tol)
        if floor_t is not None:
            kind = "door"
            t0 = floor_t
        else:
            kind = "window"
            a_, b_, ra, rb, rd = across_t(t0c, s0, s1)
            t0 = _side(a_, b_, ra, rb, t0c, s0, s1, g, sigma, -1, how, rd=rd)
        width, height = s1 - s0, t1 - t0
        if support < p["min_behind_support"]:
            through, (c0, c1) = (seen_through(*p["_through"], o, u, v, G.n, (s0, s1, t0, t1), thick, extent=True)
                                 if "_through" in p else (0.0, (s0, s1)))
            if through < SEEN_THROUGH_MIN_COVER:
                reject(f"occlusion shadow: nothing seen through it (support {support:.3f}, "
                       f"seen through {through:.2f})", support, kind)
                continue
            # a hole merged with an occlusion shadow (an open leaf beside a door):
            # the sight lines end at the hole's jambs; a side of the region beyond
            # them is the shadow's, not the hole's
            if c0 > s0 + SEEN_THROUGH_TRIM:
                s0 = c0
            if c1 < s1 - SEEN_THROUGH_TRIM:
                s1 = c1
        if kind == "door" and (width < p["min_door_width"] or height < p["min_door_height"]):
            reject(f"reaches the floor but {width:.2f} x {height:.2f} m is no door", support, kind)
            continue
        if width < min_w or height < min_h:
            reject(f"too small ({width:.2f} x {height:.2f} m)", support, kind)
            continue
        wall_id = _owner(rects, 0.5 * (s0 + s1), 0.5 * (t0 + t1))
        st = np.array([[s0, t0], [s1, t0], [s1, t1], [s0, t1]])
        corners = o[None, :] + st[:, :1] * u[None, :] + st[:, 1:] * v[None, :]
        found.append((Opening(kind=kind, wall_id=wall_id, corners=corners), support))
        cands.append(Candidate(wall_id, (s0, s1), (t0, t1), kind, True, "opening", support))
    return found, cands, info


#: seen-through test (name: value, reason):
#: largest sample of the scan whose sight lines are followed (what lies behind an
#: opening is metres of ground and facades: a sample shows it)
SEEN_THROUGH_SAMPLE = 600_000
#: margin kept off a candidate's sides (its reveals and frame lie there)
SEEN_THROUGH_INSET = 0.10
#: cell of the crossing-point coverage (as the support of the outline's faces)
SEEN_THROUGH_CELL = 0.10
#: a candidate is seen through when the sight lines of points behind the wall cross
#: this share of its cells: behind an occlusion shadow the wall is solid and no sight
#: line crosses it (the occluder stops them); through a hole they fill it, less the
#: wedge an open leaf hides
SEEN_THROUGH_MIN_COVER = 0.3
#: fewest crossings that locate a seen-through hole's sides
SEEN_THROUGH_MIN_POINTS = 30
#: a side of a seen-through candidate this far outside the crossings' span is an
#: occlusion shadow's (the region merged with it), and moves to the span
SEEN_THROUGH_TRIM = 0.05


def _through_sample(cloud) -> tuple:
    # every k-th point as float64 columns (scan order: an even spread)
    k = max(1, int(np.ceil(cloud.n / SEEN_THROUGH_SAMPLE)))
    if cloud.pts is not None:
        return tuple(np.ascontiguousarray(cloud.pts[::k, j], dtype=np.float64) for j in range(3))
    return tuple(np.ascontiguousarray(c[::k], dtype=np.float64) for c in cloud.cols)


def seen_through(sample: tuple, stations: np.ndarray, o: np.ndarray, u: np.ndarray, v: np.ndarray,
                 n: np.ndarray, rect: tuple, depth: float, extent: bool = False):
    """Share of a wall rectangle that sight lines to points behind the wall cross.

    A point more than ``depth`` behind the wall plane (``(p - o) . n < -depth``, ``n``
    into the room) was seen through a hole in it; the sight line from a station
    (in front of the wall) to it crosses the plane at one point.  Returns the share
    of the ``SEEN_THROUGH_CELL`` cells of ``rect`` = (s0, s1, t0, t1) (along ``u``,
    ``v`` from ``o``, inset by ``SEEN_THROUGH_INSET``) that hold a crossing, over
    the stations (each point's line from its nearest station).
    With ``extent``, returns ``(share, (a, b))``: also the span
    along ``u`` of the crossings within the rectangle's height (not inset along
    ``u``; ``rect``'s own span when there are fewer than ``SEEN_THROUGH_MIN_POINTS``).
    """
    r0, r1 = rect[0], rect[1]
    s0, s1, t0, t1 = rect
    s0, s1, t0, t1 = s0 + SEEN_THROUGH_INSET, s1 - SEEN_THROUGH_INSET, t0 + SEEN_THROUGH_INSET, t1 - SEEN_THROUGH_INSET
    none = (0.0, (r0, r1)) if extent else 0.0
    if s1 - s0 < SEEN_THROUGH_CELL or t1 - t0 < SEEN_THROUGH_CELL:
        return none
    x, y, z = sample
    d = (x - o[0]) * n[0] + (y - o[1]) * n[1] + (z - o[2]) * n[2]
    idx = np.flatnonzero(d < -depth)
    if not len(idx):
        return none
    P = np.stack([x[idx], y[idx], z[idx]], axis=1)
    dp = d[idx]
    ns_, nt_ = int((s1 - s0) / SEEN_THROUGH_CELL), int((t1 - t0) / SEEN_THROUGH_CELL)
    hit = np.zeros(ns_ * nt_, dtype=bool)
    along: list = []
    st = np.asarray(stations, dtype=np.float64)
    # each point's sight line from its nearest station only (which station saw it is
    # not known; a farther station's line to it may pass through the wall it was not
    # seen through: a point behind the plane of an L-shaped room's inner wall, seen
    # from the station in that wing)
    near = np.argmin(((P[:, None, :] - st[None, :, :]) ** 2).sum(axis=2), axis=1) if len(st) > 1 else \
        np.zeros(len(P), dtype=np.intp)
    for k, S in enumerate(st):
        ds = float((S - o) @ n)
        if ds <= 0:
            continue
        mine = near == k
        if not mine.any():
            continue
        lam = ds / (ds - dp[mine])  # in (0, 1): where the line S -> p meets the plane
        X = S[None, :] + lam[:, None] * (P[mine] - S[None, :]) - o[None, :]
        sc, tc = X @ u, X @ v
        m = (sc > s0) & (sc < s1) & (tc > t0) & (tc < t1)
        if m.any():
            i = np.minimum(((sc[m] - s0) / SEEN_THROUGH_CELL).astype(np.int64), ns_ - 1)
            j = np.minimum(((tc[m] - t0) / SEEN_THROUGH_CELL).astype(np.int64), nt_ - 1)
            hit[i * nt_ + j] = True
        if extent:
            along.append(sc[(sc > r0) & (sc < r1) & (tc > t0) & (tc < t1)])
    share = float(hit.mean())
    if not extent:
        return share
    a = np.concatenate(along) if along else np.zeros(0)
    if len(a) < SEEN_THROUGH_MIN_POINTS:
        return share, (r0, r1)
    # (the extreme crossings: sight lines end at the jambs, and nothing seen
    # behind the wall crosses it elsewhere)
    return share, (float(a.min()), float(a.max()))


def _support(br, bc, bd, fy0, fy1, fx0, fx1, core, thick, seg_px) -> float:
    """Seen-into-the-wall support of a candidate: fraction of its perimeter with reveal points.

    The perimeter of the core rectangle is cut into segments of ``seg_px``
    pixels (long enough to hold a point at the wall's spacing, so the measure
    does not depend on the density); a segment is supported when a point
    just behind the wall surface projects within two pixels of it (reveals
    project onto the border).  A surface parallel to the wall inside the
    footprint that holds most of the footprint's inner points is the wall's
    own back face (a thin wall seen from outside through another opening):
    behind an occlusion shadow the wall is solid, so those points are dropped.
    """
    m = (br >= fy0) & (br < fy1) & (bc >= fx0) & (bc < fx1)
    r, c, d = br[m], bc[m], bd[m]
    X0, X1, Y0, Y1 = core
    inner = (r >= Y0 + 2) & (r < Y1 - 2) & (c >= X0 + 2) & (c < X1 - 2)
    di = d[inner & (d > -thick)]
    if len(di) >= 30:
        hst, e = np.histogram(di, bins=np.arange(-thick, 0.0 + 0.01, 0.01))
        k = int(np.argmax(np.convolve(hst, [1, 1, 1], mode="same")))
        zc = 0.5 * (e[k] + e[k + 1])
        slab = inner & (np.abs(d - zc) < 0.025)
        if slab.sum() >= 30 and slab.sum() >= 0.5 * len(di):
            keep = np.abs(d - zc) >= 0.025
            r, c, inner = r[keep], c[keep], inner[keep]
    r, c = r[~inner], c[~inner]
    W, H = X1 - X0, Y1 - Y0
    nw, nh = max(1, int(round(W / seg_px))), max(1, int(round(H / seg_px)))
    total = 2 * nw + 2 * nh
    if len(r) == 0:
        return 0.0
    # nearest side of each border point, and its segment along that side
    dist = np.stack([np.abs(c - X0), np.abs(c - (X1 - 1)), np.abs(r - Y0), np.abs(r - (Y1 - 1))], axis=1)
    side = np.argmin(dist, axis=1)
    along_r = np.clip((r - Y0) * nh // max(H, 1), 0, nh - 1)
    along_c = np.clip((c - X0) * nw // max(W, 1), 0, nw - 1)
    seg = np.where(side == 0, along_r, np.where(side == 1, nh + along_r,
                   np.where(side == 2, 2 * nh + along_c, 2 * nh + nw + along_c)))
    return len(np.unique(seg)) / float(total)


#: the box of a merged region's reveal points is a hole when this share of it is
#: empty (its border pixels hold the reveals' first points, a pixel or two wide)
MERGED_HOLE_EMPTY = 0.8


def _reveal_core(br, bc, bd, box, depth: float, min_w_px: float, min_h_px: float):
    """Pixel box (X0, X1, Y0, Y1) of the reveal points inside ``box``, or None.

    Reveal points lie just behind the wall surface (within ``depth``): the jambs,
    sill and lintel of a hole inside a larger, irregular empty region.  The box
    spans their 1st-99th percentiles (a door's reaches the bottom of the region
    when they come within 3 pixels of it); it must be a proper part of ``box``
    and at least ``min_w_px`` x ``min_h_px``.
    """
    X0, X1, Y0, Y1 = box
    m = (br >= Y0) & (br < Y1) & (bc >= X0) & (bc < X1) & (bd > -depth)
    if np.count_nonzero(m) < 20:
        return None
    r, c = br[m], bc[m]
    c0, c1 = (int(v) for v in np.percentile(c, [1, 99]))
    r0, r1 = (int(v) for v in np.percentile(r, [1, 99]))
    c1, r1 = c1 + 1, r1 + 1
    if r0 <= Y0 + 3:
        r0 = Y0
    if c1 - c0 < min_w_px or r1 - r0 < min_h_px or (c1 - c0) * (r1 - r0) >= 0.95 * (X1 - X0) * (Y1 - Y0):
        return None
    return c0, c1, r0, r1


def _owner(rects: list, sc: float, tc: float) -> int:
    """Id of the face rectangle containing (sc, tc), else the nearest one."""
    best, bd = rects[0][4], np.inf
    for (s0, s1, t0, t1, fid) in rects:
        ds = max(s0 - sc, 0.0, sc - s1)
        dt = max(t0 - tc, 0.0, tc - t1)
        dist = np.hypot(ds, dt)
        if dist < bd:
            best, bd = fid, dist
    return int(best)


def _floor_below(floors: list, z_origin: float, t0c: float, rects: list, sc: float, tol: float):
    """Wall-frame height of the floor the hole reaches, or None (a window).

    Candidate floors: the floor levels, and the bottom of the face rectangle
    under the hole (the interior solid's floor there).
    """
    cands = [fl - z_origin for fl in floors]
    for (s0, s1, t0, t1, _) in rects:
        if s0 - 1e-6 <= sc <= s1 + 1e-6:
            cands.append(t0)
    best = None
    for ft in cands:
        if ft - tol <= t0c <= ft + tol and (best is None or abs(t0c - ft) < abs(t0c - best)):
            best = ft
    return best


def _side(a, b, ra, rb, a_c, b0, b1, g, sigma, side, how="auto", columns=False, rd=None):
    """Position of one side of a hole.

    Two estimates: the edge of the wall surface (:func:`_refine_side`; good to
    about half a point spacing) and the planes across the wall seen near it
    (:func:`_reveal_side`; exact to the noise when the reveal was seen).  A
    reveal plane that agrees with the surface edge wins; a plane well inside
    the hole is a frame set into it, so then the surface edge is kept.  With no
    usable surface edge the outermost plane is taken.
    """
    # vertical sides (a = position along the wall) are crossed by the scan columns
    e_s, reliable, gap = _refine_side(a, b, a_c, b0, b1, g, side, columns=columns, noise=sigma)
    if how == "surface":
        return e_s
    planes = _reveal_side(ra, rb, a_c, b0, b1, g, sigma, side, rd)
    if not planes:
        return e_s
    if not reliable:
        return min(planes) if side < 0 else max(planes)
    # the last surface point touches a seen jamb: the wall ends on that plane
    raw = e_s - gap if side < 0 else e_s + gap
    touching = [q for q in planes if abs(q - raw) <= max(0.012, 4.0 * sigma)]
    if touching:
        return min(touching, key=lambda q: abs(q - raw))
    tol = float(np.clip(1.5 * gap, 0.02, 0.04))
    best = min(planes, key=lambda q: abs(q - e_s))
    return best if abs(best - e_s) <= tol else e_s


def _reveal_side(a: np.ndarray, b: np.ndarray, a_c: float, b0: float, b1: float, g: float, sigma: float,
                 side: int = -1, depth: np.ndarray | None = None):
    """Positions of the reveal planes (jamb, sill, lintel, frame) near a coarse side (sorted list).

    The reveal is a plane across the wall at the side's position, so its points
    (behind the wall surface) share one coordinate ``a`` up to the noise.
    Every mode of ``a`` near the coarse side holding at least 12 points spread
    over at least a third of the side's length and over at least 2.5 cm of
    depth (``depth``: distance behind the wall surface) is a plane across the
    wall (a face parallel to the wall, like a frame's front, is not).  A door
    or window frame set into the hole gives a second plane further in.
    """
    lo, hi = b0 + 2.0 * g, b1 - 2.0 * g
    if hi <= lo:
        return []
    sel = (a > a_c - 3 * g) & (a < a_c + 3 * g) & (b > lo) & (b < hi)
    if sel.sum() < 12:
        return []
    aa, bb = a[sel], b[sel]
    dd = depth[sel] if depth is not None else None
    w = max(3.0 * sigma, 0.004)
    edges = np.arange(a_c - 3 * g, a_c + 3 * g + w, w)
    h, e = np.histogram(aa, bins=edges)
    hs = np.convolve(h, [1, 1, 1], mode="same")
    # local maxima of the histogram (a jamb is one bin or two wide; a frame's
    # front face next to it is a broad plateau that must not hide it)
    hp = np.r_[0, h, 0]
    peaks = [k for k in range(len(h)) if hs[k] >= 12 and h[k] > 0 and h[k] >= hp[k] and h[k] >= hp[k + 2]]
    planes = []
    for k in peaks:
        m = float(np.median(aa[np.abs(aa - 0.5 * (e[k] + e[k + 1])) < 1.5 * w]))
        near = np.abs(aa - m) < 1.5 * w
        across = dd is None or np.subtract(*np.percentile(dd[near], [95, 5])) >= 0.025
        if near.sum() >= 12 and np.ptp(bb[near]) >= (hi - lo) / 3.0 and across:
            m = float(np.median(aa[near]))
            if all(abs(m - q) > 2 * w for q in planes):
                planes.append(m)
    return sorted(planes)


def _refine_side(a: np.ndarray, b: np.ndarray, a_c: float, b0: float, b1: float, g: float, side: int,
                 columns: bool = False, noise: float = 0.002) -> float:
    """Refine one side of a hole from the wall-surface points bordering it.

    Parameters
    ----------
    a, b : (m,) float64
        Point coordinates across the side (a) and along it (b).
    a_c : float
        Coarse position of the side (pixel edge).
    b0, b1 : float
        Extent of the side along b.
    side : -1 or +1
        -1: the wall lies at smaller a (the hole's low side, e.g. the left
        jamb), +1: the wall lies at larger a.

    Returns
    -------
    position : float
        Per bin along b the last surface point before the hole, median over
        bins, plus the gap expected for the measured sampling (half the scan
        column spacing, or the median gap of a Poisson sample).
    reliable : bool
        False (and the coarse value returned) when too few points border the side.
    gap : float
        The gap that was added, metres.
    """
    h = max(2.0 * g, 0.03)
    lo, hi = b0 + 2.0 * g, b1 - 2.0 * g
    if hi - lo < h:
        lo, hi = b0 + 0.25 * (b1 - b0), b1 - 0.25 * (b1 - b0)
    if side < 0:
        sel = (a > a_c - 4 * g) & (a < a_c + 2 * g) & (b > lo) & (b < hi)
    else:
        sel = (a > a_c - 2 * g) & (a < a_c + 4 * g) & (b > lo) & (b < hi)
    if sel.sum() < 10:
        return float(a_c), False, g
    aa, bb = a[sel], b[sel]
    nb = max(int((hi - lo) / h), 1)
    k = np.clip(((bb - lo) / (hi - lo) * nb).astype(np.int64), 0, nb - 1)
    key = -aa if side < 0 else aa  # smallest key = point closest to the hole
    order = np.lexsort((key, k))
    ks = k[order]
    first = np.r_[True, ks[1:] != ks[:-1]]
    edge_pts = aa[order][first]
    counts = np.bincount(ks, minlength=nb)[ks[first]]
    good = counts >= 2
    if good.sum() < 3:
        return float(a_c), False, g
    edge = float(np.median(edge_pts[good]))
    # density of surface points on the wall side of the side, per unit area
    if side < 0:
        ws = (aa > edge - 3 * g) & (aa < edge - 0.5 * g)
    else:
        ws = (aa < edge + 3 * g) & (aa > edge + 0.5 * g)
    rho = ws.sum() / (2.5 * g * (hi - lo))
    gap = np.log(2.0) / (rho * (hi - lo) / nb) if rho > 0 else 0.0
    if columns:
        # A terrestrial scanner samples a vertical wall in vertical columns (one
        # per azimuth), so the last point before a jamb is the last column, and
        # the edge lies uniformly within one column spacing beyond it: add half
        # the local column spacing (the Poisson gap above underestimates it).
        side_pts = np.sort(aa[ws | ((aa <= edge) if side < 0 else (aa >= edge))])
        if side > 0:
            side_pts = -side_pts[::-1]
        col = _column_spacing(side_pts, edge if side < 0 else -edge, noise)
        if col is not None:
            gap = 0.5 * col
    gap = min(gap, g)
    return float(edge + gap if side < 0 else edge - gap), True, float(gap)


def _column_spacing(x: np.ndarray, edge: float, noise: float):
    """Median spacing of the last scan columns before ``edge`` (x increasing towards it), or None."""
    x = x[(x <= edge + 1e-9) & (x > edge - 0.2)]
    if len(x) < 6:
        return None
    thr = max(2.5 * noise, 0.0015)
    br = np.flatnonzero(np.diff(x) > thr)
    starts = np.r_[0, br + 1]
    ends = np.r_[br + 1, len(x)]
    centres = np.array([x[a:b].mean() for a, b in zip(starts, ends)])
    sizes = ends - starts
    centres = centres[sizes >= 2]
    if len(centres) < 3:
        return None
    d = np.diff(centres[-6:])
    return float(np.median(d))
