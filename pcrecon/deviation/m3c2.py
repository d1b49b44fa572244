"""M3C2 point-cloud distances (Lague, Brodu & Leroux 2013), vectorised, our own code.

For every core point i with unit normal N_i, the points of each cloud inside the
cylinder of radius ``cyl_radius`` (the paper's d/2) and half-length
``max_distance`` whose axis goes through i along N_i are projected on the axis;
the distance is the difference of the mean projections (cloud 2 minus cloud 1),
signed along N_i, and the level of detection at 95 % is
``1.96 * (sqrt(s1^2/n1 + s2^2/n2) + registration_error)``.

Normals come from the caller (the design's exact normals, as seed 003 suggests
for BIM) or from a PCA of cloud 1 within ``normal_radius`` of the core point,
oriented towards ``orientation`` (+Z by default), like py4dgeo.

Neighbourhoods are found with bounded k-NN KD-tree queries per chunk of core
points (a stack of small spheres covering the cylinder, exact: full rows are
re-queried with a larger k) and aggregated with ``bincount``, so there is no
Python loop over core points.

Steel members are thin plates: a cylinder through a flange catches both of its
faces, and one through a flange's outer face also reaches the web behind it.
``normals1`` / ``normals2`` with ``normal_cos`` keep only the points whose own
(design) normal agrees with the core normal, and ``labels1`` / ``labels2`` /
``core_labels`` (the design's planar-face ids) only the points of the core
point's own face, so that a flange's top face is compared with itself only.
"""

from __future__ import annotations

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


def _pairs(tree_pts, centres: np.ndarray, radius: float, k: int = 24):
    """All (centre, point) pairs closer than ``radius``: exact, via k-NN queries.

    A k-nearest query with a distance bound runs in C on all cores (``workers=-1``)
    and returns dense arrays; rows whose k-th neighbour is still inside the
    sphere are queried again with a larger k, so no neighbour is ever dropped.
    """
    rows = np.arange(len(centres))
    out_c, out_p = [], []
    while len(rows):
        kk = min(k, tree_pts.n)
        d, i = tree_pts.query(centres[rows], k=kk, distance_upper_bound=radius, workers=-1)
        d, i = d.reshape(len(rows), kk), i.reshape(len(rows), kk)
        full = np.isfinite(d[:, -1]) if kk < tree_pts.n else np.zeros(len(rows), bool)
        done = ~full
        r, c = np.nonzero(np.isfinite(d[done]))
        out_c.append(rows[done][r])
        out_p.append(i[done][r, c])
        rows = rows[full]
        k *= 4
    return np.concatenate(out_c).astype(np.int64), np.concatenate(out_p).astype(np.int64)


def _occupancy(cloud: np.ndarray, rho: float):
    """Function telling, for centres (k, 3), whether a sphere of radius ``rho`` there may hold points."""
    cell = float(rho)
    origin = cloud.min(axis=0) - 2 * cell
    k = np.floor((cloud - origin) / cell).astype(np.int64)
    k = np.unique(k, axis=0)
    r = np.arange(-1, 2)
    off = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    kk = (k[:, None, :] + off[None]).reshape(-1, 3)
    dims = kk.max(axis=0) + 2

    def pack(a):
        return (a[:, 0] * dims[1] + a[:, 1]) * dims[2] + a[:, 2]

    keys = np.unique(pack(kk))

    def occupied(centres: np.ndarray) -> np.ndarray:
        q = np.floor((centres - origin) / cell).astype(np.int64)
        inside = np.all((q >= 0) & (q < dims), axis=1)
        pk = pack(np.clip(q, 0, dims - 1))
        pos = np.clip(np.searchsorted(keys, pk), 0, len(keys) - 1)
        return inside & (keys[pos] == pk)

    return occupied


def estimate_normals(cloud: np.ndarray, core: np.ndarray, radius: float,
                     orientation=(0.0, 0.0, 1.0), chunk: int = 20000) -> np.ndarray:
    """PCA normals of ``cloud`` within ``radius`` of every core point, oriented to ``orientation``.

    Returns (k, 3) float64; rows with fewer than 3 neighbours are NaN.
    """
    from scipy.spatial import cKDTree

    cloud = np.asarray(cloud, dtype=np.float64)
    core = np.asarray(core, dtype=np.float64)
    tp = cKDTree(cloud)
    out = np.full((len(core), 3), np.nan)
    for s in range(0, len(core), chunk):
        c = core[s:s + chunk]
        ci, pj = _pairs(tp, c, radius)
        k = len(c)
        n = np.bincount(ci, minlength=k).astype(np.float64)
        P = cloud[pj]
        mu = np.stack([np.bincount(ci, P[:, a], k) for a in range(3)], axis=1) / np.maximum(n, 1)[:, None]
        d = P - mu[ci]
        C = np.empty((k, 3, 3))
        for a in range(3):
            for b in range(a, 3):
                C[:, a, b] = C[:, b, a] = np.bincount(ci, d[:, a] * d[:, b], k)
        ok = n >= 3
        C[~ok] = np.eye(3)
        _, V = np.linalg.eigh(C)
        nrm = V[:, :, 0]
        o = np.asarray(orientation, dtype=np.float64)
        nrm[nrm @ o < 0] *= -1
        nrm[~ok] = np.nan
        out[s:s + chunk] = nrm
    return out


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
    """
    from scipy.spatial import cKDTree

    if cyl_radius <= 0 or max_distance <= 0:
        raise InvalidParameter(f"cyl_radius and max_distance must be > 0 m, got {cyl_radius}, {max_distance}")
    core = np.asarray(core, dtype=np.float64)
    if normals is None:
        if normal_radius is None:
            raise InvalidParameter("give either core normals or a normal_radius to estimate them")
        normals = estimate_normals(cloud1, core, normal_radius, orientation, chunk)
    normals = np.asarray(normals, dtype=np.float64)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    k = len(core)
    # The cylinder is covered by a stack of small spheres along the axis:
    # sphere j catches the points whose axial coordinate falls in its slab, so each point is
    # counted once, and a long thin cylinder costs about what its own volume holds instead of
    # a sphere of radius max_distance around every core point.
    # an odd number of slabs, each at most 3 radii thick, tiling [-max_distance, max_distance]
    n_odd = int(np.ceil(2 * max_distance / (3 * cyl_radius)))
    n_odd += 1 - n_odd % 2
    step = 2 * float(max_distance) / n_odd
    nslab = n_odd // 2
    rho = float(np.hypot(cyl_radius, step / 2)) * (1 + 1e-9)
    res = {}
    use_labels = core_labels is not None
    for cloud, pn, lab in ((cloud1, normals1, labels1), (cloud2, normals2, labels2)):
        cloud = np.asarray(cloud, dtype=np.float64)
        tp = cKDTree(cloud)
        # most spheres of a stack lie in empty space (only those near the surface hold points):
        # a dilated voxel occupancy of the cloud tells which ones are worth a KD-tree query
        occupied = _occupancy(cloud, rho)
        n = np.zeros(k, np.int64)
        s1 = np.zeros(k)
        s2 = np.zeros(k)
        for s in range(0, k, chunk):
            c, N = core[s:s + chunk], normals[s:s + chunk]
            kk = len(c)
            for j in range(-nslab, nslab + 1):
                centres = c + (j * step) * N
                live = np.flatnonzero(occupied(centres))
                if not len(live):
                    continue
                ci, pj = _pairs(tp, centres[live], rho)
                ci = live[ci]
                if not len(ci):
                    continue
                d = cloud[pj] - c[ci]
                a = np.einsum("ij,ij->i", d, N[ci])
                rad2 = np.einsum("ij,ij->i", d, d) - a * a
                inside = (rad2 <= cyl_radius ** 2) & (np.abs(a) <= max_distance)
                inside &= np.abs(a - j * step) <= step / 2
                if j > -nslab:  # half-open slabs: a point on a slab boundary belongs to one slab only
                    inside &= a - j * step > -step / 2
                if pn is not None:
                    inside &= np.einsum("ij,ij->i", np.asarray(pn)[pj], N[ci]) >= normal_cos
                if use_labels and lab is not None:
                    inside &= np.asarray(lab)[pj] == np.asarray(core_labels)[s:s + kk][ci]
                ci, a = ci[inside], a[inside]
                n[s:s + kk] += np.bincount(ci, minlength=kk)
                s1[s:s + kk] += np.bincount(ci, a, kk)
                s2[s:s + kk] += np.bincount(ci, a * a, kk)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = s1 / n
            var = np.maximum(s2 - n * mean ** 2, 0) / (n - 1)
        mean[n == 0] = np.nan
        var[n < 2] = np.nan
        res[len(res)] = (n, mean, var)
    (n1, m1, v1), (n2, m2, v2) = res[0], res[1]
    dist = m2 - m1
    with np.errstate(invalid="ignore", divide="ignore"):
        lod = 1.96 * (np.sqrt(v1 / n1 + v2 / n2) + registration_error)
    return M3C2Result(dist, lod, n1, n2, np.sqrt(v1), np.sqrt(v2), normals)
