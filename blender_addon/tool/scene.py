"""Blender object creation for pcrecon results.  The only module that builds bpy data."""

from __future__ import annotations

import bpy
import numpy as np

COLLECTION = "pcrecon"


def collection(name: str = COLLECTION, parent=None):
    """Get or create a collection linked under ``parent`` (default: the scene root)."""
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
    parent = parent or bpy.context.scene.collection
    if coll.name not in parent.children:
        parent.children.link(coll)
    return coll


#: RGBA per element class: what Solid mode (object, material or attribute colour) shows
CLASS_COLOURS = {
    "wall": (0.82, 0.80, 0.74, 1.0), "floor": (0.55, 0.42, 0.30, 1.0), "ceiling": (0.90, 0.90, 0.95, 1.0),
    "door": (0.15, 0.65, 0.25, 1.0), "window": (0.20, 0.55, 0.95, 1.0), "interior": (1.0, 0.85, 0.2, 1.0),
    "wireframe": (0.1, 0.1, 0.1, 1.0), "edges": (0.95, 0.45, 0.05, 1.0), "tube": (0.85, 0.15, 0.15, 1.0),
    "toeboard": (0.9, 0.6, 0.1, 1.0), "facade": (0.6, 0.3, 0.8, 1.0), "design": (0.6, 0.6, 0.6, 1.0),
}
#: collection (under "pcrecon model") of each element class, in panel order
CLASS_COLLECTIONS = {"wall": "Walls", "door": "Doors", "window": "Windows", "floor": "Floors",
                     "ceiling": "Ceilings", "interior": "Space", "wireframe": "Wireframe"}


def class_material(role: str):
    """One material per class; its viewport colour is what the default Solid mode shows."""
    name = f"pcrecon {role}"
    mat = bpy.data.materials.get(name)
    if mat is None:
        mat = bpy.data.materials.new(name)
        mat.diffuse_color = CLASS_COLOURS.get(role, (0.7, 0.7, 0.7, 1.0))
    return mat


def point_object(name: str, xyz: np.ndarray, rgba: np.ndarray, coll, radius: float | None = None):
    """A scan as a mesh of small tetrahedra (one per point) with a point colour attribute 'Col'.

    Tetrahedra, not loose vertices or a geometry-nodes point cloud: Workbench (Solid mode and
    its renders) shows a mesh's colour attribute, not a point cloud's.
    """
    from ..core.scan import tetrahedra

    verts, faces, cols, r = tetrahedra(xyz, rgba, radius)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", verts.ravel())
    mesh.loops.add(faces.size)
    mesh.loops.foreach_set("vertex_index", faces.ravel())
    mesh.polygons.add(len(faces))
    mesh.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
    attr = mesh.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    attr.data.foreach_set("color", cols.ravel())
    mesh.color_attributes.active_color = attr
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj["pcrecon_points_shown"] = len(xyz)
    obj["pcrecon_point_radius_m"] = float(r)
    coll.objects.link(obj)
    return obj


def set_point_colours(obj, rgba: np.ndarray) -> None:
    attr = obj.data.color_attributes.get("Col")
    attr.data.foreach_set("color", np.repeat(np.ascontiguousarray(rgba, dtype=np.float32), 4, axis=0).ravel())
    obj.data.update()


def show_attribute_colours(context=None) -> None:
    """Solid mode of every 3D view (and Workbench renders) shows colour attributes: scan colours,
    deviation heat map and the class colours (which the element meshes also carry)."""
    context = context or bpy.context
    context.scene.display.shading.color_type = "VERTEX"
    for screen in (bpy.data.screens if context.window_manager else []):
        for area in screen.areas:
            if area.type == "VIEW_3D":
                for space in area.spaces:
                    if space.type == "VIEW_3D":
                        space.shading.color_type = "VERTEX"


def mesh_object(spec, coll):
    """Create an object from a core.model.MeshSpec."""
    mesh = bpy.data.meshes.new(spec.name)
    mesh.from_pydata([tuple(map(float, v)) for v in np.asarray(spec.vertices)], list(spec.edges), list(spec.faces))
    mesh.validate()
    mesh.update()
    colour = CLASS_COLOURS.get(spec.role, (0.7, 0.7, 0.7, 1.0))
    if len(mesh.vertices):
        attr = mesh.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
        attr.data.foreach_set("color", np.tile(np.asarray(colour, np.float32), len(mesh.vertices)))
        mesh.color_attributes.active_color = attr
    if len(mesh.polygons):
        mesh.materials.append(class_material(spec.role))
    obj = bpy.data.objects.new(spec.name, mesh)
    obj["pcrecon_role"] = spec.role
    obj.color = colour
    for k, v in spec.props.items():
        obj[k] = v
    if spec.role == "interior":  # the room's volume (IfcSpace): an outline, not a box over the room
        obj.display_type = "WIRE"
        obj.hide_render = True
    coll.objects.link(obj)
    return obj


def built_vertices(obj) -> np.ndarray:
    v = np.empty(len(obj.data.vertices) * 3, np.float64)
    obj.data.vertices.foreach_get("co", v)
    return v.reshape(-1, 3)


def clear_collection(coll) -> None:
    """Remove a collection's objects, its child collections and their objects."""
    for child in list(coll.children):
        clear_collection(child)
        bpy.data.collections.remove(child)
    for obj in list(coll.objects):
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if data is not None and getattr(data, "users", 1) == 0:
            if isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)


def remember_offset(obj, offset) -> None:
    obj["pcrecon_offset"] = [float(v) for v in offset]


def select_and_frame(obj) -> None:
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    if bpy.context.screen is not None:  # no viewport in background mode
        for area in bpy.context.screen.areas:
            if area.type == "VIEW_3D":
                with bpy.context.temp_override(area=area, region=area.regions[-1]):
                    bpy.ops.view3d.view_selected()
                break


def show_model(model, wall_thickness: float, text_name: str, collection_name: str):
    """Keep ``model`` in the .blend (Text ``text_name``) and show it in class collections under
    ``collection_name``: objects keyed for export, openings parented to their wall, ceiling hidden."""
    from ..core import model as core_model
    from ..core import model_store

    text = bpy.data.texts.get(text_name) or bpy.data.texts.new(text_name)
    text.from_string(model_store.to_json(model))
    root = collection(collection_name, collection())
    clear_collection(root)
    keys = model_store.keys(model)
    objs = {}
    for spec in core_model.meshes_from_model(model, wall_thickness):
        obj = mesh_object(spec, collection(f"pcrecon {CLASS_COLLECTIONS.get(spec.role, spec.role)}", root))
        obj["pcrecon_key"] = keys.get(spec.name, "")
        obj["pcrecon_built"] = model_store.mesh_digest(built_vertices(obj))
        obj["pcrecon_wall_thickness_m"] = float(wall_thickness)
        objs[obj["pcrecon_key"]] = obj
        if spec.role == "ceiling":  # the room reads from above with its ceiling hidden
            obj.hide_viewport = obj.hide_render = True
    for i, op in enumerate(model.openings):  # openings move with their wall
        child, parent = objs.get(f"opening:{i}"), objs.get(f"wall:{op.wall_id}")
        if child is not None and parent is not None:
            child.parent = parent
    return root


def show_building(b, text_name: str, collection_name: str):
    """Keep a whole building in the .blend (Text ``text_name``) and show it under
    ``collection_name``: a collection per storey, in it one per room and the storey's walls,
    doors, windows and slabs (see :func:`core.model.meshes_from_building`)."""
    from ..core import model as core_model
    from ..core import model_store

    text = bpy.data.texts.get(text_name) or bpy.data.texts.new(text_name)
    text.from_string(model_store.building_to_json(b))
    root = collection(collection_name, collection())
    clear_collection(root)
    for spec in core_model.meshes_from_building(b):
        parent = root
        for part in spec.collection:
            parent = collection(part, parent)
        obj = mesh_object(spec, parent)
        obj["pcrecon_built"] = model_store.mesh_digest(built_vertices(obj))
    return root


def scene_model(text_name: str, collection_name: str):
    """(the model as the collection shows it now, notes on the edits export does not carry),
    or (None, [reason])."""
    from ..core import model_store

    text = bpy.data.texts.get(text_name)
    root = bpy.data.collections.get(collection_name)
    if text is None or root is None:
        return None, ["no model in this file: run Build Model first"]
    if model_store.is_building(text.as_string()):  # a building exports as built (no scene edits carried)
        b = model_store.building_from_json(text.as_string())
        moved = [o.name for o in sorted(root.all_objects, key=lambda o: o.name) if "pcrecon_built" in o
                 and (model_store.mesh_digest(built_vertices(o)) != o["pcrecon_built"]
                      or not np.allclose(np.array(o.matrix_world), np.eye(4)))]
        return b, [f"{n}: edits of a building's objects are not exported yet (exported as built)" for n in moved]
    model = model_store.from_json(text.as_string())
    objs = [model_store.SceneObject(o.name, str(o.get("pcrecon_key", "")),
                                    np.array(o.matrix_world, dtype=np.float64),
                                    o.type == "MESH" and "pcrecon_built" in o
                                    and model_store.mesh_digest(built_vertices(o)) != o["pcrecon_built"])
            for o in sorted(root.all_objects, key=lambda o: o.name)]
    return model_store.model_from_scene(model, objs)
