"""Path mode against Cycles (issue 20, item 3): indirect diffuse light, not only direct.

A diffuse ball and cube on a diffuse floor (Principled, Specular IOR Level 0) under a sun of
8° and a uniform world. Cycles renders Combined with its default Light Paths bounces
(12 max, 4 diffuse), no clamping, no denoising, a 1 px box filter, at
:data:`CYCLES_SAMPLES`; rtcore's path mode at :data:`RTCORE_SAMPLES` with the bounces read
from the same settings. Every object's mean must agree within 3% plus four standard errors
of the two means (from the per-pixel spread over the object's pixels: an upper bound, as the
shading's own variation is in it). Measured (bpy 4.5): ball -0.25%, cube +0.02%, floor -0.06%.
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .test_lights_cycles import cycles_combined, lit_scene  # noqa: E402

CYCLES_SAMPLES = 256
RTCORE_SAMPLES = 64


def test_path_mode_indirect_light_matches_cycles(fresh_scene, addon):
    lit_scene(fresh_scene, "SUN", energy=3.0, angle=math.radians(8))
    background = next(n for n in fresh_scene.world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.3, 0.4, 0.5, 1.0)
    rt, cy, cy_index, interior = _unclamped_against_cycles(fresh_scene, addon)
    # Direct light alone differs from Cycles' full picture: the test can tell indirect light apart
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    direct = addon.core.rtcore.render(rt_scene, camera, passes=("combined",), mode="path", samples=8,
                                      bounces=(0, 0, 0, 0))
    for index in (1, 2, 3):
        mask = interior & (cy_index == index)
        a, b = rt[mask].mean(), cy[mask].mean()
        noise = np.hypot(rt[mask].mean(axis=1).std(), cy[mask].mean(axis=1).std()) / np.sqrt(mask.sum())
        d = direct["combined"][..., :3][mask].mean()
        print(f"object {index}: rtcore {a:.4f} cycles {b:.4f} ({(a - b) / b:+.2%}, noise {noise / b:.2%}); "
              f"direct only {d:.4f}")
        assert abs(a - b) <= 0.03 * b + 4 * noise, index
        if index in (1, 2):  # ball and cube: a fifth and more of their light is indirect, in both
            assert b - d > 0.03 * b + 4 * noise, index


def _ball_in_a_white_world(scene, material):
    """A smooth unit ball of ``material`` (traced as its mesh) in a white world, seen by an orthographic
    camera at 24 x 24 px."""
    from .scenes import add_camera, add_primitive

    scene.render.resolution_x = scene.render.resolution_y = 24
    scene.render.resolution_percentage = 100
    add_camera(scene, location=(0.0, -10.0, 0.0), rotation=(math.radians(90), 0.0, 0.0), type="ORTHO",
               ortho_scale=2.2)
    ball = add_primitive("primitive_uv_sphere_add", "Ball", 1, (0.0, 0.0, 0.0), radius=1.0, segments=96,
                         ring_count=48)
    bpy.ops.object.shade_smooth()
    ball.data.materials.append(material)
    ball.rtcore.primitive = "MESH"
    world = bpy.data.worlds.new("World")
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    next(n for n in world.node_tree.nodes if n.type == "BACKGROUND").inputs["Color"].default_value = (1, 1, 1, 1)


@pytest.mark.parametrize("blur_glossy", [1.0, 0.0])
def test_rough_glass_furnace_matches_cycles(fresh_scene, addon, blur_glossy):
    """A rough Principled glass ball (roughness 0.5, IOR 1.45) in a white world, 64 bounces of
    each kind: what it keeps of the world is Cycles' within 1% plus four standard errors, with
    Filter Glossy (which widens the lobe after the first bounce and keeps its energy scale, so
    the ball loses about 8%) and without it (about 1%). Measured (bpy 4.5, 512 against 32
    samples): 0.9179 / 0.9177 and 0.9868 / 0.9912. Before rough glass was evaluated with the
    glass tables' energy scale (Cycles' own), rtcore read 0.973 and 1.061."""
    from .scenes import principled

    _ball_in_a_white_world(fresh_scene, principled("RoughGlass", (1.0, 1.0, 1.0), Roughness=0.5, IOR=1.45,
                                                   **{"Transmission Weight": 1.0}))
    c = fresh_scene.cycles
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 64
    c.blur_glossy = blur_glossy
    c.sample_clamp_direct, c.sample_clamp_indirect = 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), 256, max_bounces=64)
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    assert rt_scene.world.blur_glossy == blur_glossy
    out = rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="path", samples=32,
                        bounces=addon.settings.cycles_bounces(fresh_scene))
    inside = (out["index"] == 1) & (cy_index == 1)
    a, b = out["combined"][..., :3][inside].mean(axis=1), cy[inside].mean(axis=1)
    noise = np.hypot(a.std(), b.std()) / np.sqrt(inside.sum())
    print(f"blur {blur_glossy}: rtcore {a.mean():.4f} cycles {b.mean():.4f} (noise {noise:.4f})")
    assert inside.sum() > 200
    assert abs(a.mean() - b.mean()) <= 0.01 * b.mean() + 4 * noise


def test_clamp_direct_and_indirect_match_cycles(fresh_scene, addon):
    """Clamp Direct 0.05 and Indirect 0.02 (Render Properties > Light Paths > Clamping) read from the
    file and applied per contribution as Cycles' film does: every object's mean within 3% plus
    four standard errors of Cycles', while the unclamped picture is far off (the clamps bind).
    One light and a black world: Cycles samples one light per vertex (its light tree) and clamps
    that sample, rtcore samples every light and clamps their sum, which is the same only when
    there is one light to sample (with a world as well the ball read +9%, the floor +5%)."""
    lit_scene(fresh_scene, "POINT", energy=400.0, shadow_soft_size=0.05)  # and a black world
    c = fresh_scene.cycles
    c.sample_clamp_direct, c.sample_clamp_indirect = 0.05, 0.02
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), CYCLES_SAMPLES, max_bounces=c.max_bounces)
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    assert (rt_scene.world.clamp_direct, rt_scene.world.clamp_indirect) == pytest.approx((0.05, 0.02))
    bounces = addon.settings.cycles_bounces(fresh_scene)
    rt = rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="path", samples=RTCORE_SAMPLES,
                       bounces=bounces)
    rt_scene.world.clamp_direct = rt_scene.world.clamp_indirect = 0.0
    free = rtcore.render(rt_scene, camera, passes=("combined",), mode="path", samples=16, bounces=bounces)
    interior = rt["index"] == cy_index
    for axis in (0, 1):
        for shift in (1, -1):
            interior &= np.roll(rt["index"], shift, axis) == rt["index"]
    for index in (1, 2, 3):
        mask = interior & (cy_index == index)
        values = rt["combined"][..., :3][mask].mean(axis=1)
        a, b = values.mean(), cy[mask].mean()
        noise = np.hypot(values.std(), cy[mask].mean(axis=1).std()) / np.sqrt(mask.sum())
        unclamped = free["combined"][..., :3][mask].mean()
        print(f"object {index}: rtcore {a:.4f} cycles {b:.4f} ({(a - b) / b:+.2%}); unclamped {unclamped:.4f}")
        assert abs(a - b) <= 0.03 * b + 4 * noise, index
        assert unclamped > 1.1 * b, index


def _unclamped_against_cycles(scene, addon):
    """Combined of ``scene`` unclamped, by Cycles at :data:`CYCLES_SAMPLES` and rtcore's path mode at
    :data:`RTCORE_SAMPLES` (the file's bounces): ``(rt, cy, cy_index, interior)``, the pictures
    (H, W, 3), Cycles' IndexOB and the pixels whose 4 neighbours share their object in both."""
    c = scene.cycles
    c.sample_clamp_direct, c.sample_clamp_indirect = 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(scene, Path(tmp), CYCLES_SAMPLES, max_bounces=c.max_bounces)
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    out = rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="path", samples=RTCORE_SAMPLES,
                        bounces=addon.settings.cycles_bounces(scene))
    rt, rt_index = out["combined"][..., :3].astype(np.float64), out["index"]
    interior = rt_index == cy_index
    for axis in (0, 1):
        for shift in (1, -1):
            interior &= np.roll(rt_index, shift, axis) == rt_index
    return rt, cy, cy_index, interior


def _light_path_colour(mat, output, camera_colour, other_colour, math_op=None):
    """``mat``'s Base Color: ``camera_colour`` where the Light Path ``output`` (through Math
    ``math_op`` with 1, if given) is 0, ``other_colour`` where it is 1."""
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    path, mix = nodes.new("ShaderNodeLightPath"), nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.inputs["A"].default_value, mix.inputs["B"].default_value = (*camera_colour, 1.0), (*other_colour, 1.0)
    fac = path.outputs[output]
    if math_op is not None:
        math = nodes.new("ShaderNodeMath")
        math.operation = math_op
        math.inputs[1].default_value = 1.0
        links.new(fac, math.inputs[0])
        fac = math.outputs[0]
    links.new(fac, mix.inputs["Factor"])
    links.new(mix.outputs["Result"], bsdf.inputs["Base Color"])


def test_light_path_node_at_later_bounces_matches_cycles(fresh_scene, addon):
    """The Light Path node read by the ray that hits, as Cycles' ``svm_node_light_path`` does: a
    ball red to camera and diffuse rays, green to glossy ones (Is Glossy Ray); a floor grey at
    Ray Depth 0, blue deeper (min(Ray Depth, 1)); a mirror cube (Principled metallic, roughness 0)
    showing both. Every object's mean colour within 3% plus four standard errors of Cycles' in
    every channel. Measured (bpy 4.5, 64 against 256 samples): within 0.1% in every channel of
    the three. Before path mode gave the node its ray (a camera ray's values at every hit), the
    ball read +24% red, -10% blue (the floor its diffuse rays see was grey, not blue)."""
    lit_scene(fresh_scene, "SUN", energy=3.0, angle=math.radians(8))
    background = next(n for n in fresh_scene.world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.3, 0.4, 0.5, 1.0)
    ball, crate, floor = (bpy.data.objects[name] for name in ("Ball", "Crate", "Floor"))
    _light_path_colour(ball.active_material, "Is Glossy Ray", (0.8, 0.1, 0.1), (0.1, 0.8, 0.1))
    _light_path_colour(floor.active_material, "Ray Depth", (0.6, 0.6, 0.6), (0.1, 0.2, 0.9), "MINIMUM")
    bsdf = next(n for n in crate.active_material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (0.9, 0.9, 0.9, 1.0)
    bsdf.inputs["Metallic"].default_value, bsdf.inputs["Roughness"].default_value = 1.0, 0.0
    rt, cy, cy_index, interior = _unclamped_against_cycles(fresh_scene, addon)
    for index in (1, 2, 3):
        mask = interior & (cy_index == index)
        a, b = rt[mask].mean(axis=0), cy[mask].mean(axis=0)
        noise = np.hypot(rt[mask].std(axis=0), cy[mask].std(axis=0)) / np.sqrt(mask.sum())
        print(f"object {index} ({mask.sum()} px): rtcore {a.round(4)} cycles {b.round(4)} ratio {(a / b).round(3)}")
        assert mask.sum() > 100, index
        assert np.all(np.abs(a - b) <= 0.03 * b + 4 * noise), index
    crate = interior & (cy_index == 2)
    blue = cy[crate].mean(axis=0)
    assert blue[2] > 1.5 * blue[0]  # the mirror shows the floor blue in Cycles: the node is read


def _glass_cube_on_floor(scene, lift):
    """A glass cube of size 1 resting ``lift`` above a floor plane (its bottom face coplanar with
    the floor at 0), a sun and a uniform world, seen from above at an angle."""
    from .scenes import add_camera, add_primitive, principled

    add_camera(scene, location=(0.0, -3.2, 3.0), rotation=(math.radians(48), 0.0, 0.0))
    floor = add_primitive("primitive_plane_add", "Floor", 1, (0.0, 0.0, 0.0), size=8.0)
    cube = add_primitive("primitive_cube_add", "GlassCube", 2, (0.0, 0.0, 0.5 + lift), size=1.0)
    floor.data.materials.append(principled("FloorMat", (0.6, 0.5, 0.4), **{"Specular IOR Level": 0.0}))
    cube.data.materials.append(principled("Glass", (1.0, 1.0, 1.0), Roughness=0.0, IOR=1.45,
                                          **{"Transmission Weight": 1.0}))
    for obj in (floor, cube):
        obj.rtcore.primitive = "MESH"
    world = bpy.data.worlds.new("World")
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.3, 0.4, 0.5, 1.0)
    sun = bpy.data.lights.new("Sun", "SUN")
    sun.energy, sun.angle = 3.0, math.radians(8)
    obj = bpy.data.objects.new("Sun", sun)
    obj.rotation_euler = (math.radians(30), math.radians(20), 0.0)
    scene.collection.objects.link(obj)


COPLANAR = pytest.mark.xfail(strict=True, reason=(
    "Cycles' contact face of a glass cube resting on a floor is black (light through it 0.02-0.03 of "
    "0.14-0.33 lifted); rtcore lights the floor there as if lifted (not reproduced: see docs/benchmarks.md)"))


@pytest.mark.parametrize("lift", [pytest.param(0.0, marks=COPLANAR), 0.05])
def test_glass_cube_resting_on_a_floor_matches_cycles(fresh_scene, addon, lift):
    """A clear glass cube on a floor under a sun and a world: the cube's and the floor's means
    within 3% plus four standard errors of Cycles'. Lifted 0.05 above the floor they agree
    (bpy 4.5: cube -1.2%, floor -0.3%). Resting on it (the bottom face coplanar with the floor),
    Cycles reads the cube 0.145 against its lifted 0.403, rtcore 0.380: where the rays through
    the glass reach the floor, Cycles' floor gets no light from the sun (0.006 against 0.328
    lifted) nor the world (0.023 against 0.135), while an emitting floor is seen there (0.93):
    the camera's paths reach the floor, what leaves it does not get out. The reading that fits
    (Cycles' kernel: a new ray starts at the hit, tmin 0, skipping only the primitive it leaves,
    ``ray.self.prim``): a ray leaving either coincident face meets the other at t ~ 0 until a
    bounce limit ends the path. rtcore's rays step off along the normal and get out. Marked xfail
    (strict) until rtcore makes the same choice."""
    _glass_cube_on_floor(fresh_scene, lift)
    rt, cy, cy_index, interior = _unclamped_against_cycles(fresh_scene, addon)
    for index in (1, 2):
        mask = interior & (cy_index == index)
        values = rt[mask].mean(axis=1)
        a, b = values.mean(), cy[mask].mean()
        noise = np.hypot(values.std(), cy[mask].mean(axis=1).std()) / np.sqrt(mask.sum())
        print(f"lift {lift} object {index} ({mask.sum()} px): rtcore {a:.4f} cycles {b:.4f} ({a / b - 1:+.2%})")
        assert mask.sum() > 300, index
        assert abs(a - b) <= 0.03 * b + 4 * noise, index


@pytest.mark.parametrize("sigma", [0.3, 1.0])
def test_velvet_sheen_furnace_matches_cycles(fresh_scene, addon, sigma):
    """A ball of the Sheen BSDF node's Velvet (Ashikhmin) distribution, white, in a white world: what it
    keeps of the world is Cycles' within 2% plus four standard errors. The lobe was a Lambert one of
    albedo 1 (gltf_19_sheen's spheres 1.38-1.69x Cycles' in Combined: docs/side-by-side.md)."""
    from .test_diffcol_nodes import bare

    mat, tree, output = bare("Velvet")
    sheen = tree.nodes.new("ShaderNodeBsdfSheen")
    sheen.distribution = "ASHIKHMIN"
    sheen.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    sheen.inputs["Roughness"].default_value = sigma
    tree.links.new(sheen.outputs[0], output.inputs["Surface"])
    _ball_in_a_white_world(fresh_scene, mat)
    fresh_scene.cycles.sample_clamp_direct, fresh_scene.cycles.sample_clamp_indirect = 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), 256)
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    out = addon.core.rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="path", samples=32,
                                   bounces=addon.settings.cycles_bounces(fresh_scene))
    inside = (out["index"] == 1) & (cy_index == 1)
    a, b = out["combined"][..., :3][inside].mean(axis=1), cy[inside].mean(axis=1)
    noise = np.hypot(a.std(), b.std()) / np.sqrt(inside.sum())
    print(f"velvet sigma {sigma}: rtcore {a.mean():.4f} cycles {b.mean():.4f} (noise {noise:.4f})")
    assert inside.sum() > 200
    assert abs(a.mean() - b.mean()) <= 0.02 * b.mean() + 4 * noise


def _noise_normal_map(tree, strength, scale=4.0):
    """A tangent-space Normal Map of a Noise Texture's colour (its output socket)."""
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = scale
    normal_map = tree.nodes.new("ShaderNodeNormalMap")
    normal_map.inputs["Strength"].default_value = strength
    tree.links.new(noise.outputs["Color"], normal_map.inputs["Color"])
    return normal_map.outputs[0]


def _sunlit_ball_against_cycles(scene, addon, mat):
    """The mean Combined of a ball of ``mat`` under a sun from the side and a dim world: ``(rtcore's,
    Cycles', noise)`` (each pixel's mean over channels; noise: the two means' standard error)."""
    _ball_in_a_white_world(scene, mat)
    next(n for n in scene.world.node_tree.nodes if n.type == "BACKGROUND").inputs["Strength"].default_value = 0.1
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy, sun.rotation_euler = 3.0, (0.0, math.radians(75), 0.0)
    scene.collection.objects.link(sun)
    scene.cycles.sample_clamp_direct, scene.cycles.sample_clamp_indirect = 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(scene, Path(tmp), 256)
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    out = addon.core.rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="path", samples=32,
                                   bounces=addon.settings.cycles_bounces(scene))
    inside = (out["index"] == 1) & (cy_index == 1)
    assert inside.sum() > 200
    a, b = out["combined"][..., :3][inside].mean(axis=1), cy[inside].mean(axis=1)
    return a.mean(), b.mean(), np.hypot(a.std(), b.std()) / np.sqrt(inside.sum())


def test_coat_normal_shades_the_coat_as_cycles(fresh_scene, addon):
    """A Principled ball (dark blue base, Coat Weight 1, Roughness 0.15) whose Coat Normal alone is a
    Normal Map (Strength 2): each lobe shades with its own normal (Cycles' ``sc->N``: the coat its Coat
    Normal's valid reflection normal, the diffuse the smooth one), the mean within 2% plus four standard
    errors of Cycles'. gltf_08_clearcoat (a Normal Map on Normal and Coat Normal): its cube's highlights
    0.61x Cycles' before, 0.99x with the lobes' own normals."""
    from .test_diffcol_nodes import bare

    mat, tree, output = bare("CoatNormal")
    principled = tree.nodes.new("ShaderNodeBsdfPrincipled")
    principled.inputs["Base Color"].default_value = (0.02, 0.03, 0.4, 1.0)
    principled.inputs["Coat Weight"].default_value = 1.0
    principled.inputs["Coat Roughness"].default_value = 0.15
    tree.links.new(_noise_normal_map(tree, 2.0), principled.inputs["Coat Normal"])
    tree.links.new(principled.outputs[0], output.inputs["Surface"])
    a, b, noise = _sunlit_ball_against_cycles(fresh_scene, addon, mat)
    print(f"coat normal: rtcore {a:.4f} cycles {b:.4f} ({a / b - 1:+.2%}, noise {noise:.4f})")
    assert abs(a - b) <= 0.02 * b + 4 * noise


@pytest.mark.parametrize("strength", [2.0])
def test_normal_mapped_ball_under_a_sun_matches_cycles(fresh_scene, addon, strength):
    """A diffuse ball whose Normal input is a tangent-space Normal Map (Strength 2) of a Noise Texture's
    colour, under a sun from the side and a dim world: Cycles' bump shadowing (``bump_shadowing_term``:
    no light from behind the smoothed surface, and the Bump Map Correction's GGX softening of diffuse
    closures, :func:`rtcore.bsdf.sampling.bump_shadowing`) keeps the mean within 2% plus four standard
    errors. Without it rtcore's ball was 93% brighter than Cycles'."""
    from .test_diffcol_nodes import bare

    mat, tree, output = bare("NormalMapped")
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    tree.links.new(_noise_normal_map(tree, strength), diffuse.inputs["Normal"])
    tree.links.new(diffuse.outputs[0], output.inputs["Surface"])
    a, b, noise = _sunlit_ball_against_cycles(fresh_scene, addon, mat)
    print(f"normal map strength {strength}: rtcore {a:.4f} cycles {b:.4f} ({a / b - 1:+.2%}, noise {noise:.4f})")
    assert abs(a - b) <= 0.02 * b + 4 * noise
