"""Workflows of the steel-deviation job: ``sample_ifc`` and ``deviation``.

The only place that knows the order of the stages in :mod:`pcrecon.deviation`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from pcrecon.errors import InvalidParameter
from pcrecon.export.atomic import atomic_path
from pcrecon.progress import Progress, report


@dataclass(frozen=True)
class SampleIfcResult:
    output: str
    table: str
    n_points: int
    n_elements: int


def table_path(output: str | os.PathLike) -> Path:
    """Side-car JSON of the element lookup table of an as-designed cloud."""
    p = Path(output)
    return p.with_name(p.name + ".elements.json") if p.suffix == "" else p.with_suffix(".elements.json")


def sample_ifc(design: str | os.PathLike, output: str | os.PathLike, spacing: float = 0.02,
               classes: Sequence[str] | str | None = None,
               progress: Progress | None = None) -> SampleIfcResult:
    """IFC -> as-designed cloud file (+ ``<output>.elements.json`` lookup table).

    Per point: ``element`` (index into the table), ``ifc_class`` (index into the
    sorted class names of the table) and the outward ``normals``.
    """
    from pcrecon.deviation._io import write_cloud
    from pcrecon.deviation.sample_ifc import load_design, sample_design

    if not (0.001 <= spacing <= 1.0):
        raise InvalidParameter(f"--spacing must be between 0.001 and 1 m, got {spacing}")
    if Path(output).suffix.lower() not in (".ply", ".las", ".laz"):
        raise InvalidParameter(f"output must end in .ply, .las or .laz, got {output}")
    report(progress, "reading IFC", 0.0)
    d = load_design(design, classes)
    report(progress, "sampling", 0.5)
    s = sample_design(d, spacing)
    class_names = sorted(set(s.classes))
    table = {"source": str(design), "schema": d.schema, "spacing": spacing,
             "ifc_classes": class_names, "elements": s.table()}
    tpath = table_path(output)
    report(progress, "writing", 0.8)
    with atomic_path(tpath) as tmp:
        tmp.write_text(json.dumps(table, indent=1))
    write_cloud(output, s.to_cloud())
    report(progress, "done", 1.0)
    return SampleIfcResult(str(output), str(tpath), len(s), len(s.guids))
