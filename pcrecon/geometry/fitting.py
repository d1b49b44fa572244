"""Rigid fits of points onto planes: the point-to-plane Gauss-Newton step.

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
