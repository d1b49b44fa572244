"""Writers of the facade workflow's outputs (they compute no geometry).

``labelled.laz``          input points + extra dims ``facade`` (uint8), ``roi_id`` (int32),
                          ``primitive_id`` (int32), ``primitive_type`` (uint8: 0 none,
                          1 plane, 2 cylinder), ``facade_id`` (int32)
``facades.json``          per facade: building(s)/RoI, type, parameters, border polygon,
                          point count, fit residual (global coordinates)
``lod1.city.json``        CityJSON 2.0, one Building per footprint, LOD1 Solid with
                          Ground/Roof/WallSurface semantics; walls carry the facade id
``lod1.obj``              the same solids as a triangle mesh, one group per building
``rois.png``              RoIs, footprints, dual graph and facade points from above
``facades_resampled.laz`` facade points after parametric gap filling / thinning
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pcrecon.io.atomic import atomic_path
from pcrecon.io.obj import write_obj


def write_labelled(path: Path, res) -> None:
    from pcrecon import io

    c = res.cloud.with_attributes(
        facade=res.facade.astype(np.uint8), roi_id=res.roi.astype(np.int32),
        primitive_id=res.primitive.astype(np.int32), primitive_type=res.ptype.astype(np.uint8),
        facade_id=res.facade_id.astype(np.int32))
    if res.opening is not None:  # in a window or door of a facade plane
        c = c.with_attributes(opening=res.opening.astype(np.uint8))
    io.write(path, c)


def write_resampled(path: Path, res) -> None:
    from pcrecon import io
    from pcrecon.cloud import PointCloud

    c = PointCloud(res.resampled, res.cloud.offset,
                   {"facade_id": res.resampled_facade, "synthetic": res.resampled_synthetic},
                   crs=res.cloud.crs)
    io.write(path, c)


def _g(v, off):
    return (np.asarray(v, float) + off).tolist()


def facade_dict(f, offset: np.ndarray, names: list | None) -> dict:
    """JSON-ready description of one facade in global coordinates."""
    o = np.asarray(offset, float)
    d = {"id": f.id, "primitive_id": f.primitive_id, "roi": f.roi,
         "buildings": [names[b] if names else b for b in f.buildings],
         "type": f.kind, "point_count": int(f.n_points), "fit_rms_m": round(float(f.rms), 5),
         "z_min": float(f.zmin + o[2]), "z_max": float(f.zmax + o[2]),
         "width_m": round(float(f.width), 3),
         "chunk_origin": _g(f.chunk_origin, o)}
    if f.kind == "plane":
        n = np.asarray(f.surface.normal, float)
        d["plane"] = {"theta": f.params["theta"], "phi": f.params["phi"], "rho": f.params["rho"],
                      "frame": "chunk_origin",
                      "normal": n.tolist(), "d_global": float(f.surface.rho + n @ o),
                      "equation": "normal . X = d_global"}
    else:
        d["cylinder"] = {"r1": f.params["r1"], "r2": f.params["r2"], "radius": f.surface.radius,
                         "axis": np.asarray(f.surface.axis).tolist(),
                         "axis_point_global": _g(f.surface.centre, o),
                         "arc_rad": f.params["arc"], "tilt_rad": f.params["tilt"]}
    d["border_polygon"] = [_g(p, o) for p in f.border]
    return d


def write_facades_json(path: Path, res, source: str | None = None) -> None:
    names = [f.name for f in res.footprints.footprints] if res.footprints is not None else None
    off = res.cloud.offset
    doc = {
        "source": source, "crs": res.cloud.crs, "n_points": int(len(res.cloud)),
        "n_facade_points": int(res.facade.sum()), "n_rois": len(res.regions),
        "n_primitives": int(res.n_primitives), "executor": res.executor,
        "timings_s": {k: round(v, 3) for k, v in res.timings.items()},
        "rois": [{"id": i, "buildings": [names[b] if names else b for b in bl],
                  "n_points": int((res.roi == i).sum()),
                  "polygons": [[_g(p, off[:2]) for p in np.asarray(g.exterior.coords)]
                               for g in getattr(poly, "geoms", [poly])]}
                 for i, (poly, bl) in enumerate(zip(res.regions.polygons, res.regions.buildings))],
        "facades": [facade_dict(f, off, names) for f in res.facades],
        "problems": list(res.problems),
    }
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=1), encoding="utf-8")


def _solid_surfaces(s):
    """Rings of a LOD1 solid (footprint ring CCW from above): ground, roof, walls."""
    ext = np.asarray(s.footprint.exterior.coords)[:-1]
    holes = [np.asarray(r.coords)[:-1] for r in s.footprint.interiors]
    z0, z1 = s.z0, s.z1
    surf = []
    lift = lambda r, z: np.c_[r, np.full(len(r), z)]  # noqa: E731
    surf.append(("GroundSurface", [lift(ext[::-1], z0)] + [lift(h[::-1], z0) for h in holes], -1))
    surf.append(("RoofSurface", [lift(ext, z1)] + [lift(h, z1) for h in holes], -1))
    for i in range(len(ext)):
        a, b = ext[i], ext[(i + 1) % len(ext)]
        ring = np.array([[*a, z0], [*b, z0], [*b, z1], [*a, z1]])
        surf.append(("WallSurface", [ring], s.wall_facades[i] if i < len(s.wall_facades) else -1))
    for h in holes:  # courtyard walls face inward: reversed
        for i in range(len(h)):
            a, b = h[i], h[(i + 1) % len(h)]
            surf.append(("WallSurface", [np.array([[*a, z0], [*b, z0], [*b, z1], [*a, z1]])], -1))
    return surf


def write_cityjson(path: Path, res) -> None:
    """CityJSON 2.0 with one LOD1 Building per solid (integer vertices, mm scale)."""
    off = np.asarray(res.cloud.offset, float)
    verts, index = [], {}
    allv = [s.z0 for s in res.lod1]
    base = np.floor(np.r_[off[:2], off[2] + (min(allv) if allv else 0.0)]) if res.lod1 else off

    def vid(p):
        g = np.asarray(p, float) + off
        q = tuple(np.round((g - base) / 0.001).astype(np.int64).tolist())
        if q not in index:
            index[q] = len(verts)
            verts.append(list(q))
        return index[q]

    objs = {}
    for k, s in enumerate(res.lod1):
        surfaces, values, shell = [], [], []
        for typ, rings, fid in _solid_surfaces(s):
            sem = {"type": typ}
            if fid >= 0:
                sem["facade_id"] = int(fid)
            surfaces.append(sem)
            values.append(len(surfaces) - 1)
            shell.append([[vid(p) for p in r] for r in rings])
        objs[f"building_{k}"] = {
            "type": "Building",
            "attributes": {"footprint": s.building, "measuredHeight": round(s.z1 - s.z0, 3),
                           "n_facades": int(sum(1 for w in s.wall_facades if w >= 0))},
            "geometry": [{"type": "Solid", "lod": "1", "boundaries": [shell],
                          "semantics": {"surfaces": surfaces, "values": [values]}}]}
    doc = {"type": "CityJSON", "version": "2.0",
           "transform": {"scale": [0.001, 0.001, 0.001], "translate": np.asarray(base).tolist()},
           "metadata": {"title": "pcrecon facades LOD1"},
           "CityObjects": objs, "vertices": verts}
    import re

    m = re.search(r"EPSG[\"',:\s]*(\d{4,5})", res.cloud.crs or "")
    if m:
        doc["metadata"]["referenceSystem"] = f"https://www.opengis.net/def/crs/EPSG/0/{m.group(1)}"
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(doc), encoding="utf-8")


def write_lod1_obj(path: Path, res) -> None:
    """LOD1 solids as OBJ (local coordinates + offset in a comment), triangulated."""
    import shapely
    from shapely.geometry import Polygon

    objects = []
    for k, s in enumerate(res.lod1):
        name = f"building_{k}"
        for typ, rings, _ in _solid_surfaces(s):
            r0 = rings[0]
            if typ == "WallSurface":
                tris = [[0, 1, 2], [0, 2, 3]]
                V = r0
            else:
                poly = Polygon(r0[:, :2], [r[:, :2] for r in rings[1:]])
                T = shapely.constrained_delaunay_triangles(poly)
                V, tris = [], []
                for t in T.geoms:
                    c = np.asarray(t.exterior.coords)[:3]
                    # keep the ring's orientation (ground faces down)
                    if typ == "GroundSurface":
                        c = c[::-1]
                    tris.append([len(V), len(V) + 1, len(V) + 2])
                    V.extend(np.c_[c, np.full(3, r0[0, 2])])
                V = np.asarray(V)
            objects.append((name, V, tris))
            name = None  # the building's further surfaces continue its group
    write_obj(path, objects, comments=["pcrecon facades LOD1", f"offset {' '.join(map(str, res.cloud.offset.tolist()))}"],
              decimals=4, tags=("g",))


def write_rois_png(path: Path, res, max_points: int = 60000) -> None:
    import matplotlib
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left alone

    fig = Figure(figsize=(8, 8), dpi=110)
    ax = fig.subplots()
    cmap = matplotlib.colormaps["tab20"]
    for i, poly in enumerate(res.regions.polygons):
        for g in getattr(poly, "geoms", [poly]):
            x, y = g.exterior.xy
            ax.fill(x, y, color=cmap(i % 20), alpha=0.25, lw=0)
            ax.plot(x, y, color=cmap(i % 20), lw=0.8)
    if len(res.regions.dual_segments):
        seg = res.regions.dual_segments
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(seg, colors="tab:blue", linewidths=0.2, alpha=0.5))
    if res.footprints is not None:
        for f in res.footprints.footprints:
            x, y = f.polygon.exterior.xy
            ax.plot(x, y, color="black", lw=1.2)
    xyz = res.cloud.xyz
    step = max(1, len(xyz) // max_points)
    s = slice(None, None, step)
    ax.scatter(xyz[s, 0], xyz[s, 1], s=0.2, c="lightgray", linewidths=0)
    fi = np.flatnonzero(res.facade)
    fi = fi[:: max(1, len(fi) // max_points)]
    ax.scatter(xyz[fi, 0], xyz[fi, 1], s=0.5, c="crimson", linewidths=0, label="facade points")
    ax.set_aspect("equal")
    ax.set_title(f"{len(res.regions)} regions of influence, {len(res.facades)} facades")
    ax.set_xlabel(f"x - {res.cloud.offset[0]:.0f} (m)")
    ax.set_ylabel(f"y - {res.cloud.offset[1]:.0f} (m)")
    ax.legend(loc="upper right", markerscale=10, fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
