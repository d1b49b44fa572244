"""BuildingModel -> plain mesh descriptions (no bpy), for the ``tool`` layer to create.

Each item is a :class:`MeshSpec`: a name, vertices, faces (polygons as index lists)
and/or edges, and the collection role.  Coordinates stay in the scan's local frame,
the same frame the imported scan uses, so results line up with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class MeshSpec:
    """A mesh to create.

    Parameters
    ----------
    name : str
    role : str
        "interior", "wall", "floor", "ceiling", "door", "window", "wireframe".
    vertices : (v, 3) float64, metres
    faces : list of index lists
    edges : list of (i, j)
    props : dict
        Custom properties set on the object (e.g. width, height, GlobalId).
    collection : tuple of str
        Nested collections (under the model's) it goes in; empty: its class collection.
    """

    name: str
    role: str
    vertices: np.ndarray
    faces: list = field(default_factory=list)
    edges: list = field(default_factory=list)
    props: dict = field(default_factory=dict)
    collection: tuple = ()


_BOX_FACES = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def slab(quad: np.ndarray, direction: np.ndarray, depth: float) -> np.ndarray:
    """8 vertices of the prism swept from a planar quad along ``direction * depth``."""
    quad = np.asarray(quad, dtype=np.float64)
    return np.r_[quad, quad + np.asarray(direction, dtype=np.float64) * depth]


#: wall ends closer than this are one corner (metres)
CORNER_TOL = 0.02


def _convex_ends(walls) -> dict[int, tuple[bool, bool]]:
    """Per wall id: (start, end) is an outer corner, where the slab must reach ``thickness``
    past the room's corner to meet its neighbour's slab (else a slit shows at the corner).
    At an inner corner the neighbour's slab already covers the end."""
    out = {}
    for w in walls:
        c = np.asarray(w.corners, np.float64)
        u = c[1] - c[0]
        u /= max(np.linalg.norm(u), 1e-12)
        ends = []
        for p, sign in ((c[0], -1.0), (c[1], 1.0)):
            convex = False
            for o in walls:
                if o is w:
                    continue
                oc = np.asarray(o.corners, np.float64)
                if min(np.linalg.norm(oc[0] - p), np.linalg.norm(oc[1] - p)) < CORNER_TOL:
                    # the neighbour's room side faces back along this wall: an outer corner
                    convex = float(np.dot(np.asarray(o.normal, np.float64), sign * u)) < -0.5
                    break
            ends.append(convex)
        out[w.id] = (ends[0], ends[1])
    return out


#: consecutive points of a curved wall's facet chain farther apart than this are a gap (metres)
ARC_CHAIN_TOL = 1e-4


def _arc_wall(k: int, a: dict, walls: dict, thickness: float):
    """One body for curved wall ``k`` (``stats["anyangle"]["curved_walls"]`` entry ``a``): the
    room side along its facets, the far side ``thickness`` away along the radii; None when its
    facets are not one chain of one height (then each facet shows as a wall of its own)."""
    facets = [walls[i] for i in a["faces"] if i in walls]
    if len(facets) < 2:
        return None
    c0 = np.array([np.asarray(f.corners, dtype=np.float64)[:2] for f in facets])  # (f, 2, 3) bottom edges
    zt = [float(np.asarray(f.corners)[2, 2]) for f in facets]
    if np.ptp(c0[:, :, 2]) > 1e-6 or np.ptp(zt) > 1e-6:
        return None
    centre = np.asarray(a["centre_xy_m"], dtype=np.float64)
    mids = c0.mean(axis=1)[:, :2] - centre
    ref = np.arctan2(np.sin(np.arctan2(mids[:, 1], mids[:, 0])).sum(), np.cos(np.arctan2(mids[:, 1], mids[:, 0])).sum())
    pts = c0.reshape(-1, 3)[:, :2]
    rel = (np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]) - ref + np.pi) % (2 * np.pi) - np.pi
    order = np.argsort(rel, kind="stable")
    ring = [pts[order[0]]]
    for i in order[1:]:
        if np.linalg.norm(pts[i] - ring[-1]) > ARC_CHAIN_TOL:
            ring.append(pts[i])
    ring = np.array(ring)
    seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    if len(ring) != len(facets) + 1 or seg.max() > 2 * max(np.linalg.norm(c[1] - c[0]) for c in c0):
        return None  # (not one chain: a gap between runs)
    n0 = np.asarray(facets[0].normal, dtype=np.float64)[:2]
    inside = float(n0 @ (centre - c0[0].mean(axis=0)[:2])) > 0  # (the normals point at the centre)
    radial = (ring - centre) / np.linalg.norm(ring - centre, axis=1)[:, None]
    outer = ring + (thickness if inside else -thickness) * radial
    zb, top = float(c0[0, 0, 2]), zt[0]
    m = len(ring)
    plan = np.vstack([ring, outer[::-1]])  # (one closed outline: the room side, then back along the far side)
    v = np.vstack([np.column_stack([plan, np.full(2 * m, zb)]), np.column_stack([plan, np.full(2 * m, top)])])
    p = 2 * m
    area = 0.5 * float(np.sum(plan[:, 0] * np.roll(plan[:, 1], -1) - np.roll(plan[:, 0], -1) * plan[:, 1]))
    bottom = list(range(p))[::-1] if area > 0 else list(range(p))  # (outward normals: down, up)
    faces = [bottom, [i + p for i in bottom[::-1]]]
    faces += [[i, (i + 1) % p, (i + 1) % p + p, i + p] if area > 0 else [i, i + p, (i + 1) % p + p, (i + 1) % p]
              for i in range(p)]
    return MeshSpec(f"Curved wall {k:02d}", "wall", v, faces,
                    props={"radius_m": float(a["radius_m"]), "centre_xy_m": [float(x) for x in centre],
                           "arc_length_m": float(np.sum(seg)), "height_m": top - zb, "thickness_m": thickness,
                           "facets": [int(f.id) for f in facets]})


def meshes_from_model(model, wall_thickness: float = 0.2) -> list[MeshSpec]:
    """Everything the panel shows for a reconstruction, in a stable order (a curved wall of the
    any-angle method, issue 19, as one body along its circle, ``Curved wall k``)."""
    out = [MeshSpec("pcrecon Interior", "interior", np.asarray(model.solid.vertices, dtype=np.float64),
                    [list(map(int, f)) for f in np.asarray(model.solid.faces)],
                    props={"volume_m3": float(model.solid.volume)})]
    convex = _convex_ends(model.wall_faces)
    by_id = {wf.id: wf for wf in model.wall_faces}
    on_arcs: set = set()
    for k, a in enumerate(((model.stats or {}).get("anyangle") or {}).get("curved_walls") or []):
        spec = _arc_wall(k, a, by_id, wall_thickness)
        if spec is not None:
            out.append(spec)
            on_arcs.update(spec.props["facets"])
    for wf in model.wall_faces:
        if wf.id in on_arcs:
            continue
        n = np.asarray(wf.normal, dtype=np.float64)
        c = np.asarray(wf.corners, dtype=np.float64).copy()
        u = (c[1] - c[0]) / max(np.linalg.norm(c[1] - c[0]), 1e-12)
        s0, s1 = convex[wf.id]
        c[[0, 3]] -= u * wall_thickness * s0
        c[[1, 2]] += u * wall_thickness * s1
        v = slab(c, -n, wall_thickness)  # walls grow outwards, the room keeps its size
        out.append(MeshSpec(f"Wall {wf.id:02d}", "wall", v, _BOX_FACES,
                            props={"width_m": wf.width, "height_m": wf.height, "thickness_m": wall_thickness,
                                   "pcrecon_normal": [float(x) for x in n]}))
    for i, lv in enumerate(sorted(model.levels, key=lambda l: (l.kind, l.elevation))):
        for j, poly in enumerate(lv.polygons):
            poly = np.asarray(poly, dtype=np.float64)
            name = f"{lv.kind.capitalize()} {lv.elevation:+.2f} m" + (f" .{j}" if j else "")
            out.append(MeshSpec(name, lv.kind, poly, [list(range(len(poly)))], props={"elevation_m": float(lv.elevation)}))
    walls = {wf.id: wf for wf in model.wall_faces}
    counters = {"door": 0, "window": 0}
    for op in model.openings:
        counters[op.kind] += 1
        wf = walls.get(op.wall_id)
        n = np.asarray(wf.normal if wf is not None else [0, 0, 0], dtype=np.float64)
        # 1 cm proud of both wall faces, so the opening shows through the solid display wall
        v = slab(np.asarray(op.corners, dtype=np.float64) + 0.01 * n, -n, wall_thickness + 0.02)
        out.append(MeshSpec(f"{op.kind.capitalize()} {counters[op.kind]:02d}", op.kind, v, _BOX_FACES,
                            props={"width_m": op.width, "height_m": op.height, "wall": int(op.wall_id)}))
    wire = np.asarray(model.wireframe, dtype=np.float64).reshape(-1, 2, 3)
    if len(wire):
        verts = wire.reshape(-1, 3)
        out.append(MeshSpec("pcrecon Wireframe", "wireframe", verts, [],
                            [(2 * i, 2 * i + 1) for i in range(len(wire))]))
    return out


def meshes_from_building(b) -> list[MeshSpec]:
    """A whole building (:class:`pcrecon.building.model.Building`) for the panel: per storey a
    collection ("00 Ground floor") holding one collection per room (its solid) and the storey's
    walls, doors, windows and slabs, with the exporters' joined wall bodies; stable order."""
    from pcrecon.export.building_layout import opening_span, prism, to_plan, wall_bodies
    from pcrecon.export.ifc import storey_name
    from pcrecon.geometry.polygons import counter_clockwise

    out = []
    bodies = wall_bodies(b.walls)
    walls = {w.id: w for w in b.walls}
    for st in b.storeys:
        top, tag = storey_name(st.index), f"{st.index:02d}"
        for r in b.rooms_of(st.index):
            if r.model is not None and len(np.asarray(r.model.solid.faces)):
                v, f = np.asarray(r.model.solid.vertices, np.float64), np.asarray(r.model.solid.faces).tolist()
            else:
                v, f = prism(counter_clockwise(r.footprint), r.floor, r.ceiling)
            out.append(MeshSpec(f"Room {r.name}", "interior", np.asarray(v, np.float64), [list(map(int, x)) for x in f],
                                props={"area_m2": r.area, "volume_m3": r.volume, "observed": r.observed},
                                collection=(top, f"Room {r.name}")))
        for w in (w for w in b.walls if w.storey == st.index):
            v, f = prism(to_plan(w, bodies[w.id].outline), w.bottom, w.top)
            out.append(MeshSpec(f"{tag} Wall {w.id:02d}", "wall", v, [list(x) for x in f],
                                props={"thickness_m": w.thickness, "thickness_source": w.thickness_source},
                                collection=(top, f"{tag} Walls")))
        for o in b.openings:
            w = walls.get(o.wall)
            if w is None or w.storey != st.index:
                continue
            u0, u1 = opening_span(w, o)
            h = 0.5 * w.thickness + 0.01  # 1 cm proud of both faces, as the single-room panel draws them
            v, f = prism(to_plan(w, [(u0, -h), (u1, -h), (u1, h), (u0, h)]), o.sill, o.sill + o.height)
            out.append(MeshSpec(f"{tag} {o.kind.capitalize()} {o.id:02d}", o.kind, v, [list(x) for x in f],
                                props={"width_m": o.width, "height_m": o.height, "wall": int(o.wall)},
                                collection=(top, f"{tag} {o.kind.capitalize()}s")))
        for sl in (x for x in b.slabs if x.storey == st.index):
            v, f = prism(counter_clockwise(sl.footprint), sl.bottom, sl.top)
            out.append(MeshSpec(f"{tag} {sl.kind.capitalize()} slab {sl.id:02d}", "floor", v, [list(x) for x in f],
                                props={"thickness_m": sl.thickness}, collection=(top, f"{tag} Slabs")))
    return out
