"""Rigid transforms about Z: the pose-normalised frame of a scan.

Array functions, metres and radians.  The pose-normalised frame of a room is
``R(angle) @ (p - pivot)``, ``R`` a rotation about Z (:func:`rotation_matrix`);
``angle`` is folded into (-pi/4, pi/4] (:func:`fold_angle`, the four
Manhattan-equivalent rotations).
"""

from __future__ import annotations

import numpy as np


def fold_angle(angle):
    """Fold angles into (-pi/4, pi/4] (the four Manhattan-equivalent rotations)."""
    a = np.asarray(angle, dtype=np.float64)
    q = np.pi / 2
    f = a - q * np.round(a / q)
    f = np.where(f <= -np.pi / 4 + 1e-15, f + q, f)
    return f if f.ndim else float(f)


def rotation_matrix(angle: float) -> np.ndarray:
    """(3, 3) rotation about Z by ``angle`` radians (counter-clockwise)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def to_pose(xyz: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    """Local -> pose-normalised frame: ``R(angle) @ (p - pivot)``; (..., 3) -> (..., 3) float64.

    Written out per column and chunk (:mod:`pcrecon.parallel`) rather than as
    ``(p - pivot) @ R.T``: a rotation about Z touches x and y only, and on a
    10 M point scan the matrix product with its (n, 3) temporaries costs ten
    times as much.
    """
    from pcrecon.parallel import map_chunks

    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"expected points of shape (..., 3), got {a.shape}")
    shape = a.shape
    a = a.reshape(-1, 3)
    c, s = float(np.cos(angle)), float(np.sin(angle))
    px, py, pz = (float(v) for v in np.asarray(pivot, dtype=np.float64).reshape(3))
    out = np.empty(a.shape, dtype=np.float64)

    def part(i: int, j: int) -> None:
        dx = a[i:j, 0] - px
        dy = a[i:j, 1] - py
        np.subtract(c * dx, s * dy, out=out[i:j, 0])
        np.add(s * dx, c * dy, out=out[i:j, 1])
        np.subtract(a[i:j, 2], pz, out=out[i:j, 2])

    map_chunks(part, len(a))
    return out.reshape(shape)


def to_pose_columns(xyz: np.ndarray, angle: float, pivot: np.ndarray,
                    dtype=np.float64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`to_pose`, as three contiguous (n,) columns x, y, z of ``dtype``.

    The whole-scan passes (projections, openings) read one coordinate at a
    time: contiguous columns spare them a strided copy per chunk.  Computed in
    float64 and stored as ``dtype`` (float32 halves the memory those passes
    read: 4 um resolution at 50 m from the pivot, far below any grid).
    """
    from pcrecon.parallel import map_chunks

    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"expected points of shape (n, 3), got {a.shape}")
    c, s = float(np.cos(angle)), float(np.sin(angle))
    px, py, pz = (float(v) for v in np.asarray(pivot, dtype=np.float64).reshape(3))
    x, y, z = (np.empty(len(a), dtype=dtype) for _ in range(3))

    def part(i: int, j: int) -> None:
        dx = a[i:j, 0] - px
        dy = a[i:j, 1] - py
        np.subtract(c * dx, s * dy, out=x[i:j])
        np.add(s * dx, c * dy, out=y[i:j])
        np.subtract(a[i:j, 2], pz, out=z[i:j])

    map_chunks(part, len(a))
    return x, y, z


def from_pose(xyz: np.ndarray, angle: float, pivot: np.ndarray) -> np.ndarray:
    """Pose-normalised -> local frame (inverse of :func:`to_pose`); any (..., 3) shape."""
    a = np.asarray(xyz, dtype=np.float64)
    return a @ rotation_matrix(angle) + pivot
