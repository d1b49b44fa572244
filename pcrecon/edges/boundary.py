"""Boundary edges: where a surface ends in free space (an addition to seed 000).

PCA curvature finds creases, where two scanned faces meet.  Many edges a
surveyor wants are not creases in a scan: the outline of a window (glass returns
nothing), the far side of a reveal, a door jamb the stations never saw.  There
the wall simply ends.  A point ``p`` is a boundary point when a probe ``q = p +
delta * u``, a short step in its tangent plane, has no scanned point near it.

Two look-alikes are rejected with the scanner stations when they are known:

* occlusion shadows (a pillar's shadow on the floor, the ceiling behind a beam):
  ``q`` is hidden from every station by a nearer surface, so its emptiness says
  nothing;
* sparse sampling far from the stations or at grazing incidence: the
  emptiness radius grows with the raw spacing the best station gives at ``q``.

Both read a spherical range image per station (minimum range per angular bin,
bins of 1.5 times the station's measured angular step).  When the
scan was cropped, points on the crop box are never boundary points: a crop is
not an edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class RangeImage:
    """Minimum range per angular bin of one station (sparse storage).

    Attributes
    ----------
    origin : (3,) float64, metres
    step : float, radians
        Bin size.
    keys : (b,) int64
        Sorted flat bin indices with at least one point.
    rmin : (b,) float64, metres
        Minimum range of the points in each bin.
    """

    origin: np.ndarray
    step: float
    keys: np.ndarray
    rmin: np.ndarray
    el_range: tuple = (-np.pi / 2, np.pi / 2)

    def in_view(self, xyz: np.ndarray) -> np.ndarray:
        """Whether directions to ``xyz`` lie inside the elevations the station scanned."""
        rel = xyz - self.origin
        el = np.arcsin(np.clip(rel[:, 2] / np.maximum(np.linalg.norm(rel, axis=1), 1e-12), -1, 1))
        return (el >= self.el_range[0] + self.step) & (el <= self.el_range[1] - self.step)

    def _key(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rel = xyz - self.origin
        r = np.linalg.norm(rel, axis=1)
        az = np.arctan2(rel[:, 1], rel[:, 0]) + np.pi
        el = np.arcsin(np.clip(rel[:, 2] / np.maximum(r, 1e-12), -1, 1)) + np.pi / 2
        n_az = int(np.ceil(2 * np.pi / self.step)) + 1
        return (np.floor(el / self.step).astype(np.int64) * n_az
                + np.floor(az / self.step).astype(np.int64)), r

    def lookup(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Minimum range in the bin of each query point (inf if empty) and the query's range."""
        k, r = self._key(xyz)
        i = np.clip(np.searchsorted(self.keys, k), 0, max(len(self.keys) - 1, 0))
        hit = (self.keys[i] == k) if len(self.keys) else np.zeros(len(k), bool)
        return np.where(hit, self.rmin[i] if len(self.keys) else np.inf, np.inf), r


def angular_step(xyz: np.ndarray, origin: np.ndarray, sample: int = 20000, seed: int = 0) -> float:
    """Median angular spacing of a station's points, radians.

    Measured in (azimuth, elevation) itself, not on the sphere: a scanner steps
    its azimuth by a constant angle, so that is the spacing of the range image's
    columns at every elevation.  For speed it is measured inside a few
    contiguous azimuth sectors holding ``sample`` points together (all points of
    a sector are kept, so the local density and the spacing are exact).
    """
    from scipy.spatial import cKDTree

    rel = xyz - origin
    r = np.linalg.norm(rel, axis=1)
    el = np.arcsin(np.clip(rel[:, 2] / np.maximum(r, 1e-12), -1, 1))
    az = np.arctan2(rel[:, 1], rel[:, 0])
    n = len(az)
    if n > sample:
        order = np.argsort(az, kind="stable")
        rng = np.random.default_rng(seed)
        chunk = sample // 4
        starts = rng.integers(0, n - chunk, 4)
        sel = np.unique(np.concatenate([order[s0:s0 + chunk] for s0 in starts]))
    else:
        sel = np.arange(n)
    ae = np.stack([az[sel], el[sel]], axis=1)
    d, _ = cKDTree(ae).query(ae, k=2)
    return max(float(np.median(d[:, 1])), 1e-5)


def range_image(xyz: np.ndarray, origin: np.ndarray, step: float | None = None) -> RangeImage:
    """Range image of ``xyz`` seen from ``origin``; ``step`` defaults to 1.5 x the measured spacing."""
    origin = np.asarray(origin, float)
    if step is None:
        step = 1.5 * angular_step(xyz, origin)
    img = RangeImage(origin, float(step), np.zeros(0, np.int64), np.zeros(0))
    k, r = img._key(xyz)
    order = np.argsort(k, kind="stable")
    k, r = k[order], r[order]
    first = np.concatenate([[True], k[1:] != k[:-1]]) if len(k) else np.zeros(0, bool)
    starts = np.flatnonzero(first)
    rmin = np.minimum.reduceat(r, starts) if len(k) else np.zeros(0)
    rel = xyz - origin
    el = np.arcsin(np.clip(rel[:, 2] / np.maximum(np.linalg.norm(rel, axis=1), 1e-12), -1, 1))
    # the field of view actually scanned (the tripod hole below, the data's top)
    el_range = (float(np.percentile(el, 0.05)), float(np.percentile(el, 99.95))) if len(el) else (0, 0)
    return RangeImage(origin, float(step), k[first], rmin, el_range)


def tangent_probes(normals: np.ndarray, axes: np.ndarray | None,
                   directions: np.ndarray) -> np.ndarray:
    """Two unit tangent directions per point, (n, 2, 3).

    With a Manhattan frame they are the two frame axes most orthogonal to the
    normal (so probes run straight across axis-parallel edges); otherwise the
    principal direction and its cross product with the normal.
    """
    if axes is not None:
        c = np.abs(normals @ axes.T)  # (n, 3)
        order = np.argsort(c, axis=1)  # the two smallest first
        return np.stack([axes[order[:, 0]], axes[order[:, 1]]], axis=1)
    t1 = directions - np.einsum("ni,ni->n", directions, normals)[:, None] * normals
    t1 /= np.maximum(np.linalg.norm(t1, axis=1), 1e-12)[:, None]
    t2 = np.cross(normals, t1)
    return np.stack([t1, t2], axis=1)


def boundary_points(
    pts: np.ndarray,
    normals: np.ndarray,
    directions: np.ndarray,
    voxel: float,
    *,
    raw: np.ndarray | None = None,
    raw_tree=None,
    axes: np.ndarray | None = None,
    images: list[RangeImage] | None = None,
    planar: np.ndarray | None = None,
    margin: float | None = None,
    crop: np.ndarray | None = None,
    crop_axes: np.ndarray | None = None,
    crop_margin: float = 1.5,
    max_radius: float = 2.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points of the scanned surfaces.

    For every point and each of its four tangent probe directions ``u``: the
    emptiness radius ``r`` is the voxel, or 1.2 times the raw point spacing a
    station that sees the probe is expected to give there (range x angular step
    / cos incidence) when that is larger; the probe ``q = p + (r + voxel) u``
    is empty when no raw point lies within ``r`` of it.  With range images, a
    probe that no station sees (occluded or outside the field of view) says
    nothing, and probes where even the best station samples coarser than
    ``max_radius`` voxels are skipped.

    Parameters
    ----------
    pts : (n, 3) float64, metres
        Voxel-down-sampled points.
    normals, directions : (n, 3) float64
        PCA normal and principal direction of each point.
    voxel : float, metres
    raw : (m, 3) float64 or None, metres
        The points before down-sampling (default ``pts``).
    raw_tree : scipy.spatial.cKDTree or None
        A kd-tree of ``raw`` already built (saves building it again).
    axes : (3, 3) float64 or None
        Manhattan frame (probe directions).
    images : list of RangeImage or None
        One per station; None skips the visibility tests.
    planar : (n,) bool or None
        Points allowed to be boundary points (e.g. not crease candidates).
    margin : float or None, metres
        Range tolerance of the occlusion test (default ``1.5 * voxel + 0.01``).
    crop : (2, 3) float64 or None, metres
        Box the scan was cropped to, axis-aligned in the frame ``crop_axes``.
    crop_axes : (3, 3) float64 or None
        Rows: axes of the crop's frame (default the identity).
    crop_margin : float, voxels
        Points this close to a face of ``crop`` are not boundary points.
    max_radius : float, voxels

    Returns
    -------
    mask : (n,) bool
    outward : (n, 3) float64
        Direction in which the surface ends (zero where not a boundary).
    """
    from scipy.spatial import cKDTree

    n = len(pts)
    raw = pts if raw is None else np.asarray(raw, float)
    tree = raw_tree if raw_tree is not None else cKDTree(raw)
    tang = tangent_probes(normals, axes, directions)
    cand = _candidates(pts, planar, crop, crop_axes, crop_margin * voxel)
    margin = 1.5 * voxel + 0.01 if margin is None else margin
    mask = np.zeros(n, bool)
    outward = np.zeros((n, 3))
    idx = np.flatnonzero(cand)
    P, N = pts[idx], normals[idx]
    for sign in (1.0, -1.0):
        for j in range(2):
            u_all = sign * tang[idx, j]
            q0 = P + 2.0 * voxel * u_all
            # exact pre-filter: a raw point within one voxel of q0 is within r_e of the
            # final probe for any r_e >= voxel, so only the rest need the full test
            d0, _ = tree.query(q0, k=1, distance_upper_bound=voxel, workers=-1)
            sub = np.flatnonzero(~np.isfinite(d0))
            if len(sub) == 0:
                continue
            u, q0, Ns = u_all[sub], q0[sub], N[sub]
            r_e, ok = _emptiness_radius(q0, Ns, images, margin, voxel, max_radius)
            q = P[sub] + (r_e + voxel)[:, None] * u
            d, _ = tree.query(q, k=1, distance_upper_bound=float(r_e.max()) + 1e-9, workers=-1)
            empty = ok & (d > r_e)
            hit = idx[sub[empty]]
            mask[hit] = True
            outward[hit] += u[empty]
    nrm = np.linalg.norm(outward, axis=1)
    outward[nrm > 0] /= nrm[nrm > 0, None]
    return mask, outward


def _candidates(pts: np.ndarray, planar, crop, crop_axes, w: float) -> np.ndarray:
    """(n,) the points that may be boundary points: ``planar`` ones farther than ``w`` from the crop box faces."""
    n = len(pts)
    cand = np.ones(n, bool) if planar is None else np.asarray(planar, bool).copy()
    if crop is not None:
        # a crop is no edge: drop points near the crop box faces
        lo, hi = np.asarray(crop, float)
        cl = pts if crop_axes is None else pts @ np.asarray(crop_axes, float).T
        cand &= ~((np.abs(cl - lo) < w) | (np.abs(hi - cl) < w)).any(axis=1)
    return cand


def _emptiness_radius(q0: np.ndarray, Ns: np.ndarray, images, margin: float, voxel: float,
                      max_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(radius, usable) of each probe ``q0`` on a surface of normal ``Ns``.

    Without range images the radius is the voxel.  With them: 1.2 times the raw spacing the best
    station seeing the probe gives there; a probe no station sees, or sampled coarser than
    ``max_radius`` voxels, is not usable (its radius then the voxel).
    """
    r_e = np.full(len(q0), voxel)
    ok = np.ones(len(q0), bool)
    if images:
        best = np.full(len(q0), np.inf)
        for img in images:
            rmin, rq = img.lookup(q0)
            seen = img.in_view(q0) & ~(rmin < rq - margin)
            dirs = (q0 - img.origin) / np.maximum(rq, 1e-12)[:, None]
            cos = np.maximum(np.abs(np.einsum("ij,ij->i", dirs, Ns)), 0.26)
            spacing = rq * (img.step / 1.5) / cos
            best = np.where(seen, np.minimum(best, spacing), best)
        r_e = np.maximum(voxel, 1.2 * best)
        ok = np.isfinite(best) & (r_e <= max_radius * voxel)
    return np.where(ok, r_e, voxel), ok
