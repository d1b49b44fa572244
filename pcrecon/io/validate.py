"""What a file's header claims, checked against the file before anything is allocated.

One check per format, shared by every reader and by the fast paths (the LAS
memory map of the build, the chunked virtual points of the voxel stage), so a
corrupt file gets the same message whichever command reads it.  A header that
lies (a count larger than the file can hold, an offset into the header, a record
length of 0, a scale of 1e300) is refused here, in our words, instead of making a
library allocate terabytes, divide by zero, hang or crash.

Limits (:data:`pcrecon.limits.LIMITS`) are named with their reason; messages quote them.
"""

from __future__ import annotations

import contextlib
import os
import struct
from pathlib import Path
from typing import Iterator

import numpy as np

from pcrecon.errors import CorruptFile, IfcError, InvalidPointCloud
from pcrecon.limits import limit


_LAS_MIN_RECORD = {0: 20, 1: 28, 2: 26, 3: 34, 4: 57, 5: 63, 6: 30, 7: 36, 8: 38, 9: 59, 10: 67}


class CorruptCoordinates(CorruptFile, InvalidPointCloud):
    """The file decodes, but into coordinates that are NaN, infinite or absurdly far."""


class CorruptIfc(CorruptFile, IfcError):
    """An IFC file that is not STEP, is cut short, or makes the IFC parser fail or crash."""


# --------------------------------------------------------------------------- LAS / LAZ
class LasFacts:
    """What the public header of a LAS/LAZ file says (after it was checked)."""

    def __init__(self, **kw) -> None:
        self.__dict__.update(kw)


def las_header(path: Path) -> LasFacts:
    """Check a LAS/LAZ public header against the file; returns its facts or raises.

    Checked: signature, version, header size, point-data offset (not inside the
    header, not past the end, room for the VLRs), point format and record length,
    point count against the bytes available, scales and offsets, and for
    uncompressed files a sample of the records against the header's bounds.
    """
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(375)
    bad = f"{path}: corrupt LAS header"
    if len(head) < 227 or head[:4] != b"LASF":
        raise CorruptFile(f"{path}: not a LAS/LAZ file (no LASF signature and {len(head)}-byte header)"
                          if head[:4] != b"LASF" else f"{bad}: the file ends inside the header ({size} bytes)")
    major, minor = head[24], head[25]
    header_size, offset, n_vlrs = struct.unpack_from("<HII", head, 94)
    fmt, rec_len, legacy = struct.unpack_from("<BHI", head, 104)
    scales = np.array(struct.unpack_from("<3d", head, 131))
    offsets = np.array(struct.unpack_from("<3d", head, 155))
    mx = np.array(struct.unpack_from("<6d", head, 179))
    if major != 1 or minor > 4:
        raise CorruptFile(f"{bad}: version {major}.{minor} (LAS 1.0-1.4 expected)")
    need = 375 if minor >= 4 else 227
    if header_size < need or header_size > size:
        raise CorruptFile(f"{bad}: header size {header_size} bytes (LAS {major}.{minor} needs {need}, "
                          f"the file has {size})")
    count = legacy
    if minor >= 4:
        if len(head) < 255:
            raise CorruptFile(f"{bad}: the file ends inside the LAS 1.4 header")
        count = struct.unpack_from("<Q", head, 247)[0] or legacy
    if offset < header_size or offset > size:
        raise CorruptFile(f"{bad}: the point data start at byte {offset}, "
                          + ("inside the header" if offset < header_size else f"past the end of the {size}-byte file"))
    if n_vlrs * 54 > offset - header_size:
        raise CorruptFile(f"{bad}: {n_vlrs} VLRs announced but only {offset - header_size} bytes before the points")
    compressed = bool(fmt & 0xC0)
    fid = fmt & 0x3F
    if fid not in _LAS_MIN_RECORD:
        raise CorruptFile(f"{bad}: point format {fid} (0-10 expected)")
    if rec_len < _LAS_MIN_RECORD[fid]:
        raise CorruptFile(f"{bad}: point record length {rec_len} bytes, format {fid} needs at least "
                          f"{_LAS_MIN_RECORD[fid]}")
    body = size - offset
    if compressed:
        most = body * int(limit("max_laz_points_per_byte"))
        if count > most:
            raise CorruptFile(f"{path}: truncated or corrupt LAZ: the header announces {count} points in "
                              f"{body} bytes of compressed data (at most {most} possible)")
        _check_laszip(path, header_size, offset, n_vlrs, rec_len, count, size)
    elif count * rec_len > body:
        raise CorruptFile(f"{path}: truncated: the header announces {count} points but only "
                          f"{body // rec_len} could be read")
    _check_scales(path, scales, offsets)
    facts = LasFacts(version=(major, minor), point_format=fid, compressed=compressed, record_length=rec_len,
                     offset_to_points=offset, point_count=int(count), scales=scales, offsets=offsets,
                     maxs=mx[0::2], mins=mx[1::2], file_size=size)
    if not compressed and count:
        _check_las_sample(path, facts)
    return facts


def _check_laszip(path: Path, header_size: int, offset: int, n_vlrs: int, rec_len: int, count: int,
                  size: int) -> None:
    # The LAZ decoder (lazrs) trusts its VLR and chunk table: random bytes there made
    # it ask for 36 GB and abort the process.  Checked: the laszip VLR (items whose
    # sizes add up to the record length, a chunk size) and the chunk table's place
    # and chunk count.
    bad = f"{path}: corrupt LAZ"
    with open(path, "rb") as fh:
        fh.seek(header_size)
        vlrs = fh.read(offset - header_size)
        fh.seek(offset)
        start = fh.read(8)
        laz = None
        pos = 0
        for _ in range(n_vlrs):
            if pos + 54 > len(vlrs):
                raise CorruptFile(f"{bad}: the VLRs run past the start of the point data")
            user = vlrs[pos + 2:pos + 18].split(b"\0", 1)[0]
            rid, length = struct.unpack_from("<HH", vlrs, pos + 18)
            if user == b"laszip encoded" and rid == 22204:
                laz = vlrs[pos + 54:pos + 54 + length]
            pos += 54 + length
        if laz is None or len(laz) < 34:
            raise CorruptFile(f"{bad}: compressed points but no valid laszip VLR")
        compressor, coder = struct.unpack_from("<HH", laz, 0)
        chunk_size, = struct.unpack_from("<I", laz, 12)
        n_items, = struct.unpack_from("<H", laz, 32)
        items = [struct.unpack_from("<HHH", laz, 34 + 6 * i) for i in range(n_items) if 34 + 6 * i + 6 <= len(laz)]
        if compressor not in (1, 2, 3) or coder != 0 or not 1 <= n_items <= 16 or len(items) != n_items:
            raise CorruptFile(f"{bad}: laszip VLR with compressor {compressor}, coder {coder}, {n_items} items")
        if sum(it[1] for it in items) != rec_len:
            raise CorruptFile(f"{bad}: laszip items of {sum(it[1] for it in items)} bytes for records of {rec_len}")
        if chunk_size == 0:
            raise CorruptFile(f"{bad}: laszip chunk size 0")
        if len(start) < 8:
            raise CorruptFile(f"{path}: truncated LAZ: no chunk table offset")
        table, = struct.unpack("<q", start)
        if table == -1:
            return  # (written by a streaming writer: the offset is at the end of the file)
        if not offset + 8 <= table <= size - 8:
            raise CorruptFile(f"{path}: truncated or corrupt LAZ: the chunk table is announced at byte {table} "
                              f"of a {size}-byte file")
        fh.seek(table)
        version, n_chunks = struct.unpack("<II", fh.read(8))
        if chunk_size != 0xFFFFFFFF:
            expected = -(-count // chunk_size)
            if n_chunks != expected and count:
                raise CorruptFile(f"{bad}: {n_chunks} chunks in the chunk table, {count} points in chunks of "
                                  f"{chunk_size} make {expected}")
        elif n_chunks > max(count, 1) or n_chunks * 1 > size:
            raise CorruptFile(f"{bad}: {n_chunks} chunks announced for {count} points")


def _check_scales(path: Path, scales: np.ndarray, offsets: np.ndarray) -> None:
    lo, hi, far = limit("min_las_scale"), limit("max_las_scale"), limit("max_coordinate_m")
    for axis, s, o in zip("XYZ", scales, offsets):
        if not (np.isfinite(s) and lo <= abs(s) <= hi):
            raise CorruptCoordinates(f"{path}: corrupt LAS header: {axis} scale factor {s:g} (usable: {lo:g} to "
                                     f"{hi:g}) would make the coordinates NaN or infinite or meaningless")
        if not (np.isfinite(o) and abs(o) <= far):
            raise CorruptCoordinates(f"{path}: corrupt LAS header: {axis} offset {o:g} m is NaN or infinite or "
                                     f"beyond the {far:g} m any survey coordinate stays within")


def _check_las_sample(path: Path, f: LasFacts) -> None:
    # Evenly spaced records, X/Y/Z only, read in place (uncompressed LAS)
    n = f.point_count
    mm = np.memmap(path, dtype=np.uint8, mode="r")
    try:
        ints = np.ndarray((n, 3), dtype="<i4", buffer=mm, offset=f.offset_to_points, strides=(f.record_length, 4))
        check_las_points(path, f, ints)
    finally:
        del mm


def check_las_points(path: Path, f: LasFacts, ints) -> None:
    """Check a sample of decoded X/Y/Z integers ((n, 3), any array) against the header.

    Corrupt point data (a header followed by random bytes, a damaged LAZ chunk) put
    a share of the records outside the header's bounds and most of those beyond any
    survey's range; a valid file puts none.  Evenly spaced records are checked
    (:data:`pcrecon.limits.LIMITS` ``las_bounds_sample``), so the cost does not grow with the file.
    """
    n = len(ints)
    if not n:
        return
    k = int(min(n, limit("las_bounds_sample")))
    idx = np.unique(np.linspace(0, n - 1, k).astype(np.int64))
    xyz = np.asarray(ints[idx], dtype=np.float64) * f.scales + f.offsets
    share = limit("las_bounds_outside_fraction")
    far = limit("max_coordinate_m")
    beyond = int((np.abs(xyz) > far).any(axis=1).sum())
    if beyond > share * len(xyz):
        raise CorruptCoordinates(f"{path}: corrupt LAS point data: {beyond} of {len(xyz)} sampled points lie "
                                 f"beyond {far:g} m")
    lo, hi = f.mins, f.maxs
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or (lo == 0).all() and (hi == 0).all() or (hi < lo).any():
        return  # bounds not filled in by the writer: nothing to compare with
    tol = np.maximum(np.maximum(0.01 * (hi - lo), 10 * np.abs(f.scales)), 0.01)
    out = int(((xyz < lo - tol) | (xyz > hi + tol)).any(axis=1).sum())
    if out > share * len(xyz):
        raise CorruptFile(f"{path}: corrupt LAS point data: {out} of {len(xyz)} sampled points lie outside the "
                          f"bounds the header gives ({lo.round(3).tolist()} to {hi.round(3).tolist()}); if only "
                          "the header is wrong, rewrite the file (e.g. pdal translate) to fix its bounds")


def check_coordinate_range(path: Path, cloud) -> None:
    """Refuse coordinates beyond the named limit (random bytes read as float64 give 1e300)."""
    far = limit("max_coordinate_m")
    xyz = np.asarray(cloud.xyz)
    worst = float(max(np.abs(xyz.min(axis=0) + cloud.offset).max(), np.abs(xyz.max(axis=0) + cloud.offset).max()))
    if worst > far:
        raise CorruptCoordinates(f"{path}: coordinates reach {worst:.3g} m, beyond the {far:g} m any survey "
                                 "coordinate stays within (damaged values?)")


# --------------------------------------------------------------------------- PCD
_PCD_KIND = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
             ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def pcd_layout(path: Path, header: dict, body: int) -> tuple:
    """Check a parsed PCD header against the ``body`` bytes after it.

    Returns ``(fields, counts, dtypes, npts, kind)``.  FIELDS, SIZE, TYPE and COUNT
    must have one entry per field; POINTS must be >= 0 and equal WIDTH x HEIGHT; the
    binary body must hold exactly POINTS records (a float64 body under SIZE 4 is
    twice as long); a compressed block must announce exactly the records' size.
    """
    bad = f"{path}: corrupt PCD header"
    try:
        fields = header["FIELDS"]
        sizes = [int(s) for s in header["SIZE"]]
        types = [t.upper() for t in header["TYPE"]]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        width = int(header["WIDTH"][0]) if "WIDTH" in header else None
        height = int(header["HEIGHT"][0]) if "HEIGHT" in header else 1
        npts = int(header["POINTS"][0]) if "POINTS" in header else None
        kind = header["DATA"][0].lower()
    except KeyError as exc:
        raise CorruptFile(f"{bad}: no {exc.args[0]} line") from None
    except (ValueError, IndexError):
        raise CorruptFile(f"{bad}: SIZE, COUNT, WIDTH, HEIGHT and POINTS must be integers") from None
    if not (len(fields) == len(sizes) == len(types) == len(counts)) or not fields:
        raise CorruptFile(f"{bad}: {len(fields)} FIELDS but {len(sizes)} SIZE, {len(types)} TYPE and "
                          f"{len(counts)} COUNT entries")
    dup = sorted({f for f in fields if fields.count(f) > 1 and f != "_"})  # ("_": PCL's padding)
    if dup:
        raise CorruptFile(f"{bad}: field(s) {', '.join(dup)} appear twice")
    try:
        dtypes = [_PCD_KIND[(t, s)] for t, s in zip(types, sizes)]
    except KeyError:
        raise CorruptFile(f"{bad}: TYPE/SIZE pairs {list(zip(types, sizes))} (F 4/8, I or U 1/2/4/8 expected)") from None
    if any(c < 1 for c in counts):
        raise CorruptFile(f"{bad}: COUNT values must be >= 1, got {counts}")
    if npts is None:
        if width is None:
            raise CorruptFile(f"{bad}: neither POINTS nor WIDTH")
        npts = width * height
    if npts < 0 or (width is not None and (width < 0 or height < 0)):
        raise CorruptFile(f"{bad}: negative point count (POINTS {npts}, WIDTH {width}, HEIGHT {height})")
    if width is not None and width * height != npts:
        raise CorruptFile(f"{bad}: POINTS {npts} but WIDTH x HEIGHT = {width} x {height} = {width * height}")
    if not {"x", "y", "z"} <= set(fields):
        raise CorruptFile(f"{path}: PCD has no x/y/z fields (found {fields})")
    record = sum(c * np.dtype(d).itemsize for c, d in zip(counts, dtypes))
    if kind == "binary":
        if body < npts * record:
            raise CorruptFile(f"{path}: truncated: header announces {npts} points, file has {body // record}")
        if body - npts * record >= record:
            raise CorruptFile(f"{path}: corrupt PCD: the binary body has {body} bytes, {npts} records of "
                              f"{record} bytes (SIZE {' '.join(map(str, sizes))}) make {npts * record}")
    elif kind == "ascii":
        if npts > body:  # (a value and its line end take 2 bytes at least)
            raise CorruptFile(f"{path}: truncated: header announces {npts} points in {body} bytes of text")
    elif kind != "binary_compressed":
        raise CorruptFile(f"{bad}: unknown DATA kind '{kind}' (ascii, binary or binary_compressed)")
    return fields, counts, dtypes, npts, kind, record


def pcd_compressed_sizes(path: Path, raw: bytes, pos: int, npts: int, record: int) -> tuple[int, int]:
    """(compressed, uncompressed) sizes of a binary_compressed PCD block, checked."""
    if len(raw) - pos < 8:
        raise CorruptFile(f"{path}: truncated compressed PCD (no size words)")
    csize, usize = struct.unpack("<II", raw[pos:pos + 8])
    if len(raw) - pos - 8 < csize:
        raise CorruptFile(f"{path}: truncated: compressed block of {csize} bytes, file has {len(raw) - pos - 8}")
    if usize != npts * record:
        raise CorruptFile(f"{path}: corrupt PCD: the compressed block unpacks to {usize} bytes, {npts} points "
                          f"of {record} bytes need {npts * record}")
    ratio = limit("max_lzf_ratio")
    if usize > ratio * max(csize, 1) + 1024:
        raise CorruptFile(f"{path}: corrupt PCD: {csize} compressed bytes cannot unpack to {usize} "
                          f"(LZF expands at most {ratio:g}x)")
    return csize, usize


# --------------------------------------------------------------------------- E57
def e57_header(path: Path) -> None:
    """Check the E57 file header: signature, version, physical length = file size, XML section inside."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(48)
    if len(head) < 48 or head[:8] != b"ASTM-E57":
        raise CorruptFile(f"{path}: not an E57 file (no ASTM-E57 signature)")
    major, minor, length, xml_off, xml_len, page = struct.unpack_from("<IIQQQQ", head, 8)
    if major != 1:
        raise CorruptFile(f"{path}: corrupt E57 header: version {major}.{minor} (1.x expected)")
    if length != size:
        what = "truncated" if length > size else "corrupt"
        raise CorruptFile(f"{path}: {what} E57: the header announces {length} bytes, the file has {size}")
    if page < 64 or xml_off >= size or xml_len == 0 or xml_off + xml_len > size:
        raise CorruptFile(f"{path}: corrupt E57 header: XML section at {xml_off} (+{xml_len}) "
                          f"in a {size}-byte file, page size {page}")


@contextlib.contextmanager
def quiet_native() -> Iterator[None]:
    """Silence what a C++ library prints on the process's stdout/stderr (libE57's dumps).

    Our own message comes from the exception; the library's dump would break the
    one-line promise.  File descriptors 1 and 2 point at /dev/null meanwhile.
    """
    import sys

    for s in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            s.flush()
    saved = []
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
            except OSError:
                pass
        yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


# --------------------------------------------------------------------------- IFC
def ifc_file(path: Path) -> None:
    """Check an IFC (STEP) file is complete before ifcopenshell parses it.

    ifcopenshell crashes the process on some damaged files; a file cut short (no
    ``END-ISO-10303-21;``) or one that is not STEP is refused here, and the file is
    then parsed once in a forked child (:func:`guarded_ifc_open`) before the real open.
    """
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(4096)
        fh.seek(max(0, size - 4096))
        tail = fh.read()
    if path.suffix.lower() in (".ifczip", ".ifcxml"):
        return  # (other containers: ifcopenshell's own checks)
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"ISO-10303-21;"):
        raise CorruptIfc(f"{path}: not an IFC file (a STEP file starts with ISO-10303-21;)")
    if b"HEADER;" not in head or b"FILE_SCHEMA" not in head:
        raise CorruptIfc(f"{path}: corrupt IFC: no HEADER section with FILE_SCHEMA at the start")
    if not tail.rstrip().endswith(b"END-ISO-10303-21;"):
        raise CorruptIfc(f"{path}: truncated IFC: the file does not end with END-ISO-10303-21; "
                          "(cut short while copying or writing?)")
    if b"ENDSEC;" not in tail:
        raise CorruptIfc(f"{path}: truncated IFC: no ENDSEC; before the end of the file")


def guarded_ifc_open(path: Path, timeout: float = 120.0) -> None:
    """Parse ``path`` with ifcopenshell in a forked child first: a crash there is our error.

    Linux only (fork); elsewhere nothing is done.  The child exits 0 when the file
    opened, 3 when ifcopenshell raised (the caller's open then raises the same, safely);
    an end by a signal means it crashed, refused here.
    ifcopenshell is imported before the fork, so the child only parses (about 0.1 s
    per MB).  A child still parsing after ``timeout`` is ended and the file trusted.
    """
    import sys
    import time

    if not sys.platform.startswith("linux"):
        return
    import ifcopenshell

    from pcrecon.signals import signals_deferred

    with signals_deferred():  # (a signal raised inside a fork handler would be lost)
        pid = os.fork()
    if pid == 0:  # pragma: no cover - runs in the child
        code = 3
        try:
            import faulthandler

            faulthandler.disable()  # (a crash here is the answer, not something to report)
            # (no flushing of Python's streams here: another thread may hold their locks)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            ifcopenshell.open(str(path))
            code = 0
        except BaseException:
            code = 3
        os._exit(code)
    end = time.monotonic() + timeout
    while True:
        try:
            done, status = os.waitpid(pid, os.WNOHANG)
        except BaseException:
            with contextlib.suppress(OSError):  # (interrupted: the child must not outlive us)
                os.kill(pid, 9)
                os.waitpid(pid, 0)
            raise
        if done:
            break
        if time.monotonic() > end:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            return
        time.sleep(0.005)
    if os.WIFSIGNALED(status):
        raise CorruptIfc(f"{path}: corrupt IFC: the IFC parser crashed on this file "
                         f"(signal {os.WTERMSIG(status)}); repair or re-export it")
    # (exit 3: ifcopenshell raised, which the caller's own open reports in its words)
