"""Parameters of the Manhattan reconstruction, chosen from the data.

The paper tuned grid sizes and Douglas-Peucker thresholds per site and plane by
hand (Table 4) and names adaptive parameters as future work.  Here every
parameter defaults to ``None`` = automatic, derived from two measured
quantities of the scan:

* ``spacing``: median nearest-neighbour distance (:func:`pcrecon.preprocess.estimate_spacing`),
  and ``spacing_far``, its 90th percentile (the far, sparse parts of the scan),
* ``noise``: median residual of local planes (square root of the smallest
  eigenvalue of the covariance of each sampled point's neighbourhood),

and from one prior, ``min_element`` (the smallest structural element to keep,
15 cm: a stair riser).  The rules follow the paper's guidance: grid < half the
smallest element, Douglas-Peucker threshold between the grid and the smallest
element.  Any value can be overridden; the chosen values are recorded in
``BuildingModel.parameters``.
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter

#: name -> (default, description).  ``None`` means "automatic".
DEFAULTS: dict = {
    "pose_voxel": (0.10, "virtual point size for the pose search, m (paper: 10 cm)"),
    "min_element": (0.15, "smallest structural element to model, m (stair riser)"),
    "grid_xy": (None, "XY image pixel, m (auto: from spacing and noise, < min_element/2)"),
    "grid_yz": (None, "YZ image pixel, m (auto)"),
    "grid_xz": (None, "XZ image pixel, m (auto)"),
    "dp_xy": (None, "Douglas-Peucker threshold on XY, m (auto: between grid and min_element)"),
    "dp_yz": (None, "Douglas-Peucker threshold on YZ, m (auto)"),
    "dp_xz": (None, "Douglas-Peucker threshold on XZ, m (auto)"),
    "plan_band": (0.35, "ceiling-level band (below the lowest ceiling) that masks the XY outline, m"),
    "plan_cell": (0.10, "pixel of the ceiling-level XY mask, m (below the wall thickness)"),
    "merge_angle": (45.0, "merge consecutive segment groups turning by <= this, degrees"),
    "density_frac": (0.05, "pixel occupied if count >= this fraction of the median count"),
    "plane_bin": (None, "bin of the plane-density histograms, m (auto: 2 noise, >= 5 mm)"),
    "min_wall_area": (0.5, "smallest area of a plane that can bound the room, m^2"),
    "rel_wall_area": (0.1, "bounding plane must cover this fraction of the largest one"),
    "snap": (None, "line positions of different planes closer than this are one plane, m (auto)"),
    "wall_buffer": (0.20, "buffer around wall faces for opening detection, m (paper: 20 cm)"),
    "opening_grid": (None, "wall image pixel for opening detection, m (auto in the openings stage, paper: 2-2.5 cm)"),
    "openings": (True, "detect doors and windows"),
    "openings_seen_through": (False, "keep an opening without seen reveals when the stations' sight lines cross "
                                     "it (see pcrecon.manhattan.openings.seen_through; off: spurious ones on "
                                     "held-out scenes)"),
    "fill_columns": (True, "side views: fill each column floor to ceiling (no overhangs)"),
    "refine_pose": (True, "refine the rotation on the original wall points"),
    "level": (True, "level a tilted scan (up from its floor and ceiling) before the pose search"),
    "noise": (None, "range noise sigma, m (auto: measured)"),
    "spacing": (None, "point spacing (median nearest-neighbour distance), m (auto: measured)"),
    "spacing_far": (None, "spacing of the sparse parts (90th percentile), m (auto: measured)"),
    "seed": (0, "seed of the sampling used for the measurements"),
}


def validate(params: dict | None) -> dict:
    """Check user overrides: known names, positive numbers.

    Returns
    -------
    dict
        The overrides (unknown names raise, ``None`` values are dropped).
    """
    params = dict(params or {})
    out = {}
    for k, val in params.items():
        if k not in DEFAULTS:
            raise InvalidParameter(f"unknown reconstruction parameter '{k}'; known: {', '.join(sorted(DEFAULTS))}")
        if val is None:
            continue
        if k in ("openings", "refine_pose", "fill_columns", "level", "openings_seen_through"):
            out[k] = bool(val)
            continue
        if k == "seed":
            out[k] = int(val)
            continue
        try:
            x = float(val)
        except (TypeError, ValueError):
            raise InvalidParameter(f"parameter '{k}' must be a number, got {val!r}") from None
        if not np.isfinite(x) or x < 0 or (x == 0 and k != "noise"):
            raise InvalidParameter(f"parameter '{k}' must be a positive number, got {val!r}")
        if k == "merge_angle" and not 0 < x < 90:
            raise InvalidParameter(f"merge_angle must be between 0 and 90 degrees, got {x}")
        if k in ("density_frac", "rel_wall_area") and x >= 1:
            raise InvalidParameter(f"{k} must be a fraction below 1, got {x}")
        out[k] = x
    return out


def local_stats(xyz: np.ndarray, k: int = 16, sample: int = 3000, seed: int = 0,
                tree=None, normals: bool = False) -> tuple:
    """Noise and sparse-region spacing of a sample of points.

    With ``normals``, also ``(q, normal, curvature)`` of the sampled points: (m, 3)
    positions, (m, 3) unit PCA normals (z >= 0) and (m,) surface variation, from
    the same neighbourhoods (the levelling's surface classes,
    :mod:`pcrecon.manhattan.levelling`).

    Returns
    -------
    noise : float, metres
        Median local-plane residual: the square root of the smallest covariance
        eigenvalue of each sampled point's ``k`` neighbours; the median over the
        sample is dominated by the planar walls, floor and ceiling, and so
        measures the range noise there.
    spacing_p90 : float, metres
        90th percentile of the nearest-neighbour distance: the spacing of the
        sparse far parts of a terrestrial scan (the median describes the dense
        parts near the stations only).
    """
    from pcrecon.geometry.neighbourhoods import knn, knn_tree, neighbourhood_pca

    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) <= k:
        return 0.0, 0.0
    rng = np.random.default_rng(seed)
    q = xyz if len(xyz) <= sample else xyz[rng.choice(len(xyz), sample, replace=False)]
    tree = knn_tree(xyz) if tree is None else tree  # (a tree of xyz may be passed in)
    dist, idx = knn(tree, q, k)
    nn = dist[:, 1]
    nn = nn[nn > 0]
    if normals:
        evals, evecs = neighbourhood_pca(xyz, idx)
    else:
        evals = neighbourhood_pca(xyz, idx, vectors=False)
    ev = evals[:, 0]
    # k neighbours underestimate the variance by (k-3)/k (3 fitted parameters).
    noise = float(np.sqrt(max(np.median(ev), 0.0) * k / max(k - 3, 1)))
    far = float(np.percentile(nn, 90)) if nn.size else 0.0
    if not normals:
        return noise, far
    nrm = evecs[:, :, 0] * np.where(evecs[:, 2:3, 0] < 0, -1.0, 1.0)
    tot = evals.sum(axis=1)
    curv = np.where(tot > 0, evals[:, 0] / np.maximum(tot, 1e-30), 1.0)
    return noise, far, (q, nrm, curv)


def estimate_noise(xyz: np.ndarray, k: int = 16, sample: int = 3000, seed: int = 0) -> float:
    """Median local-plane residual (metres) of a sample of points (see :func:`local_stats`)."""
    return local_stats(xyz, k, sample, seed)[0]


def resolve(overrides: dict, spacing: float, noise: float, spacing_far: float | None = None) -> dict:
    """Full parameter set: overrides where given, automatic values elsewhere.

    Parameters
    ----------
    overrides : dict (from :func:`validate`)
    spacing, noise : float, metres (measured)
    spacing_far : float, metres, optional
        Spacing in the sparse parts of the scan (90th percentile of the
        nearest-neighbour distance); the image grids follow it, so the far end
        of a hallway still gives a closed silhouette.  Default: ``spacing``.

    Returns
    -------
    dict name -> value (every name of :data:`DEFAULTS`).
    """
    p = {k: v[0] for k, v in DEFAULTS.items()}
    p.update(overrides)
    s = float(p["spacing"] if p["spacing"] is not None else spacing)
    sigma = float(p["noise"] if p["noise"] is not None else noise)
    p["spacing"], p["noise"] = s, sigma
    me = float(p["min_element"])
    # A grid cell must hold a few points of a surface seen edge-on or face-on
    # (>= 2 spacings) and be wider than the noise band (3 sigma); it must stay
    # below a third of the smallest element so its outline survives.
    far = float(p["spacing_far"] if p.get("spacing_far") is not None else
                (spacing_far if spacing_far is not None else s))
    p["spacing_far"] = far
    auto_grid = float(np.clip(max(2.0 * s, 1.5 * far, 3.0 * sigma, 0.01), 0.005, me / 3.0))
    for pl in ("xy", "yz", "xz"):
        g = p[f"grid_{pl}"]
        if g is None:
            g = auto_grid
        p[f"grid_{pl}"] = float(g)
        if p[f"dp_{pl}"] is None:
            # Between the grid (noise of the traced pixels) and the smallest
            # element (so a riser is not smoothed away).
            p[f"dp_{pl}"] = float(min(max(3.0 * g, 0.03), 0.5 * me))
    if p["plane_bin"] is None:
        p["plane_bin"] = float(max(2.0 * sigma, 0.005))
    if p["snap"] is None:
        p["snap"] = float(min(max(2.0 * max(p["grid_xy"], p["grid_yz"], p["grid_xz"]), 6 * sigma, 0.02),
                              0.5 * me))
    return p
