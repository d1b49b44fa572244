"""Levelling: the scan's vertical direction from its floor and ceiling (issue 17).

The Manhattan search (:mod:`pcrecon.manhattan.pose`) rotates about z only: it
assumes z is up exactly.  A scanner set up without its compensator (the real
PCL room scans are tilted about 1 degree) breaks that assumption: over 6 m a
1 degree tilt moves a wall's top 4.5 cm and a far floor 10 cm, so the far
walls are split, notched or left unsupported.

The up direction is measured where the scan shows it best, on its horizontal
surfaces (floor, ceiling, table tops): the PCA normals of a small seeded
sample pick them, the largest horizontal planes are fitted by total least
squares on the points of a larger sample within their noise band and their
normals combined with weights ``n * L^2`` (the inverse variance of a plane's
direction from n points spread over L).  A tilted result is checked against
the walls (up is then also the direction most perpendicular to the walls'
PCA normals); where the two disagree the scan has no single tilt and is left
as it is.

The cloud is levelled by a rotation about :attr:`Levelling.centre`; the
model is built in the levelled frame and rotated back into the scan's frame
(:func:`unlevel`), so it overlays the scan.  A tilt below
:data:`LEVEL_MIN_TILT_DEG` is not corrected (the output stays identical to
an unlevelled run on scans that are level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: points sampled for the plane fits (a 10 M point scan needs no more to find its floor)
LEVEL_SAMPLE = 40_000
#: of which this many get a PCA normal (only to pick the horizontal surfaces and the walls)
LEVEL_NORMALS = 6_000
#: fewest normals of a surface kind / of a plane's candidates
LEVEL_MIN_CANDIDATES = 100
#: neighbours per PCA normal
LEVEL_K = 12
#: normals within this angle of z are candidates for horizontal surfaces (tilts up to 3 degrees
#: and the per-point normal noise of a 2 mm scan fit well inside)
LEVEL_CANDIDATE_DEG = 10.0
#: surface variation above which a neighbourhood is not planar (edges, clutter)
LEVEL_MAX_CURVATURE = 0.02
#: fewest points of a plane fit
LEVEL_MIN_POINTS = 500
#: half-height of the window around a height-histogram peak whose candidates seed a plane
LEVEL_PEAK_BAND = 0.025
#: height-histogram peaks tried as horizontal planes
LEVEL_PEAKS = 6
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
        "planes" (horizontal plane fits) or "none" (no horizontal plane found).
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
    """(centre, normal) of the large horizontal planes among candidate points ``P``
    (points whose normal is within :data:`LEVEL_CANDIDATE_DEG` of ``up``)."""
    h = P @ up
    band = max(3 * sigma, 0.01)
    b = 0.02
    k = np.floor((h - h.min()) / b).astype(np.int64)
    counts = np.bincount(k)
    out = []
    used = np.zeros(len(P), dtype=bool)
    for peak in np.argsort(counts, kind="stable")[::-1][:LEVEL_PEAKS]:
        if counts[peak] < LEVEL_MIN_CANDIDATES:
            break
        z0 = h.min() + (peak + 0.5) * b
        # (heights along the mean normal, which is good to ~0.05 degree: a floor is
        # flat in them to ~1 cm over 10 m, and a desk 5 cm above a sill stays apart)
        sel = (np.abs(h - z0) < LEVEL_PEAK_BAND) & ~used
        if sel.sum() < LEVEL_MIN_CANDIDATES:
            continue
        n = _tls_normal(P[sel])
        # again on the points within the noise band of the fitted plane
        c = P[sel].mean(axis=0)
        sel = (np.abs((P - c) @ n) < band) & ~used
        if sel.sum() < LEVEL_MIN_CANDIDATES:
            continue
        used |= sel
        out.append((P[sel].mean(axis=0), _tls_normal(P[sel])))
    return out


def _refit(S: np.ndarray, c: np.ndarray, n: np.ndarray, sigma: float):
    # a plane refitted on all the sample's points within the noise band (a 1 cm band
    # around a floor holds only a thin strip of the walls): (normal, weight) or None
    band = max(3 * sigma, 0.01)
    for _ in range(2):
        sel = np.abs((S - c) @ n) < band
        if sel.sum() < LEVEL_MIN_POINTS:
            return None
        Q = S[sel]
        c, n = Q.mean(axis=0), _tls_normal(Q)
    span = float(np.hypot(np.ptp(Q[:, 0]), np.ptp(Q[:, 1])))
    if span < LEVEL_MIN_SPAN:
        return None
    return n, len(Q) * span ** 2


def _walls_up(N: np.ndarray) -> np.ndarray | None:
    # up as the direction most perpendicular to the near-vertical PCA normals ``N``
    W = N[np.abs(N[:, 2]) < np.sin(np.deg2rad(LEVEL_CANDIDATE_DEG))]
    u = None
    for lim in (None, 3.0, 1.5):  # trimmed: the normals far off the walls' great circle are clutter
        if lim is not None:
            W = W[np.abs(W @ u) < np.sin(np.deg2rad(lim))]
        if len(W) < LEVEL_MIN_CANDIDATES:
            break
        _, v = np.linalg.eigh(W.T @ W)
        u = v[:, 0] if v[2, 0] >= 0 else -v[:, 0]
    return u


def estimate_levelling(xyz: np.ndarray, seed: int = 0, sigma: float = 0.002, normals: tuple | None = None) -> Levelling:
    """Measure the scan's up direction and the rotation that levels it.

    PCA normals of a small sample pick the horizontal surfaces; their planes are
    refitted on a larger sample (within the noise band) and combined; the walls'
    up, from the same normals, checks the result.

    Parameters
    ----------
    xyz : (n, 3) float64, metres, local frame
    seed : int
        Seed of the point sample.
    sigma : float, metres
        Expected noise (the plane fits' band is 3 sigma, at least 1 cm).
    normals : (points, normals, curvature), optional
        PCA normals already computed on a sample of ``xyz`` ((m, 3), (m, 3) with
        z >= 0, (m,)); else computed here on :data:`LEVEL_NORMALS` points.

    Returns
    -------
    Levelling
    """
    from pcrecon.facades.segment import estimate_normals
    from pcrecon.preprocess import knn, knn_tree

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
    S = S - centre
    none = Levelling(np.eye(3), centre, np.array([0.0, 0.0, 1.0]), 0.0, False, "none", 0)
    if normals is None:
        Sn = S[::max(1, len(S) // LEVEL_NORMALS)]
        if len(Sn) < 3 * LEVEL_MIN_CANDIDATES:
            return none
        nr = estimate_normals(Sn, k=LEVEL_K, neighbors=knn(knn_tree(Sn), Sn, LEVEL_K))
        Sn, Nn, curv = Sn, nr.normals, nr.curvature
    else:
        Sn, Nn, curv = (np.asarray(a, dtype=np.float64) for a in normals)
        Sn = Sn - centre
    N = Nn[curv < LEVEL_MAX_CURVATURE]  # (z >= 0)
    P = Sn[curv < LEVEL_MAX_CURVATURE]
    cand = N[:, 2] > np.cos(np.deg2rad(LEVEL_CANDIDATE_DEG))
    if cand.sum() < LEVEL_MIN_CANDIDATES:
        return none
    up = N[cand].mean(axis=0)
    up /= np.linalg.norm(up)
    fits = [f for f in (_refit(S, c, nn, sigma) for c, nn in _plane_fits(P[cand], up, sigma)) if f is not None]
    if not fits:
        return none
    ns = np.array([f[0] for f in fits])
    w = np.array([f[1] for f in fits])
    # weighted median of the planes' tilts, then the planes that agree with it
    order = np.argsort(np.arccos(np.clip(ns[:, 2], -1, 1)), kind="stable")
    med = ns[order][np.searchsorted(np.cumsum(w[order]), w.sum() / 2)]
    ok = ns @ med > np.cos(np.deg2rad(LEVEL_AGREE_DEG))
    up = (ns[ok] * w[ok, None]).sum(axis=0)
    up /= np.linalg.norm(up)
    planes = int(ok.sum())
    tilt = float(np.arccos(np.clip(up[2], -1.0, 1.0)))
    up_walls = _walls_up(N)
    disagree = 0.0 if up_walls is None else float(np.arccos(np.clip(up @ up_walls, -1.0, 1.0)))
    if (tilt < np.deg2rad(LEVEL_MIN_TILT_DEG) or tilt > np.deg2rad(LEVEL_MAX_TILT_DEG)
            or disagree > np.deg2rad(LEVEL_CONSISTENT_DEG)):
        return Levelling(np.eye(3), centre, up, tilt, False, "planes", planes, disagree)
    return Levelling(rotation_to_z(up), centre, up, tilt, True, "planes", planes, disagree)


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


#: a tilt the levelling measured but did not correct, above which it is named as the reason a
#: room's floor or ceiling (or the walls between them) were not found: over 10 m a 1 degree tilt
#: moves a level surface 17 cm, some twenty plane bins of a 1 cm scan, so a floor spreads over
#: them and is no dominant plane (the real 3DTK corridor, 2.3-2.7 degrees); below it the extent
#: search's own refusal stands
TILT_REFUSAL_DEG = 1.0
#: fewest horizontal planes agreeing on that tilt: one plane (a table top, a patch of a curved
#: sensor's floor) is no evidence of the scan's up (room_scan1's single "plane" says 19 degrees)
TILT_REFUSAL_PLANES = 2


def refuse_tilted(xyz: np.ndarray, lev: Levelling, seed: int, sigma: float, exc: Exception) -> Exception:
    """The refusal of a box search that found too few planes, naming an uncorrected tilt behind it.

    ``lev`` is the run's levelling; when it found no horizontal plane on the measurement's
    sample it is measured again on its own normals.  Returns a ReconstructionError naming the
    tilt when the levelling measured one of :data:`TILT_REFUSAL_DEG` to :data:`LEVEL_MAX_TILT_DEG`
    on :data:`TILT_REFUSAL_PLANES` or more planes and left it uncorrected, else ``exc`` itself
    (only a run that already failed comes here: no model changes).
    """
    from pcrecon.errors import ReconstructionError

    if lev.applied:
        return exc
    if lev.source != "planes":
        lev = estimate_levelling(xyz, seed, sigma)
    tilt = float(np.rad2deg(lev.tilt))
    if lev.source != "planes" or lev.planes < TILT_REFUSAL_PLANES or not TILT_REFUSAL_DEG <= tilt <= LEVEL_MAX_TILT_DEG:
        return exc
    dis = float(np.rad2deg(lev.disagreement))
    if dis > LEVEL_CONSISTENT_DEG:
        why = (f"it was not levelled because its horizontal planes and its walls disagree on the up direction by "
               f"{dis:.2f} degrees (more than {LEVEL_CONSISTENT_DEG} degrees: no single tilt, a distorted or "
               "misregistered scan)")
    else:
        why = "the levelling's own sample did not find it (too few horizontal points), so it was not corrected"
    up = ", ".join(f"{v:.3f}" for v in lev.up)
    drift = 10.0 * np.tan(lev.tilt)
    return ReconstructionError(
        f"the scan is not level: its horizontal planes ({lev.planes} agreeing) are tilted {tilt:.1f} degrees from its "
        f"z axis (up = [{up}]) and {why}; tilted, a level surface drifts {drift:.2f} m in height over 10 m, so its "
        f"floor and ceiling are no horizontal planes, and the box search, which needs a level scan, "
        f"{str(exc).split(' in the ')[0]}")
