"""E57 via pye57: every scan in the file, each transformed by its pose.

Multi-station files are merged; attribute ``scan_index`` says which scan each
point came from.  Invalid points (``cartesianInvalidState != 0``) are dropped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile, InvalidPointCloud


def read(path: Path) -> PointCloud:
    import pye57

    try:
        e57 = pye57.E57(str(path))
    except Exception as exc:
        raise CorruptFile(f"{path}: not a readable E57 file ({str(exc).strip() or type(exc).__name__})") from exc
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
                else:
                    raise CorruptFile(f"{path}: scan {i} has no cartesian or spherical coordinates")
            else:
                data = e57.read_scan(i, intensity="intensity" in fields,
                                     colors={"colorRed", "colorGreen", "colorBlue"} <= fields,
                                     ignore_missing_fields=True, transform=True)
                xyz = np.stack([data["cartesianX"], data["cartesianY"], data["cartesianZ"]], 1).astype(np.float64)
            keep = np.isfinite(xyz).all(axis=1)
            if "cartesianInvalidState" in data:
                keep &= np.asarray(data["cartesianInvalidState"]) == 0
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
        raise CorruptFile(f"{path}: failed to read E57 points ({str(exc).strip() or type(exc).__name__})") from exc
    xyz = np.concatenate(chunks) if chunks else np.zeros((0, 3))
    attrs = {"scan_index": np.concatenate(idx)}
    if has_i and inten:
        attrs["intensity"] = np.concatenate(inten)
    if has_c and rgb:
        attrs["rgb"] = np.concatenate(rgb)
    cloud = PointCloud.from_global(xyz, attrs, None, str(path))
    return cloud
