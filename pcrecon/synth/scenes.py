"""Manhattan scenes: interiors as unions of axis-aligned boxes, with walls, openings and a world outside.

Everything is defined in a *room frame* (metres, Z up, floor usually at z = 0)
by a :class:`ManhattanSpec`: the interior boxes, the openings cut through the
walls (:class:`OpeningSpec`, made with :func:`door` / :func:`window`), closed
doors, clutter boxes (:class:`ClutterSpec`).  :func:`manhattan_scene` turns a
spec into a triangle :class:`~pcrecon.synth.scene.Scene`:

* the shell = (union of the interior boxes grown by the wall / slab thickness)
  minus (union of the interior boxes) minus (one cut box per opening), by CSG with
  manifold3d, split into ``wall`` / ``floor`` / ``ceiling`` (room side),
  ``reveal`` (inside the openings) and ``facade`` (outside) objects;
* closed doors: a leaf filling the opening, recessed 3 cm from the room side
  face of the wall (ground truth: wall, not an opening);
* clutter standing on the floor (desks, cabinets against walls, partitions);
* an exterior world: a ground plane, other buildings and trees a few to tens of
  metres away, seen through the open doors and windows.

The scene factories :func:`office`, :func:`l_hallway`, :func:`stairway` and
:func:`georef_room` are deterministic by seed (clutter and the exterior world),
rotate the room frame about Z by an arbitrary angle and translate it far away.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.geometry.meshes import box_mesh, cylinder_mesh, merge_meshes, quad_mesh
from pcrecon.synth.scene import Scene, SceneObject, manifold_boxes, manifold_to_mesh, shell_objects

DOOR_LEAF_RECESS = 0.03  # room-side face of a closed leaf, behind the wall face
DOOR_LEAF_THICKNESS = 0.04


@dataclass(frozen=True)
class OpeningSpec:
    """A rectangular opening cut through a wall, in the room frame.

    Parameters
    ----------
    kind : {"door", "window"}
    axis : {0, 1}
        The wall plane is ``x = coord`` (axis 0) or ``y = coord`` (axis 1); it must be
        the room-side face of a wall of the interior.
    coord : float, metres
    u0, u1 : float, metres
        Extent along the other horizontal axis (y for axis 0, x for axis 1).
    z0, z1 : float, metres
        Bottom and top (absolute z in the room frame); a door's z0 is the floor.
    closed : bool
        A closed door: the hole is filled by a door leaf (not an opening in the ground truth).
    name : str
    """

    kind: str
    axis: int
    coord: float
    u0: float
    u1: float
    z0: float
    z1: float
    closed: bool = False
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("door", "window"):
            raise InvalidParameter(f"opening kind must be 'door' or 'window', got {self.kind!r}")
        if self.axis not in (0, 1):
            raise InvalidParameter(f"opening axis must be 0 (wall x=const) or 1 (wall y=const), got {self.axis}")
        if not (self.u0 < self.u1 and self.z0 < self.z1):
            raise InvalidParameter(f"opening needs u0 < u1 and z0 < z1, got {self}")
        if self.closed and self.kind != "door":
            raise InvalidParameter("only doors can be closed")

    @property
    def width(self) -> float:
        return self.u1 - self.u0

    @property
    def height(self) -> float:
        return self.z1 - self.z0


def door(axis: int, coord: float, u0: float, width: float = 0.9, height: float = 2.1,
         floor: float = 0.0, closed: bool = False, name: str = "") -> OpeningSpec:
    """A door in wall ``axis``/``coord`` from ``u0`` to ``u0 + width``, standing on ``floor``."""
    return OpeningSpec("door", axis, coord, u0, u0 + width, floor, floor + height, closed, name)


def window(axis: int, coord: float, u0: float, width: float = 1.2, sill: float = 0.9,
           height: float = 1.2, floor: float = 0.0, name: str = "") -> OpeningSpec:
    """A window in wall ``axis``/``coord``, ``sill`` metres above ``floor``."""
    return OpeningSpec("window", axis, coord, u0, u0 + width, floor + sill, floor + sill + height, False, name)


@dataclass(frozen=True)
class ClutterSpec:
    """A piece of furniture: one or more boxes, one scene object.

    Parameters
    ----------
    kind : str
        "desk", "cabinet", "partition", ...
    boxes : tuple of ((3,), (3,)) lo/hi corners, room frame
    rgb : (3,) colour
    """

    kind: str
    boxes: tuple
    rgb: tuple = (0.55, 0.45, 0.35)


@dataclass(frozen=True)
class ManhattanSpec:
    """Definition of a Manhattan interior in the room frame.

    Parameters
    ----------
    boxes : tuple of ((3,), (3,))
        Interior = union of these boxes (lo, hi), metres.
    openings : tuple of OpeningSpec
        Including closed doors (``closed=True``).
    clutter : tuple of ClutterSpec
    wall_thickness, slab_thickness : float, metres
    neighbours : tuple of ((3,), (3,))
        Interiors of adjacent rooms (not part of the interior), seen through the
        openings; each must touch the outer face of the shell, never overlap it.
    """

    boxes: tuple
    openings: tuple = ()
    clutter: tuple = ()
    wall_thickness: float = 0.2
    slab_thickness: float = 0.25
    neighbours: tuple = ()

    def __post_init__(self) -> None:
        bx = tuple((tuple(float(c) for c in lo), tuple(float(c) for c in hi)) for lo, hi in self.boxes)
        if not bx:
            raise InvalidParameter("a Manhattan spec needs at least one interior box")
        for lo, hi in bx:
            if not all(a < b for a, b in zip(lo, hi)):
                raise InvalidParameter(f"interior box must have lo < hi on every axis, got {lo}, {hi}")
        object.__setattr__(self, "boxes", bx)
        nb = tuple((tuple(float(c) for c in lo), tuple(float(c) for c in hi)) for lo, hi in self.neighbours)
        grow = np.array([self.wall_thickness, self.wall_thickness, self.slab_thickness])
        for lo, hi in nb:
            for blo, bhi in bx:
                if np.all(np.asarray(lo) < np.asarray(bhi) + grow - 1e-9) and \
                        np.all(np.asarray(hi) > np.asarray(blo) - grow + 1e-9):
                    raise InvalidParameter(
                        f"neighbour room {lo}..{hi} overlaps the shell around interior box {blo}..{bhi}; "
                        "it must start at the outer face of the wall (wall thickness away from the interior)"
                    )
        object.__setattr__(self, "neighbours", nb)
        object.__setattr__(self, "openings", tuple(self.openings))
        object.__setattr__(self, "clutter", tuple(self.clutter))

    def box_array(self) -> np.ndarray:
        """Interior boxes as (b, 2, 3) float64."""
        return np.asarray(self.boxes, dtype=np.float64)

    def inside(self, p: np.ndarray, eps: float = 0.0) -> np.ndarray:
        """Whether points (..., 3) are inside the interior (closed boxes grown by ``eps``)."""
        return inside_boxes(self.box_array(), p, eps)

    def inward_sign(self, o: OpeningSpec) -> int:
        """+1 if the room is on the +axis side of the opening's wall plane, -1 if on the - side."""
        c = _opening_centre(o)
        e = np.zeros(3)
        e[o.axis] = 0.02
        a, b = bool(self.inside(c + e)), bool(self.inside(c - e))
        if a == b:
            raise InvalidParameter(
                f"opening {o.name or o} does not lie on a wall of the interior "
                f"(room on {'both sides' if a else 'neither side'} of plane axis {o.axis} = {o.coord})"
            )
        return 1 if a else -1

    def floor_below(self, p: np.ndarray) -> float:
        """Elevation of the interior floor below a point (room frame)."""
        bx = self.box_array()
        ok = (bx[:, 0, 0] <= p[0] + 1e-9) & (p[0] - 1e-9 <= bx[:, 1, 0]) & \
             (bx[:, 0, 1] <= p[1] + 1e-9) & (p[1] - 1e-9 <= bx[:, 1, 1]) & (bx[:, 0, 2] <= p[2] + 1e-9)
        if not ok.any():
            raise InvalidParameter(f"no interior floor below point {p}")
        return float(bx[ok, 0, 2].max())


def inside_boxes(boxes: np.ndarray, p: np.ndarray, eps: float = 0.0) -> np.ndarray:
    """Whether points (..., 3) lie in the union of boxes (b, 2, 3) grown by ``eps``."""
    p = np.asarray(p, dtype=np.float64)
    flat = p.reshape(-1, 3)
    out = np.zeros(len(flat), dtype=bool)
    for lo, hi in boxes:
        out |= np.all((flat >= lo - eps) & (flat <= hi + eps), axis=1)
    return out.reshape(p.shape[:-1])


def _opening_centre(o: OpeningSpec) -> np.ndarray:
    c = np.zeros(3)
    c[o.axis] = o.coord
    c[1 - o.axis] = 0.5 * (o.u0 + o.u1)
    c[2] = 0.5 * (o.z0 + o.z1)
    return c


def _opening_box(o: OpeningSpec, sign: int, depth_out: float, depth_in: float,
                 shrink: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Box spanning the opening rectangle from ``depth_in`` inside to ``depth_out`` outside the wall face."""
    lo, hi = np.zeros(3), np.zeros(3)
    a, u = o.axis, 1 - o.axis
    ends = sorted([o.coord + sign * depth_in, o.coord - sign * depth_out])
    lo[a], hi[a] = ends
    lo[u], hi[u] = o.u0 + shrink, o.u1 - shrink
    lo[2], hi[2] = o.z0 + shrink, o.z1 - shrink
    return lo, hi


def cut_boxes(spec: ManhattanSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    """The boxes subtracted from the shell for the openings (through the wall, a bit beyond)."""
    return [_opening_box(o, spec.inward_sign(o), spec.wall_thickness + 0.05, 0.05) for o in spec.openings]


# ------------------------------------------------------------------ colours
WALL_RGB = (0.86, 0.85, 0.80)
FLOOR_RGB = (0.55, 0.50, 0.45)
CEILING_RGB = (0.93, 0.93, 0.92)
REVEAL_RGB = (0.80, 0.79, 0.75)
FACADE_RGB = (0.75, 0.65, 0.55)
LEAF_RGB = (0.60, 0.42, 0.28)
GROUND_RGB = (0.40, 0.45, 0.33)


def _shell_objects(spec: ManhattanSpec) -> list[SceneObject]:
    t, s = spec.wall_thickness, spec.slab_thickness
    grow = np.array([t, t, s])
    bx = spec.box_array()
    outer = manifold_boxes([(lo - grow, hi + grow) for lo, hi in bx])
    inner = manifold_boxes([(lo, hi) for lo, hi in bx])
    shell = outer - inner
    cuts = cut_boxes(spec)
    if cuts:
        shell = shell - manifold_boxes(cuts)
    colours = {"wall": (WALL_RGB, 0.7), "floor": (FLOOR_RGB, 0.45), "ceiling": (CEILING_RGB, 0.8),
               "reveal": (REVEAL_RGB, 0.7), "facade": (FACADE_RGB, 0.55)}

    def in_cut(q):
        return inside_boxes(np.asarray(cuts).reshape(-1, 2, 3), q) if cuts else np.zeros(len(q), bool)

    return shell_objects(shell, spec.inside, in_cut, colours)


NEIGHBOUR_RGB = (0.80, 0.78, 0.70)


def _neighbour_objects(spec: ManhattanSpec) -> list[SceneObject]:
    """Shells of the adjacent rooms, without the parts inside the main shell (so doors lead in)."""
    if not spec.neighbours:
        return []
    t, s = spec.wall_thickness, spec.slab_thickness
    grow = np.array([t, t, s])
    main = manifold_boxes([(lo - grow, hi + grow) for lo, hi in spec.box_array()])
    objs = []
    for i, (lo, hi) in enumerate(np.asarray(spec.neighbours, dtype=np.float64)):
        # the cavity reaches 1 mm into the main shell: a face exactly coplanar with the
        # shell's outer face would survive the CSG as a zero-thickness sheet across the door
        eps = np.array([0.001, 0.001, 0.0])
        shell = manifold_boxes([(lo - grow, hi + grow)]) - manifold_boxes([(lo - eps, hi + eps)]) - main
        v, tri = manifold_to_mesh(shell)
        objs.append(SceneObject(f"neighbour:{i}", "neighbour", v, tri, NEIGHBOUR_RGB, 0.6))
    return objs


def _leaf_objects(spec: ManhattanSpec) -> list[SceneObject]:
    objs = []
    for i, o in enumerate(spec.openings):
        if not o.closed:
            continue
        sign = spec.inward_sign(o)
        lo, hi = _opening_box(o, sign, DOOR_LEAF_RECESS + DOOR_LEAF_THICKNESS, -DOOR_LEAF_RECESS)
        v, t = box_mesh(lo, hi)
        objs.append(SceneObject(f"door_leaf:{i}", "door_leaf", v, t, LEAF_RGB, 0.5))
    return objs


FRAME_RGB = (0.95, 0.95, 0.95)
FRAME_RECESS, FRAME_DEPTH, FRAME_WIDTH = 0.06, 0.06, 0.05


def _frame_objects(spec: ManhattanSpec) -> list[SceneObject]:
    """Frames inside the open openings: 5 cm profiles, 6 cm behind the room-side wall face.

    Doors get two jambs and a head, windows also a sill profile.  The ground truth
    opening stays the structural hole cut through the wall.
    """
    objs = []
    fw = FRAME_WIDTH
    for i, o in enumerate(spec.openings):
        if o.closed:
            continue
        sign = spec.inward_sign(o)
        a, u = o.axis, 1 - o.axis
        ends = sorted([o.coord - sign * FRAME_RECESS, o.coord - sign * (FRAME_RECESS + FRAME_DEPTH)])
        parts = [(o.u0, o.u0 + fw, o.z0, o.z1), (o.u1 - fw, o.u1, o.z0, o.z1), (o.u0 + fw, o.u1 - fw, o.z1 - fw, o.z1)]
        if o.kind == "window":
            parts.append((o.u0 + fw, o.u1 - fw, o.z0, o.z0 + fw))
        meshes = []
        for u0, u1, z0, z1 in parts:
            lo, hi = np.zeros(3), np.zeros(3)
            lo[a], hi[a] = ends
            lo[u], hi[u] = u0, u1
            lo[2], hi[2] = z0, z1
            meshes.append(box_mesh(lo, hi))
        v, t = merge_meshes(meshes)
        objs.append(SceneObject(f"frame:{i}", "frame", v, t, FRAME_RGB, 0.8))
    return objs


GLASS_RECESS, GLASS_TRANSMITTANCE = 0.09, 0.92


def _glass_objects(spec: ManhattanSpec, transmittance: float = GLASS_TRANSMITTANCE) -> list[SceneObject]:
    """A pane in every open window, 9 cm behind the room-side wall face; most pulses pass."""
    objs = []
    for i, o in enumerate(spec.openings):
        if o.kind != "window":
            continue
        sign = spec.inward_sign(o)
        a, u = o.axis, 1 - o.axis
        corners = []
        for uu, zz in ((o.u0, o.z0), (o.u1, o.z0), (o.u1, o.z1), (o.u0, o.z1)):
            p = np.zeros(3)
            p[a], p[u], p[2] = o.coord - sign * GLASS_RECESS, uu, zz
            corners.append(p)
        v, t = quad_mesh(np.array(corners))
        objs.append(SceneObject(f"glass:{i}", "glass", v, t, (0.75, 0.85, 0.9), 0.15, transmittance))
    return objs


def _clutter_objects(spec: ManhattanSpec) -> list[SceneObject]:
    objs = []
    counts: dict[str, int] = {}
    for c in spec.clutter:
        k = counts.get(c.kind, 0)
        counts[c.kind] = k + 1
        v, t = merge_meshes(box_mesh(lo, hi) for lo, hi in c.boxes)
        objs.append(SceneObject(f"clutter:{c.kind}:{k}", "clutter", v, t, c.rgb, 0.5))
    return objs


def exterior_world(spec: ManhattanSpec, rng: np.random.Generator, *, n_buildings: int = 5,
                   n_trees: int = 8, ground_drop: float = 0.12, extent: float = 90.0) -> list[SceneObject]:
    """Ground plane, buildings and trees around the interior (room frame), random by ``rng``.

    The ground lies ``ground_drop`` below the lowest floor; buildings stand 6-30 m and
    trees 4-20 m outside the building's footprint, never overlapping it.
    """
    bx = spec.box_array()
    if spec.neighbours:
        bx = np.concatenate([bx, np.asarray(spec.neighbours, dtype=np.float64)])
    t = spec.wall_thickness
    lo = bx[:, 0].min(axis=0) - t
    hi = bx[:, 1].max(axis=0) + t
    zg = bx[:, 0, 2].min() - ground_drop
    c = 0.5 * (lo + hi)
    objs = []
    e = extent
    v, tri = quad_mesh(np.array([[c[0] - e, c[1] - e, zg], [c[0] + e, c[1] - e, zg],
                                 [c[0] + e, c[1] + e, zg], [c[0] - e, c[1] + e, zg]]))
    objs.append(SceneObject("ground", "ground", v, tri, GROUND_RGB, 0.35))
    placed: list[tuple[np.ndarray, np.ndarray]] = [(lo[:2] - 3.0, hi[:2] + 3.0)]

    def free(a: np.ndarray, b: np.ndarray) -> bool:
        return all(np.any(b < pl) or np.any(a > ph) for pl, ph in placed)

    k = 0
    for _ in range(200):
        if k >= n_buildings:
            break
        size = rng.uniform([4, 4, 3], [12, 12, 14])
        ang = rng.uniform(0, 2 * np.pi)
        dist = rng.uniform(6, 30) + 0.5 * np.linalg.norm(hi[:2] - lo[:2])
        ctr = c[:2] + dist * np.array([np.cos(ang), np.sin(ang)])
        a, b = ctr - size[:2] / 2, ctr + size[:2] / 2
        if not free(a - 1, b + 1):
            continue
        placed.append((a, b))
        v, tri = box_mesh([a[0], a[1], zg - 0.5], [b[0], b[1], zg + size[2]])
        rgb = tuple(np.clip(np.array(FACADE_RGB) + rng.uniform(-0.15, 0.15, 3), 0, 1))
        objs.append(SceneObject(f"building:{k}", "exterior", v, tri, rgb, 0.5))
        k += 1
    k = 0
    for _ in range(300):
        if k >= n_trees:
            break
        ang = rng.uniform(0, 2 * np.pi)
        dist = rng.uniform(4, 20) + 0.5 * np.linalg.norm(hi[:2] - lo[:2])
        ctr = c[:2] + dist * np.array([np.cos(ang), np.sin(ang)])
        r_crown = rng.uniform(1.0, 2.2)
        if not free(ctr - r_crown, ctr + r_crown):
            continue
        placed.append((ctr - r_crown, ctr + r_crown))
        trunk_h = rng.uniform(1.8, 3.0)
        v1, t1 = cylinder_mesh([ctr[0], ctr[1], zg], rng.uniform(0.1, 0.22), trunk_h + 0.3, 12)
        v2, t2 = cylinder_mesh([ctr[0], ctr[1], zg + trunk_h], r_crown, rng.uniform(2.0, 4.0), 16)
        objs.append(SceneObject(f"tree:{k}:trunk", "exterior", v1, t1, (0.35, 0.25, 0.15), 0.3))
        objs.append(SceneObject(f"tree:{k}:crown", "exterior", v2, t2, (0.2, 0.45, 0.15), 0.3))
        k += 1
    return objs


def manhattan_scene(boxes: Sequence, openings: Sequence[OpeningSpec] = (), clutter: Sequence[ClutterSpec] = (),
                    stations: np.ndarray | None = None, *, wall_thickness: float = 0.2,
                    slab_thickness: float = 0.25, exterior: bool = True, neighbours: Sequence = (),
                    frames: bool = False, glass: bool = False, rotation: float = 0.0,
                    translation: Sequence[float] = (0.0, 0.0, 0.0), seed: int = 0, name: str = "manhattan",
                    default_step_deg: float = 0.3) -> Scene:
    """Build a scene from interior boxes, openings and clutter (room frame).

    Parameters
    ----------
    boxes : sequence of (lo (3,), hi (3,))
        Interior = union of the boxes, metres.
    openings : sequence of OpeningSpec
        Doors and windows (``closed=True`` doors get a leaf).
    clutter : sequence of ClutterSpec
    stations : (k, 3) float64, optional
        Scanner positions in the room frame; default one at 1.5 m above the floor at the
        centre of the largest box.
    wall_thickness, slab_thickness : float, metres
    exterior : bool
        Add the world outside (ground, buildings, trees), random by ``seed``.
    neighbours : sequence of (lo (3,), hi (3,))
        Adjacent rooms (kind "neighbour"): their interiors start at the outer face of
        the shell, so a door into one shows its floor, walls and ceiling 0.2-4 m away.
    frames : bool
        Put door and window frames (kind "frame", 5 cm profiles) in the open openings,
        6-12 cm behind the room-side wall face; the ground truth opening stays the hole.
    glass : bool
        Put a pane (kind "glass", transmittance 0.92) in every window, 9 cm behind the
        wall face: a few pulses return from it, most go through, as with real glass.
    rotation : float, radians
        Rotation about Z of the room frame into the world.
    translation : (3,) float64, metres
        World position of the room-frame origin (may be UTM-scale).
    seed : int
    name : str
    default_step_deg : float, degrees

    Returns
    -------
    Scene
        With ``spec`` set, so :func:`pcrecon.synth.groundtruth.ground_truth` can derive
        the exact ground truth.
    """
    spec = ManhattanSpec(tuple(boxes), tuple(openings), tuple(clutter), wall_thickness, slab_thickness,
                         tuple(neighbours))
    for o in spec.openings:
        spec.inward_sign(o)  # raises for an opening that is not on a wall
    if stations is None:
        bx = spec.box_array()
        big = int(np.argmax(np.prod(bx[:, 1] - bx[:, 0], axis=1)))
        ctr = 0.5 * (bx[big, 0] + bx[big, 1])
        stations = np.array([[ctr[0], ctr[1], bx[big, 0, 2] + 1.5]])
    stations = np.asarray(stations, float).reshape(-1, 3)
    bad = ~spec.inside(stations, eps=-0.05)
    if bad.any():
        raise InvalidParameter(f"scanner stations must be inside the interior, these are not: {stations[bad].tolist()}")
    objs = _shell_objects(spec) + _leaf_objects(spec) + _clutter_objects(spec) + _neighbour_objects(spec)
    if frames:
        objs += _frame_objects(spec)
    if glass:
        objs += _glass_objects(spec)
    if exterior:
        objs += exterior_world(spec, np.random.default_rng([seed, 7]))
    return Scene(tuple(objs), stations, float(rotation), np.asarray(translation, float), name, spec,
                 default_step_deg)


# ------------------------------------------------------------------ clutter
class _Placer:
    """Random, non-overlapping furniture placement on the floor of the interior."""

    def __init__(self, spec_boxes, openings, stations, rng, keep_views: bool = False):
        self.tmp = ManhattanSpec(spec_boxes, openings)
        self.rng = rng
        self.taken: list[tuple[np.ndarray, np.ndarray]] = []
        if keep_views:
            # squares along every station-to-opening sight line that stays inside the room
            for o in openings:
                c = _opening_centre(o)
                c[o.axis] += self.tmp.inward_sign(o) * 0.05
                for st in np.asarray(stations, float).reshape(-1, 3):
                    f = np.linspace(0.0, 1.0, max(int(np.linalg.norm(c[:2] - st[:2]) / 0.25), 2))
                    line = st[None, :2] + f[:, None] * (c[:2] - st[:2])[None, :]
                    pts = np.column_stack([line, np.full(len(line), st[2])])
                    if self.tmp.inside(pts).all():
                        self.taken += [(q - 0.45, q + 0.45) for q in line]
        for o in openings:  # keep the space in front of every opening free
            s = self.tmp.inward_sign(o)
            lo, hi = _opening_box(o, s, 0.0, 1.2)
            lo[1 - o.axis] -= 0.3
            hi[1 - o.axis] += 0.3
            self.taken.append((lo[:2], hi[:2]))
        for st in np.asarray(stations, float).reshape(-1, 3):
            self.taken.append((st[:2] - 0.7, st[:2] + 0.7))
        self.out: list[ClutterSpec] = []

    def fits(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        """Footprint [lo, hi] (3,) on one constant floor, under the ceiling by >= 0.3 m, free."""
        xs = np.linspace(lo[0], hi[0], 4)
        ys = np.linspace(lo[1], hi[1], 4)
        g = np.array([[x, y] for x in xs for y in ys])
        base = np.column_stack([g, np.full(len(g), lo[2] + 0.05)])
        below = np.column_stack([g, np.full(len(g), lo[2] - 0.01)])
        top = np.column_stack([g, np.full(len(g), hi[2] + 0.3)])
        if not (self.tmp.inside(base, eps=-0.02).all() and not self.tmp.inside(below).any()
                and self.tmp.inside(top).all()):
            return False
        return all(np.any(hi[:2] + 0.05 < a) or np.any(lo[:2] - 0.05 > b) for a, b in self.taken)

    def add(self, kind, boxes, rgb) -> bool:
        bx = np.asarray(boxes, float)
        lo, hi = bx[:, 0].min(axis=0), bx[:, 1].max(axis=0)
        if not self.fits(lo, hi):
            return False
        self.taken.append((lo[:2], hi[:2]))
        self.out.append(ClutterSpec(kind, tuple((tuple(a), tuple(b)) for a, b in bx), rgb))
        return True

    def _spot(self, box, w, d):
        lo, hi = np.asarray(box[0]), np.asarray(box[1])
        if hi[0] - lo[0] < w + 0.1 or hi[1] - lo[1] < d + 0.1:
            return None
        x = self.rng.uniform(lo[0] + 0.05, hi[0] - w - 0.05)
        y = self.rng.uniform(lo[1] + 0.05, hi[1] - d - 0.05)
        return np.array([x, y, lo[2]])

    def _box(self):
        bx = self.tmp.box_array()
        area = np.prod(bx[:, 1, :2] - bx[:, 0, :2], axis=1)
        return bx[self.rng.choice(len(bx), p=area / area.sum())]

    def desk(self, tries=40):
        for _ in range(tries):
            w, d = (1.4, 0.7) if self.rng.random() < 0.5 else (0.7, 1.4)
            p = self._spot(self._box(), w, d)
            if p is None:
                continue
            h = 0.74
            top = (p + [0, 0, h - 0.03], p + [w, d, h])
            if w > d:
                sides = [(p, p + [0.03, d, h - 0.03]), (p + [w - 0.03, 0, 0], p + [w, d, h - 0.03]),
                         (p + [0.03, d - 0.03, 0.3], p + [w - 0.03, d, h - 0.03])]
            else:
                sides = [(p, p + [w, 0.03, h - 0.03]), (p + [0, d - 0.03, 0], p + [w, d, h - 0.03]),
                         (p + [w - 0.03, 0.03, 0.3], p + [w, d - 0.03, h - 0.03])]
            if self.add("desk", [top] + sides, (0.62, 0.50, 0.36)):
                return True
        return False

    def cabinet(self, tries=60):
        """A tall cabinet 2 cm off a wall (it occludes the wall behind it)."""
        for _ in range(tries):
            b = self._box()
            lo, hi = np.asarray(b[0]), np.asarray(b[1])
            w, d, h = self.rng.uniform(0.8, 1.4), 0.45, self.rng.uniform(1.6, 2.1)
            side = self.rng.integers(4)
            ax = side // 2
            u = 1 - ax
            if hi[u] - lo[u] < w + 0.2:
                continue
            u0 = self.rng.uniform(lo[u] + 0.1, hi[u] - w - 0.1)
            a0 = lo[ax] + 0.02 if side % 2 == 0 else hi[ax] - 0.02 - d
            c_lo = np.zeros(3)
            c_hi = np.zeros(3)
            c_lo[ax], c_hi[ax] = a0, a0 + d
            c_lo[u], c_hi[u] = u0, u0 + w
            c_lo[2], c_hi[2] = lo[2], lo[2] + h
            # the face behind it must be a real wall
            behind = c_lo.copy()
            behind[ax] = (lo[ax] - 0.05) if side % 2 == 0 else (hi[ax] + 0.05)
            behind[u] = u0 + w / 2
            behind[2] = lo[2] + 1.0
            if self.tmp.inside(behind):
                continue
            if self.add("cabinet", [(c_lo, c_hi)], (0.45, 0.47, 0.52)):
                return True
        return False

    def partition(self, tries=40):
        for _ in range(tries):
            length, h = self.rng.uniform(1.0, 1.8), self.rng.uniform(1.4, 1.75)
            w, d = (length, 0.05) if self.rng.random() < 0.5 else (0.05, length)
            p = self._spot(self._box(), w, d)
            if p is None:
                continue
            if self.add("partition", [(p, p + [w, d, h])], (0.35, 0.42, 0.55)):
                return True
        return False


def random_clutter(boxes, openings, stations, rng: np.random.Generator, *, desks: int = 3,
                   cabinets: int = 2, partitions: int = 1, keep_views: bool = False) -> tuple:
    """Furniture placed at random on the floor, clear of the openings and the stations.

    ``keep_views=True`` also keeps clear the straight sight lines (0.9 m wide) from every
    station to every opening it faces inside the room.  Returns a tuple of
    :class:`ClutterSpec` (fewer than asked when the room is full).
    """
    pl = _Placer(tuple(boxes), tuple(openings), stations, rng, keep_views)
    for _ in range(cabinets):
        pl.cabinet()
    for _ in range(desks):
        pl.desk()
    for _ in range(partitions):
        pl.partition()
    return tuple(pl.out)


def rooms_behind_doors(boxes, openings, *, depth: float = 3.5, width: float = 3.2, height: float = 2.7,
                       wall_thickness: float = 0.2, slab_thickness: float = 0.25) -> tuple:
    """Neighbour-room boxes behind every open door (skipping those that would collide).

    Each room is ``width`` wide (centred on its door), ``depth`` deep, ``height`` high,
    on the door's floor, starting at the outer face of the wall.
    """
    spec = ManhattanSpec(tuple(boxes), tuple(openings), (), wall_thickness, slab_thickness)
    grow = np.array([wall_thickness, wall_thickness, slab_thickness])
    taken = [(np.asarray(lo) - grow, np.asarray(hi) + grow) for lo, hi in spec.boxes]
    out = []
    for o in spec.openings:
        if o.kind != "door" or o.closed:
            continue
        sign = spec.inward_sign(o)
        lo, hi = np.zeros(3), np.zeros(3)
        a, u = o.axis, 1 - o.axis
        ends = sorted([o.coord - sign * wall_thickness, o.coord - sign * (wall_thickness + depth)])
        lo[a], hi[a] = ends
        mid = 0.5 * (o.u0 + o.u1)
        lo[u], hi[u] = mid - width / 2, mid + width / 2
        lo[2], hi[2] = o.z0, o.z0 + height
        if any(np.all(lo < th - 1e-9) and np.all(hi > tl + 1e-9) for tl, th in taken):
            continue
        taken.append((lo - grow, hi + grow))
        out.append((tuple(lo), tuple(hi)))
    return tuple(out)


# ------------------------------------------------------------------ factories
def office(seed: int = 0, *, rotation: float | None = None, translation: Sequence[float] | None = None,
           clutter: bool = True, exterior: bool = True, frames: bool = False, glass: bool = False) -> Scene:
    """An office with two ceiling heights (2.7 m and 3.2 m) and a step in plan.

    Openings: two open doors, three windows (sills 0.8-1.0 m) and one closed door.
    Two stations.  Default placement: rotated 23.7 degrees, translated to (1250.37, -842.61, 3.2).
    """
    boxes = [((0.0, 0.0, 0.0), (4.2, 5.0, 2.7)), ((4.2, 0.0, 0.0), (7.5, 5.6, 3.2))]
    openings = [
        door(1, 0.0, 0.8, 0.9, 2.1, name="door south"),
        door(1, 0.0, 6.2, 0.9, 2.1, name="door south-east"),
        door(0, 0.0, 2.8, 0.9, 2.05, closed=True, name="closed door west"),
        window(1, 5.0, 1.2, 1.4, 0.9, 1.3, name="window north"),
        window(0, 7.5, 1.6, 2.0, 0.8, 1.5, name="window east"),
        window(1, 5.6, 5.0, 1.5, 1.0, 1.2, name="window north-east"),
    ]
    stations = np.array([[2.0, 2.6, 1.5], [5.9, 3.1, 1.5]])
    rng = np.random.default_rng([seed, 1])
    cl = random_clutter(boxes, openings, stations, rng, desks=3, cabinets=2, partitions=1) if clutter else ()
    return manhattan_scene(
        boxes, openings, cl, stations, frames=frames, glass=glass, rotation=np.radians(23.7) if rotation is None else rotation,
        translation=(1250.37, -842.61, 3.2) if translation is None else translation,
        seed=seed, name="office", exterior=exterior, default_step_deg=0.3,
    )


def l_hallway(seed: int = 0, *, rotation: float | None = None, translation: Sequence[float] | None = None,
              clutter: bool = True, exterior: bool = True, rooms_behind: bool = False, frames: bool = False, glass: bool = False) -> Scene:
    """An L-shaped hallway (12 m + 8 m arms, 2 m wide, 2.7 m high).

    Six open doors, one closed door, one window at the end of the long arm. Four stations.
    ``rooms_behind=True`` puts an office (3.2 x 3.5 m, kind "neighbour") behind every open
    door where it fits, as in a real office building: the scan then sees floors and walls
    0.2-4 m beyond the hallway's walls.
    """
    boxes = [((0.0, 0.0, 0.0), (12.0, 2.0, 2.7)), ((10.0, 2.0, 0.0), (12.0, 10.0, 2.7))]
    openings = [
        door(1, 0.0, 1.5, 0.9, 2.1, name="door s1"),
        door(1, 0.0, 5.0, 0.9, 2.1, name="door s2"),
        door(1, 0.0, 8.2, 1.0, 2.1, name="door s3"),
        door(1, 2.0, 3.0, 0.9, 2.1, name="door n1"),
        door(1, 2.0, 6.5, 0.9, 2.1, closed=True, name="closed door n2"),
        door(0, 10.0, 5.0, 0.9, 2.1, name="door w1"),
        door(0, 12.0, 7.0, 0.9, 2.1, name="door e1"),
        window(0, 0.0, 0.5, 1.0, 1.0, 1.2, name="window end"),
    ]
    stations = np.array([[2.5, 1.0, 1.5], [7.0, 1.0, 1.5], [11.0, 1.2, 1.5], [11.0, 7.5, 1.5]])
    rng = np.random.default_rng([seed, 2])
    cl = random_clutter(boxes, openings, stations, rng, desks=0, cabinets=3, partitions=0) if clutter else ()
    nb = rooms_behind_doors(boxes, openings) if rooms_behind else ()
    return manhattan_scene(
        boxes, openings, cl, stations, frames=frames, glass=glass, neighbours=nb,
        rotation=np.radians(-37.2) if rotation is None else rotation,
        translation=(-310.55, 2204.18, -1.75) if translation is None else translation,
        seed=seed, name="hallway", exterior=exterior, default_step_deg=0.4,
    )


def stairway(seed: int = 0, *, rotation: float | None = None, translation: Sequence[float] | None = None,
             n_steps: int = 12, clutter: bool = True, exterior: bool = True) -> Scene:
    """A straight stairwell: lower landing, ``n_steps`` risers of 17.5 cm, upper landing.

    The interior is the union of one box per tread, each from its tread up to a flat
    ceiling 2.7 m above the upper landing.  Doors on both landings, a window above
    the upper landing.  Three stations: one per landing, one half-way up the flight.
    """
    if n_steps < 2:
        raise InvalidParameter(f"a stairway needs at least 2 steps, got {n_steps}")
    rise, tread, width = 0.175, 0.28, 1.6
    x0 = 1.6  # lower landing length
    top = n_steps * rise
    ceiling = top + 2.7
    boxes = [((0.0, 0.0, 0.0), (x0, width, ceiling))]
    for i in range(1, n_steps):
        boxes.append(((x0 + (i - 1) * tread, 0.0, i * rise), (x0 + i * tread, width, ceiling)))
    x1 = x0 + (n_steps - 1) * tread
    boxes.append(((x1, 0.0, top), (x1 + 1.8, width, ceiling)))
    openings = [
        door(0, 0.0, 0.35, 0.9, 2.1, name="door lower landing"),
        door(1, width, x1 + 0.5, 0.9, 2.1, floor=top, name="door upper landing"),
        window(1, 0.0, x1 + 0.4, 1.1, 1.0, 1.2, floor=top, name="window upper landing"),
    ]
    # lower landing, half-way up the flight (on a tread: the risers near the top hide
    # their bottom corners from both landings), upper landing
    mid = n_steps // 2
    stations = np.array([[0.8, 0.8, 1.5], [x0 + (mid - 0.5) * tread, 0.8, mid * rise + 1.5],
                         [x1 + 1.0, 0.8, top + 1.5]])
    rng = np.random.default_rng([seed, 3])
    del clutter, rng  # no room for furniture on a stair; the steps occlude enough
    return manhattan_scene(
        boxes, openings, (), stations, rotation=np.radians(61.3) if rotation is None else rotation,
        translation=(88.8, 45.6, 12.0) if translation is None else translation,
        seed=seed, name="stairway", exterior=exterior, default_step_deg=0.35,
    )


def georef_room(seed: int = 0, *, rotation: float | None = None, translation: Sequence[float] | None = None,
                clutter: bool = True, exterior: bool = True, frames: bool = False, glass: bool = False) -> Scene:
    """A simple 5 x 4 x 2.8 m room placed at UTM-scale coordinates (512345.25, 5403210.75, 40.0).

    One door, two windows, one station; the scanned cloud carries the offset.
    """
    boxes = [((0.0, 0.0, 0.0), (5.0, 4.0, 2.8))]
    openings = [
        door(1, 0.0, 0.6, 0.9, 2.1, name="door"),
        window(0, 5.0, 1.2, 1.6, 0.9, 1.3, name="window east"),
        window(1, 4.0, 1.5, 1.8, 0.85, 1.4, name="window north"),
    ]
    stations = np.array([[2.3, 2.1, 1.5]])
    rng = np.random.default_rng([seed, 4])
    cl = random_clutter(boxes, openings, stations, rng, desks=2, cabinets=1, partitions=0) if clutter else ()
    return manhattan_scene(
        boxes, openings, cl, stations, frames=frames, glass=glass, rotation=np.radians(12.5) if rotation is None else rotation,
        translation=(512345.25, 5403210.75, 40.0) if translation is None else translation,
        seed=seed, name="georef", exterior=exterior, default_step_deg=0.25,
    )


def _snap(x: float, q: float = 0.05) -> float:
    return float(np.round(x / q) * q)


def random_room(seed: int = 0, *, n_boxes: int | None = None, n_openings: int | None = None,
                closed_doors: int = 1, clutter: bool = True, exterior: bool = True,
                rotation: float | None = None, translation: Sequence[float] | None = None) -> Scene:
    """A random Manhattan interior, for property tests of the reconstruction.

    One base box (3.5-8 x 3-6 m, 2.5-3.2 m high) and ``n_boxes - 1`` boxes (default
    1-2) attached to its sides, each with its own ceiling height; all floors at 0;
    coordinates on a 5 cm grid.  ``n_openings`` (default 3-6) doors and windows on
    walls wide enough for them (>= 30 cm from the wall's ends and from each other),
    plus ``closed_doors`` closed doors.  One station per box; clutter keeps the sight
    lines from the stations to the openings clear; random rotation and a
    translation of a few km unless given.  Deterministic by ``seed``.
    """
    from pcrecon.synth.groundtruth import _Grid, _rectangles

    rng = np.random.default_rng([seed, 5])
    n_boxes = int(rng.integers(1, 4)) if n_boxes is None else int(n_boxes)
    if n_boxes < 1:
        raise InvalidParameter(f"n_boxes must be >= 1, got {n_boxes}")
    w, d = _snap(rng.uniform(3.5, 8.0)), _snap(rng.uniform(3.0, 6.0))
    boxes = [((0.0, 0.0, 0.0), (w, d, _snap(rng.uniform(2.5, 3.2))))]
    for _ in range(200):
        if len(boxes) >= n_boxes:
            break
        lo, hi = (np.asarray(b) for b in boxes[int(rng.integers(len(boxes)))])
        ax = int(rng.integers(2))
        u = 1 - ax
        side = int(rng.integers(2))
        size_u = _snap(rng.uniform(1.8, max(1.9, hi[u] - lo[u] + 1.5)))
        depth = _snap(rng.uniform(1.8, 4.0))
        u0 = _snap(rng.uniform(lo[u] - size_u + 1.0, hi[u] - 1.0))
        nlo, nhi = np.zeros(3), np.zeros(3)
        nlo[u], nhi[u] = u0, u0 + size_u
        if side == 0:
            nlo[ax], nhi[ax] = lo[ax] - depth, lo[ax]
        else:
            nlo[ax], nhi[ax] = hi[ax], hi[ax] + depth
        nhi[2] = _snap(rng.uniform(2.4, 3.5))
        # no overlap with the other boxes (touching is fine)
        if any(np.all(nlo[:2] < np.asarray(b[1])[:2] - 1e-9) and np.all(nhi[:2] > np.asarray(b[0])[:2] + 1e-9)
               for b in boxes):
            continue
        boxes.append((tuple(nlo), tuple(nhi)))
    bx = np.asarray(boxes, dtype=np.float64)
    spec0 = ManhattanSpec(tuple(boxes))
    g = _Grid(bx)
    walls = []  # (axis, coord, u0, u1, top) of wall rectangles standing on the floor
    for a in (0, 1):
        for i, _sign, mask in g.faces(a):
            for j0, j1, k0, k1 in _rectangles(mask):
                if k0 == 0 and g.c[1 - a][j1] - g.c[1 - a][j0] >= 1.6:
                    walls.append((a, float(g.c[a][i]), float(g.c[1 - a][j0]), float(g.c[1 - a][j1]),
                                  float(g.c[2][k1])))
    n_open = int(rng.integers(3, 7)) if n_openings is None else int(n_openings)
    used: dict[int, list] = {}
    openings = []
    want = ["door"] * max(1, n_open // 3) + ["window"] * (n_open - max(1, n_open // 3)) + ["closed"] * closed_doors
    for kind in want:
        for _ in range(100):
            wi = int(rng.integers(len(walls)))
            a, coord, u0, u1, top = walls[wi]
            width = _snap(rng.uniform(0.8, 1.0)) if kind != "window" else _snap(rng.uniform(0.8, 1.8))
            lo_u, hi_u = u0 + 0.3, u1 - 0.3 - width
            if hi_u < lo_u:
                continue
            start = _snap(rng.uniform(lo_u, hi_u))
            if start < lo_u - 1e-9 or start > hi_u + 1e-9:
                continue
            if any(start < b + 0.3 and start + width > a_ - 0.3 for a_, b in used.get(wi, [])):
                continue
            if kind == "window":
                sill = _snap(rng.uniform(0.8, 1.0))
                height = _snap(min(top - sill - 0.25, rng.uniform(1.0, 1.5)))
                if height < 0.6:
                    continue
                op = window(a, coord, start, width, sill, height, name=f"window {len(openings)}")
            else:
                height = _snap(min(top - 0.3, rng.uniform(2.0, 2.1)))
                op = door(a, coord, start, width, height, closed=kind == "closed",
                          name=f"{'closed door' if kind == 'closed' else 'door'} {len(openings)}")
            spec0.inward_sign(op)
            used.setdefault(wi, []).append((start, start + width))
            openings.append(op)
            break
    stations = np.array([[0.5 * (b[0][0] + b[1][0]), 0.5 * (b[0][1] + b[1][1]), 1.5] for b in boxes])
    cl = random_clutter(boxes, openings, stations, np.random.default_rng([seed, 6]), desks=2, cabinets=2,
                        partitions=1, keep_views=True) if clutter else ()
    if rotation is None:
        rotation = float(rng.uniform(0, 2 * np.pi))
    if translation is None:
        translation = (_snap(rng.uniform(-3000, 3000), 0.01), _snap(rng.uniform(-3000, 3000), 0.01),
                       _snap(rng.uniform(-5, 50), 0.01))
    return manhattan_scene(boxes, openings, cl, stations, rotation=rotation, translation=translation,
                           seed=seed, name=f"random{seed}", exterior=exterior, default_step_deg=0.3)


SCENES = {"office": office, "hallway": l_hallway, "stairway": stairway, "georef": georef_room}
