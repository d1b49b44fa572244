"""Simulated terrestrial scan of an IFC model (scan-vs-BIM tests with real designs).

The model is tessellated with ``ifcopenshell.geom`` in world coordinates
(``use-world-coords``); every element with a body becomes one
:class:`~pcrecon.synth.scene.SceneObject` (kind = its IFC class), and the
generic scanner (:func:`pcrecon.synth.scanner.simulate`) casts rays from the
stations.  Ray casting runs in a frame centred on the model (Open3D works in
float32), the points come back in the model's world frame: local coordinates
plus the cloud offset (whole metres, non-zero only for map-scale coordinates).

Per point, ``object_id`` indexes :attr:`IfcScanInfo.elements` (GlobalId, IFC
class, name).  Without stations, one station stands 1.5 m above the floor of
every ``IfcSpace`` (at the centre of its bounding box); a model without spaces
(a steel structure, say) is scanned from four stations around it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.cloud import PointCloud
from pcrecon.errors import IfcError, InputFileNotFound, InvalidParameter

#: classes never scanned: no physical surface, or a void
SKIP_CLASSES = ("IfcOpeningElement", "IfcSpace", "IfcAnnotation", "IfcVirtualElement", "IfcGrid",
                "IfcSpatialZone", "IfcOpeningStandardCase")

_CLASS_RGB = {
    "IfcWall": (0.85, 0.84, 0.80), "IfcSlab": (0.60, 0.58, 0.55), "IfcRoof": (0.65, 0.30, 0.25),
    "IfcWindow": (0.55, 0.70, 0.85), "IfcDoor": (0.60, 0.42, 0.28), "IfcBeam": (0.55, 0.45, 0.35),
    "IfcColumn": (0.70, 0.70, 0.70), "IfcMember": (0.55, 0.45, 0.35), "IfcStair": (0.50, 0.50, 0.50),
    "IfcRailing": (0.30, 0.30, 0.30), "IfcSite": (0.40, 0.45, 0.33),
}


@dataclass(frozen=True, eq=False)
class IfcScanInfo:
    """What a simulated IFC scan saw.

    Parameters
    ----------
    elements : tuple of dict
        ``{"index", "guid", "ifc_class", "name"}`` per scanned element; the cloud's
        ``object_id`` indexes it.
    stations : (k, 3) float64, metres
        Station positions in the local frame of the cloud (global = local + offset).
    offset : (3,) float64
    source : str
    schema : str
    scan : dict
        Scanner settings and seed.
    """

    elements: tuple
    stations: np.ndarray
    offset: np.ndarray
    source: str
    schema: str
    scan: dict = field(default_factory=dict)

    def classes(self) -> np.ndarray:
        """(n_elements,) IFC class per element; ``info.classes()[cloud.attributes["object_id"]]``."""
        return np.array([e["ifc_class"] for e in self.elements], dtype=object)

    def guids(self) -> np.ndarray:
        """(n_elements,) GlobalId per element."""
        return np.array([e["guid"] for e in self.elements], dtype=object)

    def global_stations(self) -> np.ndarray:
        """(k, 3) station positions in global coordinates (the frame of ``cloud.global_xyz()``).

        Row ``i`` is where the points with ``scan_index == i`` were scanned from: what
        :func:`pcrecon.workflows.deviation.analyse` takes as ``stations`` (the per-point index is
        the cloud's ``scan_index`` attribute).
        """
        return np.asarray(self.stations, dtype=np.float64) + np.asarray(self.offset, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class _Tessellation:
    guids: tuple
    classes: tuple
    names: tuple
    meshes: tuple  # (vertices (v,3) float64 world, triangles (t,3))
    spaces: tuple  # (name, vertices) of IfcSpace
    schema: str


_CACHE: dict = {}


def tessellate_ifc(path: str | os.PathLike, classes: Sequence[str] | None = None) -> _Tessellation:
    """Triangles of every physical element (and the spaces' vertices), world coordinates.

    Cached per (path, size, mtime, classes) within the process: tessellating a house
    takes seconds.
    """
    import ifcopenshell
    import ifcopenshell.geom

    p = Path(path)
    if not p.is_file():
        raise InputFileNotFound(f"{p}: IFC file not found")
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns, tuple(classes) if classes else None)
    if key in _CACHE:
        return _CACHE[key]
    try:
        f = ifcopenshell.open(str(p))
    except Exception as exc:
        msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise IfcError(f"{p}: cannot read IFC ({msg}); expected an IFC2X3/IFC4/IFC4X3 STEP file") from None
    if classes:
        wanted = []
        for c in classes:
            try:
                wanted += f.by_type(c)
            except RuntimeError:
                raise IfcError(f"{p}: '{c}' is not an entity of schema {f.schema}") from None
    else:
        wanted = list(f.by_type("IfcProduct"))
    # (a class and its subclass both asked for, e.g. IfcWall and IfcWallStandardCase,
    # list an element twice: each element is scanned once)
    wanted = list({e.id(): e for e in wanted}.values())
    products = [e for e in wanted if getattr(e, "Representation", None) is not None
                and not any(e.is_a(s) for s in SKIP_CLASSES)]
    spaces = [e for e in f.by_type("IfcSpace") if e.Representation is not None]
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    shapes = {}
    for group in (products, spaces):
        if not group:
            continue
        try:
            it = ifcopenshell.geom.iterator(settings, f, 1, include=group)
            ok = it.initialize()
        except Exception as exc:
            raise IfcError(f"{p}: ifcopenshell cannot tessellate the model ({exc})") from None
        while ok:
            sh = it.get()
            v = np.asarray(sh.geometry.verts, dtype=np.float64).reshape(-1, 3)
            t = np.asarray(sh.geometry.faces, dtype=np.int64).reshape(-1, 3)
            if len(t):
                shapes[sh.id] = (v, t)
            ok = it.next()
    order = [e for e in products if e.id() in shapes]
    if not order:
        raise IfcError(f"{p}: no element with 3D geometry to scan")
    tess = _Tessellation(
        guids=tuple(e.GlobalId for e in order),
        classes=tuple(e.is_a() for e in order),
        names=tuple(str(e.Name or "") for e in order),
        meshes=tuple(shapes[e.id()] for e in order),
        spaces=tuple((str(e.Name or e.GlobalId), shapes[e.id()][0]) for e in spaces if e.id() in shapes),
        schema=f.schema,
    )
    _CACHE[key] = tess
    return tess


def _rgb(cls: str) -> tuple:
    for k, v in _CLASS_RGB.items():
        if cls.startswith(k):
            return v
    return (0.6, 0.6, 0.6)


def ifc_scene(path: str | os.PathLike, stations: np.ndarray | None = None,
              classes: Sequence[str] | None = None, station_height: float = 1.5, ground: bool = False):
    """Scene of an IFC model: one object per element, kind = IFC class.

    ``ground=True`` appends a 200 m ground plane (kind "ground") 2 cm below the model's
    lowest point, as the last object.

    Returns ``(scene, tessellation)``; the scene frame is the IFC world frame shifted by
    ``scene.translation`` (the whole-metre centre of the model), ``stations`` are world
    coordinates (default: one per IfcSpace, see the module docstring).
    """
    from pcrecon.synth.scene import Scene, SceneObject

    tess = tessellate_ifc(path, classes)
    allv = np.vstack([v for v, _ in tess.meshes])
    centre = np.floor(0.5 * (allv.min(axis=0) + allv.max(axis=0)))
    objs = [SceneObject(f"{c}:{g}", c, v - centre, t, _rgb(c), 0.6)
            for g, c, (v, t) in zip(tess.guids, tess.classes, tess.meshes)]
    if ground:
        from pcrecon.geometry.meshes import quad_mesh

        z = allv[:, 2].min() - 0.02 - centre[2]
        e = 100.0
        v, t = quad_mesh(np.array([[-e, -e, z], [e, -e, z], [e, e, z], [-e, e, z]]))
        objs.append(SceneObject("ground", "ground", v, t, _rgb("IfcSite"), 0.35))
    if isinstance(stations, str):
        if stations == "spaces":
            stations = default_ifc_stations(tess, station_height)
            if len(stations) == 0:
                raise InvalidParameter(f"{path}: the model has no IfcSpace to stand in; use stations='around' "
                                       "or pass stations=[[x, y, z], ...]")
        elif stations == "around":
            stations = stations_around(allv, station_height)
        else:
            raise InvalidParameter(f"stations must be 'spaces', 'around' or an (k, 3) array, got {stations!r}")
    elif stations is None:
        stations = default_ifc_stations(tess, station_height)
        if len(stations) == 0:
            stations = stations_around(allv, station_height)
    stations = np.asarray(stations, dtype=np.float64).reshape(-1, 3)
    if len(stations) == 0 or not np.isfinite(stations).all():
        raise InvalidParameter(f"{path}: need at least one finite scanner station, got {stations.tolist()}")
    scene = Scene(tuple(objs), stations - centre, 0.0, centre, Path(path).stem, None, 0.5)
    return scene, tess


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


def scan_ifc(ifc_path: str | os.PathLike, stations: np.ndarray | None = None, *, step_deg: float = 0.5,
             settings=None, seed: int = 0, classes: Sequence[str] | None = None, ground: bool = False,
             progress=None) -> tuple[PointCloud, IfcScanInfo]:
    """Simulate a terrestrial scan of an IFC model.

    Parameters
    ----------
    ifc_path : path of an IFC file (read in place, never modified)
    stations : (k, 3) float64 (metres, IFC world coordinates), "spaces", "around" or None
        "spaces": one per IfcSpace (1.5 m above its floor, centre of its bounding box);
        "around": four outside the model (:func:`stations_around`); None: "spaces" when the
        model has spaces, else "around".
    step_deg : float, degrees
        Angular step (ignored when ``settings.step_deg`` is set).
    settings : pcrecon.synth.ScannerSettings, optional
    seed : int
    classes : IFC class names to scan (subclasses included); default every physical element.
    ground : bool
        Add a ground plane under the model; its points get the last element index, whose
        table entry has ``ifc_class == "ground"`` and an empty GlobalId.

    Returns
    -------
    cloud : PointCloud
        IFC world coordinates (global = local + offset); attributes as
        :func:`pcrecon.synth.scanner.simulate`, ``object_id`` = element index.
    info : IfcScanInfo
    """
    from pcrecon.synth.scanner import ScannerSettings, simulate

    settings = settings or ScannerSettings()
    if settings.step_deg is None:
        settings = replace(settings, step_deg=step_deg)
    scene, tess = ifc_scene(ifc_path, stations, classes, ground=ground)
    cloud = simulate(scene, settings=settings, seed=seed, progress=progress)
    cloud = PointCloud(cloud.xyz, cloud.offset, cloud.attributes, source=f"synth:ifc:{Path(ifc_path).name}")
    elements = tuple({"index": i, "guid": g, "ifc_class": c, "name": n}
                     for i, (g, c, n) in enumerate(zip(tess.guids, tess.classes, tess.names)))
    if ground:
        elements += ({"index": len(elements), "guid": "", "ifc_class": "ground", "name": "synthetic ground"},)
    info = IfcScanInfo(elements, scene.to_local(scene.stations), scene.offset, str(ifc_path), tess.schema,
                       dict(settings.to_dict(), seed=int(seed), points=len(cloud)))
    return cloud, info
