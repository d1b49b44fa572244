"""``report.json``: everything the reconstruction found and how, versioned.

Schema ``pcrecon.report/1`` (keys in this order; floats rounded to micrometres,
or to 6 significant digits below 1; NaN/inf become ``null``):

``schema``, ``generator`` {name, version}, ``units`` ("m"),
``frame`` {description, offset, crs[, level_rotation, level_centre]}: every coordinate below is LOCAL
(in the levelled local frame when the scan was tilted and levelled: ``level_rotation`` and
``level_centre`` take it back, see :class:`pcrecon.model.BuildingModel`),
``global = local + offset`` (the DXF is written in global coordinates);
``parameters`` (model.parameters, keys sorted), ``rotation`` {radians, degrees,
pivot} (local -> pose-normalised: ``R(radians) @ (p - pivot)``),
``extent`` {frame, min, max, size} of the interior solid in the pose-normalised
frame (size = width, length, height of the room), ``bounds_local`` {min, max}, ``solid`` {vertices, faces,
volume_m3}, ``corners`` [[x, y, z], ...], ``openings`` [{id, name, kind,
wall_id, corners, width, height, sill, bottom_z}] (``sill``: bottom edge above
the bottom of its wall face; 0 for doors), ``wall_faces`` [{id, corners,
normal, width, height}], ``levels`` [{kind, elevation, polygons}], ``cuboids``
[{lo, hi}] (pose-normalised frame), ``counts`` {corners, wall_faces, doors,
windows, levels, wireframe_edges}, ``timing_s`` and ``point_counts`` (taken
from ``model.stats["timing"]`` / ``model.stats["points"]``), ``stats``
(model.stats, complete), ``extra`` (the caller's additions, e.g. input file,
outputs, quality figures).
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from pcrecon.io.atomic import atomic_path
from pcrecon.model import BuildingModel

SCHEMA = "pcrecon.report/1"


def _frame(model: BuildingModel) -> dict:
    # the frame of the coordinates; a levelled model (a tilted scan) says so and
    # gives the rotation back into the scan's local frame
    out = {"description": "coordinates are local: global = local + offset",
           "offset": np.asarray(model.offset, dtype=np.float64).reshape(3), "crs": model.crs}
    R = np.asarray(getattr(model, "level_rotation", np.eye(3)), dtype=np.float64)
    if not np.array_equal(R, np.eye(3)):
        c = np.asarray(model.level_centre, dtype=np.float64).reshape(3)
        out["description"] = ("coordinates are in the LEVELLED local frame (the scan was tilted): "
                              "p_scan_local = level_rotation^T (p - level_centre) + level_centre, "
                              "global = p_scan_local + offset")
        out["level_rotation"] = R
        out["level_centre"] = c
    return out


def _num(x: float):
    x = float(x)
    if not math.isfinite(x):
        return None
    if x == 0.0:
        return 0.0
    if abs(x) >= 1.0:
        return round(x, 6)
    return float(f"{x:.6g}")


def jsonable(obj):
    """Plain JSON types from numpy scalars/arrays, dataclass-free containers; floats rounded.

    Dict keys become strings; tuples and arrays become lists; sets are sorted.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _num(obj)
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return [jsonable(v) for v in sorted(obj, key=str)]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def _sorted(d: dict) -> dict:
    return {str(k): d[k] for k in sorted(d, key=str)}


def build_report(model: BuildingModel, extra: dict | None = None) -> dict:
    """The report as a dict (what :func:`write_report` writes), JSON-ready."""
    from pcrecon import __version__
    from pcrecon.export.obj import opening_name

    from pcrecon.geometry.transforms import to_pose

    v = np.asarray(model.solid.vertices, dtype=np.float64).reshape(-1, 3)
    lo = v.min(axis=0) if len(v) else np.zeros(3)
    hi = v.max(axis=0) if len(v) else np.zeros(3)
    vp = to_pose(v, float(model.rotation), np.asarray(model.pivot, dtype=np.float64).reshape(3))
    plo = vp.min(axis=0) if len(v) else np.zeros(3)
    phi = vp.max(axis=0) if len(v) else np.zeros(3)
    faces_by_id = {f.id: f for f in model.wall_faces}
    openings = []
    for i, op in enumerate(model.openings):
        c = np.asarray(op.corners, dtype=np.float64)
        f = faces_by_id.get(op.wall_id)
        wall_bottom = float(np.asarray(f.corners)[:, 2].min()) if f is not None else float(c[:, 2].min())
        openings.append(
            {
                "id": i,
                "name": opening_name(i, op),
                "kind": op.kind,
                "wall_id": int(op.wall_id),
                "corners": c,
                "width": op.width,
                "height": op.height,
                "sill": max(float(c[:, 2].min()) - wall_bottom, 0.0),
                "bottom_z": float(c[:, 2].min()),
            }
        )
    stats = dict(model.stats or {})
    timing = stats.get("timing", stats.get("timings", {}))
    points = stats.get("points", stats.get("point_counts", {}))
    kinds = [o.kind for o in model.openings]
    rep = {
        "schema": SCHEMA,
        "generator": {"name": "pcrecon", "version": __version__},
        "units": "m",
        "frame": _frame(model),
        "parameters": _sorted(dict(model.parameters or {})),
        "rotation": {
            "radians": float(model.rotation),
            "degrees": math.degrees(float(model.rotation)),
            "pivot": np.asarray(model.pivot, dtype=np.float64).reshape(3),
            "convention": "pose = R(radians) @ (local - pivot), R about +Z counter-clockwise",
        },
        "extent": {"frame": "pose", "min": plo, "max": phi, "size": phi - plo},
        "bounds_local": {"min": lo, "max": hi},
        "solid": {
            "vertices": int(len(v)),
            "faces": int(len(np.asarray(model.solid.faces).reshape(-1, 3))),
            "volume_m3": model.solid.volume if len(v) else 0.0,
        },
        "corners": np.asarray(model.corners, dtype=np.float64).reshape(-1, 3),
        "openings": openings,
        "wall_faces": [
            {
                "id": int(f.id),
                "corners": np.asarray(f.corners, dtype=np.float64),
                "normal": np.asarray(f.normal, dtype=np.float64),
                "width": f.width,
                "height": f.height,
            }
            for f in model.wall_faces
        ],
        "levels": [
            {
                "kind": lv.kind,
                "elevation": float(lv.elevation),
                "polygons": [np.asarray(p, dtype=np.float64) for p in lv.polygons],
            }
            for lv in model.levels
        ],
        "cuboids": [{"lo": np.asarray(c.lo), "hi": np.asarray(c.hi)} for c in model.cuboids],
        "counts": {
            "corners": int(len(np.asarray(model.corners).reshape(-1, 3))),
            "wall_faces": len(model.wall_faces),
            "doors": kinds.count("door"),
            "windows": kinds.count("window"),
            "levels": len(model.levels),
            "wireframe_edges": int(len(np.asarray(model.wireframe).reshape(-1, 2, 3))),
        },
        "timing_s": timing,
        "point_counts": points,
        "stats": stats,
        "extra": dict(extra or {}),
    }
    return jsonable(rep)


def write_report(path: str | os.PathLike, model: BuildingModel, extra: dict | None = None) -> dict:
    """Write ``report.json`` atomically.

    Parameters
    ----------
    path : path-like
    model : BuildingModel or Building
        A :class:`~pcrecon.building.model.Building` is written in the schema of
        :mod:`pcrecon.export.report_building`.
    extra : dict, optional
        Added under ``"extra"`` (input file, outputs, quality metrics ...).

    Returns
    -------
    dict
        What was written.
    """
    from pcrecon.building.model import Building

    if isinstance(model, Building):  # a whole building: its own schema
        from pcrecon.export.report_building import build_report_building

        rep = build_report_building(model, extra)
    else:
        rep = build_report(model, extra)
    text = json.dumps(rep, indent=2, allow_nan=False, ensure_ascii=False)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text + "\n")
    return rep
