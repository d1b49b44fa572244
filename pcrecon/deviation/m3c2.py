"""M3C2 point-cloud distances (Lague, Brodu & Leroux 2013), our own code.

For every core point i with unit normal N_i, the points of each cloud inside the
cylinder of radius ``cyl_radius`` (the paper's d/2) and half-length
``max_distance`` whose axis goes through i along N_i are projected on the axis;
the distance is the difference of the mean projections (cloud 2 minus cloud 1),
signed along N_i, and the level of detection at 95 % is
``1.96 * (sqrt(s1^2/n1 + s2^2/n2) + registration_error)``.

Normals come from the caller (the design's exact normals, as seed 003 suggests
for BIM) or from a PCA of cloud 1 within ``normal_radius`` of the core point,
oriented towards ``orientation`` (+Z by default), like py4dgeo.

Neighbourhoods are found by a compiled loop over core points (numba, parallel over
the cores, compiled on first use and cached on disk): each cloud is sorted once into
vertical columns of a 2-D grid about ``cyl_radius`` wide and by z inside a column, so a
cylinder reads, per column its bounding box crosses, one contiguous run of points
between two heights, and tests each of them exactly (``|d|^2 - (d.N)^2 <= r^2`` and
``|d.N| <= max_distance``, both closed, d = point - core point). Counts equal a
brute-force loop over all points; memory is O(n + k), whatever ``chunk``. The
normal estimation walks the same grid with a ball (distance < ``normal_radius``).

Steel members are thin plates: a cylinder through a flange catches both of its
faces, and one through a flange's outer face also reaches the web behind it.
``normals1`` / ``normals2`` with ``normal_cos`` keep only the points whose own
(design) normal agrees with the core normal, and ``labels1`` / ``labels2`` /
``core_labels`` (the design's planar-face ids) only the points of the core
point's own face, so that a flange's top face is compared with itself only.
"""

from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter


@dataclass(frozen=True, eq=False)
class M3C2Result:
    """Per-core-point M3C2 output (NaN where a cylinder holds no point of a cloud).

    Attributes
    ----------
    distance : (k,) float64, metres, signed along ``normals`` (cloud 2 - cloud 1)
    lod : (k,) float64, metres, level of detection at 95 %
    n1, n2 : (k,) int64 points of each cloud in the cylinder
    std1, std2 : (k,) float64 spread of the projections (unbiased), metres
    normals : (k, 3) float64 normals used
    """

    distance: np.ndarray
    lod: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    std1: np.ndarray
    std2: np.ndarray
    normals: np.ndarray

    @property
    def significant(self) -> np.ndarray:
        """(k,) bool: |distance| > lod."""
        with np.errstate(invalid="ignore"):
            return np.abs(self.distance) > self.lod


def _column_grid(cloud: np.ndarray, cell: float):
    """Points sorted into vertical columns of a 2-D grid, and by z inside each column.

    Returns ``(order, start, origin, cell, ny)``: ``cloud[order]`` is the sorted cloud, the
    points of column ``ix * ny + iy`` are rows ``start[col]:start[col + 1]`` of it, with
    increasing z, so the points of one column between two heights are one contiguous run
    (found by bisection). The cell is enlarged when a fine grid over a wide cloud would need
    more than about 4 columns per point (memory stays O(n)); it changes the speed, never the result.
    """
    lo = cloud[:, :2].min(axis=0)
    span = cloud[:, :2].max(axis=0) - lo
    cell = float(cell)
    while np.prod(np.floor(span / cell) + 1) > max(4 * len(cloud), 1 << 16):
        cell *= 2
    nx, ny = (np.floor(span / cell) + 1).astype(np.int64)
    ij = np.floor((cloud[:, :2] - lo) / cell).astype(np.int64)
    # floor() of a coordinate at the far edge can round to the count itself
    ij = np.minimum(ij, [nx - 1, ny - 1])
    col = ij[:, 0] * ny + ij[:, 1]
    order = np.lexsort((cloud[:, 2], col))
    start = np.searchsorted(col[order], np.arange(nx * ny + 1)).astype(np.int64)
    return order, start, lo, cell, int(ny)


_KERNELS: dict = {}
# numba's fallback 'workqueue' threading layer (no OpenMP/TBB) aborts the process when two
# Python threads enter a parallel kernel at once: calls are serialised (each uses all cores)
_KERNEL_LOCK = threading.Lock()


def _launch(run, *args) -> None:
    """Call a compiled loop: one at a time, and without numba's TBB warning.

    numba picks its threading layer at the first parallel call; when an older libtbb is
    loaded (Open3D bundles one, and the deviation workflow imports Open3D) it warns that
    TBB is too old and uses OpenMP instead: nothing for our users to act on.
    """
    with _KERNEL_LOCK, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The TBB threading layer requires")
        run(*args)


def _kernel(name: str):
    """The compiled loop ``"cylinders"`` or ``"spheres"`` (numba, compiled on first use, cached on disk).

    numba is imported here, not at module level, so that ``import pcrecon`` stays light.
    """
    if name in _KERNELS:
        return _KERNELS[name]
    from pcrecon.errors import require

    numba = require("numba", "pcrecon[deviation]")

    _KERNELS.update(cylinders=_cylinders_kernel(numba), spheres=_spheres_kernel(numba))
    return _KERNELS[name]


def _cylinders_kernel(numba):
    """Count, mean and co-moment of the axial distances of the points in each core's cylinder (compiled)."""

    @numba.njit(parallel=True, cache=True, nogil=True)
    def cylinders(P, start, x0, y0, cell, ny, core, nrm, r, h, margin,
                  pn, use_pn, cos_min, lab, clab, use_lab, n_out, mean_out, m2_out):
        nx = (len(start) - 1) // ny
        r2 = r * r
        for i in numba.prange(core.shape[0]):
            cx, cy, cz = core[i, 0], core[i, 1], core[i, 2]
            ux, uy, uz = nrm[i, 0], nrm[i, 1], nrm[i, 2]
            n_out[i] = 0
            mean_out[i] = 0.0
            m2_out[i] = 0.0
            # a NaN normal (estimated from too few points) or core point has an empty cylinder;
            # it must not reach the float -> int conversions below (undefined for NaN)
            if not (np.isfinite(cx + cy + cz) and np.isfinite(ux + uy + uz)):
                continue
            # exact axis-aligned box of the cylinder (plus a sub-micrometre margin against
            # rounding); every point of the cylinder is inside it, the exact test below decides
            ex = h * abs(ux) + r * np.sqrt(max(0.0, 1.0 - ux * ux)) + margin
            ey = h * abs(uy) + r * np.sqrt(max(0.0, 1.0 - uy * uy)) + margin
            ez = h * abs(uz) + r * np.sqrt(max(0.0, 1.0 - uz * uz)) + margin
            ix0 = max(int(np.floor((cx - ex - x0) / cell)), 0)
            ix1 = min(int(np.floor((cx + ex - x0) / cell)), nx - 1)
            iy0 = max(int(np.floor((cy - ey - y0) / cell)), 0)
            iy1 = min(int(np.floor((cy + ey - y0) / cell)), ny - 1)
            zlo, zhi = cz - ez, cz + ez
            cnt = 0
            mean = 0.0
            m2 = 0.0
            for ix in range(ix0, ix1 + 1):
                for iy in range(iy0, iy1 + 1):
                    col = ix * ny + iy
                    a0, b0 = start[col], start[col + 1]
                    # first point of the column at or above zlo (bisection)
                    lo, hi = a0, b0
                    while lo < hi:
                        mid = (lo + hi) // 2
                        if P[mid, 2] < zlo:
                            lo = mid + 1
                        else:
                            hi = mid
                    for j in range(lo, b0):
                        if P[j, 2] > zhi:
                            break
                        dx = P[j, 0] - cx
                        dy = P[j, 1] - cy
                        dz = P[j, 2] - cz
                        # same arithmetic as the brute-force cylinder (tests): d.N, |d|^2 - (d.N)^2
                        a = dx * ux + dy * uy + dz * uz
                        rad2 = dx * dx + dy * dy + dz * dz - a * a
                        if rad2 > r2 or abs(a) > h:
                            continue
                        if use_pn and pn[j, 0] * ux + pn[j, 1] * uy + pn[j, 2] * uz < cos_min:
                            continue
                        if use_lab and lab[j] != clab[i]:
                            continue
                        # Welford: mean and sum of squared deviations in one stable pass
                        cnt += 1
                        delta = a - mean
                        mean += delta / cnt
                        m2 += delta * (a - mean)
            n_out[i] = cnt
            mean_out[i] = mean
            m2_out[i] = m2

    return cylinders


def _spheres_kernel(numba):
    """Count, mean and co-moment matrix of the points in each core's open ball (compiled)."""

    @numba.njit(parallel=True, cache=True, nogil=True)
    def spheres(P, start, x0, y0, cell, ny, core, rad, margin, n_out, mean_out, cov_out):
        # points at distance < rad (strict, like the KD-tree bound this replaced): count, mean,
        # and co-moment matrix sum (p - mean)(p - mean)^T, updated online (Welford)
        nx = (len(start) - 1) // ny
        r2 = rad * rad
        for i in numba.prange(core.shape[0]):
            cx, cy, cz = core[i, 0], core[i, 1], core[i, 2]
            n_out[i] = 0
            for a in range(3):
                mean_out[i, a] = 0.0
                for b in range(3):
                    cov_out[i, a, b] = 0.0
            if not np.isfinite(cx + cy + cz):
                continue
            e = rad + margin
            ix0 = max(int(np.floor((cx - e - x0) / cell)), 0)
            ix1 = min(int(np.floor((cx + e - x0) / cell)), nx - 1)
            iy0 = max(int(np.floor((cy - e - y0) / cell)), 0)
            iy1 = min(int(np.floor((cy + e - y0) / cell)), ny - 1)
            zlo, zhi = cz - e, cz + e
            cnt = 0
            mx = my = mz = 0.0
            cxx = cxy = cxz = cyy = cyz = czz = 0.0
            for ix in range(ix0, ix1 + 1):
                for iy in range(iy0, iy1 + 1):
                    col = ix * ny + iy
                    lo, hi = start[col], start[col + 1]
                    b0 = hi
                    while lo < hi:
                        mid = (lo + hi) // 2
                        if P[mid, 2] < zlo:
                            lo = mid + 1
                        else:
                            hi = mid
                    for j in range(lo, b0):
                        pz = P[j, 2]
                        if pz > zhi:
                            break
                        px, py = P[j, 0], P[j, 1]
                        dx, dy, dz = px - cx, py - cy, pz - cz
                        if dx * dx + dy * dy + dz * dz >= r2:
                            continue
                        cnt += 1
                        ex, ey, ez = px - mx, py - my, pz - mz
                        mx += ex / cnt
                        my += ey / cnt
                        mz += ez / cnt
                        fx, fy, fz = px - mx, py - my, pz - mz
                        cxx += ex * fx
                        cxy += ex * fy
                        cxz += ex * fz
                        cyy += ey * fy
                        cyz += ey * fz
                        czz += ez * fz
            n_out[i] = cnt
            mean_out[i, 0], mean_out[i, 1], mean_out[i, 2] = mx, my, mz
            cov_out[i, 0, 0], cov_out[i, 1, 1], cov_out[i, 2, 2] = cxx, cyy, czz
            cov_out[i, 0, 1] = cov_out[i, 1, 0] = cxy
            cov_out[i, 0, 2] = cov_out[i, 2, 0] = cxz
            cov_out[i, 1, 2] = cov_out[i, 2, 1] = cyz

    return spheres


def _as_int_labels(*arrays):
    """The label arrays as int64, mapped through their common set of values when not integers."""
    arrays = [np.asarray(a) for a in arrays]
    if all(np.issubdtype(a.dtype, np.integer) for a in arrays):
        return [np.ascontiguousarray(a, dtype=np.int64) for a in arrays]
    _, inv = np.unique(np.concatenate([a.ravel() for a in arrays]), return_inverse=True)
    return np.split(inv.astype(np.int64), np.cumsum([a.size for a in arrays])[:-1])


def _margin(cloud, core, reach):
    """Widening of a search box that covers the rounding of box bounds and cell indices, metres.

    Coordinates are metres of local frames (|x| < 1e5): 1e-7 m is far above their rounding;
    the box only selects candidates, the exact test decides.
    """
    scale = sum(float(np.max(np.abs(a), initial=0.0, where=np.isfinite(a))) for a in (cloud, core)) + reach
    return 1e-7 + 4 * np.finfo(np.float64).eps * scale


def _cylinder_stats(cloud, core, normals, r, h, pn, cos_min, lab, clab, chunk):
    """(n, mean, m2) of the axial coordinates of the points of ``cloud`` in every cylinder."""
    cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    # a point with a NaN coordinate is in no cylinder (every comparison with it is false)
    finite = np.isfinite(cloud).all(axis=1)
    if not finite.all():
        cloud = cloud[finite]
        pn = None if pn is None else np.asarray(pn)[finite]
        lab = None if lab is None else lab[finite]
    k = len(core)
    n = np.zeros(k, np.int64)
    mean = np.zeros(k)
    m2 = np.zeros(k)
    if len(cloud) == 0 or k == 0:
        return n, mean, m2
    # columns about as wide as the cylinder: a cylinder crosses few of them, and few points
    # outside it are read
    order, start, lo, cell, ny = _column_grid(cloud, max(r, 1e-3))
    P = np.ascontiguousarray(cloud[order])
    use_pn = pn is not None
    pn = np.ascontiguousarray(np.asarray(pn, dtype=np.float64)[order]) if use_pn else np.zeros((1, 3))
    use_lab = lab is not None and clab is not None
    lab = np.ascontiguousarray(lab[order]) if use_lab else np.zeros(1, np.int64)
    clab = clab if use_lab else np.zeros(1, np.int64)
    margin = _margin(cloud, core, r + h)
    run = _kernel("cylinders")
    for s in range(0, k, chunk):
        e = min(s + chunk, k)
        _launch(run, P, start, float(lo[0]), float(lo[1]), float(cell), ny, core[s:e], normals[s:e], float(r),
                float(h), margin, pn, use_pn, float(cos_min), lab, clab[s:e] if use_lab else clab, use_lab,
                n[s:e], mean[s:e], m2[s:e])
    return n, mean, m2


def estimate_normals(cloud: np.ndarray, core: np.ndarray, radius: float,
                     orientation=(0.0, 0.0, 1.0), chunk: int = 20000) -> np.ndarray:
    """PCA normals of ``cloud`` within ``radius`` of every core point, oriented to ``orientation``.

    Parameters
    ----------
    cloud : (n, 3) float64 metres
    core : (k, 3) float64 metres
    radius : neighbourhood radius, metres; points at distance < radius (strict) are used
    orientation : (3,) the normals point to its side (dot product >= 0)
    chunk : core points per call of the compiled loop; never changes a result

    Returns
    -------
    (k, 3) float64 unit normals (eigenvector of the smallest eigenvalue of the neighbourhood's
    covariance); rows with fewer than 3 neighbours, or a NaN core point, are NaN.
    """
    cloud = np.ascontiguousarray(cloud, dtype=np.float64).reshape(-1, 3)
    cloud = cloud[np.isfinite(cloud).all(axis=1)]  # a NaN point is in no neighbourhood
    core = np.ascontiguousarray(core, dtype=np.float64).reshape(-1, 3)
    if not radius > 0:
        raise InvalidParameter(f"normal radius must be > 0 m, got {radius}")
    k = len(core)
    n = np.zeros(k, np.int64)
    C = np.zeros((k, 3, 3))
    if len(cloud) and k:
        order, start, lo, cell, ny = _column_grid(cloud, radius)
        P = np.ascontiguousarray(cloud[order])
        mu = np.zeros((k, 3))
        margin = _margin(cloud, core, radius)
        run = _kernel("spheres")
        chunk = max(int(chunk), 1)
        for s in range(0, k, chunk):
            e = min(s + chunk, k)
            _launch(run, P, start, float(lo[0]), float(lo[1]), float(cell), ny, core[s:e], float(radius), margin,
                    n[s:e], mu[s:e], C[s:e])
    ok = n >= 3
    C[~ok] = np.eye(3)
    _, V = np.linalg.eigh(C)
    nrm = V[:, :, 0]
    o = np.asarray(orientation, dtype=np.float64)
    nrm[nrm @ o < 0] *= -1
    nrm[~ok] = np.nan
    return nrm


def m3c2(cloud1: np.ndarray, cloud2: np.ndarray, core: np.ndarray, *, cyl_radius: float,
         max_distance: float, normals: np.ndarray | None = None, normal_radius: float | None = None,
         registration_error: float = 0.0, orientation=(0.0, 0.0, 1.0),
         normals1: np.ndarray | None = None, normals2: np.ndarray | None = None,
         normal_cos: float = 0.8, labels1: np.ndarray | None = None,
         labels2: np.ndarray | None = None, core_labels: np.ndarray | None = None,
         chunk: int = 20000) -> M3C2Result:
    """M3C2 distances from ``cloud1`` to ``cloud2`` at ``core`` points.

    Parameters
    ----------
    cloud1, cloud2 : (n1, 3), (n2, 3) float64 metres (reference, compared)
    core : (k, 3) float64 core points
    cyl_radius : cylinder radius (projection scale d / 2), metres
    max_distance : cylinder half-length, metres
    normals : (k, 3) core normals; when None they are estimated from ``cloud1`` at ``normal_radius``
    registration_error : added to the level of detection, metres
    normals1, normals2 : optional per-point normals of the clouds; when given, only the points
        whose normal has a dot product >= ``normal_cos`` with the core normal are used
    labels1, labels2, core_labels : optional integer labels (e.g. the design's planar-face id
        of each point); when given, only points with the core point's label are used
    chunk : core points per call of the compiled loop (and per normal-estimation batch);
        it bounds the normal estimation's memory and never changes a result

    Returns
    -------
    M3C2Result
        per core point; a core point or normal with a NaN gets empty cylinders (NaN distance).

    Notes
    -----
    The first call in a fresh environment compiles the loop (about 2-3 s, numba); later
    processes load it from numba's on-disk cache (about 0.5 s including ``import numba``).
    """
    if cyl_radius <= 0 or max_distance <= 0:
        raise InvalidParameter(f"cyl_radius and max_distance must be > 0 m, got {cyl_radius}, {max_distance}")
    core = np.ascontiguousarray(core, dtype=np.float64).reshape(-1, 3)
    if normals is None:
        if normal_radius is None:
            raise InvalidParameter("give either core normals or a normal_radius to estimate them")
        normals = estimate_normals(cloud1, core, normal_radius, orientation, chunk)
    normals = np.asarray(normals, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):  # a zero normal becomes NaN: empty cylinder
        normals = np.ascontiguousarray(normals / np.linalg.norm(normals, axis=1, keepdims=True))
    chunk = max(int(chunk), 1)
    cloud1 = np.asarray(cloud1, dtype=np.float64).reshape(-1, 3)
    cloud2 = np.asarray(cloud2, dtype=np.float64).reshape(-1, 3)
    # the compiled loop does no bounds checks: a mis-sized array must be refused here
    k = len(core)
    for name, a, rows in (("normals", normals, k), ("normals1", normals1, len(cloud1)),
                          ("normals2", normals2, len(cloud2)), ("labels1", labels1, len(cloud1)),
                          ("labels2", labels2, len(cloud2)), ("core_labels", core_labels, k)):
        if a is None:
            continue
        shape = np.shape(a)
        want = (rows, 3) if name.startswith("normals") else (rows,)
        if shape != want:
            raise InvalidParameter(f"{name} must have shape {want}, got {shape}")
    lab1 = lab2 = clab = None
    if core_labels is not None:
        given = [a for a in (labels1, labels2) if a is not None]
        mapped = _as_int_labels(core_labels, *given)
        clab = mapped.pop(0)
        lab1 = mapped.pop(0) if labels1 is not None else None
        lab2 = mapped.pop(0) if labels2 is not None else None
    res = []
    for cloud, pn, lab in ((cloud1, normals1, lab1), (cloud2, normals2, lab2)):
        n, mean, m2 = _cylinder_stats(cloud, core, normals, float(cyl_radius), float(max_distance),
                                      pn, normal_cos, lab, clab, chunk)
        with np.errstate(invalid="ignore", divide="ignore"):
            var = m2 / (n - 1)
        mean[n == 0] = np.nan
        var[n < 2] = np.nan
        res.append((n, mean, var))
    (n1, m1, v1), (n2, m2_, v2) = res
    dist = m2_ - m1
    with np.errstate(invalid="ignore", divide="ignore"):
        lod = 1.96 * (np.sqrt(v1 / n1 + v2 / n2) + registration_error)
    return M3C2Result(dist, lod, n1, n2, np.sqrt(v1), np.sqrt(v2), normals)
