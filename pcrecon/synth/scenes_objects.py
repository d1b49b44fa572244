"""The triangle objects of a Manhattan scene (room frame), built from its :class:`ManhattanSpec`.

The shell (CSG with manifold3d, split into wall / floor / ceiling / reveal / facade),
closed door leaves, frames, window panes, clutter meshes, the shells of neighbour rooms and
the world outside (:func:`exterior_world`, also used by the polygon rooms).
"""

from __future__ import annotations

import numpy as np

from pcrecon.geometry.meshes import box_mesh, cylinder_mesh, merge_meshes, quad_mesh
from pcrecon.synth.scene import (GLASS_RECESS, GLASS_TRANSMITTANCE, SceneObject, free_footprints, manifold_boxes,
                                 manifold_to_mesh, shell_objects)
from pcrecon.synth.scenes_spec import ManhattanSpec, _opening_box, cut_boxes, inside_boxes

DOOR_LEAF_RECESS = 0.03  # room-side face of a closed leaf, behind the wall face
DOOR_LEAF_THICKNESS = 0.04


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

    spread = 0.5 * np.linalg.norm(hi[:2] - lo[:2])
    blocks = free_footprints(rng, c[:2], placed, n_buildings, ([4, 4, 3], [12, 12, 14]), (6, 30), spread)
    for k, (a, b, size) in enumerate(blocks):
        v, tri = box_mesh([a[0], a[1], zg - 0.5], [b[0], b[1], zg + size[2]])
        rgb = tuple(np.clip(np.array(FACADE_RGB) + rng.uniform(-0.15, 0.15, 3), 0, 1))
        objs.append(SceneObject(f"building:{k}", "exterior", v, tri, rgb, 0.5))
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
