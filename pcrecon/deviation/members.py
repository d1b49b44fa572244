"""Per-member answers: which member, how far, which way.

Seed 003 stops at a coloured cloud; site QA needs per-member numbers.  For every
design element we collect the scan points assigned to it (nearest design
surface within ``max_dist``), its coverage (share of its design samples with a
scan point nearby), the statistics of the M3C2 distances of those points, and a
rigid fit of the points onto the member's own design surfaces (Gauss-Newton, 6
degrees of freedom about the member centroid, Tukey weights, shrinking
correspondence distances).  The fit is point-to-plane inside a design face and
point-to-surface beyond its outline: the underside of a flat bar moved across its
width overhangs its design edge, and that overhang (not another member's face in
line with it) measures the move, once the scan holds the face from both sides.
The fit is reported in the design frame as the displacement of the member's
centroid and a rotation vector; directions that the visible surfaces do not
constrain (a prismatic beam seen without its ends cannot show an axial shift)
are not fitted, reported as zero and listed as weak, with the standard error of
the rest.

When the scanner positions are known (E57 scan poses, a stations file, the
simulator), each point only matches design faces turned towards the station it
was seen from: that tells the two faces of a plate apart (a plate moved by more
than half its thickness otherwise locks onto its other face) and keeps clutter
behind a member off it.  Points are then reassigned to the member whose *fitted*
surface explains them, and a point far from every fitted surface stays only if
it lies within the member's outline on a scanned surface parallel to the face.
With the scanner of every point known, a move the fit cannot see (within the plane
of the visible faces, its evidence hidden) is still flagged when scanner rays pass
through the design faces where a member within tolerance would have stopped them
(:mod:`pcrecon.deviation.visibility`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.deviation.extract import front_facing, nearest_surface

STATUS_OK = "within tolerance"
STATUS_OUT = "out of tolerance"
STATUS_MISSING = "not scanned"
#: what can put a member out of tolerance: its M3C2 p95 |d|, its fitted displacement, the fitted
#: displacement of a vertex (beyond three standard errors), its shift along a weak direction
#: (beyond three standard errors; not reported in dx/dy/dz), scanner rays through its design faces
FLAGS = ("m3c2", "displacement", "vertex", "weak_shift", "see_through")
#: the M3C2 flag (p95 |d| beyond the tolerance) needs at least this many points beyond it, and
#: their share must exceed 5 % by ``M3C2_FLAG_SIGMAS`` binomial standard deviations: on a member
#: seen by two dozen points, two mixed pixels at an edge are the 5 %, on one of 115 points six
#: are (issue-21 protocol: IFC-staal's 24-point "geveldrager", example.ifc's channel column
#: 73 at p95 10.2 mm, fitted to 0.3 mm); a bent or moved member puts a fifth or more of its
#: points beyond the tolerance
M3C2_MIN_OUT_POINTS = 5
M3C2_FLAG_SIGMAS = 2.0
#: metres searched each way along a member's normal axes for the start of its fit: members on
#: site are found moved by up to 60 mm (the issue-21 protocol); a search to 50 mm cannot start a
#: member moved 53 mm at its true offset (it then locks on a plate's other face, a flange
#: thickness short)
MEMBER_SEARCH_REACH_M = 0.08
#: metres between the grid offsets of that search (the basin of the true offset of a 10 mm plate,
#: capped at 5 mm residuals, is about 10 mm wide; each local minimum is refined at a fifth of it)
MEMBER_SEARCH_STEP_M = 0.005
#: scan points of a member scored on the grid (the refinement uses up to 400): 100 points put the
#: true basin's cost clearly below a wrong one's (IFC-staal's angle moved 32 mm up: 3x), and the
#: grid then costs what the former axis-by-axis sweeps did
SEARCH_GRID_POINTS = 100
#: grid local minima refined (lowest first): the true offset, a plate thickness short, and a
#: few others where a member's faces line up with its neighbours'
SEARCH_STARTS = 6
#: grid minima costlier than this times the best one are not refined
SEARCH_KEEP_RATIO = 3.0


@dataclass(frozen=True)
class MemberFit:
    """Rigid as-built pose of one member relative to its design.

    Attributes
    ----------
    displacement : (3,) metres, design-frame displacement of the centroid (as-built - design)
    rotation : (3,) radians, rotation vector of the as-built pose about the centroid
    max_displacement : metres, largest displacement of any design vertex of the member
    rms : metres, point-to-plane RMS of the fitted points
    n_used : points in the final fit
    weak : (3,) the first of ``weak_directions`` (an unconstrained one when there is one), or zeros
    weak_directions : (w, 3) every translation direction the fit cannot measure to ``max_se``
        (w = 0..3); the displacement is reported as zero along them
    covariance : (3, 3) m^2, covariance of the displacement in the measured directions
        (point-to-plane residual RMS squared times the inverse normal matrix, weak directions
        projected out)
    weak_shift : (w,) metres, the fitted (unreported) displacement along each weak direction
    covariance6 : (6, 6) covariance of the fit's (rotation vector, translation), scan -> design
    weak_se : (w,) metres, standard error of the displacement along each weak direction (inf:
        too few points to say anything)
    """

    displacement: np.ndarray
    rotation: np.ndarray
    max_displacement: float
    rms: float
    n_used: int
    weak: np.ndarray
    weak_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    covariance: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    weak_shift: np.ndarray = field(default_factory=lambda: np.zeros(0))
    covariance6: np.ndarray = field(default_factory=lambda: np.full((6, 6), np.nan))
    weak_se: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class MemberDeviation:
    """Everything reported for one design element (distances in metres).

    ``displacement`` (3,) and ``rotation`` (3,) are the rigid fit (see :class:`MemberFit`);
    ``weak_directions`` (w, 3) the translation directions the scan does not constrain (the
    displacement is zero along them); ``displacement_se`` (3,) the standard error of the
    displacement per design axis, metres; ``mean``/``std``/``p95``/``max`` the M3C2 statistics;
    ``flagged_by`` what put it out of tolerance (any of ``FLAGS``); ``weak_shift`` metres, the
    largest shift along a weak direction that flagged it (not in ``displacement``), else 0.
    """

    index: int
    guid: str
    ifc_class: str
    name: str
    n_points: int
    coverage: float
    mean: float
    std: float
    p95: float
    max: float
    displacement: np.ndarray
    rotation: np.ndarray
    max_displacement: float
    fit_rms: float
    weak: np.ndarray
    status: str
    weak_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    displacement_se: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    see_through: int = 0
    vacated: float = 0.0
    flagged_by: tuple = ()
    weak_shift: float = 0.0

    def as_dict(self) -> dict:
        f = lambda x: None if not np.isfinite(x) else round(float(x), 6)  # noqa: E731
        return {
            "index": self.index, "guid": self.guid, "ifc_class": self.ifc_class, "name": self.name,
            "n_points": self.n_points, "coverage": round(self.coverage, 4),
            "mean": f(self.mean), "std": f(self.std), "p95_abs": f(self.p95), "max_abs": f(self.max),
            "dx": f(self.displacement[0]), "dy": f(self.displacement[1]), "dz": f(self.displacement[2]),
            "displacement": f(np.linalg.norm(self.displacement)),
            "rx_deg": f(np.degrees(self.rotation[0])), "ry_deg": f(np.degrees(self.rotation[1])),
            "rz_deg": f(np.degrees(self.rotation[2])),
            "max_displacement": f(self.max_displacement), "fit_rms": f(self.fit_rms),
            "weak_direction": [round(float(v), 4) for v in self.weak],
            "weak_directions": [[round(float(v), 4) for v in w] for w in self.weak_directions],
            # standard error of the fitted displacement per axis (None: not measurable, > 1 m)
            "displacement_se": [None if not np.isfinite(v) or v > 1 else round(float(v), 6)
                                for v in self.displacement_se],
            "see_through_rays": int(self.see_through),
            "vacated": round(float(self.vacated), 6),
            "flagged_by": list(self.flagged_by),
            "weak_shift": round(float(self.weak_shift), 6),
            "status": self.status,
        }


def _rotvec(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def _small_rot(w: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(w).as_matrix()


def _extent(v: np.ndarray) -> float:
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def assign(scan: np.ndarray, design_tree, design_element: np.ndarray, max_dist: float = 0.08) -> np.ndarray:
    """Element index of each scan point (nearest design sample within ``max_dist``), -1 otherwise."""
    d, i = design_tree.query(scan, distance_upper_bound=max_dist)
    ok = np.isfinite(d)
    el = np.full(len(scan), -1, np.int64)
    el[ok] = design_element[i[ok]]
    return el


def _costs(xs, shifts, tree, design_pts, design_nrm, gate: float = 0.03, c: float = 0.005,
           view: np.ndarray | None = None, origin: np.ndarray | None = None,
           stations: np.ndarray | None = None) -> np.ndarray:
    """(s,) robust point-to-plane cost of points ``xs`` (n, 3, design frame) at each shift (s, 3).

    Sum over the points of the squared distance to the plane of the nearest design sample
    within ``gate``, capped at ``c`` (a miss costs ``c^2``).  With scanner positions a point only
    matches surfaces that face its station; with ``view`` only faces not turned away from it.
    """
    ns, n = len(shifts), len(xs)
    y = (xs[None] + shifts[:, None]).reshape(-1, 3)
    if origin is not None or stations is not None:
        og = None if origin is None else np.tile(origin, (ns, 1))
        _, dpl = nearest_surface(tree, design_nrm, y, gate, k=8, origin=og, stations=stations)
        r = np.minimum(dpl, c)
    else:
        d, i = tree.query(y, distance_upper_bound=gate)
        ok = np.isfinite(d)
        if view is not None:
            ok[ok] &= design_nrm[i[ok]] @ view > -0.3
        r = np.full(len(y), c)
        r[ok] = np.minimum(np.abs(np.einsum("ij,ij->i", y[ok] - design_pts[i[ok]], design_nrm[i[ok]])), c)
    return np.sum((r * r).reshape(ns, n), axis=1)


def _local_minima(costs: np.ndarray, shape: tuple) -> np.ndarray:
    """Flat indices of the cells of a cost grid (``shape``) no neighbour (8- / 26-connected) beats."""
    g = costs.reshape(shape)
    pad = np.pad(g, 1, constant_values=np.inf)
    best = np.ones(g.shape, bool)
    for off in np.ndindex(*(3,) * g.ndim):
        if all(o == 1 for o in off):
            continue
        sl = tuple(slice(o, o + s) for o, s in zip(off, g.shape))
        best &= g <= pad[sl]
    return np.flatnonzero(best.ravel())


def _initial_translation(x, centroid, tree, design_pts, design_nrm, reach: float = MEMBER_SEARCH_REACH_M,
                         step: float = MEMBER_SEARCH_STEP_M, sample: int = 400, view: np.ndarray | None = None,
                         origin: np.ndarray | None = None, stations: np.ndarray | None = None) -> np.ndarray:
    """Start of the member fit: a grid search of the translation over the member's normal axes.

    A member moved by more than half a plate thickness puts scan points of one face of a flange
    closer to the flange's other face, where plain ICP gets stuck (the two faces are parallel and
    ~10 mm apart).  The robust point-to-plane cost of all the member's points jointly (every
    visible face at once) is much lower at the true offset.  A search one axis at a time misses
    it when the section's axes are not the directions of the move (an angle turned 45 degrees
    moved up: the sweep along one leg's normal stops in the basin one leg thickness short), so
    the translation is searched on a grid over the constrained axes jointly (``step`` apart, a
    basin of a 10 mm plate is wider), and every local minimum of the grid is then refined (a
    grid point ``step / 2`` off the true offset costs more than an exact hit of the wrong basin).
    When a plate shows one face only the two basins fit equally well; ``view`` (the mean outward
    normal of the faces seen on the neighbouring members, i.e. roughly where the scanners stood)
    then tells which design face the points can be on; the scanner positions themselves
    (``origin`` per point, or ``stations``), when known, say it point by point.  Near-ties go to
    the smallest offset: only a clearly better cost moves the start.
    """
    rng = np.random.default_rng(0)
    pick = np.arange(len(x)) if len(x) <= sample else rng.choice(len(x), sample, replace=False)
    xs = x[pick] + centroid
    og = None if origin is None else origin[pick]
    kw = dict(view=view, origin=og, stations=stations)
    w, V = np.linalg.eigh(design_nrm.T @ design_nrm)
    # only directions the visible faces constrain (not along a beam without its ends)
    axes = np.array([V[:, a] for a in range(3) if w[a] >= 0.05 * w[-1]][::-1])
    offs = np.arange(-reach, reach + 1e-9, step)
    # the grid over the two best-constrained axes (a third, the end faces of a beam, is swept
    # from each candidate: a 3D grid costs 30x more for a direction few points measure)
    grid_axes = axes[:2]
    mesh = np.stack(np.meshgrid(*([offs] * len(grid_axes)), indexing="ij"), axis=-1).reshape(-1, len(grid_axes))
    # a move is at most ``reach`` long: the grid's corners beyond it are not scored
    inside = np.linalg.norm(mesh, axis=1) <= reach + 1e-9
    gsel = rng.choice(len(xs), SEARCH_GRID_POINTS, replace=False) if len(xs) > SEARCH_GRID_POINTS \
        else np.arange(len(xs))
    sub, sog = xs[gsel], None if og is None else og[gsel]
    shifts = mesh @ grid_axes
    gc = np.full(len(mesh), np.inf)
    gc[inside] = _costs(sub, shifts[inside], tree, design_pts, design_nrm, view=view, stations=stations,
                        origin=sog)
    mins = _local_minima(gc, (len(offs),) * len(grid_axes))
    mins = mins[np.isfinite(gc[mins])]
    mins = mins[np.argsort(gc[mins], kind="stable")][:SEARCH_STARTS]
    # a start far worse than the best grid cell cannot win after refining (its basin is a
    # plate thickness or more from where its points are)
    mins = mins[gc[mins] <= SEARCH_KEEP_RATIO * gc[mins[0]]] if len(mins) else mins
    best_t, best_c = [], []
    for m0 in mins:
        t = shifts[m0].copy()
        if len(axes) > len(grid_axes):
            # the third axis (a beam's end faces) swept from the start
            cand = t + offs[:, None] * axes[2]
            cc = _costs(sub, cand, tree, design_pts, design_nrm, view=view, stations=stations, origin=sog)
            t = cand[np.argmin(cc)]
        t = _refine_translation(xs, t, axes, tree, design_pts, design_nrm, **kw)
        best_t.append(t)
        best_c.append(_costs(xs, t[None], tree, design_pts, design_nrm, **kw)[0])
    if not best_t:
        return np.zeros(3)
    best_t, best_c = np.array(best_t), np.array(best_c)
    ok = np.flatnonzero(best_c <= 1.1 * best_c.min())
    return best_t[ok[np.argmin(np.linalg.norm(best_t[ok], axis=1))]]


def _refine_translation(xs, t, axes, tree, design_pts, design_nrm, gate: float = 0.03, c: float = 0.005,
                        iterations: int = 6, view=None, origin=None, stations=None) -> np.ndarray:
    """Translation-only point-to-plane Gauss-Newton from ``t`` (3,), along ``axes`` (a, 3) only.

    Tukey weights at ``c`` (the cap of the search cost): a start within a basin's half-width
    (a grid cell) settles at its bottom in a few steps; points matched to another basin get no
    weight.
    """
    from pcrecon.geometry.fitting import tukey_weights

    for _ in range(iterations):
        y = xs + t
        if origin is not None or stations is not None:
            i, dpl = nearest_surface(tree, design_nrm, y, gate, k=8, origin=origin, stations=stations)
            ok = np.isfinite(dpl)
            i = i[ok]
        else:
            d, i = tree.query(y, distance_upper_bound=gate)
            ok = np.isfinite(d)
            i = i[ok]
            if view is not None:
                keep = design_nrm[i] @ view > -0.3
                ok[ok], i = keep, i[keep]
        if len(i) < 6:
            break
        n = design_nrm[i]
        r = np.einsum("ij,ij->i", design_pts[i] - y[ok], n)
        w = tukey_weights(r, c)
        J = n @ axes.T
        H = (J * w[:, None]).T @ J
        if np.linalg.eigvalsh(H).min() <= 1e-9 * max(np.trace(H), 1e-300):
            break
        step = np.linalg.solve(H, (J * w[:, None]).T @ r) @ axes
        t = t + step
        if np.abs(step).max() < 1e-5:
            break
    return t


def _closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Closest point of each point on each triangle (Ericson, Real-Time Collision Detection 5.1.5).

    Parameters
    ----------
    p : (n, 3) points, metres
    tri : (t, 3, 3) triangle corners, metres, or (n, t, 3, 3): triangles of each point

    Returns
    -------
    (n, t, 3) closest points, metres
    """
    tri = tri[None] if tri.ndim == 3 else tri
    a, b, c = tri[:, :, 0], tri[:, :, 1], tri[:, :, 2]
    P = p[:, None, :]
    ab, ac = b - a, c - a
    dot = lambda u, v: np.einsum("...j,...j->...", u, v)  # noqa: E731
    ap, bp, cp = P - a, P - b, P - c
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    den = va + vb + vc
    den = np.where(np.abs(den) < 1e-300, 1e-300, den)
    out = a + (vb / den)[..., None] * ab + (vc / den)[..., None] * ac  # inside the triangle
    # the Voronoi regions of the edges and corners (disjoint: the order does not matter)
    with np.errstate(divide="ignore", invalid="ignore"):
        wbc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        for m, q in (((va <= 0) & (d4 >= d3) & (d5 >= d6), b + wbc[..., None] * (c - b)),
                     ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + (d2 / (d2 - d6))[..., None] * ac),
                     ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + (d1 / (d1 - d3))[..., None] * ab),
                     ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, out.shape)),
                     ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, out.shape)),
                     ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, out.shape))):
            out = np.where(m[..., None], q, out)
    return out


def _closest_on_mesh(p: np.ndarray, tri: np.ndarray, chunk: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) closest point of each point on the triangles ``tri`` (t, 3, 3) and (n,) the triangle."""
    out, which = np.zeros((len(p), 3)), np.zeros(len(p), np.int64)
    step = max(1, chunk // max(len(tri), 1))
    for s in range(0, len(p), step):
        c = _closest_on_triangles(p[s:s + step], tri)
        j = np.argmin(np.einsum("ntj,ntj->nt", c - p[s:s + step, None], c - p[s:s + step, None]), axis=1)
        out[s:s + step], which[s:s + step] = c[np.arange(len(j)), j], j
    return out, which


@dataclass(frozen=True, eq=False)
class MemberOutline:
    """The planar faces of one member's design mesh and their boundary edges.

    What the point-to-surface terms of :func:`fit_member` need: the face of each design sample,
    the triangles of each face and the segments of the face's outline, each with the outward
    unit normal in the face's plane, grouped by that direction into "sides" (the two long
    edges of a flat bar's underside are two sides, opposite to each other).

    Attributes
    ----------
    tri : (t, 3, 3) triangle corners, metres; tri_face : (t,) planar face of each triangle
    sample_face : (m,) planar face of each design sample (the ``design_pts`` of the fit)
    seg : (s, 2, 3) outline segments, metres; seg_face : (s,) their face; seg_out : (s, 3) outward
        in-plane unit normal; seg_side : (s,) side of each segment
    side_opp : (k,) the side opposite to each side (outward normals antiparallel), -1: none
    face_tri : (f, T, 3, 3) the triangles of each face, padded with repeats of its first one
    face_seg : (f, S) the outline segments of each face, padded with repeats (-1: none at all)
    """

    tri: np.ndarray
    tri_face: np.ndarray
    sample_face: np.ndarray
    seg: np.ndarray
    seg_face: np.ndarray
    seg_out: np.ndarray
    seg_side: np.ndarray
    side_opp: np.ndarray
    face_tri: np.ndarray = field(default_factory=lambda: np.zeros((0, 1, 3, 3)))
    face_seg: np.ndarray = field(default_factory=lambda: np.zeros((0, 1), np.int64))


def member_outline(triangles: np.ndarray, design_pts: np.ndarray,
                   design_nrm: np.ndarray | None = None) -> MemberOutline:
    """Planar faces, outlines and sides of a member's mesh (see :class:`MemberOutline`).

    Parameters
    ----------
    triangles : (t, 3, 3) the member's design triangles, metres (outward by the right-hand rule)
    design_pts : (m, 3) the member's design samples, metres (each lies on a triangle)
    design_nrm : optional (m, 3) their unit normals (those of their triangles)
    """
    from pcrecon.deviation.sample_ifc import planar_faces

    tri = np.asarray(triangles, np.float64)
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    good = np.linalg.norm(cr, axis=1) > 1e-12
    tri, cr = tri[good], cr[good]
    fn = cr / np.linalg.norm(cr, axis=1, keepdims=True)
    face, n_f = planar_faces(tri)
    # the face of each sample: the one whose plane it lies in with the same normal (a planar face
    # is all the triangles of one plane and normal); a sample on none (the 1 mm rounding of the
    # face grouping) takes the face of its closest triangle
    pts = np.asarray(design_pts, np.float64)
    first = np.array([np.flatnonzero(face == f)[0] for f in range(n_f)], np.int64)
    nf, of = fn[first], np.einsum("ij,ij->i", fn[first], tri[first, 0])
    off = np.abs(pts @ nf.T - of)
    on = off < 1e-3
    if design_nrm is not None:
        on &= np.asarray(design_nrm, np.float64) @ nf.T > 0.999
    sample_face = np.argmin(np.where(on, off, np.inf), axis=1)
    lost = ~on.any(axis=1)
    if lost.any():
        _, k = _closest_on_mesh(pts[lost], tri)
        sample_face[lost] = face[k]
    # outline: the triangle edges of a face that no other triangle of the face shares (vertices
    # matched to 0.1 mm), and only where the face does not go on past the edge (a T-junction
    # of the tessellation would otherwise be an outline in the middle of a face)
    _, vid = np.unique(np.round(tri.reshape(-1, 3) / 1e-4).astype(np.int64), axis=0, return_inverse=True)
    vid = vid.reshape(-1, 3)
    e0, e1 = vid, np.roll(vid, -1, axis=1)  # edge k: corner k -> corner k + 1
    ek = np.stack([np.repeat(face, 3), np.minimum(e0, e1).ravel(), np.maximum(e0, e1).ravel()], axis=1)
    _, inv, cnt = np.unique(ek, axis=0, return_inverse=True, return_counts=True)
    once = cnt[inv.reshape(-1)] == 1
    te = np.repeat(np.arange(len(tri)), 3)[once]
    kk = np.tile(np.arange(3), len(tri))[once]
    p0, p1 = tri[te, kk], tri[te, (kk + 1) % 3]
    third = tri[te, (kk + 2) % 3]
    d = p1 - p0
    out = np.cross(d, fn[te])
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)
    out *= np.where(np.einsum("ij,ij->i", out, third - p0) > 0, -1.0, 1.0)[:, None]
    # just outside the midpoint of a true outline edge there is no triangle of the same face
    probe = 0.5 * (p0 + p1) + 1e-3 * out
    keep = np.ones(len(te), bool)
    for f in np.unique(face[te]):
        sel = np.flatnonzero(face[te] == f)
        c, _ = _closest_on_mesh(probe[sel], tri[face == f])
        keep[sel] = np.linalg.norm(c - probe[sel], axis=1) > 5e-4
    te, p0, p1, out = te[keep], p0[keep], p1[keep], out[keep]
    # sides: outward directions within ~18 degrees of each other
    side = np.full(len(out), -1, np.int64)
    dirs = []
    for s in range(len(out)):
        for k, v in enumerate(dirs):
            if out[s] @ v > 0.95:
                side[s] = k
                break
        else:
            side[s] = len(dirs)
            dirs.append(out[s])
    dirs = np.array(dirs).reshape(-1, 3)
    cos = dirs @ dirs.T
    opp = np.where((cos < -0.95).any(axis=1), np.argmin(cos, axis=1), -1) if len(dirs) else np.zeros(0, np.int64)
    # per face, padded with repeats (a repeated triangle or segment does not change a minimum):
    # the per-point work is then one vectorised pass whatever the number of faces
    n_f = int(face.max()) + 1 if len(face) else 0
    tris = [np.flatnonzero(face == f) for f in range(n_f)]
    segs = [np.flatnonzero(face[te] == f) for f in range(n_f)]
    T = max((len(v) for v in tris), default=1)
    S = max((len(v) for v in segs), default=1) or 1
    face_tri = np.stack([tri[np.resize(v, T)] for v in tris]) if n_f else np.zeros((0, 1, 3, 3))
    face_seg = np.stack([np.resize(v, S) if len(v) else np.full(S, -1) for v in segs]) if n_f \
        else np.zeros((0, 1), np.int64)
    return MemberOutline(tri, face, sample_face, np.stack([p0, p1], axis=1), face[te], out, side, opp,
                         face_tri, face_seg.astype(np.int64))


def _edge_terms(yc: np.ndarray, j: np.ndarray, nrm: np.ndarray, design_pts: np.ndarray,
                outline: MemberOutline, ray: np.ndarray | None = None):
    """Where each point lies relative to the outline of the design face it matched.

    Parameters
    ----------
    yc : (k, 3) points, design frame, metres; j : (k,) the design sample each one matched
    nrm : (k, 3) that sample's unit normal; design_pts : (m, 3) the member's design samples
    ray : optional (k, 3) unit direction of the scanner ray of each point (NaN: unknown).  A
        scanner's noise is along its ray: the ray's intersection with the face's plane is where
        on the face the point was measured, without the in-plane part of the range noise (which
        at an oblique view blurs an edge by millimetres); orthogonal projection without it

    Returns
    -------
    u : (k, 3) in-plane unit vector: towards the face for a point beyond its outline, else the
        inward normal of the nearest outline segment
    beyond : (k,) metres, how far beyond the outline the point's projection on the face's plane
        lies (0 inside)
    inside : (k,) metres, how far inside the outline it lies (0 beyond, inf: the face has no outline)
    side : (k,) the side (:class:`MemberOutline`) of the nearest outline segment, -1: none
    """
    h = np.einsum("ij,ij->i", design_pts[j] - yc, nrm)  # height under the plane along the normal
    proj = yc + h[:, None] * nrm
    if ray is not None:
        dn = np.einsum("ij,ij->i", ray, nrm)
        # along the ray where it meets the plane at 30 degrees or more (a grazing ray's
        # intersection would move by the plane's misfit over its slope)
        along = np.isfinite(dn) & (np.abs(dn) >= 0.5)
        proj[along] = yc[along] + (h[along] / dn[along])[:, None] * ray[along]
    f = outline.sample_face[j]
    # closest point of the projection on the face: itself inside, a point of the outline beyond
    cand = _closest_on_triangles(proj, outline.face_tri[f])
    dd = np.einsum("ntj,ntj->nt", cand - proj[:, None], cand - proj[:, None])
    o = cand[np.arange(len(proj)), np.argmin(dd, axis=1)] - proj
    d = np.linalg.norm(o, axis=1)
    out = d > 1e-6
    # the nearest outline segment (its side and inward normal)
    sg = outline.face_seg[f]
    has = sg[:, 0] >= 0
    sgc = np.maximum(sg, 0)
    a, b = outline.seg[sgc, 0], outline.seg[sgc, 1]
    ab = b - a
    tt = np.clip(np.einsum("nsj,nsj->ns", proj[:, None] - a, ab) / np.maximum(np.einsum("nsj,nsj->ns", ab, ab), 1e-300),
                 0, 1)
    dq = np.linalg.norm(proj[:, None] - (a + tt[..., None] * ab), axis=2)
    near = sgc[np.arange(len(proj)), np.argmin(dq, axis=1)]
    side = np.where(has, outline.seg_side[near], -1)
    inside = np.where(out, 0.0, np.where(has, dq.min(axis=1), np.inf))
    u = np.where(out[:, None], o / np.maximum(d, 1e-300)[:, None], -outline.seg_out[near])
    beyond = np.where(out, d, 0.0)
    return u, beyond, inside, side


def fit_member(points: np.ndarray, design_pts: np.ndarray, design_nrm: np.ndarray,
               vertices: np.ndarray, centroid: np.ndarray,
               distances=(0.08, 0.05, 0.03, 0.02, 0.012), iterations: int = 10,
               ridge: float = 1e-3, max_se: float = 0.0006, min_support: float = 20.0,
               min_flag_support: float = 8.0, view: np.ndarray | None = None,
               origin: np.ndarray | None = None, stations: np.ndarray | None = None,
               outline: MemberOutline | None = None, foreign: np.ndarray | None = None,
               min_side: float = 3.0) -> MemberFit:
    """Rigid fit of a member's scan points onto its design surfaces.

    Point-to-plane inside the design faces; with ``outline``, point-to-surface: a point whose
    projection on the face it matched lies beyond that face's outline (the underside of a flat
    bar moved across its width overhangs its design edge) is also pulled back in the face's plane
    by that distance.  A point inside a face is no evidence about the face's edges (the rest of
    the face may be hidden), so the pull is one-sided; once the fit has brought the scanned
    face's edges onto the design outline, the points just inside an outline edge (within two
    noise sigmas) carry the information about that edge in the normal matrix.  An edge counts
    only when the scan is held from the opposite side too (an outline edge with the opposite
    outward normal also has points at it): a face seen up to one edge only, its other end hidden
    behind another member, does not fix the shift along it, which stays a weak direction.

    Parameters
    ----------
    points : (n, 3) scan points of the member, design frame
    design_pts, design_nrm : (m, 3) the member's design samples and outward normals
    vertices : (v, 3) the member's design mesh vertices (for the largest displacement)
    centroid : (3,) the member's design centroid (rotation centre)
    ridge : Levenberg damping relative to the largest eigenvalue of the normal matrix in the
        wide-gate stages (keeps the early steps short); the last stage is undamped
    max_se : metres; a translation direction whose standard error exceeds this is weak
    min_support : the fit never steps along a parameter direction (rotations scaled by the
        member's half-size) that less than this many points constrain; a translation direction
        carried by less information (residual variance over its variance) is weak too
    min_flag_support : a weak direction with less than this cannot flag the member either
        (its ``weak_se`` is infinite)
    view : optional (3,) unit vector, the mean outward normal of the faces seen nearby (a guess
        of where the scanners stood, used only without ``origin``/``stations``)
    origin : optional (n, 3) design-frame station each point was scanned from (NaN rows: unknown)
    stations : optional (k, 3) design-frame stations (for points whose own station is unknown)
    outline : optional :func:`member_outline` of the member (from its design triangles and
        ``design_pts``): enables the point-to-surface terms
    foreign : optional (n,) bool, points that another member's design surface explains as well
        (the flange of a beam in line with a flat bar's underside, next to its edge): they get
        no term for lying beyond the outline
    min_side : (Tukey-weighted) points an outline side needs at it, and its opposite side too,
        before either counts
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(design_pts)
    x = points - centroid
    if origin is not None or stations is not None:
        view = None
    t0 = _initial_translation(x, centroid, tree, design_pts, design_nrm, view=view, origin=origin,
                              stations=stations)
    scale = max(0.5 * _extent(vertices), 0.05) if len(vertices) else max(0.5 * _extent(points), 0.05)
    # the facing test removes candidates (the far face of a plate): look at a few more
    k_near = 8 if origin is not None or stations is not None else 6
    own = np.ones(len(points), bool) if foreign is None else ~np.asarray(foreign, bool)
    n_sides = len(outline.side_opp) if outline is not None else 0
    search = 0.04

    def terms(R, t, dmax, allowed, factor, band):
        """Residuals and normal equations at the pose (R, t); None with fewer than 6 matches."""
        y = x @ R.T + t
        # with the outline the weight goes by the distance to the surface, not to the nearest
        # sample: look a bit farther for samples (the strip of a face next to another member has
        # none within a few centimetres, its contact samples are left out)
        i, dpl = nearest_surface(tree, design_nrm, y + centroid, dmax if outline is None else max(dmax, search),
                                 k=k_near, origin=origin, stations=stations)
        ok = np.isfinite(dpl)
        if ok.sum() < 6:
            return None
        yo, nn = y[ok], design_nrm[i[ok]]
        r = np.einsum("ij,ij->i", design_pts[i[ok]] - centroid - yo, nn)
        c = dmax / 2  # Tukey biweight
        if outline is not None:
            ray = None
            if origin is not None:
                # the rays, turned with the points into the fitted frame
                ray = (points[ok] - origin[ok]) @ R.T
                ray /= np.linalg.norm(ray, axis=1, keepdims=True)
            u, beyond, inside, side = _edge_terms(yo + centroid, i[ok], nn, design_pts, outline, ray)
            # the face was chosen by its plane; a point beyond that face's outline may lie on
            # another face (a point of a bar's 8 mm side, by noise a few millimetres out, is
            # nearer the underside's plane than its own): take the face nearest as a surface.
            # A point inside its face is already there (no other face's surface is nearer
            # than its plane)
            b = np.flatnonzero(beyond > 0)
            if len(b):
                ib = np.flatnonzero(ok)[b]
                q = y[ib] + centroid
                _, kc = tree.query(q, k=k_near, distance_upper_bound=max(dmax, search))
                kc = np.atleast_2d(kc)
                cok = kc < len(design_pts)
                kc = np.minimum(kc, len(design_pts) - 1)
                if origin is not None or stations is not None:
                    cok &= front_facing(design_nrm[kc], q, None if origin is None else origin[ib], stations)
                nb, kk = kc.shape
                rep = lambda a: np.repeat(a, kk, axis=0)  # noqa: E731
                cn = design_nrm[kc.ravel()]
                cu, cb, ci, cs = _edge_terms(rep(q), kc.ravel(), cn, design_pts, outline,
                                             None if ray is None else rep(ray[b]))
                cr = np.einsum("ij,ij->i", design_pts[kc.ravel()] - rep(q), cn)
                cd = np.where(cok.ravel(), np.hypot(cr, cb), np.inf).reshape(nb, kk)
                best = np.argmin(cd, axis=1)
                take = np.isfinite(cd[np.arange(nb), best])
                sel = np.arange(nb) * kk + best
                b, sel = b[take], sel[take]
                nn[b], r[b], u[b], beyond[b], inside[b], side[b] = cn[sel], cr[sel], cu[sel], cb[sel], ci[sel], cs[sel]
            beyond = np.where(own[ok], beyond, 0.0)
        else:
            beyond = np.zeros(len(r))
        # the point's distance to the surface (to the plane inside a face) decides its weight
        dist = np.hypot(r, beyond)
        w = np.where(dist < c, (1 - (dist / c) ** 2) ** 2, 0.0)
        # rotations scaled by the member's half-size: every parameter is then a length at the
        # member's extremities, and an eigenvalue of H counts (Tukey-weighted) points
        J = np.concatenate([np.cross(yo, nn) / scale, nn], axis=1)
        H = (J * w[:, None]).T @ J
        g = (J * w[:, None]).T @ r
        support = np.zeros(n_sides)
        Hs = H.copy()
        if outline is not None:
            e = ((beyond > 0) | (inside < band)) & own[ok] & (side >= 0) & (w > 0)
            e[e] &= allowed[side[e]]
            we = w[e] * factor[side[e]]
            Je = np.concatenate([np.cross(yo[e], u[e]) / scale, u[e]], axis=1)
            H += (Je * we[:, None]).T @ Je
            g += (Je * we[:, None]).T @ beyond[e]
            support = np.bincount(side[e], w[e], minlength=n_sides)
            # the step itself is Gauss-Newton on the residuals there are: the points just inside
            # an edge hold it (they count for the information, H) but pull nothing
            o = e & (beyond > 0)
            Jo = np.concatenate([np.cross(yo[o], u[o]) / scale, u[o]], axis=1)
            Hs += (Jo * (w[o] * factor[side[o]])[:, None]).T @ Jo
        used = int((w > 0).sum())
        rms = float(np.sqrt(np.sum(w * r * r) / max(w.sum(), 1e-12)))
        return H, g, used, rms, support, Hs

    def solve(allowed, min_sup=min_support, start=None, stages=distances):
        R, t = (np.eye(3), t0.copy()) if start is None else start
        ones = np.ones(n_sides)
        used, rms, Hf, support = 0, float("nan"), np.zeros((6, 6)), np.zeros(n_sides)
        for dmax in stages:
            for _ in range(iterations):
                band = 2 * max(rms if np.isfinite(rms) else 0.002, 0.001)
                out = terms(R, t, dmax, allowed, ones, band)
                if out is None:
                    break
                H, g, used_i, rms_i, support_i, Hs = out
                # no step at all in the directions fewer than min_support points constrain (a
                # prism's axial shift without its ends, the spin of a flat bar seen from one side,
                # a few stray points at a member's end): they would drift on noise.  The wide-gate
                # stages are damped (short steps); the last one is plain Gauss-Newton, so that a
                # direction few but enough points fix (the end face of a beam) is measured, not
                # pulled towards zero
                ew, EV = np.linalg.eigh(H)
                keep = ew >= min_sup
                lam = 0.0 if dmax == distances[-1] else ridge * max(ew[-1], 1e-12)
                Vk = EV[:, keep]
                if outline is None:
                    delta = Vk @ ((Vk.T @ g) / (ew[keep] + lam))
                else:
                    # (within the directions H keeps; none along which not even one point pulls)
                    aw, AV = np.linalg.eigh(Vk.T @ Hs @ Vk)
                    ak = aw >= 1.0
                    delta = Vk @ (AV[:, ak] @ ((AV[:, ak].T @ (Vk.T @ g)) / (aw[ak] + lam)))
                delta[:3] /= scale
                dR = _small_rot(delta[:3])
                R, t = dR @ R, dR @ t + delta[3:]
                used, rms, Hf, support = used_i, rms_i, H, support_i
                if np.abs(delta).max() < 1e-6:
                    break
        return R, t, used, rms, Hf, support

    if outline is None:
        allowed = np.zeros(0, bool)
        R, t, used, rms, Hf, _ = solve(allowed)
    else:
        allowed = np.ones(n_sides, bool)
        R, t, used, rms, Hf, support = solve(allowed)

        def paired(sup):
            opp = outline.side_opp
            so = np.where(opp >= 0, sup[np.maximum(opp, 0)], 0.0)
            return (opp >= 0) & (np.minimum(sup, so) >= min_side), so

        ok_side, _ = paired(support)
        if np.any(~ok_side & (support >= min_side)):
            # an outline side held from one side only (by a few points' worth or more) moved the
            # fit along it: fit again without the terms of such sides (their shift is not
            # measured, and must not tilt the rest)
            allowed = ok_side
            R, t, used, rms, Hf, support = solve(allowed)
            ok_side, _ = paired(support)
            allowed &= ok_side
        # the normal matrix of the result: each side's terms weigh at most as much as its
        # opposite side's (the information of a shift along them is that of the weaker side)
        band = 2 * max(rms if np.isfinite(rms) else 0.002, 0.001)
        _, so = paired(support)
        factor = np.where(allowed, np.minimum(1.0, so / np.maximum(support, 1e-12)), 0.0)
        out = terms(R, t, distances[-1], allowed, factor, band)
        if out is not None:
            Hf, _, used, rms, _, _ = out
    # the fit maps scan -> design: y = R x + t.  As-built pose of the design member:
    # p_built = R^T (p_design - c - t) + c
    Rb = R.T
    disp = -Rb @ t
    vb = (vertices - centroid - t) @ Rb + centroid
    maxd = float(np.linalg.norm(vb - vertices, axis=1).max()) if len(vertices) else float(np.linalg.norm(disp))
    # covariance of the fitted parameters (the translation's is marginal over the rotation: a
    # beam's axial shift and its tilt share the end-face points).  The residual RMS is floored at
    # 1 mm: a fit on a handful of points can come out with a tiny RMS by chance
    sigma = max(rms, 0.001) if np.isfinite(rms) else 1.0
    cov6, frozen = _covariance(Hf, sigma, min_support)
    S = np.diag([1 / scale] * 3 + [1.0] * 3)
    cov6 = S @ cov6 @ S
    # translation directions that lie (mostly) in the frozen parameter subspace: never fitted
    mw, mv = np.linalg.eigh(frozen[3:] @ frozen[3:].T)
    frozen_t = _signed((Rb @ mv[:, mw > 0.5]).T)
    # A frozen direction that min_flag_support points or more constrain (the 8 mm side of a
    # flat bar seen by a dozen points) is measured for the flag only: the last stage again from
    # the result, stepping wherever that many points pull; its shift and standard error there
    # can flag the member, never enter the reported displacement
    frozen_shift = frozen_t @ disp
    frozen_se = np.full(len(frozen_t), np.inf)
    if len(frozen_t) and min_flag_support < min_support:
        R2, t2, _, rms2, H2, _ = solve(allowed, min_flag_support, (R, t), distances[-1:])
        if np.any(H2):
            c2, fr2 = _covariance(H2, max(rms2, 0.001) if np.isfinite(rms2) else 1.0, min_flag_support)
            Rb2 = R2.T
            ct = Rb2 @ (S @ c2 @ S)[3:, 3:] @ Rb2.T
            # still frozen at the lower threshold: nothing measured
            still = np.linalg.norm(fr2[3:].T @ (Rb2.T @ frozen_t.T), axis=0) > 0.5 if fr2.size else \
                np.zeros(len(frozen_t), bool)
            frozen_shift = frozen_t @ (-Rb2 @ t2)
            frozen_se = np.where(still, np.inf, np.sqrt(np.maximum(np.einsum("fi,ij,fj->f", frozen_t, ct, frozen_t),
                                                                    1e-12)))
    P = np.eye(3) - frozen_t.T @ frozen_t
    cov = P @ (Rb @ cov6[3:, 3:] @ Rb.T) @ P
    ev, evec = np.linalg.eigh(cov)
    evec = _signed(evec.T).T
    # in the fitted part, weak: standard error above max_se, or fewer than min_support points'
    # worth of information (sigma^2 / variance): a handful of stray points at a beam's end
    # (another member's, in contact) would otherwise "measure" a 15 mm axial shift
    free = np.abs(evec.T @ P @ evec).diagonal() > 0.5
    is_weak = free & (ev > min(max_se ** 2, sigma ** 2 / min_support))
    weak_dirs = np.concatenate([frozen_t, evec[:, is_weak].T])
    # a weak direction known from fewer than min_flag_support points cannot flag the member
    weak_se = np.concatenate([frozen_se,
                              np.where(ev[is_weak] > sigma ** 2 / min_flag_support, np.inf, np.sqrt(ev[is_weak]))])
    # a shift along a direction the visible faces do not constrain is not measured: report zero
    # there (and the direction), rather than noise; the fitted value is kept apart
    weak_shift = np.concatenate([frozen_shift, evec[:, is_weak].T @ disp])
    # in a fixed order (by their main axis): whether a direction came out frozen or weakly
    # fitted, which decides where it was listed, can follow the last bits of the fit
    order = np.argsort(np.argmax(np.abs(weak_dirs), axis=1), kind="stable") if len(weak_dirs) else np.zeros(0, int)
    weak_dirs, weak_se, weak_shift = weak_dirs[order], weak_se[order], weak_shift[order]
    corr = -weak_dirs.T @ (weak_dirs @ disp)
    disp = disp + corr
    vb = vb + corr
    maxd = float(np.linalg.norm(vb - vertices, axis=1).max()) if len(vertices) else float(np.linalg.norm(disp))
    weak = weak_dirs[0] if len(weak_dirs) else np.zeros(3)
    # the standard errors reported are those of the measured part
    P = np.eye(3) - weak_dirs.T @ weak_dirs
    return MemberFit(disp, _rotvec(Rb), maxd, rms, used, weak, weak_dirs, P @ cov @ P, weak_shift, cov6,
                     weak_se)


def _signed(rows: np.ndarray) -> np.ndarray:
    """Unit vectors (rows) with their largest component positive.

    An eigenvector's sign is arbitrary: the last bits of a covariance, which follow the order
    of threaded sums, flip it from run to run, and the weak directions reported would with it.
    """
    if not len(rows):
        return rows
    big = rows[np.arange(len(rows)), np.argmax(np.abs(rows), axis=1)]
    return rows * np.where(big < 0, -1.0, 1.0)[:, None]


def _covariance(H: np.ndarray, sigma: float, min_info: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the parameters of a Gauss-Newton fit with normal matrix ``H`` (6, 6).

    ``sigma^2 H^+`` over the eigen-directions with at least ``min_info``; the others are
    frozen (the fit never steps along them: their value is not estimated, so it carries no
    variance here) and returned as the columns of the second array, (6, f).
    """
    if not np.any(H):
        return np.zeros((6, 6)), np.eye(6)
    w, V = np.linalg.eigh(H)
    keep = w >= min_info
    Vk = V[:, keep]
    return sigma ** 2 * (Vk / w[keep]) @ Vk.T, V[:, ~keep]


def vertex_significance(fit: MemberFit, vertices: np.ndarray, centroid: np.ndarray) -> float:
    """Largest vertex displacement minus three of its standard errors, metres.

    A member whose fit tilts it by noise (few points, or a rotation its visible faces barely
    constrain) moves its far vertices by a lot but with an uncertainty as large; this lower
    bound is what the data shows for sure.  Displacement along weak directions is not counted.
    """
    from scipy.spatial.transform import Rotation

    if not len(vertices) or not np.all(np.isfinite(fit.covariance6)):
        return float("nan")
    Rb = Rotation.from_rotvec(fit.rotation).as_matrix()
    vb = (vertices - centroid) @ Rb.T + centroid + fit.displacement
    dv = vb - vertices
    a = vertices - centroid
    # d(vertex) = dw x a + dt: Jacobian [-[a]x, I] per vertex, variance along the displacement
    J = np.zeros((len(a), 3, 6))
    J[:, 0, 1], J[:, 0, 2] = a[:, 2], -a[:, 1]
    J[:, 1, 0], J[:, 1, 2] = -a[:, 2], a[:, 0]
    J[:, 2, 0], J[:, 2, 1] = a[:, 1], -a[:, 0]
    J[:, :, 3:] = np.eye(3)
    n = np.linalg.norm(dv, axis=1)
    u = dv / np.maximum(n, 1e-12)[:, None]
    Ju = np.einsum("vi,vij->vj", u, J)
    var = np.einsum("vj,jk,vk->v", Ju, fit.covariance6, Ju)
    return float(np.max(n - 3 * np.sqrt(np.maximum(var, 0))))


def _pca_normals(points: np.ndarray, tree, idx: np.ndarray, k: int = 12) -> np.ndarray:
    """(len(idx), 3) unit normals of the scan surface at ``points[idx]`` (PCA of k neighbours)."""
    if not len(idx):
        return np.zeros((0, 3))
    _, nb = tree.query(points[idx], k=min(k, len(points)))
    nb = np.atleast_2d(nb)
    q = points[nb] - points[nb].mean(axis=1, keepdims=True)
    _, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", q, q))
    return vec[:, :, 0]


def _groups(labels: np.ndarray, n: int) -> list[np.ndarray]:
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], np.arange(n + 1))
    return [order[starts[e]:starts[e + 1]] for e in range(n)]


def _scan_to_design(fit: MemberFit, centroid: np.ndarray, weak: bool = False):
    """(R, t) of the fitted member: design-frame point of a scan point q is R (q - c) + c + t.

    ``weak``: with the fit's unreported shift along its weak directions too.
    """
    from scipy.spatial.transform import Rotation

    Rb = Rotation.from_rotvec(fit.rotation).as_matrix()
    R = Rb.T
    disp = fit.displacement + fit.weak_directions.T @ fit.weak_shift if weak else fit.displacement
    return R, -R @ disp


def _on_faces(q: np.ndarray, xyz: np.ndarray, nrm: np.ndarray, gate: float, offset: float) -> np.ndarray:
    """(n, k) whether points ``q`` (n, 3) lie on the faces of their candidate samples ``xyz``/``nrm`` (n, k, 3).

    Within ``gate`` of the sample's plane and within ``offset`` of it along the plane.
    """
    dv = q[:, None, :] - xyz
    h = np.einsum("nkj,nkj->nk", dv, nrm)
    return (np.abs(h) <= gate) & (np.einsum("nkj,nkj->nk", dv, dv) - h * h <= offset ** 2)


def member_deviations(scan: np.ndarray, element: np.ndarray, distance: np.ndarray, sample, design,
                      tolerance: float = 0.01, min_points: int = 15, min_coverage: float = 0.3,
                      coverage_radius: float = 0.05, max_fit_points: int = 4000,
                      view_radius: float = 2.0, seed: int = 0,
                      surface_index: np.ndarray | None = None, reach: float = 0.1,
                      origin: np.ndarray | None = None, stations: np.ndarray | None = None,
                      offset: float | None = None, near_gate: float = 0.006, outline=None,
                      min_see_through: int = 3, stations_complete: bool = True):
    """Statistics, rigid fit and status of every design element.

    Two passes: every member is fitted to the points nearest to its design
    surfaces; then each point is given to the member whose *fitted* surface it lies
    closest to (a beam moved by 40 mm otherwise lends its points to the design
    surfaces of a neighbouring flat bar, which would look bent), and the
    statistics and statuses are taken on that final assignment.

    Parameters
    ----------
    scan : (n, 3) extracted scan points, design frame
    element : (n,) element of each point (-1 = none), see :func:`assign`
    distance : (n,) signed M3C2 distance of each point (NaN where undefined), metres, measured
        against the design surface ``surface_index``; or a callable ``f(surface_index) ->
        distance`` that measures them on the final assignment (``surface_index`` (n,) then names
        a face of each point's final member, ``len(sample.xyz)`` where it has none)
    sample : DesignSample; design : Design (for the mesh vertices and centroids)
    surface_index : (n,) optional design sample each point lies on (see
        :func:`pcrecon.deviation.extract.nearest_surface`)
    origin : optional (n, 3) design-frame scanner position each point was seen from (NaN rows:
        unknown); stations : optional (k, 3) design-frame scanner positions.  With either, a
        point is only matched to design surfaces facing its scanner
        (:func:`pcrecon.deviation.extract.front_facing`)
    offset : metres, how far along a face from its nearest design sample a point may lie and still
        be on it (default 1.2 sample spacings: samples are about a spacing apart, plus in-plane
        noise); see ``max_offset`` of :func:`pcrecon.deviation.extract.nearest_surface`
    outline : optional DesignSample with every design sample (``sample`` may leave out the faces
        in contact with another member); the outline tests use it
    near_gate : metres; a point farther than this from its member's fitted surface must also lie
        well within the member's outline on a surface parallel to the face (else it is clutter)
    min_points, min_coverage : a member with fewer points, or with a smaller share of its design
        samples within ``coverage_radius`` of a point, is "not scanned" (15 points: a short flat
        bar seen by 27 points over 96 % of its surface is measured, not dismissed); so is one with
        fewer than ``min_points`` that no other member explains as well, by its design face (a
        flat bar not built, its underside in line with the flange beside it, gets the flange's
        points) or by its fit with the shift found along its weak directions (a beam moved along
        its axis into the unbuilt stub it should meet)
    tolerance : metres; a member is out of tolerance when the 95th percentile of its |M3C2|
        distances exceeds it, when its fitted centroid displacement does, or when the fitted
        displacement of a vertex does and either that percentile exceeds half of it or at
        least 200 points carry the fit; or (scanner of each point known, ``origin``, or all the
        stations, see ``stations_complete``) when
        ``min_see_through`` scanner rays or more pass through its design faces where a member
        within tolerance would stop them (:mod:`pcrecon.deviation.visibility`; 0: not used)
    stations_complete : ``stations`` are every station of the scan (given, not estimated): without
        ``origin`` the rays are then followed from all of them
        (:func:`pcrecon.deviation.visibility.see_through_stations`); estimated stations stand
        near the true ones, not at them, and are not used for it

    Returns
    -------
    members : list of MemberDeviation (one per design element, in design order)
    element : (n,) the final element of each point (-1 = none)
    """
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    n_el = len(design.elements)
    offset = 1.2 * sample.spacing if offset is None else offset
    if surface_index is None:
        _, surface_index = cKDTree(sample.xyz).query(scan)
    si = np.minimum(surface_index, len(sample.xyz) - 1)
    pn = sample.normals[si].astype(np.float64)
    m3c2_element = sample.element[si]
    ptree = cKDTree(scan)
    sgroups = _groups(sample.element, n_el)
    snrm = sample.normals.astype(np.float64)
    trees = {}

    def tree_of(e):
        if e not in trees:
            trees[e] = cKDTree(sample.xyz[sgroups[e]])
        return trees[e]

    # the outline test uses every design sample of the member, also those on faces in contact
    # with another member (left out of ``sample``): where a flat bar touches a flange, the
    # flange's own points near that edge are otherwise "beyond its outline"
    outline = sample if outline is None else outline
    ogroups = _groups(outline.element, n_el)
    onrm = outline.normals.astype(np.float64)
    otrees = {}

    def within_outline(e, q, rows, limit):
        """(len(q),) whether points ``q`` (frame of member ``e``'s design) lie on a face of ``e``."""
        if not len(ogroups[e]):
            return np.zeros(len(q), bool)
        if e not in otrees:
            otrees[e] = cKDTree(outline.xyz[ogroups[e]])
        j, _ = nearest_surface(otrees[e], onrm[ogroups[e]], q, reach, k=8,
                               origin=None if origin is None else origin[rows], stations=stations,
                               max_offset=limit)
        return j < len(ogroups[e])

    outlines = {}
    all_tree = []

    def foreign_of(e, rows):
        """(len(rows),) whether another member's design face explains ``scan[rows]`` too.

        Within ``near_gate`` of the face's plane, within a sample spacing of one of its samples
        and (stations known) facing the point's scanner: the flange of a beam in line with a
        flat bar's underside, next to the bar's edge, lies "beyond the bar's outline" but is no
        evidence that the bar moved.
        """
        if not all_tree:
            all_tree.append(cKDTree(outline.xyz))
        q = scan[rows]
        d, i = all_tree[0].query(q, k=8, distance_upper_bound=max(reach, 2 * outline.spacing))
        ok = np.isfinite(d)
        ic = np.minimum(i, len(outline.xyz) - 1)
        ok &= outline.element[ic] != e
        if origin is not None or stations is not None:
            ok &= front_facing(onrm[ic], q, None if origin is None else origin[rows], stations)
        ok &= _on_faces(q, outline.xyz[ic], onrm[ic], near_gate, outline.spacing)
        return ok.any(axis=1)

    def overhang_of(e, rows):
        """(len(rows),) whether another member's fit, with its unreported shift along its weak directions, explains ``scan[rows]``.

        A member moved along a direction its fit reports as weak (a beam's axis, its far end
        hidden) still carries the shift the fit found there: its points beyond its design end,
        inside the design of the member it should meet, are its own.  Within ``near_gate`` of a
        face of member k so placed and within ``offset`` of one of its samples along it.
        """
        q0 = scan[rows]
        res = np.zeros(len(rows), bool)
        lo, hi = q0.min(axis=0) - reach, q0.max(axis=0) + reach
        for k in sorted(fits):
            f = fits[k]
            W = f.weak_directions
            if k == e or not len(W) or not len(sgroups[k]) or not np.all(np.isfinite(f.weak_shift)):
                continue
            V = design.elements[k].vertices
            if np.any(V.min(axis=0) > hi) or np.any(V.max(axis=0) < lo):
                continue
            c = design.elements[k].centroid()
            R, t = _scan_to_design(f, c, weak=True)
            q = (q0 - c) @ R.T + c + t
            dd, j = tree_of(k).query(q, k=8, distance_upper_bound=max(reach, 2 * offset))
            ok = np.isfinite(dd)
            if not ok.any():
                continue
            sid = sgroups[k][np.minimum(j, len(sgroups[k]) - 1)]
            res |= (ok & _on_faces(q, sample.xyz[sid], snrm[sid], near_gate, offset)).any(axis=1)
        return res

    def fit_of(e, idx):
        el = design.elements[e]
        sidx = sgroups[e]
        pick = idx if len(idx) <= max_fit_points else rng.choice(idx, max_fit_points, replace=False)
        if e not in outlines:
            outlines[e] = member_outline(el.triangles(), sample.xyz[sidx], snrm[sidx])
        # point-to-surface terms: a point beyond the outline of its design face pulls in the
        # face's plane (see fit_member), unless another member's face explains it
        kw = {"outline": outlines[e], "foreign": foreign_of(e, pick)}
        view = None
        if origin is not None or stations is not None:
            return fit_member(scan[pick], sample.xyz[sidx], snrm[sidx], el.vertices, el.centroid(),
                              origin=None if origin is None else origin[pick], stations=stations, **kw)
        near = np.asarray(ptree.query_ball_point(el.centroid(), view_radius + 0.5 * _extent(el.vertices)))
        near = near[element[near] != e] if len(near) else near
        if len(near) >= 50:
            v = pn[near].mean(axis=0)
            view = v / np.linalg.norm(v) if np.linalg.norm(v) > 0.2 else None
        return fit_member(scan[pick], sample.xyz[sidx], snrm[sidx], el.vertices, el.centroid(), view=view, **kw)

    # pass 1: fit on the nearest-design assignment
    fits, first_idx = {}, {}
    for e, idx in enumerate(_groups(np.where(element < 0, n_el, element), n_el + 1)[:n_el]):
        if len(idx) >= min_points and len(sgroups[e]):
            fits[e] = fit_of(e, idx)
            first_idx[e] = idx
    # reassignment to the closest fitted member surface
    # Candidates come from the design *and* from the as-built (fitted) surfaces: a beam moved by
    # 30 mm onto a flat bar has its points next to the bar's design faces, and its own design
    # samples may not be among their nearest; its fitted faces are
    built = sample.xyz.copy()
    for e, f in fits.items():
        c = design.elements[e].centroid()
        R, t = _scan_to_design(f, c)
        built[sgroups[e]] = (sample.xyz[sgroups[e]] - c - t) @ R + c
    m = len(sample.xyz)
    cands = [element[:, None]]
    for xyz in (sample.xyz, built):
        _, ki = cKDTree(xyz).query(scan, k=8, distance_upper_bound=reach)
        cands.append(np.where(ki < m, sample.element[np.minimum(ki, m - 1)], -1))
    cand = np.concatenate(cands, axis=1)
    dist = np.full(cand.shape, np.inf)
    for e in np.unique(cand[cand >= 0]):
        rows, cols = np.nonzero(cand == e)
        first = np.unique(rows, return_index=True)[1]
        rows, cols = rows[first], cols[first]
        q = scan[rows]
        c = design.elements[e].centroid()
        if e in fits:
            R, t = _scan_to_design(fits[e], c)
            q = (q - c) @ R.T + c + t
        sidx = sgroups[e]
        if not len(sidx):
            continue
        _, dpl = nearest_surface(tree_of(e), snrm[sidx], q, 0.03, k=8,
                                 origin=None if origin is None else origin[rows], stations=stations)
        dpl[np.isfinite(dpl)] = np.where(within_outline(e, q[np.isfinite(dpl)], rows[np.isfinite(dpl)], offset),
                                         dpl[np.isfinite(dpl)], np.inf)
        dist[rows, cols] = dpl
    best = np.argmin(dist, axis=1)
    dbest = dist[np.arange(len(scan)), best]
    has = np.isfinite(dbest)
    element = np.where(has, cand[np.arange(len(scan)), best], element).astype(np.int64)
    # A point on its member's fitted surface (within three noise sigmas) is that member's.  One
    # farther off (up to the 3 cm gate), or that no fitted surface explains (it keeps its first
    # member), is either the member bending away from its rigid fit or clutter beside it (a sheet
    # 15 mm behind a beam, seen past the beam's edges, is "2 cm under the beam's bottom face").
    # It stays only if it lies well within the member's outline (half the offset allowed above:
    # on a face a point is within a spacing of a sample, so about half of a bent member's far
    # points stay) and the scanned surface there is parallel to the face (a bent flange is, to a
    # few degrees; the sheet is not)
    check = np.flatnonzero((element >= 0) & ~(dbest <= near_gate))
    ok_all = np.zeros(len(check), bool)
    for e in np.unique(element[check]):
        sel = element[check] == e
        r = check[sel]
        if not len(sgroups[e]):
            continue
        q = scan[r]
        if e in fits:
            c = design.elements[e].centroid()
            R, t = _scan_to_design(fits[e], c)
            q = (q - c) @ R.T + c + t
        j, _ = nearest_surface(tree_of(e), snrm[sgroups[e]], q, reach, k=8,
                               origin=None if origin is None else origin[r], stations=stations)
        ok = j < len(sgroups[e])
        ok[ok] &= within_outline(e, q[ok], r[ok], 0.5 * offset)
        ok[ok] &= np.abs(np.einsum("ij,ij->i", _pca_normals(scan, ptree, r[ok]),
                                   snrm[sgroups[e][j[ok]]])) >= 0.8
        ok_all[sel] = ok
    element[check[~ok_all]] = -1
    groups = _groups(np.where(element < 0, n_el, element), n_el + 1)[:n_el]
    if callable(distance):
        # M3C2 on the final assignment: each point is compared with the design face of the member
        # it now belongs to.  Measured on the nearest-design labels instead, the points of a beam
        # moved onto a flat bar count as the bar's (they are nearer its design face) and make
        # the bar look 20 mm out
        # points of no member (clutter) are compared with nothing and sit in no member's cylinders
        si = np.where(element >= 0, si, len(sample.xyz))
        for e in range(n_el):
            idx, sidx = groups[e], sgroups[e]
            if not len(idx) or not len(sidx):
                continue
            j, _ = nearest_surface(tree_of(e), snrm[sidx], scan[idx], reach, k=8,
                                   origin=None if origin is None else origin[idx], stations=stations)
            si[idx] = np.where(j < len(sidx), sidx[np.minimum(j, len(sidx) - 1)], len(sample.xyz))
        distance = np.asarray(distance(si), dtype=np.float64)
        m3c2_element = np.where(si < len(sample.xyz), sample.element[np.minimum(si, len(sample.xyz) - 1)], -1)

    # pass 2: statistics and status on the final assignment
    out = []
    nan3 = np.full(3, np.nan)
    for e, el in enumerate(design.elements):
        idx = groups[e]
        sidx = sgroups[e]
        n = len(idx)
        coverage = 0.0
        if n and len(sidx):
            covered = np.isfinite(cKDTree(scan[idx]).query(sample.xyz[sidx], distance_upper_bound=coverage_radius)[0])
            coverage = float(covered.mean())
        # M3C2 distances were measured against the face of the nearest design surface; a point
        # that now belongs to another member carries a distance to a face not its own
        # Points another member's design face explains as well (a channel's web against the
        # angle bolted to it, in line with the angle's leg) measure that member, not this one:
        # they are left out of the statistics (and of the M3C2 flag) when enough remain
        foreign = foreign_of(e, idx) if n else np.zeros(0, bool)
        own = m3c2_element[idx] == e
        d = distance[idx][own & ~foreign]
        d = d[np.isfinite(d)]
        if len(d) < min_points:
            d = distance[idx][own]
            d = d[np.isfinite(d)]
        stats = (float(d.mean()), float(d.std()), float(np.percentile(np.abs(d), 95)), float(np.abs(d).max())) \
            if len(d) else (np.nan,) * 4
        # the points of a member not built can still lie on its design faces where those are
        # in line with a neighbour's (a flat bar's underside with the flange beside it), or be a
        # neighbour's that overhangs into its design by a shift the neighbour's fit could not
        # measure (a beam moved 30 mm along its axis into the stub it should meet): points
        # another member explains as well show nothing of this one
        missing = n < min_points or coverage < min_coverage
        if not missing:
            missing = n - int(np.count_nonzero(foreign | overhang_of(e, idx))) < min_points
        if missing:
            out.append(MemberDeviation(e, el.guid, el.ifc_class, el.name, n, coverage, *stats, nan3, nan3,
                                       np.nan, np.nan, np.zeros(3), STATUS_MISSING))
            continue
        fit = fits.get(e)
        if fit is None or len(np.setxor1d(first_idx[e], idx)) > max(3, 0.01 * n):
            # the reassignment changed this member's points: the first fit saw points of another
            # member (and tilted to take them in); refit on its own
            fit = fit_of(e, idx)
        # out of tolerance: the M3C2 distances say so (bent members, moves across the faces),
        # or the fitted centroid moved beyond the tolerance (also a shift within the plane of
        # a flat bar, which M3C2 cannot see), or a vertex did by more than its uncertainty
        p95 = stats[2] if np.isfinite(stats[2]) else 0.0
        k_out, n_d = int(np.count_nonzero(np.abs(d) > tolerance)), len(d)
        if k_out < max(M3C2_MIN_OUT_POINTS, 0.05 * n_d + M3C2_FLAG_SIGMAS * np.sqrt(0.05 * 0.95 * n_d)):
            p95 = min(p95, tolerance)  # too few points beyond it to be evidence
        # A shift along a weak direction is not reported (not measured to the 2 mm the
        # report promises) but is still evidence: flagged when it exceeds the tolerance by three
        # of its standard errors (an edge face of a flat bar seen by a dozen points)
        weak_flag = np.abs(fit.weak_shift) > tolerance + 3 * fit.weak_se
        # a vertex moved beyond the tolerance counts when it does so by more than three standard
        # errors (a fit on a few dozen points, or about an axis the faces barely fix, tilts by noise)
        vert_out = vertex_significance(fit, el.vertices, el.centroid()) > tolerance
        flags = tuple(f for f, on in zip(FLAGS, (p95 > tolerance, float(np.linalg.norm(fit.displacement)) > tolerance,
                                                 vert_out, bool(np.any(weak_flag)), False)) if on)
        out.append(MemberDeviation(e, el.guid, el.ifc_class, el.name, n, coverage, *stats, fit.displacement,
                                   fit.rotation, fit.max_displacement, fit.rms, fit.weak,
                                   STATUS_OUT if flags else STATUS_OK, fit.weak_directions,
                                   np.sqrt(np.maximum(np.diag(fit.covariance), 0)), flagged_by=flags,
                                   weak_shift=float(np.abs(fit.weak_shift[weak_flag]).max()) if weak_flag.any() else 0.0))
    if (origin is not None or (stations is not None and stations_complete)) and min_see_through > 0:
        out = _with_see_through(out, scan, origin, element, design, sample, snrm, sgroups, outlines,
                                tolerance, near_gate, min_see_through, stations)
    return out, element


def _with_see_through(out: list, scan, origin, element, design, sample, snrm, sgroups, outlines: dict,
                      tolerance: float, gate: float, min_rays: int, stations=None) -> list:
    """The statuses with the free-space evidence of :mod:`pcrecon.deviation.visibility`.

    Rays (from each point's station, ``origin``; else from all the ``stations``, see
    :func:`pcrecon.deviation.visibility.see_through_stations`) stop at the design faces of the
    members found in the scan (an unbuilt member stops
    nothing); a member with ``min_rays`` or more rays through it that no member within
    tolerance could let pass is out of tolerance, whatever its fit says (a move within the
    plane of its visible faces, which no scan point on those faces shows).
    """
    from dataclasses import replace

    from pcrecon.deviation.visibility import see_through, see_through_stations

    present = {}
    for m in out:
        if m.status == STATUS_MISSING:
            continue
        e = m.index
        if e not in outlines:
            sidx = sgroups[e]
            outlines[e] = member_outline(design.elements[e].triangles(), sample.xyz[sidx], snrm[sidx])
        present[e] = outlines[e]
    if origin is not None:
        st = see_through(scan, origin, element, present, tolerance, gate)
    else:
        # all the stations but not the station of each point (a stations file without the
        # index): a point counts when no station sees it and every one crosses the same member
        # (estimated stations are not used: see member_deviations)
        st = see_through_stations(scan, stations, element, present, tolerance, gate)
    res = []
    for m in out:
        v = st.get(m.index)
        if v is not None and v.n_rays:
            flags = m.flagged_by + ("see_through",) if v.n_rays >= min_rays else m.flagged_by
            m = replace(m, status=STATUS_OUT if flags else m.status, see_through=v.n_rays, vacated=v.depth,
                        flagged_by=flags)
        res.append(m)
    return res

