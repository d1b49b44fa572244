"""E57 via pye57: every scan in the file, each transformed by its pose.

Multi-station files are merged; attribute ``scan_index`` says which scan each
point came from.  Invalid points (``cartesianInvalidState != 0``, for spherical
scans ``sphericalInvalidState != 0``) are dropped.  :func:`stations` gives the
scan poses' positions.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile, InvalidPointCloud
from pcrecon.io.validate import e57_header, quiet_native


def _why(exc: Exception) -> str:
    # libE57's messages run over many lines (a dump of its state): the first says it
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    return lines[0][:160] if lines else type(exc).__name__


def _open(path: Path):
    import pye57

    e57_header(path)
    try:
        with quiet_native():
            return pye57.E57(str(path))
    except Exception as exc:
        raise CorruptFile(f"{path}: not a readable E57 file ({_why(exc)})") from exc


def stations(path: str | os.PathLike) -> np.ndarray | None:
    """(k, 3) scanner positions of an E57 file: each scan pose's translation, global metres.

    Station ``i`` is where the points with ``scan_index == i`` (:func:`read`) were seen
    from.  Returns None for a file whose scans have no usable pose (a cloud without
    stations); raises :class:`CorruptFile` for a file that cannot be read.
    """
    p = Path(path)
    e57 = _open(p)
    out = []
    try:
        with quiet_native():
            for i in range(e57.scan_count):
                out.append(np.asarray(e57.get_header(i).translation, dtype=np.float64).reshape(-1))
    except Exception as exc:
        raise CorruptFile(f"{p}: cannot read the E57 scan poses ({_why(exc)})") from exc
    if not out or any(t.shape != (3,) for t in out):
        return None
    st = np.asarray(out, dtype=np.float64)
    return st if np.isfinite(st).all() else None


def read(path: Path) -> PointCloud:
    e57 = _open(path)
    with quiet_native():
        return _read_scans(path, e57)


def _read_scans(path: Path, e57) -> PointCloud:
    chunks, inten, rgb, idx = [], [], [], []
    has_i = has_c = True
    try:
        if e57.scan_count == 0:
            raise InvalidPointCloud(f"{path}: the E57 file contains no scans")
        for i in range(e57.scan_count):
            header = e57.get_header(i)
            fields = set(header.point_fields)
            if not {"cartesianX", "cartesianY", "cartesianZ"} <= fields:
                if {"sphericalRange", "sphericalAzimuth", "sphericalElevation"} <= fields:
                    raw = e57.read_scan_raw(i)
                    r = np.asarray(raw["sphericalRange"], dtype=np.float64)
                    az = np.asarray(raw["sphericalAzimuth"], dtype=np.float64)
                    el = np.asarray(raw["sphericalElevation"], dtype=np.float64)
                    local = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], 1)
                    xyz = local @ np.asarray(header.rotation_matrix).T + np.asarray(header.translation)
                    data = raw
                    invalid_field = "sphericalInvalidState"
                else:
                    raise CorruptFile(f"{path}: scan {i} has no cartesian or spherical coordinates")
            else:
                data = e57.read_scan(i, intensity="intensity" in fields,
                                     colors={"colorRed", "colorGreen", "colorBlue"} <= fields,
                                     ignore_missing_fields=True, transform=True)
                xyz = np.stack([data["cartesianX"], data["cartesianY"], data["cartesianZ"]], 1).astype(np.float64)
                invalid_field = "cartesianInvalidState"
            # a scan's invalid returns are flagged in the invalid-state field of the
            # coordinates it stores (spherical scans: sphericalInvalidState)
            keep = np.ones(len(xyz), dtype=bool)
            if invalid_field in data:
                keep = np.asarray(data[invalid_field]) == 0
            broken = keep & ~np.isfinite(xyz).all(axis=1)
            if broken.any():  # NaN/inf on a point the file calls valid: damage, not a missing return
                raise InvalidPointCloud(f"{path}: scan {i}: {int(broken.sum())} of {len(xyz)} points have NaN or "
                                        f"infinite coordinates but are not flagged invalid ({invalid_field})")
            chunks.append(xyz[keep])
            idx.append(np.full(int(keep.sum()), i, dtype=np.int32))
            if "intensity" in data:
                inten.append(np.asarray(data["intensity"], dtype=np.float32)[keep])
            else:
                has_i = False
            if "colorRed" in data:
                c = np.stack([data["colorRed"], data["colorGreen"], data["colorBlue"]], 1).astype(np.float32)
                cmax = 65535.0 if c.max(initial=0) > 255 else 255.0
                rgb.append((c / cmax)[keep])
            else:
                has_c = False
    except (CorruptFile, InvalidPointCloud):
        raise
    except Exception as exc:
        raise CorruptFile(f"{path}: failed to read E57 points ({_why(exc)})") from exc
    xyz = np.concatenate(chunks) if chunks else np.zeros((0, 3))
    attrs = {"scan_index": np.concatenate(idx)}
    if has_i and inten:
        attrs["intensity"] = np.concatenate(inten)
    if has_c and rgb:
        attrs["rgb"] = np.concatenate(rgb)
    cloud = PointCloud.from_global(xyz, attrs, None, str(path))
    return cloud
