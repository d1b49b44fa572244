"""The wall surface: its offset and noise from a distance histogram, the surface / band /
behind-the-wall split of a wall's points, the point spacing and the image pixel.

Frames as in :mod:`.frame`: ``s`` along the wall, ``t`` up, ``d`` from the face into the
room, metres; ``dr = d - d0`` is the distance from the measured surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.manhattan.openings.frame import FRONT_REACH
from pcrecon.manhattan.openings.index import BlockIndex

HBIN = 1e-4  # m, bin of the distance histogram (surface offset and noise)
SPACING_CELL = 0.10  # m, cell of the density count of the wall spacing (a few points per cell)
DEFAULT_SPACING = 0.0125  # m, spacing assumed on a wall with too few surface points to count
# the surface beyond the buffer wins only as a clearly better plane (:meth:`DistanceHistogram.surface`):
FRONT_OVERLAP = 0.03  # m, the front window starts this far inside the buffer (a surface at its edge)
FRONT_DENSER = 2.0  # times the points within 2 cm of the plane
FRONT_SHARPER = 2.0  # times smaller sigma (a wall surface is a plane to the noise; a reveal's mode is not)


@dataclass(frozen=True)
class SurfaceFit:
    """The measured wall surface of one wall plane.

    d0 : offset of the surface from the face (m, + into the room); sigma : its noise
    (robust, m); tol : |dr| of the "surface" points (m: ``surface_tol`` or 4 sigma within
    1 .. 4 cm).
    """

    d0: float
    sigma: float
    tol: float


class DistanceHistogram:
    """Fine histogram of the distances d to the face over the whole selected range.

    The selected points have -max_wall_thickness - 0.1 < d < buffer + FRONT_REACH, so
    with two spare bins at each end no point falls outside (no clipping); a bin edge
    lies exactly at -buffer.
    """

    def __init__(self, buffer: float, depth: float):
        self.buffer = buffer
        self.w = HBIN
        self.k_lo = int(np.ceil((depth + 0.1 - buffer) / self.w)) + 2  # bins below -buffer
        self.e0 = -buffer - self.k_lo * self.w
        self.nh = self.k_lo + int(np.ceil((2 * buffer + FRONT_REACH) / self.w)) + 2

    def counts(self, d):
        q = d - self.e0
        q *= 1.0 / self.w
        return np.bincount(q.astype(np.intp), minlength=self.nh)

    def surface(self, h) -> tuple:
        """Offset of the wall surface from the face and its noise sigma (robust), from the histogram.

        The plane of :meth:`window_fit` within +-buffer; but when that is no plane
        (its sigma FRONT_SHARPER times the one further in front, with FRONT_DENSER
        times fewer points) the plane up to FRONT_REACH in front of the buffer: the
        model's face may lie inside a wall that is mostly holes (Duplex: a wall of
        stacked windows put 22-29 cm behind its surface), and then the mode within
        +-buffer is a reveal's or nothing's; (0, 3 mm) when fewer than 20 points lie
        within +-buffer.
        """
        inner = self.window_fit(h, -self.buffer, self.buffer)
        if inner is None:
            return 0.0, 0.003
        d0, sigma, n = inner
        outer = self.window_fit(h, self.buffer - FRONT_OVERLAP, self.buffer + FRONT_REACH - 0.01)
        if outer is not None and outer[2] >= FRONT_DENSER * n and outer[1] * FRONT_SHARPER <= sigma:
            return outer[0], outer[1]
        return d0, sigma

    def window_fit(self, h, lo: float, hi: float):
        """``(d, sigma, n)`` of the densest plane between ``lo`` and ``hi`` (m), or None.

        The mode of 5 mm bins (smoothed by [1, 2, 1] so that one noisy bin does not
        win), the median within 1.5 cm of it, then the median and MAD sigma within
        2 cm of that median (medians to a fraction of a bin; n: the points there);
        None when fewer than 20 points lie in the window; the mode itself (sigma 3
        mm) when fewer than 10 lie near it.
        """
        w = self.w
        k0 = int(round((lo - self.e0) / w))
        k1 = min(k0 + int(round((hi - lo) / w)), len(h))
        lo = self.e0 + k0 * w
        hin = h[k0:k1].astype(np.float64)
        if hin.sum() < 20:
            return None
        bins = np.arange(lo, lo + (k1 - k0) * w + 0.005, 0.005)
        nbc = len(bins) - 1
        f = int(round(0.005 / w))
        m = min(nbc, len(hin) // f)
        hc = np.zeros(nbc)
        hc[:m] = hin[: m * f].reshape(m, f).sum(axis=1)
        if m < nbc:
            hc[m] = hin[m * f :].sum()
        hs = np.convolve(hc, [1, 2, 1], mode="same")
        peak = 0.5 * (bins[np.argmax(hs)] + bins[np.argmax(hs) + 1])
        hi = lo + len(hin) * w
        edges = lo + np.arange(len(hin) + 1) * w
        cum = np.concatenate([[0.0], np.cumsum(hin)])

        def median(a, b):
            clo, chi = np.interp([a, b], edges, cum)
            return float(np.interp(0.5 * (clo + chi), cum, edges)), chi - clo

        d0, nn = median(max(peak - 0.015, lo), min(peak + 0.015, hi))
        if nn < 10:
            return float(peak), 0.003, float(nn)
        lo2, hi2 = max(d0 - 0.02, lo), min(d0 + 0.02, hi)
        med, n2 = median(lo2, hi2)
        r = np.arange(0.0, 0.04 + w, 0.25 * w)
        G = np.interp(np.minimum(med + r, hi2), edges, cum) - np.interp(np.maximum(med - r, lo2), edges, cum)
        sigma = 1.4826 * float(np.interp(0.5 * n2, G, r))
        return med, max(sigma, 1e-4), float(n2)


def fit_surface(spec: DistanceHistogram, hist: np.ndarray, surface_tol: float | None) -> SurfaceFit:
    """:class:`SurfaceFit` from a wall's distance histogram (``surface_tol`` None: 4 sigma)."""
    d0, sigma = spec.surface(hist)
    tol = float(surface_tol) if surface_tol is not None else float(np.clip(4.0 * sigma, 0.01, 0.04))
    return SurfaceFit(d0, sigma, tol)


def spacing_from_counts(counts: np.ndarray | None) -> float:
    """Point spacing in the sparse parts of a wall (m) from its points per SPACING_CELL cell.

    The sparse parts are the 25th percentile of the occupied cells (partly covered cells
    at holes and shadows read as sparse, so not lower), whose spacing is
    ``1 / sqrt(density)``; None (too few points to count): DEFAULT_SPACING.
    """
    if counts is None:
        return DEFAULT_SPACING
    counts = counts[counts > 0]
    rho = float(np.percentile(counts, 25)) / (SPACING_CELL * SPACING_CELL)
    return float(1.0 / np.sqrt(max(rho, 1.0)))


def auto_grid(spacing: float) -> float:
    """Wall image pixel: twice the sparse point spacing, within 1.5 .. 5 cm (paper: 2 - 2.5 cm).

    The pixel must exceed the gaps between neighbouring points in the sparse
    parts of the wall, or a solid wall looks porous.
    """
    return float(np.clip(2.0 * spacing, 0.015, 0.05))


def split(s, t, d, d0, tol, back, buffer, deep, hlo, hhi):
    """Surface / band / behind-the-surface points of one part of a group."""
    dr = d - d0
    surf = np.abs(dr) <= tol
    k = np.flatnonzero(surf)
    S, T = s[k], t[k]
    band = (dr > -back) & (dr < buffer)
    sb = None if (tol < back and tol < buffer) else band[k]
    band &= ~surf
    k = np.flatnonzero(band)
    BS, BT = s[k], t[k]
    k = np.flatnonzero((dr < -tol) & (dr > -deep))
    DS, DT, DR = s[k], t[k], dr[k]
    # seen-into-the-wall points (hlo < dr < hhi), a subset of the deep ones
    k = np.flatnonzero((DR < hhi) & (DR > hlo))
    return S, T, sb, BS, BT, (DS, DT, DR), (DS[k], DT[k], DR[k])



@dataclass(frozen=True, eq=False)
class WallParts:
    """A wall plane's points after the split at the measured surface, part by part (one part
    per task of the point pass, so the later passes run on the parts in parallel).

    S, T : per part, surface points (s, t); SB : per part, which surface points lie in
    the band (None: all); BS, BT : per part, band points off the surface; deep : the
    points behind the surface (s, t, dr) for box queries; HS, HT, HR : the points just
    behind it (seen-into-the-wall), all parts; surf : the surface points for box
    queries; nS : surface points in all; smin .. tmax : their extent (0 when none).
    """

    S: list
    T: list
    SB: list
    BS: list
    BT: list
    deep: BlockIndex
    HS: np.ndarray
    HT: np.ndarray
    HR: np.ndarray
    surf: BlockIndex
    nS: int
    smin: float
    smax: float
    tmin: float
    tmax: float

    @classmethod
    def from_pieces(cls, pieces: list) -> "WallParts":
        """From the :func:`split` of each part."""
        S = [q[0] for q in pieces]
        T = [q[1] for q in pieces]
        cat = lambda k: np.concatenate([q[6][k] for q in pieces]) if pieces else np.zeros(0)  # noqa: E731
        ne = [len(x) > 0 for x in S]
        return cls(
            S=S, T=T, SB=[q[2] for q in pieces], BS=[q[3] for q in pieces], BT=[q[4] for q in pieces],
            deep=BlockIndex([q[5] for q in pieces]), HS=cat(0), HT=cat(1), HR=cat(2),
            surf=BlockIndex([(q[0], q[1]) for q in pieces]), nS=sum(len(x) for x in S),
            smin=min((x.min() for x, e in zip(S, ne) if e), default=0.0),
            smax=max((x.max() for x, e in zip(S, ne) if e), default=0.0),
            tmin=min((x.min() for x, e in zip(T, ne) if e), default=0.0),
            tmax=max((x.max() for x, e in zip(T, ne) if e), default=0.0),
        )

    def strip(self, s0: float, s1: float, t0: float, t1: float, tol: float, thick: float) -> tuple:
        """Surface points (s, t) and reveal points (s, t, depth) of a box."""
        S, T = self.surf.query(s0, s1, t0, t1)
        RS, RT, DR = self.deep.query(s0, s1, t0, t1)
        r = (DR < -tol) & (DR > -thick)
        return S, T, RS[r], RT[r], -DR[r]
