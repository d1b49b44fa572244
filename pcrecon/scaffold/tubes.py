"""Tubes: region growing, robust line + cylinder fit, merging under scaffold
constraints (seed 002 §2.5).

Everything here works in facade coordinates ``(u, s, z)`` (:class:`~pcrecon.
scaffold.planes.Facade`): ``u`` along the facade, ``s`` out of the wall, ``z`` up.
The scaffold's own structure gives three canonical directions: standards are
vertical (z), ledgers run along the facade (u), transoms across it (s); braces
are the remaining, oblique tubes lying in a row plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROLES = {"z": "standard", "u": "ledger", "s": "transom", "o": "brace"}
AXES = {"u": np.array([1.0, 0, 0]), "s": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


@dataclass(frozen=True, eq=False)
class Tube:
    """A reconstructed tube (cylinder).

    ``start``/``end`` (3,) axis end points, metres, in the cloud's local frame;
    ``radius`` metres; ``role`` standard / ledger / transom / brace; ``n_points``
    raw points supporting it; ``rms`` radial fit residual, metres.
    """

    start: np.ndarray
    end: np.ndarray
    radius: float
    role: str
    n_points: int
    rms: float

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


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(pairs) == 0:
        return np.arange(n)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)[1]


def local_directions(q: np.ndarray, k: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Principal direction (m, 3) and linearity (m,) of each point's k neighbours."""
    from scipy.spatial import cKDTree

    k = min(k, len(q))
    _, idx = cKDTree(q).query(q, k=k, workers=-1)
    nb = q[idx]
    c = nb - nb.mean(axis=1, keepdims=True)
    w, v = np.linalg.eigh(np.einsum("mki,mkj->mij", c, c) / k)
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
        lab = _components(len(idx), pairs)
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
        lab = _components(len(idx), pairs)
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
    gaps = gaps or {"z": 1.5, "u": 0.8, "s": 0.4, "o": 0.5}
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
            for r in rows:
                if r is None:
                    continue
                if abs(t0 - r) < 0.2:
                    t0 = r
                if abs(t1 - r) < 0.2:
                    t1 = r
            out.append(_Seg("s", s.p, s.d, t0, t1, s.n))
        else:
            out.append(s)
    return [s for s in out if s.t1 - s.t0 >= min_length]


def cross_section(xy: np.ndarray, sigma: float, view: np.ndarray | None):
    """Centre (2,) and radius of a tube cross-section seen from one side.

    Photogrammetric (and most laser) scans see a tube from the cameras' side
    only, and with noise of half the radius a circle fit to the visible arc is
    pulled towards it by about a centimetre (it trades curvature for noise).
    The silhouette is robust instead: across the viewing direction the visible
    half still spans the full width, so the lateral centre is the mean and the
    radius follows from the lateral second moment, ``r^2 = 2 (var_x - sigma^2)``
    (exact for uniform coverage of the visible half; about 10 % low when
    grazing surfaces get fewer points).  Along the view, the centre lies one
    radius behind the front surface (median depth of the central points).

    ``view`` (2,) points from the tube towards the cameras; None estimates it as
    the thin axis of the scatter, the front being its dense side.
    """
    m = np.median(xy, axis=0)
    q = xy - m
    if view is None or np.linalg.norm(view) < 0.3:
        w, v = np.linalg.eigh(q.T @ q / len(q))
        view = v[:, 0]
        y = q @ view
        if np.mean((y - y.mean()) ** 3) > 0:  # long tail = sparse back side
            view = -view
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
            break
    cen = keep & (np.abs(x - xc) < 0.5 * r)
    yf = float(np.median(y[cen])) if cen.sum() >= 5 else float(np.median(y))
    return m + xc * lat + (yf - 0.95 * r) * view, r, int(keep.sum())


def fit_cylinder(pts: np.ndarray, seg: _Seg, sigma: float, r0: float, r0_sd: float,
                 reach: float = 0.08, view3: np.ndarray = np.array([0, 1.0, 0])):
    """Refine axis position and radius from raw points around a segment's axis.

    The direction stays fixed (scaffold constraint); the cross-section is
    estimated by :func:`cross_section` and the radius combined with the prior
    ``r0 +- r0_sd`` weighted by the estimate's standard error.  Returns (axis
    point, t0, t1, radius, n, rms) or None when too few points support it.
    """
    d = seg.d
    r = pts - seg.p
    t = r @ d
    sel = (t > seg.t0 - 0.1) & (t < seg.t1 + 0.1)
    radial = r[sel] - np.outer(t[sel], d)
    dist = np.linalg.norm(radial, axis=1)
    sel_idx = np.flatnonzero(sel)[dist < reach]
    if len(sel_idx) < 8:
        return None
    e1 = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    q = r[sel_idx]
    xy = np.column_stack([q @ e1, q @ e2])
    v3 = view3 - (view3 @ d) * d
    c, r_data, n = cross_section(xy, sigma, np.array([v3 @ e1, v3 @ e2]))
    if np.hypot(*c) > 0.06:  # the raw points disagree with the voxel axis: keep the latter
        c = c * 0.06 / np.hypot(*c)
    se = np.sqrt(2.0 / max(n, 1)) * (r_data + sigma) + 0.002
    wd, wp = 1 / se ** 2, 1 / r0_sd ** 2
    rad = float((wd * r_data + wp * r0) / (wd + wp))
    rho = np.linalg.norm(xy - c, axis=1)
    inl = rho < rad + 3 * sigma
    rms = float(np.sqrt(np.mean((rho[inl] - rad) ** 2))) if inl.any() else float("nan")
    p = seg.p + c[0] * e1 + c[1] * e2
    tt = q[inl] @ d
    t0, t1 = np.quantile(tt, [0.005, 0.995]) if inl.sum() > 10 else (seg.t0, seg.t1)
    return p - (p @ d) * d, float(t0), float(t1), rad, int(inl.sum()), rms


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


def reconstruct_tubes(
    q: np.ndarray,
    raw: np.ndarray,
    raw_sigma,
    facade,
    voxel: float,
    r0: float = 0.04,
    r0_sd: float = 0.015,
    seed: int = 0,
) -> list[Tube]:
    """Tubes from the tube-class voxel centres ``q`` (k, 3) and raw tube-class points
    ``raw`` (n, 3), both in facade coordinates; ``raw_sigma(usz) -> float`` gives the
    local noise std.  Returns tubes in the cloud's local frame."""
    rng = np.random.default_rng(seed)
    segs = []
    for kind, idx in segment(q, voxel):
        s = fit_segment(kind, q[idx], voxel, rng)
        if s is not None:
            segs.append(s)
    segs = merge(segs)
    rows = tuple(v for v in (facade.inner, facade.outer) if v is not None)
    segs = apply_constraints(segs, rows)
    out = []
    owner = _nearest_axis(raw, segs)
    for k, s in enumerate(segs):
        a, b = s.ends()
        mid = (a + b) / 2
        # each raw point serves only the tube whose axis is nearest (crossing
        # members at nodes would widen the cross-section)
        pts = raw[owner == k]
        sig = float(raw_sigma(mid))
        fit = fit_cylinder(pts, s, sig, r0, r0_sd) if len(pts) else None
        if fit is None:
            continue
        p, t0, t1, rad, n, rms = fit
        if s.kind in ("u", "s"):  # keep the constraint-snapped ends of ledgers/transoms
            t0, t1 = s.t0, s.t1
        elif s.kind == "z":
            t0, t1 = min(t0, s.t0), max(t1, s.t1)
        start, end = p + t0 * s.d, p + t1 * s.d
        w = facade.world(np.vstack([start, end]))
        out.append(Tube(w[0], w[1], rad, ROLES[s.kind], n, rms))
    return out
