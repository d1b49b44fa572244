"""Scaffold elements inferred from the structure when the points are too few to
grow and fit them (facade coordinates as in :mod:`pcrecon.scaffold.tubes`)."""

from __future__ import annotations

import numpy as np

from pcrecon.scaffold.tubes import Tube


def sparse_transoms(usz: np.ndarray, tubes: list, facade, sigma: float, min_points: int = 6,
                    min_cover: float = 0.5) -> list[Tube]:
    """Transoms too sparse for the classifier and region growing (a laser 20-30 m in
    front sees a tube pointing at it as a thin line of points, which the outlier
    filter thins further), found from the scaffold's structure instead.

    A transom joins an inner and an outer standard at the same ``u`` at a deck level,
    just below the ledgers.  For every such standard pair and ledger level without a
    transom, the points ``usz`` (all points of the facade, facade coordinates) in a
    box between the rows are tested: a transom's points concentrate within a tube
    radius of one (u, z) line (a deck above spreads over the bay), and they cover
    ``min_cover`` of the span between the rows in 10 cm bins.  The radius is the
    scaffold's common one (``radius_source`` 'catalogue': too few points to fit).
    """
    if facade.inner is None or facade.outer is None:
        return []
    loc = [(facade.local(np.vstack([t.start, t.end])), t) for t in tubes]
    std = [(ab[0], t) for ab, t in loc if t.role == "standard"]
    common = [t.radius for t in tubes if t.radius_source == "catalogue"]
    if not std or not common:
        return []
    from pcrecon.scaffold import radius as rd

    radius = float(np.median(common))
    lateral = float(np.median([t.radius_evidence.get("lateral_noise_m", sigma) for t in tubes
                               if t.radius_source == "catalogue"]))
    have = [ab for ab, t in loc if t.role == "transom"]
    s0, s1 = facade.inner, facade.outer
    out = []
    for a, _ in std:
        if abs(a[1] - s0) > 0.12:
            continue
        if not any(abs(b[0] - a[0]) < 0.12 and abs(b[1] - s1) < 0.12 for b, _ in std):
            continue
        levels = sorted({round(float(ab[0, 2]), 2) for ab, t in loc if t.role == "ledger"
                         and min(abs(ab[:, 0] - a[0])) < 0.15})
        for zl in levels:
            if any(abs(h[0, 0] - a[0]) < 0.15 and abs(h[0, 2] - zl) < 0.15 for h in have):
                continue
            q = _transom_line(usz, a[0], zl, s0, s1, radius, sigma, min_points, min_cover)
            if q is None:
                continue
            # the points lie on the side facing the scanner: centre by likelihood, with the
            # viewing direction in the (u, z) section free
            xy = q[:, [0, 2]]
            v = rd.best_view(xy, radius, sigma, lateral, np.zeros(2))
            (u0, z0), _ = rd.fit_centre(xy, radius, v, sigma, lateral, rd.start_for(xy, radius, v))
            n = len(q)
            w = facade.world(np.array([[u0, s0, z0], [u0, s1, z0]]))
            ev = dict(noise_model="range", note="too few points to fit: the scaffold's common size",
                      points=n)
            out.append(Tube(w[0], w[1], radius, "transom", n, float("nan"), "catalogue", ev))
            have.append(np.array([[u0, s0, z0], [u0, s1, z0]]))
    return out


def _transom_line(usz, u, zl, s0, s1, radius, sigma, min_points, min_cover):
    """The points (k, 3) of a transom's line near standard ``u`` and ledger level ``zl``, or None."""
    m = ((np.abs(usz[:, 0] - u) < 0.12) & (usz[:, 1] > s0 + 0.06) & (usz[:, 1] < s1 - 0.06)
         & (usz[:, 2] > zl - 0.16) & (usz[:, 2] < zl + 0.06))
    p = usz[m]
    if len(p) < min_points:
        return None
    reach = radius + 1.5 * sigma
    best = None
    for uc in np.arange(u - 0.08, u + 0.081, 0.01):
        for zc in np.arange(zl - 0.14, zl + 0.041, 0.01):
            d = np.hypot(p[:, 0] - uc, p[:, 2] - zc)
            n = int((d < reach).sum())
            if best is None or n > best[2]:
                best = (uc, zc, n)
    uc, zc, n = best
    on = np.hypot(p[:, 0] - uc, p[:, 2] - zc) < reach
    ring = (np.abs(p[:, 0] - uc) > reach + 0.02) & (np.abs(p[:, 0] - uc) < reach + 0.08) \
        & (np.abs(p[:, 2] - zc) < reach)
    bins = np.unique(((p[on, 1] - s0) / 0.1).astype(int))
    span = max(int(np.ceil((s1 - s0 - 0.12) / 0.1)), 1)
    # a line, not a surface: the band beside it (twice as wide) holds fewer points
    if n < min_points or len(bins) / span < min_cover or ring.sum() > n:
        return None
    return p[on]
