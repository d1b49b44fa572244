"""Pose normalisation about Z (seed 001, section 2.2.2).

The paper rotates the virtual points from 0 to 90 degrees in 0.1 degree steps and
keeps the angle of the smallest XY bounding box.  The minimum-area rectangle of a
point set has one side collinear with an edge of the convex hull (Freeman &
Shapira 1975), so testing every hull edge angle ("rotating calipers") gives the
exact optimum in O(h log h) instead of an approximate one.

Voxel-centre virtual points quantise positions to the voxel size (10 cm), which
limits the angle to about s / L radians (0.5 degree for a 10 m room): 9 mm at
5 m from the pivot, too coarse for centimetre corners.  :func:`refine_angle`
therefore re-estimates the angle from the *original* points of the dominant wall
planes (total least squares per wall, combined by weight), which brings it to
about 0.01 degree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError


@dataclass(frozen=True)
class MinAreaRect:
    """Minimum-area enclosing rectangle of a 2D point set.

    Parameters
    ----------
    angle : float, radians in (-pi/4, pi/4]
        Rotation about Z that makes the rectangle axis-aligned
        (``rotate_xy(p, angle)`` aligns it).  Of the four equivalent angles
        (Manhattan ambiguity) the one with the smallest absolute value is kept.
    area : float, square metres
    size : (2,) float64, metres
        Side lengths along x and y after rotation.
    centre : (2,) float64, metres
        Centre of the rectangle in the input frame.
    """

    angle: float
    area: float
    size: np.ndarray
    centre: np.ndarray


def convex_hull(xy: np.ndarray) -> np.ndarray:
    """Convex hull by Andrew's monotone chain.

    Parameters
    ----------
    xy : (n, 2) float64

    Returns
    -------
    (h, 2) float64
        Hull vertices counter-clockwise, no repeated first vertex, collinear
        points dropped.
    """
    pts = np.unique(np.asarray(xy, dtype=np.float64), axis=0)  # sorted by x then y
    if len(pts) < 3:
        return pts

    def half(points: np.ndarray) -> list:
        chain: list = []
        for p in points:
            while len(chain) >= 2:
                o, a = chain[-2], chain[-1]
                if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                    chain.pop()
                else:
                    break
            chain.append(p)
        return chain

    # Python loop over the points: reduce first to the x-extreme candidates per
    # unique x (only the min and max y of each x can be on the hull).
    lower = half(pts)
    upper = half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _hull_candidates(xy: np.ndarray) -> np.ndarray:
    # Only the lowest and highest point of each x column can lie on the hull;
    # this cuts a 10 cm virtual-point set from ~1e5 to ~1e3 points before the
    # Python-level monotone chain.
    xy = np.asarray(xy, dtype=np.float64)
    order = np.lexsort((xy[:, 1], xy[:, 0]))
    s = xy[order]
    first = np.ones(len(s), dtype=bool)
    first[1:] = s[1:, 0] != s[:-1, 0]
    last = np.ones(len(s), dtype=bool)
    last[:-1] = s[1:, 0] != s[:-1, 0]
    return s[first | last]


def min_area_rectangle(xy: np.ndarray) -> MinAreaRect:
    """Exact minimum-area rectangle by rotating calipers over the hull edges.

    Parameters
    ----------
    xy : (n, 2) float64, metres

    Returns
    -------
    MinAreaRect
    """
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < 3:
        raise ReconstructionError(f"pose normalisation needs at least 3 distinct points in plan, got {len(xy)}")
    hull = convex_hull(_hull_candidates(xy))
    if len(hull) < 3:
        raise ReconstructionError("the points are collinear in plan (a single line): nothing to reconstruct")
    edges = np.roll(hull, -1, axis=0) - hull
    # Angle that rotates each edge onto the x axis, folded into (-pi/4, pi/4].
    ang = -np.arctan2(edges[:, 1], edges[:, 0])
    ang = fold_angle(ang)
    c, s = np.cos(ang), np.sin(ang)
    # Rotated hull coordinates for every candidate angle at once: (h_angles, h_points).
    xr = c[:, None] * hull[None, :, 0] - s[:, None] * hull[None, :, 1]
    yr = s[:, None] * hull[None, :, 0] + c[:, None] * hull[None, :, 1]
    w = xr.max(1) - xr.min(1)
    h = yr.max(1) - yr.min(1)
    area = w * h
    # Deterministic tie-break: smallest area, then smallest |angle|, then angle.
    best_area = area.min()
    tie = np.flatnonzero(area <= best_area * (1 + 1e-9))
    i = tie[np.lexsort((ang[tie], np.abs(ang[tie])))][0]
    cx = 0.5 * (xr[i].max() + xr[i].min())
    cy = 0.5 * (yr[i].max() + yr[i].min())
    # Centre back in the input frame (inverse rotation).
    centre = np.array([c[i] * cx + s[i] * cy, -s[i] * cx + c[i] * cy])
    return MinAreaRect(float(ang[i]), float(area[i]), np.array([w[i], h[i]]), centre)


def fold_angle(angle):
    """Fold angles into (-pi/4, pi/4] (the four Manhattan-equivalent rotations)."""
    a = np.asarray(angle, dtype=np.float64)
    q = np.pi / 2
    f = a - q * np.round(a / q)
    f = np.where(f <= -np.pi / 4 + 1e-15, f + q, f)
    return f if f.ndim else float(f)


def rotation_matrix(angle: float) -> np.ndarray:
    """(3, 3) rotation about Z by ``angle`` radians (counter-clockwise)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def to_pose(xyz: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    """Local -> pose-normalised frame: ``R(angle) @ (p - pivot)``. (n, 3) -> (n, 3) float64.

    Written out per column and chunk (:mod:`pcrecon.parallel`) rather than as
    ``(p - pivot) @ R.T``: a rotation about Z touches x and y only, and on a
    10 M point scan the matrix product with its (n, 3) temporaries costs ten
    times as much.
    """
    from pcrecon.parallel import map_chunks

    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"expected points of shape (n, 3), got {a.shape}")
    c, s = float(np.cos(angle)), float(np.sin(angle))
    px, py, pz = (float(v) for v in np.asarray(pivot, dtype=np.float64).reshape(3))
    out = np.empty(a.shape, dtype=np.float64)

    def part(i: int, j: int) -> None:
        dx = a[i:j, 0] - px
        dy = a[i:j, 1] - py
        np.subtract(c * dx, s * dy, out=out[i:j, 0])
        np.add(s * dx, c * dy, out=out[i:j, 1])
        np.subtract(a[i:j, 2], pz, out=out[i:j, 2])

    map_chunks(part, len(a))
    return out


def to_pose_columns(xyz: np.ndarray, angle: float, pivot: np.ndarray,
                    dtype=np.float64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`to_pose`, as three contiguous (n,) columns x, y, z of ``dtype``.

    The whole-scan passes (projections, openings) read one coordinate at a
    time: contiguous columns spare them a strided copy per chunk.  Computed in
    float64 and stored as ``dtype`` (float32 halves the memory those passes
    read: 4 um resolution at 50 m from the pivot, far below any grid).
    """
    from pcrecon.parallel import map_chunks

    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"expected points of shape (n, 3), got {a.shape}")
    c, s = float(np.cos(angle)), float(np.sin(angle))
    px, py, pz = (float(v) for v in np.asarray(pivot, dtype=np.float64).reshape(3))
    x, y, z = (np.empty(len(a), dtype=dtype) for _ in range(3))

    def part(i: int, j: int) -> None:
        dx = a[i:j, 0] - px
        dy = a[i:j, 1] - py
        np.subtract(c * dx, s * dy, out=x[i:j])
        np.add(s * dx, c * dy, out=y[i:j])
        np.subtract(a[i:j, 2], pz, out=z[i:j])

    map_chunks(part, len(a))
    return x, y, z


def from_pose(xyz: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    """Pose-normalised -> local frame (inverse of :func:`to_pose`); any (..., 3) shape."""
    a = np.asarray(xyz, dtype=np.float64)
    return a @ rotation_matrix(angle) + pivot


def refine_angle(xy: np.ndarray, lines_x: list, lines_y: list, band: float,
                 max_points: int = 400_000) -> tuple[float, int]:
    """Residual rotation from the original points of the dominant wall planes.

    For each wall line (``x = c`` or ``y = c`` in an approximately aligned
    frame) the points within ``band`` are fitted by total least squares; the
    line's tilt from its axis is the residual angle.  Tilts are combined with
    weights ``n * L^2`` (the inverse variance of a line angle from n points
    spread over length L).

    Parameters
    ----------
    xy : (n, 2) float64
        Plan coordinates in the approximately aligned frame.
    lines_x, lines_y : lists of float
        Positions of walls ``x = c`` and ``y = c``.
    band : float, metres
        Half-width of the band around each line.

    Returns
    -------
    (delta, used) : (float radians, int)
        Angle to *add* to the current rotation, and the number of walls used.
    """
    if len(xy) > max_points:
        xy = xy[:: int(np.ceil(len(xy) / max_points))]
    # contiguous columns: each wall's band is a 1-D pass and a gather of its
    # rows, not a strided pass and a boolean row selection (the same rows)
    cols = [np.ascontiguousarray(xy[:, j]) for j in range(2)]
    tilts, weights = [], []
    for axis, lines in ((0, lines_x), (1, lines_y)):
        for c in lines:
            sel = np.flatnonzero(np.abs(cols[axis] - c) < band)
            if len(sel) < 50:
                continue
            p = np.stack([cols[0][sel], cols[1][sel]], axis=1)
            along = p[:, 1 - axis]
            lo, hi = np.percentile(along, [1, 99])
            if hi - lo < 0.5:
                continue
            # Stay clear of the corners: the perpendicular walls' points near
            # them fall into the band too and would bias the direction.
            keep = (along > lo + 2 * band) & (along < hi - 2 * band)
            if keep.sum() < 50:
                continue
            p = p[keep]
            lo, hi = lo + 2 * band, hi - 2 * band
            q = p - p.mean(0)
            # Principal direction of the band points = the wall's direction.
            cov = q.T @ q / len(q)
            evals, evecs = np.linalg.eigh(cov)
            d = evecs[:, 1]
            if axis == 0:  # wall x = c: direction ~ (0, 1); tilt = atan(dx/dy)
                tilt = np.arctan2(d[0], d[1])
            else:  # wall y = c: direction ~ (1, 0); tilt = -atan(dy/dx)
                tilt = -np.arctan2(d[1], d[0])
            tilt = float(fold_angle(tilt))
            if abs(tilt) > np.deg2rad(3):
                continue
            tilts.append(tilt)
            weights.append(len(p) * (hi - lo) ** 2)
    if not tilts:
        return 0.0, 0
    tilts = np.array(tilts)
    w = np.array(weights)
    # Robust combination: weighted median first, then a weighted mean of the
    # walls that agree with it (a cabinet front is not a wall).
    order = np.argsort(tilts)
    cw = np.cumsum(w[order])
    med = tilts[order][np.searchsorted(cw, cw[-1] / 2)]
    ok = np.abs(tilts - med) < np.deg2rad(0.3)
    # A positive tilt means the wall is rotated clockwise relative to its axis
    # by that much, so adding it to the rotation re-aligns it.
    return float(np.sum(tilts[ok] * w[ok]) / np.sum(w[ok])), int(ok.sum())


def sharpness_angle(xy: np.ndarray, bin_size: float = 0.02, coarse_step: float = np.deg2rad(1.0),
                    fine_step: float = np.deg2rad(0.1)) -> float:
    """Rotation that makes the x and y coordinate histograms sharpest.

    Walls perpendicular to an axis pile their points into a few bins of that
    axis' histogram when the rotation is right; the sum of squared bin counts
    is then largest.  Points seen through openings (metres outside, spread in
    depth) barely change this score, whereas they can tilt the convex hull
    that the minimum-area rectangle is computed from, so this serves as the
    robust starting angle.

    Parameters
    ----------
    xy : (n, 2) float64
        Plan coordinates (a sample of the points).
    bin_size : float, metres
    coarse_step, fine_step : float, radians

    Returns
    -------
    float, radians in (-pi/4, pi/4]
    """
    xy = np.asarray(xy, dtype=np.float64)
    xy = xy - np.median(xy, axis=0)
    # Far points hardly carry wall evidence but widen the histograms: clip to
    # the central 98 % in radius.
    r = np.hypot(xy[:, 0], xy[:, 1])
    xy = xy[r <= np.percentile(r, 98)]

    # ~110 angles are scored: the passes write into preallocated columns
    # (no temporaries), and the bin index of the shifted, non-negative
    # coordinate is its truncation (= its floor) in the integer cast.
    x, y = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
    u, w = np.empty(len(x)), np.empty(len(x))
    k = np.empty(len(x), dtype=np.int64)

    def score(a: float) -> float:
        c, s = np.cos(a), np.sin(a)
        tot = 0.0
        for axis in (0, 1):
            if axis == 0:  # c x - s y
                np.subtract(np.multiply(c, x, out=u), np.multiply(s, y, out=w), out=u)
            else:  # s x + c y
                np.add(np.multiply(s, x, out=u), np.multiply(c, y, out=w), out=u)
            np.divide(np.subtract(u, u.min(), out=u), bin_size, out=u)
            k[...] = u
            h = np.bincount(k).astype(np.float64)
            tot += float(np.dot(h, h))
        return tot

    grid = np.arange(-np.pi / 4 + coarse_step, np.pi / 4 + 1e-12, coarse_step)
    sc = np.array([score(a) for a in grid])
    a0 = float(grid[int(np.argmax(sc))])
    fine = np.arange(a0 - coarse_step, a0 + coarse_step + 1e-12, fine_step)
    sf = np.array([score(a) for a in fine])
    return float(fold_angle(fine[int(np.argmax(sf))]))
