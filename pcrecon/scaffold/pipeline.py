"""The scaffold detection pipeline: stages in order, no file I/O."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcrecon.errors import InvalidParameter, ReconstructionError
from pcrecon.progress import Progress, report

#: labelled.laz classification codes (ASPRS 2 ground, 6 building; 64+ user range)
CODE_UNASSIGNED, CODE_GROUND, CODE_BUILDING = 1, 2, 6
CODE_TUBE, CODE_TOEBOARD, CODE_PLANK, CODE_SCAFFOLD_OTHER = 64, 65, 66, 67
CODE_NAMES = {CODE_UNASSIGNED: "unassigned", CODE_GROUND: "ground", CODE_BUILDING: "building",
              CODE_TUBE: "tube", CODE_TOEBOARD: "toeboard", CODE_PLANK: "plank",
              CODE_SCAFFOLD_OTHER: "scaffold other"}
SCAFFOLD_CODES = (CODE_TUBE, CODE_TOEBOARD, CODE_PLANK, CODE_SCAFFOLD_OTHER)


@dataclass(frozen=True)
class ScaffoldParams:
    """Parameters of :func:`detect_scaffold` (metres).

    voxel : voxel edge (seed 002: 4 cm); pixel : counting-image pixel (about three
    tube diameters); min_height : structure height selected as main body;
    plane_threshold : RANSAC inlier distance; radius_prior : tube radius prior
    (seed 002: 4 cm) and radius_prior_sd its spread; toeboard_thickness : fixed
    toeboard thickness (a 3 cm board cannot be measured under 1-2 cm noise);
    seed : RANSAC seed.
    """

    voxel: float = 0.04
    pixel: float = 0.15
    min_height: float = 1.2
    plane_threshold: float = 0.05
    radius_prior: float = 0.04
    radius_prior_sd: float = 0.015
    toeboard_thickness: float = 0.03
    seed: int = 0

    def check(self) -> "ScaffoldParams":
        for name in ("voxel", "pixel", "min_height", "plane_threshold", "radius_prior",
                     "radius_prior_sd", "toeboard_thickness"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidParameter(f"scaffold parameter {name} must be > 0, got {v}")
        return self


@dataclass(frozen=True, eq=False)
class Prepared:
    """Output of the geometric stages before classification."""

    vox: object
    facades: tuple
    members: tuple  # per facade: indices into vox.centres
    usz: tuple  # per facade: (k, 3) facade coordinates of those voxels
    main_body: np.ndarray
    image: object


def prepare(xyz: np.ndarray, params: ScaffoldParams, progress: Progress | None = None) -> Prepared:
    """Filter, voxelise, select the main body, find and group vertical planes."""
    from pcrecon.scaffold.filter import select_main_body, voxelise
    from pcrecon.scaffold.planes import group_facades, vertical_planes

    report(progress, "filtering and voxel grid", 0.02)
    vox = voxelise(xyz, params.voxel)
    report(progress, "selecting the main building body", 0.1)
    body, image = select_main_body(vox, params.pixel, params.min_height)
    if body.sum() < 100:
        raise ReconstructionError(
            "no structure taller than {:.1f} m found in the scan (no building wall or "
            "scaffold); scaffold detection needs a scan of a facade".format(params.min_height))
    report(progress, "vertical planes", 0.15)
    pts = vox.centres[body]
    min_inl = max(150, int(0.01 * len(pts)))
    planes = vertical_planes(pts, params.plane_threshold, min_inliers=min_inl, seed=params.seed)
    facades = [f for f in group_facades(pts, planes)
               if np.ptp(f.u_range) >= 1.5 and np.ptp(f.z_range) >= 1.5]
    if not facades:
        raise ReconstructionError("no vertical building surface of at least 1.5 x 1.5 m found")
    taken = np.zeros(len(vox.centres), bool)
    members, uszs = [], []
    for f in facades:
        usz = f.local(vox.centres)
        m = f.zone(usz) & ~taken
        taken |= m
        idx = np.flatnonzero(m)
        members.append(idx)
        uszs.append(usz[idx])
    return Prepared(vox, tuple(facades), tuple(members), tuple(uszs), body, image)


def voxel_labels(vox, point_labels: np.ndarray, n_classes: int = 4) -> np.ndarray:
    """Majority label of the points of each voxel, (m,) int64."""
    ok = vox.inverse >= 0
    m = len(vox.centres)
    counts = np.bincount(vox.inverse[ok] * n_classes + point_labels[ok].astype(np.int64),
                         minlength=m * n_classes).reshape(m, n_classes)
    return np.argmax(counts, axis=1)


def training_data(scenes, feature_set: str, params: ScaffoldParams | None = None,
                  per_class: int = 4000, seed: int = 0):
    """Features and ground-truth classes of the facade voxels of generated scenes.

    At most ``per_class`` voxels per class and scene are kept (a deterministic
    random subset) so that rare classes (toeboards) are not swamped.
    """
    from pcrecon.scaffold.features import point_features

    params = (params or ScaffoldParams()).check()
    rng = np.random.default_rng(seed)
    Xs, ys = [], []
    for scene in scenes:
        prep = prepare(scene.cloud.xyz, params)
        lab = voxel_labels(prep.vox, scene.cloud.attributes["gt_class"])
        for f, idx, usz in zip(prep.facades, prep.members, prep.usz):
            if len(idx) < 50:
                continue
            X = point_features(prep.vox.centres[idx], usz, f, params.voxel, feature_set)
            y = lab[idx]
            for c in range(4):
                sel = np.flatnonzero(y == c)
                if len(sel) > per_class:
                    sel = np.sort(rng.choice(sel, per_class, replace=False))
                Xs.append(X[sel])
                ys.append(y[sel])
    return np.vstack(Xs), np.concatenate(ys)
