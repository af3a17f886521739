"""World node graphs against Cycles (issue 20): the Nishita sky, its sun, and a graph of a Light
Path "Is Camera Ray" mix, a gradient through a colour ramp and a MixRGB, seen directly and
lighting a ball; the export report's line for a node rtcore does not read.

Cycles renders the world (a 1 px box filter, no denoising, seed 0), rtcore's path mode the
exported scene; pixels that see only the world are compared one by one, objects by their means
(:func:`test_path_seen_cycles.compare_means`).
"""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, principled  # noqa: E402
from .test_path_seen_cycles import compare_means, cycles_passes, interior, rtcore_passes  # noqa: E402


def node_world(scene):
    """A new world with nodes, its Background and output (the tree otherwise empty)."""
    world = bpy.data.worlds.new("Graph")
    world.use_nodes = True
    scene.world = world
    tree = world.node_tree
    background = next(n for n in tree.nodes if n.type == "BACKGROUND")
    output = next(n for n in tree.nodes if n.type == "OUTPUT_WORLD")
    return tree, background, output


def sky_world(scene, **settings):
    tree, background, _ = node_world(scene)
    sky = tree.nodes.new("ShaderNodeTexSky")
    # Blender 4's Nishita is Blender 5's Single Scattering; its Dust is Blender 5's Aerosol
    kinds = [item.identifier for item in sky.bl_rna.properties["sky_type"].enum_items]
    sky.sky_type = "NISHITA" if "NISHITA" in kinds else "SINGLE_SCATTERING"
    for key, value in settings.items():
        setattr(sky, key if hasattr(sky, key) else "aerosol_density", value)
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    return sky


def relative_error(rt, cy, mask):
    a, b = rt[mask].astype(np.float64), cy[mask].astype(np.float64)
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-3)


def test_nishita_sky_seen_directly_as_cycles(fresh_scene, addon):
    """A wide view over the horizon (the sky above, the faded ground below), the sun turned 60°
    off the view and no disc: every pixel against Cycles'."""
    sky_world(fresh_scene, sun_disc=False, sun_elevation=math.radians(25), sun_rotation=math.radians(60),
              altitude=300.0, air_density=1.3, dust_density=2.0, ozone_density=0.8)
    add_camera(fresh_scene, location=(0, 0, 1), rotation=(math.radians(80), 0, math.radians(-30)), lens=14)
    cy = cycles_passes(fresh_scene, samples=128)
    rt = rtcore_passes(addon, fresh_scene, samples=64)
    # Blender 5's Single Scattering fades the ground in its table, row by row (its fix #146630):
    # rtcore +2% at z = -0.02 to +30% at z = -0.35 when it faded the horizon per direction, as
    # Blender 4 does; every pixel is compared on both
    sky = np.ones(cy["index"].shape, bool)
    error = relative_error(rt["combined"][..., :3], cy["combined"][..., :3], sky)
    print(f"nishita sky: {sky.sum()} pixels, mean {cy['combined'][..., :3].mean():.4f}, relative error "
          f"median {np.median(error):.4f}, 99th percentile {np.percentile(error, 99):.4f}, worst {error.max():.4f}")
    assert sky.sum() > 1000 and np.median(error) < 0.01 and np.percentile(error, 99) < 0.05


def pixel_directions(addon, scene):
    """(H, W, 3) the exported camera's ray directions through the pixel centres."""
    _, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    H, W = camera.shape
    ys, xs = np.mgrid[0:H, 0:W]
    return camera.rays(xs.ravel() + 0.0, ys.ravel() + 0.0).directions.reshape(H, W, 3)


def test_nishita_sun_disc_as_cycles(fresh_scene, addon):
    """A narrow view at the sun: its disc where Cycles draws it, its light within 2%."""
    elevation, rotation = math.radians(20), math.radians(-35)
    sky_world(fresh_scene, sun_elevation=elevation, sun_rotation=rotation, sun_intensity=0.5)
    # The camera at the sun (Blender's sun rotation turns it clockwise seen from above: -Z of the
    # camera turned by (π/2 + elevation) about X, then by -rotation about Z)
    add_camera(fresh_scene, location=(0, 0, 0), rotation=(math.pi / 2 + elevation, 0, -rotation), lens=400)
    cy = cycles_passes(fresh_scene, samples=64)
    rt = rtcore_passes(addon, fresh_scene, samples=16)
    a, b = rt["combined"][..., 1].astype(np.float64), cy["combined"][..., 1].astype(np.float64)
    disc_cy, disc_rt = b > 10 * np.median(b), a > 10 * np.median(a)
    print(f"sun disc: {disc_cy.sum()} pixels in Cycles, {disc_rt.sum()} in rtcore, {(disc_cy & disc_rt).sum()} shared; "
          f"total light {a.sum():.1f} vs {b.sum():.1f} ({a.sum() / b.sum() - 1:+.2%})")
    assert disc_cy.sum() > 20 and (disc_cy & disc_rt).sum() >= 0.9 * disc_cy.sum()
    assert abs(a.sum() / b.sum() - 1) < 0.02


def graph_world(scene):
    """The camera sees a vertical gradient through a colour ramp, multiplied by an RGB (MixRGB);
    every other ray sees a warm white of strength 1.5 (Mix Shader by Is Camera Ray)."""
    tree, background, output = node_world(scene)
    coord = tree.nodes.new("ShaderNodeTexCoord")
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, math.radians(-90), 0.0)  # z up becomes x: LINEAR reads z
    gradient = tree.nodes.new("ShaderNodeTexGradient")
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position, ramp.color_ramp.elements[0].color = 0.05, (0.9, 0.5, 0.2, 1)
    ramp.color_ramp.elements[1].position, ramp.color_ramp.elements[1].color = 0.6, (0.1, 0.2, 0.8, 1)
    mix = tree.nodes.new("ShaderNodeMixRGB")
    mix.blend_type, mix.inputs["Fac"].default_value = "MULTIPLY", 0.7
    rgb = tree.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.6, 1.0, 0.8, 1.0)
    lighting = tree.nodes.new("ShaderNodeBackground")
    lighting.inputs["Color"].default_value, lighting.inputs["Strength"].default_value = (1.0, 0.9, 0.8, 1), 1.5
    path = tree.nodes.new("ShaderNodeLightPath")
    mix_shader = tree.nodes.new("ShaderNodeMixShader")
    links = tree.links
    links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], gradient.inputs["Vector"])
    links.new(gradient.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], mix.inputs["Color1"])
    links.new(rgb.outputs[0], mix.inputs["Color2"])
    links.new(mix.outputs["Color"], background.inputs["Color"])
    links.new(path.outputs["Is Camera Ray"], mix_shader.inputs["Fac"])
    links.new(lighting.outputs["Background"], mix_shader.inputs[1])
    links.new(background.outputs["Background"], mix_shader.inputs[2])
    links.new(mix_shader.outputs["Shader"], output.inputs["Surface"])


def test_camera_ray_mix_of_a_gradient_ramp_and_mixrgb_as_cycles(fresh_scene, addon):
    graph_world(fresh_scene)
    add_camera(fresh_scene, location=(0.0, -9.0, 1.0), rotation=(math.radians(80), 0.0, 0.0))
    ball = add_primitive("primitive_uv_sphere_add", "Ball", 1, (0.0, 0.0, 1.0), radius=1.5, segments=48,
                         ring_count=24)
    bpy.ops.object.shade_smooth()
    ball.data.materials.append(principled("BallMat", (0.8, 0.8, 0.8), **{"Specular IOR Level": 0.0}))
    cy = cycles_passes(fresh_scene, samples=128)
    rt = rtcore_passes(addon, fresh_scene, samples=32)
    sky = interior(cy["index"]) & (cy["index"] == 0) & (rt["index"] == 0)
    error = np.abs(rt["combined"][..., :3].astype(np.float64) - cy["combined"][..., :3])[sky]
    print(f"graph world seen: {sky.sum()} pixels, worst {error.max():.4f}, mean {error.mean():.5f} "
          f"(values {cy['combined'][..., :3][sky].mean():.3f})")
    assert sky.sum() > 300 and error.max() < 0.02
    inside = interior(cy["index"]) & (cy["index"] == 1) & (rt["index"] == 1)
    for channel in range(3):  # lit by the warm white only: the camera's colours would tint it blue
        compare_means(rt["combined"][..., channel], cy["combined"][..., channel], inside, f"ball channel {channel}")


def test_an_unread_world_node_is_named_in_the_report(fresh_scene, addon):
    tree, background, _ = node_world(fresh_scene)
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.name = "Clouds"
    tree.links.new(noise.outputs["Color"], background.inputs["Color"])
    background.inputs["Color"].default_value = (0.3, 0.4, 0.5, 1.0)
    add_camera(fresh_scene)
    rt_scene, _, report = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    lines = [line for line in report.lines() if "Clouds" in line]
    print(lines)
    assert len(lines) == 1 and "world Graph" in lines[0] and "its own value" in lines[0]
    from rtcore.world import radiance
    assert np.allclose(radiance(rt_scene.world, np.array([[0.0, 0.0, 1.0]])), (0.3, 0.4, 0.5))


def test_preetham_sky_seen_directly_as_cycles(fresh_scene, addon):
    tree, background, _ = node_world(fresh_scene)
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sky_type, sky.turbidity = "PREETHAM", 3.5
    sky.sun_direction = (0.4, 0.6, 0.35)
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    add_camera(fresh_scene, location=(0, 0, 1), rotation=(math.radians(75), 0, math.radians(-40)), lens=14)
    cy = cycles_passes(fresh_scene, samples=64)
    rt = rtcore_passes(addon, fresh_scene, samples=16)
    sky_pixels = np.ones(cy["index"].shape, bool)
    error = relative_error(rt["combined"][..., :3], cy["combined"][..., :3], sky_pixels)
    print(f"preetham sky: mean {cy['combined'][..., :3].mean():.4f}, relative error median {np.median(error):.4f}, "
          f"99th percentile {np.percentile(error, 99):.4f}, worst {error.max():.4f}")
    assert np.median(error) < 0.01 and np.percentile(error, 99) < 0.05


def test_add_shader_emission_mix_node_and_reroute_as_cycles(fresh_scene, addon):
    """An Add Shader of a Background (a Mix node, Lighten, of a radial gradient through a reroute
    and an RGB) and an Emission (a constant colour ramp of the Normal's z), seen directly."""
    tree, background, output = node_world(fresh_scene)
    coord = tree.nodes.new("ShaderNodeTexCoord")
    gradient = tree.nodes.new("ShaderNodeTexGradient")
    gradient.gradient_type = "RADIAL"
    reroute = tree.nodes.new("NodeReroute")
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", "LIGHTEN"
    mix.inputs["Factor"].default_value = 0.8
    rgb = tree.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.5, 0.2, 0.4, 1.0)
    separate = tree.nodes.new("ShaderNodeTexGradient")  # LINEAR of the Normal (-D): its x
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.interpolation = "CONSTANT"
    ramp.color_ramp.elements[1].position, ramp.color_ramp.elements[1].color = 0.3, (0.0, 0.3, 0.6, 1.0)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 0.5
    add = tree.nodes.new("ShaderNodeAddShader")
    links = tree.links
    links.new(coord.outputs["Generated"], gradient.inputs["Vector"])
    links.new(gradient.outputs["Color"], reroute.inputs[0])
    links.new(reroute.outputs[0], mix.inputs[6])  # A (colour)
    links.new(rgb.outputs[0], mix.inputs[7])      # B (colour)
    links.new(mix.outputs[2], background.inputs["Color"])  # Result (colour)
    links.new(coord.outputs["Normal"], separate.inputs["Vector"])
    links.new(separate.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], emission.inputs["Color"])
    links.new(background.outputs["Background"], add.inputs[0])
    links.new(emission.outputs["Emission"], add.inputs[1])
    links.new(add.outputs["Shader"], output.inputs["Surface"])
    add_camera(fresh_scene, location=(0, 0, 0), rotation=(math.radians(70), 0, math.radians(30)), lens=12)
    cy = cycles_passes(fresh_scene, samples=64)
    rt = rtcore_passes(addon, fresh_scene, samples=16)
    a, b = rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)
    inside = interior(np.rint(b.sum(axis=-1) * 50).astype(int))  # away from the ramp's and the gradient's steps
    error = np.abs(a - b)[inside]
    print(f"add/emission/mix world: {inside.sum()} smooth pixels, worst {error.max():.4f}, mean {error.mean():.5f} "
          f"(values {b[inside].mean():.3f}); all pixels mean {a.mean():.4f} vs {b.mean():.4f}")
    assert inside.sum() > 100 and error.max() < 0.02 and abs(a.mean() / b.mean() - 1) < 0.01


def test_checker_world_seen_and_lighting_a_ball_as_cycles(fresh_scene, addon):
    """A Checker Texture (scale 3, its Vector unlinked: the direction) into the Background: seen
    directly, pixel by pixel, and lighting a ball (arm_light_probes' world: the node was not read,
    the Background's own colour used; Combined -17% on its cube)."""
    tree, background, _ = node_world(fresh_scene)
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 3.0
    checker.inputs["Color1"].default_value = (0.9, 0.6, 0.3, 1.0)
    checker.inputs["Color2"].default_value = (0.1, 0.2, 0.4, 1.0)
    tree.links.new(checker.outputs["Color"], background.inputs["Color"])
    add_camera(fresh_scene, location=(0.0, -9.0, 1.0), rotation=(math.radians(80), 0.0, 0.0))
    ball = add_primitive("primitive_uv_sphere_add", "Ball", 1, (0.0, 0.0, 1.0), radius=1.5, segments=48,
                         ring_count=24)
    bpy.ops.object.shade_smooth()
    ball.data.materials.append(principled("BallMat", (0.8, 0.8, 0.8), **{"Specular IOR Level": 0.0}))
    cy = cycles_passes(fresh_scene, samples=128)
    rt = rtcore_passes(addon, fresh_scene, samples=32)
    # The world's pixels inside a cell (a cell edge's pixel is a noisy mix of two colours in either)
    seen = cy["combined"][..., :3].astype(np.float64)
    H, W = seen.shape[:2]
    padded = np.pad(seen, ((1, 1), (1, 1), (0, 0)), mode="edge")
    around = np.stack([padded[i:i + H, j:j + W] for i in range(3) for j in range(3)])
    inside_cell = (around.max(axis=0) - around.min(axis=0)).max(axis=-1) < 0.01
    sky = interior(cy["index"]) & (cy["index"] == 0) & (rt["index"] == 0) & inside_cell
    error = np.abs(rt["combined"][..., :3].astype(np.float64) - seen).max(axis=-1)[sky]
    print(f"checker world seen: {sky.sum()} pixels, {(error <= 0.01).mean():.4f} within 0.01, worst {error.max():.4f}")
    assert sky.sum() > 300 and (error <= 0.01).mean() >= 0.99
    inside = interior(cy["index"]) & (cy["index"] == 1) & (rt["index"] == 1)
    for channel in range(3):
        compare_means(rt["combined"][..., channel], cy["combined"][..., channel], inside, f"ball channel {channel}")


def sky_of_type(scene, sky_type, **settings):
    """A world of one Sky Texture of ``sky_type`` (Blender 4's Dust is Blender 5's Aerosol)."""
    tree, background, _ = node_world(scene)
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sky_type = sky_type
    for key, value in settings.items():
        setattr(sky, key if hasattr(sky, key) else "aerosol_density", value)
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    return sky


def sky_pictures(addon, scene, cycles_samples=64, samples=16):
    """(rtcore's, Cycles') pictures (H, W, 3) of ``scene``."""
    cy = cycles_passes(scene, samples=cycles_samples)
    rt = rtcore_passes(addon, scene, samples=samples)
    return rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)


def sky_errors(rt, cy, label, mask=None):
    """Every pixel's (of ``mask``) relative error of rtcore's picture against Cycles'."""
    mask = np.ones(cy.shape[:2], bool) if mask is None else mask
    error = relative_error(rt, cy, mask)
    print(f"{label}: {mask.sum()} pixels, mean {cy[mask].mean():.4f} (rtcore {rt[mask].mean():.4f}), relative "
          f"error median {np.median(error):.4f}, 99th percentile {np.percentile(error, 99):.4f}, worst {error.max():.4f}")
    return error


@pytest.mark.parametrize("sun, turbidity, albedo", [
    ((0.4, 0.6, 0.35), 2.2, 0.3),     # Blender's defaults, a sun 25° up
    ((-0.7, 0.2, 0.08), 6.5, 0.0),    # a low sun in hazy air over black ground
    ((0.1, -0.3, 0.95), 9.6, 1.0),    # a high sun, the haziest air, white ground
    ((0.5, 0.5, -0.2), 1.0, 0.6),     # a sun below the horizon (Cycles puts it on the horizon)
])
def test_hosek_wilkie_sky_seen_directly_as_cycles(fresh_scene, addon, sun, turbidity, albedo):
    """The Hosek / Wilkie model (black before session 10): a wide view over the horizon towards
    the sun's side, every pixel against Cycles'."""
    sky_of_type(fresh_scene, "HOSEK_WILKIE", sun_direction=sun, turbidity=turbidity, ground_albedo=albedo)
    heading = math.atan2(-sun[0], sun[1])  # the camera turned towards the sun's azimuth, 30° off it
    add_camera(fresh_scene, location=(0, 0, 1), rotation=(math.radians(80), 0, heading + math.radians(30)), lens=12)
    error = sky_errors(*sky_pictures(addon, fresh_scene), f"hosek-wilkie sky {sun} T={turbidity} albedo={albedo}")
    assert np.median(error) < 0.005 and np.percentile(error, 99) < 0.01


@pytest.mark.skipif(bpy.app.version < (5, 0, 0), reason="Multiple Scattering is Blender 5's")
@pytest.mark.parametrize("settings", [
    dict(sun_elevation=math.radians(15), altitude=100.0),                            # a new node's defaults
    dict(sun_elevation=math.radians(3), sun_rotation=math.radians(200), altitude=2000.0, air_density=1.5,
         aerosol_density=4.0, ozone_density=0.5),                                   # a low sun in haze
    dict(sun_elevation=math.radians(55), sun_rotation=math.radians(-40), altitude=30000.0, air_density=0.6,
         aerosol_density=0.2, ozone_density=2.0),                                   # high up, thin air
    dict(sun_elevation=math.radians(-4), altitude=100.0),                           # after sunset
])
def test_multiple_scattering_sky_seen_directly_as_cycles(fresh_scene, addon, settings):
    """Blender 5's Multiple Scattering (a new Sky Texture's model; approximated by single
    scattering before session 10): sky and ground over the horizon, the sun off the view, every
    pixel against Cycles' but those within 2° of the Earth's edge (below the horizon by the
    altitude's dip; the step from sky to ground there is sampled differently by the two
    renderers' pixel samples), whose mean is compared."""
    from rtcore.world.sky_multiple import earth_intersection_angle

    sky_of_type(fresh_scene, "MULTIPLE_SCATTERING", sun_disc=False, **settings)
    heading = -settings.get("sun_rotation", 0.0) + math.radians(50)
    add_camera(fresh_scene, location=(0, 0, 1), rotation=(math.radians(85), 0, heading), lens=12)
    elevation = np.degrees(np.arcsin(pixel_directions(addon, fresh_scene)[..., 2]))
    horizon = np.abs(elevation + np.degrees(earth_intersection_angle(settings["altitude"]))) < 2.0
    rt, cy = sky_pictures(addon, fresh_scene, cycles_samples=256, samples=64)
    error = sky_errors(rt, cy, f"multiple scattering sky {settings}", ~horizon)
    band = rt[horizon].mean(axis=0) / cy[horizon].mean(axis=0) - 1
    print(f"  the Earth's edge's {horizon.sum()} pixels: mean {np.round(band, 4)}")
    assert np.median(error) < 0.005 and np.percentile(error, 99) < 0.01 and np.abs(band).max() < 0.01


@pytest.mark.skipif(bpy.app.version < (5, 0, 0), reason="Multiple Scattering is Blender 5's")
def test_multiple_scattering_sun_disc_as_cycles(fresh_scene, addon):
    """A narrow view at the Multiple Scattering sky's sun: its disc where Cycles draws it, its light within 2%."""
    elevation, rotation = math.radians(8), math.radians(120)
    sky_of_type(fresh_scene, "MULTIPLE_SCATTERING", sun_elevation=elevation, sun_rotation=rotation, sun_intensity=0.3)
    add_camera(fresh_scene, location=(0, 0, 0), rotation=(math.pi / 2 + elevation, 0, -rotation), lens=400)
    cy = cycles_passes(fresh_scene, samples=64)
    rt = rtcore_passes(addon, fresh_scene, samples=16)
    a, b = rt["combined"][..., 1].astype(np.float64), cy["combined"][..., 1].astype(np.float64)
    disc_cy, disc_rt = b > 10 * np.median(b), a > 10 * np.median(a)
    print(f"multiple scattering sun disc: {disc_cy.sum()} pixels in Cycles, {disc_rt.sum()} in rtcore, "
          f"{(disc_cy & disc_rt).sum()} shared; total light {a.sum():.1f} vs {b.sum():.1f} ({a.sum() / b.sum() - 1:+.2%})")
    assert disc_cy.sum() > 20 and (disc_cy & disc_rt).sum() >= 0.9 * disc_cy.sum()
    assert abs(a.sum() / b.sum() - 1) < 0.02


@pytest.mark.parametrize("sky_type", ["HOSEK_WILKIE", "MULTIPLE_SCATTERING"])
def test_a_sky_lights_a_ball_and_floor_as_cycles(fresh_scene, addon, sky_type):
    """The sky as the only light (importance sampled from its bake, the Multiple Scattering sun's
    disc included) on a diffuse ball over a floor: each object's mean against Cycles'."""
    if sky_type not in [i.identifier for i in bpy.types.ShaderNodeTexSky.bl_rna.properties["sky_type"].enum_items]:
        pytest.skip(f"{sky_type} is not a sky type of Blender {bpy.app.version_string}")
    if sky_type == "HOSEK_WILKIE":
        sky_of_type(fresh_scene, sky_type, sun_direction=(0.5, -0.4, 0.6), turbidity=3.0, ground_albedo=0.4)
    else:
        sky_of_type(fresh_scene, sky_type, sun_elevation=math.radians(35), sun_rotation=math.radians(30),
                    sun_intensity=0.2)
    add_camera(fresh_scene, location=(0.0, -9.0, 3.0), rotation=(math.radians(72), 0.0, 0.0))
    ball = add_primitive("primitive_uv_sphere_add", "Ball", 1, (0.0, 0.0, 1.0), radius=1.0, segments=48,
                         ring_count=24)
    bpy.ops.object.shade_smooth()
    floor = add_primitive("primitive_plane_add", "Floor", 2, (0.0, 0.0, 0.0), size=8.0)
    for obj, color in ((ball, (0.8, 0.4, 0.3)), (floor, (0.5, 0.5, 0.5))):
        obj.data.materials.append(principled(obj.name + "Mat", color, **{"Specular IOR Level": 0.0}))
    cy = cycles_passes(fresh_scene, samples=256)
    rt = rtcore_passes(addon, fresh_scene, samples=64)
    for index, name in ((1, "ball"), (2, "floor")):
        inside = interior(cy["index"]) & (cy["index"] == index) & (rt["index"] == index)
        for channel in range(3):
            compare_means(rt["combined"][..., channel], cy["combined"][..., channel], inside,
                          f"{sky_type} {name} channel {channel}")
