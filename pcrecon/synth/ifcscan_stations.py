"""Where the simulated scanner stands in an IFC model.

One station per IfcSpace: at the centre of its bounding box (:func:`default_ifc_stations`),
or, as a site survey would, at the point of its section farthest from its walls and clear
of every solid (:func:`ifc_space_stations`); four stations around a model without spaces
(:func:`stations_around`).  IFC world coordinates.
"""

from __future__ import annotations

import os

import numpy as np

from pcrecon.synth.ifcscan_read import (
    IFC_TRUTH,
    _ifc_spaces,
    _largest,
    _open,
    _survey_classes,
    _Tessellation,
    mesh_section,
    tessellate_ifc,
)


def stations_around(vertices: np.ndarray, height: float = 1.5) -> np.ndarray:
    """Four stations outside the model's bounding box (one facing each side), ``height`` above its bottom.

    They stand ``max(5 m, 30 % of the plan diagonal)`` away from the box: a survey of
    the outside of a building or of a steel structure.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    c = 0.5 * (lo + hi)
    gap = max(5.0, 0.3 * float(np.linalg.norm(hi[:2] - lo[:2])))
    z = lo[2] + height
    return np.array([[lo[0] - gap, c[1], z], [hi[0] + gap, c[1], z], [c[0], lo[1] - gap, z], [c[0], hi[1] + gap, z]])


def default_ifc_stations(tess: _Tessellation, height: float = 1.5) -> np.ndarray:
    """One station per IfcSpace: centre of its bounding box, ``height`` above its bottom.

    Spaces smaller than 1.5 m in plan or lower than ``height`` + 0.3 m are skipped.
    """
    out = []
    for _name, v in tess.spaces:
        lo, hi = v.min(axis=0), v.max(axis=0)
        if np.any(hi[:2] - lo[:2] < 1.5) or hi[2] - lo[2] < height + 0.3:
            continue
        out.append([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] + height])
    return np.asarray(out, dtype=np.float64).reshape(-1, 3)


def ifc_space_stations(path: str | os.PathLike, height: float | None = None) -> tuple[np.ndarray, list]:
    """One station per IfcSpace, IFC world coordinates: ``height`` above its floor at the point of
    its section at that height farthest from the walls (pole of inaccessibility), and outside
    every element solid (a stair flight in a stair space moves it to the next-best free point).

    Returns ``(stations (k, 3), space GlobalIds (k,))``.
    """
    from shapely.ops import polylabel

    height = IFC_TRUTH["station_height"][0] if height is None else height
    f = _open(path)
    spaces = _ifc_spaces(f)
    occ = _occupancy(path)
    out, guids = [], []
    for sp in spaces:
        z = sp.floor + height
        if z > sp.top - IFC_TRUTH["station_headroom"][0]:
            z = 0.5 * (sp.floor + sp.top)
        sec = _largest(mesh_section(sp.vertices, sp.triangles, z))
        if sec.is_empty:
            continue
        cands = [polylabel(sec, 0.01)]
        # fall-backs: grid points of the section, most clearance first
        lo, hi = np.asarray(sec.bounds[:2]), np.asarray(sec.bounds[2:])
        from shapely.geometry import Point

        g = [Point(x, y) for x in np.arange(lo[0] + 0.2, hi[0], 0.2) for y in np.arange(lo[1] + 0.2, hi[1], 0.2)]
        g = sorted((p for p in g if sec.contains(p)), key=lambda p: -sec.exterior.distance(p))
        cands += g
        for c in cands:
            p = np.array([c.x, c.y, z])
            if not occ(p):
                out.append(p)
                guids.append(sp.guid)
                break
    return np.asarray(out, dtype=np.float64).reshape(-1, 3), guids


def _occupancy(path):
    """Callable p (3,) -> True when p is inside (or within 0.3 m of) a scanned element's solid."""
    import open3d as o3d

    tess = tessellate_ifc(path, _survey_classes(path))
    rc = o3d.t.geometry.RaycastingScene()
    allv = np.vstack([v for v, _ in tess.meshes])
    c = np.floor(0.5 * (allv.min(axis=0) + allv.max(axis=0)))
    for v, t in tess.meshes:
        rc.add_triangles(o3d.core.Tensor((v - c).astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32)))

    def occ(p):
        q = o3d.core.Tensor(np.asarray([p - c], dtype=np.float32))
        inside = rc.compute_occupancy(q, nsamples=3).numpy()[0] > 0.5
        return bool(inside or rc.compute_distance(q).numpy()[0] < 0.3)

    return occ
