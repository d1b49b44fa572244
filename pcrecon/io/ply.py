"""PLY reader/writer (ascii, binary little and big endian), any vertex properties.

Written by hand with numpy because Open3D's reader drops custom properties
(labels, instance ids, scalar fields) that the facade data sets carry, and
plyfile is not a dependency; binary vertex blocks are read with one
``np.frombuffer`` call.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile
from pcrecon.io.atomic import atomic_path

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_NAMES = {np.dtype(v).str[1:]: k for k, v in _TYPES.items() if k in ("char", "uchar", "short", "ushort", "int", "uint", "float", "double")}


def _parse_header(path: Path, raw: bytes):
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise CorruptFile(f"{path}: not a PLY file (missing 'ply' magic or 'end_header')")
    nl = raw.find(b"\n", end)
    body_start = nl + 1 if nl >= 0 else len(raw)
    fmt = None
    elements: list[list] = []
    for line in raw[:end].decode("latin-1").splitlines():
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info", "ply"):
            continue
        if tok[0] == "format":
            fmt = tok[1]
        elif tok[0] == "element":
            count = int(tok[2])
            if count < 0:
                raise CorruptFile(f"{path}: corrupt PLY header: element '{tok[1]}' has a negative count ({count})")
            elements.append([tok[1], count, []])
        elif tok[0] == "property":
            if not elements:
                raise CorruptFile(f"{path}: PLY property before any element")
            if tok[1] == "list":
                elements[-1][2].append((tok[4], "list", tok[2], tok[3]))
            else:
                if tok[1] not in _TYPES:
                    raise CorruptFile(f"{path}: unknown PLY property type '{tok[1]}'")
                elements[-1][2].append((tok[2], _TYPES[tok[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise CorruptFile(f"{path}: unknown PLY format '{fmt}'")
    return fmt, elements, body_start


def read(path: Path) -> PointCloud:
    raw = path.read_bytes()
    try:
        fmt, elements, start = _parse_header(path, raw)
    except (ValueError, IndexError) as exc:
        if isinstance(exc, CorruptFile):
            raise
        raise CorruptFile(f"{path}: malformed PLY header ({exc})") from exc
    vertex = None
    offset = start
    ascii_lines = None
    if fmt == "ascii":
        ascii_lines = raw[start:].decode("latin-1").splitlines()
        line_no = 0
    for name, count, props in elements:
        if name == "vertex":
            vertex = (count, props)
            break
        # skip elements before the vertex block
        if fmt == "ascii":
            line_no += count
        elif any(p[1] == "list" for p in props):
            raise CorruptFile(f"{path}: PLY list element '{name}' before the vertices is not supported")
        else:
            offset += count * np.dtype([(p[0], p[1]) for p in props]).itemsize
    if vertex is None:
        raise CorruptFile(f"{path}: PLY file has no 'vertex' element")
    count, props = vertex
    if any(p[1] == "list" for p in props):
        raise CorruptFile(f"{path}: PLY vertex element with list properties is not supported")
    names = [p[0] for p in props]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise CorruptFile(f"{path}: corrupt PLY header: vertex property {', '.join(dup)} appears twice")
    if not {"x", "y", "z"} <= set(names):
        raise CorruptFile(f"{path}: PLY vertices have no x/y/z properties (found {names})")
    if fmt == "ascii":
        rows = ascii_lines[line_no:line_no + count]
        if len(rows) < count:
            raise CorruptFile(f"{path}: truncated: header announces {count} vertices, file has {len(rows)}")
        try:
            table = np.loadtxt(rows, dtype=np.float64, ndmin=2) if count else np.zeros((0, len(props)))
        except ValueError as exc:
            raise CorruptFile(f"{path}: bad PLY vertex line ({exc})") from exc
        if table.shape[1] != len(props):
            raise CorruptFile(f"{path}: PLY vertex lines have {table.shape[1]} values, expected {len(props)}")
        cols = {n: table[:, i].astype(p[1]) for i, (n, p) in enumerate(zip(names, props))}
    else:
        end = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(p[0], end + p[1]) for p in props])
        need = count * dtype.itemsize
        if len(raw) - offset < need:
            have = (len(raw) - offset) // dtype.itemsize
            raise CorruptFile(f"{path}: truncated: header announces {count} vertices, file has {have}")
        arr = np.frombuffer(raw, dtype=dtype, count=count, offset=offset)
        cols = {n: arr[n].astype(arr.dtype[n].newbyteorder("=")) for n in names}
    with np.errstate(invalid="ignore", over="ignore"):  # (NaN/inf of a damaged body: refused by the cloud)
        xyz_global = np.stack([cols.pop("x"), cols.pop("y"), cols.pop("z")], 1).astype(np.float64)
    return PointCloud.from_global(xyz_global, _attributes(cols), None, str(path))


def _attributes(cols: dict) -> dict:
    attrs: dict[str, np.ndarray] = {}
    if {"red", "green", "blue"} <= set(cols):
        rgb = np.stack([cols.pop("red"), cols.pop("green"), cols.pop("blue")], 1)
        full = 255.0 if rgb.dtype.itemsize == 1 else (65535.0 if rgb.dtype.kind in "iu" else 1.0)
        attrs["rgb"] = (rgb.astype(np.float64) / full).astype(np.float32)
        cols.pop("alpha", None)
    if {"nx", "ny", "nz"} <= set(cols):
        attrs["normals"] = np.stack([cols.pop("nx"), cols.pop("ny"), cols.pop("nz")], 1).astype(np.float32)
    for key in ("intensity", "scalar_intensity", "scalar_Intensity"):
        if key in cols:
            attrs["intensity"] = cols.pop(key).astype(np.float32)
            break
    for key in list(cols):
        if key.endswith("_0") and key[:-2] + "_1" in cols and key[:-2] + "_2" in cols:
            base = key[:-2]
            attrs[base] = np.stack([cols.pop(f"{base}_{i}") for i in range(3)], 1)
    attrs.update(cols)
    return attrs


def write(path: Path, cloud: PointCloud, binary: bool = True, global_coordinates: bool = True) -> None:
    """Write a PLY file atomically.

    Coordinates are written as float64 ``double`` in global coordinates by default
    (float32 would lose millimetres at UTM scale); colour as uchar; every other
    attribute with its own dtype.
    """
    xyz = cloud.global_xyz() if global_coordinates else cloud.xyz
    fields = [("x", xyz[:, 0]), ("y", xyz[:, 1]), ("z", xyz[:, 2])]
    for name, value in sorted(cloud.attributes.items()):
        value = np.asarray(value)
        if value.dtype == bool:
            value = value.astype(np.uint8)
        if name == "rgb":
            c = np.clip(np.asarray(value, dtype=np.float64) * 255.0 + 0.5, 0, 255).astype(np.uint8)
            fields += [("red", c[:, 0]), ("green", c[:, 1]), ("blue", c[:, 2])]
        elif name == "normals":
            fields += [("nx", value[:, 0]), ("ny", value[:, 1]), ("nz", value[:, 2])]
        elif value.ndim == 1:
            fields.append((name, value))
        else:
            fields += [(f"{name}_{i}", value[:, i]) for i in range(value.shape[1])]
    cleaned = []
    for name, v in fields:
        v = np.asarray(v)
        if v.dtype.kind not in "iuf" or v.dtype.itemsize > 8 or v.dtype == np.int64 or v.dtype == np.uint64:
            v = v.astype(np.float64) if v.dtype.kind == "f" else v.astype(np.int32)
        cleaned.append((name, v))
    dtype = np.dtype([(n, v.dtype.newbyteorder("<")) for n, v in cleaned])
    table = np.empty(len(cloud), dtype=dtype)
    for n, v in cleaned:
        table[n] = v
    header = ["ply", "format " + ("binary_little_endian 1.0" if binary else "ascii 1.0"),
              "comment written by pcrecon", f"element vertex {len(cloud)}"]
    header += [f"property {_NAMES[np.dtype(v.dtype).str[1:]]} {n}" for n, v in cleaned]
    header.append("end_header")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(("\n".join(header) + "\n").encode("ascii"))
            if binary:
                fh.write(table.tobytes())
            else:
                fmt = " ".join("%.17g" if v.dtype.kind == "f" else "%d" for _, v in cleaned)
                np.savetxt(fh, np.column_stack([v.astype(np.float64) for _, v in cleaned]) if len(cloud) else np.zeros((0, len(cleaned))), fmt=fmt)
