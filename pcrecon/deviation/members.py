"""Per-member answers: which member, how far, which way.

Seed 003 stops at a coloured cloud; site QA needs per-member numbers.  For every
design element we collect the scan points assigned to it (nearest design
surface within ``max_dist``), its coverage (share of its design samples with a
scan point nearby), the statistics of the M3C2 distances of those points, and a
rigid fit of the points onto the member's own design surfaces
(:func:`pcrecon.deviation.member_fit.fit_member`: Gauss-Newton, 6 degrees of freedom
about the member centroid, Tukey weights, shrinking correspondence distances, from a
grid search of the translation, :mod:`pcrecon.deviation.member_search`).  The fit is point-to-plane inside a design face and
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

Stages of :func:`member_deviations`, each a function of the frozen :class:`MemberScene`: the
first fits on the nearest-design assignment (:func:`_fit_of`), the reassignment to the fitted
surfaces (:func:`_reassign`), the clutter left out (:func:`_drop_clutter`), the members left too
few points fitted again on the points no fit explains (:func:`_second_look`), M3C2 on the final
assignment (:func:`_final_distances`), then each member's answer (:func:`_member_answer`,
:func:`_flags`) and the scanner-ray evidence (:func:`_with_see_through`).
The scene, its per-member queries and the fits are :mod:`pcrecon.deviation.member_scene`; the
reassignment, clutter and final M3C2 stages :mod:`pcrecon.deviation.member_assign`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pcrecon.deviation.member_assign import (_drop_clutter, _final_distances, _reassign, _second_look, fitted_coverage,
                                             took_points)
# the fit of one member (MemberFit, fit_member, member_outline were defined here: importable still)
from pcrecon.deviation.member_fit import MemberFit, fit_member, vertex_significance  # noqa: F401
from pcrecon.deviation.member_outline import member_outline  # noqa: F401
from pcrecon.deviation.member_sides import side_check
from pcrecon.deviation.member_scene import (MemberScene, _fit_of, _foreign_of, _member_distance, _nearer_another,
                                            _outline_of, _overhang_of)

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


@dataclass(frozen=True)
class MemberDeviation:
    """Everything reported for one design element (distances in metres).

    ``displacement`` (3,) and ``rotation`` (3,) are the rigid fit (see :class:`MemberFit`);
    ``weak_directions`` (w, 3) the translation directions the scan does not constrain (the
    displacement is zero along them); ``displacement_se`` (3,) the standard error of the
    displacement per design axis, metres; ``mean``/``std``/``p95``/``max`` the M3C2 statistics;
    ``flagged_by`` what put it out of tolerance (any of ``FLAGS``); ``weak_shift`` metres, the
    largest shift along a weak direction that flagged it (not in ``displacement``), else 0;
    ``side_ambiguity`` (k, 3) metres, shifts that explain the points as well as ``displacement``
    (its points read on a plate's other face, stations estimated; neither reading is the design
    pose): the displacement is ``displacement`` or ``displacement`` plus one of them
    (:mod:`pcrecon.deviation.member_sides`).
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
    side_ambiguity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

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
            # the points fit as well with the displacement plus each of these (a plate thickness
            # across a face seen from one side, stations estimated): known only up to them
            "side_ambiguity": [[round(float(v), 4) for v in w] for w in self.side_ambiguity],
            "status": self.status,
        }


def assign(scan: np.ndarray, design_tree, design_element: np.ndarray, max_dist: float = 0.08) -> np.ndarray:
    """Element index of each scan point (nearest design sample within ``max_dist``), -1 otherwise."""
    d, i = design_tree.query(scan, distance_upper_bound=max_dist)
    ok = np.isfinite(d)
    el = np.full(len(scan), -1, np.int64)
    el[ok] = design_element[i[ok]]
    return el


def _groups(labels: np.ndarray, n: int) -> list[np.ndarray]:
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], np.arange(n + 1))
    return [order[starts[e]:starts[e + 1]] for e in range(n)]


def _m3c2_stats(sc: MemberScene, e, idx, distance, m3c2_element, foreign, min_points):
    """(mean, std, p95 |d|, max |d|) of member ``e``'s M3C2 distances, the distances used (k,) and their rows in ``idx``.

    M3C2 distances measured against another member's face are not this member's.  Points another
    member's design face explains as well (a channel's web against the angle bolted to it, in
    line with the angle's leg) measure that member, not this one: they are left out of the
    statistics (and of the M3C2 flag) when enough remain.
    """
    own = m3c2_element[idx] == e
    use = own & ~foreign & np.isfinite(distance[idx])
    if np.count_nonzero(use) < min_points:
        use = own & np.isfinite(distance[idx])
    d = distance[idx][use]
    stats = (float(d.mean()), float(d.std()), float(np.percentile(np.abs(d), 95)), float(np.abs(d).max())) \
        if len(d) else (np.nan,) * 4
    return stats, d, np.flatnonzero(use)


def _flags(fit: MemberFit, el, stats, d, off_fit, tolerance):
    """What puts a member out of tolerance (a tuple of :data:`FLAGS`) and the weak shift that flags it.

    The M3C2 distances (bent members, moves across the faces), the fitted centroid displacement
    (also a shift within the plane of a flat bar, which M3C2 cannot see), a vertex moved by more
    than its uncertainty, or a shift along a weak direction beyond three standard errors.
    ``off_fit`` (len(d),): the points the member's rigid fit leaves off its fitted surface.
    """
    p95 = stats[2] if np.isfinite(stats[2]) else 0.0
    # the M3C2 flag is the evidence of what a rigid fit cannot show (a bend): its points beyond
    # the tolerance count where the fit leaves them off the member's fitted surface.  Where the
    # fit puts a point on it, the distance is the fit's own displacement (flagged as such) or a
    # point measured against the wrong face: one on a face in contact with another member has no
    # design sample of its own and is measured against the nearest other face (a channel's web
    # strip, uncovered by the angle moved off it, 10-14 mm "out" with its fit at 0.1 mm)
    k_out, n_d = int(np.count_nonzero((np.abs(d) > tolerance) & off_fit)), len(d)
    if k_out < max(M3C2_MIN_OUT_POINTS, 0.05 * n_d + M3C2_FLAG_SIGMAS * np.sqrt(0.05 * 0.95 * n_d)):
        p95 = min(p95, tolerance)  # too few points beyond it to be evidence
    # A shift along a weak direction is not reported (not measured to the 2 mm the report
    # promises) but is still evidence: flagged when it exceeds the tolerance by three of its
    # standard errors (an edge face of a flat bar seen by a dozen points)
    weak_flag = np.abs(fit.weak_shift) > tolerance + 3 * fit.weak_se
    # a vertex moved beyond the tolerance counts when it does so by more than three standard
    # errors (a fit on a few dozen points, or about an axis the faces barely fix, tilts by noise)
    vert_out = vertex_significance(fit, el.vertices, el.centroid()) > tolerance
    flags = tuple(f for f, on in zip(FLAGS, (p95 > tolerance, float(np.linalg.norm(fit.displacement)) > tolerance,
                                             vert_out, bool(np.any(weak_flag)), False)) if on)
    return flags, float(np.abs(fit.weak_shift[weak_flag]).max()) if weak_flag.any() else 0.0


def _shifted(fit: MemberFit, shift: np.ndarray, vertices: np.ndarray, centroid: np.ndarray) -> MemberFit:
    """``fit`` moved by ``shift`` (metres, the other side of a plate won): the displacement and the
    largest vertex displacement both follow, so the report's columns agree with each other."""
    from scipy.spatial.transform import Rotation

    disp = fit.displacement + shift
    if not len(vertices):
        return replace(fit, displacement=disp, max_displacement=float(np.linalg.norm(disp)))
    Rb = Rotation.from_rotvec(fit.rotation).as_matrix()
    moved = (vertices - centroid) @ Rb.T + centroid + disp - vertices
    return replace(fit, displacement=disp, max_displacement=float(np.linalg.norm(moved, axis=1).max()))


def _member_answer(sc: MemberScene, e, idx, element, fits, first_idx, distance, m3c2_element, tolerance,
                   min_points, min_coverage, coverage_radius) -> MemberDeviation:
    """Statistics and status of member ``e`` on its final points ``idx``."""
    el, sidx, n = sc.design.elements[e], sc.sgroups[e], len(idx)
    foreign = _foreign_of(sc, e, idx) if n else np.zeros(0, bool)
    stats, d, rows = _m3c2_stats(sc, e, idx, distance, m3c2_element, foreign, min_points)
    fit = fits.get(e) if n >= min_points and len(sidx) else None
    if n >= min_points and len(sidx) and (fit is None or took_points(first_idx[e], idx)):
        # the reassignment took points from this member: the first fit saw points of another
        # member (and tilted to take them in); refit on its own.  Points only added were given
        # to it because its first fit explains them (within the gate of its fitted surface):
        # a refit on them adds nothing it measures and can lose what the first fit had (a
        # channel's 15 mm rise refitted on its web strip; an H beam's poorly constrained axis
        # refitted on 4 points of a neighbour, 5 mm elsewhere)
        fit = _fit_of(sc, element, e, idx)
    # its faces' coverage where the fit puts its points (see fitted_coverage)
    coverage = fitted_coverage(sc, e, idx, fit, coverage_radius) if n and len(sidx) else 0.0
    # the points of a member not built can still lie on its design faces where those are
    # in line with a neighbour's (a flat bar's underside with the flange beside it), or be a
    # neighbour's that overhangs into its design by a shift the neighbour's fit could not
    # measure (a beam moved 30 mm along its axis into the stub it should meet): points
    # another member explains as well show nothing of this one
    missing = n < min_points or coverage < min_coverage
    if not missing:
        missing = n - int(np.count_nonzero(foreign | _overhang_of(sc, fits, e, idx))) < min_points
    nan3 = np.full(3, np.nan)
    if missing:
        return MemberDeviation(e, el.guid, el.ifc_class, el.name, n, coverage, *stats, nan3, nan3,
                               np.nan, np.nan, np.zeros(3), STATUS_MISSING)
    # the points its fit leaves off its surface that another member's fitted surface lies nearer
    # are that member's (given to this one by a first fit the reassignment has since undone: a
    # nominal angle's first fit on the web strip of the channel moved off it; 41 of the 60
    # channel points it kept, 8 mm off the channel's fit and 11 mm off the angle's refit)
    dist = _member_distance(sc, e, fit, sc.scan[idx[rows]], idx[rows])
    off_fit = ~(dist <= sc.near_gate)
    far = np.flatnonzero(off_fit & (np.abs(d) > tolerance))
    if sc.stations_estimated and len(far):
        # an estimated station can stand on the wrong side of a face (an inside scanner 0.4 m
        # under a beam, estimated 0.5 m higher, above its underside): the facing test then
        # measures the underside's points on the flange's inner face, a flange thickness "out"
        # (staal 500: two nominal HEB220 beams, p95 15-18 mm, fitted to 0.1 mm).  A point on
        # either face of the fitted member is what the rigid fit explains, not a bend
        free = replace(sc, origin=None, stations=None)
        on_any = _member_distance(free, e, fit, sc.scan[idx[rows][far]], idx[rows][far]) <= sc.near_gate
        off_fit[far[on_any]] = False
        far = far[~on_any]
    off_fit[far[_nearer_another(sc, fits, e, idx[rows][far], dist[far])]] = False
    # the fit against the same fit a plate thickness across each face seen from one side
    side = side_check(sc, e, idx, fit, fits, element)
    if np.any(side.shift):
        fit = _shifted(fit, side.shift, el.vertices, el.centroid())
    flags, weak_shift = _flags(fit, el, stats, d, off_fit, tolerance)
    return MemberDeviation(e, el.guid, el.ifc_class, el.name, n, coverage, *stats, fit.displacement,
                           fit.rotation, fit.max_displacement, fit.rms, fit.weak,
                           STATUS_OUT if flags else STATUS_OK, fit.weak_directions,
                           np.sqrt(np.maximum(np.diag(fit.covariance), 0)), flagged_by=flags, weak_shift=weak_shift,
                           side_ambiguity=side.ambiguous)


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
        samples within ``coverage_radius`` of a point (its points taken where its fit puts them:
        a member moved by more than the radius is still covered), is "not scanned" (a member left
        with too few is first fitted again on the points no fitted surface explains,
        :func:`pcrecon.deviation.member_assign._second_look`) (15 points: a short flat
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

    n_el = len(design.elements)
    if surface_index is None:
        _, surface_index = cKDTree(sample.xyz).query(scan)
    si = np.minimum(surface_index, len(sample.xyz) - 1)
    outline = sample if outline is None else outline
    sc = MemberScene(scan, sample, outline, design, _groups(sample.element, n_el), _groups(outline.element, n_el),
                     sample.normals.astype(np.float64), outline.normals.astype(np.float64),
                     sample.normals[si].astype(np.float64), cKDTree(scan), origin, stations,
                     np.random.default_rng(seed), reach, 1.2 * sample.spacing if offset is None else offset,
                     near_gate, view_radius, max_fit_points, stations_estimated=not stations_complete)
    m3c2_element = sample.element[si]
    # pass 1: fit on the nearest-design assignment
    fits, first_idx = {}, {}
    for e, idx in enumerate(_groups(np.where(element < 0, n_el, element), n_el + 1)[:n_el]):
        if len(idx) >= min_points and len(sc.sgroups[e]):
            fits[e] = _fit_of(sc, element, e, idx)
            first_idx[e] = idx
    element, dbest = _reassign(sc, element, fits)
    element = _drop_clutter(sc, element, dbest, fits)
    element, fits, first_idx = _second_look(sc, element, dbest, fits, first_idx, min_points, min_coverage,
                                            coverage_radius)
    groups = _groups(np.where(element < 0, n_el, element), n_el + 1)[:n_el]
    if callable(distance):
        distance, m3c2_element = _final_distances(sc, groups, np.where(element >= 0, si, len(sample.xyz)), distance)
    # pass 2: statistics and status on the final assignment
    out = [_member_answer(sc, e, groups[e], element, fits, first_idx, distance, m3c2_element, tolerance, min_points,
                          min_coverage, coverage_radius) for e in range(n_el)]
    if (origin is not None or (stations is not None and stations_complete)) and min_see_through > 0:
        out = _with_see_through(out, sc, element, tolerance, min_see_through)
    return out, element


def _with_see_through(out: list, sc: MemberScene, element, tolerance: float, min_rays: int) -> list:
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

    present = {m.index: _outline_of(sc, m.index) for m in out if m.status != STATUS_MISSING}
    if sc.origin is not None:
        st = see_through(sc.scan, sc.origin, element, present, tolerance, sc.near_gate)
    else:
        # all the stations but not the station of each point (a stations file without the
        # index): a point counts when no station sees it and every one crosses the same member
        # (estimated stations are not used: see member_deviations)
        st = see_through_stations(sc.scan, sc.stations, element, present, tolerance, sc.near_gate)
    res = []
    for m in out:
        v = st.get(m.index)
        if v is not None and v.n_rays:
            flags = m.flagged_by + ("see_through",) if v.n_rays >= min_rays else m.flagged_by
            m = replace(m, status=STATUS_OUT if flags else m.status, see_through=v.n_rays, vacated=v.depth,
                        flagged_by=flags)
        res.append(m)
    return res

