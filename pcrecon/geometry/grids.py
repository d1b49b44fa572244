"""Integer grids over points: voxel keys and the one 64-bit key packer; raster kernels.

Array functions.  Voxel indices of (n, 3) float64 points in metres are packed
21 bits per axis into one int64 (:func:`pack`, :func:`packed_keys`) so that
``np.unique`` works on 1-D keys; indices that do not fit raise
:class:`~pcrecon.errors.InvalidParameter` (never clipped into a wrong voxel).
"""

from __future__ import annotations

import numpy as np

from pcrecon.errors import InvalidParameter, InvalidPointCloud

#: bits per axis of a packed key; indices lie in [-2^20, 2^20)
KEY_BITS = 21
_HALF = 1 << (KEY_BITS - 1)
_MASK = (1 << KEY_BITS) - 1


def voxel_keys(xyz: np.ndarray, size: float, origin: np.ndarray | None = None) -> np.ndarray:
    """Integer voxel coordinates ``floor((xyz - origin) / size)``, (n, 3) int64."""
    if not size > 0:
        raise InvalidParameter(f"voxel size must be > 0 metres, got {size}")
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InvalidPointCloud(f"expected points of shape (n, 3), got {xyz.shape}")
    o = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
    return np.floor((xyz - o) / size).astype(np.int64)


def fits(keys: np.ndarray) -> np.ndarray:
    """(n,) bool: which rows of (n, 3) integer keys :func:`pack` can hold."""
    keys = np.asarray(keys)
    return ((keys >= -_HALF) & (keys < _HALF)).all(axis=1)


def pack(keys: np.ndarray) -> np.ndarray:
    """(n, 3) int64 voxel indices in [-2^20, 2^20) -> (n,) int64, ordered like the rows.

    Raises
    ------
    InvalidParameter
        An index outside that range (a larger cell size is needed).
    """
    keys = np.asarray(keys, dtype=np.int64).reshape(-1, 3)
    if len(keys) and not fits(keys).all():
        raise InvalidParameter("the cells span more than 2^21 along an axis; use a larger cell size")
    k = keys + _HALF
    return (k[:, 0] << (2 * KEY_BITS)) | (k[:, 1] << KEY_BITS) | k[:, 2]


def unpack(packed: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pack` (and of :func:`packed_keys` without ``floor``): (n, 3) int64."""
    packed = np.asarray(packed, dtype=np.int64)
    return np.stack([(packed >> (2 * KEY_BITS)) & _MASK, (packed >> KEY_BITS) & _MASK, packed & _MASK], 1) - _HALF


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


def disk(radius_cells: int) -> np.ndarray:
    """(2r+1, 2r+1) uint8 disk (OpenCV's elliptic structuring element) of radius ``radius_cells``,
    at least 1: the kernel every plan raster is dilated, closed and opened with."""
    import cv2

    d = 2 * max(1, int(radius_cells)) + 1
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))
