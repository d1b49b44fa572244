"""Cloud reading/writing for the deviation stages.

Uses :mod:`pcrecon.io` when it is importable (the shared reader/writer) and falls
back to laspy / a small binary PLY writer of our own otherwise, so that the
deviation commands work whichever lands first.  All writes are atomic.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import InputFileNotFound, UnsupportedFormat
from pcrecon.io.atomic import atomic_path


def _shared_io():
    try:
        from pcrecon import io as pio  # noqa: PLC0415

        if hasattr(pio, "read") and hasattr(pio, "write"):
            return pio
    except ImportError:
        pass
    return None


def read_cloud(path: str | os.PathLike) -> PointCloud:
    """Read a scan (any format :func:`pcrecon.io.read` knows; LAS/LAZ/PLY/XYZ in the fallback)."""
    pio = _shared_io()
    if pio is not None:
        return pio.read(path)
    p = Path(path)
    if not p.is_file():
        raise InputFileNotFound(f"scan file not found: {p}")
    ext = p.suffix.lower()
    if ext in (".las", ".laz"):
        import laspy

        las = laspy.read(str(p))
        xyz = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)
        return PointCloud.from_global(xyz, source=str(p))
    if ext in (".ply", ".pcd"):
        import open3d as o3d

        pc = o3d.io.read_point_cloud(str(p))
        return PointCloud.from_global(np.asarray(pc.points), source=str(p))
    if ext in (".xyz", ".txt", ".csv", ".pts"):
        xyz = np.loadtxt(p, delimiter="," if ext == ".csv" else None, usecols=(0, 1, 2))
        return PointCloud.from_global(xyz.reshape(-1, 3), source=str(p))
    raise UnsupportedFormat(f"cannot read {p}: expected .las/.laz/.ply/.pcd/.xyz/.txt/.csv")


_PLY_TYPES = {np.dtype("float64"): "double", np.dtype("float32"): "float", np.dtype("int32"): "int",
              np.dtype("uint8"): "uchar", np.dtype("int64"): "int", np.dtype("uint32"): "uint",
              np.dtype("int16"): "short", np.dtype("uint16"): "ushort", np.dtype("bool"): "uchar"}


def _write_ply(path: Path, cloud: PointCloud) -> None:
    cols: list[tuple[str, np.ndarray]] = []
    g = cloud.global_xyz()
    cols += [("x", g[:, 0]), ("y", g[:, 1]), ("z", g[:, 2])]
    for name, v in cloud.attributes.items():
        v = np.asarray(v)
        if name == "normals":
            cols += [("nx", v[:, 0].astype(np.float32)), ("ny", v[:, 1].astype(np.float32)),
                     ("nz", v[:, 2].astype(np.float32))]
        elif name == "rgb":
            c = np.clip(np.round(v * 255), 0, 255).astype(np.uint8)
            cols += [("red", c[:, 0]), ("green", c[:, 1]), ("blue", c[:, 2])]
        elif v.ndim == 1:
            if v.dtype == np.int64:
                v = v.astype(np.int32)
            if v.dtype == np.bool_:
                v = v.astype(np.uint8)
            cols.append((name, v))
    dt = np.dtype([(n, v.dtype.newbyteorder("<")) for n, v in cols])
    arr = np.empty(len(cloud), dtype=dt)
    for n, v in cols:
        arr[n] = v
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(cloud)}"]
    header += [f"property {_PLY_TYPES[np.dtype(v.dtype)]} {n}" for n, v in cols]
    header.append("end_header")
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(arr.tobytes())


def _write_las(path: Path, cloud: PointCloud) -> None:
    import laspy

    hdr = laspy.LasHeader(point_format=3 if cloud.has("rgb") else 0, version="1.4")
    g = cloud.global_xyz()
    hdr.offsets = np.floor(g.min(axis=0)) if len(g) else np.zeros(3)
    hdr.scales = np.array([1e-4, 1e-4, 1e-4])
    extras = []
    for name, v in cloud.attributes.items():
        v = np.asarray(v)
        if name in ("rgb", "intensity", "classification"):
            continue
        if name == "normals":
            for i, ax in enumerate("xyz"):
                extras.append((f"normal_{ax}", v[:, i].astype(np.float32)))
        elif v.ndim == 1:
            extras.append((name, v.astype(np.float32) if v.dtype.kind == "f" else v.astype(np.int32)))
    for name, v in extras:
        hdr.add_extra_dim(laspy.ExtraBytesParams(name=name, type=v.dtype))
    las = laspy.LasData(hdr)
    las.x, las.y, las.z = g[:, 0], g[:, 1], g[:, 2]
    if cloud.has("rgb"):
        c = np.clip(np.round(np.asarray(cloud.attributes["rgb"]) * 65535), 0, 65535).astype(np.uint16)
        las.red, las.green, las.blue = c[:, 0], c[:, 1], c[:, 2]
    if cloud.has("intensity"):
        las.intensity = np.clip(np.asarray(cloud.attributes["intensity"]), 0, 65535).astype(np.uint16)
    for name, v in extras:
        las[name] = v
    las.write(str(path))


def write_cloud(path: str | os.PathLike, cloud: PointCloud) -> Path:
    """Write LAS/LAZ/PLY with every attribute (atomic)."""
    pio = _shared_io()
    if pio is not None:
        pio.write(path, cloud)
        return Path(path)
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".ply", ".las", ".laz"):
        raise UnsupportedFormat(f"cannot write {p}: expected .ply, .las or .laz")
    with atomic_path(p) as tmp:
        (_write_ply if ext == ".ply" else _write_las)(tmp, cloud)
    return p
