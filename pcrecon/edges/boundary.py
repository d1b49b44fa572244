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
* sparse sampling far from the stations: the station's ray through ``q`` did
  return a point at ``q``'s range, so the surface is there.

Both tests read a spherical range image per station (minimum range per
angular bin, bins of 1.5 times the station's measured angular step).  When the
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
    columns at every elevation.
    """
    from scipy.spatial import cKDTree

    rel = xyz - origin
    r = np.linalg.norm(rel, axis=1)
    el = np.arcsin(np.clip(rel[:, 2] / np.maximum(r, 1e-12), -1, 1))
    az = np.arctan2(rel[:, 1], rel[:, 0])
    ae = np.stack([az, el], axis=1)
    rng = np.random.default_rng(seed)
    sel = np.arange(len(ae)) if len(ae) <= sample else rng.choice(len(ae), sample, replace=False)
    d, _ = cKDTree(ae).query(ae[sel], k=2, workers=-1)
    return max(float(np.median(d[:, 1])), 1e-5)


def range_image(xyz: np.ndarray, origin: np.ndarray, step: float | None = None) -> RangeImage:
    """Range image of ``xyz`` seen from ``origin``; ``step`` defaults to 1.5 x the measured spacing."""
    origin = np.asarray(origin, float)
    if step is None:
        step = 1.5 * angular_step(xyz, origin)
    img = RangeImage(origin, float(step), np.zeros(0, np.int64), np.zeros(0))
    k, r = img._key(xyz)
    order = np.lexsort((r, k))
    k, r = k[order], r[order]
    first = np.concatenate([[True], k[1:] != k[:-1]]) if len(k) else np.zeros(0, bool)
    rel = xyz - origin
    el = np.arcsin(np.clip(rel[:, 2] / np.maximum(np.linalg.norm(rel, axis=1), 1e-12), -1, 1))
    # the field of view actually scanned (the tripod hole below, the data's top)
    el_range = (float(np.percentile(el, 0.05)), float(np.percentile(el, 99.95))) if len(el) else (0, 0)
    return RangeImage(origin, float(step), k[first], r[first], el_range)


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
    axes: np.ndarray | None = None,
    images: list[RangeImage] | None = None,
    planar: np.ndarray | None = None,
    delta: float = 2.0,
    radius: float = 1.0,
    margin: float | None = None,
    crop: np.ndarray | None = None,
    crop_margin: float = 1.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points of the scanned surfaces.

    Parameters
    ----------
    pts : (n, 3) float64, metres
        Voxel-down-sampled points.
    normals, directions : (n, 3) float64
        PCA normal and principal direction of each point.
    voxel : float, metres
    axes : (3, 3) float64 or None
        Manhattan frame (probe directions, and the bounding box of the scan).
    images : list of RangeImage or None
        One per station; None skips the occlusion and sparse-sampling tests.
    planar : (n,) bool or None
        Points allowed to be boundary points (e.g. not crease candidates).
    delta, radius : float, voxels
        Probe step and the emptiness radius around the probe.
    margin : float or None, metres
        Range tolerance of the occlusion test (default ``1.5 * voxel + 0.01``).
    crop : (2, 3) float64 or None, metres
        Axis-aligned box the scan was cropped to.
    crop_margin : float, voxels
        Points this close to a face of ``crop`` are not boundary points.

    Returns
    -------
    mask : (n,) bool
    outward : (n, 3) float64
        Direction in which the surface ends (zero where not a boundary).
    """
    from scipy.spatial import cKDTree

    n = len(pts)
    tree = cKDTree(pts)
    tang = tangent_probes(normals, axes, directions)
    cand = np.ones(n, bool) if planar is None else np.asarray(planar, bool).copy()
    if crop is not None:
        # a crop is no edge: drop points near the crop box faces
        lo, hi = np.asarray(crop, float)
        w = crop_margin * voxel
        cand &= ~((np.abs(pts - lo) < w) | (np.abs(hi - pts) < w)).any(axis=1)
    margin = 1.5 * voxel + 0.01 if margin is None else margin
    mask = np.zeros(n, bool)
    outward = np.zeros((n, 3))
    idx = np.flatnonzero(cand)
    for sign in (1.0, -1.0):
        for j in range(2):
            u = sign * tang[idx, j]
            q = pts[idx] + delta * voxel * u
            d, _ = tree.query(q, k=1, distance_upper_bound=radius * voxel, workers=-1)
            empty = ~np.isfinite(d)
            if images:
                sub = np.flatnonzero(empty)
                qs = q[sub]
                real = np.zeros(len(sub), bool)
                for img in images:
                    rmin, rq = img.lookup(qs)
                    occluded = rmin < rq - margin
                    # a return at q's own range (within a voxel and the bin's extent)
                    present = np.abs(rmin - rq) <= voxel + 1.5 * img.step * rq
                    real |= ~occluded & ~present & img.in_view(qs)
                ok = np.zeros(len(idx), bool)
                ok[sub[real]] = True
                empty = ok
            hit = idx[empty]
            mask[hit] = True
            outward[hit] += u[empty]
    nrm = np.linalg.norm(outward, axis=1)
    outward[nrm > 0] /= nrm[nrm > 0, None]
    return mask, outward
