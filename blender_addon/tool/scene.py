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


def _point_material():
    mat = bpy.data.materials.get("pcrecon points")
    if mat is None:
        mat = bpy.data.materials.new("pcrecon points")
        mat.use_nodes = True
        nt = mat.node_tree
        attr = nt.nodes.new("ShaderNodeAttribute")
        attr.attribute_name = "Col"
        bsdf = nt.nodes.get("Principled BSDF")
        if bsdf is not None:
            nt.links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def _points_modifier(obj, radius: float) -> None:
    """Geometry Nodes 'Mesh to Points' so loose vertices render as dots in object mode."""
    tree = bpy.data.node_groups.get("pcrecon mesh to points")
    if tree is None:
        tree = bpy.data.node_groups.new("pcrecon mesh to points", "GeometryNodeTree")
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        gin = tree.nodes.new("NodeGroupInput")
        gout = tree.nodes.new("NodeGroupOutput")
        m2p = tree.nodes.new("GeometryNodeMeshToPoints")
        m2p.inputs["Radius"].default_value = radius
        setm = tree.nodes.new("GeometryNodeSetMaterial")
        setm.inputs["Material"].default_value = _point_material()
        tree.links.new(gin.outputs[0], m2p.inputs["Mesh"])
        tree.links.new(m2p.outputs["Points"], setm.inputs["Geometry"])
        tree.links.new(setm.outputs["Geometry"], gout.inputs[0])
    mod = obj.modifiers.new("pcrecon points", "NODES")
    mod.node_group = tree


def point_object(name: str, xyz: np.ndarray, rgba: np.ndarray, coll, radius: float = 0.01):
    """A mesh object of loose vertices with a point-domain colour attribute 'Col'."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(xyz))
    mesh.vertices.foreach_set("co", np.ascontiguousarray(xyz, dtype=np.float32).ravel())
    attr = mesh.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    attr.data.foreach_set("color", np.ascontiguousarray(rgba, dtype=np.float32).ravel())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    coll.objects.link(obj)
    _points_modifier(obj, radius)
    return obj


def set_point_colours(obj, rgba: np.ndarray) -> None:
    attr = obj.data.color_attributes.get("Col")
    attr.data.foreach_set("color", np.ascontiguousarray(rgba, dtype=np.float32).ravel())
    obj.data.update()


def mesh_object(spec, coll):
    """Create an object from a core.model.MeshSpec."""
    mesh = bpy.data.meshes.new(spec.name)
    mesh.from_pydata([tuple(map(float, v)) for v in np.asarray(spec.vertices)], list(spec.edges), list(spec.faces))
    mesh.validate()
    mesh.update()
    obj = bpy.data.objects.new(spec.name, mesh)
    obj["pcrecon_role"] = spec.role
    for k, v in spec.props.items():
        obj[k] = v
    if spec.role in ("interior", "door", "window"):
        obj.display_type = "WIRE" if spec.role == "interior" else "SOLID"
    coll.objects.link(obj)
    return obj


def clear_collection(coll) -> None:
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
