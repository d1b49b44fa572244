"""Writers of the edges workflow: DXF lines, segments JSON, edge-point PLY, PNG overview.

They read a :class:`pcrecon.edges.pipeline.EdgeResult` and write one format
each; coordinates are written *global* (local + offset).  Every write is atomic.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from pcrecon.io.atomic import atomic_path

#: ACI colour of each direction kind
COLORS = {"vertical": 1, "horizontal": 5, "oblique": 3}
EDGE_TYPES = ("crease", "boundary")


def layer_name(edge_type: str, kind: str) -> str:
    """DXF layer of a segment: ``EDGES_<CREASE|BOUNDARY>_<VERTICAL|HORIZONTAL|OBLIQUE>``."""
    return f"EDGES_{edge_type.upper()}_{kind.upper()}"


def write_dxf(path: str | os.PathLike, segments: list, offset: np.ndarray) -> Path:
    """3D LINE entities, one layer per kind of edge (crease / boundary x vertical /
    horizontal / oblique); boundary layers are drawn dashed.  Same segments, same bytes
    (the wireframe writer's fixed metadata and CLASS order)."""
    import ezdxf

    from pcrecon.export.dxf import fixed_classes, fixed_metadata

    # the document is made inside the block too: ezdxf stamps its creation when it is made
    with fixed_metadata():
        doc = ezdxf.new("R2010", setup=True)
        doc.units = 6  # metres
        for et in EDGE_TYPES:
            for kind, color in COLORS.items():
                attrs = {"linetype": "DASHED"} if et == "boundary" else {}
                doc.layers.add(layer_name(et, kind), color=color, **attrs)
        msp = doc.modelspace()
        off = np.asarray(offset, float)
        for s in segments:
            kind = s.kind if s.kind in COLORS else "oblique"
            layer = layer_name(s.edge_type if s.edge_type in EDGE_TYPES else "crease", kind)
            a = tuple(float(v) for v in np.asarray(s.p0) + off)
            b = tuple(float(v) for v in np.asarray(s.p1) + off)
            msp.add_line(a, b, dxfattribs={"layer": layer})
        fixed_classes(doc)
        with atomic_path(path) as tmp:
            doc.saveas(tmp)
    return Path(path)


def segments_payload(result, offset: np.ndarray, source: str | None, params: dict) -> dict:
    """The JSON document of ``segments.json`` (global coordinates, metres)."""
    off = np.asarray(offset, float)
    segs = []
    for i, s in enumerate(result.segments):
        d = s.as_dict()
        d["p0"] = [float(v) for v in np.asarray(s.p0) + off]
        d["p1"] = [float(v) for v in np.asarray(s.p1) + off]
        segs.append({"id": i, **d})
    return {
        "format": "pcrecon-edges",
        "version": 1,
        "source": source,
        "units": "m",
        "offset": [float(v) for v in off],
        "n_input_points": int(result.n_input),
        "n_after_outlier_removal": int(result.n_kept),
        "n_voxels": int(len(result.points)),
        "n_edge_points": int(result.candidate.sum()),
        "n_boundary_points": int(result.boundary.sum()),
        "n_clusters": int(result.labels.max() + 1) if len(result.labels) else 0,
        "voxel": result.voxel,
        "eps": result.eps,
        "tol": result.tol,
        "dominant_directions": None if result.axes is None else np.asarray(result.axes).tolist(),
        "params": params,
        "timings_s": {k: round(float(v), 4) for k, v in result.timings.items()},
        "segments": segs,
    }


def write_segments_json(path: str | os.PathLike, payload: dict) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(payload, indent=1))
    return Path(path)


def write_edge_points(path: str | os.PathLike, result, offset: np.ndarray, crs=None) -> Path:
    """Edge candidates (creases and boundaries) with their features and cluster, as PLY/LAS."""
    from pcrecon.cloud import PointCloud
    from pcrecon.io import write

    m = result.candidate
    attrs = {k: v[m] for k, v in result.features.as_attributes().items()}
    attrs["boundary_point"] = result.boundary[m].astype(np.uint8)
    attrs["cluster"] = result.labels[m].astype(np.int32)
    cloud = PointCloud(result.points[m], offset=np.asarray(offset, float), attributes=attrs, crs=crs)
    write(path, cloud)
    return Path(path)


def write_png(path: str | os.PathLike, result, *, max_points: int = 60000, seed: int = 0) -> Path:
    """Plan and elevation views: the projected cloud (grey) with the segments over it."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend (Blender, Jupyter) is left alone

    axes = np.eye(3) if result.axes is None else np.asarray(result.axes)
    pts = result.points @ axes.T
    rng = np.random.default_rng(seed)
    if len(pts) > max_points:
        pts = pts[rng.choice(len(pts), max_points, replace=False)]
    fig = Figure(figsize=(14, 6.5))
    a1, a2 = fig.subplots(1, 2)
    colors = {"vertical": "tab:red", "horizontal": "tab:blue", "oblique": "tab:green"}
    for ax, (i, j), title in ((a1, (0, 1), "plan (frame x', y')"),
                              (a2, (0, 2), "elevation (frame x', z)")):
        ax.scatter(pts[:, i], pts[:, j], s=0.2, c="0.7", linewidths=0, rasterized=True)
        for s in result.segments:
            p = np.array([s.p0, s.p1]) @ axes.T
            ax.plot(p[:, i], p[:, j], "-", lw=1.4, color=colors.get(s.kind, "k"))
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel("m")
    fig.suptitle(f"{len(result.segments)} edge segments (red vertical, blue horizontal, "
                 f"green oblique)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return Path(path)
