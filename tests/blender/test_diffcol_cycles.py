"""The DiffCol pass against Cycles' DiffCol (issue 11, must-show 1; issue 20).

Cycles' exact recipe (1 sample at its first sample position, box filter 0.01 px);
where both see the same object, at least 99% of the pixels within 0.01 (linear,
per channel), with Specular IOR Level 0 and at its default 0.5 (Cycles scales the
diffuse albedo by what the dielectric layer leaves: rtcore.bsdf does too). Measured
before issue 20: 0% of the pixels within 0.01 at 0.5 (Cycles / rtcore 0.90).
"""

import importlib
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, principled  # noqa: E402

#: (name, location, base colour, Principled inputs)
OBJECTS = (
    ("Plain", (-2.4, 0.0, 1.0), (0.8, 0.3, 0.2), {}),
    ("Metal", (-0.8, 0.0, 1.0), (0.2, 0.6, 0.3), {"Metallic": 0.4}),
    ("Glassy", (0.8, 0.0, 1.0), (0.3, 0.3, 0.9), {"Transmission Weight": 0.6}),
    ("Both", (2.4, 0.0, 1.0), (0.9, 0.8, 0.1), {"Metallic": 0.3, "Transmission Weight": 0.5}),
)


def diffcol_scene(scene, specular_level):
    add_camera(scene, location=(0.0, -9.0, 2.0), rotation=(np.radians(84), 0.0, 0.0))
    for k, (name, location, color, inputs) in enumerate(OBJECTS, start=1):
        obj = add_primitive("primitive_cube_add", name, k, location, size=1.3)
        inputs = {("Transmission" if bpy.app.version < (4, 0, 0) and key.startswith("Trans") else key): v
                  for key, v in inputs.items()}
        obj.data.materials.append(principled(name + "Mat", color, **{"Specular IOR Level": specular_level}, **inputs))
    floor = add_primitive("primitive_plane_add", "Floor", len(OBJECTS) + 1, (0.0, 0.0, 0.0), size=14.0)
    floor.data.materials.append(principled("FloorMat", (0.5, 0.45, 0.4), **{"Specular IOR Level": specular_level}))
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    light.location = (2.0, -3.0, 5.0)
    scene.collection.objects.link(light)


def cycles_diffcol(addon, scene, tmp: Path, name="diffcol"):
    """Cycles' DiffCol (or GlossCol: ``name="glosscol"``) (H, W, 3) and IndexOB (H, W) by the exact recipe."""
    from rtcore.io.images import read_exr

    cycles = importlib.import_module(addon.__name__ + ".headless.cycles")
    cycles.configure_cycles(scene, scene.camera, threads=2)
    scene.view_layers[0].use_pass_diffuse_color = scene.view_layers[0].use_pass_glossy_color = True
    bpy.ops.render.render(write_still=False)
    path = tmp / "cycles.exr"
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    passes = read_exr(path, layer=scene.view_layers[0].name)
    scene.render.engine = "RTCORE"
    colour = passes[name] if name in passes else passes[{"glosscol": "GlossCol"}.get(name, name)]
    return colour[..., :3].astype(np.float64), np.rint(passes["index"]).astype(int)


def rtcore_diffcol(addon, name="diffcol"):
    bridge = importlib.import_module(addon.__name__ + ".headless.bridge")
    rt_scene, camera, _, _ = bridge.export_rtcore(bpy.context.scene.camera)
    out = addon.core.rtcore.render(rt_scene, camera, passes=(name, "index"))
    return out[name], out["index"]


def within(addon, scene, specular_level, name="diffcol"):
    diffcol_scene(scene, specular_level)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, scene, Path(tmp), name)
    rt, rt_index = rtcore_diffcol(addon, name)
    same = (cy_index == rt_index) & (cy_index > 0)
    assert same.sum() > 0.4 * same.size
    close = (np.abs(rt - cy) <= 0.01).all(axis=-1)
    ratio = cy[same].sum() / max(rt[same].sum(), 1e-12)
    print(f"Specular IOR Level {specular_level}: Cycles' {name} / rtcore's = {ratio:.4f} (sum over pixels)")
    return float(close[same].mean()), float(np.abs(rt - cy)[same].max())


def test_diffcol_matches_cycles_with_specular_ior_level_0(fresh_scene, addon):
    fraction, worst = within(addon, fresh_scene, 0.0)
    print(f"DiffCol, Specular IOR Level 0: {fraction:.4f} of pixels within 0.01 (worst {worst:.4f})")
    assert fraction >= 0.99


def test_diffcol_matches_cycles_with_the_default_specular_ior_level(fresh_scene, addon):
    fraction, worst = within(addon, fresh_scene, 0.5)
    print(f"DiffCol, Specular IOR Level 0.5: {fraction:.4f} of pixels within 0.01 (worst {worst:.4f})")
    assert fraction >= 0.99


def test_glosscol_matches_cycles_with_the_default_specular_ior_level(fresh_scene, addon):
    fraction, worst = within(addon, fresh_scene, 0.5, "glosscol")
    print(f"GlossCol, Specular IOR Level 0.5: {fraction:.4f} of pixels within 0.01 (worst {worst:.4f})")
    assert fraction >= 0.99


def test_a_group_without_output_is_no_closure_as_in_cycles(fresh_scene, addon):
    """A Surface fed by a node group that has no output (what a missing linked library leaves,
    as in gltf_02_suzanne): Cycles makes no closure (DiffCol 0); rtcore too (it drew the
    viewport colour before)."""
    diffcol_scene(fresh_scene, 0.5)
    mat = bpy.data.objects["Plain"].active_material
    tree = bpy.data.node_groups.new("Gone", "ShaderNodeTree")
    tree.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")  # no Group Output node
    group = mat.node_tree.nodes.new("ShaderNodeGroup")
    group.node_tree = tree
    output = next(n for n in mat.node_tree.nodes if n.type == "OUTPUT_MATERIAL")
    mat.node_tree.links.new(group.outputs["Shader"], output.inputs["Surface"])
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    mat.node_tree.nodes.remove(bsdf)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp))
    rt, rt_index = rtcore_diffcol(addon)
    plain = (cy_index == 1) & (rt_index == 1)
    assert plain.sum() > 100
    assert np.abs(cy[plain]).max() < 1e-6
    assert np.abs(rt[plain]).max() < 1e-6


def test_an_object_without_a_material_is_shaded_as_cycles_shades_it(fresh_scene, addon):
    """An object with no material (and one with an empty slot): Blender 4.x's Cycles shades it
    as its grey Diffuse (DiffCol a flat 0.8), Blender 5's as a default Principled (DiffCol
    darkened by the specular layer as the view turns, 0.63-0.77 over a sphere: measured on 5.3.1, gltf_38's
    point cloud and as_particle_emitter's particles). rtcore follows the running Blender: 100%
    of the pixels within 0.01 (before: 0% on Blender 5, Cycles / rtcore 0.94)."""
    add_camera(fresh_scene, location=(0.0, -7.0, 0.0), rotation=(np.radians(90), 0.0, 0.0))
    bare = add_primitive("primitive_cube_add", "Bare", 1, (-1.3, 0.0, 0.0), size=1.4)
    empty_slot = add_primitive("primitive_cube_add", "EmptySlot", 2, (1.3, 0.0, 0.0), size=1.4)
    empty_slot.data.materials.append(None)
    for obj in (bare, empty_slot):
        obj.rotation_euler = (np.radians(30), np.radians(20), np.radians(40))
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp))
    rt, rt_index = rtcore_diffcol(addon)
    for index in (1, 2):
        same = (cy_index == index) & (rt_index == index)
        assert same.sum() > 300
        flat = np.ptp(cy[same][:, 0]) < 1e-4
        assert flat == (bpy.app.version < (5, 0, 0))  # the two Blender lines differ: the test knows which it met
        close = (np.abs(rt - cy) <= 0.01).all(axis=-1)[same]
        print(f"object {index}: {close.mean():.4f} within 0.01, Cycles / rtcore "
              f"{cy[same].sum() / rt[same].sum():.4f}")
        assert close.mean() == 1.0
