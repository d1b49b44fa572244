"""Hough transforms for facade primitives (seed 004, section 4.2).

Planes use the Hesse normal form of the paper::

    x cos(theta) sin(phi) + y sin(theta) sin(phi) + z cos(phi) - rho = 0,
    theta in [0, 2 pi), phi in [0, pi], rho >= 0.

Vertical cylinders use the standard form ``x = r1 cos u, y = r2 sin u, z = v`` after the
segment is moved to standard position (axis on z through the origin).

Both transforms are *localized* as in the paper's reference [64]: a cheap first vote
gives an initial estimate (normal-based votes for planes; normal-line intersection for
the cylinder axis), then every point votes for its whole locus of parameters in a
window around that estimate; the most voted cell wins and is refined by least squares
on its inliers.  Everything is deterministic (subsampling uses a seeded RNG).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.geometry.circles import geometric_circle as _geometric_circle
from pcrecon.geometry.circles import kasa_circle as _kasa


@dataclass(frozen=True)
class PlaneFit:
    """A plane found by the Hough transform.

    Attributes
    ----------
    theta, phi, rho : float
        Paper's Hesse parameters (radians, radians, metres) in the frame of the points given.
    normal : (3,) float64
        Unit normal ``(cos t sin p, sin t sin p, cos p)``.
    votes : int
        Accumulator value at the peak (points of the sample within one rho bin).
    inliers : (n,) bool
        Points within ``tol`` of the refined plane.
    rms : float
        RMS distance of the inliers to the plane (m).
    """

    theta: float
    phi: float
    rho: float
    normal: np.ndarray
    votes: int
    inliers: np.ndarray
    rms: float

    @property
    def inclination(self) -> float:
        """phi folded to [0, pi/2] (the paper's update phi <- pi - phi): pi/2 is vertical."""
        return float(self.phi if self.phi <= np.pi / 2 else np.pi - self.phi)

    def distance(self, xyz: np.ndarray) -> np.ndarray:
        """Signed distances (m) of points (n, 3) to the plane."""
        return xyz @ self.normal - self.rho


@dataclass(frozen=True)
class CylinderFit:
    """A cylinder found by the (r1, r2) Hough transform.

    Attributes
    ----------
    r1, r2 : float
        Semi-axes (m) of the base ellipse along the standard-form x and y axes.
    centre : (3,) float64
        A point of the axis (at the mean height of the points).
    axis : (3,) float64
        Unit axis direction (z component >= 0).
    votes : int
    inliers : (n,) bool
    rms : float
        RMS radial residual of the inliers (m).
    arc : float
        Angular extent of the inliers around the axis (radians, <= 2 pi).
    """

    r1: float
    r2: float
    centre: np.ndarray
    axis: np.ndarray
    votes: int
    inliers: np.ndarray
    rms: float
    arc: float

    @property
    def radius(self) -> float:
        return 0.5 * (self.r1 + self.r2)

    @property
    def tilt(self) -> float:
        """Angle (radians) between the axis and the z axis."""
        return float(np.arccos(np.clip(abs(self.axis[2]), 0.0, 1.0)))

    def distance(self, xyz: np.ndarray) -> np.ndarray:
        """Approximate signed radial distances (m) of points to the cylinder surface."""
        R = _rotation_to_z(self.axis)
        q = (xyz - self.centre) @ R.T
        s = np.sqrt((q[:, 0] / self.r1) ** 2 + (q[:, 1] / self.r2) ** 2)
        return (s - 1.0) * self.radius


def normal_to_angles(n: np.ndarray, rho: float) -> tuple[float, float, float, np.ndarray]:
    """(theta, phi, rho, n) with rho >= 0 for the plane ``n . x = rho``."""
    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    if rho < 0:
        n, rho = -n, -rho
    phi = float(np.arccos(np.clip(n[2], -1.0, 1.0)))
    theta = float(np.arctan2(n[1], n[0]) % (2 * np.pi))
    return theta, phi, float(rho), n


def angles_to_normal(theta, phi) -> np.ndarray:
    """Unit normals from (theta, phi) arrays: (..., 3)."""
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], -1)


def _sample(n: int, k: int, seed: int) -> np.ndarray:
    if n <= k:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, k, replace=False))


def _tangent_basis(n0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0, 0]) if abs(n0[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n0, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n0, e1)


def hough_plane(xyz: np.ndarray, normals: np.ndarray | None = None, tol: float = 0.05,
                angle_bin: float = np.radians(4.0), rho_bin: float = 0.2,
                window: float = np.radians(4.0), fine_step: float = np.radians(0.5),
                max_points: int = 2500, seed: int = 0) -> PlaneFit:
    """Hough transform for the dominant plane of a point set.

    Parameters
    ----------
    xyz : (n, 3) float64, metres (chunk-local frame; rho is relative to its origin)
    normals : (n, 3) float64, optional
        Unit normals for the initial (normal-voting) estimate; without them the first
        stage is a coarse full Hough over the hemisphere.
    tol : float
        Inlier distance (m); also the rho bin of the fine accumulator.
    angle_bin, rho_bin : float
        Coarse accumulator cells (radians, m).
    window, fine_step : float
        Half-width and step (radians) of the fine accumulator around the coarse peak.
    max_points : int
        Votes are cast by at most this many points (seeded sample).
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if n < 3:
        raise InvalidParameter(f"a plane Hough transform needs >= 3 points, got {n}")
    if tol <= 0:
        raise InvalidParameter(f"plane tolerance must be > 0 m, got {tol}")
    c = xyz.mean(axis=0)
    P = xyz - c  # votes relative to the centroid: small rho range, exact at the end
    s = _sample(n, max_points, seed)
    Ps = P[s]
    # --- stage 1: initial estimate
    if normals is not None:
        N = np.asarray(normals, dtype=np.float64)[s].copy()
        N[N[:, 2] < 0] *= -1  # upper hemisphere (phi in [0, pi/2])
        th = np.arctan2(N[:, 1], N[:, 0]) % (2 * np.pi)
        ph = np.arccos(np.clip(N[:, 2], -1, 1))
        nt = int(np.ceil(2 * np.pi / angle_bin))
        npb = int(np.ceil((np.pi / 2) / angle_bin)) + 1
        rho = np.einsum("ij,ij->i", Ps, N)
        rlo = rho.min()
        nr = int((rho.max() - rlo) / rho_bin) + 1
        it = np.minimum((th / angle_bin).astype(np.int64), nt - 1)
        ip = np.minimum((ph / angle_bin).astype(np.int64), npb - 1)
        ir = ((rho - rlo) / rho_bin).astype(np.int64)
        acc = np.bincount((it * npb + ip) * nr + ir, minlength=nt * npb * nr).reshape(nt, npb, nr)
        from scipy.ndimage import uniform_filter

        acc = uniform_filter(acc.astype(np.float64), size=3, mode=("wrap", "nearest", "nearest"))
        bt, bp, br = np.unravel_index(int(np.argmax(acc)), acc.shape)
        n0 = angles_to_normal((bt + 0.5) * angle_bin, min((bp + 0.5) * angle_bin, np.pi / 2))
        if bp == 0:  # near the pole theta is meaningless: use the mean normal of the cell
            sel = (ip <= 1)
            n0 = N[sel].mean(axis=0) if sel.any() else np.array([0, 0, 1.0])
            n0 /= np.linalg.norm(n0)
        win = window
    else:
        # Coarse full Hough over the hemisphere (every point votes for every direction).
        th = np.arange(0, 2 * np.pi, angle_bin)
        ph = np.arange(0, np.pi / 2 + 1e-9, angle_bin)
        T, Ph = np.meshgrid(th, ph, indexing="ij")
        D = angles_to_normal(T.ravel(), Ph.ravel())
        n0, _, _ = _best_direction(Ps, D, rho_bin)
        win = max(window, angle_bin * 1.5)
    # --- stage 2: fine Hough in a window around the estimate (tangent-plane grid)
    e1, e2 = _tangent_basis(n0)
    g = np.arange(-win, win + 1e-12, fine_step)
    A, B = np.meshgrid(g, g, indexing="ij")
    D = n0[None] + np.tan(A.ravel())[:, None] * e1 + np.tan(B.ravel())[:, None] * e2
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    nbest, rbest, votes = _best_direction(Ps, D, tol)
    # --- stage 3: least-squares refinement on the inliers of the peak
    d = P @ nbest - rbest
    inl = np.abs(d) <= tol
    for _ in range(2):
        if inl.sum() < 3:
            break
        q = P[inl]
        m = q.mean(axis=0)
        w, v = np.linalg.eigh(np.cov((q - m).T))
        nn = v[:, 0]
        if nn @ nbest < 0:
            nn = -nn
        nbest, rbest = nn, float(m @ nn)
        d = P @ nbest - rbest
        inl = np.abs(d) <= tol
    rms = float(np.sqrt(np.mean(d[inl] ** 2))) if inl.any() else float("inf")
    theta, phi, rho, nvec = normal_to_angles(nbest, rbest + float(c @ nbest))
    return PlaneFit(theta, phi, rho, nvec, int(votes), inl, rms)


def _best_direction(P: np.ndarray, D: np.ndarray, rbin: float):
    """Every point votes rho = p.d for every direction d; return the most voted cell."""
    best = (-1, None, 0.0)
    step = max(1, int(4_000_000 // max(len(P), 1)))
    for s in range(0, len(D), step):
        Dd = D[s:s + step]
        R = P @ Dd.T  # (n, k)
        lo = R.min(axis=0)
        idx = ((R - lo) / rbin).astype(np.int64)
        nb = int(idx.max()) + 2
        k = Dd.shape[0]
        flat = idx + nb * np.arange(k)[None]
        cnt = np.bincount(flat.ravel(), minlength=nb * k).reshape(k, nb)
        # Two adjacent bins summed: a plane straddling a bin edge still gets all votes.
        cnt2 = cnt[:, :-1] + cnt[:, 1:]
        j = int(np.argmax(cnt2.max(axis=1)))
        b = int(np.argmax(cnt2[j]))
        v = int(cnt2[j, b])
        if v > best[0]:
            r = lo[j] + (b + 1.0) * rbin
            sel = np.abs(R[:, j] - r) <= rbin
            r = float(np.median(R[sel, j])) if sel.any() else r
            best = (v, Dd[j].copy(), r)
    return best[1], best[2], best[0]


def _rotation_to_z(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix R with R @ axis = +z (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    z = np.array([0, 0, 1.0])
    v = np.cross(a, z)
    s, cth = np.linalg.norm(v), float(a @ z)
    if s < 1e-12:
        return np.eye(3) if cth > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K * ((1 - cth) / s**2)


def cylinder_axis(normals: np.ndarray) -> np.ndarray:
    """Axis direction of a cylinder from its normals (they are all perpendicular to it)."""
    N = np.asarray(normals, dtype=np.float64)
    w, v = np.linalg.eigh(N.T @ N)
    a = v[:, 0]
    return a if a[2] >= 0 else -a


def _circle_centre(q: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Least-squares intersection of the 2D normal lines p_i + t m_i (partial arcs too)."""
    mm = m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-12)
    A = np.eye(2)[None] - mm[:, :, None] * mm[:, None, :]
    lhs = A.sum(axis=0)
    rhs = np.einsum("nij,nj->i", A, q)
    if np.linalg.cond(lhs) > 1e8:
        raise np.linalg.LinAlgError("normal lines are parallel: not a cylinder")
    return np.linalg.solve(lhs, rhs)


def hough_cylinder(xyz: np.ndarray, normals: np.ndarray, tol: float = 0.05,
                   axis: np.ndarray | None = None, rel_window: float = 0.3,
                   r_bin: float | None = None, max_points: int = 3000,
                   seed: int = 0) -> CylinderFit:
    """Hough transform for a cylinder in standard form (r1, r2).

    Parameters
    ----------
    xyz : (n, 3) float64 metres
    normals : (n, 3) float64
        Unit normals: give the axis direction (unless ``axis``) and, through the
        intersection of the normal lines, the initial axis position.
    tol : float
        Inlier radial distance (m).
    axis : (3,) float64, optional
        Force the axis direction (e.g. z for the vertical-cylinder transform).
    rel_window : float
        The (r1, r2) accumulator spans ``r0 * (1 +- rel_window)`` around the initial radius.
    r_bin : float, optional
        Accumulator cell (m); default ``tol``.

    Raises
    ------
    InvalidParameter
        Fewer than 6 points, or normals that do not define an axis.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    n = len(xyz)
    if n < 6:
        raise InvalidParameter(f"a cylinder Hough transform needs >= 6 points, got {n}")
    ax = cylinder_axis(normals) if axis is None else np.asarray(axis, float) / np.linalg.norm(axis)
    R = _rotation_to_z(ax)
    c3 = xyz.mean(axis=0)
    Q = (xyz - c3) @ R.T
    M = normals @ R.T
    try:
        c0 = _circle_centre(Q[:, :2], M[:, :2])
    except np.linalg.LinAlgError:
        c0, _ = _kasa(Q[:, :2])
    rb = tol if r_bin is None else r_bin
    s = _sample(n, max_points, seed)
    best = None
    centre = c0
    for it in range(3):
        q = Q[s, :2] - centre
        r0 = float(np.median(np.linalg.norm(q, axis=1)))
        if not np.isfinite(r0) or r0 <= 1e-6:
            raise InvalidParameter("cylinder points collapse onto the axis: not a cylinder")
        lo, hi = r0 * (1 - rel_window), r0 * (1 + rel_window)
        # Bounded accumulator: a near-planar segment gives a huge r0 (then bins widen).
        nb = int(min(400, max(8, np.ceil((hi - lo) / rb))))
        r1s = lo + (np.arange(nb) + 0.5) * (hi - lo) / nb
        x, y = q[:, 0][:, None], q[:, 1][:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            r2 = np.abs(y) / np.sqrt(1 - (x / r1s[None]) ** 2)  # locus of each point
        ok = np.isfinite(r2) & (r2 >= lo) & (r2 < hi)
        j2 = ((np.where(ok, r2, lo) - lo) / (hi - lo) * nb).astype(np.int64)
        j1 = np.broadcast_to(np.arange(nb)[None], r2.shape)
        acc = np.bincount((j1[ok] * nb + j2[ok]), minlength=nb * nb).reshape(nb, nb)
        from scipy.ndimage import uniform_filter

        accs = uniform_filter(acc.astype(np.float64), size=3, mode="nearest") * 9
        a1, a2 = np.unravel_index(int(np.argmax(accs)), acc.shape)
        r1, r2v = float(r1s[a1]), float(lo + (a2 + 0.5) * (hi - lo) / nb)
        votes = int(round(accs[a1, a2]))
        # Least-squares refinement of centre and radius on the inliers (geometric fit).
        qq = Q[:, :2] - centre
        rr = np.sqrt((qq[:, 0] / r1) ** 2 + (qq[:, 1] / r2v) ** 2) * 0.5 * (r1 + r2v)
        inl = np.abs(rr - 0.5 * (r1 + r2v)) <= 2 * tol
        if inl.sum() >= 6:
            cc, _ = _geometric_circle(Q[inl, :2], centre)
            moved = np.linalg.norm(cc - centre)
            centre = cc
            best = (r1, r2v, votes)
            if moved < 0.25 * tol:
                break
        else:
            best = (r1, r2v, votes)
            break
    r1, r2v, votes = best
    qq = Q[:, :2] - centre
    # Final radii from the inliers around the refined centre (sub-bin accuracy).
    rad = np.linalg.norm(qq, axis=1)
    rr = np.sqrt((qq[:, 0] / r1) ** 2 + (qq[:, 1] / r2v) ** 2) * 0.5 * (r1 + r2v)
    inl = np.abs(rr - 0.5 * (r1 + r2v)) <= tol
    if inl.sum() >= 6 and abs(r1 - r2v) <= 2 * rb:
        r = float(np.median(rad[inl]))  # circular within the accumulator resolution
        r1 = r2v = r
        inl = np.abs(rad - r) <= tol
    ssum = np.sqrt((qq[:, 0] / r1) ** 2 + (qq[:, 1] / r2v) ** 2)
    res = (ssum - 1) * 0.5 * (r1 + r2v)
    rms = float(np.sqrt(np.mean(res[inl] ** 2))) if inl.any() else float("inf")
    ang = np.sort(np.arctan2(qq[inl, 1], qq[inl, 0])) if inl.any() else np.zeros(1)
    gaps = np.diff(np.r_[ang, ang[0] + 2 * np.pi]) if len(ang) > 1 else np.array([2 * np.pi])
    arc = float(2 * np.pi - gaps.max())
    zc = float(Q[inl, 2].mean()) if inl.any() else 0.0
    centre3 = c3 + R.T @ np.array([centre[0], centre[1], zc])
    return CylinderFit(r1, r2v, centre3, ax, votes, inl, rms, arc)


