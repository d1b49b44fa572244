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
        uniq = _unpack(packed)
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
        uniq = _unpack(unique_keys(packed_keys(xyz, size)))
    except InvalidParameter:  # huge extent: the slower row-wise unique
        uniq = np.unique(_voxel_keys(xyz, size), axis=0)
    return uniq * size


def unique_keys(packed: np.ndarray, return_inverse: bool = False):
    """``np.unique`` of 1-D integer keys, faster on keys in scan order.

    Parameters
    ----------
    packed : (n,) int64
        Voxel keys (packed), in the order of the points.
    return_inverse : bool
        Also return, per key, the index of its unique value.

    Returns
    -------
    unique : (m,) int64, sorted
    inverse : (n,) intp, only with ``return_inverse``
        Exactly what ``np.unique(packed, return_inverse=True)`` returns.

    Notes
    -----
    The sort is what costs (numpy's sort of 1 M int64 takes 8-75 ms, by CPU),
    so it gets as few keys as possible.  A scanner writes its points in sweep
    order, so neighbouring points mostly share a voxel: runs of equal keys are
    collapsed first (one O(n) comparison; on the samples of a room scan
    25-60 % of the keys are run heads), then a hash table of about as many
    slots as run heads keeps one key per slot and the sort gets those and the
    few that lost their slot; the inverse comes through the slots.  Input in
    no particular order costs the comparison only.
    """
    packed = np.asarray(packed)
    n = len(packed)
    if n < 2:
        return np.unique(packed, return_inverse=return_inverse)
    change = np.empty(n, dtype=bool)
    change[0] = True
    np.not_equal(packed[1:], packed[:-1], out=change[1:])
    heads = np.flatnonzero(change)
    keys = packed[heads]
    if not return_inverse:
        return np.unique(_distinct_candidates(keys)[0])
    cand, table = _distinct_candidates(keys, slots=True)
    if table is None:
        uniq, inv_heads = np.unique(keys, return_inverse=True)
        inv_heads = inv_heads.reshape(-1)
    else:
        # each key's index in the sorted uniques through its hash slot (a
        # gather, not a binary search per key: ~3x cheaper); the keys that
        # lost their slot come last in ``cand``, in the order of ``keys``
        uniq, inv_cand = np.unique(cand, return_inverse=True)
        inv_cand = inv_cand.reshape(-1)
        h, used, lost = table
        slot_index = np.zeros(len(used), dtype=np.intp)
        n_used = int(np.count_nonzero(used))
        slot_index[used] = inv_cand[:n_used]
        inv_heads = slot_index[h]
        inv_heads[lost] = inv_cand[n_used:]
    # every point takes its run's index: run lengths from the head positions
    lengths = np.diff(heads, append=n)
    return uniq, np.repeat(inv_heads, lengths)


#: Fibonacci hashing multiplier (2^64 / golden ratio)
_MUL = np.uint64(0x9E3779B97F4A7C15)


def _distinct_candidates(keys: np.ndarray, slots: bool = False) -> tuple:
    # A subset of ``keys`` holding each distinct value at least once, for a
    # sort to finish: one pass through a hash table of about len(keys) slots
    # (the last key written to a slot stays; keys that lost their slot are
    # kept as well).  Room scans have 5-25 keys per distinct value here, so the
    # sort that follows gets a fraction of them: ~2x faster than sorting all.
    # Returns (subset, table): the subset is the keys kept in the slots (in
    # slot order) followed by the keys that lost theirs; table = (slot of each
    # key, slots used, positions of the keys that lost theirs), or None when
    # the keys were too few to hash.
    if len(keys) <= 4096 or keys.dtype != np.int64:
        return keys, None
    bits = int(len(keys) - 1).bit_length()
    h = keys.view(np.uint64) * _MUL  # (wraps: multiplication modulo 2^64)
    h >>= np.uint64(64 - bits)
    h = h.astype(np.intp)
    table = np.empty(1 << bits, dtype=np.int64)
    table[h] = keys
    lost = np.flatnonzero(table[h] != keys)
    used = np.zeros(1 << bits, dtype=bool)
    used[h] = True
    return np.concatenate([table[used], keys[lost]]), ((h, used, lost) if slots else None)


def packed_keys(xyz: np.ndarray, size: float, floor: bool = False) -> np.ndarray:
    """Voxel keys of points packed into one int64 each (21 bits per axis).

    Parameters
    ----------
    xyz : (n, 3) float64, metres
    size : float, metres
    floor : bool
        False: the virtual-point key ``round(X / size)`` (eq. 1), centred in its
        21 bits; True: ``floor(X / size)`` minus its minimum over the points.

    Returns
    -------
    (n,) int64
        Ordered like the (x, y, z) rows of the keys: np.unique on these 1-D
        keys is far faster than on rows.

    Raises
    ------
    InvalidParameter
        The keys span 2^21 voxels or more along an axis.

    Notes
    -----
    Column by column: no (n, 3) float and integer temporaries.  Rounded keys
    are integers, exact in float64, so range checks and the subtraction of the
    minimum are exact before the cast.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InvalidPointCloud(f"expected points of shape (n, 3), got {xyz.shape}")
    out = np.zeros(len(xyz), dtype=np.int64)
    if not len(xyz):
        return out
    for ax, shift in ((0, 42), (1, 21), (2, 0)):
        k = np.divide(xyz[:, ax], size)
        if floor:
            np.floor(k, out=k)
            k -= k.min()
            lo, hi = 0.0, float(1 << 21)
        else:
            np.rint(k, out=k)  # (what np.round does for 0 decimals)
            lo, hi = -float(1 << 20), float(1 << 20)
        if k.min() < lo or k.max() >= hi:
            raise InvalidParameter("cloud spans more than 2^21 voxels along an axis; use a larger voxel size")
        ki = k.astype(np.int64)
        if not floor:
            ki += 1 << 20
        if shift:
            ki <<= shift
        out |= ki
    return out


def _unpack(packed: np.ndarray) -> np.ndarray:
    mask = (1 << 21) - 1
    return np.stack([(packed >> 42) & mask, (packed >> 21) & mask, packed & mask], 1) - (1 << 20)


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
    return VirtualPoints(_unpack(uniq) * size, inverse, counts, size, offset)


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
