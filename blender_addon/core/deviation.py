"""Deviation results -> what the panel shows (no bpy): member rows, design meshes, colours."""

from __future__ import annotations

import numpy as np

from .model import MeshSpec
from .scan import decimate, srgb_to_linear


def member_object_name(m) -> str:
    """Stable object name of a design member: class and GlobalId."""
    return f"{m.ifc_class} {m.guid}"


def out_of_tolerance_rows(result) -> list[tuple[float, object]]:
    """(figure, member) of the members the CLI's report marks out of tolerance (``status``),
    largest first; the figure is the largest of the measures that flagged it (metres): fitted
    displacement, largest vertex displacement, p95 |M3C2|, weak-direction shift, or the
    vacated depth of a see-through (unbuilt) member."""
    from pcrecon.deviation.members import STATUS_OUT

    def fig(m) -> float:
        vals = [np.linalg.norm(m.displacement), m.max_displacement, m.p95, m.weak_shift, m.vacated]
        vals = [float(v) for v in vals if np.isfinite(v)]
        return max(vals) if vals else float("nan")

    rows = [(fig(m), m) for m in result.members if m.status == STATUS_OUT]
    rows.sort(key=lambda r: (-(r[0] if np.isfinite(r[0]) else np.inf), r[1].guid))
    return rows


def out_of_tolerance(result) -> list:
    """Members the CLI marks out of tolerance, largest figure first."""
    return [m for _, m in out_of_tolerance_rows(result)]


def display_offset(design) -> np.ndarray:
    """Whole-metre offset that brings a georeferenced design near the scene origin."""
    lo = design.bounds()[0]
    return np.where(np.abs(lo) > 1e4, np.floor(lo), 0.0)


def design_meshes(design, offset: np.ndarray) -> list[MeshSpec]:
    return [MeshSpec(f"{e.ifc_class} {e.guid}", "design", np.asarray(e.vertices, np.float64) - offset,
                     [list(map(int, f)) for f in np.asarray(e.faces)], props={"GlobalId": e.guid, "ifc_class": e.ifc_class})
            for e in design.elements]


def deviation_points(result, offset: np.ndarray, budget: int = 1_000_000, limit: float | None = None):
    """Decimated extracted scan points (design frame - offset), their RGBA (linear) and the
    colour limit, metres.

    The colours are the CLI's (deviation.ply, heatmap.png): ``coolwarm`` at +-RAMP x tolerance.
    """
    from pcrecon.deviation.report import RAMP, deviation_colors

    limit = RAMP * result.tolerance if limit is None else limit
    idx = decimate(len(result.xyz), budget)
    rgb = srgb_to_linear(deviation_colors(np.asarray(result.distance)[idx], limit))
    rgba = np.c_[rgb, np.ones(len(rgb), np.float32)]
    return (np.asarray(result.xyz)[idx] - offset).astype(np.float32), rgba, limit
