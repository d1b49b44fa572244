"""Levelling: the scan's vertical direction from its floor and ceiling (issue 17).

The Manhattan search (:mod:`pcrecon.manhattan.pose`) rotates about z only: it
assumes z is up exactly.  A scanner set up without its compensator (the real
PCL room scans are tilted about 1 degree) breaks that assumption: over 6 m a
1 degree tilt moves a wall's top 4.5 cm and a far floor 10 cm, so the far
walls are split, notched or left unsupported.

The up direction is measured where the scan shows it best, on its horizontal
surfaces (floor, ceiling, table tops): the PCA normals of a seeded sample
that lie within :data:`LEVEL_CANDIDATE_DEG` of z are averaged (robustly), then
the largest horizontal planes are fitted by total least squares on their
points (far more precise than the mean of noisy point normals) and their
normals combined with weights ``n * L^2`` (the inverse variance of a plane's
direction from n points spread over L).  Without enough horizontal points the
walls decide: up is the direction most perpendicular to the wall normals.

The cloud is levelled by a rotation about :attr:`Levelling.centre`; the
model is built in the levelled frame and rotated back into the scan's frame
(:func:`unlevel`), so it overlays the scan.  A tilt below
:data:`LEVEL_MIN_TILT_DEG` is not corrected (the output stays identical to
an unlevelled run on scans that are level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: points sampled for the normals (a 10 M point scan needs no more to find its floor)
LEVEL_SAMPLE = 20_000
#: neighbours per PCA normal
LEVEL_K = 12
#: normals within this angle of z are candidates for horizontal surfaces (tilts up to 3 degrees
#: and the per-point normal noise of a 2 mm scan fit well inside)
LEVEL_CANDIDATE_DEG = 10.0
#: surface variation above which a neighbourhood is not planar (edges, clutter)
LEVEL_MAX_CURVATURE = 0.02
#: fewest points of a plane fit / of the candidates
LEVEL_MIN_POINTS = 500
#: a horizontal plane must span this much (metres) to carry a direction
LEVEL_MIN_SPAN = 1.0
#: planes whose normal differs from the weighted median by more than this are not level
#: surfaces of the room (a ramp, a sloping roof seen outside)
LEVEL_AGREE_DEG = 0.5
#: the up directions of the horizontal planes and of the walls (perpendicular to their
#: normals) must agree to this: a scan whose floor, ceiling and walls disagree by more
#: (a distorted sensor: the real PCL room scans' planes differ by 0.3-0.9 degree) has no
#: single tilt, and levelling it by one of them moves its other surfaces off the axes
LEVEL_CONSISTENT_DEG = 0.15
#: tilts below this are not corrected: 0.01 degree moves a point 10 m away by < 2 mm, and
#: stays above the estimate's error on level scans (0.002-0.003 degree on 20 k points)
LEVEL_MIN_TILT_DEG = 0.01
#: largest tilt corrected: a scan tilted more is not a levelled survey with a small error,
#: and the horizontal candidates above would miss its floor
LEVEL_MAX_TILT_DEG = 5.0


@dataclass(frozen=True, eq=False)
class Levelling:
    """Rotation that levels a scan.

    Parameters
    ----------
    rotation : (3, 3) float64
        ``p_levelled = rotation @ (p - centre) + centre``; the identity when the
        scan is level (``applied`` False).
    centre : (3,) float64, metres, local frame
    up : (3,) float64
        The measured up direction in the scan frame (unit, z > 0).
    tilt : float, radians
        Angle between ``up`` and z.
    applied : bool
        Whether the tilt was corrected (above :data:`LEVEL_MIN_TILT_DEG`).
    source : str
        "planes" (horizontal plane fits), "normals" (mean horizontal normal),
        "walls" (perpendicular to the wall normals) or "none".
    planes : int
        Number of horizontal planes that agreed.
    disagreement : float, radians
        Angle between the up of the horizontal planes and the up of the walls; above
        :data:`LEVEL_CONSISTENT_DEG` the scan is not levelled (no single tilt).
    """

    rotation: np.ndarray
    centre: np.ndarray
    up: np.ndarray
    tilt: float
    applied: bool
    source: str
    planes: int
    disagreement: float = 0.0

    def stats(self) -> dict:
        return {"applied": bool(self.applied), "tilt_deg": float(np.rad2deg(self.tilt)),
                "up": [float(v) for v in self.up], "source": self.source, "planes": int(self.planes),
                "disagreement_deg": float(np.rad2deg(self.disagreement)),
                "centre": [float(v) for v in self.centre]}


def rotation_to_z(up: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking the unit vector ``up`` onto +z by the shortest arc (Rodrigues)."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(u, z)
    s, c = float(np.linalg.norm(v)), float(u @ z)
    if s < 1e-15:
        return np.eye(3)
    k = v / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _tls_normal(P: np.ndarray) -> np.ndarray:
    q = P - P.mean(axis=0)
    _, v = np.linalg.eigh(q.T @ q)
    n = v[:, 0]
    return n if n[2] >= 0 else -n


def _plane_fits(P: np.ndarray, up: np.ndarray, sigma: float) -> list:
    """(normal, weight) of the large horizontal planes among candidate points ``P``."""
    h = P @ up
    band = max(3 * sigma, 0.01)
    b = 0.02
    k = np.floor((h - h.min()) / b).astype(np.int64)
    counts = np.bincount(k)
    out = []
    used = np.zeros(len(P), dtype=bool)
    for peak in np.argsort(counts)[::-1][:6]:
        if counts[peak] < LEVEL_MIN_POINTS:
            break
        z0 = h.min() + (peak + 0.5) * b
        sel = (np.abs(h - z0) < 0.05) & ~used
        if sel.sum() < LEVEL_MIN_POINTS:
            continue
        n = _tls_normal(P[sel])
        # again on the points within the noise band of the fitted plane
        d = (P - P[sel].mean(axis=0)) @ n
        sel = (np.abs(d) < band) & ~used
        if sel.sum() < LEVEL_MIN_POINTS:
            continue
        Q = P[sel]
        n = _tls_normal(Q)
        span = float(np.sqrt(np.ptp(Q[:, 0]) ** 2 + np.ptp(Q[:, 1]) ** 2))
        used |= sel
        if span < LEVEL_MIN_SPAN:
            continue
        out.append((n, len(Q) * span ** 2))
    return out


def estimate_levelling(xyz: np.ndarray, seed: int = 0, sigma: float = 0.002) -> Levelling:
    """Measure the scan's up direction and the rotation that levels it.

    Parameters
    ----------
    xyz : (n, 3) float64, metres, local frame
    seed : int
        Seed of the point sample.
    sigma : float, metres
        Expected noise (the plane fits' inlier band is 3 sigma, at least 1 cm).

    Returns
    -------
    Levelling
    """
    from pcrecon.facades.segment import estimate_normals

    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if n > LEVEL_SAMPLE:
        # (with replacement: O(m), not a permutation of the whole scan; duplicates
        # are dropped, they would make zero-distance neighbours)
        idx = np.unique(np.random.default_rng([seed, 17]).integers(0, n, LEVEL_SAMPLE))
        S = xyz.take(idx, axis=0)
    else:
        S = xyz
    centre = np.median(S, axis=0)
    none = Levelling(np.eye(3), centre, np.array([0.0, 0.0, 1.0]), 0.0, False, "none", 0)
    if len(S) < 3 * LEVEL_MIN_POINTS:
        return none
    from pcrecon.preprocess import knn, knn_tree

    nr = estimate_normals(S, k=LEVEL_K, neighbors=knn(knn_tree(S), S, LEVEL_K))
    flat = nr.curvature < LEVEL_MAX_CURVATURE
    N = nr.normals  # (z >= 0)
    cand = flat & (N[:, 2] > np.cos(np.deg2rad(LEVEL_CANDIDATE_DEG)))
    source, planes = "none", 0
    if cand.sum() >= LEVEL_MIN_POINTS:
        up = N[cand].mean(axis=0)
        up /= np.linalg.norm(up)
        for lim in (3.0, 1.5):  # trim the normals far from the mean (edges of clutter)
            keep = cand & (N @ up > np.cos(np.deg2rad(lim)))
            if keep.sum() < LEVEL_MIN_POINTS:
                break
            up = N[keep].mean(axis=0)
            up /= np.linalg.norm(up)
        source = "normals"
        fits = _plane_fits(S[cand], up, sigma)
        if fits:
            ns = np.array([f[0] for f in fits])
            w = np.array([f[1] for f in fits])
            # weighted median of the angles to the mean normal, then the agreeing planes
            ang = np.arccos(np.clip(ns @ up, -1, 1))
            order = np.argsort(ang)
            med = ns[order][np.searchsorted(np.cumsum(w[order]), w.sum() / 2)]
            ok = ns @ med > np.cos(np.deg2rad(LEVEL_AGREE_DEG))
            up = (ns[ok] * w[ok, None]).sum(axis=0)
            up /= np.linalg.norm(up)
            source, planes = "planes", int(ok.sum())
    walls = flat & (np.abs(N[:, 2]) < np.sin(np.deg2rad(LEVEL_CANDIDATE_DEG)))
    up_walls = None
    if walls.sum() >= LEVEL_MIN_POINTS:
        W = N[walls]
        for lim in (None, 3.0, 1.5):  # trimmed as the horizontal normals above
            if lim is not None:
                W = W[np.abs(W @ up_walls) < np.sin(np.deg2rad(lim))]
                if len(W) < LEVEL_MIN_POINTS:
                    break
            _, v = np.linalg.eigh(W.T @ W)
            up_walls = v[:, 0] if v[2, 0] >= 0 else -v[:, 0]
    if source == "none":
        if up_walls is None:
            return none
        up, source = up_walls, "walls"
    tilt = float(np.arccos(np.clip(up[2], -1.0, 1.0)))
    disagree = 0.0 if up_walls is None else float(np.arccos(np.clip(up @ up_walls, -1.0, 1.0)))
    if (tilt < np.deg2rad(LEVEL_MIN_TILT_DEG) or tilt > np.deg2rad(LEVEL_MAX_TILT_DEG)
            or disagree > np.deg2rad(LEVEL_CONSISTENT_DEG)):
        return Levelling(np.eye(3), centre, up, tilt, False, source, planes, disagree)
    return Levelling(rotation_to_z(up), centre, up, tilt, True, source, planes, disagree)


def level(xyz: np.ndarray, lev: Levelling) -> np.ndarray:
    """Scan frame -> levelled frame; any (..., 3) shape (the input itself when not applied)."""
    a = np.asarray(xyz, dtype=np.float64)
    if not lev.applied:
        return a
    return (a - lev.centre) @ lev.rotation.T + lev.centre


def unlevel(xyz: np.ndarray, lev: Levelling) -> np.ndarray:
    """Levelled frame -> scan frame (inverse of :func:`level`); any (..., 3) shape."""
    a = np.asarray(xyz, dtype=np.float64)
    if not lev.applied:
        return a
    return (a - lev.centre) @ lev.rotation + lev.centre
