"""Build a small .blend for the headless batch tests: ``python make_blend.py KIND OUT.blend``.

Run in its own process (bpy state stays out of pytest's, and the process ends
with ``os._exit``, so that a file that hangs bpy at exit cannot hang the build).
Every scene is a camera looking at a cube (pass index 1) and a sphere (2), 64x48:

``good``     just that.
``driver``   the cube's X location driven by a Python expression
             (``bpy.context.scene.frame_current * 0.0``: needs Python, unlike ``0.0``).
``fluid``    a Mantaflow fluid domain around the sphere (a smoke flow inside it), baked
             to nothing: Blender's Mantaflow code is loaded and freed with the file.
``nocamera`` the objects, no scene camera.
``custom_camera`` the scene camera is a custom (OSL) one (rtcore renders perspective, orthographic
and panoramic ones); Blender 4.2 has none, and makes the plain scene.
"""

import math
import os


def build(kind: str, out: str) -> None:
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
    scene.frame_start, scene.frame_end = 1, 3
    bpy.ops.mesh.primitive_cube_add(location=(-1.2, 0, 0))
    cube = bpy.context.active_object
    cube.name, cube.pass_index = "Cube", 1
    bpy.ops.mesh.primitive_uv_sphere_add(location=(1.2, 0, 0), radius=0.8)
    sphere = bpy.context.active_object
    sphere.name, sphere.pass_index = "Sphere", 2
    if kind != "nocamera":
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        cam.location, cam.rotation_euler = (0, -8, 0), (math.radians(90), 0, 0)
        scene.collection.objects.link(cam)
        scene.camera = cam
    if kind == "custom_camera" and "CUSTOM" in {i.identifier for i in cam.data.bl_rna.properties["type"].enum_items}:
        cam.data.type = "CUSTOM"
    if kind == "driver":
        fcurve = cube.driver_add("location", 0)
        fcurve.driver.type = "SCRIPTED"
        fcurve.driver.expression = "bpy.context.scene.frame_current * 0.0 - 1.2"
    if kind == "fluid":
        bpy.ops.mesh.primitive_cube_add(location=(1.2, 0, 0), size=2.5)
        domain = bpy.context.active_object
        domain.name = "Domain"
        domain.hide_render = True
        mod = domain.modifiers.new("Fluid", "FLUID")
        mod.fluid_type = "DOMAIN"
        mod.domain_settings.domain_type = "GAS"
        mod.domain_settings.resolution_max = 8
        mod.domain_settings.cache_directory = os.path.join(os.path.dirname(os.path.abspath(out)), "fluid_cache")
        flow = sphere.modifiers.new("Fluid", "FLUID")
        flow.fluid_type = "FLOW"
        flow.flow_settings.flow_type = "SMOKE"
    bpy.ops.wm.save_as_mainfile(filepath=out)


if __name__ == "__main__":
    from builder_main import run

    run(build, "make_blend")
