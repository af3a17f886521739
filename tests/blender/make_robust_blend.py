"""Build a small .blend of what real files from other projects hold and broke rtcore on:
``python make_robust_blend.py KIND OUT.blend`` (in its own process, as make_blend.py).

``framing``  no camera: a cube at the origin and, 10 units away, an Empty instancing a
             collection that is not in the scene (only its instance renders).
``vertex_colour_alpha``  a camera looking down at a floor (index 1) and an 8 x 8 grid card
             (index 2) whose Principled Alpha is a Color Attribute node's *Color* (a grey wave
             across the card, 0 to 1): read as its luminance, cut where it reaches the threshold.
``nan_vertices``  the same camera and floor, and a 6 x 6 grid (index 2) three of whose vertices
             are NaN and one infinite (Blender stores the largest float: 3.4e38), a broken
             modifier's output: Cycles renders the other triangles.
``culling``  Simplify on, Distance Culling at 12 (Camera Culling off: with both, an object in view
             is never culled): a floor, and cubes 4, 8 and 22 units in front of the camera, the
             near and the far one flagged for culling, the middle one not: Cycles leaves out the
             far flagged cube, in view but too far.
"""



def empty_scene():
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 72, 100
    return scene


def framing(scene) -> None:
    """A cube, and a collection instance far from it; no camera."""
    import bpy

    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0))
    source = bpy.data.collections.new("Source")  # never linked to the scene
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0))
    far = bpy.context.active_object
    far.name = "FarCube"
    for c in list(far.users_collection):
        c.objects.unlink(far)
    source.objects.link(far)
    empty = bpy.data.objects.new("Instancer", None)
    empty.instance_type, empty.instance_collection = "COLLECTION", source
    empty.location = (10, 0, 0)
    scene.collection.objects.link(empty)


def top_view(scene) -> None:
    """A camera 6 units above the origin looking down, and a floor (index 1) at z = -1."""
    import bpy

    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location = (0, 0, 6)
    scene.collection.objects.link(camera)
    scene.camera = camera
    bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 0, -1))
    bpy.context.active_object.name, bpy.context.active_object.pass_index = "Floor", 1


def card(name: str, subdivisions: int):
    """A 4 x 4 grid of ``subdivisions`` vertices a side at the origin (index 2)."""
    import bpy

    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=4)
    obj = bpy.context.active_object
    obj.name, obj.pass_index = name, 2
    return obj


def vertex_colour_alpha(scene) -> None:
    """A card whose opacity is a colour attribute's Color, over a floor, seen from above."""
    import bpy
    import numpy as np

    top_view(scene)
    card_ = card("Card", 8)
    attribute = card_.data.color_attributes.new("Wave", "FLOAT_COLOR", "POINT")
    x = np.array([v.co.x for v in card_.data.vertices])
    grey = np.clip(0.5 + 0.5 * np.sin(2.0 * x), 0.0, 1.0)
    attribute.data.foreach_set("color", np.stack([grey, grey, grey, np.ones_like(grey)], 1).astype(np.float32).ravel())
    material = bpy.data.materials.new("Waved")
    material.use_nodes = True
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeVertexColor")
    node.layer_name = "Wave"
    tree.links.new(node.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Alpha"])
    card_.data.materials.append(material)


def nan_vertices(scene) -> None:
    """A grid with three NaN vertices and an infinite one, over a floor, seen from above."""
    top_view(scene)
    grid = card("Broken", 6)
    for k, value in ((7, float("nan")), (15, float("nan")), (27, float("nan")), (30, float("inf"))):
        grid.data.vertices[k].co.z = value


def culling(scene) -> None:
    """Cycles' Simplify > Culling: the far flagged cube is culled although it is in view."""
    import math

    import bpy

    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location, camera.rotation_euler = (0, -4, 2), (math.radians(84), 0, 0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.render.use_simplify = True
    scene.cycles.use_distance_cull, scene.cycles.distance_cull_margin = True, 12.0
    scene.cycles.use_camera_cull = False
    bpy.ops.mesh.primitive_plane_add(size=80, location=(0, 20, 0))
    bpy.context.active_object.name = "Floor"
    for name, y, flagged in (("Near", 0.0, True), ("Middle", 4.0, False), ("Far", 18.0, True)):
        bpy.ops.mesh.primitive_cube_add(size=1.5 if name != "Far" else 4.0, location=(0, y, 1.0))
        cube = bpy.context.active_object
        cube.name = name
        cube.cycles.use_camera_cull = cube.cycles.use_distance_cull = flagged


BUILDERS = {"framing": framing, "culling": culling, "vertex_colour_alpha": vertex_colour_alpha, "nan_vertices": nan_vertices}


def build(kind: str, out: str) -> None:
    import bpy

    scene = empty_scene()
    BUILDERS[kind](scene)
    bpy.ops.wm.save_as_mainfile(filepath=out)


if __name__ == "__main__":
    from builder_main import run

    run(build, "make_robust_blend")
