"""Facade recognition in one RoI chunk: segments -> Hough primitives -> facade test -> labels.

One chunk is processed independently of every other (that is what makes the Dask run
identical to the serial one): it is translated to a local origin, normals are
estimated, region growing gives smooth segments, each segment goes through the plane
Hough transform and, when the plane does not explain it, the vertical-cylinder Hough
transform; a segment that neither explains is split by extracting the best primitive
and re-fitting the rest.  Coplanar (co-cylindrical) neighbouring primitives are merged,
then grown over the unsegmented points near their surface (edges, where normals blur).

Facade test (paper): a plane is a facade when its inclination ``phi`` (folded to
[0, pi/2]) is within ``vertical_eps`` of pi/2; a cylinder when its axis is within
``vertical_eps`` of z.  The paper lists chimneys, tree trunks and car sides as its false
positives and suggests "geometric filters based on expected facade dimensions"; they are
here: minimum height and width, cylinder radius range, and -- when footprints are
known -- a maximum distance to a footprint outline.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.params import Params
from pcrecon.facades.hough import CylinderFit, PlaneFit, hough_cylinder, hough_plane
from pcrecon.facades.merge import absorb, merge_into_cylinders, merge_primitives, vertical_pass
from pcrecon.facades.segment import estimate_normals, grow_regions

PLANE, CYLINDER = 1, 2
TYPE_NAMES = {0: "none", PLANE: "plane", CYLINDER: "cylinder"}


@dataclass(frozen=True)
class FacadeParams(Params):
    """Parameters of the per-chunk recognition (metres and radians).

    Attributes
    ----------
    k_normals, k_grow : neighbours for PCA normals and for region growing
    angle : max normal deviation between growing neighbours (rad)
    max_curvature : surface variation above which points neither seed nor join
    tol : inlier distance of the primitives (m); set it to ~3x the range noise
    max_link : neighbours farther than this (m) are never linked
    min_points : smallest primitive (points)
    vertical_eps : facade test tolerance (rad), pi/36 as in the paper
    min_height, min_width : facade size filters (m): car sides, garden walls, balcony
        parapets and chimneys are lower / narrower
    min_radius, max_radius : cylinder radii accepted as curved facades (m); trunks are thinner
    max_footprint_distance : facades farther than this (m) from a footprint outline are
        rejected (None: no check); footprints may be displaced by about 1 m
    absorb : grow primitives over unsegmented edge points on their surface
    vertical_pass : extract planes from left-over points with horizontal normals (sparse walls)
    relief_depth : planes parallel to a larger facade and offset by tol..relief_depth (m)
        are reliefs (windows, doors, shop fronts), not facades; None disables
    openings : find the windows and doors of every facade plane
        (:mod:`pcrecon.facades.openings`) and keep their points out of the facade class;
        reliefs are then decided by whether they lie in an opening (else they are wall at
        another depth) instead of by their offset alone
    seed : seeds the Hough subsampling

    Validated when made (:class:`pcrecon.params.Params`).
    """

    what = "facade"

    k_normals: int = 16
    k_grow: int = 12
    angle: float = float(np.radians(12.0))
    max_curvature: float = 0.06
    tol: float = 0.08
    max_link: float = 1.5
    min_points: int = 30
    vertical_eps: float = float(np.pi / 36)
    min_height: float = 2.5
    min_width: float = 1.5
    min_radius: float = 1.5
    max_radius: float = 60.0
    max_footprint_distance: float | None = 4.0
    absorb: bool = True
    vertical_pass: bool = True
    relief_depth: float | None = 1.2
    openings: bool = True
    seed: int = 0

    def validate(self) -> None:
        if not self.tol > 0:
            raise InvalidParameter(f"facade tolerance must be > 0 m, got {self.tol}")
        if not 0 < self.vertical_eps < np.pi / 4:
            raise InvalidParameter(f"vertical_eps must be in (0, pi/4) radians, got {self.vertical_eps}")
        if self.min_points < 3:
            raise InvalidParameter(f"min_points must be >= 3, got {self.min_points}")
        if self.k_normals < 3 or self.k_grow < 2:
            raise InvalidParameter("k_normals must be >= 3 and k_grow >= 2")
        if self.min_radius <= 0 or self.max_radius <= self.min_radius:
            raise InvalidParameter(
                f"need 0 < min_radius < max_radius, got {self.min_radius}, {self.max_radius}")


@dataclass(frozen=True)
class Primitive:
    """A fitted primitive of one chunk, in the chunk's local frame (``origin`` subtracted).

    ``params`` holds, for planes, ``theta, phi, rho, normal``; for cylinders ``r1, r2,
    radius, centre, axis, arc``.  ``reason`` says why a non-facade primitive was rejected.
    """

    id: int
    kind: str
    params: dict
    is_facade: bool
    n_points: int
    rms: float
    zmin: float
    zmax: float
    width: float
    reason: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["params"] = {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                       for k, v in self.params.items()}
        return d


@dataclass(frozen=True)
class ChunkResult:
    """Per-point labels and primitives of one chunk.

    Attributes
    ----------
    roi : int
    index : (m,) int64 -- rows of the full cloud this chunk holds
    origin : (3,) float64 -- the chunk's local origin (cloud-local metres)
    facade : (m,) bool
    primitive : (m,) int32 -- primitive id within the chunk, -1 none
    ptype : (m,) uint8 -- 0 none, 1 plane, 2 cylinder
    primitives : tuple of Primitive
    opening : (m,) bool -- points in a window or door of a facade plane
    """

    roi: int
    index: np.ndarray
    origin: np.ndarray
    facade: np.ndarray
    primitive: np.ndarray
    ptype: np.ndarray
    primitives: tuple = field(default_factory=tuple)
    opening: np.ndarray | None = None


def _plane_params(f: PlaneFit) -> dict:
    return {"theta": f.theta, "phi": f.phi, "rho": f.rho, "normal": f.normal.copy(),
            "inclination": f.inclination}


def _cyl_params(f: CylinderFit) -> dict:
    return {"r1": f.r1, "r2": f.r2, "radius": f.radius, "centre": f.centre.copy(),
            "axis": f.axis.copy(), "arc": f.arc, "tilt": f.tilt}


def _fit(P, N, idx, tol, prm: FacadeParams, seed):
    """Best primitive for the points ``idx``: (kind, fit, inlier mask over idx)."""
    fp = hough_plane(P[idx], N[idx], tol=tol, seed=seed)
    frac_p = fp.inliers.mean()
    best = ("plane", fp, fp.inliers, frac_p)
    if frac_p < 0.92 and len(idx) >= max(2 * prm.min_points, 40):
        try:
            fc = hough_cylinder(P[idx], N[idx], tol=tol, seed=seed)
        except (InvalidParameter, np.linalg.LinAlgError, ValueError):
            fc = None
        if fc is not None and prm.vertical_eps <= fc.tilt < 3 * prm.vertical_eps:
            # Nearly vertical: the paper's model is the vertical cylinder; keep it when it
            # explains the points about as well (sparse normals tilt the free axis).
            try:
                fz = hough_cylinder(P[idx], N[idx], tol=tol, axis=np.array([0, 0, 1.0]), seed=seed)
                if fz.inliers.mean() >= fc.inliers.mean() - 0.05:
                    fc = fz
            except (InvalidParameter, np.linalg.LinAlgError, ValueError):
                pass
        if fc is not None and prm.min_radius <= fc.radius <= prm.max_radius \
                and fc.arc >= np.radians(20) and abs(fc.r1 - fc.r2) <= 0.1 * fc.radius:
            frac_c = fc.inliers.mean()
            if frac_c > frac_p + 0.05:
                best = ("cylinder", fc, fc.inliers, frac_c)
    return best


def _extent(kind: str, fit, Q: np.ndarray) -> tuple[float, float, float]:
    """(zmin, zmax, horizontal width) of points Q (chunk frame) on the primitive."""
    zmin, zmax = float(Q[:, 2].min()), float(Q[:, 2].max())
    if kind == "plane":
        n = fit.normal
        h = np.cross(n, [0, 0, 1.0])
        if np.linalg.norm(h) < 1e-6:  # horizontal plane: its largest horizontal extent
            w = float(np.ptp(Q[:, :2], axis=0).max())
        else:
            h /= np.linalg.norm(h)
            u = Q @ h
            w = float(u.max() - u.min())
    else:
        w = float(fit.arc * fit.radius)
    return zmin, zmax, w


def recognize_chunk(xyz: np.ndarray, roi: int = 0, index: np.ndarray | None = None,
                    footprints: list | None = None, params: FacadeParams | None = None,
                    origin: np.ndarray | None = None) -> ChunkResult:
    """Recognize facades in one chunk.

    Parameters
    ----------
    xyz : (m, 3) float64, metres (cloud-local frame)
    roi : int
        RoI id, carried to the result.
    index : (m,) int64, optional
        Rows of the full cloud (default ``arange(m)``).
    footprints : list of shapely.Polygon, optional
        Footprints of the RoI in the same frame as ``xyz``; enable the proximity filter.
    params : FacadeParams
    origin : (3,) float64, optional
        Local origin; default the floor of the chunk's minimum corner.
    """
    prm = params or FacadeParams()
    prm.validate()
    xyz = np.asarray(xyz, dtype=np.float64)
    m = len(xyz)
    index = np.arange(m) if index is None else np.asarray(index, np.int64)
    origin = np.floor(xyz.min(axis=0)) if (origin is None and m) else (
        np.zeros(3) if origin is None else np.asarray(origin, float))
    facade = np.zeros(m, bool)
    prim = np.full(m, -1, np.int32)
    ptype = np.zeros(m, np.uint8)
    if m < max(prm.min_points, prm.k_normals):
        return ChunkResult(roi, index, origin, facade, prim, ptype, (), np.zeros(m, bool))
    from scipy.spatial import cKDTree

    P = xyz - origin  # the paper: each chunk is translated to the origin
    tree = cKDTree(P)
    nb = tree.query(P, k=min(max(prm.k_normals, prm.k_grow), m))  # one query for both stages
    nrm = estimate_normals(P, k=prm.k_normals, neighbors=nb)
    N = nrm.normals
    tol = float(prm.tol)
    seg = grow_regions(P, N, nrm.curvature, k=prm.k_grow, angle=prm.angle,
                       max_curvature=prm.max_curvature, dist=max(tol, nrm.spacing),
                       max_link=prm.max_link, min_points=prm.min_points, neighbors=nb)
    del nb
    fits = _region_fits(P, N, seg, tol, prm)
    if prm.vertical_pass:
        fits.extend(vertical_pass(P, N, fits, tree, tol, prm))
    fits = merge_primitives(fits, P, N, tol, prm)
    fits = merge_into_cylinders(fits, P, N, tol, prm)
    # Assign points: each point to the primitive it was fitted in.
    for pid, (kind, fit, members) in enumerate(fits):
        prim[members] = pid
    if prm.absorb and fits:
        absorb(fits, P, prim, tree, tol, prm)
    primitives = []
    order = np.argsort(prim, kind="stable")
    bounds = np.searchsorted(prim[order], np.arange(len(fits) + 1))
    for pid, (kind, fit, _) in enumerate(fits):
        members = order[bounds[pid]:bounds[pid + 1]]
        primitives.append(_judged(pid, kind, fit, P[members], prm, footprints, origin))
    opening = np.zeros(m, bool)
    if prm.openings:
        from pcrecon.facades.openings import FacadeOpeningParams, opening_filter

        op = FacadeOpeningParams()
        op = op.replace(behind=float(prm.relief_depth or op.behind))
        primitives, opening = opening_filter(primitives, fits, P, prim, nrm.spacing, tol,
                                             prm.vertical_eps, params=op)
    elif prm.relief_depth:
        primitives = _relief_filter(primitives, fits, P, prim, tol, prm)
    for p in primitives:
        members = prim == p.id
        if p.is_facade:
            facade[members] = True
        ptype[members] = PLANE if p.kind == "plane" else CYLINDER
    facade &= ~opening
    return ChunkResult(roi, index, origin, facade, prim, ptype, tuple(primitives), opening)


def _region_fits(P, N, seg, tol, prm) -> list:
    """(kind, fit, member indices) of the grown regions ``seg``: each region fitted, the rest of
    a fitted region queued again as a region of its own."""
    order = np.argsort(seg, kind="stable")
    starts = np.searchsorted(seg[order], np.arange(seg.max() + 2)) if seg.max() >= 0 else [0]
    queue = [order[starts[s]:starts[s + 1]] for s in range(int(seg.max()) + 1)]
    fits = []  # (kind, fit, member indices)
    qi = 0
    while qi < len(queue):
        idx = queue[qi]
        qi += 1
        if len(idx) < prm.min_points:
            continue
        kind, fit, inl, frac = _fit(P, N, idx, tol, prm, prm.seed + qi)
        members = idx[inl]
        if len(members) >= prm.min_points:
            fits.append((kind, fit, members))
        rest = idx[~inl]
        if len(rest) >= prm.min_points and len(queue) < 4 * (int(seg.max()) + 1) + 64 \
                and len(members) >= prm.min_points:
            queue.append(rest)
    return fits


def _judged(pid: int, kind: str, fit, Q: np.ndarray, prm: FacadeParams, footprints, origin) -> Primitive:
    """Primitive ``pid`` on its points ``Q``, a facade unless its reason says why not."""
    if len(Q) == 0:
        return Primitive(pid, kind, _plane_params(fit) if kind == "plane" else
                         _cyl_params(fit), False, 0, 0.0, 0.0, 0.0, 0.0, "empty")
    zmin, zmax, width = _extent(kind, fit, Q)
    d = fit.distance(Q)
    rms = float(np.sqrt(np.mean(d**2)))
    reason = ""
    if kind == "plane":
        if fit.inclination <= np.pi / 2 - prm.vertical_eps:
            reason = f"not vertical (phi {np.degrees(fit.inclination):.1f} deg)"
    else:
        if fit.tilt >= prm.vertical_eps:
            reason = f"axis tilted {np.degrees(fit.tilt):.1f} deg"
    # a cloud of a few repeated positions: hundreds of points on a handful of spots that
    # happen to lie near one plane are no surface (exact duplicates only: a real scan has none)
    distinct = len(np.unique(Q, axis=0)) if not reason else prm.min_points
    if distinct < prm.min_points:
        reason = f"{distinct} distinct positions < {prm.min_points}"
    if not reason and zmax - zmin < prm.min_height:
        reason = f"height {zmax - zmin:.2f} m < {prm.min_height} m"
    if not reason and width < prm.min_width:
        reason = f"width {width:.2f} m < {prm.min_width} m"
    if not reason and footprints and prm.max_footprint_distance is not None:
        dist = _footprint_distance(Q[:, :2] + origin[:2], footprints)
        if dist > prm.max_footprint_distance:
            reason = f"{dist:.1f} m from the nearest footprint outline"
    params = _plane_params(fit) if kind == "plane" else _cyl_params(fit)
    return Primitive(pid, kind, params, reason == "", len(Q), rms, zmin, zmax, width, reason)


def _relief_filter(primitives, fits, P, prim, tol, prm):
    """Reject planes that are reliefs of a larger parallel facade plane.

    The paper's facade is the structural wall plane: windows, doors and shop fronts set
    back (or forward) from it are not.  A vertical facade plane parallel (within 5 deg) to
    a facade plane with more points, offset from it by more than ``tol`` and less than
    ``relief_depth``, and overlapping it along the wall, is such a relief.
    """
    from dataclasses import replace

    cand = [p for p in primitives if p.is_facade and p.kind == "plane"]
    cand.sort(key=lambda p: -p.n_points)
    reject = {}
    span = {}
    for p in cand:
        n = np.asarray(p.params["normal"])
        h = np.cross(n, [0, 0, 1.0])
        h /= max(np.linalg.norm(h), 1e-12)
        u = P[prim == p.id] @ h
        span[p.id] = (h, u.min(), u.max())
    for i, big in enumerate(cand):
        if big.id in reject:
            continue
        nb = np.asarray(big.params["normal"])
        for small in cand[i + 1:]:
            if small.id in reject:
                continue
            ns = np.asarray(small.params["normal"])
            if abs(nb @ ns) < np.cos(np.radians(5)):
                continue
            q = P[prim == small.id]
            off = float(np.median(q @ nb) - big.params["rho"])
            if not tol < abs(off) < prm.relief_depth:
                continue
            h, lo, hi = span[big.id]
            u = q @ h
            if u.max() < lo - 0.5 or u.min() > hi + 0.5:
                continue
            reject[small.id] = f"relief {off:+.2f} m off facade plane {big.id} (window, door, recess)"
    return [replace(p, is_facade=False, reason=reject[p.id]) if p.id in reject else p
            for p in primitives]


def _footprint_distance(xy: np.ndarray, footprints: list) -> float:
    """Median distance (m) of points to the nearest footprint outline."""
    import shapely

    sample = xy[:: max(1, len(xy) // 200)]
    pts = shapely.points(sample)
    best = np.full(len(sample), np.inf)
    for fp in footprints:
        best = np.minimum(best, shapely.distance(pts, fp.exterior))
    return float(np.median(best))
