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

import numpy as np

# the hull, rectangle and frame functions live in pcrecon.geometry; re-exported for the method's callers
from pcrecon.geometry.polygons import MinAreaRect, convex_hull, min_area_rectangle  # noqa: F401
from pcrecon.geometry.transforms import fold_angle, from_pose, rotation_matrix, to_pose, to_pose_columns  # noqa: F401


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
