"""Build a small .blend of what real files from other projects hold and broke rtcore on:
``python make_robust_blend.py KIND OUT.blend`` (in its own process, as make_blend.py).

``framing``  no camera: a cube at the origin and, 10 units away, an Empty instancing a
             collection that is not in the scene (only its instance renders).
``vertex_colour_alpha``  a camera looking down at a floor (index 1) and an 8 x 8 grid card
             (index 2) whose Principled Alpha is a Color Attribute node's *Color* (a grey wave
             across the card, 0 to 1): read as its luminance, cut where it reaches the threshold.
"""

import os
import sys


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


def vertex_colour_alpha(scene) -> None:
    """A card whose opacity is a colour attribute's Color, over a floor, seen from above."""
    import bpy
    import numpy as np

    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location = (0, 0, 6)
    scene.collection.objects.link(camera)
    scene.camera = camera
    bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 0, -1))
    bpy.context.active_object.name, bpy.context.active_object.pass_index = "Floor", 1
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=8, y_subdivisions=8, size=4)
    card = bpy.context.active_object
    card.name, card.pass_index = "Card", 2
    attribute = card.data.color_attributes.new("Wave", "FLOAT_COLOR", "POINT")
    x = np.array([v.co.x for v in card.data.vertices])
    grey = np.clip(0.5 + 0.5 * np.sin(2.0 * x), 0.0, 1.0)
    attribute.data.foreach_set("color", np.stack([grey, grey, grey, np.ones_like(grey)], 1).astype(np.float32).ravel())
    material = bpy.data.materials.new("Waved")
    material.use_nodes = True
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeVertexColor")
    node.layer_name = "Wave"
    tree.links.new(node.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Alpha"])
    card.data.materials.append(material)


BUILDERS = {"framing": framing, "vertex_colour_alpha": vertex_colour_alpha}


def build(kind: str, out: str) -> None:
    import bpy

    scene = empty_scene()
    BUILDERS[kind](scene)
    bpy.ops.wm.save_as_mainfile(filepath=out)


if __name__ == "__main__":
    try:
        build(sys.argv[1], sys.argv[2])
        status = 0
    except Exception as exc:  # the build of a test scene: report it, exit non-zero
        print(f"make_robust_blend: {type(exc).__name__}: {exc}", file=sys.stderr)
        status = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
