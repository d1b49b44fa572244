"""Tubes: region growing, robust line + cylinder fit, merging under scaffold
constraints (seed 002 §2.5).

Everything here works in facade coordinates ``(u, s, z)`` (:class:`~pcrecon.
scaffold.planes.Facade`): ``u`` along the facade, ``s`` out of the wall, ``z`` up.
The scaffold's own structure gives three canonical directions: standards are
vertical (z), ledgers run along the facade (u), transoms across it (s); braces
are the remaining, oblique tubes lying in a row plane.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.geometry.graphs import components
from pcrecon.geometry.neighbourhoods import neighbourhood_pca
from pcrecon.scaffold.sections import _frame, _two_section_axis, section_of

#: horizontal and oblique tubes must rise this far above the facade's foot, metres
GROUND_CLEARANCE = 0.12
#: a standard's foot: base plate and jack above the ground, metres
BASE_JACK = 0.1
#: a standard ending this far above its foot had its lower part hidden, metres
HIDDEN_FOOT = 0.5
ROLES = {"z": "standard", "u": "ledger", "s": "transom", "o": "brace"}
AXES = {"u": np.array([1.0, 0, 0]), "s": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


@dataclass(frozen=True, eq=False)
class Tube:
    """A reconstructed tube (cylinder).

    ``start``/``end`` (3,) axis end points, metres, in the cloud's local frame;
    ``radius`` metres; ``role`` standard / ledger / transom / brace; ``n_points``
    raw points supporting it; ``rms`` radial fit residual, metres.
    ``radius_source``: 'catalogue' (a standard tube size chosen by likelihood,
    :mod:`pcrecon.scaffold.radius`) or 'fitted' (estimated from the data);
    ``radius_evidence``: how (JSON-ready: candidates' log-likelihoods, the free
    radius and its standard error, the noise model).
    """

    start: np.ndarray
    end: np.ndarray
    radius: float
    role: str
    n_points: int
    rms: float
    radius_source: str = "fitted"
    radius_evidence: dict = field(default_factory=dict)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.asarray(self.end) - self.start))


@dataclass
class _Seg:
    kind: str  # z, u, s, o
    p: np.ndarray  # point on axis (3,) facade coords
    d: np.ndarray  # unit direction
    t0: float
    t1: float
    n: int

    def ends(self):
        return self.p + self.t0 * self.d, self.p + self.t1 * self.d


def local_directions(q: np.ndarray, k: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Principal direction (m, 3) and linearity (m,) of each point's k neighbours."""
    from scipy.spatial import cKDTree

    k = min(k, len(q))
    _, idx = cKDTree(q).query(q, k=k, workers=-1)
    w, v = neighbourhood_pca(q, idx.reshape(len(q), k))
    w = np.clip(w, 1e-12, None)
    return v[:, :, 2], (w[:, 2] - w[:, 1]) / w[:, 2]


def segment(q: np.ndarray, voxel: float, max_angle: float = np.radians(25), min_points: int = 4
            ) -> list[tuple[str, np.ndarray]]:
    """Direction-aware region growing of tube points.

    Each point gets a direction class from its neighbourhood's principal axis
    (z, u, s when within ``max_angle`` of it, o otherwise; low-linearity points
    at tube crossings are left out).  Points of class z/u/s are grown along
    their axis with a 5x longer reach than across it, which bridges the gaps at
    nodes and occlusions but never jumps to a parallel tube; class o points grow
    with neighbours of a similar direction.

    Returns a list of (class, indices into q).
    """
    from scipy.spatial import cKDTree

    if len(q) < min_points:
        return []
    d, lin = local_directions(q)
    c = np.cos(max_angle)
    kind = np.full(len(q), "x")
    lin_ok = lin > 0.55
    for name, ax in (("z", AXES["z"]), ("u", AXES["u"]), ("s", AXES["s"])):
        kind[lin_ok & (np.abs(d @ ax) > c)] = name
    kind[lin_ok & (kind == "x")] = "o"
    out = []
    r = 1.6 * voxel
    for name, stretch in (("z", (1, 1, 5)), ("u", (5, 1, 1)), ("s", (1, 3, 1))):
        idx = np.flatnonzero(kind == name)
        if len(idx) < min_points:
            continue
        scaled = q[idx] / np.array(stretch, float)
        pairs = cKDTree(scaled).query_pairs(r, output_type="ndarray")
        lab = components(len(idx), pairs)[1]
        for L in np.unique(lab):
            m = idx[lab == L]
            if len(m) >= min_points:
                out.append((name, m))
    idx = np.flatnonzero(kind == "o")
    if len(idx) >= min_points:
        pairs = cKDTree(q[idx]).query_pairs(2.5 * voxel, output_type="ndarray")
        if len(pairs):
            ok = np.abs(np.einsum("ij,ij->i", d[idx[pairs[:, 0]]], d[idx[pairs[:, 1]]])) > np.cos(np.radians(15))
            pairs = pairs[ok]
        lab = components(len(idx), pairs)[1]
        for L in np.unique(lab):
            m = idx[lab == L]
            if len(m) >= 2 * min_points:
                out.append(("o", m))
    return out


def _ransac_line(p: np.ndarray, thr: float, rng: np.random.Generator, iters: int = 200):
    best, best_n = None, -1
    for _ in range(iters):
        i, j = rng.integers(0, len(p), 2)
        d = p[j] - p[i]
        L = np.linalg.norm(d)
        if L < 0.1:
            continue
        d = d / L
        r = p - p[i]
        dist = np.linalg.norm(r - np.outer(r @ d, d), axis=1)
        n = int((dist < thr).sum())
        if n > best_n:
            best, best_n = (p[i], d), n
    return best


def fit_segment(kind: str, p: np.ndarray, voxel: float, rng: np.random.Generator) -> _Seg | None:
    """Robust axis of one segment; canonical classes keep their exact direction
    (scaffold constraint), oblique ones get RANSAC + PCA and lose any component
    across the row plane (braces lie in it)."""
    if kind in AXES:
        d = AXES[kind]
        # position: median across the axis (robust to stray points at nodes)
        c = np.median(p - np.outer(p @ d, d), axis=0)
        r = p - c
        dist = np.linalg.norm(r - np.outer(r @ d, d), axis=1)
        inl = dist < 2.0 * voxel
        if inl.sum() < 3:
            return None
        c = np.median(p[inl] - np.outer(p[inl] @ d, d), axis=0)
        t = p[inl] @ d
    else:
        if len(p) < 6:
            return None
        line = _ransac_line(p, 1.2 * voxel, rng)
        if line is None:
            return None
        c0, d = line
        r = p - c0
        inl = np.linalg.norm(r - np.outer(r @ d, d), axis=1) < 1.2 * voxel
        if inl.sum() < 6:
            return None
        c = p[inl].mean(axis=0)
        _, _, vt = np.linalg.svd(p[inl] - c, full_matrices=False)
        d = vt[0]
        if abs(d[1]) < np.sin(np.radians(12)):
            d = np.array([d[0], 0.0, d[2]])
            d /= np.linalg.norm(d)
        for name, ax in AXES.items():  # an oblique fit that is in fact canonical
            if abs(d @ ax) > np.cos(np.radians(8)):
                return fit_segment(name, p, voxel, rng)
        if d[2] < 0:
            d = -d
        t = p[inl] @ d
        c = c - (c @ d) * d
    return _Seg(kind, c - (c @ d) * d, d, float(t.min()), float(t.max()), int(inl.sum()))


def oblique_lines(p: np.ndarray, voxel: float, rng: np.random.Generator, standards=(), min_points: int = 10,
                  min_length: float = 0.5, max_gap: float = 0.8, iterations: int = 300) -> list[_Seg]:
    """Sequential RANSAC lines through the tube points no canonical tube explains
    (braces).  A line is kept for its longest run of inliers without gaps above
    ``max_gap``; lines almost in a row plane are put exactly into it."""
    out: list[_Seg] = []
    rem = np.arange(len(p))
    misses = 0
    thr = 1.2 * voxel
    while len(rem) >= min_points and misses < 3 and len(out) < 200:
        P = p[rem]
        i = rng.integers(0, len(P), iterations)
        j = rng.integers(0, len(P), iterations)
        d = P[j] - P[i]
        L = np.linalg.norm(d, axis=1)
        ok = (L > 0.3) & (L < 2.5)
        if not ok.any():
            break
        d = d[ok] / L[ok, None]
        o = P[i[ok]]
        best, best_n = None, 0
        for k in range(len(d)):
            r = P - o[k]
            dist = np.linalg.norm(r - np.outer(r @ d[k], d[k]), axis=1)
            n = int((dist < thr).sum())
            if n > best_n:
                best, best_n = k, n
        if best is None or best_n < min_points:
            break
        r = P - o[best]
        first = np.linalg.norm(r - np.outer(r @ d[best], d[best]), axis=1) < thr
        inl = first
        c = P[inl].mean(axis=0)
        _, _, vt = np.linalg.svd(P[inl] - c, full_matrices=False)
        dd = vt[0]
        if abs(dd[1]) < np.sin(np.radians(12)):  # braces lie in a row plane
            dd = np.array([dd[0], 0.0, dd[2]]) / np.hypot(dd[0], dd[2])
        if dd[2] < 0:
            dd = -dd
        r = P - c
        t = r @ dd
        inl = np.linalg.norm(r - np.outer(t, dd), axis=1) < thr
        if not inl.any():
            # the refit left the sample (a line across the rows put into a row plane: its
            # in-plane part is nearly nothing): no brace here, drop the sample's points
            rem, misses = rem[~first], misses + 1
            continue
        ti = np.sort(t[inl])
        # longest run without a gap
        cut = np.flatnonzero(np.diff(ti) > max_gap)
        starts = np.concatenate([[0], cut + 1])
        ends = np.concatenate([cut, [len(ti) - 1]])
        k = int(np.argmax(ti[ends] - ti[starts]))
        t0, t1 = ti[starts[k]], ti[ends[k]]
        run = inl & (t >= t0) & (t <= t1)
        canonical = any(abs(dd @ ax) > np.cos(np.radians(10)) for ax in AXES.values())
        pieces = []
        if run.sum() >= min_points and t1 - t0 >= min_length and not canonical:
            # a brace spans one bay: cut the run where it crosses a standard of its row
            # (braces of neighbouring bays are often nearly collinear) and refit each piece
            Q = P[run]
            cuts = sorted(u for u, sv in standards if abs(sv - float(np.median(Q[:, 1]))) < 0.2)
            bounds = [-np.inf, *cuts, np.inf]
            for lo, hi in zip(bounds[:-1], bounds[1:]):
                part = Q[(Q[:, 0] > lo) & (Q[:, 0] < hi)]
                if len(part) < min_points:
                    continue
                cc = part.mean(axis=0)
                _, _, vt = np.linalg.svd(part - cc, full_matrices=False)
                d2 = vt[0]
                if abs(d2[1]) < np.sin(np.radians(12)):
                    d2 = np.array([d2[0], 0.0, d2[2]]) / np.hypot(d2[0], d2[2])
                if d2[2] < 0:
                    d2 = -d2
                if any(abs(d2 @ ax) > np.cos(np.radians(10)) for ax in AXES.values()):
                    continue
                foot = cc - (cc @ d2) * d2
                tt = part @ d2
                if np.ptp(tt) >= min_length:
                    pieces.append(_Seg("o", foot, d2, float(tt.min()), float(tt.max()), len(part)))
        if pieces:
            out.extend(pieces)
            rem = rem[~run]
            misses = 0
        else:
            rem = rem[~run] if run.any() else rem
            misses += 1
    return out


def _point_line(x: np.ndarray, s: _Seg) -> float:
    """Distance of point x from segment s (clamped to its extent)."""
    r = x - s.p
    t = np.clip(r @ s.d, s.t0, s.t1)
    return float(np.linalg.norm(r - t * s.d))


def _axis_dist(a: _Seg, b: _Seg) -> float:
    """Largest distance of b's end points from a's axis line."""
    out = 0.0
    for e in b.ends():
        r = e - a.p
        out = max(out, float(np.linalg.norm(r - (r @ a.d) * a.d)))
    return out


def merge(segs: list[_Seg], tol: float = 0.06, gaps: dict | None = None) -> list[_Seg]:
    """Merge collinear fragments: same class, axes within ``tol``, gap along the
    axis below the class's limit (standards bridge long occlusions)."""
    gaps = gaps or {"z": 1.5, "u": 0.8, "s": 0.4, "o": 1.0}
    segs = list(segs)
    changed = True
    while changed:
        changed = False
        segs.sort(key=lambda s: (s.kind, -s.n))
        for i in range(len(segs)):
            a = segs[i]
            for j in range(i + 1, len(segs)):
                b = segs[j]
                if b.kind != a.kind or abs(a.d @ b.d) < np.cos(np.radians(5)):
                    continue
                if _axis_dist(a, b) > tol:
                    continue
                tb = sorted(float((e - a.p) @ a.d) for e in b.ends())
                gap = max(tb[0] - a.t1, a.t0 - tb[1], 0.0)
                if gap > gaps[a.kind]:
                    continue
                w = a.n / (a.n + b.n)
                p = w * a.p + (1 - w) * (b.p - ((b.p - a.p) @ a.d) * a.d)
                segs[i] = _Seg(a.kind, p - (p @ a.d) * a.d, a.d, min(a.t0, tb[0]), max(a.t1, tb[1]), a.n + b.n)
                del segs[j]
                changed = True
                break
            if changed:
                break
    return segs


def apply_constraints(segs: list[_Seg], rows: tuple, min_length: float = 0.25) -> list[_Seg]:
    """Scaffold constraints: ledgers run from standard to standard (split at every
    standard they cross, ends snapped to a standard within 25 cm); transoms end on
    the row planes; fragments shorter than ``min_length`` go."""
    std = [s for s in segs if s.kind == "z"]
    out = []
    for s in segs:
        if s.kind == "u":
            z, sv = s.p[2], s.p[1]
            cuts = sorted(float(t.p[0]) for t in std
                          if abs(t.p[1] - sv) < 0.12 and t.t0 - 0.2 < z < t.t1 + 0.2)
            t0, t1 = s.t0, s.t1
            near0 = [c for c in cuts if abs(c - t0) < 0.25]
            near1 = [c for c in cuts if abs(c - t1) < 0.25]
            if near0:
                t0 = min(near0, key=lambda c: abs(c - t0))
            if near1:
                t1 = min(near1, key=lambda c: abs(c - t1))
            inner = [c for c in cuts if t0 + 0.2 < c < t1 - 0.2]
            bounds = [t0, *inner, t1]
            for a, b in zip(bounds[:-1], bounds[1:]):
                out.append(_Seg("u", s.p, s.d, a, b, s.n))
        elif s.kind == "s":
            t0, t1 = s.t0, s.t1
            if len(rows) == 2 and rows[0] - 0.2 < t0 and t1 < rows[1] + 0.2:
                t0, t1 = rows  # a transom joins the inner and the outer row
            for r in rows:
                if abs(t0 - r) < 0.2:
                    t0 = r
                if abs(t1 - r) < 0.2:
                    t1 = r
            out.append(_Seg("s", s.p, s.d, t0, t1, s.n))
        elif s.kind == "o":
            # a brace spans one bay: split where it crosses a standard of its row
            ts = []
            for t in std:
                if abs(t.p[1] - (s.p[1] + s.d[1] * (s.t0 + s.t1) / 2)) < 0.2 and abs(s.d[0]) > 1e-6:
                    tc = (t.p[0] - s.p[0]) / s.d[0]
                    if s.t0 + 0.3 < tc < s.t1 - 0.3:
                        ts.append(float(tc))
            bounds = [s.t0, *sorted(ts), s.t1]
            for a, b in zip(bounds[:-1], bounds[1:]):
                out.append(_Seg("o", s.p, s.d, a, b, s.n))
        else:
            out.append(s)
    # braces run from node to node: snap each end to the nearest standard/ledger
    # crossing of its row that lies on the brace's line
    ledg = [s for s in segs if s.kind == "u"]
    nodes = np.array([(t.p[0], l.p[1], l.p[2]) for t in std for l in ledg
                      if abs(t.p[1] - l.p[1]) < 0.15 and l.t0 - 0.3 < t.p[0] < l.t1 + 0.3
                      and t.t0 - 0.2 < l.p[2] < t.t1 + 0.2]).reshape(-1, 3)
    for k, s in enumerate(out):
        if s.kind != "o" or not len(nodes):
            continue
        near = np.abs(nodes[:, 1] - (s.p[1] + s.d[1] * (s.t0 + s.t1) / 2)) < 0.2
        if not near.any():
            continue
        nd = nodes[near][:, [0, 2]]
        p2, d2 = s.p[[0, 2]], s.d[[0, 2]] / np.linalg.norm(s.d[[0, 2]])
        t = (nd - p2) @ d2
        perp = np.linalg.norm(nd - p2 - np.outer(t, d2), axis=1)
        scale = np.linalg.norm(s.d[[0, 2]])  # in-plane length per unit t
        t = t / scale
        ends = []
        # each end goes to the nearest node on the line: within 0.3 m inwards, or up to
        # a bay outwards (a brace hidden in part still ends at a node)
        for te, sgn in ((s.t0, -1.0), (s.t1, 1.0)):
            ahead = sgn * (t - te)
            cand = np.flatnonzero((perp < 0.15) & (ahead > -0.3) & (ahead < 1.6))
            ends.append(float(t[cand[np.argmin(np.abs(t[cand] - te))]]) if len(cand) else te)
        if ends[1] - ends[0] > 0.3:
            out[k] = _Seg("o", s.p, s.d, ends[0], ends[1], s.n)
    return [s for s in out if s.t1 - s.t0 >= min_length]


def _nearest_axis(raw: np.ndarray, segs: list, reach: float = 0.1) -> np.ndarray:
    """Index of the segment whose axis (within its extent) is nearest to each raw
    point, -1 when none is within ``reach``."""
    best = np.full(len(raw), np.inf)
    owner = np.full(len(raw), -1, np.int64)
    for k, s in enumerate(segs):
        r = raw - s.p
        t = r @ s.d
        tc = np.clip(t, s.t0, s.t1)
        dist = np.linalg.norm(r - np.outer(tc, s.d), axis=1)
        m = (dist < reach) & (dist < best)
        best[m] = dist[m]
        owner[m] = k
    return owner


#: canonical groups of fewer voxel centres are tentative: often pieces of a brace whose
#: local direction happened to look canonical; they wait until the braces are known
MIN_GROUP_CENTRES = 10
#: canonical tubes shorter than this are tentative too (metres): a brace crossing a node
#: region often leaves one, and they must not hide brace points from the residual search
MIN_FIRM_LENGTH = 0.6
#: voxel centres farther than this many voxels from every canonical axis are searched for braces
RESIDUAL_REACH_VOXELS = 2.0
#: a tentative piece whose middle lies within this many voxels of a brace is part of that brace
BRACE_PIECE_VOXELS = 2.0
#: the raw points may move the voxel axis by at most this (metres): farther, they disagree
#: with it (another member's points) and the voxel axis is kept
MAX_AXIS_SHIFT = 0.06
#: a transom sits on the node line of a standard within this distance along u, metres
TRANSOM_SNAP = 0.12
#: raw points within the radius plus this many section noise std are the tube's surface
INLIER_SIGMAS = 3.0
#: a standard's ends: quantiles of its inliers along the axis (stray points do not lengthen it),
#: placed from the points when more than MIN_END_POINTS support them
END_QUANTILE = 0.005
MIN_END_POINTS = 10


@dataclass(frozen=True, eq=False)
class Axes:
    """Stage 1 result: tube axes from the tube-class voxel centres, facade coordinates.

    ``segments``: the axes after merging, the scaffold constraints (rows, canonical
    directions) and the ground filter.  ``braces``: how many came from the residual
    oblique search.
    """

    segments: tuple
    braces: int


@dataclass(frozen=True, eq=False)
class Sections:
    """Stage 2 result: per axis whose raw points gave a cross-section, ``fits`` rows
    ``(segment, section, t (k,) along the axis, xy (k, 2) across it)`` and ``models`` rows
    ``(radius m, centre (2,) m across the axis, radius source, evidence)``."""

    fits: tuple
    models: tuple


def find_axes(q: np.ndarray, voxel: float, facade, rng: np.random.Generator) -> Axes:
    """Stage 1: canonical axes by region growing and line fits, braces from the residual
    centres, merged and snapped to the scaffold's constraints."""
    segs, small = [], []
    for kind, idx in segment(q, voxel):
        if kind == "o":
            continue  # oblique tubes come from the residual RANSAC below
        s = fit_segment(kind, q[idx], voxel, rng)
        if s is not None:
            (segs if len(idx) >= MIN_GROUP_CENTRES else small).append(s)
    segs = merge(segs)
    small += [t for t in segs if t.t1 - t.t0 < MIN_FIRM_LENGTH]
    segs = [t for t in segs if t.t1 - t.t0 >= MIN_FIRM_LENGTH]
    braces = []
    if len(q):
        resid = q[_nearest_axis(q, segs, reach=RESIDUAL_REACH_VOXELS * voxel) < 0]
        std = [(float(t.p[0]), float(t.p[1])) for t in segs if t.kind == "z"]
        braces = oblique_lines(resid, voxel, rng, std)
        segs = merge(segs + braces)
        for s in small:
            a, b = s.ends()
            # a short piece crossed by a brace at its middle is part of that brace
            if not any(_point_line((a + b) / 2, o) < BRACE_PIECE_VOXELS * voxel for o in braces):
                segs.append(s)
        segs = merge(segs)
    rows = tuple(v for v in (facade.inner, facade.outer) if v is not None)
    segs = apply_constraints(segs, rows)
    # lines on the ground are not tubes: a laser samples the ground it grazes in rows
    # tens of centimetres apart, each a thin line of points (a tube's axis stands at
    # least a radius above the ground; the lowest ledger of a scaffold ~0.3 m)
    segs = [s for s in segs if s.kind == "z" or max(e[2] for e in s.ends()) > facade.z_range[0] + GROUND_CLEARANCE]
    return Axes(tuple(segs), len(braces))


def fit_sections(raw: np.ndarray, raw_sigma, axes: Axes, planes: np.ndarray | None, r0: float,
                 r0_sd: float) -> Sections:
    """Stage 2: the cross-section of every axis from the raw points nearest to it, and the
    radius models of all sections together (:func:`pcrecon.scaffold.radius.section_models`)."""
    from pcrecon.scaffold.radius import section_models

    owner = _nearest_axis(raw, list(axes.segments))
    fits = []
    for k, s in enumerate(axes.segments):
        # each raw point serves only the tube whose axis is nearest (crossing
        # members at nodes would widen the cross-section)
        a, b = s.ends()
        got = section_of(raw[owner == k], s, float(raw_sigma((a + b) / 2)))
        if got is not None:
            fits.append((s, *got))
    return Sections(tuple(fits), tuple(section_models(fits, planes, r0, r0_sd)))


def place_tube(fit: tuple, model: tuple, sections: Sections, facade) -> Tube:
    """Stage 3: one tube from its section fit and radius model, in the cloud's local frame."""
    s, sec, t, xy = fit
    rad, c, source, evidence = model
    if np.hypot(*c) > MAX_AXIS_SHIFT:  # the raw points disagree with the voxel axis: keep the latter
        c = c * MAX_AXIS_SHIFT / np.hypot(*c)
    e1, e2 = _frame(s.d)
    p = s.p + c[0] * e1 + c[1] * e2
    p = p - (p @ s.d) * s.d
    if s.kind == "s":
        # transoms sit on the node line of the standards they join: take the
        # standard's u (better supported than the transom's few points)
        us = [f[0].p[0] for f in sections.fits if f[0].kind == "z" and abs(f[0].p[0] - p[0]) < TRANSOM_SNAP]
        if us:
            p[0] = min(us, key=lambda u: abs(u - p[0]))
    rho = np.linalg.norm(xy - c, axis=1)
    inl = rho < rad + INLIER_SIGMAS * sec.sigma
    rms = float(np.sqrt(np.mean((rho[inl] - rad) ** 2))) if inl.any() else float("nan")
    t0, t1 = np.quantile(t[inl], [END_QUANTILE, 1 - END_QUANTILE]) if inl.sum() > MIN_END_POINTS else (s.t0, s.t1)
    if s.kind in ("u", "s", "o"):  # keep the constraint-snapped ends
        t0, t1 = s.t0, s.t1
    elif s.kind == "z":
        t0, t1 = min(t0, s.t0), max(t1, s.t1)
        foot = facade.z_range[0] + BASE_JACK
        if t0 > foot + HIDDEN_FOOT and source == "catalogue":
            # a standard carries its load to the ground: its foot was hidden (a vehicle,
            # a site fence in front); only under the laser model, whose scans have them
            evidence = dict(evidence, foot=f"extended to the ground from z = {t0:.2f} m")
            t0 = foot
    start, end = p + t0 * s.d, p + t1 * s.d
    if s.kind == "o":
        # an oblique tube's direction came from voxel centres: refine it from the
        # cross-sections of its two halves
        axis = _two_section_axis(s, sec, xy, t, rad, p)
        if axis is not None:
            a0, dn = axis
            start = a0 + ((start - a0) @ dn) * dn
            end = a0 + ((end - a0) @ dn) * dn
    w = facade.world(np.vstack([start, end]))
    return Tube(w[0], w[1], rad, ROLES[s.kind], int(inl.sum()), rms, source, evidence)


def reconstruct_tubes(
    q: np.ndarray,
    raw: np.ndarray,
    raw_sigma,
    facade,
    voxel: float,
    r0: float = 0.04,
    r0_sd: float = 0.015,
    seed: int = 0,
    planes: np.ndarray | None = None,
) -> list[Tube]:
    """Tubes from the tube-class voxel centres ``q`` (k, 3) and raw tube-class points
    ``raw`` (n, 3), both in facade coordinates; ``raw_sigma(usz) -> float`` gives the
    local noise std; ``planes`` (m, 3) plane-class raw points locate the decks that
    horizontal tubes carry.  Returns tubes in the cloud's local frame.

    Three stages over frozen results: :func:`find_axes` (voxel centres -> axes),
    :func:`fit_sections` (raw points -> cross-sections and radius models),
    :func:`place_tube` (one tube per section); thresholds are the named constants above.
    """
    axes = find_axes(q, voxel, facade, np.random.default_rng(seed))
    sections = fit_sections(raw, raw_sigma, axes, planes, r0, r0_sd)
    return [place_tube(f, m, sections, facade) for f, m in zip(sections.fits, sections.models)]
