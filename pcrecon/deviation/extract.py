"""Target extraction (seed 003, section 2.3): keep scan points in cells the design occupies.

The paper builds an octree on both registered clouds and keeps the scan points
whose leaf cell also holds design points (0.2 m leaves for a 25 m skylight).
A uniform voxel hash at the leaf size gives the same cells; we also accept the
26 neighbours of an occupied cell (``dilate=1``) so that members displaced by
up to a cell are not cut away before their deviation is measured.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.geometry.grids import fits, pack, voxel_keys


def occupied_mask(scan: np.ndarray, design: np.ndarray, cell: float = 0.2, dilate: int = 1) -> np.ndarray:
    """Boolean mask of the scan points that fall in (or next to) a cell holding design points.

    Parameters
    ----------
    scan : (n, 3) scan points in the design frame, metres
    design : (m, 3) as-designed points, metres
    cell : leaf size, metres (the paper used 0.2 m and 3.0 m)
    dilate : also accept cells up to this many cells away from an occupied one
    """
    if cell <= 0:
        raise InvalidParameter(f"extraction cell size must be > 0 m, got {cell}")
    origin = np.floor(design.min(axis=0) / cell) * cell - 4 * cell
    kd = voxel_keys(design, cell, origin)
    if dilate > 0:
        r = np.arange(-dilate, dilate + 1)
        off = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
        kd = np.unique(kd, axis=0)
        kd = (kd[:, None, :] + off[None]).reshape(-1, 3)
    occ = np.unique(pack(kd))  # a design wider than 2^20 cells raises (no silent clipping)
    ks = voxel_keys(scan, cell, origin)
    near = fits(ks)  # scan points beyond the key range are far from every design cell
    out = np.zeros(len(ks), dtype=bool)
    if near.any():
        kp = pack(ks[near])
        pos = np.clip(np.searchsorted(occ, kp), 0, len(occ) - 1)
        out[near] = occ[pos] == kp
    return out


def front_facing(normals: np.ndarray, points: np.ndarray, origin: np.ndarray | None = None,
                 stations: np.ndarray | None = None, min_cos: float = 0.0) -> np.ndarray:
    """Whether a design surface can have produced each scan point: its outward normal faces the scanner.

    A scanner only records surfaces turned towards it (``n . (station - p) > 0``).  The
    two faces of a plate are parallel and a plate thickness apart, so a point of the
    visible face of a plate moved by more than half its thickness lies nearer the
    *other* face; that face looks away from the station and is ruled out here.  So is
    the back of a member for clutter standing behind it.

    Parameters
    ----------
    normals : (n, 3) or (n, K, 3) outward unit normals of candidate surfaces per point
    points : (n, 3) scan points, same frame as the stations, metres
    origin : optional (n, 3) the station each point was scanned from; rows of NaN = unknown
    stations : optional (k, 3) every station; a point without an origin may have come from
        any of them (the test is then "faces at least one station", weaker but still useful:
        with every station near the ground the top face of a high flange faces none)
    min_cos : the cosine between normal and the direction to the station must exceed this

    Returns
    -------
    ok : (n,) or (n, K) bool; all True where nothing is known about the station
    """
    nrm = normals[:, None, :] if normals.ndim == 2 else normals
    ok = np.ones(nrm.shape[:2], bool)
    known = np.zeros(len(points), bool)
    if origin is not None:
        known = np.isfinite(origin).all(axis=1)
        if known.any():
            v = origin[known] - points[known]
            v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
            ok[known] = np.einsum("nkj,nj->nk", nrm[known], v) > min_cos
    if stations is not None and len(stations) and not known.all():
        rest = np.flatnonzero(~known)
        anyf = np.zeros((len(rest), nrm.shape[1]), bool)
        for s in np.asarray(stations, float).reshape(-1, 3):
            v = s - points[rest]
            v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
            anyf |= np.einsum("nkj,nj->nk", nrm[rest], v) > min_cos
        ok[rest] = anyf
    return ok[:, 0] if normals.ndim == 2 else ok


def nearest_surface(tree, normals: np.ndarray, q: np.ndarray, max_dist: float, k: int = 8,
                    element: np.ndarray | None = None, want: np.ndarray | None = None,
                    origin: np.ndarray | None = None, stations: np.ndarray | None = None,
                    max_offset: float | None = None):
    """Design sample on the surface nearest to each point, by point-to-plane distance.

    The nearest design *sample* can lie on the far face of a thin plate (an 8 mm
    flat bar sampled every 2 cm): among the ``k`` nearest samples within
    ``max_dist`` we take the one whose tangent plane passes closest to the point,
    and, when the scanner positions are known, only among the surfaces facing the
    scanner (:func:`front_facing`).

    Parameters
    ----------
    tree : cKDTree of the design samples; normals : (m, 3) their normals
    q : (n, 3) points; max_dist : metres
    element, want : optional (m,) element of each sample and (n,) wanted element per point
    origin, stations : optional scanner positions, see :func:`front_facing` (same frame as ``q``)
    max_offset : optional metres; a sample counts only when the point lies within this distance
        of it *along* its tangent plane.  The plane of a face extends past the face: without this
        a sheet standing 15 mm behind a beam is "5 cm under the beam's bottom face"

    Returns
    -------
    idx : (n,) int64 sample index (len(samples) where none is within reach)
    dist : (n,) float64 point-to-plane distance (inf where none)
    """
    m = len(normals)
    d, i = tree.query(q, k=k, distance_upper_bound=max_dist)
    if k == 1:
        d, i = d[:, None], i[:, None]
    ok = np.isfinite(d)
    ic = np.minimum(i, m - 1)
    if element is not None and want is not None:
        ok &= element[ic] == want[:, None]
    if origin is not None or stations is not None:
        ok &= front_facing(normals[ic], q, origin, stations)
    dv = q[:, None, :] - tree.data[ic]
    pl = np.abs(np.einsum("nkj,nkj->nk", dv, normals[ic]))
    if max_offset is not None:
        ok &= np.einsum("nkj,nkj->nk", dv, dv) - pl * pl <= max_offset * max_offset
    pl = np.where(ok, pl, np.inf)
    j = np.argmin(pl, axis=1)
    best = pl[np.arange(len(q)), j]
    idx = np.where(np.isfinite(best), ic[np.arange(len(q)), j], m)
    return idx, best
