"""The built model kept in the .blend, and the model as the scene shows it now (no bpy).

Build stores the :class:`pcrecon.model.BuildingModel` as JSON (a Text datablock, saved with the
file) and tags every object it creates with a key (``wall:3``, ``opening:1``, ``level:2:0``,
``solid``, ``wireframe``).  Export reads the objects of the ``pcrecon model`` collection back:

- an object moved, rotated or scaled exports where it is now (its matrix applied to its
  element's corners, normal, outline); openings are parented to their wall and follow it;
- a deleted object is left out (a deleted wall takes its openings with it);
- what is *not* carried is listed, never silently dropped: mesh edits (vertices changed in Edit
  Mode: the element keeps its built shape), objects added to the collection without a key, and
  an opening left behind by its deleted wall.

``projections`` (the plan.png images) are not stored: the exporters do not read them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

#: grid of the mesh fingerprint: vertices moved more than this inside their object are an edit (metres)
EDIT_TOL = 1e-5


def _arr(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def _plain(v):
    """JSON-safe copy of parameters/stats (numpy scalars and arrays as numbers and lists)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


def to_json(model) -> str:
    d = {
        "solid": {"vertices": _arr(model.solid.vertices), "faces": np.asarray(model.solid.faces).tolist()},
        "cuboids": [{"lo": _arr(c.lo), "hi": _arr(c.hi)} for c in model.cuboids],
        "rotation": float(model.rotation), "pivot": _arr(model.pivot), "corners": _arr(model.corners),
        "wall_faces": [{"id": int(w.id), "corners": _arr(w.corners), "normal": _arr(w.normal)}
                       for w in model.wall_faces],
        "openings": [{"kind": o.kind, "wall_id": int(o.wall_id), "corners": _arr(o.corners)} for o in model.openings],
        "levels": [{"kind": lv.kind, "elevation": float(lv.elevation), "polygons": [_arr(p) for p in lv.polygons]}
                   for lv in model.levels],
        "wireframe": _arr(np.asarray(model.wireframe).reshape(-1, 2, 3)),
        "wireframe_kinds": [str(k) for k in np.asarray(model.wireframe_kinds).reshape(-1)],
        "offset": _arr(model.offset), "crs": model.crs,
        "parameters": _plain(dict(model.parameters or {})), "stats": _plain(dict(model.stats or {})),
    }
    return json.dumps(d, sort_keys=True)


def from_json(text: str, **replace):
    """The BuildingModel of :func:`to_json` (``replace``: fields to set instead)."""
    from pcrecon.model import BuildingModel, Cuboid, Level, Mesh, Opening, WallFace

    d = json.loads(text)
    a = np.asarray
    fields = dict(
        solid=Mesh(a(d["solid"]["vertices"], float).reshape(-1, 3), a(d["solid"]["faces"], np.int64).reshape(-1, 3)),
        cuboids=tuple(Cuboid(a(c["lo"], float), a(c["hi"], float)) for c in d["cuboids"]),
        rotation=float(d["rotation"]), pivot=a(d["pivot"], float), corners=a(d["corners"], float).reshape(-1, 3),
        wall_faces=tuple(WallFace(w["id"], a(w["corners"], float), a(w["normal"], float)) for w in d["wall_faces"]),
        openings=tuple(Opening(o["kind"], o["wall_id"], a(o["corners"], float)) for o in d["openings"]),
        levels=tuple(Level(lv["kind"], lv["elevation"], tuple(a(p, float) for p in lv["polygons"]))
                     for lv in d["levels"]),
        wireframe=a(d["wireframe"], float).reshape(-1, 2, 3), wireframe_kinds=a(d["wireframe_kinds"], dtype=object),
        offset=a(d["offset"], float), crs=d["crs"], parameters=d["parameters"], stats=d["stats"])
    fields.update(replace)
    return BuildingModel(**fields)


#: the "kind" of a stored whole building (a stored room has none)
BUILDING_KIND = "pcrecon building"


def building_to_json(b) -> str:
    """A :class:`pcrecon.building.model.Building` as JSON (each room's model as :func:`to_json`)."""
    d = {"kind": BUILDING_KIND,
         "storeys": [{"index": s.index, "name": s.name, "elevation": s.elevation, "height": s.height,
                      "rooms": list(s.rooms)} for s in b.storeys],
         "rooms": [{"id": r.id, "name": r.name, "storey": r.storey, "footprint": _arr(r.footprint), "floor": r.floor,
                    "ceiling": r.ceiling, "model": None if r.model is None else to_json(r.model),
                    "stations": _arr(np.asarray(r.stations).reshape(-1, 3)), "observed": r.observed} for r in b.rooms],
         "walls": [{"id": w.id, "storey": w.storey, "axis": _arr(w.axis), "thickness": w.thickness, "bottom": w.bottom,
                    "top": w.top, "rooms": list(w.rooms), "thickness_source": w.thickness_source,
                    "faces": [list(x) for x in w.faces]} for w in b.walls],
         "openings": [{"id": o.id, "kind": o.kind, "wall": o.wall, "rooms": list(o.rooms), "centre": _arr(o.centre),
                       "width": o.width, "height": o.height, "sill": o.sill, "depth": o.depth} for o in b.openings],
         "slabs": [{"id": s.id, "storey": s.storey, "kind": s.kind, "footprint": _arr(s.footprint), "bottom": s.bottom,
                    "top": s.top, "thickness_from_scan": bool(s.thickness_from_scan)} for s in b.slabs],
         "adjacency": [list(a) for a in b.adjacency], "offset": _arr(b.offset), "crs": b.crs,
         "parameters": _plain(dict(b.parameters or {})), "stats": _plain(dict(b.stats or {})), "notes": list(b.notes)}
    return json.dumps(_plain(d), sort_keys=True)


def building_from_json(text: str):
    """The Building of :func:`building_to_json`."""
    from pcrecon.building.model import Building, BuildingOpening, Room, Slab, Storey, Wall

    d = json.loads(text)
    a = np.asarray
    return Building(
        tuple(Storey(s["index"], s["name"], s["elevation"], s["height"], tuple(s["rooms"])) for s in d["storeys"]),
        tuple(Room(r["id"], r["name"], r["storey"], a(r["footprint"], float), r["floor"], r["ceiling"],
                   None if r["model"] is None else from_json(r["model"]), a(r["stations"], float).reshape(-1, 3),
                   r["observed"]) for r in d["rooms"]),
        tuple(Wall(w["id"], w["storey"], a(w["axis"], float), w["thickness"], w["bottom"], w["top"], tuple(w["rooms"]),
                   w["thickness_source"], tuple(tuple(x) for x in w["faces"])) for w in d["walls"]),
        tuple(BuildingOpening(o["id"], o["kind"], o["wall"], tuple(o["rooms"]), a(o["centre"], float), o["width"],
                              o["height"], o["sill"], o["depth"]) for o in d["openings"]),
        tuple(Slab(s["id"], s["storey"], s["kind"], a(s["footprint"], float), s["bottom"], s["top"],
                   s["thickness_from_scan"]) for s in d["slabs"]),
        tuple(tuple(x) for x in d["adjacency"]), a(d["offset"], float), d["crs"], d["parameters"], d["stats"],
        tuple(d["notes"]))


def is_building(text: str) -> bool:
    return json.loads(text).get("kind") == BUILDING_KIND


def keys(model) -> dict[str, str]:
    """Object name -> key, in the order core.model.meshes_from_model names them."""
    out = {"pcrecon Interior": "solid"}
    for w in model.wall_faces:
        out[f"Wall {w.id:02d}"] = f"wall:{w.id}"
    for i, lv in sorted(enumerate(model.levels), key=lambda t: (t[1].kind, t[1].elevation)):
        for j in range(len(lv.polygons)):
            out[f"{lv.kind.capitalize()} {lv.elevation:+.2f} m" + (f" .{j}" if j else "")] = f"level:{i}:{j}"
    counters = {"door": 0, "window": 0}
    for i, op in enumerate(model.openings):
        counters[op.kind] += 1
        out[f"{op.kind.capitalize()} {counters[op.kind]:02d}"] = f"opening:{i}"
    out["pcrecon Wireframe"] = "wireframe"
    return out


@dataclass(frozen=True)
class SceneObject:
    """What export needs of one object of the model collection.

    name : str; key : str ("" when the object was not made by Build)
    matrix : (4, 4) float64, object to scene (world) transform
    edited : bool, its mesh differs from the one Build made (see :func:`mesh_digest`)
    """

    name: str
    key: str
    matrix: np.ndarray
    edited: bool = False


def mesh_digest(vertices: np.ndarray) -> str:
    """Fingerprint of a mesh's vertices (0.01 mm grid), recorded at build and compared at export."""
    import hashlib

    v = np.round(np.asarray(vertices, np.float64).reshape(-1, 3) / EDIT_TOL).astype(np.int64)
    return hashlib.sha1(v.tobytes()).hexdigest()[:16]


def _apply(m: np.ndarray, pts) -> np.ndarray:
    p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    return p @ m[:3, :3].T + m[:3, 3]


def _rotate_normal(m: np.ndarray, n) -> np.ndarray:
    v = np.linalg.inv(m[:3, :3]).T @ np.asarray(n, dtype=np.float64)
    return v / max(np.linalg.norm(v), 1e-12)


def model_from_scene(model, objects: list[SceneObject]):
    """(the model as the scene shows it, notes listing each edit that is not carried)."""
    notes = []
    by_key = {}
    for o in objects:
        if not o.key:
            notes.append(f"{o.name}: not made by Build, not exported")
            continue
        by_key[o.key] = o
        if o.edited:
            notes.append(f"{o.name}: mesh edits are not exported (moves, rotations, scaling and deletion are)")
    walls = []
    for w in model.wall_faces:
        o = by_key.get(f"wall:{w.id}")
        if o is not None:
            walls.append(type(w)(w.id, _apply(o.matrix, w.corners), _rotate_normal(o.matrix, w.normal)))
    wall_ids = {w.id for w in walls}
    openings = []
    for i, op in enumerate(model.openings):
        o = by_key.get(f"opening:{i}")
        if o is None:
            continue
        if op.wall_id not in wall_ids:
            notes.append(f"{o.name}: its wall (Wall {op.wall_id:02d}) was deleted, not exported")
            continue
        openings.append(type(op)(op.kind, op.wall_id, _apply(o.matrix, op.corners)))
    levels = []
    for i, lv in enumerate(model.levels):
        polys = [_apply(by_key[f"level:{i}:{j}"].matrix, p) for j, p in enumerate(lv.polygons)
                 if f"level:{i}:{j}" in by_key]
        if polys:
            z = float(np.mean([p[:, 2].mean() for p in polys]))
            levels.append(type(lv)(lv.kind, z, tuple(polys)))
    solid = model.solid
    if "solid" in by_key:
        solid = type(solid)(_apply(by_key["solid"].matrix, solid.vertices), solid.faces)
    else:
        notes.append("pcrecon Interior was deleted: the room's space (IfcSpace) and the OBJ keep the built interior")
    wire = np.asarray(model.wireframe, dtype=np.float64).reshape(-1, 2, 3)
    if "wireframe" in by_key:
        wire = _apply(by_key["wireframe"].matrix, wire).reshape(-1, 2, 3)
    from dataclasses import replace

    moved = [o.name for o in objects if o.key and not np.allclose(o.matrix, np.eye(4), atol=1e-9)]
    if moved and "wireframe" in by_key and np.allclose(by_key["wireframe"].matrix, np.eye(4)):
        notes.append("the DXF wireframe is the built one (moved objects do not redraw it)")
    return replace(model, solid=solid, wall_faces=tuple(walls), openings=tuple(openings), levels=tuple(levels),
                   wireframe=wire), notes
