"""Triangle scenes for the scan simulator.

A :class:`Scene` is a tuple of named, classified triangle meshes
(:class:`SceneObject`) in a small *scene frame* (metres, Z up), the scanner
stations in that frame, and a rigid transform (rotation about Z, then a
translation, possibly UTM-scale) that places the scene in the world.  Ray casting
always happens in the small scene frame (Open3D works in float32); the scanner
moves the points to the world in float64 afterwards, so millimetres survive any
translation.

Anyone can build a scene from their own meshes (steel members, scaffold tubes,
façades) with :func:`scene_from_meshes` or by constructing :class:`SceneObject`
directly, and scan it with :func:`pcrecon.synth.scanner.simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.geometry.meshes import manifold_to_mesh  # noqa: F401 (the scene builders' name for it)

#: object kinds used by the Manhattan scenes (any other string is allowed too).
OBJECT_KINDS = {
    "wall": "room side of a wall (vertical interior face of the shell)",
    "floor": "floor of the interior (upward horizontal interior face)",
    "ceiling": "ceiling of the interior (downward horizontal interior face)",
    "reveal": "jambs, sill and lintel inside an opening cut through a wall",
    "facade": "outside faces of the shell (outer wall faces, roof, slab underside)",
    "door_leaf": "a closed door leaf sitting in its opening",
    "frame": "door or window frame inside an open opening (optional)",
    "glass": "window pane (optional; most pulses pass through it)",
    "clutter": "furniture: desks, cabinets, partitions",
    "ground": "terrain outside the building",
    "exterior": "other buildings and trees outside",
    "neighbour": "shell of an adjacent room seen through a door (not part of the interior)",
}

#: window panes (kind "glass") of every scene generator: the share of pulses that pass a pane.
#: An air-glass face reflects ~4 % at normal incidence, a pane has two, so ~8 % return from it
#: and the rest go on to the world outside, as a real scan sees it through a window.
GLASS_TRANSMITTANCE = 0.92
#: metres from the room-side wall face back to the pane: a pane sits in its frame (frames are
#: 6-12 cm deep), so its returns stand off the wall plane instead of looking like wall points.
GLASS_RECESS = 0.09


@dataclass(frozen=True, eq=False)
class SceneObject:
    """One named triangle mesh of a scene.

    Parameters
    ----------
    name : str
        Unique, human readable (``"clutter:desk:0"``, ``"door_leaf:1"``, ``"IfcWall:2O2Fr$t4X7Z..."``).
    kind : str
        Class of the object (see :data:`OBJECT_KINDS`; free text allowed).
    vertices : (v, 3) float64, metres, scene frame
    triangles : (t, 3) int64
    rgb : (3,) float, in [0, 1]
        Colour returned for points on this object.
    reflectance : float in (0, 1]
        Scales the simulated intensity.
    transmittance : float in [0, 1)
        Probability that a pulse passes through (glass); 0 for opaque objects.
    """

    name: str
    kind: str
    vertices: np.ndarray
    triangles: np.ndarray
    rgb: tuple = (0.7, 0.7, 0.7)
    reflectance: float = 0.6
    transmittance: float = 0.0

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        if len(t) and (t.min() < 0 or t.max() >= len(v)):
            raise InvalidParameter(
                f"scene object {self.name!r}: triangle indices must be in [0, {len(v)}), "
                f"got [{t.min()}, {t.max()}]"
            )
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)
        object.__setattr__(self, "rgb", tuple(float(c) for c in self.rgb))
        if not 0.0 <= float(self.transmittance) < 1.0:
            raise InvalidParameter(f"scene object {self.name!r}: transmittance must be in [0, 1), got {self.transmittance}")


@dataclass(frozen=True, eq=False)
class Scene:
    """Objects, stations and placement of a scene.

    Parameters
    ----------
    objects : tuple of SceneObject
        Object ``i`` is reported as ``object_id == i`` on the scanned points.
    stations : (k, 3) float64, metres, scene frame
        Default scanner positions (optical centre).
    rotation : float, radians
        Rotation about Z (about the scene-frame origin) from scene frame to world.
    translation : (3,) float64, metres
        World position of the scene-frame origin: ``world = Rz(rotation) @ p + translation``.
    name : str
    spec : object or None
        The Manhattan specification the scene was built from
        (:class:`pcrecon.synth.scenes.ManhattanSpec`), used for the ground truth.
    default_step_deg : float
        Angular step of the default scan (degrees), chosen so a default scan has
        roughly 0.3-1.5 M points.
    """

    objects: tuple
    stations: np.ndarray
    rotation: float = 0.0
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = "scene"
    spec: object = None
    default_step_deg: float = 0.3

    def __post_init__(self) -> None:
        st = np.asarray(self.stations, dtype=np.float64).reshape(-1, 3)
        tr = np.asarray(self.translation, dtype=np.float64).reshape(3)
        object.__setattr__(self, "stations", st)
        object.__setattr__(self, "translation", tr)
        object.__setattr__(self, "objects", tuple(self.objects))
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InvalidParameter(f"scene object names must be unique, duplicated: {dup[:5]}")

    # ---------------------------------------------------------------- frames
    @property
    def offset(self) -> np.ndarray:
        """Offset of the local frame of the scanned cloud (whole metres, or zeros).

        When the translation is UTM-scale (any component above 10 km) the
        cloud is stored relative to ``floor(translation)``, like
        :meth:`pcrecon.cloud.PointCloud.from_global`, so that local coordinates stay small.
        """
        if np.abs(self.translation).max() > 1e4:
            return np.floor(self.translation)
        return np.zeros(3)

    def to_local(self, p: np.ndarray) -> np.ndarray:
        """Scene-frame points (..., 3) to the local frame of the scanned cloud (float64)."""
        p = np.asarray(p, dtype=np.float64)
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        x = c * p[..., 0] - s * p[..., 1]
        y = s * p[..., 0] + c * p[..., 1]
        shift = self.translation - self.offset  # exact: offset is whole metres
        return np.stack([x + shift[0], y + shift[1], p[..., 2] + shift[2]], axis=-1)

    def to_scene(self, q: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_local`."""
        q = np.asarray(q, dtype=np.float64)
        shift = self.translation - self.offset
        x, y, z = q[..., 0] - shift[0], q[..., 1] - shift[1], q[..., 2] - shift[2]
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        return np.stack([c * x + s * y, -s * x + c * y, z], axis=-1)

    def kinds(self) -> np.ndarray:
        """Kind of each object, (len(objects),) str; index it with a cloud's ``object_id``."""
        return np.array([o.kind for o in self.objects], dtype=object)

    def object_table(self) -> list[dict]:
        """``[{"id", "name", "kind"}, ...]`` in object-id order."""
        return [{"id": i, "name": o.name, "kind": o.kind} for i, o in enumerate(self.objects)]

    def with_stations(self, stations: np.ndarray) -> "Scene":
        """Same scene, other default stations (scene frame)."""
        return Scene(self.objects, stations, self.rotation, self.translation, self.name,
                     self.spec, self.default_step_deg)

    def placed(self, rotation: float, translation: Sequence[float]) -> "Scene":
        """Same scene placed with another rotation (radians) and translation."""
        return Scene(self.objects, self.stations, float(rotation), np.asarray(translation, float),
                     self.name, self.spec, self.default_step_deg)


def free_footprints(rng: np.random.Generator, centre, placed: list, n: int, size_range: tuple,
                    distance_range: tuple, spread: float, *, gap: float = 1.0, tries: int = 200):
    """Yield up to ``n`` (lo (2,), hi (2,), size (3,)) boxes of neighbouring buildings around
    ``centre`` (2,): sizes drawn in ``size_range`` ((3,), (3,)), at ``distance_range`` metres
    plus ``spread`` from it in a random direction, ``gap`` metres clear of every (lo, hi) plan
    box in ``placed`` (the building's own first), each appended to it; ``tries`` draws at most
    (a crowded plot yields fewer).

    A generator, so that the caller's own draws for each box (its colour) follow the box's
    in the stream, as the scene generators have always drawn them.
    """
    k = 0
    for _ in range(tries):
        if k >= n:
            break
        size = rng.uniform(*size_range)
        ang = rng.uniform(0, 2 * np.pi)
        dist = rng.uniform(*distance_range) + spread
        ctr = centre + dist * np.array([np.cos(ang), np.sin(ang)])
        a, b = ctr - size[:2] / 2, ctr + size[:2] / 2
        if not all(np.any(b + gap < pl) or np.any(a - gap > ph) for pl, ph in placed):
            continue
        placed.append((a, b))
        yield a, b, size
        k += 1


def manifold_boxes(boxes: Iterable[tuple[Sequence[float], Sequence[float]]]):
    """Union of axis-aligned boxes as a :class:`manifold3d.Manifold`."""
    import manifold3d as m3d

    parts = []
    for lo, hi in boxes:
        lo = np.asarray(lo, float)
        size = np.asarray(hi, float) - lo
        if np.any(size <= 0):
            raise InvalidParameter(f"box must have lo < hi on every axis, got lo={lo}, hi={lo + size}")
        parts.append(m3d.Manifold.cube(size.tolist()).translate(lo.tolist()))
    if not parts:
        return m3d.Manifold()
    return m3d.Manifold.batch_boolean(parts, m3d.OpType.Add)


def shell_objects(shell, inside, reveal, colours: dict) -> list:
    """The surfaces of a room's shell (a manifold3d solid: the walls, floor and ceiling
    around the interior, openings cut out) as scene objects by kind.

    A triangle's kind comes from a probe 1 cm in front of it: in the room
    (``inside(probe)``) it is a wall, floor or ceiling by its normal; outside,
    in a cut (``reveal(probe)``) a reveal, else facade.  ``colours``: kind ->
    (rgb, reflectance).
    """
    v, tri = manifold_to_mesh(shell)
    p = v[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    keep = area2 > 1e-12
    p, tri, n = p[keep], tri[keep], n[keep] / area2[keep, None]
    probe = p.mean(axis=1) + 0.01 * n
    room = inside(probe)
    cls = np.full(len(p), "facade", dtype=object)
    cls[room & (np.abs(n[:, 2]) < 0.5)] = "wall"
    cls[room & (n[:, 2] >= 0.5)] = "floor"
    cls[room & (n[:, 2] <= -0.5)] = "ceiling"
    cls[~room & reveal(probe)] = "reveal"
    objs = []
    for kind in ("wall", "floor", "ceiling", "reveal", "facade"):
        sel = cls == kind
        if sel.any():
            rgb, refl = colours[kind]
            objs.append(SceneObject(f"shell:{kind}", kind, v, tri[sel], rgb, refl))
    return objs


def scene_from_meshes(meshes: Sequence[tuple], stations: np.ndarray, *, rotation: float = 0.0,
                      translation: Sequence[float] = (0.0, 0.0, 0.0), name: str = "scene",
                      default_step_deg: float = 0.3) -> Scene:
    """Build a :class:`Scene` from ``(name, kind, vertices, triangles[, rgb[, reflectance]])`` tuples.

    Parameters
    ----------
    meshes : sequence of tuples
        Each ``(name, kind, vertices (v,3), triangles (t,3))`` with optional rgb and reflectance.
    stations : (k, 3) float64, scene frame
    rotation, translation : placement in the world (see :class:`Scene`).
    """
    objs = [SceneObject(*m) for m in meshes]
    return Scene(tuple(objs), stations, rotation, np.asarray(translation, float), name,
                 None, default_step_deg)
