"""Coarse scan -> design alignment of a levelled-ish scan: vertical, yaw, then translation.

A building's design has +Z up, and a terrestrial or mobile scanner's frame is within a few
degrees of level (unlevelled tripods, mobile rigs: up to about 5 degrees).  Steel has many
faces whose normals are vertical (flanges, the ground) or horizontal (webs, column faces), so
the scan's vertical is found from its normals alone, without any match to the design
(:func:`estimate_vertical`).  What remains is one rotation angle and a translation:

- yaw candidates from the circular cross-correlation of the horizontal normals' directions
  in the scan and in the design (:func:`yaw_candidates`), each also turned by 180 degrees;
- for every candidate, the translation that puts most occupied scan voxels on occupied design
  voxels: a 3D cross-correlation of the two occupancy grids by FFT (:func:`translation_peaks`),
  which holds for any offset (kilometres) and needs no features, so repetitive members and
  unbuilt parts do not mislead it the way feature matches do;
- the best candidates refined by point-to-plane ICP on the coarse voxels and scored by the
  fraction of scan voxels near the design (LCP).

:func:`level_yaw_search` returns the candidates ranked, so that the caller can tell a unique
answer from an ambiguous one (two poses metres apart explaining the scan as well: a scan of
one of several identical bays).

Parameters (reason):

=====================  ========  ================================================================
``CONE_DEG``           10        search cone around the scan's z for the vertical: tilt up to 5
                                 deg plus the scatter of normals estimated on 10 cm voxels
``CONES``              10,5,3,2  shrinking cones of the vertical's refinement (deg)
``YAW_BIN_DEG``        0.25      histogram bin of the horizontal normal directions
``MAX_GRID``           160       cells of the occupancy grid along its longest axis: FFT cost
                                 stays ~1 s per candidate on a building of 100 m
=====================  ========  ================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CONE_DEG = 10.0
CONES = (10.0, 5.0, 3.0, 2.0)
YAW_BIN_DEG = 0.25
MAX_GRID = 160


@dataclass(frozen=True)
class CoarseCandidate:
    """One pose of :func:`level_yaw_search`.

    transform : (4, 4) scan -> design (centred frames); fitness : fraction of the scan's coarse
    voxels within ``1.5 voxel`` of the design after the ICP refinement; yaw : radians;
    correlation : the occupancy overlap (share of the scan's occupied cells) before refinement
    """

    transform: np.ndarray
    fitness: float
    yaw: float
    correlation: float


def _rotation_to(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector ``u`` to unit vector ``v``, (3, 3)."""
    w = np.cross(u, v)
    s, c = np.linalg.norm(w), float(u @ v)
    if s < 1e-12:
        return np.eye(3)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / s
    return np.eye(3) + s * K + (1 - c) * K @ K


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def estimate_vertical(normals: np.ndarray, cone_deg: float = CONE_DEG) -> tuple[np.ndarray, float, float]:
    """The scan's up direction from its unit normals, assumed within ``cone_deg`` of +z.

    ``u`` maximises the sum of (n.u)^2 over the normals near u (flanges, ground) minus that over
    the normals near the plane perpendicular to u (webs, column faces), with shrinking cones.

    Returns
    -------
    u : (3,) unit vector, z > 0; share_vertical, share_horizontal : fractions of the normals
        within 2 degrees of u / of its perpendicular plane (evidence: both are needed)
    """
    n = np.asarray(normals, dtype=np.float64)
    u = np.array([0.0, 0.0, 1.0])
    for cone in (cone_deg,) + tuple(c for c in CONES if c < cone_deg):
        d = n @ u
        vert = np.abs(d) > np.cos(np.deg2rad(cone))
        hor = np.abs(d) < np.sin(np.deg2rad(cone))
        if vert.sum() < 10 or hor.sum() < 10:
            break
        M = n[vert].T @ n[vert] / vert.sum() - n[hor].T @ n[hor] / hor.sum()
        u = np.linalg.eigh(M)[1][:, -1]
        u = u if u[2] > 0 else -u
    d = np.abs(n @ u)
    return u, float(np.mean(d > np.cos(np.deg2rad(2)))), float(np.mean(d < np.sin(np.deg2rad(2))))


def _yaw_histogram(normals: np.ndarray, nbins: int) -> np.ndarray:
    """Histogram of the horizontal normals' directions modulo 180 degrees (a web's two faces
    count alike), smoothed over +-1 bin."""
    hor = np.abs(normals[:, 2]) < np.sin(np.deg2rad(CONES[-1] * 2))
    a = np.mod(np.arctan2(normals[hor, 1], normals[hor, 0]), np.pi)
    h = np.bincount(np.minimum((a / np.pi * nbins).astype(np.int64), nbins - 1), minlength=nbins).astype(float)
    return (np.roll(h, -1) + 2 * h + np.roll(h, 1)) / 4


def yaw_candidates(scan_normals: np.ndarray, design_normals: np.ndarray, k: int = 4) -> np.ndarray:
    """Up to ``k`` yaw angles (radians, in [0, pi)) that turn the levelled scan's horizontal
    normal directions onto the design's, best first (peaks of their circular cross-correlation,
    refined to a fraction of a bin); each also holds turned by pi."""
    nb = int(round(180 / YAW_BIN_DEG))
    hs, hd = _yaw_histogram(scan_normals, nb), _yaw_histogram(design_normals, nb)
    # c[j] = sum_i hs[i] hd[i + j]: turning the scan by j bins
    c = np.real(np.fft.ifft(np.conj(np.fft.fft(hs)) * np.fft.fft(hd)))
    out = []
    sup = max(1, int(round(3 / YAW_BIN_DEG)))  # peaks at least 3 degrees apart
    cc = c.copy()
    for _ in range(k):
        j = int(np.argmax(cc))
        if cc[j] <= 0 or (out and cc[j] < 0.2 * c[out[0][0]]):
            break
        y0, y1, y2 = c[(j - 1) % nb], c[j], c[(j + 1) % nb]
        den = y0 - 2 * y1 + y2
        off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        out.append((j, (j + off) * np.pi / nb))
        for s in range(-sup, sup + 1):
            cc[(j + s) % nb] = -np.inf
    return np.array([a for _, a in out])


def _grid(p: np.ndarray, lo: np.ndarray, g: float, shape) -> np.ndarray:
    k = np.floor((p - lo) / g).astype(np.int64)
    ok = np.all((k >= 0) & (k < np.asarray(shape)), axis=1)
    G = np.zeros(shape, np.float32)
    G[k[ok, 0], k[ok, 1], k[ok, 2]] = 1.0
    return G


def translation_peaks(scan: np.ndarray, design_fft, dlo: np.ndarray, g: float, shape, dshape,
                      n_peaks: int = 3) -> list[tuple[np.ndarray, float]]:
    """Translations (design = scan + t) at which most occupied scan cells land on the (blurred)
    design occupancy, by FFT cross-correlation; ``n_peaks`` of them, at least 2 cells apart.

    Returns a list of ``(t (3,), overlap)``; overlap: share of the scan's occupied cells.
    """
    from scipy import fft as sfft

    slo = scan.min(axis=0)
    sshape = tuple(int(v) for v in np.floor((scan.max(axis=0) - slo) / g).astype(int) + 1)
    Gs = _grid(scan, slo, g, sshape)
    n_occ = float(Gs.sum())
    # correlation c[s] = sum_x Gs[x] Gd[x + s]: circular on the padded grid, shift s in cells
    C = sfft.irfftn(sfft.rfftn(Gs, shape, workers=2).conj() * design_fft, shape, workers=2)
    out = []
    for _ in range(n_peaks):
        j = np.unravel_index(int(np.argmax(C)), C.shape)
        v = float(C[j])
        if v <= 0:
            break
        # sub-cell peak by the centroid of the 3x3x3 neighbourhood
        idx = [(np.arange(-1, 2) + j[a]) % shape[a] for a in range(3)]
        nb = C[np.ix_(*idx)].astype(np.float64)
        nb = np.maximum(nb - nb.min(), 0)
        w = nb.sum()
        off = np.array([(nb.sum(axis=tuple(b for b in range(3) if b != a)) * np.arange(-1, 2)).sum() / w
                        if w > 0 else 0.0 for a in range(3)])
        s = np.array(j, float) + off
        # shifts past the design grid are negative ones, wrapped round
        s = np.where(s > np.array(dshape) + 1, s - np.array(shape), s)
        out.append((dlo - slo + s * g, v / max(n_occ, 1.0)))
        sl = tuple(slice(max(j[a] - 2, 0), j[a] + 3) for a in range(3))
        C[sl] = 0
    return out


def level_yaw_search(scan: np.ndarray, scan_normals: np.ndarray, design: np.ndarray,
                     design_normals: np.ndarray, *, voxel: float, refine, score,
                     n_yaw: int = 4, n_keep: int = 6) -> tuple[list[CoarseCandidate], dict]:
    """Coarse candidates for a scan whose frame is within :data:`CONE_DEG` of level.

    Parameters
    ----------
    scan : (n, 3) centred, coarse-voxel scan points (ground removed)
    scan_normals : (k, 3) unit normals of the scan (any sampling: of finer voxels, since members a
        few decimetres wide need normals from a few centimetres), for the vertical and the yaw
    design : (m, 3) centred design points (coarse voxels); design_normals : (m, 3)
    voxel : the coarse voxel, metres (the occupancy grid is at least this)
    refine : callable ``T -> T`` (ICP on the coarse clouds); score : callable ``T -> fitness``

    Returns
    -------
    candidates : CoarseCandidate list, best first (distinct poses)
    evidence : dict (vertical, its tilt in degrees, shares of vertical/horizontal normals,
        yaw candidates in degrees)
    """
    from scipy import fft as sfft
    from scipy.ndimage import gaussian_filter

    nrm = np.asarray(scan_normals, dtype=np.float64)
    u, sv, sh = estimate_vertical(nrm)
    L = np.eye(4)
    L[:3, :3] = _rotation_to(u, np.array([0.0, 0.0, 1.0]))
    S = scan @ L[:3, :3].T
    Sn = nrm @ L[:3, :3].T
    yaws = yaw_candidates(Sn, design_normals, n_yaw)
    ev = {"vertical": u.tolist(), "tilt_deg": float(np.degrees(np.arccos(min(1.0, u[2])))),
          "vertical_normals": sv, "horizontal_normals": sh, "yaw_deg": [float(np.degrees(y)) for y in yaws]}
    if not len(yaws):
        return [], ev
    dlo = design.min(axis=0) - 2 * voxel
    ext = design.max(axis=0) + 2 * voxel - dlo
    r_xy = float(np.linalg.norm(S[:, :2] - S[:, :2].mean(axis=0), axis=1).max())
    s_ext = np.array([2 * r_xy, 2 * r_xy, np.ptp(S[:, 2])])
    g = max(voxel, float(max(ext.max(), s_ext.max())) / MAX_GRID)
    dshape = tuple(int(v) for v in np.floor(ext / g).astype(int) + 1)
    shape = tuple(sfft.next_fast_len(int(dshape[a] + np.ceil(s_ext[a] / g) + 3), real=True) for a in range(3))
    Gd = gaussian_filter(_grid(design, dlo, g, dshape), 0.7)
    Gd /= max(Gd.max(), 1e-12)
    Fd = sfft.rfftn(Gd, shape, workers=2)
    peaks = []
    for y in yaws:
        for yy in (y, y + np.pi):
            R = _rot_z(yy)
            for t, ov in translation_peaks(S @ R.T, Fd, dlo, g, shape, dshape):
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = t
                peaks.append((ov, float(yy), T @ L))
    peaks.sort(key=lambda p: -p[0])
    cands = []
    for ov, yy, T in peaks[:n_keep + 2]:
        Tr = refine(T)
        cands.append(CoarseCandidate(Tr, float(score(Tr)), yy, ov))
    cands.sort(key=lambda c: -c.fitness)
    distinct = []
    for c in cands:
        if all(not same_pose(c.transform, d.transform, scan, 2 * voxel) for d in distinct):
            distinct.append(c)
    ev["grid"] = g
    return distinct[:n_keep], ev


def same_pose(T1: np.ndarray, T2: np.ndarray, pts: np.ndarray, tol: float) -> bool:
    """Whether two transforms move the points ``pts`` to within ``tol`` (RMS, metres) of each other."""
    d = pts @ (T1[:3, :3] - T2[:3, :3]).T + (T1[:3, 3] - T2[:3, 3])
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=1)))) < tol
