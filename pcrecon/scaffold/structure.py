"""Scaffold elements inferred from the structure when the points are too few to
grow and fit them (facade coordinates as in :mod:`pcrecon.scaffold.tubes`)."""

from __future__ import annotations

import numpy as np

from pcrecon.scaffold.tubes import Tube

#: thresholds of the structural transom search (metres unless said), with their reasons
TRANSOM = dict(
    half_width=0.1,     # |u - standard's u| of the points searched: a transom lies on the node line
                        # (tubes.TRANSOM_SNAP puts grown ones there too), a deck end 4-5 cm beside it
    below=0.14,         # its axis down to this far below a lift's ledger axis (hung under the deck)
    above=0.075,        # and up to this far above (resting on the ledgers: two radii, 4.8 cm, up)
    z_step=0.002,       # grid of the axis height: the section's z is known to ~2 mm (rays ~level)
    overhang=0.2,       # a tube-and-coupler transom runs on 10-15 cm past the outer row
    lateral=0.004,      # section noise across the rays: 1-3 mm angular noise + the range noise's
                        # share along z at the 5-15 degree elevations of a scaffold 20-30 m away
    min_points=6,       # points on the transom's section
    min_cover=0.4,      # share of the span between the rows they cover in 10 cm bins (a transom
                        # under a deck is seen through the slot over the outer ledger, in pieces)
    min_cap=3,          # points beyond the outer row's tubes that place an overhanging end
    level_tol=0.06,     # ledgers this close in z are one level
    row_tol=0.12,       # a standard belongs to a row within this distance across the facade
)


def _rows(facade, std_s: np.ndarray) -> tuple[float, float] | None:
    """(inner, outer) row distances: the facade's row planes, a missing one from the standards
    (a row hidden behind the other is often no RANSAC plane while its standards were grown)."""
    s0, s1 = facade.inner, facade.outer
    if s1 is None or not len(std_s):
        return None
    if s0 is None:
        inner = std_s[std_s < s1 - 0.3]
        if not len(inner):
            return None
        s0 = float(np.median(inner))
    return float(s0), float(s1)


def _lift_levels(ledgers: list, s0: float, s1: float) -> list[float]:
    """z of the ledger levels of either row, one per level (the bays' ledgers differ by
    millimetres).  Guard-rail levels are among them: no points lie on a transom's line
    there, and the evidence test rejects them; requiring a ledger in both rows would lose
    the lifts whose inner ledgers are hidden behind the outer row."""
    tol = TRANSOM["row_tol"]
    zs = sorted(float(ab[0, 2]) for ab in ledgers
                if min(abs(ab[0, 1] - s0), abs(ab[0, 1] - s1)) < tol)
    out: list[float] = []
    for z in zs:
        if not out or z - out[-1] > TRANSOM["level_tol"]:
            out.append(z)
    return out


def _explained(p: np.ndarray, tubes_usz: list, sigma: float) -> np.ndarray:
    """(n,) bool: points on a known standard, ledger or brace: within the radius of its axis
    across the rays and the radius plus 3 range-noise std along them (s)."""
    out = np.zeros(len(p), bool)
    for (a, b), r in tubes_usz:
        d = b - a
        L = np.linalg.norm(d)
        if L <= 0:
            continue
        d = d / L
        q = p - a
        t = q @ d
        rad = q - np.outer(t, d)
        along_s = rad[:, 1]
        rest = np.linalg.norm(rad - np.outer(along_s, [0, 1.0, 0]), axis=1)
        e = (along_s / (r + 3 * sigma)) ** 2 + (rest / (r + TRANSOM["lateral"])) ** 2
        out |= (t > -r) & (t < L + r) & (e < 1)
    return out


def _section_height(du: np.ndarray, dz: np.ndarray, cap: np.ndarray, radius: float, zs: np.ndarray):
    """Log-likelihood (len(zs),) of axis heights ``zs``: points between the rows lie on the
    tube's circle (its sides and underside, seen through the gaps), points of its end cap
    inside the disc; the rest uniform over the searched box."""
    sl = TRANSOM["lateral"]
    rho = np.hypot(du[None, :], dz[None, :] - zs[:, None])
    on_circle = -0.5 * ((rho - radius) / sl) ** 2 - np.log(sl * np.sqrt(2 * np.pi) * 2 * np.pi * radius)
    in_disc = np.where(rho < radius + sl, -np.log(np.pi * (radius + sl) ** 2), -50.0)
    model = np.where(cap[None, :], in_disc, on_circle)
    box = 2 * TRANSOM["half_width"] * (TRANSOM["below"] + TRANSOM["above"] + 2 * radius)
    return np.logaddexp(np.log(0.8) + model, np.log(0.2) - np.log(box)).sum(axis=1)


def _transom_at(p: np.ndarray, u: float, zl: float, s0: float, s1: float, radius: float, sigma: float):
    """(z, inner end, outer end, points) of a transom at standard ``u`` and lift ``zl`` from
    the unexplained points ``p`` near it, or None when they do not show one."""
    T = TRANSOM
    du, dz = p[:, 0] - u, p[:, 2]
    # beyond the outer row's tubes (ledger, standard, coupler) only the transom's end is seen
    cap = p[:, 1] > s1 + radius + 2.5 * sigma
    zs = np.arange(zl - T["below"], zl + T["above"] + 1e-9, T["z_step"])
    ll = _section_height(du, dz, cap, radius, zs)
    z0 = float(zs[int(np.argmax(ll))])
    rho = np.hypot(du, dz - z0)
    # at the rows the standards' ends, couplers and node clutter crowd the node line: the
    # transom shows between them and past the outer row
    node = np.minimum(np.abs(p[:, 1] - s0), np.abs(p[:, 1] - s1)) < radius + 3 * sigma
    on = np.where(cap, rho < radius + 2 * T["lateral"], np.abs(rho - radius) < 2.5 * T["lateral"]) & ~node
    n = int(on.sum())
    end = s1
    if (on & cap).sum() >= T["min_cap"]:
        end = max(s1, float(np.median(p[on & cap, 1])))
    # the seen extent: sides and underside between the rows, the end cap past the outer one
    bins = np.unique(((np.clip(p[on, 1], s0, end) - s0) / 0.1).astype(int))
    span = max(int(np.ceil((end - s0) / 0.1)), 1)
    # a line, not a surface: the band beside it (twice as wide) holds fewer points
    ring = (np.abs(du) > radius + 0.02) & (np.abs(du) < radius + 0.08) & (np.abs(dz - z0) < radius)
    if n < T["min_points"] or len(bins) / span < T["min_cover"] or ring.sum() > n:
        return None
    return z0, s0, end, n


def sparse_transoms(usz: np.ndarray, tubes: list, facade, sigma: float) -> list[Tube]:
    """Transoms too sparse for the classifier and region growing, found from the
    scaffold's structure instead.

    A laser 20-30 m in front sees a transom end-on: its end cap, and its sides and
    underside only where rays pass through the slot between the outer ledger and the
    deck it carries, a few points along its length.  A transom joins the rows at a
    standard's ``u`` at every lift (a level with ledgers in both rows): hung under the
    deck or resting on the ledgers, overhanging the outer row or not.  For every
    standard and lift without a transom, the points ``usz`` (all points of the facade,
    facade coordinates) near that node line that no standard, ledger or brace explains
    are tested: the axis height by likelihood (:func:`_section_height`), then enough of
    them on the section and spread between the rows (:data:`TRANSOM`).  The radius is the
    scaffold's common one (``radius_source`` 'catalogue': too few points to fit); the
    outer end is the end cap when it is seen past the outer row.
    """
    loc = [(facade.local(np.vstack([t.start, t.end])), t) for t in tubes]
    common = [t.radius for t in tubes if t.radius_source == "catalogue"]
    std = [ab for ab, t in loc if t.role == "standard"]
    rows = _rows(facade, np.array([ab[0, 1] for ab in std]))
    if rows is None or not common:
        return []
    s0, s1 = rows
    radius = float(np.median(common))
    T = TRANSOM
    nodes = sorted({round(float(ab[0, 0]), 3) for ab in std
                    if min(abs(ab[0, 1] - s0), abs(ab[0, 1] - s1)) < T["row_tol"]})
    us: list[float] = []
    for u in nodes:  # an inner and an outer standard on one node line: one transom
        if not us or u - us[-1] > T["row_tol"]:
            us.append(u)
    levels = _lift_levels([ab for ab, t in loc if t.role == "ledger"], s0, s1)
    have = [ab for ab, t in loc if t.role == "transom"]
    others = [(ab, t.radius) for ab, t in loc if t.role != "transom"]
    box = ((usz[:, 1] > s0 - 0.05) & (usz[:, 1] < s1 + T["overhang"])
           & (usz[:, 2] > min(levels, default=0) - T["below"] - 2 * radius)
           & (usz[:, 2] < max(levels, default=0) + T["above"] + 2 * radius))
    cand = usz[box]
    cand = cand[~_explained(cand, others, sigma)]
    out = []
    for u in us:
        for zl in levels:
            if any(abs(h[0, 0] - u) < 0.15 and abs(h[0, 2] - zl) < 0.15 for h in have):
                continue
            m = ((np.abs(cand[:, 0] - u) < T["half_width"]) & (cand[:, 2] > zl - T["below"] - 2 * radius)
                 & (cand[:, 2] < zl + T["above"] + 2 * radius))
            got = _transom_at(cand[m], u, zl, s0, s1, radius, sigma)
            if got is None:
                continue
            z0, a, b, n = got
            w = facade.world(np.array([[u, a, z0], [u, b, z0]]))
            ev = dict(noise_model="range", note="too few points to fit: the scaffold's common size",
                      radius_resolved=False, points=n, found="from the structure (standard and lift)")
            out.append(Tube(w[0], w[1], radius, "transom", n, float("nan"), "catalogue", ev))
            have.append(np.array([[u, a, z0], [u, b, z0]]))
    return out
