"""Preparing a scan for display: decimation to a point budget, colours, offsets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class ScanDisplay:
    """What the viewport shows of a scan; the full cloud stays on disk.

    Parameters
    ----------
    path : str
        The scan file (re-read in full for processing).
    n_total : int
        Points in the file.
    xyz : (m, 3) float32, metres
        Display points in the scene frame (near the origin).
    colors : (m, 4) float32 in [0, 1]
        RGBA per display point.
    scene_offset : (3,) float64
        Global coordinate of the scene origin: ``global = scene + scene_offset``.
    color_source : str
        "rgb", "intensity" or "height".
    """

    path: str
    n_total: int
    xyz: np.ndarray
    colors: np.ndarray
    scene_offset: np.ndarray
    color_source: str


def decimate(n: int, budget: int, seed: int = 0) -> np.ndarray:
    """Indices of at most ``budget`` of ``n`` points, uniformly at random, sorted.

    Seeded so the same scan always shows the same subset.
    """
    if budget <= 0 or n <= budget:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=budget, replace=False))


def _normalise(v: np.ndarray) -> np.ndarray:
    lo, hi = np.percentile(v, [1, 99]) if v.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    return np.clip((v - lo) / (hi - lo), 0.0, 1.0)


def colours(cloud, idx: np.ndarray, prefer: str = "auto") -> tuple[np.ndarray, str]:
    """RGBA colours for the display points: RGB if present, else intensity, else height."""
    attrs = cloud.attributes
    if prefer in ("auto", "rgb") and "rgb" in attrs:
        rgb = np.asarray(attrs["rgb"], dtype=np.float32)[idx]
        src = "rgb"
    elif prefer in ("auto", "intensity", "rgb") and "intensity" in attrs:
        g = _normalise(np.asarray(attrs["intensity"], dtype=np.float64)[idx]).astype(np.float32)
        rgb = np.repeat(g[:, None], 3, axis=1)
        src = "intensity"
    else:
        h = _normalise(cloud.xyz[idx, 2]).astype(np.float32)
        rgb = np.c_[h, 0.5 + 0.0 * h, 1.0 - h].astype(np.float32)
        src = "height"
    return np.c_[rgb, np.ones(len(rgb), np.float32)], src


def prepare_scan(path: str, budget: int = 2_000_000, color: str = "auto", seed: int = 0) -> ScanDisplay:
    """Read a scan and choose what to display.

    The scene frame is the cloud's local frame (pcrecon already stores small local
    coordinates plus a global offset), so georeferenced scans sit near the origin
    and the offset is remembered on the object.
    """
    from pcrecon import io

    cloud = io.read(path)
    idx = decimate(len(cloud), budget, seed)
    rgba, src = colours(cloud, idx, color)
    return ScanDisplay(str(path), len(cloud), cloud.xyz[idx].astype(np.float32), rgba,
                       np.asarray(cloud.offset, dtype=np.float64), src)


def srgb_to_linear(rgb: np.ndarray) -> np.ndarray:
    """sRGB components (as matplotlib and PNGs give them) to the linear values Blender's
    colour attributes hold, so the viewport shows the same colour."""
    c = np.asarray(rgb, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


#: unit tetrahedron (vertices on a sphere of radius 1) and its 4 outward triangles
_TETRA = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], np.float32) / np.sqrt(3)
_TETRA_FACES = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], np.int32)


def point_radius(xyz: np.ndarray) -> float:
    """Display size of one point: about half the mean spacing of the shown points on the
    bounding box's surface (metres), within 3 mm .. 5 cm, so the scan reads as a surface."""
    if len(xyz) < 2:
        return 0.01
    e = np.ptp(np.asarray(xyz, np.float64), axis=0)
    area = 2 * (e[0] * e[1] + e[1] * e[2] + e[0] * e[2])
    return float(np.clip(0.5 * np.sqrt(area / len(xyz)), 0.003, 0.05))


def tetrahedra(xyz: np.ndarray, rgba: np.ndarray, radius: float | None = None):
    """A small tetrahedron per point: (vertices (4n, 3) float32, triangles (4n, 3) int32,
    vertex colours (4n, 4) float32, radius in metres)."""
    xyz = np.asarray(xyz, np.float32).reshape(-1, 3)
    r = point_radius(xyz) if radius is None else float(radius)
    verts = (xyz[:, None, :] + r * _TETRA[None]).reshape(-1, 3)
    faces = (_TETRA_FACES[None] + 4 * np.arange(len(xyz), dtype=np.int32)[:, None, None]).reshape(-1, 3)
    cols = np.repeat(np.asarray(rgba, np.float32).reshape(-1, 4), 4, axis=0)
    return verts, faces, cols, r
