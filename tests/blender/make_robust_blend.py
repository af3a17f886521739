"""Build a small .blend of what real files from other projects hold and broke rtcore on:
``python make_robust_blend.py KIND OUT.blend`` (in its own process, as make_blend.py).

``framing``  no camera: a cube at the origin and, 10 units away, an Empty instancing a
             collection that is not in the scene (only its instance renders).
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


BUILDERS = {"framing": framing}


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
