"""IFC design -> triangle meshes per element -> as-designed point cloud.

Seed 003, section 2.1.1: traverse the BIM elements, take their faces, triangulate
them, and grid every triangle at a preset spacing (2 cm in the paper).  We keep
per point the element it came from (an index into a table of GlobalIds, IFC
classes and names) and the outward surface normal, which M3C2 and the
per-member fits use instead of estimating normals from the points.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from pcrecon.errors import IfcError, InputFileNotFound, InvalidParameter

#: IFC classes of a steel structure sampled when the caller does not choose.
DEFAULT_CLASSES = ("IfcBeam", "IfcColumn", "IfcMember", "IfcPlate")


class IfcFileNotFound(IfcError, InputFileNotFound):
    """The IFC path does not exist (an :class:`IfcError` and an :class:`InputFileNotFound`)."""


@dataclass(frozen=True, eq=False)
class DesignElement:
    """One IFC element's tessellated geometry in world coordinates.

    Attributes
    ----------
    guid, ifc_class, name : str
        GlobalId, entity name (``IfcBeam``) and ``Name`` attribute (may be "").
    vertices : (k, 3) float64, metres
    faces : (m, 3) int64 indices into ``vertices``
    """

    guid: str
    ifc_class: str
    name: str
    vertices: np.ndarray
    faces: np.ndarray

    def triangles(self) -> np.ndarray:
        """(m, 3, 3) float64 triangle corner coordinates."""
        return self.vertices[self.faces]

    def area(self) -> float:
        """Surface area in square metres."""
        t = self.triangles()
        return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())

    def centroid(self) -> np.ndarray:
        """Area-weighted surface centroid, (3,) metres."""
        t = self.triangles()
        a = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        c = t.mean(axis=1)
        return (c * a[:, None]).sum(axis=0) / max(a.sum(), 1e-300)


@dataclass(frozen=True, eq=False)
class Design:
    """The tessellated elements of one IFC file (stable order: by class order, then file order)."""

    elements: tuple[DesignElement, ...]
    schema: str
    source: str

    @property
    def guids(self) -> tuple[str, ...]:
        return tuple(e.guid for e in self.elements)

    def bounds(self) -> np.ndarray:
        """(2, 3) min/max corner of every vertex, metres."""
        v = np.concatenate([e.vertices for e in self.elements])
        return np.stack([v.min(axis=0), v.max(axis=0)])


@dataclass(frozen=True, eq=False)
class DesignSample:
    """The as-designed cloud.

    Attributes
    ----------
    xyz : (n, 3) float64, metres, design (world) frame
    normals : (n, 3) float32 outward unit normals of the triangles the points lie on
    element : (n,) int32 index into ``guids`` / ``classes`` / ``names``
    guids, classes, names : tuple of str, one per element
    spacing : float, metres
    face : (n,) int64 planar-face id, unique over the whole design: the triangles of one
        element with the same normal and plane offset (1 mm, 0.5 degree) share an id
    """

    xyz: np.ndarray
    normals: np.ndarray
    element: np.ndarray
    guids: tuple[str, ...]
    classes: tuple[str, ...]
    names: tuple[str, ...]
    spacing: float
    face: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.xyz)

    def table(self) -> list[dict]:
        """Lookup table of the element index: one dict per element."""
        return [
            {"index": i, "guid": g, "ifc_class": c, "name": n}
            for i, (g, c, n) in enumerate(zip(self.guids, self.classes, self.names))
        ]

    def to_cloud(self):
        """:class:`pcrecon.cloud.PointCloud` with attributes normals, element, ifc_class."""
        from pcrecon.cloud import PointCloud

        class_names = sorted(set(self.classes))
        cls_idx = np.array([class_names.index(c) for c in self.classes], dtype=np.uint8)
        return PointCloud.from_global(
            self.xyz,
            {
                "normals": self.normals.astype(np.float32),
                "element": self.element.astype(np.int32),
                "ifc_class": cls_idx[self.element] if len(self.element) else np.zeros(0, np.uint8),
            },
        )


def _parse_classes(classes: Sequence[str] | str | None) -> tuple[str, ...]:
    if classes is None:
        return DEFAULT_CLASSES
    if isinstance(classes, str):
        classes = [c for c in classes.split(",")]
    out = tuple(c.strip() for c in classes if c.strip())
    if not out:
        raise InvalidParameter("expected at least one IFC class name (e.g. IfcBeam,IfcColumn), got none")
    return out


def open_ifc(path: str | os.PathLike):
    """Open an IFC file with ifcopenshell, turning every failure into :class:`IfcError`."""
    import ifcopenshell

    p = Path(path)
    if not p.is_file():
        raise IfcFileNotFound(f"IFC file not found: {p} (expected an existing .ifc file)")
    from pcrecon.io import check_input
    from pcrecon.io.validate import guarded_ifc_open, ifc_file

    ifc_file(check_input(p))  # complete and STEP, before ifcopenshell (it crashes on some damage)
    guarded_ifc_open(p)
    try:
        return ifcopenshell.open(str(p))
    except Exception as exc:  # SchemaError, parse errors: ifcopenshell raises several types
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise IfcError(
            f"cannot read IFC file {p}: {msg}; expected an IFC2X3, IFC4 or IFC4X3 STEP file "
            "(re-export it from the authoring tool in one of these schemas)"
        ) from exc


def load_design(path: str | os.PathLike, classes: Sequence[str] | str | None = None) -> Design:
    """Tessellate every element of the given IFC classes (world coordinates).

    Parameters
    ----------
    path : path of an IFC2X3 / IFC4 / IFC4X3 file
    classes : IFC class names (subclasses included); default :data:`DEFAULT_CLASSES`

    Raises
    ------
    IfcError
        Missing or unreadable file, unknown class name, or no element with geometry.
    """
    import ifcopenshell.geom

    classes = _parse_classes(classes)
    f = open_ifc(path)
    wanted = []
    seen = set()
    for c in classes:
        try:
            found = f.by_type(c)
        except RuntimeError as exc:
            raise IfcError(f"'{c}' is not an entity of schema {f.schema} in {path}; "
                           f"expected IFC class names such as IfcBeam,IfcColumn") from exc
        for e in found:
            if e.id() not in seen and getattr(e, "Representation", None) is not None:
                seen.add(e.id())
                wanted.append(e)
    if not wanted:
        raise IfcError(
            f"{path} has no element of the classes {','.join(classes)} with geometry; "
            "choose other classes with --classes"
        )
    order = {e.id(): i for i, e in enumerate(wanted)}
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    shapes: dict[int, DesignElement] = {}
    try:
        it = ifcopenshell.geom.iterator(settings, f, 1, include=wanted)
        ok = it.initialize()
    except Exception as exc:  # pragma: no cover - depends on the file
        raise IfcError(f"ifcopenshell cannot tessellate {path}: {exc}") from exc
    while ok:
        sh = it.get()
        v = np.asarray(sh.geometry.verts, dtype=np.float64).reshape(-1, 3)
        fa = np.asarray(sh.geometry.faces, dtype=np.int64).reshape(-1, 3)
        if len(fa):
            el = f.by_id(sh.id)
            shapes[sh.id] = DesignElement(sh.guid, el.is_a(), str(el.Name or ""), v, fa)
        ok = it.next()
    if not shapes:
        raise IfcError(f"no element of the classes {','.join(classes)} in {path} has 3D geometry")
    elements = tuple(shapes[i] for i in sorted(shapes, key=order.__getitem__))
    return Design(elements, f.schema, str(path))


def sample_triangles(tri: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Regular grid on every triangle (seed 003, 2.1.1 step d), vectorised.

    Each triangle gets a square grid of pitch ``spacing`` aligned with its longest
    edge, offset by half a pitch (so shared edges are not sampled twice); slivers
    thinner than a pitch get a row along their middle, and triangles that would get
    no point get their centroid, so that no face is lost.

    Parameters
    ----------
    tri : (m, 3, 3) float64 triangle corners, metres
    spacing : float, metres

    Returns
    -------
    xyz : (n, 3) float64
    normals : (n, 3) float64 unit normals (right-hand rule on the corner order)
    tri_index : (n,) int64 triangle of each point
    """
    if spacing <= 0:
        raise InvalidParameter(f"sampling spacing must be > 0 m, got {spacing}")
    tri = np.asarray(tri, dtype=np.float64)
    e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], axis=1)
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cr, axis=1)
    keep = area2 > 1e-12
    tri, e, cr, area2 = tri[keep], e[keep], cr[keep], area2[keep]
    orig = np.flatnonzero(keep)
    n = cr / area2[:, None]
    # roll corners so that edge 0 (p0 -> p1) is the longest one
    k = np.argmax(np.linalg.norm(e, axis=2), axis=1)
    idx = (np.arange(3)[None, :] + k[:, None]) % 3
    tri = np.take_along_axis(tri, idx[:, :, None], axis=1)
    p0, p1, p2 = tri[:, 0], tri[:, 1], tri[:, 2]
    L = np.linalg.norm(p1 - p0, axis=1)
    u = (p1 - p0) / L[:, None]
    w = np.cross(n, u)
    px = np.einsum("ij,ij->i", p2 - p0, u)
    py = np.einsum("ij,ij->i", p2 - p0, w)  # > 0 by construction (right-handed)
    s = float(spacing)
    oy = np.minimum(s / 2, py / 2)
    nx = np.floor(L / s - 0.5).astype(np.int64) + 1
    nx = np.maximum(nx, 1)
    ny = np.floor((py - oy) / s).astype(np.int64) + 1
    cnt = nx * ny
    tot = int(cnt.sum())
    t_of = np.repeat(np.arange(len(tri)), cnt)
    start = np.cumsum(cnt) - cnt
    local = np.arange(tot) - start[t_of]
    ix = local % nx[t_of]
    iy = local // nx[t_of]
    # grid x: half-pitch offset; when the edge is shorter than a pitch use its middle
    x = np.where(L[t_of] >= s, (ix + 0.5) * s, L[t_of] / 2)
    y = oy[t_of] + iy * s
    # inside test in the 2D frame (p0=(0,0), p1=(L,0), p2=(px,py), counter-clockwise):
    # y >= 0 holds by construction; q must be left of p1->p2 and of p2->p0
    pxt, pyt, Lt = px[t_of], py[t_of], L[t_of]
    c1 = pyt * x - pxt * y >= -1e-12
    c2 = (pxt - Lt) * y - pyt * (x - Lt) >= -1e-12
    inside = c1 & c2
    xs, ys, ts = x[inside], y[inside], t_of[inside]
    pts = p0[ts] + xs[:, None] * u[ts] + ys[:, None] * w[ts]
    got = np.bincount(ts, minlength=len(tri))
    empty = np.flatnonzero(got == 0)
    if len(empty):
        pts = np.concatenate([pts, tri[empty].mean(axis=1)])
        ts = np.concatenate([ts, empty])
    order = np.argsort(ts, kind="stable")
    pts, ts = pts[order], ts[order]
    return pts, n[ts], orig[ts]


def sample_design(design: Design, spacing: float = 0.02) -> DesignSample:
    """Sample every element of ``design`` on a grid of ``spacing`` metres.

    Returns
    -------
    DesignSample
        Points in the IFC world frame with element index and outward normals.
    """
    xs, ns, els, fs = [], [], [], []
    nface = 0
    for i, el in enumerate(design.elements):
        p, nrm, ti = sample_triangles(el.triangles(), spacing)
        fid, nf = planar_faces(el.triangles())
        xs.append(p)
        ns.append(nrm)
        els.append(np.full(len(p), i, dtype=np.int32))
        fs.append(fid[ti] + nface)
        nface += nf
    return DesignSample(
        np.concatenate(xs),
        np.concatenate(ns).astype(np.float32),
        np.concatenate(els),
        tuple(e.guid for e in design.elements),
        tuple(e.ifc_class for e in design.elements),
        tuple(e.name for e in design.elements),
        float(spacing),
        np.concatenate(fs).astype(np.int64),
    )


def planar_faces(tri: np.ndarray) -> tuple[np.ndarray, int]:
    """Group triangles into planar faces (same normal within ~0.5 degree, plane offset within 1 mm).

    Returns
    -------
    face : (m,) int64 face id per triangle (degenerate triangles get their own ids)
    n_faces : int
    """
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nn = np.linalg.norm(cr, axis=1)
    n = cr / np.maximum(nn, 1e-300)[:, None]
    off = np.einsum("ij,ij->i", n, tri[:, 0])
    key = np.concatenate([np.round(n / 0.01), np.round(off / 0.001)[:, None]], axis=1).astype(np.int64)
    key[nn <= 1e-12] = -np.arange(1, (nn <= 1e-12).sum() + 1)[:, None]
    _, face = np.unique(key, axis=0, return_inverse=True)
    face = face.reshape(-1)
    return face.astype(np.int64), int(face.max()) + 1 if len(face) else 0
