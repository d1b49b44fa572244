"""ASCII point files: XYZ, TXT, PTS, CSV, ASC.

The delimiter (comma, semicolon, tab or spaces) and a header line are detected;
a PTS point-count line is skipped.  Columns: x y z, then optionally intensity
and r g b (0-255 or 0-1), or named columns when a header gives names.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import CorruptFile

_NUM = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _split(line: str, delim: str | None) -> list[str]:
    return [t for t in (line.split(delim) if delim else line.split())]


def _detect(lines: list[str]) -> str | None:
    sample = [ln for ln in lines if ln.strip()][:50]
    for d in (",", ";", "\t"):
        if sample and all(d in ln for ln in sample[-min(len(sample), 10):]):
            return d
    return None


def read(path: Path) -> PointCloud:
    with open(path, "rb") as fh:
        head = fh.read(65536)
    if b"\x00" in head:
        raise CorruptFile(f"{path}: looks binary, not an ASCII point file")
    import itertools

    # Only the head is needed to detect delimiter and header; the body goes to loadtxt.
    with open(path, encoding="latin-1") as fh:
        lines = [ln.rstrip("\r\n") for ln in itertools.islice(fh, 1000)]
    delim = _detect(lines[:200])
    names: list[str] | None = None
    announced = None
    start = 0
    # skip blank/comment lines and at most two header lines (PTS count, column names)
    for _ in range(3):
        while start < len(lines) and (not lines[start].strip() or lines[start].lstrip().startswith(("#", "//"))):
            start += 1
        if start >= len(lines):
            break
        tok = [t.strip() for t in _split(lines[start], delim)]
        if len(tok) == 1 and _NUM.match(tok[0]) and path.suffix.lower() == ".pts":
            announced = float(tok[0])
            start += 1  # PTS: number of points
            continue
        if tok and not all(_NUM.match(t) for t in tok if t):
            if names is None and all(re.match(r"^[A-Za-z_\"'//][\w \"'/]*$", t) for t in tok if t):
                names = [t.strip("\"' /").lower() for t in tok]
                start += 1
                continue
            break
        break
    if not any(ln.strip() for ln in lines[start:]):
        return PointCloud(np.zeros((0, 3)), source=str(path))
    body = None
    try:
        # np.loadtxt straight from the file is ~2x faster than from a list of lines
        table = np.loadtxt(path, delimiter=delim, dtype=np.float64, ndmin=2, skiprows=start,
                           comments="#", encoding="latin-1")  # one-char comments: numpy's fast path
    except ValueError as exc:
        body = [ln for ln in path.read_text(encoding="latin-1").splitlines()[start:]
                if ln.strip() and not ln.lstrip().startswith("#")]
        bad = next((i for i, ln in enumerate(body) if not all(_NUM.match(t.strip()) for t in _split(ln, delim) if t.strip())), None)
        where = f" (line '{body[bad][:60]}')" if bad is not None else ""
        raise CorruptFile(f"{path}: not a table of numbers{where}; expected x y z [intensity] [r g b] per line") from exc
    if announced is not None and announced != len(table):
        raise CorruptFile(f"{path}: the PTS count line announces {announced:g} points, the file has {len(table)}")
    if table.shape[1] < 3:
        raise CorruptFile(f"{path}: expected at least 3 numeric columns (x y z), found {table.shape[1]}")
    if not np.isfinite(table[:, :3]).all():
        from pcrecon.errors import InvalidPointCloud

        bad = int((~np.isfinite(table[:, :3]).all(axis=1)).sum())
        raise InvalidPointCloud(f"{path}: {bad} points have NaN or infinite coordinates")
    attrs: dict[str, np.ndarray] = {}
    ncol = table.shape[1]
    if names and len(names) == ncol:
        idx = {n: i for i, n in enumerate(names)}
        xi = [idx.get(a, i) for i, a in enumerate(("x", "y", "z"))]
        xyz = table[:, xi]
        used = set(xi)
        for key in ("intensity", "i", "reflectance"):
            if key in idx:
                attrs["intensity"] = table[:, idx[key]].astype(np.float32)
                used.add(idx[key])
                break
        rgbk = next((k for k in (("r", "g", "b"), ("red", "green", "blue")) if set(k) <= set(idx)), None)
        if rgbk:
            c = table[:, [idx[k] for k in rgbk]]
            attrs["rgb"] = (c / (255.0 if c.max(initial=0) > 1 else 1.0)).astype(np.float32)
            used |= {idx[k] for k in rgbk}
        for n, i in idx.items():
            if i not in used:
                attrs[re.sub(r"\W", "_", n)] = table[:, i]
    else:
        xyz = table[:, :3]
        rest = table[:, 3:]
        if rest.shape[1] in (1, 4, 5):
            attrs["intensity"] = rest[:, 0].astype(np.float32)
            rest = rest[:, 1:]
        if rest.shape[1] >= 3:
            c = rest[:, :3]
            attrs["rgb"] = (c / (255.0 if c.max(initial=0) > 1 else 1.0)).astype(np.float32)
            rest = rest[:, 3:]
        for i in range(rest.shape[1]):
            attrs[f"field_{i}"] = rest[:, i]
    return PointCloud.from_global(xyz, attrs, None, str(path))
