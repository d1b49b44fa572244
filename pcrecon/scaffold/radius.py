"""Tube radius by model selection over the standard tube catalogue.

A scan sees a tube from one side, and a laser's noise lies along its rays: a
circle fitted to a noisy half-arc trades curvature for noise and comes out
small (at 1 cm range noise on a 48.3 mm tube, about 15 mm for 24 mm).  The
range noise, however, leaves the silhouette sharp: across the rays a point lies
within one radius of the axis up to the small angular noise.  The model here
says exactly that, for a cross-section (points in the plane normal to the
tube's axis) seen along the unit direction ``v`` (towards the scanner) with
lateral unit ``l``:

* lateral position ``x = (p - c) . l``: uniform on [-R, R] (a scanner's rays
  are parallel at 20-30 m and evenly spaced) blurred by the lateral noise
  ``sigma_l``;
* depth ``y = (p - c) . v``: the front surface ``sqrt(R^2 - x^2)`` plus the range
  noise ``sigma_r`` (the noise measured on the wall);
* a uniform outlier class (crossing members, deck edges, mixed pixels).

For every catalogue radius the centre is fitted by maximum likelihood with the
radius fixed, and the catalogue values are compared by their likelihoods; a
free radius (profile likelihood) is only reported when the data resolve it and
it is no catalogue size.  Photogrammetric clouds have isotropic noise: the same
model with ``sigma_l = sigma_r``; which of the two a scan has is decided once
per scaffold by the pooled likelihood (:func:`noise_model`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: outside diameters of common steel tubes, metres: 48.3 mm is the scaffold tube
#: (EN 39, EN 12811-1); 33.7, 42.4, 60.3 and 76.1 mm are the neighbouring sizes
#: of EN 10255 / EN 10219 (guard rails, aluminium systems, heavy standards)
CATALOGUE_DIAMETERS = (0.0337, 0.0424, 0.0483, 0.0603, 0.0761)
CATALOGUE = tuple(d / 2 for d in CATALOGUE_DIAMETERS)
#: the size a tube gets when its own section does not resolve one: the scaffold tube
#: (EN 39 48.3 mm).  Not the scaffold's pooled most likely size (:func:`noise_model`):
#: at 1.5 cm range noise the model leans 1-2 mm small on 48.3 mm tubes, and the pooled
#: sections (all at the ``max_points`` cap, so the first 15 in list order) of a two-lift
#: scaffold were half its 42.4 mm top rails (seed 6: 7 of 15), so the pooled size came
#: out 42.4 mm and every unresolved 48.3 mm tube followed it (issue 21)
DEFAULT = CATALOGUE_DIAMETERS.index(0.0483)

#: parameters of the model and of the decisions, with their reasons
PARAMS = dict(
    outlier_fraction=0.1,      # crossing members and deck edges inside the 8 cm reach
    outlier_box=0.16,          # side of the square the section points come from, m
    lateral_noise=(0.002, 0.005),  # laser angular noise / beam width candidates, m
    switch_evidence=6.0,       # log-likelihood a tube needs to leave the scaffold's size
                               # (a Bayes factor of ~400: the model is only approximate)
    free_se_max=0.0008,        # a free radius must be known to 0.8 mm (a quarter of the
                               # 3 mm gap between 42.4 and 48.3 mm tubes)
    free_z=3.0,                # and lie 3 standard errors from every catalogue size,
    free_tol=0.001,            # and at least 1 mm (the model's own error: stations seen
                               # from several directions, uneven coverage)
    min_coverage=0.6,          # lateral coverage (:func:`lateral_coverage`) that shows a
                               # silhouette; below it the radius rests on the depths only
    max_points=160,            # section points used (a deterministic subset): enough to
                               # place a silhouette to a fraction of a millimetre
    column_share=0.8,          # and the share of section points that must lie within it
    column_spread=0.3,         # lateral half-width (/ catalogue radius) within which a
                               # section of one column of a scanner's ray grid (a 48 mm tube
                               # at 25 m and 0.075 deg gets one or two); the depths then hold
                               # no curvature and every centre on a half circle round the
                               # column fits them as well
)


def column_centre(xy: np.ndarray, R: float, view: np.ndarray) -> np.ndarray | None:
    """Centre of a section that is a single column of rays, or None when it is not.

    A column that alone hits a tube of radius R while its neighbours, one grid
    step s away, miss lies within s - R of the axis laterally (|x0| < 8.5 mm for a
    48.3 mm tube under a 3.3 cm step), so the axis is at the column's lateral
    position and one radius behind its median depth (sqrt(R^2 - x0^2) >= 0.94 R).
    The likelihood fit cannot tell this (it is flat along the half circle) and
    wanders up to a radius sideways.
    """
    if np.linalg.norm(view) < 0.3:  # no camera side known
        return None
    v = np.asarray(view, float) / np.linalg.norm(view)
    lat = np.array([-v[1], v[0]])
    x, y = xy @ lat, xy @ v
    if len(x) < 8 or np.mean(np.abs(x - np.median(x)) < PARAMS["column_spread"] * R) < PARAMS["column_share"]:
        return None
    return float(np.median(x)) * lat + (float(np.median(y)) - R) * v


@dataclass(frozen=True)
class RadiusFit:
    """Radius of one tube and the evidence for it.

    ``radius`` metres; ``source`` 'catalogue' (a catalogue size chosen by
    likelihood) or 'fitted' (a free radius the data resolve that is no catalogue
    size); ``centre`` (2,) axis position in the section frame, metres;
    ``loglik`` (k,) log-likelihood of each :data:`CATALOGUE` radius; ``free`` the
    profile-likelihood radius and ``free_se`` its standard error, metres;
    ``n`` section points; ``view`` (2,) the viewing direction used.
    """

    radius: float
    source: str
    centre: np.ndarray
    loglik: tuple
    free: float
    free_se: float
    n: int
    view: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def evidence(self) -> dict:
        """A JSON-ready summary: candidates' log-likelihoods relative to the best."""
        ll = np.asarray(self.loglik)
        return dict(catalogue_mm=[round(2000 * r, 1) for r in CATALOGUE],
                    delta_loglik=[round(float(v), 2) for v in ll - ll.max()],
                    free_radius_mm=round(1000 * self.free, 2), free_se_mm=round(1000 * self.free_se, 2),
                    points=self.n)


def lateral_coverage(xy: np.ndarray, view: np.ndarray, R: float, bin_: float = 0.003) -> float:
    """Fraction of the tube's central width (+-0.8 R about the points' median) that
    the points' lateral positions cover in ``bin_`` bins.

    A scanner's rays form a regular grid: at 2-4 cm spacing a tube along a scan
    column (a standard) or row (a ledger) is hit at the same one or two lateral
    positions all along, and its silhouette is not seen; random or oblique
    sampling covers the width.
    """
    v = np.asarray(view, float)
    x = (xy - np.median(xy, axis=0)) @ np.array([-v[1], v[0]])
    inside = np.abs(x) < 0.8 * R
    nb = max(int(np.ceil(1.6 * R / bin_)), 1)
    occ = np.unique(np.floor((x[inside] + 0.8 * R) / bin_).astype(int))
    return len(occ) / nb


def loglik(xy: np.ndarray, centres: np.ndarray, R: float, view: np.ndarray, sigma_r: float,
           sigma_l: float, uniform: bool = True) -> np.ndarray:
    """Log-likelihood of the section points ``xy`` (n, 2) for each centre (m, 2), (m,).

    ``uniform``: the lateral positions are spread evenly over the width (the
    silhouette term); False keeps only the depth given the lateral position and
    the support |x| <= R (a grid-sampled tube, :func:`lateral_coverage`).
    """
    from scipy.special import ndtr

    v = np.asarray(view, float)
    lat = np.array([-v[1], v[0]])
    q = xy[None, :, :] - centres[:, None, :]
    x, y = q @ lat, q @ v
    with np.errstate(divide="ignore"):
        fx = np.log(np.clip(ndtr((R - x) / sigma_l) - ndtr((-R - x) / sigma_l), 1e-300, None))
    if uniform:
        fx = fx - np.log(2 * R)
    ys = np.sqrt(np.clip(R * R - x * x, 0, None))
    fy = -0.5 * ((y - ys) / sigma_r) ** 2 - np.log(sigma_r * np.sqrt(2 * np.pi))
    eps = PARAMS["outlier_fraction"]
    out = np.log(eps) - 2 * np.log(PARAMS["outlier_box"])
    return np.logaddexp(np.log(1 - eps) + fx + fy, out).sum(axis=1)


def _grid(c: np.ndarray, half: float, step: float) -> np.ndarray:
    k = np.arange(-half, half + 1e-12, step)
    g = np.stack(np.meshgrid(k, k, indexing="ij"), axis=-1).reshape(-1, 2)
    return c + g


def fit_centre(xy, R, view, sigma_r, sigma_l, start, stages: int = 3, uniform: bool = True
               ) -> tuple[np.ndarray, float]:
    """Maximum-likelihood centre for a fixed radius: coarse-to-fine grid search
    (the likelihood has flat ridges along the view a gradient step would wander on)."""
    c = np.asarray(start, float)
    best = -np.inf
    for half, step in ((0.015, 0.005), (0.005, 0.0017), (0.0017, 0.0006))[:stages]:
        g = _grid(c, half, step)
        ll = loglik(xy, g, R, view, sigma_r, sigma_l, uniform)
        k = int(np.argmax(ll))
        c, best = g[k], float(ll[k])
    return c, best


def best_view(xy, R, sigma_r, sigma_l, prior_view, spread: float = np.radians(45),
              steps: int = 7, uniform: bool = True) -> np.ndarray:
    """Viewing direction within ``spread`` of ``prior_view`` (all round when the prior is
    short: a tube pointing at the facade normal) that explains the section best."""
    pv = np.asarray(prior_view, float)
    if np.linalg.norm(pv) > 0.3:
        a0 = np.arctan2(pv[1], pv[0])
        angles = a0 + np.linspace(-spread, spread, steps)
    else:
        angles = np.linspace(-np.pi, np.pi, 16, endpoint=False)
    best, best_v = -np.inf, None
    for a in angles:
        v = np.array([np.cos(a), np.sin(a)])
        _, ll = fit_centre(xy, R, v, sigma_r, sigma_l, start_for(xy, R, v), stages=2, uniform=uniform)
        if ll > best:
            best, best_v = ll, v
    return best_v


def start_for(xy, R, view) -> np.ndarray:
    """A centre to start from: the front arc's points lie pi/4 R in front of it on average."""
    return np.median(xy, axis=0) - np.pi / 4 * R * np.asarray(view, float)


def subset(xy: np.ndarray) -> np.ndarray:
    """At most ``max_points`` of the section points, evenly spread (deterministic)."""
    m = PARAMS["max_points"]
    if len(xy) <= m:
        return xy
    return xy[np.linspace(0, len(xy) - 1, m).astype(int)]


def profile(xy, view, sigma_r, sigma_l, radii=CATALOGUE, stages: int = 3, uniform: bool = True):
    """(centres (k, 2), log-likelihoods (k,)) of the section for each radius."""
    cs, lls = [], []
    for R in radii:
        c, ll = fit_centre(xy, R, view, sigma_r, sigma_l, start_for(xy, R, view), stages, uniform)
        cs.append(c)
        lls.append(ll)
    return np.array(cs), np.array(lls)


def free_radius(xy, view, sigma_r, sigma_l, lls, uniform: bool = True) -> tuple[float, float]:
    """Profile-likelihood radius and its standard error (curvature of a parabola fitted
    to the profile at the best catalogue radius and 1.5 and 3 mm either side)."""
    k = int(np.argmax(lls))
    rc = CATALOGUE[k]
    rs = rc + np.array([-0.003, -0.0015, 0.0015, 0.003])
    _, l4 = profile(xy, view, sigma_r, sigma_l, rs, uniform=uniform)
    r = np.concatenate([rs, [rc]]) - rc
    a, b, _ = np.polyfit(r, np.concatenate([l4, [lls[k]]]), 2)
    if a >= 0:
        return float(rc), float("inf")
    return float(rc + np.clip(-b / (2 * a), -0.004, 0.004)), float(1 / np.sqrt(-2 * a))


def select(lls: np.ndarray, shared: int | None, free: float, free_se: float,
           resolved: bool = True) -> tuple[int, str]:
    """Index of the catalogue radius to use and the source ('catalogue' or 'fitted').

    ``shared`` is the scaffold's common size (index) or None.  A tube leaves it for
    another size only when its silhouette is sampled (``resolved``), that size has
    ``switch_evidence`` more log-likelihood than it and than every size between them,
    and the free radius agrees with it (a tube half hidden behind another looks
    narrower than any size); else it goes to the next size towards ``shared``.  A free
    radius wins when it is resolved (``free_se_max``) and ``free_z`` standard errors
    (and ``free_tol``) from every catalogue size; then the index is -1.
    """
    k = int(np.argmax(lls)) if shared is None or resolved else shared
    while shared is not None and k != shared:
        # a tube goes only as far from the default as its evidence reaches: a size two
        # steps away must also beat the one between (at 1.5 cm the model leans small,
        # and a 48.3 mm tube favouring 33.7 mm over 48.3 mm mostly ties with 42.4 mm)
        step = 1 if k < shared else -1
        rival = max(lls[j] for j in range(k + step, shared + step, step))
        agrees = abs(free - CATALOGUE[k]) <= max(2.5 * free_se, PARAMS["free_tol"])
        if lls[k] - rival >= PARAMS["switch_evidence"] and agrees:
            break
        k += step
    gap = np.abs(np.array(CATALOGUE) - free).min()
    if resolved and free_se <= PARAMS["free_se_max"] and gap > max(PARAMS["free_z"] * free_se, PARAMS["free_tol"]):
        return -1, "fitted"
    return k, "catalogue"


def resolved_size(lls: np.ndarray, k: int, sampled: bool, default: int = DEFAULT) -> bool:
    """Whether a tube's own section chose its size: a free radius (``k`` -1), another
    size than the default (:func:`select` needs ``switch_evidence`` for it), or the
    default on a sampled silhouette that beats every other size by ``switch_evidence``.
    False: the size is the default because the data did not single one out."""
    if k < 0 or k != default:
        return True
    others = np.delete(np.asarray(lls, float), k)
    return bool(sampled and lls[k] - others.max() >= PARAMS["switch_evidence"])


def noise_model(sections: list) -> tuple[float | None, np.ndarray]:
    """The scaffold's lateral noise: one of the laser candidates or None (isotropic,
    ``sigma_l = sigma_r``, photogrammetry), by the likelihood pooled over the 15 best
    supported sections (each (xy, view, sigma_r)); also the pooled log-likelihood of
    each catalogue radius under it (reported only: it is no default for a tube's size,
    see :data:`DEFAULT`)."""
    cands = list(PARAMS["lateral_noise"]) + [None]
    order = [i for i in np.argsort([-len(s[0]) for s in sections], kind="stable")
             if lateral_coverage(sections[i][0], sections[i][1], CATALOGUE[2]) >= PARAMS["min_coverage"]][:15]
    if not order:  # nothing shows its silhouette: no evidence against a laser
        order = list(np.argsort([-len(s[0]) for s in sections], kind="stable")[:15])
    pooled = np.zeros((len(cands), len(CATALOGUE)))
    for i in order:
        xy, view, sr = sections[i]
        for j, sl in enumerate(cands):
            pooled[j] += profile(xy, view, sr, sl if sl is not None else sr, stages=2)[1]
    j = int(np.argmax(pooled.max(axis=1)))
    return cands[j], pooled[j]


def _off_nodes(seg, t: np.ndarray, xy: np.ndarray, end: float = 0.15, min_points: int = 30) -> np.ndarray:
    """Section points away from the tube's ends, where crossing members join it and
    widen the section (all of them when too few are left)."""
    keep = (t > seg.t0 + end) & (t < seg.t1 - end)
    return xy[keep] if keep.sum() >= min_points else xy


def section_models(fits, planes, r0, r0_sd) -> list:
    """Radius, section centre, radius source and evidence of every fitted segment.

    ``fits``: (segment, section, t, xy) per tube (:func:`~pcrecon.scaffold.tubes.
    section_of`).  The scaffold's noise model comes first (:func:`noise_model`):
    under isotropic (photogrammetric) noise the silhouette radius pooled over the
    scaffold (:func:`~pcrecon.scaffold.sections.shared_radius`) and the
    visibility-aware EM centre; under laser range noise each tube's size is chosen
    from the catalogue by likelihood, with the standard tube (:data:`DEFAULT`) as the
    default a tube needs its own evidence to leave; a tube whose evidence does not
    single out its size says so (``radius_resolved`` False in its evidence).
    """
    from pcrecon.scaffold.sections import _deck_above, em_centre, posterior_radius, shared_radius

    subs = [subset(_off_nodes(s, t, xy)) for s, _, t, xy in fits]
    pooled_in = [(x, f[1].view / np.linalg.norm(f[1].view), f[1].sigma)
                 for x, f in zip(subs, fits) if np.linalg.norm(f[1].view) > 0.5]
    sigma_l, pooled = noise_model(pooled_in) if pooled_in else (None, None)
    out = []
    if sigma_l is None:
        R, tau = shared_radius([f[1] for f in fits], r0, r0_sd)
        for s, sec, t, xy in fits:
            rad = posterior_radius(sec, R, tau)
            c = sec.centre(rad)
            if sec.view.any():
                deck = _deck_above(s, planes, c, rad) if s.kind in ("u", "s") else None
                c = em_centre(xy, sec.sigma, rad, sec.view, c, deck=deck)
            out.append((rad, c, "fitted", dict(noise_model="isotropic", shared_radius=round(R, 5))))
        return out
    shared = DEFAULT
    for (s, sec, t, xy), sub in zip(fits, subs):
        v = best_view(sub, CATALOGUE[shared], sec.sigma, sigma_l, sec.view)
        cover = lateral_coverage(sub, v, CATALOGUE[shared])
        # an oblique tube's axis comes from voxel centres: a small direction error blurs
        # its section along the length, so its silhouette does not decide its size
        # one column of the ray grid (:func:`column_centre`) shows no silhouette either,
        # however its noise spreads over the 3 mm coverage bins
        col = column_centre(sub, CATALOGUE[shared], sec.view)
        uni = cover >= PARAMS["min_coverage"] and s.kind != "o" and col is None
        if not uni:
            v = best_view(sub, CATALOGUE[shared], sec.sigma, sigma_l, sec.view, uniform=False)
        cs, lls = profile(sub, v, sec.sigma, sigma_l, uniform=uni)
        free, se = free_radius(sub, v, sec.sigma, sigma_l, lls, uniform=uni)
        k, source = select(lls, shared, free, se, resolved=uni)
        if k < 0:
            rad = free
            c, _ = fit_centre(sub, rad, v, sec.sigma, sigma_l, start_for(sub, rad, v), uniform=uni)
        else:
            rad, c = CATALOGUE[k], cs[k]
        if col is not None:
            col = column_centre(sub, rad, sec.view)
            c = col if col is not None else c
        fit = RadiusFit(rad, source, c, tuple(lls), free, se, len(xy), v)
        out.append((rad, c, source, dict(noise_model="range", lateral_noise_m=sigma_l,
                                         range_noise_m=round(sec.sigma, 4),
                                         lateral_coverage=round(cover, 2),
                                         radius_resolved=resolved_size(lls, k, uni, shared),
                                         default_mm=round(2000 * CATALOGUE[shared], 1),
                                         pooled_best_mm=round(2000 * CATALOGUE[int(np.argmax(pooled))], 1),
                                         **fit.evidence())))
    return out
