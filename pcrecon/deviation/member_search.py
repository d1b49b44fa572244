"""The start of a member's fit: where its scan points sit, a plate thickness or more away.

A member moved by more than half a plate thickness puts the scan points of one face of a flange
nearer the flange's other face, where a Gauss-Newton fit from the design pose settles (the two
faces are parallel, ~10 mm apart).  :func:`initial_translation` searches the translation on a
grid over the directions the member's faces constrain, jointly, with a robust point-to-plane
cost of all its points, refines each local minimum and keeps the best.  Design frame, metres.
"""

from __future__ import annotations

import numpy as np

from pcrecon.deviation.extract import nearest_surface
from pcrecon.geometry.fitting import tukey_weights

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


def initial_translation(x, centroid, tree, design_pts, design_nrm, reach: float = MEMBER_SEARCH_REACH_M,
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
