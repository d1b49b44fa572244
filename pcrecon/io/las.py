"""LAS 1.2-1.4 / LAZ via laspy (+ lazrs for LAZ).

Local coordinates are ``X * scale`` and the cloud offset is the header offset, so
``global = X * scale + offset`` exactly as the file stores it and writing the cloud
back with the same offset and scale reproduces the integers bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile, InvalidPointCloud
from pcrecon.io.atomic import atomic_path
from pcrecon.io.validate import check_las_points, las_header

_STANDARD = {"X", "Y", "Z", "x", "y", "z", "intensity", "red", "green", "blue", "classification"}
#: LAZ points decoded at a time by :func:`read_xyz`: the decoder's record buffer (20-67 bytes a
#: point by format) stays ~100 MB instead of the whole file's (a 100 M point scan of format 7 held
#: 4.9 GB of records beside its coordinates); still ~40 LAZ chunks for lazrs's threads per batch
LAZ_READ_BATCH = 2_000_000


def _crs(header) -> str | None:
    try:
        crs = header.parse_crs()
    except Exception:  # laspy raises various errors on odd VLRs; CRS is optional
        return None
    if crs is None:
        return None
    try:
        epsg = crs.to_epsg()
        return f"EPSG:{epsg}" if epsg else crs.to_wkt()
    except Exception:
        return str(crs)


def local_frame(header) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(scale, offset, integer shift) of the local frame for a LAS header.

    Many georeferenced files have a zero header offset and UTM-sized integers.  We
    then shift the integers by a whole number of metres (an integer multiple of the
    scale) so local coordinates are small, while ``global = (X - shift) * scale +
    offset`` still reproduces the file exactly and integer arithmetic stays exact.
    """
    scale = np.asarray(header.scales, dtype=np.float64)
    offset = np.asarray(header.offsets, dtype=np.float64).copy()
    shift = np.zeros(3, dtype=np.int64)
    mins = np.asarray(header.mins, dtype=np.float64)
    for i in range(3):
        rel = mins[i] - offset[i]
        if abs(rel) > 1e4 and np.isfinite(rel):
            per_metre = max(1, int(round(1.0 / scale[i]))) if scale[i] <= 1 else 1
            metres = np.floor(rel)
            shift[i] = int(metres) * per_metre if abs(per_metre * scale[i] - 1.0) < 1e-12 else int(np.floor(rel / scale[i]))
            offset[i] = offset[i] + shift[i] * scale[i]
    return scale, offset, shift


def _to_cloud(points, header, path: Path, crs: str | None) -> PointCloud:
    scale, offset, shift = local_frame(header)
    xyz = np.empty((len(points), 3), dtype=np.float64)
    xyz[:, 0] = (np.asarray(points.X, dtype=np.int64) - shift[0]) * scale[0]
    xyz[:, 1] = (np.asarray(points.Y, dtype=np.int64) - shift[1]) * scale[1]
    xyz[:, 2] = (np.asarray(points.Z, dtype=np.int64) - shift[2]) * scale[2]
    names = set(points.point_format.dimension_names)
    attrs: dict[str, np.ndarray] = {}
    if "intensity" in names:
        inten = np.asarray(points.intensity)
        if inten.any():
            attrs["intensity"] = inten.astype(np.float32)
    if {"red", "green", "blue"} <= names:
        rgb = np.stack([np.asarray(points.red), np.asarray(points.green), np.asarray(points.blue)], 1)
        if rgb.any():
            # LAS stores 16-bit colour, but many writers put 8-bit values in it.
            full = 65535.0 if rgb.max() > 255 else 255.0
            attrs["rgb"] = (rgb / full).astype(np.float32)
    if "classification" in names:
        cls = np.asarray(points.classification)
        if cls.any():
            attrs["classification"] = cls.astype(np.uint8)
    for name in points.point_format.extra_dimension_names:
        attrs[name] = np.asarray(points[name])
    _merge_vectors(attrs)
    return PointCloud(xyz, offset, attrs, crs, str(path))


def _merge_vectors(attrs: dict) -> None:
    # Extra bytes are scalar per dimension; we write (n, 3) attributes as name_0..2.
    for base in sorted({k[:-2] for k in attrs if k.endswith(("_0", "_1", "_2"))}):
        parts = [f"{base}_{i}" for i in range(3)]
        if all(p in attrs for p in parts):
            attrs[base] = np.stack([attrs.pop(p) for p in parts], axis=1)


def read(path: Path) -> PointCloud:
    """Read a whole LAS/LAZ file."""
    import laspy

    facts = las_header(path)  # what the header claims, against the file, before laspy allocates

    try:
        with laspy.open(str(path)) as reader:
            header = reader.header
            expected = header.point_count
            points = reader.read_points(expected) if expected else None
            crs = _crs(header)
    except Exception as exc:
        raise _unreadable(path, exc) from exc
    if points is None:
        return PointCloud(np.zeros((0, 3)), np.asarray(header.offsets), {}, crs, str(path))
    if len(points) != expected:
        raise CorruptFile(
            f"{path}: truncated: the header announces {expected} points but only "
            f"{len(points)} could be read"
        )
    if facts.compressed:  # (uncompressed: checked in place by las_header)
        check_las_points(path, facts, _ints(points))
    return _to_cloud(points, header, path, crs)


def _ints(points) -> np.ndarray:
    return np.stack([np.asarray(points.X), np.asarray(points.Y), np.asarray(points.Z)], axis=1)


def _xyz_local(ints: np.ndarray, header) -> tuple[np.ndarray, np.ndarray]:
    # (X - shift) * scale in float64 on all cores: the integers and the shift
    # are exact in float64 (< 2**53), so the single rounding of the product is
    # the same as in _to_cloud, without int64 temporaries.
    from pcrecon.parallel import CHUNK, map_chunks, workers

    scale, offset, shift = local_frame(header)
    xyz = np.empty(ints.shape, dtype=np.float64)
    sh = shift.astype(np.float64)
    n = len(ints)
    # One slice per thread and one ufunc call per slice (numpy casts and
    # multiplies in its own small buffers), not cache-sized chunks of three
    # calls each: the build imports its libraries on another thread while
    # reading, and each return of a numpy call to Python waits for that
    # thread to hand over the GIL (up to 5 ms): with ~100 calls the read of
    # 3.6 M points took 2-3x as long as alone.
    span = max(CHUNK, -(-n // workers()))

    def part(i: int, j: int) -> None:
        # (a corrupt header's huge scale overflows to inf: the cloud's check
        # reports that, numpy need not warn about it too)
        with np.errstate(over="ignore", invalid="ignore"):
            if shift.any():
                np.subtract(ints[i:j], sh, out=xyz[i:j])
                np.multiply(xyz[i:j], scale, out=xyz[i:j])
            else:
                np.multiply(ints[i:j], scale, out=xyz[i:j])

    map_chunks(part, n, chunk=span)
    return xyz, offset


class _Header:
    """The few public-header fields the coordinate fast path needs (uncompressed LAS)."""

    def __init__(self, version, point_format, record_length, offset_to_points, point_count,
                 scales, offsets, mins, crs):
        self.version = version
        self.point_format_id = point_format
        self.record_length = record_length
        self.offset_to_point_data = offset_to_points
        self.point_count = point_count
        self.scales = scales
        self.offsets = offsets
        self.mins = mins
        self.crs = crs


def _plain_header(path: Path) -> _Header | None:
    """Public header and CRS of an uncompressed LAS file without laspy, or None.

    Why by hand: ``import laspy`` imports pyproj, requests and urllib3 (for COPC
    over HTTP and CRS parsing), 0.3-0.5 s of a build's start-up, none of which a
    local file's coordinates need.  Only the fixed LAS 1.0-1.4 header layout and
    the GeoTIFF key directory are read here; anything else (LAZ, extended VLRs,
    a compound or user-defined CRS, odd sizes) returns None and laspy reads the
    file as before.
    """
    import struct

    try:
        with open(path, "rb") as fh:
            head = fh.read(375)
            if len(head) < 227 or head[:4] != b"LASF":
                return None
            major, minor = head[24], head[25]
            header_size, offset_to_points, n_vlrs = struct.unpack_from("<HII", head, 94)
            fmt, rec_len, legacy_count = struct.unpack_from("<BHI", head, 104)
            scales = np.array(struct.unpack_from("<3d", head, 131))
            offsets = np.array(struct.unpack_from("<3d", head, 155))
            mx = struct.unpack_from("<6d", head, 179)
            if major != 1 or minor > 4 or fmt & 0xC0 or fmt > 10 or header_size < 227:
                return None  # compressed (bit 7/6 set) or unknown
            count = legacy_count
            if minor >= 4:
                if len(head) < 255 or header_size < 375:
                    return None
                n_evlrs, count64 = struct.unpack_from("<IQ", head, 243)
                if n_evlrs:
                    return None  # a CRS may live in an extended VLR: laspy knows
                count = count64 or legacy_count
            fh.seek(header_size)
            vlrs = fh.read(max(0, offset_to_points - header_size))
    except OSError:
        return None
    keys, wkt, pos = None, None, 0
    for _ in range(n_vlrs):
        if pos + 54 > len(vlrs):
            return None
        user = vlrs[pos + 2:pos + 18].split(b"\0", 1)[0]
        rid, length = struct.unpack_from("<HH", vlrs, pos + 18)
        data = vlrs[pos + 54:pos + 54 + length]
        pos += 54 + length
        if user == b"laszip encoded":
            return None
        if user == b"LASF_Projection" and rid == 34735:
            keys = np.frombuffer(data[: len(data) // 2 * 2], dtype="<u2")
        elif user == b"LASF_Projection" and rid == 2112:
            wkt = data.split(b"\0", 1)[0].decode("latin-1")
    crs = None
    if wkt:
        crs = _crs_of_wkt(wkt)
    elif keys is not None and len(keys) >= 4:
        table = {int(k): (int(loc), int(val)) for k, loc, _, val in keys[4:4 + 4 * int(keys[3])].reshape(-1, 4)}
        if 4096 in table:
            return None  # vertical CRS too: let laspy/pyproj build the compound CRS
        for key in (3072, 2048):  # ProjectedCSTypeGeoKey, GeographicTypeGeoKey
            loc, val = table.get(key, (1, 0))
            if loc == 0 and 0 < val < 32767:
                crs = f"EPSG:{val}"
                break
        else:
            return None  # user-defined: laspy/pyproj
    mins = np.array([mx[1], mx[3], mx[5]])
    return _Header((major, minor), fmt, rec_len, offset_to_points, int(count), scales, offsets, mins, crs)


def _crs_of_wkt(wkt: str) -> str:
    try:
        import pyproj

        crs = pyproj.CRS.from_wkt(wkt)
        epsg = crs.to_epsg()
        return f"EPSG:{epsg}" if epsg else crs.to_wkt()
    except Exception:  # CRS is metadata; keep what the file says
        return wkt


def read_xyz(path: Path) -> PointCloud:
    """Read the coordinates of a LAS/LAZ file only (no attributes): the fast path.

    Uncompressed LAS is memory-mapped (the 12 bytes of X, Y, Z at the start of
    every record are read in place, nothing else is decoded) after reading its
    header directly (:func:`_plain_header`).  LAZ is decoded with lazrs on all
    cores and, for LAS 1.4 point formats 6-10 (layered chunks), only the X, Y
    and Z layers are decompressed.

    Damage confined to the other fields' layers of a LAZ file is therefore not
    seen here, and deliberately so: the header, the chunk table and every chunk's
    coordinates are checked (:func:`pcrecon.io.validate.las_header`,
    :func:`~pcrecon.io.validate.check_las_points`), and nothing read here depends
    on the unread bytes (LAZ compresses each layer on its own: a damaged
    intensity layer cannot change a decoded coordinate), so the result is the one
    an undamaged file gives.  Every reader of all fields (:func:`read`, the chunk
    streams) decodes those layers and refuses the file, with a message that says
    the coordinates are intact and that build accepts it.  Decoding every layer
    here only to check it would cost what the fast path saves.
    """
    facts = las_header(path)  # the same checks (and messages) as every other LAS reader
    plain = _plain_header(path)
    if plain is not None:
        n = plain.point_count
        if not n:
            return PointCloud(np.zeros((0, 3)), plain.offsets, {}, plain.crs, str(path))
        xyz, offset = _mapped_xyz(path, plain, n, plain.record_length, plain.offset_to_point_data)
        return _coordinate_cloud(xyz, offset, plain, plain.crs, path)
    import laspy

    try:
        with laspy.open(str(path)) as reader:
            header = reader.header
            compressed = header.are_points_compressed
    except Exception as exc:
        raise _unreadable(path, exc, all_fields=False) from exc
    n = int(header.point_count)
    if not n:
        return PointCloud(np.zeros((0, 3)), np.asarray(header.offsets), {}, _crs(header), str(path))
    xyz, offset = _read_points(path, header, n, compressed, laspy, facts)
    return _coordinate_cloud(xyz, offset, header, _crs(header), path)


def _coordinate_cloud(xyz: np.ndarray, offset: np.ndarray, header, crs: str | None, path: Path) -> PointCloud:
    # Coordinates made by _xyz_local from 32-bit integers: |X - shift| * scale
    # is at most (2**31 + |shift|) * |scale|, so they are all finite when that
    # bound is, and the cloud need not scan them for NaN (a corrupt header's
    # scale of NaN or 1e300 still goes through the full check and its error).
    scale, _, shift = local_frame(header)
    with np.errstate(over="ignore", invalid="ignore"):  # (an infinite bound is the answer, not an error)
        bound = (2.0**31 + np.abs(shift.astype(np.float64))) * np.abs(scale)
    if np.isfinite(bound).all():
        return PointCloud._of_finite(xyz, offset, {}, crs, str(path))
    return PointCloud(xyz, offset, {}, crs, str(path))


def _mapped_xyz(path: Path, header, n: int, size: int, start: int) -> tuple[np.ndarray, np.ndarray]:
    available = max(0, (Path(path).stat().st_size - start) // size)
    if available < n:
        raise CorruptFile(f"{path}: truncated: the header announces {n} points but only "
                          f"{available} could be read")
    # X, Y, Z are the first 12 bytes of every point format: a strided
    # (n, 3) int32 view of the mapped records, converted in one pass.
    mm = np.memmap(path, dtype=np.uint8, mode="r")
    try:
        ints = np.ndarray((n, 3), dtype="<i4", buffer=mm, offset=start, strides=(size, 4))
        return _xyz_local(ints, header)
    finally:
        del mm


def _read_points(path: Path, header, n: int, compressed: bool, laspy, facts) -> tuple[np.ndarray, np.ndarray]:
    if not compressed:
        return _mapped_xyz(path, header, n, header.point_format.size, int(header.offset_to_point_data))
    selection = laspy.DecompressionSelection.XY_RETURNS_CHANNEL | laspy.DecompressionSelection.Z
    backend = laspy.LazBackend.LazrsParallel
    if backend not in laspy.LazBackend.detect_available():  # pragma: no cover - lazrs is a dependency
        backend = None
    # X, Y, Z integers filled batch by batch (12 bytes a point), records of one batch at a time
    ints = np.empty((n, 3), dtype=np.int32)
    seen = 0
    try:
        with laspy.open(str(path), laz_backend=backend, decompression_selection=selection) as reader:
            while seen < n:
                points = reader.read_points(min(LAZ_READ_BATCH, n - seen))
                if not len(points):
                    break
                for j, name in enumerate("XYZ"):
                    ints[seen: seen + len(points), j] = points[name]
                seen += len(points)
                del points
    except Exception as exc:
        raise _unreadable(path, exc, all_fields=False) from exc
    if seen != n:
        raise CorruptFile(f"{path}: truncated: the header announces {n} points but only "
                          f"{seen} could be read")
    check_las_points(path, facts, ints)  # (damaged chunks decode into garbage, not errors)
    return _xyz_local(ints, header)


def _records(path: Path, chunk_size: int):
    """(header, point records) chunk by chunk, with the truncation checks."""
    import laspy

    facts = las_header(path)
    try:
        reader = laspy.open(str(path))
    except Exception as exc:
        raise _unreadable(path, exc) from exc
    with reader:
        header = reader.header
        seen = 0
        try:
            for points in reader.chunk_iterator(chunk_size):
                seen += len(points)
                if facts.compressed:
                    check_las_points(path, facts, _ints(points))
                yield header, points
        except CorruptFile:
            raise
        except Exception as exc:
            raise _unreadable(path, exc) from exc
        if seen != header.point_count:
            raise CorruptFile(
                f"{path}: truncated: the header announces {header.point_count} points but "
                f"only {seen} could be read"
            )


def iter_chunks(path: Path, chunk_size: int) -> Iterator[PointCloud]:
    """Stream a LAS/LAZ file chunk by chunk (memory bounded by ``chunk_size``)."""
    crs: list = []
    for header, points in _records(path, chunk_size):
        if not crs:
            crs.append(_crs(header))
        yield _to_cloud(points, header, path, crs[0])


def iter_xyz(path: Path, chunk_size: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(offset, local xyz) chunk by chunk, X/Y/Z only: the cheap path for virtual points."""
    for header, points in _records(path, chunk_size):
        scale, offset, shift = local_frame(header)
        xyz = np.empty((len(points), 3))
        for i, dim in enumerate(("X", "Y", "Z")):
            xyz[:, i] = (np.asarray(points[dim], dtype=np.int64) - shift[i]) * scale[i]
        yield offset, xyz


def _unreadable(path: Path, exc: Exception, all_fields: bool = True) -> CorruptFile:
    """Our message for a LAS/LAZ decoding failure (``all_fields``: of a reader of every field)."""
    why = _why(exc)
    if "fill whole buffer" in why or "unexpected end" in why.lower() or "eof" in why.lower():
        if all_fields and _xyz_layers_decode(path):
            # (the coordinate fast path of build decodes only these layers: say so, so that
            # "build accepts it, info refuses it" is not a contradiction to the user)
            return CorruptFile(f"{path}: damaged LAZ: the X, Y and Z layers decode but the other fields "
                               f"(intensity, classification, times...) do not ({why}); build, which reads "
                               "only X, Y and Z, accepts this file, commands that read every field refuse "
                               "it; rewrite it from its source")
        return CorruptFile(f"{path}: truncated or damaged LAZ: the compressed point data do not decode "
                           f"into the points the header announces ({why})")
    return CorruptFile(f"{path}: not a readable LAS/LAZ file ({why})")


def _xyz_layers_decode(path: Path) -> bool:
    """True when a LAZ file of layered chunks (point formats 6-10) decodes in X, Y, Z alone.

    Asked only after a full decode failed (the cost of one coordinate pass), to tell
    damage confined to the other fields' layers (which build's fast path never reads)
    from damage to the coordinates.
    """
    import laspy

    try:
        with laspy.open(str(path)) as reader:
            if not reader.header.are_points_compressed or reader.header.point_format.id < 6:
                return False
        read_xyz(path)
    except Exception:  # any failure: the coordinates are damaged too
        return False
    return True


def _why(exc: Exception) -> str:
    msg = str(exc).strip().splitlines()
    return msg[0] if msg else type(exc).__name__


def write(path: Path, cloud: PointCloud, scale: float = 0.0001, point_format: int | None = None,
          version: str = "1.4") -> None:
    """Write LAS/LAZ (LAZ when the suffix is .laz), atomically.

    Parameters
    ----------
    scale : float, metres
        Coordinate resolution (0.1 mm default).  When the cloud came from a LAS file
        its offset is kept, so unchanged points reproduce their integers.
    point_format : int or None
        LAS point format; default 7 when RGB is present, else 6 (LAS 1.4).
    """
    import laspy

    attrs = dict(cloud.attributes)
    has_rgb = "rgb" in attrs
    fmt = point_format if point_format is not None else (7 if has_rgb else 6)
    header = laspy.LasHeader(point_format=fmt, version=version)
    header.offsets = cloud.offset
    header.scales = np.array([scale] * 3)
    extra = []
    for name, value in sorted(attrs.items()):
        if name in ("intensity", "rgb", "classification"):
            continue
        value = np.asarray(value)
        if value.dtype == bool:
            value = value.astype(np.uint8)
        if value.ndim == 1:
            extra.append((name, value))
        elif value.ndim == 2 and value.shape[1] <= 3:
            extra.extend((f"{name}_{i}", value[:, i]) for i in range(value.shape[1]))
        else:
            raise InvalidPointCloud(f"{path}: attribute '{name}' of shape {value.shape} cannot be stored in LAS")
    for name, value in extra:
        dtype = value.dtype if value.dtype.kind in "iuf" else np.dtype(np.float64)
        header.add_extra_dim(laspy.ExtraBytesParams(name=name[:32], type=dtype))
    las = laspy.LasData(header)
    ints = np.round(cloud.xyz / scale)
    if np.abs(ints).max(initial=0) >= 2**31:
        raise InvalidPointCloud(
            f"{path}: coordinates too far from the offset for LAS integers at scale {scale}; "
            "use a coarser scale or rebase the cloud"
        )
    ints = ints.astype(np.int32)
    las.X, las.Y, las.Z = ints[:, 0], ints[:, 1], ints[:, 2]
    if "intensity" in attrs:
        las.intensity = np.clip(np.asarray(attrs["intensity"]), 0, 65535).astype(np.uint16)
    if has_rgb:
        rgb = np.clip(np.asarray(attrs["rgb"], dtype=np.float64) * 65535.0 + 0.5, 0, 65535).astype(np.uint16)
        las.red, las.green, las.blue = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    if "classification" in attrs:
        las.classification = np.asarray(attrs["classification"]).astype(np.uint8)
    for name, value in extra:
        las[name[:32]] = value
    if cloud.crs and cloud.crs.upper().startswith("EPSG:"):
        try:
            import pyproj  # noqa: F401  # laspy needs pyproj to encode a CRS

            header.add_crs(pyproj.CRS.from_user_input(cloud.crs))
        except Exception:
            pass  # CRS is metadata; the coordinates are still right without it
    with atomic_path(path) as tmp:
        las.write(str(tmp))
