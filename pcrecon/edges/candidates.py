"""Edge candidates from the eigen-features (seed 000, section 4.3).

The paper keeps points whose surface curvature is above its mean and whose
anisotropy is below its mean (``mode="mean"``).  On terrestrial scans the mean of
the curvature sits inside the noise of the planar points (the sampling pattern
of a scanner makes ~10 % of flat voxels exceed it), so the default
``mode="adaptive"`` uses a robust, scale-free cut instead: curvature above
``median + z * 1.4826 * MAD`` (and never below the mean), anisotropy below its
mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcrecon.edges.features import Features
from pcrecon.errors import InvalidParameter

MODES = ("mean", "adaptive")


@dataclass(frozen=True, eq=False)
class Candidates:
    """Edge candidate selection.

    Attributes
    ----------
    mask : (n,) bool
        True for edge candidates.
    curvature_threshold, anisotropy_threshold : float
        The thresholds used.
    """

    mask: np.ndarray
    curvature_threshold: float
    anisotropy_threshold: float


def edge_candidates(features: Features, mode: str = "adaptive", z: float = 6.0) -> Candidates:
    """Select edge candidates.

    Parameters
    ----------
    features : Features
    mode : {"mean", "adaptive"}
        ``"mean"``: the paper's mean thresholds; ``"adaptive"``: robust curvature cut.
    z : float
        Number of robust standard deviations above the median curvature (adaptive).

    Returns
    -------
    Candidates
    """
    if mode not in MODES:
        raise InvalidParameter(f"candidate mode must be one of {MODES}, got {mode!r}")
    if not z > 0:
        raise InvalidParameter(f"z (robust deviations) must be > 0, got {z}")
    cu = features.curvature
    an = features.anisotropy
    ct = float(cu.mean())
    at = float(an.mean())
    if mode == "adaptive":
        med = float(np.median(cu))
        mad = 1.4826 * float(np.median(np.abs(cu - med)))
        ct = max(ct, med + z * mad)
    mask = (cu > ct) & (an < at)
    return Candidates(mask=mask, curvature_threshold=ct, anisotropy_threshold=at)
