"""Deviation results -> what the panel shows (no bpy): member rows, design meshes, colours."""

from __future__ import annotations

import numpy as np

from .model import MeshSpec
from .scan import decimate, diverging


def member_object_name(m) -> str:
    """Stable object name of a design member: class and GlobalId."""
    return f"{m.ifc_class} {m.guid}"


def out_of_tolerance(result) -> list:
    """Members whose deviation exceeds the tolerance, largest displacement first.

    A member is listed when its fitted displacement or its p95 |M3C2| distance is
    above the tolerance (members without scan points are not judged).
    """
    tol = result.tolerance
    rows = []
    for m in result.members:
        disp = float(np.linalg.norm(m.displacement)) if np.all(np.isfinite(m.displacement)) else np.nan
        worst = np.nanmax([disp, m.max_displacement, m.p95]) if m.n_points else np.nan
        if np.isfinite(worst) and worst > tol:
            rows.append((worst, m))
    rows.sort(key=lambda r: (-r[0], r[1].guid))
    return [m for _, m in rows]


def display_offset(design) -> np.ndarray:
    """Whole-metre offset that brings a georeferenced design near the scene origin."""
    lo = design.bounds()[0]
    return np.where(np.abs(lo) > 1e4, np.floor(lo), 0.0)


def design_meshes(design, offset: np.ndarray) -> list[MeshSpec]:
    return [MeshSpec(f"{e.ifc_class} {e.guid}", "design", np.asarray(e.vertices, np.float64) - offset,
                     [list(map(int, f)) for f in np.asarray(e.faces)], props={"GlobalId": e.guid, "ifc_class": e.ifc_class})
            for e in design.elements]


def deviation_points(result, offset: np.ndarray, budget: int = 1_000_000, limit: float | None = None):
    """Decimated extracted scan points (design frame - offset) and their colours.

    ``limit`` (colour saturation) defaults to 3x the tolerance.
    """
    limit = 3 * result.tolerance if limit is None else limit
    idx = decimate(len(result.xyz), budget)
    return (np.asarray(result.xyz)[idx] - offset).astype(np.float32), diverging(np.asarray(result.distance)[idx], limit), limit
