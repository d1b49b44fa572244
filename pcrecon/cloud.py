"""The one point-cloud type used by every stage.

Coordinates are stored *local*: ``xyz`` is float64 metres relative to
``offset`` (also float64), so that the global coordinate of point i is
``xyz[i] + offset``.  Georeferenced scans (UTM eastings of 5e5 m, northings of
5e6 m) therefore keep sub-millimetre precision in every computation: stages work
on small local numbers, and writers add the offset back only when a file needs
global coordinates.  For LAS/LAZ the offset is the file's own header offset, so
that a read/write round trip reproduces the stored integers exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from pcrecon.errors import InvalidPointCloud

#: attribute names with a conventional meaning; any other name is carried as-is.
KNOWN_ATTRIBUTES = {
    "intensity": "(n,) float32, scanner units as stored in the file",
    "rgb": "(n, 3) float32 in [0, 1]",
    "normals": "(n, 3) float32 unit vectors",
    "classification": "(n,) uint8, ASPRS classes for LAS",
    "scan_index": "(n,) int32, which scan/station of a multi-scan file",
}


def _freeze(a: np.ndarray) -> np.ndarray:
    # A read-only *view*: no copy of big arrays, and the caller's own array keeps
    # its flags (making it read-only behind the caller's back would surprise).
    v = np.asarray(a).view()
    v.flags.writeable = False
    return v


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Points plus optional per-point attributes and a global offset.

    Parameters
    ----------
    xyz : (n, 3) float64, metres
        Local coordinates; global = ``xyz + offset``.
    offset : (3,) float64, metres
        Global offset of the local frame (0 for non-georeferenced data).
    attributes : mapping of str to (n, ...) arrays
        Per-point attributes; see :data:`KNOWN_ATTRIBUTES` for conventional names.
    crs : str or None
        Coordinate reference system (WKT or ``EPSG:xxxx``) when the file has one.
    source : str or None
        Path the cloud was read from, used in messages.
    """

    xyz: np.ndarray
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attributes: Mapping[str, np.ndarray] = field(default_factory=dict)
    crs: str | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        self._validate(check_finite=True)

    @classmethod
    def _of_finite(cls, xyz: np.ndarray, offset: np.ndarray, attributes: Mapping[str, np.ndarray] | None = None,
                   crs: str | None = None, source: str | None = None) -> "PointCloud":
        """A cloud of coordinates that are finite by construction (readers only).

        For a reader's integers times a finite scale: the shape, offset and
        attribute checks stay, only the pass over all (n, 3) coordinates that
        looks for NaN and infinities is skipped (on a 3.6 M point scan ~10 ms
        and a 10 MB temporary, right after reading).
        """
        obj = object.__new__(cls)
        for name, value in (("xyz", xyz), ("offset", offset), ("attributes", attributes or {}),
                            ("crs", crs), ("source", source)):
            object.__setattr__(obj, name, value)
        obj._validate(check_finite=False)
        return obj

    def _validate(self, check_finite: bool) -> None:
        where = f" in {self.source}" if self.source else ""
        xyz = np.asarray(self.xyz, dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise InvalidPointCloud(
                f"expected point coordinates of shape (n, 3){where}, got shape {xyz.shape}"
            )
        if check_finite and not np.isfinite(xyz).all():
            bad = int((~np.isfinite(xyz).all(axis=1)).sum())
            raise InvalidPointCloud(
                f"{bad} of {len(xyz)} points have NaN or infinite coordinates{where}; "
                "remove them first (e.g. PointCloud.finite(...))"
            )
        off = np.asarray(self.offset, dtype=np.float64).reshape(-1)
        if off.shape != (3,) or not np.isfinite(off).all():
            raise InvalidPointCloud(f"offset must be 3 finite numbers{where}, got {self.offset!r}")
        attrs = {}
        for name, value in dict(self.attributes).items():
            value = np.asarray(value)
            if len(value) != len(xyz):
                raise InvalidPointCloud(
                    f"attribute '{name}' has {len(value)} values but the cloud has "
                    f"{len(xyz)} points{where}"
                )
            attrs[name] = _freeze(value)
        object.__setattr__(self, "xyz", _freeze(np.ascontiguousarray(xyz)))
        object.__setattr__(self, "offset", _freeze(off.copy()))
        object.__setattr__(self, "attributes", attrs)

    # ------------------------------------------------------------------ basics
    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    @property
    def n(self) -> int:
        """Number of points."""
        return len(self)

    def global_xyz(self) -> np.ndarray:
        """Global coordinates ``xyz + offset``, (n, 3) float64 metres."""
        return self.xyz + self.offset

    def bounds(self) -> np.ndarray:
        """Local axis-aligned bounds, (2, 3) float64: ``[min, max]``."""
        if len(self) == 0:
            raise InvalidPointCloud(f"cannot take bounds of an empty cloud ({self.source})")
        return np.stack([self.xyz.min(axis=0), self.xyz.max(axis=0)])

    def has(self, name: str) -> bool:
        """Whether attribute ``name`` is present."""
        return name in self.attributes

    def subset(self, index: np.ndarray) -> "PointCloud":
        """Cloud of the points selected by a boolean mask or an index array."""
        index = np.asarray(index)
        return PointCloud(
            self.xyz[index],
            self.offset,
            {k: v[index] for k, v in self.attributes.items()},
            self.crs,
            self.source,
        )

    def with_xyz(self, xyz: np.ndarray, offset: np.ndarray | None = None) -> "PointCloud":
        """Same attributes, new local coordinates (same number of points)."""
        return PointCloud(
            xyz, self.offset if offset is None else offset, self.attributes, self.crs, self.source
        )

    def with_attributes(self, **attrs: np.ndarray) -> "PointCloud":
        """Copy with attributes added or replaced."""
        merged = dict(self.attributes)
        merged.update(attrs)
        return PointCloud(self.xyz, self.offset, merged, self.crs, self.source)

    def rebased(self, offset: np.ndarray) -> "PointCloud":
        """Same global points expressed relative to another offset."""
        offset = np.asarray(offset, dtype=np.float64)
        return PointCloud(
            self.xyz + (self.offset - offset), offset, self.attributes, self.crs, self.source
        )

    @classmethod
    def from_global(
        cls,
        xyz: np.ndarray,
        attributes: Mapping[str, np.ndarray] | None = None,
        crs: str | None = None,
        source: str | None = None,
    ) -> "PointCloud":
        """Build from global coordinates, choosing a whole-metre offset when they are large.

        The offset is the floor of the minimum corner when any coordinate exceeds
        10 km in magnitude, else zero; subtracting a whole number is exact in float64.
        """
        xyz = np.asarray(xyz, dtype=np.float64)
        offset = np.zeros(3)
        if xyz.size and np.isfinite(xyz).all() and np.abs(xyz).max() > 1e4:
            offset = np.floor(xyz.min(axis=0))
        return cls(xyz - offset, offset, attributes or {}, crs, source)

    @staticmethod
    def finite(xyz: np.ndarray) -> np.ndarray:
        """Boolean mask of the rows of ``xyz`` whose three coordinates are finite."""
        return np.isfinite(np.asarray(xyz)).all(axis=1)

    def __repr__(self) -> str:
        attrs = ",".join(sorted(self.attributes)) or "-"
        return f"PointCloud(n={len(self)}, offset={self.offset.tolist()}, attributes={attrs})"
