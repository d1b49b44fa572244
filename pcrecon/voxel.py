"""Voxel "virtual points" (seed 001, section 2.2.1, eq. 1).

A virtual point is the voxel-centre representative ``round(X / s) * s`` of all
original points falling in that voxel; it keeps the indices of those originals
so later stages can go back to full precision where it matters.

:func:`virtual_points_from_file` builds them chunk by chunk straight from a
LAS/LAZ file, so a 50 M point scan never sits in memory as a whole: only the
chunk, the per-point voxel index (int32/int64) and the unique voxels.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud
from pcrecon.geometry.grids import packed_keys, unique_keys, unpack


@dataclass(frozen=True, eq=False)
class VirtualPoints:
    """Voxel representatives and the index map back to the original points.

    Parameters
    ----------
    centres : (m, 3) float64, metres
        ``round(X / size) * size`` per occupied voxel, ordered by voxel key.
    inverse : (n,) int64
        For each original point, the index of its virtual point.
    counts : (m,) int64
        Number of original points per virtual point.
    size : float, metres
    offset : (3,) float64
        Offset of the local frame of the originals (centres are local).
    """

    centres: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray
    size: float
    offset: np.ndarray

    def __len__(self) -> int:
        return len(self.centres)

    def members(self, i: int) -> np.ndarray:
        """Indices of the original points represented by virtual point ``i``."""
        return np.flatnonzero(self.inverse == i)

    def members_of(self, selected: np.ndarray) -> np.ndarray:
        """Indices of the original points of a set of virtual points (mask or indices)."""
        sel = np.zeros(len(self.centres), dtype=bool)
        sel[np.asarray(selected)] = True
        return np.flatnonzero(sel[self.inverse])


def _check_size(size: float) -> float:
    if not (size > 0 and np.isfinite(size)):
        raise InvalidParameter(f"virtual point size must be a positive number of metres, got {size}")
    return float(size)


def _voxel_keys(xyz: np.ndarray, size: float) -> np.ndarray:
    # (n, 3) int64 voxel indices round(X / s) of an (n, 3) cloud
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InvalidPointCloud(f"expected points of shape (n, 3), got {xyz.shape}")
    return np.round(xyz / size).astype(np.int64)


def virtual_points(xyz: np.ndarray, size: float, offset: np.ndarray | None = None) -> VirtualPoints:
    """Virtual points of an in-memory cloud.

    Parameters
    ----------
    xyz : (n, 3) float64, metres (local)
    size : float, metres
        Voxel size ``s``.
    """
    size = _check_size(size)
    try:
        packed, inverse = unique_keys(packed_keys(xyz, size), return_inverse=True)
        counts = np.bincount(inverse, minlength=len(packed))
        uniq = unpack(packed)
    except InvalidParameter:  # huge extent: fall back to the slower row-wise unique
        uniq, inverse, counts = np.unique(_voxel_keys(xyz, size), axis=0, return_inverse=True, return_counts=True)
    return VirtualPoints(uniq * size, inverse.reshape(-1).astype(np.int64), counts.astype(np.int64),
                         size, np.zeros(3) if offset is None else np.asarray(offset, dtype=np.float64))


def voxel_centres(xyz: np.ndarray, size: float) -> np.ndarray:
    """The centres of :func:`virtual_points` alone, without the index maps.

    Parameters
    ----------
    xyz : (n, 3) float64, metres (local)
    size : float, metres

    Returns
    -------
    (m, 3) float64
        ``round(X / size) * size`` per occupied voxel, ordered by voxel key:
        equal to ``virtual_points(xyz, size).centres``, about 2.5x faster (a
        plain sort of the packed keys instead of an argsort for the inverse).
    """
    size = _check_size(size)
    try:
        uniq = unpack(unique_keys(packed_keys(xyz, size)))
    except InvalidParameter:  # huge extent: the slower row-wise unique
        uniq = np.unique(_voxel_keys(xyz, size), axis=0)
    return uniq * size


def virtual_points_from_file(path: str | os.PathLike, size: float, chunk_size: int = 2_000_000,
                             progress=None) -> VirtualPoints:
    """Virtual points of a file, read in chunks (LAS/LAZ streamed).

    Peak memory is about the per-point index (8 bytes/point) plus one chunk plus the
    unique voxels, i.e. well under the 24 bytes/point of the raw xyz.
    """
    from pcrecon import io
    from pcrecon.progress import report

    size = _check_size(size)
    chunk_keys: list[np.ndarray] = []
    chunk_uniq: list[np.ndarray] = []
    offset = None
    n = 0
    for offset_i, xyz in _xyz_chunks(path, chunk_size):
        if offset is None:
            offset = offset_i
        packed = packed_keys(xyz, size)
        del xyz
        # Keep per chunk its unique keys and the small inverse into them: mapping
        # the few uniques into the global table later is much cheaper than a
        # searchsorted of every point (random access over millions of voxels).
        u, inv = unique_keys(packed, return_inverse=True)
        chunk_keys.append((u, inv.astype(np.int32 if len(u) < 2**31 else np.int64)))
        chunk_uniq.append(u)
        n += len(packed)
        report(progress, f"virtual points: {n:,} points read", 0.0)
    if offset is None:
        raise InvalidPointCloud(f"{path}: the file holds no points")
    uniq = np.unique(np.concatenate(chunk_uniq))
    del chunk_uniq
    inverse = np.empty(n, dtype=np.int64)
    counts = np.zeros(len(uniq), dtype=np.int64)
    start = 0
    while chunk_keys:
        u, inv = chunk_keys.pop(0)  # free each chunk's keys as soon as it is mapped
        where = np.searchsorted(uniq, u)
        inverse[start:start + len(inv)] = where[inv]
        counts[where] += np.bincount(inv, minlength=len(u))
        start += len(inv)
    return VirtualPoints(unpack(uniq) * size, inverse, counts, size, offset)


def _xyz_chunks(path, chunk_size):
    """(offset, local xyz) per chunk; LAS/LAZ read X/Y/Z only, skipping attributes."""
    from pathlib import Path

    from pcrecon import io

    p = Path(path)
    if p.suffix.lower() in (".las", ".laz"):
        from pcrecon.io.las import iter_xyz

        yield from iter_xyz(io.check_input(p), chunk_size)
        return
    for cloud in io.iter_chunks(p, chunk_size):
        yield cloud.offset, cloud.xyz
