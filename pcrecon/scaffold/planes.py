"""Vertical planes and their grouping into facades (seed 002 §2.3.2-2.3.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class VerticalPlane:
    """A plane containing the vertical: points p with ``normal . p = d``.

    ``normal`` (3,) horizontal unit vector, ``d`` metres, ``inliers`` indices into the
    points it was fitted to.
    """

    normal: np.ndarray
    d: float
    inliers: np.ndarray


@dataclass(frozen=True, eq=False)
class Facade:
    """A building surface with the scaffold rows in front of it.

    Parameters
    ----------
    origin : (3,) float64
        A point of the building surface (z = lowest point of the facade).
    u, normal : (3,) float64
        Horizontal unit vector along the facade and outward unit normal.
    inner, outer : float or None
        Distances of the inner / outer scaffold row planes from the building surface.
    u_range, z_range : (2,) float64
        Extent of the facade along ``u`` (relative to ``origin``) and in z.
    """

    origin: np.ndarray
    u: np.ndarray
    normal: np.ndarray
    inner: float | None
    outer: float | None
    u_range: np.ndarray
    z_range: np.ndarray

    def local(self, xyz: np.ndarray) -> np.ndarray:
        """(n, 3) facade coordinates (u along, s out of the wall, z up) of (n, 3) points."""
        p = np.asarray(xyz, float) - self.origin
        return np.column_stack([p @ self.u, p @ self.normal, p[:, 2] + self.origin[2]])

    def world(self, usz: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`local`."""
        q = np.atleast_2d(usz)
        base = self.origin.copy()
        base[2] = 0.0
        return base + q[:, :1] * self.u + q[:, 1:2] * self.normal + q[:, 2:3] * np.array([0, 0, 1.0])

    def zone(self, usz: np.ndarray, margin: float = 0.35) -> np.ndarray:
        """Points of the facade and its scaffold: behind-wall recesses to the outer row."""
        far = (self.outer if self.outer is not None else self.inner or 0.0) + margin
        return ((usz[:, 1] > -margin) & (usz[:, 1] < far)
                & (usz[:, 0] > self.u_range[0] - 0.5) & (usz[:, 0] < self.u_range[1] + 0.5))


def _fit_vertical(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares vertical plane through points (2D line fit of their xy)."""
    c = xy.mean(axis=0)
    _, _, vt = np.linalg.svd(xy - c, full_matrices=False)
    n = np.array([vt[1, 0], vt[1, 1], 0.0])
    return n, float(n[:2] @ c)


def vertical_planes(
    xyz: np.ndarray,
    threshold: float = 0.05,
    min_inliers: int = 400,
    max_planes: int = 24,
    iterations: int = 400,
    seed: int = 0,
) -> list[VerticalPlane]:
    """Sequential RANSAC for planes constrained to contain the vertical.

    Two points define a candidate (its normal is horizontal and perpendicular to
    their horizontal offset), so the constraint halves the sample size and every
    candidate is vertical.  After each detection the inliers are removed.

    Parameters
    ----------
    xyz : (m, 3) float64
        Voxel centres of the main body.
    threshold : float
        Inlier distance, metres.
    min_inliers : int
        Stop when the best candidate has fewer inliers.
    """
    rng = np.random.default_rng(seed)
    xy = np.asarray(xyz, float)[:, :2]
    remaining = np.arange(len(xy))
    planes: list[VerticalPlane] = []
    while len(planes) < max_planes and len(remaining) >= min_inliers:
        pts = xy[remaining]
        i = rng.integers(0, len(pts), iterations)
        j = rng.integers(0, len(pts), iterations)
        d = pts[j] - pts[i]
        L = np.linalg.norm(d, axis=1)
        ok = L > 0.3
        if not ok.any():
            break
        n = np.column_stack([-d[ok, 1], d[ok, 0]]) / L[ok, None]
        off = np.einsum("ij,ij->i", n, pts[i[ok]])
        # count inliers of every candidate in blocks (bounded memory)
        best, best_count = -1, 0
        for s in range(0, len(n), 64):
            res = np.abs(pts @ n[s:s + 64].T - off[s:s + 64])
            cnt = (res < threshold).sum(axis=0)
            k = int(np.argmax(cnt))
            if cnt[k] > best_count:
                best, best_count = s + k, int(cnt[k])
        if best_count < min_inliers:
            break
        nb, ob = n[best], off[best]
        for _ in range(2):  # refine on the inliers (least squares, still vertical)
            inl = np.abs(pts @ nb - ob) < threshold
            n3, ob = _fit_vertical(pts[inl])
            nb = n3[:2]
        inl = np.abs(pts @ nb - ob) < threshold
        if inl.sum() < min_inliers:
            break
        planes.append(VerticalPlane(np.array([nb[0], nb[1], 0.0]), float(ob), remaining[inl]))
        remaining = remaining[~inl]
    return planes


def standards_in(pts: np.ndarray, cell: float = 0.1, min_height: float = 1.5,
                 min_cover: float = 0.6, min_run: float = 2.0, max_gap: float = 0.2) -> int:
    """Number of standard-like vertical lines among the points of a row plane.

    A scaffold row is held by standards: narrow vertical columns covering most of
    the row's height.  Window frames, sills and balconies in front of a wall make
    planes too, but no column of theirs spans the whole height.  Columns are
    ``cell`` wide along the plane; a column counts when its occupied ``cell``-high
    cells cover ``min_cover`` of the plane's height (at least ``min_height``), or
    when they hold one unbroken run (gaps up to ``max_gap``: a ledger's shadow, a
    missed return) of at least ``min_run`` that reaches the top of the plane: a lift's
    height of standard seen from the row's top down, the lower lifts hidden by a parked
    vehicle or a hoarding (independent scaffold seed 12 had its outer standards seen
    over their top 2.6 m only, 55 % of the row's height).  A window or door frame in
    front of a wall is 1.3-2.4 m high and stops below the plane's top (the NUIST street
    facade's shop doors make no row).
    """
    if len(pts) < 20:
        return 0
    xy = pts[:, :2] - pts[:, :2].mean(axis=0)
    _, _, vt = np.linalg.svd(xy, full_matrices=False)
    u = xy @ vt[0]
    z = pts[:, 2]
    z0, z1 = np.quantile(z, [0.01, 0.99])
    if z1 - z0 < min_height:
        return 0
    iu = np.floor((u - u.min()) / cell).astype(np.int64)
    iz = np.floor((np.clip(z, z0, z1) - z0) / cell).astype(np.int64)
    nz = int(iz.max()) + 1
    occ = np.zeros((int(iu.max()) + 1, nz), bool)
    occ[iu, iz] = True
    good = occ.mean(axis=1) >= min_cover
    run, top = _top_run(occ, int(round(max_gap / cell)))
    good |= (run * cell >= min_run) & (top >= nz - 1 - int(round(max_gap / cell)))
    # a standard may straddle two columns: count runs of good columns
    return int(np.sum(good & ~np.concatenate([[False], good[:-1]])))


def _top_run(occ: np.ndarray, gap: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``occ`` (columns x height cells): the length (cells) and the top cell of
    the highest run of occupied cells, gaps of up to ``gap`` empty cells bridged (top -1
    for an empty column)."""
    run = np.zeros(len(occ), np.int64)
    top = np.full(len(occ), -1, np.int64)
    for i, col in enumerate(occ):
        z = np.flatnonzero(col)
        if len(z) == 0:
            continue
        brk = np.flatnonzero(np.diff(z) > gap + 1)
        start = z[brk[-1] + 1] if len(brk) else z[0]
        run[i], top[i] = int(z[-1] - start + 1), int(z[-1])
    return run, top


def group_facades(
    xyz: np.ndarray,
    planes: list[VerticalPlane],
    max_angle: float = np.radians(10.0),
    inner_range: tuple = (0.15, 0.85),
    outer_range: tuple = (0.85, 1.9),
) -> list[Facade]:
    """Group parallel planes by distance into building surface, inner and outer row.

    Planes are grouped by the direction of their normals and then by their
    offsets: a group spans at most ``outer_range[1]`` metres.  The heaviest plane
    left (the continuous wall, not a sparse row of tubes) is the building surface;
    its outside is the side holding more points 0.25-1.9 m away (a scan sees only
    window recesses behind a wall); the rows are the heaviest planes at distances
    within ``inner_range`` and ``outer_range`` on that side that hold at least two
    standards (:func:`standards_in`).
    A group without any row still becomes a facade (plain wall, no scaffold).
    """
    xyz = np.asarray(xyz, float)
    order = sorted(range(len(planes)), key=lambda k: -len(planes[k].inliers))
    used: set[int] = set()
    facades: list[Facade] = []
    cos_max = np.cos(max_angle)
    for k in order:
        if k in used:
            continue
        ref = planes[k].normal
        members = []
        for j in order:
            if j in used:
                continue
            c = float(planes[j].normal @ ref)
            if abs(c) < cos_max:
                continue
            sgn = 1.0 if c > 0 else -1.0
            # offset of plane j measured along ref, at the centroid of its inliers
            off = float(xyz[planes[j].inliers, :2].mean(axis=0) @ ref[:2])
            members.append((j, off, sgn))
        off0 = float(xyz[planes[k].inliers, :2].mean(axis=0) @ ref[:2])
        members = [(j, off - off0, sgn) for j, off, sgn in members
                   if abs(off - off0) <= outer_range[1]]
        # plane k (the heaviest left) is the building surface.  Its outside is the side
        # holding more of the scan between 0.25 and 1.9 m from it (scaffold, ground in
        # front); behind a wall a scan only sees window recesses, closer than that
        kp = xyz[planes[k].inliers]
        ku = kp[:, :2] @ np.array([-ref[1], ref[0]])
        near = xyz[:, :2] @ np.array([-ref[1], ref[0]])
        near = (near > ku.min()) & (near < ku.max())
        sd = xyz[near, :2] @ ref[:2] - off0
        side = 1.0 if ((sd > 0.25) & (sd < outer_range[1])).sum() >= \
            ((sd < -0.25) & (sd > -outer_range[1])).sum() else -1.0
        w_off = off0 * side
        members = [(j, off0 + off, sgn) for j, off, sgn in members]
        normal = side * ref  # outward: from the wall towards the rows
        rows = {"inner": None, "outer": None}
        weights = {"inner": 0, "outer": 0}
        group = []
        for j, off, _ in members:
            dist = off * side - w_off
            if abs(dist) < 0.12 or (dist < 0 and dist > -0.5):
                group.append(j)  # same surface (or recess) as the wall
                continue
            for name, rng_ in (("inner", inner_range), ("outer", outer_range)):
                if rng_[0] <= dist < rng_[1]:
                    group.append(j)
                    if len(planes[j].inliers) > weights[name] and standards_in(xyz[planes[j].inliers]) >= 2:
                        rows[name], weights[name] = dist, len(planes[j].inliers)
        used.update(group)
        used.add(k)
        n3 = normal
        u = np.array([-n3[1], n3[0], 0.0])
        grp_pts = xyz[np.concatenate([planes[j].inliers for j in group])]
        origin = np.array([*(n3[:2] * (w_off)), grp_pts[:, 2].min()])
        # origin on the wall plane at the u of the first point
        uu = grp_pts @ u
        z = grp_pts[:, 2]
        facades.append(Facade(
            origin=origin,
            u=u,
            normal=n3,
            inner=rows["inner"],
            outer=rows["outer"],
            u_range=np.array([np.percentile(uu, 0.5), np.percentile(uu, 99.5)]) - origin @ u,
            z_range=np.array([z.min(), z.max()]),
        ))
    return facades
