"""Build a .blend with volumes for compare's tests: ``python make_volume_blend.py KIND DENSITY OUT.blend``.

Run in its own process (as make_compare_blend.py). A camera looks down at a floor plane (pass
index 1, 96x72 px) with a surface+volume cube ``Jelly`` (3: a Principled BSDF on its Surface, a
Principled Volume on its Volume) and, by ``KIND``:

``scatter``     a 2 m cube ``Smoke`` (2) whose material is a Principled Volume of ``DENSITY`` and
                no Surface, over the floor.
``absorb``      the same cube with a Volume Absorption of ``DENSITY`` (no scattering).
``slots``       a 2 m cube ``Crate`` (2) whose top and bottom faces are a volume-only material,
                its four sides a diffuse surface (a mesh of two materials).
``world``       the world's Volume is a Volume Scatter of ``DENSITY``; a plain cube ``Smoke`` (2).
``grid``        the cube made a volume grid by geometry nodes (Mesh to Volume of ``DENSITY``, Set
                Material: a Principled Volume of density 1): a Volume in the depsgraph, as an
                OpenVDB object is.
"""

import math
import sys


def volume_material(name, node_type, density, surface=False):
    import bpy

    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    for node in [n for n in tree.nodes if n.type != "OUTPUT_MATERIAL"]:
        tree.nodes.remove(node)
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    volume = tree.nodes.new(node_type)
    volume.inputs["Density"].default_value = density
    tree.links.new(volume.outputs[0], out.inputs["Volume"])
    if surface:
        tree.links.new(tree.nodes.new("ShaderNodeBsdfPrincipled").outputs[0], out.inputs["Surface"])
    return mat


def add(op, name, index, **kwargs):
    import bpy

    getattr(bpy.ops.mesh, op)(**kwargs)
    obj = bpy.context.active_object
    obj.name, obj.pass_index = name, index
    return obj


def world_volume(scene, density):
    import bpy

    world = bpy.data.worlds.new("Fog")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    out = next(n for n in world.node_tree.nodes if n.type == "OUTPUT_WORLD")
    volume = world.node_tree.nodes.new("ShaderNodeVolumeScatter")
    volume.inputs["Density"].default_value = density
    world.node_tree.links.new(volume.outputs[0], out.inputs["Volume"])
    scene.world = world


def mesh_to_volume(obj, density):
    """A geometry-nodes modifier turning ``obj``'s mesh into a volume grid with a volume material."""
    import bpy

    group = bpy.data.node_groups.new("ToVolume", "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = group.nodes, group.links
    given, result = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    grid = nodes.new("GeometryNodeMeshToVolume")
    grid.inputs["Density"].default_value = density
    material = nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = volume_material("Cloud", "ShaderNodeVolumePrincipled", 1.0)
    links.new(given.outputs[0], grid.inputs["Mesh"])
    links.new(grid.outputs[0], material.inputs["Geometry"])
    links.new(material.outputs[0], result.inputs[0])
    obj.modifiers.new("ToVolume", "NODES").node_group = group


def build(kind: str, density: float, out: str) -> None:
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 72, 100
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0, -7, 8), (math.radians(38), 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    add("primitive_plane_add", "Floor", 1, size=12, location=(0, 0, 0))
    jelly = add("primitive_cube_add", "Jelly", 3, size=1.2, location=(2.4, 1.0, 0.6))
    jelly.data.materials.append(volume_material("Jelly", "ShaderNodeVolumePrincipled", 1.0, surface=True))
    smoke = add("primitive_cube_add", "Crate" if kind == "slots" else "Smoke", 2, size=2.0, location=(-0.6, 0.0, 1.6))
    if kind == "scatter":
        smoke.data.materials.append(volume_material("Smoke", "ShaderNodeVolumePrincipled", density))
    elif kind == "absorb":
        smoke.data.materials.append(volume_material("Ink", "ShaderNodeVolumeAbsorption", density))
    elif kind == "slots":
        wood = bpy.data.materials.new("Wood")
        smoke.data.materials.append(wood)
        smoke.data.materials.append(volume_material("Smoke", "ShaderNodeVolumePrincipled", density))
        for face in smoke.data.polygons:  # the top and bottom faces: the volume
            face.material_index = 1 if abs(face.normal.z) > 0.5 else 0
    elif kind == "world":
        world_volume(scene, density)
    elif kind == "grid":
        mesh_to_volume(smoke, density)
    else:
        raise SystemExit(f"unknown kind {kind!r}")
    bpy.ops.wm.save_as_mainfile(filepath=out)


if __name__ == "__main__":
    build(sys.argv[1], float(sys.argv[2]), sys.argv[3])
