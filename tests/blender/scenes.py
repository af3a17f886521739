"""Small scenes built through bpy for the add-on tests (64x48, fast to render)."""

import math

import bpy


def add_camera(scene, location=(0.0, -9.0, 3.0), rotation=(math.radians(75), 0.0, 0.0), **data):
    cam = bpy.data.cameras.new("Camera")
    for key, value in data.items():
        setattr(cam, key, value)
    obj = bpy.data.objects.new("Camera", cam)
    obj.location = location
    obj.rotation_euler = rotation
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def exr_output(scene, path):
    """Make F12 write a 32-bit multilayer EXR at ``path`` (bpy 5 sets the media type first)."""
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    scene.render.filepath = str(path)


def add_primitive(op, name, pass_index, location, **kwargs):
    getattr(bpy.ops.mesh, op)(location=location, **kwargs)
    obj = bpy.context.active_object
    obj.name = name
    obj.pass_index = pass_index
    return obj


def principled(name, color=(0.8, 0.2, 0.1), **inputs):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    for key, value in inputs.items():
        bsdf.inputs[key].default_value = value
    return mat


def basic_scene(scene):
    """Camera, a UV sphere (1), a cube (2), a plane (3), a material and a light."""
    add_camera(scene)
    sphere = add_primitive("primitive_uv_sphere_add", "Ball", 1, (-1.5, 0.0, 1.0), radius=1.0)
    cube = add_primitive("primitive_cube_add", "Crate", 2, (1.6, 0.5, 0.75), size=1.5)
    plane = add_primitive("primitive_plane_add", "Floor", 3, (0.0, 0.0, 0.0), size=10.0)
    sphere.data.materials.append(principled("Red", Metallic=0.25, Roughness=0.3))
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    light.location = (3.0, -3.0, 5.0)
    scene.collection.objects.link(light)
    return sphere, cube, plane


def data_fingerprint():
    """A hash of the user's data: every ID's name, every mesh's vertices and
    triangles, every object's matrix, modifiers and settings (what a render must not change)."""
    import hashlib

    import numpy as np

    h = hashlib.sha256()
    for attr in ("objects", "meshes", "materials", "lights", "cameras", "worlds", "collections", "images", "scenes"):
        names = sorted(getattr(bpy.data, attr).keys())
        if attr == "images":  # Blender's own result image, made by any render
            names = [n for n in names if n != "Render Result"]
        h.update(repr(names).encode())
    for mesh in bpy.data.meshes:
        co = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        h.update(co.tobytes())
        h.update(repr([tuple(p.vertices) for p in mesh.polygons]).encode())
    for obj in bpy.data.objects:
        h.update(repr([tuple(r) for r in obj.matrix_world]).encode())
        h.update(repr([(m.name, m.type, m.show_render) for m in obj.modifiers]).encode())
        h.update(repr((obj.hide_render, obj.pass_index, obj.rtcore.primitive, tuple(obj.rtcore.quadric))).encode())
    return h.hexdigest()


def card_against_cycles(scene, addon, material):
    """A 3-unit card (pass index 1) wearing ``material`` over a backdrop (2), 96×72, seen from the
    camera the cut-out tests share: ``(report, rt_scene, got, want)``, the export report and scene
    and rtcore's and Cycles' index passes (H, W) at Cycles' sample position."""
    import importlib

    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    render_export = importlib.import_module(f"{addon.__name__}.render_export")
    rtcore = addon.core.rtcore
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    camera = add_camera(scene, location=(0.3, -1.0, 4.0), rotation=(0.25, 0.0, 0.0))
    card = add_primitive("primitive_plane_add", "Card", 1, (0, 0, 0), size=3.0)
    card.rotation_euler = (0.0, 0.0, 0.3)
    card.data.materials.append(material)
    add_primitive("primitive_plane_add", "Back", 2, (0, 0, -1), size=8.0)
    rt_scene, rt_camera, report = render_export.export_as_render()
    rt_camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    got = rtcore.render(rt_scene, rt_camera, passes=("index",))["index"]
    return report, rt_scene, got, cycles.render_cycles(camera).index
