"""Stage 3 of the Manhattan reconstruction: the boundary lines of the three
projections XY, YZ, XZ (:func:`outline_stage` -> :class:`Outlines`).

Per plane: count image, occupancy (XY masked at ceiling level so open doors'
reveals do not notch it), boundary, Douglas-Peucker, group merging, Manhattan
lines refined on the original points, occluded corners and shallow excursions
resolved (:mod:`pcrecon.manhattan.boundary`); lines whose face no point supports
(and no occluder hides) dropped and the outline rebuilt from the arrangement of
the supported lines (:func:`pcrecon.manhattan.stages.support_pass`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.errors import ReconstructionError
from pcrecon.manhattan import boundary as bnd
from pcrecon.manhattan import stages
from pcrecon.manhattan.measure import MIN_POINTS, Measured
from pcrecon.manhattan.orient import Pose
from pcrecon.manhattan.params import THRESHOLDS as T
from pcrecon.manhattan.pose import to_pose, to_pose_columns
from pcrecon.manhattan.projection import PLANES, occupancy, plan_occupancy, project_many
from pcrecon.manhattan.sampling import in_box, sample
from pcrecon.progress import report

@dataclass(frozen=True, eq=False)
class Outlines:
    """The boundary lines of each projection and the extent the plan outline tightened."""

    cols: tuple  #: the scan in the pose frame as contiguous float32 x, y, z columns
    lo: np.ndarray  #: (3,) the extent, x and y tightened to the plan outline
    hi: np.ndarray
    lines: dict  #: plane name -> list of boundary Line
    data: dict  #: plane name -> (occupancy image, origin, grid, traced boundary)
    notes: tuple  #: what the reader of the model must know (plain silhouette, dropped lines)


def _line_sample(m: Measured, pose: Pose) -> np.ndarray:
    # the seeded sample the line fits use, inside the extent (pose frame)
    xyz, seed, angle, pivot = m.xyz, m.seed, pose.angle, pose.pivot
    n_all = len(xyz)
    box_lo, box_hi = pose.lo - pose.margin, pose.hi + pose.margin
    n_in = int(np.count_nonzero(in_box(to_pose(sample(xyz, T.sample_extent, seed), angle, pivot),
                                       box_lo, box_hi)))
    if n_in * n_all < MIN_POINTS * min(n_all, T.sample_extent):
        raise ReconstructionError(f"only about {n_in * n_all // min(n_all, T.sample_extent)} points lie "
                                  "inside the room's extent; nothing to reconstruct")
    # Millimetre line positions need thousands of points per line, not all
    # of them: a seeded sample bounds the cost on 10 M point scans.
    L = to_pose(sample(xyz, T.sample_lines, seed), angle, pivot)
    # (np.compress: a row selection ~2x faster than boolean indexing of (n, 3) rows)
    return np.compress(in_box(L, box_lo, box_hi), L, axis=0)


def _request_images(images: dict, cols: tuple, names, lo: np.ndarray, hi: np.ndarray, p: dict,
                    margin: float, planes: dict) -> None:
    # count images of the named planes (and XY's ceiling-level one) in one pass over the columns
    rq, keys = [], []
    for name in names:
        g = p[f"grid_{name.lower()}"]
        rq.append(dict(plane=name, grid=g, lo=lo - margin, hi=hi + margin))
        keys.append(name)
        if name == "XY" and planes.get("ceilings"):
            rq.append(dict(plane=name, grid=g, lo=lo - margin, hi=hi + margin,
                           zmin=min(planes["ceilings"]) - p["plan_band"]))
            keys.append("XY_high")
    images.update(zip(keys, project_many(cols, rq)))


def _occupancy(name: str, images: dict, p: dict, planes: dict) -> tuple[np.ndarray, list]:
    # occupancy image of one plane, and the notes it gives
    g = p[f"grid_{name.lower()}"]
    counts, _ = images[name]
    close_max = max(1, int(p["min_element"] / g) | 1)
    if name == "XY" and planes.get("ceilings"):
        # Plan outline masked by the ceiling-level image: open doors'
        # reveals do not notch it (see projection.plan_occupancy).
        counts_high, _ = images["XY_high"]
        img, used_high = plan_occupancy(counts, counts_high, p["density_frac"],
                                        max(1, int(round(p["plan_cell"] / g))), close_max=close_max)
        return img, [] if used_high else ["XY outline: ceiling-level image too sparse, plain silhouette used"]
    # Side views: rows are z, so each column is one floor-to-ceiling
    # interval of a room without overhangs.
    return occupancy(counts, p["density_frac"], close_max=close_max, fill_columns=bool(p["fill_columns"])), []


def _plane_lines(name, img, images, L, lo, hi, m: Measured, pose: Pose):
    # boundary lines of one plane, the unsupported ones dropped: (image, boundary, lines, n dropped)
    p, sigma = m.p, m.sigma
    g = p[f"grid_{name.lower()}"]
    counts, origin = images[name]
    pts2 = L[:, list(PLANES[name])]  # the plane's two coordinates, then the missing one (bnd.fit_lines)
    try:
        boundary, lines = bnd.model_boundary(img, origin, g, pts2, p[f"dp_{name.lower()}"],
                                             sigma, p["snap"], min_depth=p["min_element"] * T.min_depth_share,
                                             max_turn=np.deg2rad(p["merge_angle"]),
                                             surface=stages.surface_search(name))
        # (the plan's cells are judged on the plain silhouette: the ceiling-level
        # mask that keeps open doors' reveals out of the outline also cuts the
        # room's far ends where the ceiling is sparse, and the reveals lie beyond
        # the outermost supported wall anyway)
        full = stages.seen(counts, g) if name == "XY" and pose.planes.get("ceilings") else None
        return stages.support_pass(name, img, origin, g, boundary, lines, L, lo, hi,
                                   sigma, p, pts2, pose.planes.get("open_sides", ()), full,
                                   pose.stations_pose())
    except ReconstructionError as exc:
        raise ReconstructionError(f"{name} plane: {exc}") from None


def outline_stage(m: Measured, pose: Pose, progress=None) -> Outlines:
    """Boundary lines of XY, YZ and XZ (see the module docstring)."""
    # The whole scan is rotated once; the images are counted from it in place
    # (project_many) and the line fits use seeded samples of it: no (n, 3)
    # copy of the in-extent points is made (on 10 M points the copies and
    # masks of separate passes cost more than the counting).
    # The scan in the pose frame as contiguous x, y, z columns (what the
    # whole-scan passes read); samples of it are the rotated samples of xyz.
    cols = to_pose_columns(m.xyz, pose.angle, pose.pivot, dtype=np.float32)
    L = _line_sample(m, pose)
    p, margin, planes = m.p, pose.margin, pose.planes
    lo, hi = pose.lo.copy(), pose.hi.copy()  # (x and y tightened to the plan outline below)
    plane_lines, plane_data, images = {}, {}, {}
    notes_xy: list = []
    support_notes: list = []
    _request_images(images, cols, ["XY"], lo, hi, p, margin, planes)
    for k, name in enumerate(("XY", "YZ", "XZ")):
        report(progress, f"boundary lines {name}", 0.2 + 0.1 * k)
        if name == "YZ":
            _request_images(images, cols, ["YZ", "XZ"], lo, hi, p, margin, planes)
        img, notes = _occupancy(name, images, p, planes)
        if name == "XY":
            notes_xy = notes
        img, boundary, lines, n_dropped = _plane_lines(name, img, images, L, lo, hi, m, pose)
        if n_dropped:
            support_notes.append(f"{name} outline: {n_dropped} boundary line(s) without wall points dropped "
                                 "(occlusion shadows or gaps of the projection, not faces)")
        plane_lines[name] = lines
        plane_data[name] = (img, images[name][1], p[f"grid_{name.lower()}"], boundary)
        if name == "XY":
            # The plan outline (masked at ceiling level) bounds the room in x
            # and y at least as tightly as the extent; on open sides (no wall
            # found) it is tighter, and the side projections must not collect
            # what lies beyond it.
            poly = bnd.corners(lines)
            new_lo = np.maximum(lo[:2], poly.min(axis=0))
            new_hi = np.minimum(hi[:2], poly.max(axis=0))
            if (new_hi - new_lo > T.plan_min_size).all() and \
                    (np.abs(new_lo - lo[:2]) + np.abs(new_hi - hi[:2]) > 1e-9).any():
                lo[:2], hi[:2] = new_lo, new_hi
                L = np.compress(in_box(L, lo - margin, hi + margin, axes=(0, 1)), L, axis=0)
    return Outlines(cols, lo, hi, plane_lines, plane_data, tuple(notes_xy + support_notes))
