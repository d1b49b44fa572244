"""Wall directions of a scan and the Manhattan test (issue 19).

On a seeded, voxel-thinned sample: PCA normals; the floor (densest horizontal
plane in the lower half), the ceiling points (horizontal, at least
``ceiling_min`` above the floor) and their connected plan region (the room,
without the world seen through the openings); wall points (vertical normals,
above the furniture, inside that region); a histogram of their horizontal
normal directions (mod 180 degrees) and its peaks.  A scan is Manhattan when
every peak lies within ``manhattan_tol_deg`` of the strongest one or of its
perpendicular: then the Manhattan method runs, unchanged.

That test costs ~0.5 s (the PCA normals); :func:`quick_manhattan` runs first
on one normal per 20 cm cell of the sample the Manhattan run draws anyway
(~20-50 ms) and passes a clearly Manhattan scan straight on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.geometry.grids import disk

#: name -> (value, reason)
THRESHOLDS = {
    "sample": (150_000, "points for the normals: ~0.3 s, and thousands per wall even on coarse scans"),
    "voxel": (0.03, "m; evens out the density (the floor around a scanner is much denser than far walls)"),
    "knn": (12, "neighbours of a PCA normal: a 3 cm voxel sample spans ~10 cm, less than a reveal"),
    "max_curvature": (0.02, "surface variation of a planar neighbourhood (noise 2-3 mm over 10 cm)"),
    "wall_nz": (0.1, "|n_z| of a wall point: within 6 degrees of vertical"),
    "flat_nz": (0.95, "|n_z| of a floor or ceiling point: within 18 degrees of horizontal"),
    "clutter_top": (1.3, "m above the floor: wall points are taken above desks and chairs"),
    "ceiling_min": (2.0, "m above the floor: the lowest ceiling a room can have"),
    "grid": (0.05, "m, plan image of the ceiling coverage"),
    "close": (0.35, "m, closing of the ceiling coverage (gaps of coarse scans at grazing incidence)"),
    "reach": (0.5, "m, wall points within this of the ceiling region (walls stand at its border)"),
    "bin_deg": (0.25, "degrees, direction histogram bin"),
    "peak_share": (0.012, "share of the wall points a direction needs (the 1.3 m sides of a bay window in a 25 m room)"),
    "peak_sep_deg": (6.0, "degrees, two peaks closer than this are one direction (sparse scans scatter normals by 3-4 degrees)"),
    "off_frame_share": (0.025, "share an off-frame direction needs to make a scan non-Manhattan (the 1.3 m "
                                "sides of a bay window carry 3-4 %; real Manhattan rooms show furniture and "
                                "scattered normals up to ~1.5 %)"),
    "quick_sample": (120_000, "points of the quick test: the sample the Manhattan run measures spacing and noise on "
                              "(drawn once, shared: no cost of its own)"),
    "quick_cell": (0.2, "m, voxel of the quick test's normals (covariance of the points in it): ~50 points on a "
                        "wall, a normal to ~0.5 degree; a cell across a corner is not planar and is dropped"),
    "quick_min_points": (12, "points of a quick-test cell for a normal"),
    "quick_min_walls": (100, "wall cells the quick test needs to call a scan Manhattan (else the full test decides)"),
    "quick_off_share": (0.015, "share of the wall cells an off-frame direction needs in the quick test: below the "
                               "full test's 2.5 % (the bay sides carry 2.7-4 % of the cells), so it errs towards "
                               "the full test"),
    "quick_curved_deg": (5.0, "degrees off the frame that make a quick-test wall cell off-frame"),
    "quick_curved_share": (0.05, "share of off-frame wall cells (spread, not in a peak) that sends a scan to the "
                                 "full test, which looks for curved walls (a 1.5 m quarter circle in a 20 m room "
                                 "holds ~10 %; generated Manhattan rooms ~1 %)"),
    "manhattan_tol_deg": (1.0, "degrees: directions this close to one frame are Manhattan (today's method "
                                "refines its angle to 0.002 degrees)"),
}


def T(name: str):
    return THRESHOLDS[name][0]


@dataclass(frozen=True, eq=False)
class ScanStructure:
    """What the detection measured (local frame of the scan).

    Parameters
    ----------
    floor : float, metres (local z)
    wall_xy : (w, 2) float64, wall points; wall_normal : (w, 2) unit horizontal normals
    wall_z : (w,) float64
    ceiling : (c, 3) float64, ceiling points
    mask : (h, w) bool, ceiling region; origin : (2,) lower-left of pixel (0, 0); grid : float
    directions_deg : (d,) normal directions of the peaks in [0, 180), strongest first
    shares : (d,) share of the wall points of each peak
    manhattan : bool
    """

    floor: float
    wall_xy: np.ndarray
    wall_normal: np.ndarray
    wall_z: np.ndarray
    ceiling: np.ndarray
    mask: np.ndarray
    origin: np.ndarray
    grid: float
    directions_deg: np.ndarray
    shares: np.ndarray
    manhattan: bool


def _normals(xyz: np.ndarray, seed: int):
    from pcrecon.facades.segment import estimate_normals
    from pcrecon.preprocess import knn, knn_tree, voxel_downsample

    rng = np.random.default_rng(seed)
    n = int(T("sample"))
    sub = xyz if len(xyz) <= n else xyz[np.sort(rng.choice(len(xyz), n, replace=False))]
    cen, _ = voxel_downsample(np.asarray(sub, np.float64), T("voxel"))
    k = min(int(T("knn")), len(cen))
    nb = knn(knn_tree(cen), cen, k)
    nrm = estimate_normals(cen, k, neighbors=nb)
    keep = nrm.curvature < T("max_curvature")
    return cen[keep], nrm.normals[keep]


def _cell_normals(xyz: np.ndarray, seed: int):
    """Quick normals: one per ``quick_cell`` voxel of the shared sample, from the covariance of its points.

    Vectorised sums per voxel (no neighbour search): ~20 ms where the PCA
    normals of :func:`_normals` take ~0.5 s.  Returns (centroids (m, 3),
    unit normals (m, 3)) of the planar cells, in voxel-key order.
    """
    from pcrecon.manhattan.sampling import sample as _sample
    from pcrecon.preprocess import _group_points

    sub = _sample(xyz, int(T("quick_sample")), seed)
    if len(sub) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    lo = sub.min(axis=0)
    q = sub - lo  # (the voxel keys of a small extent: packed)
    inv = _group_points(q, T("quick_cell"))
    m = int(inv.max()) + 1
    cnt = np.bincount(inv, minlength=m).astype(np.float64)
    ok = cnt >= T("quick_min_points")
    # first and second moments per cell (coordinates within metres of the
    # origin: E[xx] - E[x]^2 keeps ~1e-12 m^2 of a 1e-6 m^2 variance)
    mean = np.stack([np.bincount(inv, weights=q[:, i], minlength=m)[ok] for i in range(3)], 1) / cnt[ok, None]
    cov = np.empty((int(ok.sum()), 3, 3))
    for i in range(3):
        for j in range(i, 3):
            cov[:, i, j] = cov[:, j, i] = (np.bincount(inv, weights=q[:, i] * q[:, j], minlength=m)[ok] / cnt[ok]
                                           - mean[:, i] * mean[:, j])
    w, v = np.linalg.eigh(cov)
    curv = w[:, 0] / np.maximum(w.sum(axis=1), 1e-12)
    keep = curv < T("max_curvature")
    return mean[keep] + lo, v[keep][:, :, 0]


def _floor(p: np.ndarray, nz: np.ndarray) -> float:
    flat = p[np.abs(nz) > T("flat_nz")]
    z = flat[:, 2]
    mid = 0.5 * (np.percentile(p[:, 2], 2) + np.percentile(p[:, 2], 98))
    low = z[z < mid]
    if len(low) == 0:
        return float(np.percentile(p[:, 2], 1))
    h, e = np.histogram(low, bins=np.arange(low.min(), low.max() + 0.02, 0.01))
    i = int(np.argmax(h))
    sel = low[(low >= e[i] - 0.01) & (low <= e[i + 1] + 0.01)]
    return float(np.median(sel))


def _region(ceil: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    import cv2

    g = float(T("grid"))
    origin = ceil[:, :2].min(axis=0) - 1.0
    ij = np.floor((ceil[:, :2] - origin) / g).astype(np.int64)
    shape = ij.max(axis=0) + int(np.ceil(1.0 / g)) + 1
    img = np.zeros((shape[1], shape[0]), np.uint8)
    img[ij[:, 1], ij[:, 0]] = 1
    r = max(1, int(round(T("close") / g)))
    ker = disk(r)
    img = cv2.morphologyEx(img, cv2.MORPH_CLOSE, ker)
    n, lab, st, _ = cv2.connectedComponentsWithStats(img, connectivity=8)
    if n <= 1:
        return img.astype(bool), origin, g
    big = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    m = (lab == big).astype(np.uint8)
    # fill holes (clutter shadows in the ceiling coverage)
    inv = 1 - m
    _, lab2, st2, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
    border = set(np.unique(np.r_[lab2[0], lab2[-1], lab2[:, 0], lab2[:, -1]]).tolist())
    holes = ~np.isin(lab2, list(border)) & (inv > 0)
    return (m.astype(bool) | holes), origin, g


def _peaks(ang: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    b = float(T("bin_deg"))
    nb = int(round(180.0 / b))
    h = np.bincount(np.floor(ang / b).astype(np.int64) % nb, minlength=nb).astype(float)
    k = np.exp(-0.5 * (np.arange(-8, 9) / 2.0) ** 2)
    hs = np.convolve(np.r_[h[-8:], h, h[:8]], k / k.sum(), mode="same")[8:-8]
    sep = int(round(T("peak_sep_deg") / b))
    out, shares = [], []
    total = max(len(ang), 1)
    for i in np.argsort(-hs, kind="stable"):
        if any(min(abs(i - j), nb - abs(i - j)) < sep for j in out):
            continue
        if hs[i] < hs[np.arange(i - sep, i + sep + 1) % nb].max():
            continue  # the shoulder of a broader peak, not a direction of its own
        c = (i + 0.5) * b
        d = (ang - c + 90.0) % 180.0 - 90.0
        near = np.abs(d) < 1.5
        share = near.sum() / total
        if share < T("peak_share"):
            break
        out.append(i)
        shares.append((float((c + d[near].mean()) % 180.0), float(share)))
    return np.array([s[0] for s in shares]), np.array([s[1] for s in shares])


def is_manhattan(directions_deg: np.ndarray, shares: np.ndarray | None = None, tol_deg: float | None = None,
                 min_share: float | None = None) -> bool:
    """Every direction (with at least ``min_share``, default ``off_frame_share``, of the wall
    points) within ``tol_deg`` of the first (strongest) one or its perpendicular."""
    tol = T("manhattan_tol_deg") if tol_deg is None else tol_deg
    if len(directions_deg) == 0:
        return True
    d = (np.asarray(directions_deg) - directions_deg[0]) % 90.0
    off = np.minimum(d, 90.0 - d) > tol
    if shares is not None:
        off &= np.asarray(shares) >= (T("off_frame_share") if min_share is None else min_share)
    return not bool(off.any())


def quick_manhattan(xyz: np.ndarray, seed: int = 0) -> bool:
    """A cheap first Manhattan test (~20 ms): True only when the scan is clearly Manhattan.

    On the quick normals (:func:`_cell_normals`): the wall cells above the
    furniture, all of them (no ceiling region: the world seen through the
    openings counts too, so the test errs towards "not Manhattan"), with a
    lower share for an off-frame direction (``quick_off_share``).  False sends
    the scan on to :func:`scan_structure` (its wall points are what the
    any-angle model is built from), which decides.
    """
    p, n = _cell_normals(xyz, seed)
    if len(p) == 0:
        return False
    floor = _floor(p, n[:, 2])
    wall = (np.abs(n[:, 2]) < T("wall_nz")) & (p[:, 2] > floor + T("clutter_top"))
    if wall.sum() < T("quick_min_walls"):
        return False
    wn = n[wall, :2]
    ang = np.rad2deg(np.arctan2(wn[:, 1], wn[:, 0])) % 180.0
    dirs, shares = _peaks(ang)
    if len(dirs) and off_frame_share(ang, float(dirs[0])) > T("quick_curved_share"):
        return False  # normals spread off the frame without a peak of their own: a curved wall?
    return is_manhattan(dirs, shares, min_share=T("quick_off_share"))


def off_frame_share(ang_deg: np.ndarray, frame_deg: float) -> float:
    """Share of the normal directions ``ang_deg`` (degrees, mod 180) more than ``quick_curved_deg``
    from the frame of ``frame_deg`` and its perpendicular."""
    if len(ang_deg) == 0:
        return 0.0
    d = (np.asarray(ang_deg) - frame_deg) % 90.0
    return float((np.minimum(d, 90.0 - d) > T("quick_curved_deg")).mean())


def scan_structure(xyz: np.ndarray, seed: int = 0) -> ScanStructure:
    """Floor, ceiling region, wall points and wall directions of a scan (see the module doc)."""
    p, n = _normals(xyz, seed)
    if len(p) == 0:
        # a cloud of a few repeated positions (or pure noise) has no planar patch at all
        raise ReconstructionError("no surface found: no part of the scan is flat enough to be a floor, wall "
                                  "or ceiling")
    floor = _floor(p, n[:, 2])
    flat = np.abs(n[:, 2]) > T("flat_nz")
    ceil = p[flat & (p[:, 2] > floor + T("ceiling_min"))]
    if len(ceil) < 100:
        empty = np.zeros((0, 2))
        return ScanStructure(floor, empty, empty, np.zeros(0), ceil, np.zeros((1, 1), bool), np.zeros(2),
                             T("grid"), np.zeros(0), np.zeros(0), True)
    mask, origin, g = _region(ceil)
    import cv2

    r = max(1, int(round(T("reach") / g)))
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)).astype(bool)
    wall = (np.abs(n[:, 2]) < T("wall_nz")) & (p[:, 2] > floor + T("clutter_top"))
    ij = np.floor((p[:, :2] - origin) / g).astype(np.int64)
    ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < mask.shape[1]) & (ij[:, 1] < mask.shape[0])
    inr = np.zeros(len(p), bool)
    inr[ok] = grown[ij[ok, 1], ij[ok, 0]]
    wall &= inr
    # ceiling points of the room only
    cij = np.floor((ceil[:, :2] - origin) / g).astype(np.int64)
    ceil = ceil[mask[cij[:, 1], cij[:, 0]]]
    wn = n[wall, :2]
    wn /= np.linalg.norm(wn, axis=1, keepdims=True)
    ang = np.rad2deg(np.arctan2(wn[:, 1], wn[:, 0])) % 180.0
    dirs, shares = _peaks(ang)
    return ScanStructure(floor, p[wall, :2], wn, p[wall, 2], ceil, mask, origin, g, dirs, shares,
                         is_manhattan(dirs, shares))
