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

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.params import Params, param

_BOOLS = ("openings", "refine_pose", "fill_columns", "level", "openings_seen_through")
_AUTO = ("grid_xy", "grid_yz", "grid_xz", "dp_xy", "dp_yz", "dp_xz", "plane_bin", "snap", "opening_grid",
         "spacing", "spacing_far")


@dataclass(frozen=True)
class ManhattanParams(Params):
    """The user's parameters of :func:`pcrecon.manhattan.reconstruct.reconstruct`.

    ``None`` means "automatic" (chosen from the measured spacing and noise by
    :func:`resolve`).  :data:`DEFAULTS` lists the same fields as ``name -> (default,
    description)``.
    """

    what = "reconstruction"

    pose_voxel: float = param(0.10, "virtual point size for the pose search, m (paper: 10 cm)")
    min_element: float = param(0.15, "smallest structural element to model, m (stair riser)")
    grid_xy: float | None = param(None, "XY image pixel, m (auto: from spacing and noise, < min_element/2)")
    grid_yz: float | None = param(None, "YZ image pixel, m (auto)")
    grid_xz: float | None = param(None, "XZ image pixel, m (auto)")
    dp_xy: float | None = param(None, "Douglas-Peucker threshold on XY, m (auto: between grid and min_element)")
    dp_yz: float | None = param(None, "Douglas-Peucker threshold on YZ, m (auto)")
    dp_xz: float | None = param(None, "Douglas-Peucker threshold on XZ, m (auto)")
    plan_band: float = param(0.35, "ceiling-level band (below the lowest ceiling) that masks the XY outline, m")
    plan_cell: float = param(0.10, "pixel of the ceiling-level XY mask, m (below the wall thickness)")
    merge_angle: float = param(45.0, "merge consecutive segment groups turning by <= this, degrees")
    density_frac: float = param(0.05, "pixel occupied if count >= this fraction of the median count")
    plane_bin: float | None = param(None, "bin of the plane-density histograms, m (auto: 2 noise, >= 5 mm)")
    min_wall_area: float = param(0.5, "smallest area of a plane that can bound the room, m^2")
    rel_wall_area: float = param(0.1, "bounding plane must cover this fraction of the largest one")
    snap: float | None = param(None, "line positions of different planes closer than this are one plane, m (auto)")
    wall_buffer: float = param(0.20, "buffer around wall faces for opening detection, m (paper: 20 cm)")
    opening_grid: float | None = param(None, "wall image pixel for opening detection, m (auto in the openings "
                                             "stage, paper: 2-2.5 cm)")
    openings: bool = param(True, "detect doors and windows")
    openings_seen_through: bool = param(True, "keep an opening without seen reveals when the stations' sight "
                                              "lines cross it and it is in their sight (see "
                                              "pcrecon.manhattan.openings.seen_through and in_sight)")
    fill_columns: bool = param(True, "side views: fill each column floor to ceiling (no overhangs)")
    refine_pose: bool = param(True, "refine the rotation on the original wall points")
    level: bool = param(True, "level a tilted scan (up from its floor and ceiling) before the pose search")
    noise: float | None = param(None, "range noise sigma, m (auto: measured)")
    spacing: float | None = param(None, "point spacing (median nearest-neighbour distance), m (auto: measured)")
    spacing_far: float | None = param(None, "spacing of the sparse parts (90th percentile), m (auto: measured)")
    seed: int = param(0, "seed of the sampling used for the measurements")

    def validate(self) -> None:
        for k, v in self.to_dict().items():
            if v is None:
                self._require(k in _AUTO or k == "noise", f"parameter '{k}' cannot be None (automatic)")
            elif k in _BOOLS:
                self._require(isinstance(v, (bool, np.bool_)), f"parameter '{k}' must be true or false, got {v!r}")
            elif k == "seed":
                self._require(isinstance(v, (int, np.integer)) and not isinstance(v, bool),
                              f"parameter 'seed' must be an integer, got {v!r}")
            else:
                _check_number(k, v)

    def overrides(self) -> dict:
        """The fields that differ from their defaults (what :func:`validate` returns for them)."""
        base = ManhattanParams()
        return {k: v for k, v in self.to_dict().items() if v is not None and v != getattr(base, k)}


def _check_number(k: str, val) -> float:
    try:
        x = float(val)
    except (TypeError, ValueError):
        raise InvalidParameter(f"parameter '{k}' must be a number, got {val!r}") from None
    if isinstance(val, bool) or not np.isfinite(x) or x < 0 or (x == 0 and k != "noise"):
        raise InvalidParameter(f"parameter '{k}' must be a positive number, got {val!r}")
    if k == "merge_angle" and not 0 < x < 90:
        raise InvalidParameter(f"merge_angle must be between 0 and 90 degrees, got {x}")
    if k in ("density_frac", "rel_wall_area") and x >= 1:
        raise InvalidParameter(f"{k} must be a fraction below 1, got {x}")
    return x


#: name -> (default, description).  ``None`` means "automatic".  (The fields of
#: :class:`ManhattanParams`.)
DEFAULTS: dict = {name: (default, doc) for name, default, doc in ManhattanParams.table()}


def validate(params) -> dict:
    """Check user overrides: known names, positive numbers.

    ``params``: a dict of overrides, a :class:`ManhattanParams` or None.

    Returns
    -------
    dict
        The overrides (unknown names raise, ``None`` values are dropped).
    """
    if isinstance(params, ManhattanParams):
        return params.overrides()
    if params is not None and not isinstance(params, dict):
        from collections.abc import Mapping

        if not isinstance(params, Mapping):
            raise InvalidParameter(f"reconstruction parameters must be a ManhattanParams or a dict, "
                                   f"got {type(params).__name__}")
    params = dict(params or {})
    out = {}
    for k, val in params.items():
        if k not in DEFAULTS:
            raise InvalidParameter(f"unknown reconstruction parameter '{k}'; known: {', '.join(sorted(DEFAULTS))}")
        if val is None:
            continue
        if k in _BOOLS:
            out[k] = bool(val)
            continue
        if k == "seed":
            try:
                out[k] = int(val)
            except (TypeError, ValueError):
                raise InvalidParameter(f"parameter 'seed' must be an integer, got {val!r}") from None
            continue
        out[k] = _check_number(k, val)
    ManhattanParams(**out)  # (every check of the table: the same as above, kept in one place)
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


@dataclass(frozen=True)
class Thresholds(Params):
    """Fixed thresholds of the reconstruction's stages, each with its reason.

    Not user parameters (they are not in :data:`DEFAULTS` nor in
    ``BuildingModel.parameters``): they follow from the method, not from the scan.
    Lengths in metres, angles in degrees, samples in points.
    """

    what = "reconstruction threshold"

    # -- measurements and samples (seeded, see pcrecon.manhattan.sampling)
    noise_floor: float = param(5e-4, "m: smallest noise sigma used; a noiseless (synthetic) scan still gets "
                                     "bands and tolerances of a few times it")
    sample_measure: int = param(120_000, "points: spacing and noise are medians over a few thousand "
                                         "neighbourhoods; more points change them by < 1 %")
    sample_extent: int = param(150_000, "points: the plane-density histograms of the extent and the pose "
                                        "refinement (millimetre bins need ~1e5 points)")
    sample_lines: int = param(400_000, "points: millimetre line positions need thousands of points per line, "
                                       "not all of a 10 M point scan")
    sample_pose: int = param(1_000_000, "points: the 10 cm virtual points of the hull stay occupied (with "
                                        "400 k, the hull of a 13 M point hallway turned 1.5 degrees)")
    sample_centroids: int = param(400_000, "points: the 5 cm voxel centroids of the histogram-sharpness start")
    sample_sharpness: int = param(40_000, "points: plan points scored by the histogram sharpness")
    sample_on_planes: int = param(200_000, "points: the share of points on the model's planes (a percentage)")
    # -- pose start
    centroid_voxel: float = param(0.05, "m: voxel of the centroids the sharpness is scored on; they even out "
                                        "the dense floor rings around a scanner")
    sharpness_bin: float = param(0.02, "m: histogram bin of the sharpness score (a wall's noise band)")
    hull_margin: float = param(0.3, "m: virtual points this far outside the robust extent still count for the "
                                    "hull (a wall's thickness; beyond it lies what was seen through openings)")
    hull_min_points: int = param(10, "virtual points inside the extent needed before the hull is trusted")
    hull_max_turn: float = param(2.0, "degrees: the hull's angle is trusted only this close to the histogram "
                                      "angle (the minimum-area rectangle of an unusual plan is not its walls)")
    hull_max_reach: float = param(0.3, "m: the hull's angle is trusted only when its turn from the histogram "
                                         "angle moves the farthest wall point by less than this: the hull is tilted "
                                         "by what it takes in within hull_margin outside the walls (reveals, rooms "
                                         "seen through doorways), and over a long room a turn the 2-degree test "
                                         "allows smears each wall far beyond the 5 cm band the refinement catches "
                                         "(1 degree over 25 m: 0.44 m), while the histogram's 0.1-degree angle is "
                                         "within 2.2 cm there (seed 2004's corridor: 1.03 degrees off)")
    hull_reach: float = param(0.025, "m: a turn moving the farthest wall point less than this (half the wide "
                                     "band) re-measures the known walls instead of searching again")
    # -- pose refinement on the wall points
    extent_margin_sigmas: float = param(4.0, "noise sigmas of the margin around the extent (with 2 grid cells "
                                             "and extent_margin_min: a wall's noisy points stay inside)")
    extent_margin_cells: float = param(2.0, "grid cells of the margin around the extent (a wall's traced "
                                            "pixels may lie a cell outside its fitted plane)")
    extent_margin_min: float = param(0.02, "m: smallest margin around the extent")
    wide_band: float = param(0.05, "m: band of the first refinement steps and of re-tracking a wall (a "
                                   "half-degree turn moves a 5 m wall by 4 cm)")
    tight_band_sigmas: float = param(3.0, "noise sigmas of the band of the last refinement steps")
    tight_band_min: float = param(0.01, "m: smallest tight band")
    refine_steps: int = param(12, "largest number of refinement steps (a poor hull 1.5 degrees off takes "
                                  "several undershooting wide steps)")
    refine_search: float = param(0.5, "degrees: a correction above this moves walls by more than the band: "
                                      "the extent is searched again")
    refine_retrack: float = param(0.05, "degrees: a correction above this (9 mm over 10 m) re-measures the "
                                        "known walls; below it, the wide band is left for the tight one")
    refine_stop: float = param(0.002, "degrees: the refinement stops below this correction (walls move "
                                      "< 0.4 mm over 10 m)")
    retrack_min_points: int = param(10, "points near a wall needed to re-measure its position (else it stays)")
    # -- outlines
    min_depth_share: float = param(0.99, "share of min_element a boundary step must reach to be kept (just "
                                         "below 1: a riser of exactly min_element survives rounding)")
    surface_depth: float = param(0.6, "m: a wall line on no surface of its own looks this far into the room "
                                       "for the wall's surface (the deepest reveal: an exterior wall's thickness, "
                                       "Duplex 0.42-0.49 m)")
    surface_ratio: float = param(4.0, "times the line's own points that plane must hold (a wall above a low "
                                      "cabinet has more points of its own than the cabinet's front)")
    plan_min_size: float = param(0.5, "m: the plan outline tightens the extent only when it keeps at least "
                                      "this in x and y (a collapsed outline does not shrink the room)")
    # -- primitives, solid and checks
    csg_overlap: float = param(1.0, "m: the CSG's extrusions go this far beyond the extent, so no face of one "
                                    "plane's solid is coplanar with another's extent by accident")
    on_plane_sigmas: float = param(4.0, "noise sigmas within which a point lies on a model plane")
    on_plane_min: float = param(0.02, "m: smallest on-plane tolerance")
    min_on_planes: float = param(0.25, "share of the points on the model's planes below which the scan is "
                                       "refused as not a Manhattan interior")

    def validate(self) -> None:
        self._positive(*self.names())
        for name in ("min_depth_share", "min_on_planes"):
            self._require(getattr(self, name) <= 1, f"{self.what} {name!r} is a share (<= 1), got {getattr(self, name)!r}")
        self._require(self.refine_stop < self.refine_retrack < self.refine_search,
                      "refinement thresholds must grow: refine_stop < refine_retrack < refine_search")


#: the thresholds the stages use
THRESHOLDS = Thresholds()
