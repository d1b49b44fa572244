"""Cross-sections of scaffold tubes: the points around a tube's axis seen in the plane
across it, their robust centre and radius (an EM fit against the front surface the
scanners saw), the radius shared by a scaffold's tubes (seed 002 §2.5).

A stage of :mod:`pcrecon.scaffold.tubes`, in its facade coordinates ``(u, s, z)``;
segments are its ``_Seg`` (point ``p``, unit direction ``d``, extent ``t0..t1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # (tubes imports this module: the segment type for annotations only)
    from pcrecon.scaffold.tubes import _Seg


@dataclass
class _Section:
    """Cross-section statistics of one tube (see :func:`cross_section`)."""

    m: np.ndarray  # (2,) robust centre of the points
    lat: np.ndarray  # (2,) lateral unit vector
    view: np.ndarray  # (2,) towards the cameras
    xc: float  # lateral centre
    yf: float  # front-surface depth
    r: float  # data radius
    se: float  # its standard error
    n: int
    sigma: float  # noise std used

    def centre(self, radius: float) -> np.ndarray:
        """Axis position for a given radius: one radius behind the front surface."""
        if not self.view.any():  # symmetric coverage: the centre does not depend on r
            return self.m
        return self.m + self.xc * self.lat + (self.yf - 0.95 * radius) * self.view


def cross_section(xy: np.ndarray, sigma: float, view: np.ndarray | None) -> _Section | None:
    """Statistics of a tube cross-section seen from one side.

    Photogrammetric (and most laser) scans see a tube from the cameras' side
    only, and with noise of half the radius a circle fit to the visible arc is
    pulled towards it by about a centimetre (it trades curvature for noise).
    The silhouette is robust instead: across the viewing direction the visible
    half still spans the full width, so the lateral centre is the mean and the
    radius follows from the lateral second moment, ``r^2 = 2 (var_x - sigma^2)``
    (exact for uniform coverage of the visible half; about 10 % low when
    grazing surfaces get fewer points).  Along the view, the centre lies one
    radius behind the front surface (median depth of the central points).

    ``view`` (2,) points from the tube towards the cameras; None (or a short
    vector: the tube points at the cameras) assumes symmetric coverage.
    """
    if len(xy) < 8:
        return None
    m = np.median(xy, axis=0)
    q = xy - m
    if view is None or np.linalg.norm(view) < 0.3:
        # no camera side known (a tube pointing at the cameras, seen from above and
        # below): treat the coverage as symmetric, centre = trimmed mean, and
        # r^2 = mean |p - c|^2 - 2 sigma^2 whatever the angular coverage
        c = np.zeros(2)
        keep = np.ones(len(q), bool)
        for _ in range(4):
            c = q[keep].mean(axis=0)
            rr = np.linalg.norm(q - c, axis=1)
            r = float(np.sqrt(max(np.mean(rr[keep] ** 2) - 2 * sigma ** 2, 1e-6)))
            keep = rr < r + 2.5 * sigma
            if keep.sum() < 6:
                return None
        n = int(keep.sum())
        se = float(np.hypot(np.sqrt(1.0 / n) * (r + sigma), 2 * sigma ** 2 * 0.15 / max(r, 0.25 * sigma)))
        return _Section(m + c, np.array([1.0, 0]), np.zeros(2), 0.0, 0.0, r, se, n, sigma)
    view = np.asarray(view, float) / np.linalg.norm(view)
    lat = np.array([-view[1], view[0]])
    x, y = q @ lat, q @ view
    xc = float(np.median(x))
    r = 0.03
    keep = np.ones(len(x), bool)
    for _ in range(4):  # trim points of crossing members beyond the silhouette
        xc = float(np.mean(x[keep]))
        r = float(np.sqrt(max(2 * (np.mean((x[keep] - xc) ** 2) - sigma ** 2), 1e-6)))
        keep = np.abs(x - xc) < r + 2.5 * sigma
        if keep.sum() < 6:
            return None
    cen = keep & (np.abs(x - xc) < 0.5 * r)
    yf = float(np.median(y[cen])) if cen.sum() >= 5 else float(np.median(y))
    n = int(keep.sum())
    # sampling error plus the effect of a 15 % uncertain local noise level
    # (r^2 = 2 var - 2 sigma^2 makes r sensitive to sigma when sigma ~ r)
    se = float(np.hypot(np.sqrt(2.0 / n) * (r + sigma), 2 * sigma ** 2 * 0.15 / max(r, 0.25 * sigma)))
    return _Section(m, lat, view, xc, yf, r, se, n, sigma)


def _a_inv(rbar: float) -> float:
    """Inverse of A(k) = I1(k) / I0(k) (Best and Fisher's approximation)."""
    rbar = min(max(rbar, 1e-6), 0.98)
    if rbar < 0.53:
        return 2 * rbar + rbar ** 3 + 5 * rbar ** 5 / 6
    if rbar < 0.85:
        return -0.4 + 1.39 * rbar + 0.43 / (1 - rbar)
    return 1 / (rbar ** 3 - 4 * rbar ** 2 + 3 * rbar)


def em_centre(xy: np.ndarray, sigma: float, radius: float, view: np.ndarray, start: np.ndarray,
              grid: int = 48, iterations: int = 40, floor: float = 0.1,
              deck: tuple | None = None) -> np.ndarray:
    """Maximum-likelihood centre of a circle of known ``radius`` seen from one side.

    Generative model: a point is the circle point at angle psi plus Gaussian noise
    of std ``sigma``; psi follows a von Mises density (mean direction and
    concentration free, the coverage of the visible side) mixed with a uniform
    ``floor``; points of other members are a uniform outlier class.  EM on a grid
    of angles: the centre's M-step is a weighted mean, the von Mises parameters
    come from the resultant of the responsibilities.  Unlike a geometric circle
    fit, which pulls the centre about a centimetre towards the visible side
    when the noise is half the radius, the bias left is a few millimetres.

    ``deck`` = (up (2,), top): the tube carries a deck whose upper surface is at
    ``up . p = top``.  Points of the deck's edge, just above the tube and within
    its voxels, are then a class of their own: uniform between the tube's top
    and the deck top (blurred by the noise), with a weight EM estimates.
    """
    g = np.linspace(-np.pi, np.pi, grid, endpoint=False)
    U = np.column_stack([np.cos(g), np.sin(g)])
    mu, kappa = float(np.arctan2(view[1], view[0])), 1.0
    c = np.asarray(start, float).copy()
    # outlier density: uniform over the 16 cm square the points were taken from
    log_out = np.log(0.05) - np.log(0.16 ** 2)
    pi_deck = 0.2
    with np.errstate(all="ignore"):  # degenerate sections are caught below
        return _em_loop(xy, sigma, radius, c, g, U, mu, kappa, log_out, pi_deck, floor,
                        grid, iterations, deck)


def _em_loop(xy, sigma, radius, c, g, U, mu, kappa, log_out, pi_deck, floor, grid, iterations, deck):
    start = c.copy()
    for _ in range(iterations):
        if not np.isfinite(kappa) or not np.isfinite(mu):
            break
        w = np.exp(kappa * (np.cos(g - mu) - 1))
        w = (1 - floor) * w / w.sum() + floor / grid
        d2 = ((xy[:, None, :] - c - radius * U[None]) ** 2).sum(-1)
        lg = np.log(w)[None] - d2 / (2 * sigma ** 2) - np.log(2 * np.pi * sigma ** 2)
        top = lg.max(axis=1, keepdims=True)
        lin = np.log(np.exp(lg - top).sum(axis=1)) + top[:, 0]
        others = np.full(len(xy), log_out)
        if deck is not None:
            up, deck_top = np.asarray(deck[0], float), float(deck[1])
            lo = float(c @ up) + radius
            h = max(deck_top - lo, 2 * sigma)
            zz = xy @ up
            from scipy.special import ndtr

            band = np.log(np.clip(ndtr((deck_top - zz) / sigma) - ndtr((lo - zz) / sigma), 1e-300, None))
            band += np.log(max(pi_deck, 1e-6)) - np.log(h * 2 * radius)
            others = np.logaddexp(others, band)
        p_in = 1 / (1 + np.exp(np.clip(others - lin, -50, 50)))
        resp = np.exp(lg - top)
        resp /= resp.sum(axis=1, keepdims=True)
        resp *= p_in[:, None]
        tot = p_in.sum()
        if tot < 3:
            break
        if deck is not None:
            pi_deck = float(np.clip(1 - tot / len(xy), 0.01, 0.6))
        c_new = (p_in[:, None] * xy - radius * (resp @ U)).sum(axis=0) / tot
        if not np.all(np.isfinite(c_new)):  # degenerate section: keep the last centre
            break
        h = resp.sum(axis=0) / tot
        C, S = float(h @ np.cos(g)), float(h @ np.sin(g))
        mu, kappa = float(np.arctan2(S, C)), _a_inv(float(np.hypot(C, S)))
        if np.linalg.norm(c_new - c) < 1e-5:
            c = c_new
            break
        c = c_new
    return c if np.all(np.isfinite(c)) else start


def _frame(d: np.ndarray):
    e1 = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(d, e1)


def section_of(pts: np.ndarray, seg: _Seg, sigma: float, reach: float = 0.08,
               view3: np.ndarray = np.array([0, 1.0, 0])):
    """Cross-section statistics of the raw points around a segment (facade frame,
    cameras in front of the facade, +s).  Returns (_Section, t values) or None."""
    d = seg.d
    r = pts - seg.p
    t = r @ d
    sel = (t > seg.t0 - 0.1) & (t < seg.t1 + 0.1)
    radial = r[sel] - np.outer(t[sel], d)
    ok = np.linalg.norm(radial, axis=1) < reach
    if ok.sum() < 8:
        return None
    e1, e2 = _frame(d)
    q = radial[ok]
    xy = np.column_stack([q @ e1, q @ e2])
    v3 = view3 - (view3 @ d) * d
    sec = cross_section(xy, sigma, np.array([v3 @ e1, v3 @ e2]))
    if sec is None:
        return None
    return sec, t[sel][ok], xy


def shared_radius(sections: list, r0: float, r0_sd: float) -> tuple[float, float]:
    """Scaffold-wide tube radius and the spread of true radii around it.

    Scaffold tubes come in one or two standard sizes (EN 39: 48.3 mm), so the
    tubes of one scaffold inform each other: an empirical-Bayes estimate of the
    common radius (robust weighted median of the per-tube estimates, itself
    shrunk towards the prior ``r0 +- r0_sd``) and of the between-tube spread
    ``tau`` (method of moments).  Each tube's radius is then its own estimate
    shrunk towards the common one (:func:`posterior_radius`); a tube of a
    different size with good support keeps its own value.
    """
    if not sections:
        return r0, r0_sd
    r = np.array([s.r for s in sections])
    se = np.array([s.se for s in sections])
    w = 1 / se ** 2
    o = np.argsort(r)
    cw = np.cumsum(w[o])
    R = float(r[o][np.searchsorted(cw, cw[-1] / 2)])
    mad = 1.4826 * np.median(np.abs(r - R))
    tau2 = max(mad ** 2 - np.median(se ** 2), (0.05 * R) ** 2)
    se_R = 1.2533 * np.sqrt(1.0 / w.sum() + tau2 / len(r))
    R = float((R / se_R ** 2 + r0 / r0_sd ** 2) / (1 / se_R ** 2 + 1 / r0_sd ** 2))
    return R, float(np.sqrt(tau2))


def posterior_radius(sec, R: float, tau: float) -> float:
    wd, wp = 1 / sec.se ** 2, 1 / tau ** 2
    return float((wd * sec.r + wp * R) / (wd + wp))


def _two_section_axis(seg: _Seg, sec, xy: np.ndarray, t: np.ndarray, radius: float, p: np.ndarray):
    """Axis (point, direction) through the cross-section centres of the two halves of
    an oblique tube, kept in its row plane when nearly in it; None if a half is thin."""
    e1, e2 = _frame(seg.d)
    mid = 0.5 * (seg.t0 + seg.t1)
    pts = []
    for half in (t < mid, t >= mid):
        if half.sum() < 30:
            return None
        h = cross_section(xy[half], sec.sigma, sec.view)
        if h is None:
            return None
        c = em_centre(xy[half], sec.sigma, radius, sec.view, h.centre(radius))
        if np.hypot(*c) > 0.06:
            return None
        pts.append(seg.p + c[0] * e1 + c[1] * e2 + float(np.mean(t[half])) * seg.d)
    d = pts[1] - pts[0]
    if abs(d[1]) < np.sin(np.radians(5)) * np.linalg.norm(d):
        d[1] = 0.0
    d /= np.linalg.norm(d)
    if d @ seg.d < np.cos(np.radians(5)):  # a large turn means the halves are unreliable
        return None
    return 0.5 * (pts[0] + pts[1]), d


def _deck_above(seg: _Seg, planes: np.ndarray | None, c2: np.ndarray, radius: float):
    """(up, top) in the cross-section frame of a horizontal tube when a deck rests on
    it: a horizontal plane-class surface within 12 cm above the tube top, over the
    tube (scaffold decks lie on ledgers and transoms).  None otherwise."""
    if planes is None or len(planes) < 20:
        return None
    e1, e2 = _frame(seg.d)
    axis = seg.p + c2[0] * e1 + c2[1] * e2
    r = planes - axis
    t = r @ seg.d
    radial = r - np.outer(t, seg.d)
    across = radial - np.outer(radial[:, 2], [0, 0, 1.0])
    m = ((t > seg.t0) & (t < seg.t1) & (np.linalg.norm(across, axis=1) < 0.15)
         & (radial[:, 2] > radius) & (radial[:, 2] < radius + 0.12))
    if m.sum() < max(20, 15 * (seg.t1 - seg.t0)):
        return None
    top = float(np.median(radial[m, 2]))
    up2 = np.array([e1[2], e2[2]])
    return up2, top + float(c2 @ up2)
