"""Image textures, colour attributes and shader graphs in DiffCol against Cycles' (issue 11, must-shows 1 and 5).

Planes seen from above by an orthographic camera, each with one node set-up:
an image texture through the UV map (UVs stretched past [0, 1]) for every
interpolation and extension, a packed image, a missing image (magenta), a
Color Attribute, and Mix/Add shaders with a texture factor. Where both see the
same object, 99% of the pixels within 0.01 of Cycles' DiffCol.
"""

import importlib
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_primitive  # noqa: E402
from .test_diffcol_cycles import cycles_diffcol, rtcore_diffcol  # noqa: E402


def make_image(folder: Path, name: str, packed=False, seed=0):
    rng = np.random.default_rng(seed)
    pixels = np.concatenate((rng.random((6, 8, 3)), np.ones((6, 8, 1))), axis=2).astype(np.float32)
    image = bpy.data.images.new(name, 8, 6, alpha=True)
    image.pixels.foreach_set(pixels.ravel())
    image.filepath_raw = str(folder / f"{name}.png")
    image.file_format = "PNG"
    image.save()
    image.source = "FILE"
    image.reload()
    if packed:
        image.pack()
    return image


def new_material(name):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    for node in list(tree.nodes):
        if node.type != "OUTPUT_MATERIAL":
            tree.nodes.remove(node)
    return mat, tree, next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")


def image_node(tree, image, interpolation="Linear", extension="REPEAT"):
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image, node.interpolation, node.extension = image, interpolation, extension
    return node


def principled_node(tree, **inputs):
    node = tree.nodes.new("ShaderNodeBsdfPrincipled")
    node.inputs["Specular IOR Level"].default_value = 0.0
    for key, value in inputs.items():
        node.inputs[key].default_value = value
    return node


def textured(image, interpolation, extension):
    mat, tree, out = new_material(f"tex_{interpolation}_{extension}_{image.name}")
    bsdf = principled_node(tree)
    tree.links.new(image_node(tree, image, interpolation, extension).outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat


def vertex_coloured():
    mat, tree, out = new_material("vertex_colours")
    attr = tree.nodes.new("ShaderNodeVertexColor")
    attr.layer_name = "Col"
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    tree.links.new(attr.outputs["Color"], diffuse.inputs["Color"])
    tree.links.new(diffuse.outputs[0], out.inputs["Surface"])
    return mat


def mixed(image, add=False):
    mat, tree, out = new_material("add" if add else "mix")
    a = tree.nodes.new("ShaderNodeBsdfDiffuse")
    a.inputs["Color"].default_value = (0.9, 0.2, 0.1, 1.0)
    b = principled_node(tree, **{"Base Color": (0.1, 0.5, 0.9, 1.0), "Metallic": 0.4})
    node = tree.nodes.new("ShaderNodeAddShader" if add else "ShaderNodeMixShader")
    tree.links.new(a.outputs[0], node.inputs[0 if add else 1])
    tree.links.new(b.outputs[0], node.inputs[1 if add else 2])
    if not add:
        tex = image_node(tree, image, "Closest")
        tree.links.new(tex.outputs["Color"], node.inputs["Fac"])
    tree.links.new(node.outputs[0], out.inputs["Surface"])
    return mat


def plane(name, index, location, material, uv_scale=1.6):
    obj = add_primitive("primitive_plane_add", name, index, location, size=1.9)
    uv = obj.data.uv_layers.active.data
    coords = np.empty(len(uv) * 2, np.float32)
    uv.foreach_get("uv", coords)
    uv.foreach_set("uv", ((coords - 0.5) * uv_scale + 0.5).astype(np.float32))
    obj.data.materials.append(material)
    obj.rtcore.primitive = "MESH"
    return obj


def texture_scene(scene, folder: Path):
    image = make_image(folder, "checker")
    packed = make_image(folder, "packed", packed=True, seed=1)
    missing = bpy.data.images.load(str(folder / "checker.png"), check_existing=False)
    missing.name, missing.filepath = "gone", str(folder / "does_not_exist.png")
    missing.reload()
    set_ups = [textured(image, i, e) for i in ("Linear", "Closest", "Cubic") for e in ("REPEAT", "EXTEND", "CLIP")]
    set_ups += [textured(packed, "Linear", "REPEAT"), textured(missing, "Linear", "REPEAT"), vertex_coloured(),
                mixed(image), mixed(image, add=True)]
    for k, mat in enumerate(set_ups):
        obj = plane(f"P{k}", k + 1, ((k % 5) * 2.0 - 4.0, (k // 5) * 2.0 - 2.0, 0.0), mat)
        if mat.name == "vertex_colours":
            colors = obj.data.color_attributes.new("Col", "FLOAT_COLOR", "CORNER")
            values = np.random.default_rng(3).random((len(colors.data), 4)).astype(np.float32)
            colors.data.foreach_set("color", values.ravel())
    cam = bpy.data.cameras.new("Camera")
    cam.type, cam.ortho_scale = "ORTHO", 10.5
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = (0.0, 0.0, 10.0)
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    scene.render.resolution_x, scene.render.resolution_y = 160, 96


def test_textures_and_graphs_in_diffcol_match_cycles(fresh_scene, addon, tmp_path):
    texture_scene(fresh_scene, tmp_path)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp))
    rt, rt_index = rtcore_diffcol(addon)
    failures = []
    for index in range(1, 15):
        same = (cy_index == index) & (rt_index == index)
        close = (np.abs(rt - cy) <= 0.01).all(axis=-1)[same]
        print(f"object {index} ({bpy.data.objects[f'P{index - 1}'].active_material.name}): "
              f"{close.mean():.4f} within 0.01 of {same.sum()} px, worst {np.abs(rt - cy)[same].max():.4f}")
        if same.sum() < 50 or close.mean() < 0.99:
            failures.append(index)
    assert not failures


def test_a_missing_image_is_named_in_the_report(fresh_scene, addon, tmp_path):
    texture_scene(fresh_scene, tmp_path)
    bridge = importlib.import_module(addon.__name__ + ".headless.bridge")
    _, _, report, _ = bridge.export_rtcore(fresh_scene.camera)
    lines = [line for line in report.lines() if "gone" in line]
    assert lines and "magenta" in lines[0], report.lines()



def test_textured_combined_under_a_point_light_and_the_world_matches_cycles(fresh_scene, addon, tmp_path):
    """Trace mode's Combined of the diffuse set-ups (textures, colour attribute) against Cycles' direct light."""
    from .test_lights_cycles import cycles_combined, rtcore_combined

    texture_scene(fresh_scene, tmp_path)
    world = bpy.data.worlds.new("World")
    fresh_scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.3, 0.35, 0.4, 1.0)
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.data.energy, lamp.data.shadow_soft_size = 400.0, 0.5
    lamp.location = (1.0, 2.0, 4.0)
    fresh_scene.collection.objects.link(lamp)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), samples=256)
    rt, rt_index, _ = rtcore_combined(addon, fresh_scene, samples=16)
    for index in range(1, 13):  # the Mix and Add set-ups hold a rough metal Cycles lights by its gloss
        same = (cy_index == index) & (rt_index == index)
        a, b = rt[same].mean(axis=0), cy[same].mean(axis=0)
        error = float(np.max(np.abs(a - b)) / b.max())  # of the brightest channel (magenta has no green)
        print(f"object {index}: mean {b.round(4)} rtcore {a.round(4)} ({error:.4f})")
        assert error <= 0.02, index


def test_multi_material_mesh_diffcol_matches_cycles(fresh_scene, addon, tmp_path):
    """A mesh whose faces use a textured slot and a colour-attribute slot: each face its own material."""
    image = make_image(tmp_path, "faces")
    obj = plane("Multi", 1, (0.0, 0.0, 0.0), textured(image, "Linear", "REPEAT"))
    obj.data.materials.append(vertex_coloured())
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.subdivide(number_cuts=3)
    bpy.ops.object.mode_set(mode="OBJECT")
    slots = np.arange(len(obj.data.polygons)) % 2
    obj.data.polygons.foreach_set("material_index", slots.astype(np.int32))
    colors = obj.data.color_attributes.new("Col", "BYTE_COLOR", "POINT")
    colors.data.foreach_set("color", np.random.default_rng(5).random(len(colors.data) * 4).astype(np.float32))
    obj.data.update()
    cam = bpy.data.cameras.new("Camera")
    cam.type, cam.ortho_scale = "ORTHO", 2.2
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = (0.0, 0.0, 5.0)
    fresh_scene.collection.objects.link(cam_obj)
    fresh_scene.camera = cam_obj
    fresh_scene.render.resolution_x, fresh_scene.render.resolution_y = 64, 64
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp))
    rt, rt_index = rtcore_diffcol(addon)
    same = (cy_index == 1) & (rt_index == 1)
    close = (np.abs(rt - cy) <= 0.01).all(axis=-1)[same]
    print(f"multi-material: {close.mean():.4f} within 0.01 of {same.sum()} px")
    assert same.sum() > 2000 and close.mean() >= 0.99
