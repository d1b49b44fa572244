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

Modules: this one builds scenes (:func:`manhattan_scene`) and holds the factories;
:mod:`pcrecon.synth.scenes_spec` the specifications, :mod:`pcrecon.synth.scenes_objects` the
triangle objects, :mod:`pcrecon.synth.scenes_layout` the furniture and neighbour rooms.
Every name stays importable from here.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pcrecon.errors import InvalidParameter
from pcrecon.synth.scene import Scene

# (the parts, each importable from here as before the split)
from pcrecon.synth.scenes_layout import _Placer, random_clutter, rooms_behind_doors  # noqa: F401
from pcrecon.synth.scenes_objects import (  # noqa: F401
    CEILING_RGB,
    DOOR_LEAF_RECESS,
    DOOR_LEAF_THICKNESS,
    FACADE_RGB,
    FLOOR_RGB,
    FRAME_DEPTH,
    FRAME_RECESS,
    FRAME_RGB,
    FRAME_WIDTH,
    GLASS_RECESS,
    GLASS_TRANSMITTANCE,
    GROUND_RGB,
    LEAF_RGB,
    NEIGHBOUR_RGB,
    REVEAL_RGB,
    WALL_RGB,
    _clutter_objects,
    _frame_objects,
    _glass_objects,
    _leaf_objects,
    _neighbour_objects,
    _shell_objects,
    exterior_world,
)
from pcrecon.synth.scenes_spec import (  # noqa: F401
    ClutterSpec,
    ManhattanSpec,
    OpeningSpec,
    _opening_box,
    _opening_centre,
    cut_boxes,
    door,
    inside_boxes,
    window,
)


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
    from pcrecon.synth.groundtruth_grid import _Grid, _rectangles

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
