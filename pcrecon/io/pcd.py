"""PCD (Point Cloud Library) reader: ascii, binary and binary_compressed.

Hand-written because Open3D's reader keeps only xyz/rgb/normals and drops
other fields, and no maintained Python package decodes PCL's LZF-compressed
variant; the LZF decoder below follows liblzf's format (about 0.2 s for the 112 k
point room scans of the PCL tutorials).  The header's VIEWPOINT is the scan's
station (:func:`stations`, read through :func:`pcrecon.io.read_scan`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile, InvalidPointCloud
from pcrecon.io.validate import pcd_compressed_sizes, pcd_layout


def lzf_decompress(data: bytes, out_len: int) -> bytes:
    """Decode an LZF stream (liblzf format) into exactly ``out_len`` bytes."""
    out = bytearray(out_len)
    i = o = 0
    n = len(data)
    while i < n:
        ctrl = data[i]
        i += 1
        if ctrl < 32:
            run = ctrl + 1
            if o + run > out_len or i + run > n:
                raise ValueError("LZF literal run overflows")
            out[o:o + run] = data[i:i + run]
            i += run
            o += run
        else:
            length = ctrl >> 5
            ref = o - ((ctrl & 0x1F) << 8) - 1
            if length == 7:
                length += data[i]
                i += 1
            ref -= data[i]
            i += 1
            length += 2
            if ref < 0 or o + length > out_len:
                raise ValueError("LZF back-reference out of range")
            if ref + length <= o:
                out[o:o + length] = out[ref:ref + length]
            else:  # overlapping copy repeats the last (o - ref) bytes
                period = o - ref
                pattern = bytes(out[ref:o])
                reps = pattern * (length // period + 1)
                out[o:o + length] = reps[:length]
            o += length
    if o != out_len:
        raise ValueError(f"LZF stream decoded to {o} bytes, expected {out_len}")
    return bytes(out)


def _header(path: Path, raw: bytes) -> tuple[dict, int]:
    """The header's keywords (upper case) -> their values, and where the data starts."""
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        nl = raw.find(b"\n", pos)
        if nl < 0:
            raise CorruptFile(f"{path}: not a PCD file (no DATA line in the header)")
        line = raw[pos:nl].decode("latin-1").strip()
        pos = nl + 1
        if not line or line.startswith("#"):
            continue
        tok = line.split()
        header[tok[0].upper()] = tok[1:]
        if tok[0].upper() == "DATA":
            return header, pos
        if len(header) > 20:
            raise CorruptFile(f"{path}: not a PCD file (header has no DATA line)")


#: the VIEWPOINT PCL writes when no sensor pose was set (``sensor_origin_`` zero,
#: ``sensor_orientation_`` the identity quaternion): every file PCL saves has a VIEWPOINT
IDENTITY_VIEWPOINT = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
#: an identity VIEWPOINT is the scanner's station only when the points are one scan seen
#: from the origin (:func:`pcrecon.io.stations.seen_from`): at most this share of them
#: behind a nearer return in their direction.  Tuned on PCL's room scans and the first
#: station of the office/hallway/stairway samples (one scan from its station 0.2-0.8 %;
#: merged, or seen from 3 m away, 5.8-38 %); held out: the samples' other stations alone
#: 0.1-0.9 %, merged 3.7-55 %, random_room seeds 100-103 alone 0.0 %, merged 5.3-12 %,
#: seen from 2 m away 2.1-11 % ...
VIEWPOINT_MAX_BEHIND = 0.02
#: ... and the origin surrounded in plan: every 45-degree sector holding at least this
#: share of the points (one 360-degree scan from its station 10.9-12.5 %; from 2 m away
#: 0-2.2 %, an origin at a corner of the points or far from them 0; a scanner with a
#: narrower field of view, as the real pumpA E57 scan, is refused: its stations are then
#: estimated or given)
VIEWPOINT_MIN_SECTOR = 0.05
#: bytes read for the header when only the VIEWPOINT is wanted (PCL headers are ~200 bytes)
_HEADER_BYTES = 1 << 16


def stations(path: Path, cloud: PointCloud | None = None) -> np.ndarray | None:
    """The file's VIEWPOINT as its one scanner station, (1, 3) float64 global metres, or None.

    PCL keeps the points as stored and the viewpoint beside them, in the points' frame
    (``sensor_origin_``, which its normal estimation takes as the viewpoint), so the
    station is the translation ``tx ty tz``; the orientation does not move a position.

    Which VIEWPOINT is a station (issue 20):

    * a VIEWPOINT other than PCL's default is a pose someone set: it is the station;
    * the default ``0 0 0 1 0 0 0`` is written for every file whether or not a sensor
      stood at the origin, so the header alone cannot tell.  A sensor's own frame puts
      it there: PCL's real room scans (tutorials/room_scan1/2.pcd) are 360-degree scans
      in the scanner's frame, floor 1.3 m below the origin and ceiling 1.7 m above, a
      0.8 m floor shadow (the tripod's blind cone) and the densest ceiling right above
      it, every direction around it covered, 0.2-0.3 % of points behind a nearer one
      seen from there; the reconstruction's own estimate lands within 0.13 m of it.  A
      cloud registered, merged or converted into another frame keeps the default too,
      with no scanner at its origin (a corner of the site, kilometres away, or among
      points seen from elsewhere).  So the default is the station only when the points
      say a scanner stood there (:data:`VIEWPOINT_MAX_BEHIND`,
      :data:`VIEWPOINT_MIN_SECTOR`), else None (stations are then estimated or given).

    ``cloud``: the file's points already read (:func:`read`), to test the default
    viewpoint without reading the file again.  :class:`CorruptFile` for a VIEWPOINT that
    is not seven finite numbers.
    """
    with open(path, "rb") as fh:
        raw = fh.read(_HEADER_BYTES)
    try:
        header, _ = _header(path, raw)
    except CorruptFile:  # a header longer than the prefix (comments): the whole file
        header, _ = _header(path, path.read_bytes())
    if "VIEWPOINT" not in header:
        return None
    try:
        vp = np.asarray([float(v) for v in header["VIEWPOINT"]], dtype=np.float64)
    except ValueError:
        vp = np.zeros(0)
    if vp.shape != (7,) or not np.isfinite(vp).all():
        raise CorruptFile(f"{path}: VIEWPOINT must be 7 finite numbers (tx ty tz qw qx qy qz), "
                          f"got {' '.join(header['VIEWPOINT'])!r}")
    station = vp[None, :3].copy()
    if not np.array_equal(vp, IDENTITY_VIEWPOINT):
        return station
    from pcrecon.io.scan import STATION_INDEX_NAMES, station_index_of
    from pcrecon.io.stations import seen_from

    indexed = set(STATION_INDEX_NAMES) & set(header.get("FIELDS", ()))
    if cloud is None or (indexed and station_index_of(cloud) is None):  # (a coordinates-only read)
        cloud = read(path)
    sidx = station_index_of(cloud)
    if sidx is not None and len(np.unique(sidx[sidx >= 0])) > 1:
        return None  # points marked as several scans: one viewpoint is not their stations
    behind, sector = seen_from(cloud.xyz, station[0] - cloud.offset)
    return station if behind <= VIEWPOINT_MAX_BEHIND and sector >= VIEWPOINT_MIN_SECTOR else None


def read(path: Path) -> PointCloud:
    raw = path.read_bytes()
    header, pos = _header(path, raw)
    fields, counts, dtypes, npts, kind, record = pcd_layout(path, header, len(raw) - pos)
    try:
        cols = _columns(path, raw, pos, kind, fields, counts, dtypes, npts, record)
    except CorruptFile:
        raise
    except ValueError as exc:
        raise CorruptFile(f"{path}: cannot decode PCD {kind} data ({exc})") from exc
    with np.errstate(invalid="ignore", over="ignore"):  # (signalling NaNs of a damaged body: refused below)
        xyz = np.stack([cols.pop("x"), cols.pop("y"), cols.pop("z")], 1).astype(np.float64)
    # PCL marks the missing returns of an organised cloud (HEIGHT > 1, one
    # record per pixel of the scanner's grid) with NaN: they are not points, and
    # are dropped.  Anywhere else a NaN or infinite row is damage, refused.
    keep = np.isfinite(xyz).all(axis=1)
    organised = int(header.get("HEIGHT", ["1"])[0]) > 1
    if not keep.all() and (not organised or np.isinf(xyz).any()):
        bad = int((~keep).sum())
        raise InvalidPointCloud(f"{path}: {bad} of {len(xyz)} points have NaN or infinite coordinates "
                                "(only an organised cloud, HEIGHT > 1, may mark missing returns with NaN)")
    attrs: dict[str, np.ndarray] = {}
    for key in ("rgb", "rgba"):
        if key in cols:
            packed = np.ascontiguousarray(cols.pop(key))
            u = packed.view(np.uint32) if packed.dtype.itemsize == 4 else packed.astype(np.uint32)
            rgb = np.stack([(u >> 16) & 255, (u >> 8) & 255, u & 255], 1).astype(np.float32) / 255.0
            attrs["rgb"] = rgb
    if "intensity" in cols:
        attrs["intensity"] = cols.pop("intensity").astype(np.float32)
    if {"normal_x", "normal_y", "normal_z"} <= set(cols):
        attrs["normals"] = np.stack([cols.pop("normal_x"), cols.pop("normal_y"), cols.pop("normal_z")], 1).astype(np.float32)
    for f in list(cols):
        if f == "_":  # PCL padding fields
            cols.pop(f)
    attrs.update(cols)
    if not keep.all():
        xyz = xyz[keep]
        attrs = {k: v[keep] for k, v in attrs.items()}
    cloud = PointCloud.from_global(xyz, attrs, None, str(path))
    return cloud


def _columns(path: Path, raw: bytes, pos: int, kind: str, fields, counts, dtypes, npts: int,
             record: int) -> dict:
    """Field name -> (n,) or (n, count) array of the PCD body (sizes already checked)."""
    cols: dict[str, np.ndarray] = {}
    if kind == "ascii":
        lines = [ln for ln in raw[pos:].decode("latin-1").split("\n") if ln.strip()]
        if len(lines) != npts:
            what = "truncated" if len(lines) < npts else "corrupt PCD"
            raise CorruptFile(f"{path}: {what}: header announces {npts} points, file has {len(lines)}")
        width = sum(counts)
        table = np.loadtxt(lines, dtype=np.float64, ndmin=2) if npts else np.zeros((0, width))
        if table.shape[1] != width:
            raise CorruptFile(f"{path}: corrupt PCD: the data lines have {table.shape[1]} values, "
                              f"the header's fields {width}")
        c = 0
        for f, cnt, dt in zip(fields, counts, dtypes):
            v = table[:, c:c + cnt]
            if f == "rgb" or f == "rgba":
                v = v.astype(np.float32 if dt == "f4" else np.uint32)
            cols[f] = v[:, 0] if cnt == 1 else v
            c += cnt
    elif kind == "binary":
        dtype = np.dtype([(f, dt, (cnt,)) if cnt > 1 else (f, dt) for f, cnt, dt in zip(fields, counts, dtypes)])
        arr = np.frombuffer(raw, dtype=dtype, count=npts, offset=pos)
        cols = {f: np.array(arr[f]) for f in fields}
    else:  # binary_compressed
        csize, usize = pcd_compressed_sizes(path, raw, pos, npts, record)
        data = lzf_decompress(raw[pos + 8:pos + 8 + csize], usize)
        off = 0
        # binary_compressed stores the data column by column (struct of arrays)
        for f, cnt, dt in zip(fields, counts, dtypes):
            nbytes = npts * cnt * np.dtype(dt).itemsize
            v = np.frombuffer(data, dtype=dt, count=npts * cnt, offset=off)
            cols[f] = v.reshape(npts, cnt)[:, 0].copy() if cnt == 1 else v.reshape(npts, cnt).copy()
            off += nbytes
    return cols
