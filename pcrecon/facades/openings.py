"""Openings (windows, doors) of a facade plane: points that lie in them are not facade.

The paper's facade is the wall plane; on real street scans the windows and doors make up
a third to a half of the points near it, and a plane test with a tolerance of a few
centimetres takes glass flush with the wall, frames and shallow recesses as wall.  What
tells an opening apart, on scans nobody here made (NUIST street facades), is its relation
to the wall *plane* rather than any single point:

* the wall face itself lies on a plane within the range noise (a few millimetres);
* glass returns little or lies behind it, recesses lie 5-40 cm behind it, and what is
  seen through the glass lies farther behind;
* frames and mullions are thin (a few centimetres to ~20 cm), flush or protruding;
* an opening is a rectangular-ish region of the plane bordered by wall on several sides.

So the plane is re-fitted tightly on its inliers and oriented to the viewer (the
stations, else the side with fewer returns near it), the points near it are binned in
a 2D grid in the plane (horizontal ``u``, vertical ``w``); cells where points *behind*
the plane (or on a parallel relief plane) outnumber those on it are opening evidence
(what stands in front -- frames, sills, the ground at the wall's foot -- is neither); a
morphological closing joins them across frames and mullions, and every connected region
that is large enough, not mostly wall inside its rectangle and bordered by wall on at
least two sides is an opening; every point whose cell lies in one is labelled opening,
and so is what lies farther behind it (a room seen through the glass).

A parallel plane set back or forward (a relief) whose points lie mostly *outside* every
opening is a wall part at another depth (a set-back storey, a band, a pilaster) and is
merged into the facade; one mostly inside is part of the opening
(:func:`opening_filter`, the recognizer's stage).

Limits: a set-back wall part bordered by wall on two sides is taken as an opening (NUIST
building 1 has one, 986 wall points); returns (walls perpendicular to the facade at its
edges) are not part of this analysis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.params import Params, param

#: Parameters of the opening analysis, with the reason for each value.
@dataclass(frozen=True)
class FacadeOpeningParams(Params):
    """Parameters of the facade openings (metres, fractions); validated when made."""

    what = "facade opening"

    band_sigmas: float = param(3.0, "on-plane band: this many sigma of the wall's own residuals (at least "
                                    "band_min, at most the recognizer's tolerance)")
    band_min: float = param(0.01, "m, narrowest on-plane band (sub-cm planes are rarer than scanner noise)")
    behind: float = param(1.2, "m, depth behind the plane that can hold opening evidence: recesses and glass "
                               "5-40 cm, interiors seen through the glass up to ~1 m behind")
    front: float = param(0.3, "m, in front of the plane (frames protrude a few cm; further points belong to "
                              "other objects)")
    see_through: float = param(8.0, "m, rooms seen through the glass: points this far behind an opening are in it")
    front_part: float = param(0.5, "m, a parallel plane at most this far in front of the wall is a wall part "
                                   "(pilaster, cornice, band); balconies and parapets stand farther out")
    cell_spacings: float = param(1.5, "grid cell in point spacings (every cell of a sampled surface holds a "
                                      "point)")
    cell_min: float = param(0.03, "m, smallest grid cell")
    close_radius: float = param(0.12, "m, frames and mullions up to ~2 x this wide are closed over")
    min_side: float = param(0.35, "m, smallest opening side (a 0.4 x 0.5 m window; narrower regions are "
                                  "seams, joints, drain pipes)")
    min_area: float = param(0.2, "m^2, smallest opening area")
    max_solid: float = param(0.5, "share of wall cells inside a region's bounding rectangle above which it is "
                                  "no opening (a window under a roof's slope or a gable triangle has up to half)")
    rect_solid: float = param(0.12, "up to this share of wall in the rectangle (frames, mullions, the "
                                    "closing's misses) the whole rectangle is the opening")
    min_sides: int = param(2, "of its four sides, this many must be walled (a door on the ground, under an "
                              "awning's shadow, still has wall left and right; a set-back band at the "
                              "facade's edge has one)")
    side_width: float = param(0.3, "m, strip along a side in which it is tested for wall")
    side_seen: float = param(0.2, "a side is walled when points were seen on this share of its strip's cells ...")
    side_wall: float = param(0.5, "... and this share of those are wall")
    margin: float = param(0.5, "m, the grid reaches this far beyond the wall's points (wall strips just "
                               "outside it still border the openings)")

    def validate(self) -> None:
        self._positive("band_sigmas", "band_min", "behind", "front", "see_through", "front_part", "cell_spacings",
                       "cell_min", "close_radius", "min_side", "min_area", "side_width", "margin")
        for name in ("max_solid", "rect_solid", "side_seen", "side_wall"):
            v = getattr(self, name)
            self._require(0 <= v <= 1, f"facade opening parameter {name!r} must be in [0, 1], got {v!r}")
        self._require(self.min_sides in (0, 1, 2, 3, 4),
                      f"facade opening parameter 'min_sides' must be 0..4, got {self.min_sides!r}")


#: the defaults as a dict
OPENING_PARAMS: dict = FacadeOpeningParams().to_dict()


@dataclass(frozen=True)
class Opening:
    """One opening of a facade plane, in the plane's 2D frame.

    Attributes
    ----------
    u0, u1, w0, w1 : float
        Bounding rectangle (m) along the plane's horizontal axis ``u`` and vertical-ish
        axis ``w`` (see :class:`PlaneFrame`).
    area : float
        Area (m^2) of the region (not of its rectangle).
    depth : float
        Median signed offset (m) of its off-plane points (positive behind, away from the
        side the wall is seen from).
    n_points : int
        Points labelled opening.
    """

    u0: float
    u1: float
    w0: float
    w1: float
    area: float
    depth: float
    n_points: int


@dataclass(frozen=True)
class PlaneFrame:
    """A tightly re-fitted wall plane: ``d = (p - origin) @ normal`` is the signed offset.

    ``normal`` points to the side the wall is seen from (front); ``u`` horizontal in the
    plane, ``w = normal x u`` (up for a vertical plane); ``band`` the on-plane half-width (m).
    """

    origin: np.ndarray
    normal: np.ndarray
    u: np.ndarray
    w: np.ndarray
    band: float


def refit_plane(P: np.ndarray, members: np.ndarray, normal: np.ndarray, tol: float,
                params: FacadeOpeningParams | dict | None = None) -> PlaneFrame | None:
    """Least-squares plane of a primitive's members within ``tol``, with its noise band.

    Parameters
    ----------
    P : (n, 3) float64 chunk points
    members : (m,) int64 rows of P on the primitive
    normal : (3,) float64 the primitive's normal
    tol : float the recognizer's inlier distance (m)
    """
    params = FacadeOpeningParams.coerce(params)
    Q = P[members]
    if len(Q) < 10:
        return None
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    c = np.median(Q, axis=0)
    for _ in range(3):  # a few trimmed refits: members carry frames and glass within tol
        d = (Q - c) @ n
        mad = 1.4826 * np.median(np.abs(d - np.median(d)))
        band = float(np.clip(params.band_sigmas * mad, params.band_min, tol))
        keep = np.abs(d - np.median(d)) <= band
        if keep.sum() < 10:
            return None
        c = Q[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(Q[keep] - c, full_matrices=False)
        n = vt[2] if vt[2] @ n >= 0 else -vt[2]
    h = np.cross([0.0, 0.0, 1.0], n)
    if np.linalg.norm(h) < 1e-6:
        return None  # horizontal: no facade
    h /= np.linalg.norm(h)
    w = np.cross(n, h)
    return PlaneFrame(c, n, h, w, band)


def orient_frame(frame: PlaneFrame, P: np.ndarray, members: np.ndarray,
                 stations: np.ndarray | None = None) -> PlaneFrame:
    """Flip the frame so ``normal`` points to the viewer (stations, else the emptier side)."""
    if stations is not None and len(stations):
        s = np.sign(np.median((np.asarray(stations) - frame.origin) @ frame.normal))
    else:
        # Off-plane returns within the depth window: glass, recesses and interiors are
        # behind; in front are only frames, sills and passing clutter.
        R = P - frame.origin
        u, w, d = R @ frame.u, R @ frame.w, R @ frame.normal
        um, wm = u[members], w[members]
        d = d[(u >= um.min()) & (u <= um.max()) & (w >= wm.min()) & (w <= wm.max())]
        lo = frame.band
        s = -1.0 if ((d > lo) & (d < 0.6)).sum() > ((d < -lo) & (d > -0.6)).sum() else 1.0
    if s >= 0:
        return frame
    return PlaneFrame(frame.origin, -frame.normal, -frame.u, frame.w, frame.band)


def find_openings(P: np.ndarray, members: np.ndarray, frame: PlaneFrame, spacing: float,
                  forced_off: np.ndarray | None = None, forced_on: np.ndarray | None = None,
                  params: FacadeOpeningParams | dict | None = None) -> tuple[np.ndarray, list[Opening]]:
    """Points of the chunk that lie in an opening of the (oriented) facade plane ``frame``.

    Parameters
    ----------
    P : (n, 3) float64 chunk points (metres)
    members : (m,) int64 rows of P on the facade primitive (they set the analysed extent)
    frame : PlaneFrame, oriented (:func:`orient_frame`)
    spacing : float median point spacing (m)
    forced_off : (n,) bool or None
        Points that count as off the plane whatever their distance (points of parallel
        planes set back by less than the band's width would otherwise blur into it).
    forced_on : (n,) bool or None
        Points that count as on the plane (those of coplanar pieces of the same wall, which
        may sit a band's width off it: a step between two scans' registrations).

    Returns
    -------
    mask : (n,) bool, points in an opening (and behind one, seen through it, up to
        ``see_through`` metres)
    openings : list of Opening
    """
    params = FacadeOpeningParams.coerce(params)
    from scipy import ndimage

    mask = np.zeros(len(P), bool)
    R = P - frame.origin
    u, w, d = R @ frame.u, R @ frame.w, R @ frame.normal
    # the grid reaches a little beyond the primitive: wall strips just outside it
    # (returns, other planes at the same depth) still border the openings
    mg = params.margin
    u0, u1 = u[members].min() - mg, u[members].max() + mg
    w0, w1 = w[members].min() - mg, w[members].max() + mg
    idx = np.flatnonzero((u >= u0) & (u <= u1) & (w >= w0) & (w <= w1)
                         & (d >= -params.behind) & (d <= params.front))
    g = max(params.cell_spacings * spacing, params.cell_min)
    nu, nw = int((u1 - u0) / g) + 1, int((w1 - w0) / g) + 1
    if nu < 3 or nw < 3 or nu * nw > 25_000_000:
        return mask, []
    iu = np.clip(((u[idx] - u0) / g).astype(np.int64), 0, nu - 1)
    iw = np.clip(((w[idx] - w0) / g).astype(np.int64), 0, nw - 1)
    on = np.abs(d[idx]) <= frame.band
    if forced_on is not None:
        on |= forced_on[idx]
    if forced_off is not None:
        on &= ~forced_off[idx]
    # off evidence is what lies behind the plane; what stands in front (frames, sills,
    # the ground at the wall's foot, passers-by) is neither wall nor opening
    off = ~on & (d[idx] < -frame.band)
    if forced_off is not None:
        off |= forced_off[idx]
    cell = iu * nw + iw
    n_on = np.bincount(cell[on], minlength=nu * nw).reshape(nu, nw)
    n_off = np.bincount(cell[off], minlength=nu * nw).reshape(nu, nw)
    wall = n_on > n_off
    r = max(1, int(round(params.close_radius / g)))
    st = np.ones((2 * r + 1, 2 * r + 1), bool)
    # padded so that the closing does not erode regions at the grid's border
    closed = ndimage.binary_closing(np.pad(n_off > n_on, r, mode="edge"), st)[r:-r, r:-r]
    lab, k = ndimage.label(ndimage.binary_fill_holes(closed))
    seen = (n_on + n_off) > 0
    k_side = max(2, int(round(params.side_width / g)))
    openings = []
    cells = np.zeros_like(lab)  # opening number of every cell, 0 none
    for c, sl in enumerate(ndimage.find_objects(lab), start=1):
        region = lab[sl] == c
        area = region.sum() * g * g
        su, sw = (sl[0].stop - sl[0].start) * g, (sl[1].stop - sl[1].start) * g
        # wall inside the bounding rectangle: glass without returns leaves empty cells,
        # which say nothing; wall cells say the region is not a rectangle of opening
        solid = (wall[sl] & ~region).mean()
        if area < params.min_area or min(su, sw) < params.min_side \
                or solid > params.max_solid:
            continue
        if _walled_sides(wall, seen, sl, k_side, params) < params.min_sides:
            continue
        # a rectangle takes its whole box (the frames around its glass too); any other
        # shape (a window under a roof's slope) only its own cells
        take = region | ~wall[sl]
        if solid <= params.rect_solid:
            near = ndimage.binary_dilation(region, st)
            take |= near
        cells[sl][take & (cells[sl] == 0)] = c
        inside = cells[iu, iw] == c
        dd = d[idx][inside & off]
        openings.append(Opening(float(u0 + sl[0].start * g), float(u0 + sl[0].stop * g),
                                float(w0 + sl[1].start * g), float(w0 + sl[1].stop * g),
                                float(area), float(-np.median(dd)) if len(dd) else 0.0,
                                int(inside.sum())))
    mask[idx] = cells[iu, iw] > 0
    # what lies farther behind in an opening's cells was seen through it (an interior)
    far = np.flatnonzero((u >= u0) & (u <= u1) & (w >= w0) & (w <= w1)
                         & (d < -params.behind) & (d >= -params.see_through))
    fu = np.clip(((u[far] - u0) / g).astype(np.int64), 0, nu - 1)
    fw = np.clip(((w[far] - w0) / g).astype(np.int64), 0, nw - 1)
    mask[far] = cells[fu, fw] > 0
    return mask, openings


def _walled_sides(wall: np.ndarray, seen: np.ndarray, sl: tuple, k: int, params: FacadeOpeningParams) -> int:
    """Sides of the box ``sl`` bordered by wall.

    The strip of ``k`` cells just outside each side is looked at; cells without points say
    nothing (glass without returns, gaps), so a side is walled when points were seen on a
    fair part of the strip (``side_seen``) and most of those cells are wall (``side_wall``).
    Cells beyond the grid are unseen.
    """
    a0, a1 = sl[0].start, sl[0].stop
    b0, b1 = sl[1].start, sl[1].stop
    sides = ((slice(max(a0 - k, 0), a0), slice(b0, b1)), (slice(a1, a1 + k), slice(b0, b1)),
             (slice(a0, a1), slice(max(b0 - k, 0), b0)), (slice(a0, a1), slice(b1, b1 + k)))
    n = 0
    for s, length in zip(sides, (b1 - b0, b1 - b0, a1 - a0, a1 - a0)):
        sn, wl = seen[s], wall[s]
        full = k * length
        if sn.sum() >= params.side_seen * full and wl.sum() >= params.side_wall * sn.sum():
            n += 1
    return n


def _uw(P: np.ndarray, frame: PlaneFrame) -> np.ndarray:
    R = P - frame.origin
    return np.column_stack([R @ frame.u, R @ frame.w])


def _related_planes(P, mb, frame, planes, fits, members, done, params):
    """Pieces of the same wall plane and parallel reliefs of the facade plane ``frame``.

    Coplanar pieces (offset within the band) that touch the wall's extent (+ 0.5 m) are
    the same wall split by the recognizer, taken first and repeatedly, so that the wall's
    extent grows over them; reliefs (offset beyond the band, within the depth window)
    with half their points in that extent come next.  Returns (list of member arrays of
    the pieces, relief ids, {relief id: median offset}, piece ids); adds the pieces to
    ``done``.
    """
    cos5 = np.cos(np.radians(5.0))
    cand = {}
    for p in planes:
        if p.id in done or abs(fits[p.id][1].normal @ frame.normal) < cos5:
            continue
        off = float(np.median((P[members[p.id]] - frame.origin) @ frame.normal))
        if -params.see_through <= off <= params.front_part:
            cand[p.id] = off
    uw = _uw(P[mb], frame)
    lo, hi = uw.min(axis=0) - 0.5, uw.max(axis=0) + 0.5
    same, same_ids, grown = [], [], True
    while grown:
        grown = False
        for pid, off in list(cand.items()):
            if abs(off) > frame.band:
                continue
            q = _uw(P[members[pid]], frame)
            if np.all((q >= lo) & (q <= hi), axis=1).any():
                same.append(members[pid])
                same_ids.append(pid)
                done.add(pid)
                del cand[pid]
                lo = np.minimum(lo, q.min(axis=0) - 0.5)
                hi = np.maximum(hi, q.max(axis=0) + 0.5)
                grown = True
    parts, offs = [], {}
    for pid, off in cand.items():
        if abs(off) <= frame.band:
            continue
        q = _uw(P[members[pid]], frame)
        if np.all((q >= lo) & (q <= hi), axis=1).mean() >= 0.5:
            parts.append(pid)
            offs[pid] = off
    return same, parts, offs, same_ids


def opening_filter(primitives: list, fits: list, P: np.ndarray, prim: np.ndarray, spacing: float,
                   tol: float, vertical_eps: float, stations: np.ndarray | None = None,
                   params: FacadeOpeningParams | dict | None = None) -> tuple[list, np.ndarray]:
    """Openings of every facade plane of a chunk, and the wall parts at other depths.

    For each facade plane, largest first: re-fit it tightly, orient it to the viewer,
    collect the parallel vertical planes that overlap it within the depth window
    (reliefs: glass, recessed doors, set-back bands), find the openings with those
    planes' points counted off the wall, then decide each relief by where its points
    lie: mostly inside an opening, it is part of the opening (not facade); else it is
    wall at another depth (facade, whatever its own size), and its points join the
    facade plane.

    Parameters
    ----------
    primitives : list of :class:`pcrecon.facades.recognize.Primitive`
    fits : list of (kind, fit, members) -- the fitted primitives, same order
    P : (n, 3) float64 chunk points
    prim : (n,) int32 primitive of each point; the points of wall parts at another depth
        are moved to the facade plane they belong to (in place)
    spacing, tol, vertical_eps : point spacing (m), inlier distance (m), facade test (rad)
    stations : (k, 3) float64 or None, scanner positions in the chunk frame

    Returns
    -------
    primitives : list, with ``is_facade`` / ``reason`` updated
    mask : (n,) bool, points in an opening of some facade
    """
    params = FacadeOpeningParams.coerce(params)
    from dataclasses import replace

    mask = np.zeros(len(P), bool)
    order = np.argsort(prim, kind="stable")
    bounds = np.searchsorted(prim[order], np.arange(len(fits) + 1))
    members = [order[bounds[i]:bounds[i + 1]] for i in range(len(fits))]
    planes = [p for p in primitives if p.kind == "plane" and p.n_points
              and fits[p.id][1].inclination > np.pi / 2 - vertical_eps]
    out = {p.id: p for p in primitives}
    done = set()
    for big in sorted((p for p in planes if p.is_facade), key=lambda p: (-p.n_points, p.id)):
        if big.id in done:
            continue
        done.add(big.id)
        mb = members[big.id]
        frame = refit_plane(P, mb, fits[big.id][1].normal, tol, params)
        if frame is None:
            continue
        frame = orient_frame(frame, P, mb, stations)
        same, parts, offs, same_ids = _related_planes(P, mb, frame, planes, fits, members, done, params)
        forced = np.zeros(len(P), bool)
        for pid in parts:
            forced[members[pid]] = True
        on = np.zeros(len(P), bool)
        for sm in same:
            on[sm] = True
        m, _ = find_openings(P, np.concatenate([mb] + same), frame, spacing, forced, on, params)
        mask |= m
        for pid in same_ids:
            # A piece of the same wall plane (within its noise band, touching its extent)
            # that the size filters rejected on its own -- a pier between two openings, a
            # strip under a sill -- is that wall: its points join the facade plane (those
            # in an opening are still kept out by the mask).
            if not out[pid].is_facade and out[pid].reason.startswith(("height", "width")):
                prim[members[pid]] = big.id
                out[pid] = replace(out[pid], n_points=0,
                                   reason=f"piece of facade plane {big.id} (in its noise band), merged into it")
                out[big.id] = replace(out[big.id], n_points=out[big.id].n_points + len(members[pid]))
        for pid in parts:
            done.add(pid)
            frac = m[members[pid]].mean()
            if frac >= 0.5:
                out[pid] = replace(out[pid], is_facade=False,
                                   reason=f"in (or seen through) an opening of facade plane {big.id} "
                                          f"({offs[pid]:+.2f} m off it)")
            elif offs[pid] >= -params.behind:
                # wall at another depth: its points join the facade they are part of
                prim[members[pid]] = big.id
                out[pid] = replace(out[pid], is_facade=False, n_points=0,
                                   reason=f"wall part of facade plane {big.id} "
                                          f"({offs[pid]:+.2f} m off it), merged into it")
                out[big.id] = replace(out[big.id], n_points=out[big.id].n_points + len(members[pid]))
    return [out[p.id] for p in primitives], mask
