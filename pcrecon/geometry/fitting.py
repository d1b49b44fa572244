"""Rigid fits of points onto planes: the point-to-plane Gauss-Newton step, and one RANSAC plane.

Array functions; metres and radians.  A registration (ICP, member fits) linearises
the residual ``r = n . (design - (R p + t))`` about the current pose, so that a
small rotation ``omega`` and translation ``tau`` change it by
``J = [p x n, n] . (omega, tau)``.  :func:`point_to_plane_system` builds the
weighted normal equations ``H x = g``, :func:`solve_damped` solves them,
:func:`se3` turns ``x`` into a 4 x 4 transform, :func:`tukey_weights` is the robust
kernel the loops use.
"""

from __future__ import annotations

import numpy as np

#: relative Tikhonov damping of the normal equations (of the trace of H): keeps a
#: direction no plane constrains (a corridor along its axis) at zero instead of
#: letting round-off move it, while changing a constrained step by ~1e-9 relative
DAMPING = 1e-9


def apply(T: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (n, 3) points."""
    return np.asarray(xyz) @ T[:3, :3].T + T[:3, 3]


def se3(w: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(4, 4) transform of rotation vector ``w`` (Rodrigues, radians) and translation ``t``."""
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-12:
        R = np.eye(3) + K
    else:
        R = np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def tukey_weights(r: np.ndarray, c: float) -> np.ndarray:
    """Tukey's biweight ``(1 - (r / c)^2)^2`` for ``|r| < c``, else 0; (n,) float64."""
    return np.where(np.abs(r) < c, (1 - (r / c) ** 2) ** 2, 0.0)


def point_to_plane_system(p: np.ndarray, n: np.ndarray, r: np.ndarray, w: np.ndarray | None = None,
                          scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Normal equations of the point-to-plane residuals for a rotation about the origin of ``p``.

    Parameters
    ----------
    p : (k, 3) points (relative to the centre of rotation), metres
    n : (k, 3) unit normals of the planes they are matched to
    r : (k,) signed residuals along ``n``, metres
    w : (k,) weights, optional (1)
    scale : metres; the rotation columns of J are divided by it (then every parameter is
        a length at that distance from the centre)

    Returns
    -------
    H : (6, 6) ``J^T W J``;  g : (6,) ``J^T W r``  (parameters: rotation, translation)
    """
    J = np.concatenate([np.cross(p, n) / scale if scale != 1.0 else np.cross(p, n), n], axis=1)
    Jw = J if w is None else J * w[:, None]
    return Jw.T @ J, Jw.T @ r


def solve_damped(H: np.ndarray, g: np.ndarray, damping: float = DAMPING) -> np.ndarray:
    """``(H + damping trace(H) I)^-1 g``: the Gauss-Newton step, (6,)."""
    return np.linalg.solve(H + damping * np.trace(H) * np.eye(len(H)), g)


def ransac_plane(xyz: np.ndarray, threshold: float, *, iterations: int = 1000, score_points: int = 20_000,
                 seed: int = 0) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The plane with the most points within ``threshold`` (seeded RANSAC, numpy).

    Orientation-free (a scan not yet levelled).  Open3D's ``segment_plane`` does the
    same, but the build path does not otherwise need Open3D, and its seed is global.
    Candidates are scored on a seeded sample of ``score_points`` points (1000 triples
    find a plane holding 15 % of the points with probability 0.97).

    Returns
    -------
    (normal (3,) unit, offset d with ``normal . p = d``, inlier mask (n,) bool), or None
    for fewer than 3 points.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) < 3:
        return None
    rng = np.random.default_rng(seed)
    q = xyz if len(xyz) <= score_points else xyz[rng.choice(len(xyz), score_points, replace=False)]
    best, best_n, best_d = -1, None, 0.0
    for tri in rng.integers(0, len(q), size=(iterations, 3)):
        a, b, c = q[tri]
        n = np.cross(b - a, c - a)
        norm = float(np.linalg.norm(n))
        if norm < 1e-12:
            continue
        n /= norm
        count = int(np.count_nonzero(np.abs(q @ n - n @ a) < threshold))
        if count > best:
            best, best_n, best_d = count, n, float(n @ a)
    if best_n is None:
        return None
    return best_n, best_d, np.abs(xyz @ best_n - best_d) < threshold
