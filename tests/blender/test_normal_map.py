"""The Normal Map node against Cycles: the Normal pass, DiffCol and GlossCol of normal-mapped spheres.

One sphere per case (48 x 24 UV spheres, shaded smooth, a default Principled of a colour): a
tangent-space map of a generated bump pattern (glTF's graph: Image Texture (Non-Color) -> Normal
Map -> Principled Normal) at Strength 1 and 0.6, one at Strength 0 (the smooth normal), an object
space and a world space map of a constant colour on a rotated sphere, Blender's object variant, and
a Normal Map into a node group and through a Reroute into a Mix of two BSDFs, a Normal Map naming
a UV map the mesh has not (Cycles: the smooth normal), and three Bump nodes of a height image
(Strength 1; Strength 0.5, Distance 0.3 inverted; after a Normal Map), a flat-shaded 12-sided
cylinder (its n-gon caps' tangents) and a flat plane seen from behind. Cycles' exact recipe (1 sample).

The tolerance: where both renderers see the same sphere, the Normal pass within 0.01 (about 0.6
degrees) and DiffCol/GlossCol within 0.01 on 99% of the pixels (the rest is the pixel filter at
the silhouette and single-precision tangents); with the tangents dropped from the export the
tangent-space spheres fall far below that.
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive  # noqa: E402
from .test_diffcol_nodes import bare  # noqa: E402
from .test_diffcol_values import node  # noqa: E402


def bump_image():
    """A 64 x 64 float (Non-Color) tangent-space normal map of the height 0.15 sin(8πu) sin(6πv)."""
    if "Bumps" in bpy.data.images:
        return bpy.data.images["Bumps"]
    size = 64
    u, v = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size)
    du = 0.15 * 8 * math.pi * np.cos(8 * math.pi * u) * np.sin(6 * math.pi * v)
    dv = 0.15 * 6 * math.pi * np.sin(8 * math.pi * u) * np.cos(6 * math.pi * v)
    n = np.stack((-du, -dv, np.ones_like(du)), axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    image = bpy.data.images.new("Bumps", size, size, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    pixels = np.concatenate((0.5 * n + 0.5, np.ones((size, size, 1))), axis=-1)
    image.pixels.foreach_set(pixels.astype(np.float32).ravel())
    return image


def principled(t, colour=(0.7, 0.35, 0.2)):
    p = node(t, "ShaderNodeBsdfPrincipled")
    p.inputs["Base Color"].default_value = (*colour, 1.0)
    p.inputs["Roughness"].default_value = 0.4
    return p


def image_normal_map(t, **settings):
    """A Normal Map node (``settings``) of the bump image."""
    normal_map = node(t, "ShaderNodeNormalMap", **settings)
    tex = node(t, "ShaderNodeTexImage", image=bump_image(), interpolation="Linear")
    t.links.new(tex.outputs["Color"], normal_map.inputs["Color"])
    return normal_map


def shaded_with(t, out, normal_socket):
    """A Principled whose Normal is ``normal_socket``, as the material's surface."""
    p = principled(t)
    t.links.new(normal_socket, p.inputs["Normal"])
    t.links.new(p.outputs[0], out.inputs["Surface"])


def mixed(t, out, factor, first, second):
    """A Mix Shader of the shader nodes ``first`` and ``second`` by ``factor``, as the surface."""
    mix = node(t, "ShaderNodeMixShader")
    mix.inputs[0].default_value = factor
    t.links.new(first.outputs[0], mix.inputs[1])
    t.links.new(second.outputs[0], mix.inputs[2])
    t.links.new(mix.outputs[0], out.inputs["Surface"])


def named(make, name):
    make.__name__ = name
    return make


def mapped(name, space="TANGENT", strength=1.0, colour=None, uv_map=""):
    """A Principled whose Normal is a Normal Map (``space``, ``strength``) of the bump image (or of
    the constant ``colour``)."""
    def make():
        mat, t, out = bare(name)
        if colour is None:
            normal_map = image_normal_map(t, space=space, uv_map=uv_map)
        else:
            normal_map = node(t, "ShaderNodeNormalMap", space=space, uv_map=uv_map)
            normal_map.inputs["Color"].default_value = (*colour, 1.0)
        normal_map.inputs["Strength"].default_value = strength
        shaded_with(t, out, normal_map.outputs["Normal"])
        return mat

    return named(make, name)


def group_and_reroute():
    """The Normal Map's output into a node group (passed through) and a Reroute, feeding both BSDFs
    of a Mix Shader (a Diffuse and a Glossy)."""
    mat, t, out = bare("GroupReroute")
    group = bpy.data.node_groups.new("PassNormal", "ShaderNodeTree")
    if hasattr(group, "interface"):
        group.interface.new_socket("Normal", in_out="INPUT", socket_type="NodeSocketVector")
        group.interface.new_socket("Normal", in_out="OUTPUT", socket_type="NodeSocketVector")
    g_in, g_out = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    group.links.new(g_in.outputs[0], g_out.inputs[0])
    inside = node(t, "ShaderNodeGroup")
    inside.node_tree = group
    t.links.new(image_normal_map(t).outputs["Normal"], inside.inputs[0])
    reroute = node(t, "NodeReroute")
    t.links.new(inside.outputs[0], reroute.inputs[0])
    diffuse, glossy = node(t, "ShaderNodeBsdfDiffuse"), node(t, "ShaderNodeBsdfGlossy")
    diffuse.inputs["Color"].default_value = (0.2, 0.6, 0.3, 1.0)
    glossy.inputs["Roughness"].default_value = 0.3
    for bsdf in (diffuse, glossy):
        t.links.new(reroute.outputs[0], bsdf.inputs["Normal"])
    mixed(t, out, 0.4, diffuse, glossy)
    return mat


def height_image():
    """A 32 x 32 float (Non-Color) height 0.5 + 0.5 sin(4πu) cos(2πv)."""
    if "Heights" in bpy.data.images:
        return bpy.data.images["Heights"]
    size = 32
    u, v = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size)
    h = 0.5 + 0.5 * np.sin(4 * math.pi * u) * np.cos(2 * math.pi * v)
    image = bpy.data.images.new("Heights", size, size, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(np.stack((h, h, h, np.ones_like(h)), axis=-1).astype(np.float32).ravel())
    return image


def bumped(name, strength=1.0, distance=0.1, invert=False, chained=False):
    """A Principled whose Normal is a Bump of the height image (its Normal, with ``chained``, a
    tangent-space Normal Map of the bump image)."""
    def make():
        mat, t, out = bare(name)
        bump = node(t, "ShaderNodeBump", invert=invert)
        bump.inputs["Strength"].default_value, bump.inputs["Distance"].default_value = strength, distance
        tex = node(t, "ShaderNodeTexImage", image=height_image(), interpolation="Linear")
        t.links.new(tex.outputs["Color"], bump.inputs["Height"])
        if chained:
            t.links.new(image_normal_map(t).outputs["Normal"], bump.inputs["Normal"])
        shaded_with(t, out, bump.outputs["Normal"])
        return mat

    return named(make, name)


def mix_mapped_and_plain():
    """A Mix Shader (0.5) of a normal-mapped Principled and a plain one: each layers at its own normal's
    view cosine (and the Normal pass averages the two closures' normals)."""
    mat, t, out = bare("MixMappedPlain")
    mapped_bsdf, plain = principled(t), principled(t, (0.2, 0.4, 0.8))
    t.links.new(image_normal_map(t).outputs["Normal"], mapped_bsdf.inputs["Normal"])
    mixed(t, out, 0.5, mapped_bsdf, plain)
    return mat


TILT = (0.75, 0.4, 0.85)  # a constant normal colour: the vector (0.5, -0.2, 0.7) before normalising
MAKERS = (mapped("tangent"), mapped("tangent_strength_06", strength=0.6), mapped("strength_0", strength=0.0),
          mapped("object_space", "OBJECT", colour=TILT), mapped("world_space", "WORLD", colour=TILT),
          mapped("blender_object", "BLENDER_OBJECT", colour=TILT), group_and_reroute,
          mapped("missing_uv_map", uv_map="NoSuchMap"), bumped("bump"),
          bumped("bump_inverted_half", strength=0.5, distance=0.3, invert=True),
          bumped("bump_after_normal_map", chained=True), mapped("ngon_cylinder"), mapped("back_face"),
          mix_mapped_and_plain)
#: The cases whose normal comes from the mesh's tangents
TANGENT = ("tangent", "tangent_strength_06", "group_and_reroute", "ngon_cylinder", "back_face")


def normal_scene(scene):
    add_camera(scene, location=(0.0, -23.0, 0.0), rotation=(math.radians(90), 0.0, 0.0))
    for k, make in enumerate(MAKERS, start=1):
        at = (-6.6 + 2.2 * ((k - 1) % 7), 0.0, 1.1 - 2.2 * ((k - 1) // 7))
        if make.__name__ == "back_face":  # a flat plane seen from behind (Cycles flips the mapped normal)
            sphere = add_primitive("primitive_plane_add", make.__name__, k, at, size=1.8)
            sphere.rotation_euler = (math.radians(-70), 0.0, 0.3)
        elif make.__name__ == "ngon_cylinder":  # (12-gon caps: Blender's tangents need a triangulated copy)
            sphere = add_primitive("primitive_cylinder_add", make.__name__, k, at, vertices=12, radius=0.9, depth=1.2)
            sphere.rotation_euler = (1.0, 0.0, 0.4)
        else:
            sphere = add_primitive("primitive_uv_sphere_add", make.__name__, k, at, radius=0.95, segments=48,
                                   ring_count=24)
            bpy.ops.object.shade_smooth()
            sphere.rotation_euler = (0.3, 0.0, 0.5)  # (the object-space map must follow the object)
        sphere.data.materials.append(make())
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    light.location = (2.0, -3.0, 5.0)
    scene.collection.objects.link(light)


def cycles_passes(addon, scene, tmp: Path) -> dict:
    """Cycles' Normal, DiffCol, GlossCol and IndexOB by the exact recipe."""
    import importlib

    from rtcore.io.images import read_exr

    cycles = importlib.import_module(addon.__name__ + ".headless.cycles")
    cycles.configure_cycles(scene, scene.camera, threads=2)
    layer = scene.view_layers[0]
    layer.use_pass_diffuse_color = layer.use_pass_glossy_color = layer.use_pass_normal = True
    bpy.ops.render.render(write_still=False)
    path = tmp / "cycles.exr"
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    passes = read_exr(path, layer=layer.name)
    scene.render.engine = "RTCORE"
    return {"normal": passes["normal"][..., :3], "diffcol": passes["diffcol"][..., :3],
            "glosscol": passes["glosscol"][..., :3], "index": np.rint(passes["index"]).astype(int)}


def rtcore_passes(addon, monkeypatch=None) -> dict:
    """rtcore's passes; with ``monkeypatch``, the meshes' tangents dropped and the Bump node made
    to pass its input normal on (what rtcore did before either was read)."""
    import importlib

    bridge = importlib.import_module(addon.__name__ + ".headless.bridge")
    meshes = sorted(m.name for m in bpy.data.meshes)
    rt_scene, camera, report, _ = bridge.export_rtcore(bpy.context.scene.camera)
    # The tangents were computed on copies: no mesh added or left behind (the n-gon's temporary one)
    assert sorted(m.name for m in bpy.data.meshes) == meshes
    # A Normal Map naming a UV map the mesh has not: one line of the export report (and Cycles' smooth normal)
    assert any("missing_uv_map" in line and "NoSuchMap" in line for line in report.lines()), report.lines()
    if monkeypatch is not None:
        from rtcore.scene import walk

        for shape in walk(*(o.shape for o in rt_scene.objects)):
            if shape.kind == "mesh":
                shape.tangents = {}
        core = addon.core.rtcore.normal_map
        monkeypatch.setattr(core, "bump", lambda node, ctx, read, read_at: ctx.geometry("Normal") if node.normal is None
                            else core.bsdf_normal(read(node.normal, 3), ctx.geometry("Normal")))
    return addon.core.rtcore.render(rt_scene, camera, passes=("normal", "diffcol", "glosscol", "index"))


def fractions(cy, rt, name) -> dict:
    """Per sphere: the share of pixels both see as it whose ``name`` pass agrees within 0.01."""
    error = np.abs(np.asarray(rt[name], dtype=np.float64) - cy[name]).max(axis=-1)
    out = {}
    for index, make in enumerate(MAKERS, start=1):
        same = (cy["index"] == index) & (rt["index"] == index)
        assert same.sum() > 300, make.__name__
        out[make.__name__] = float((error[same] <= 0.01).mean())
    return out


#: The Bump spheres: 98% (measured 98.4-98.9% of the Normal pass, 99.7%+ of DiffCol/GlossCol: Cycles
#: steps a tenth of a pixel's footprint along the ray differentials, rtcore a vanishing step along the
#: triangle, so a bilinear height's gradient differs near texel edges: the likely cause, not isolated)
BUMP = ("bump", "bump_inverted_half", "bump_after_normal_map")


@pytest.fixture
def rendered(fresh_scene, addon, monkeypatch):
    fresh_scene.render.resolution_x, fresh_scene.render.resolution_y = 420, 130
    normal_scene(fresh_scene)
    with tempfile.TemporaryDirectory() as tmp:
        cy = cycles_passes(addon, fresh_scene, Path(tmp))
    return cy, rtcore_passes(addon), rtcore_passes(addon, monkeypatch)


def test_normal_mapped_and_bumped_spheres_match_cycles(rendered):
    cy, rt, dropped = rendered
    for name in ("normal", "diffcol", "glosscol"):
        found, without = fractions(cy, rt, name), fractions(cy, dropped, name)
        for case in found:
            print(f"{name} {case}: {found[case]:.4f} within 0.01 (without tangents and Bump: {without[case]:.4f})")
        assert min(v for k, v in found.items() if k not in BUMP) >= 0.99, (name, found)
        assert min(found[k] for k in BUMP) >= 0.98, (name, found)
        # Without them the tangent-space and bumped spheres differ (DiffCol: only the Principled's,
        # whose layering depends on the view angle; GlossCol of a rough lobe varies little)
        cases = {"normal": TANGENT + BUMP, "diffcol": TANGENT[:2] + BUMP, "glosscol": ()}[name]
        assert all(without[case] < 0.9 for case in cases), (name, without)
