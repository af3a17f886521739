"""What the camera sees in path mode, against Cycles (issue 20): visible lights, the world's
texture directly and in a mirror, film transparency, and the light passes.

Cycles renders at :data:`CYCLES_SAMPLES` (no clamping, no denoising, a 1 px box filter, seed 0),
rtcore's path mode the exported scene at :data:`RTCORE_SAMPLES`, both 64 × 48. Per-object means
are compared within a relative bound plus four standard errors of the two means (from the
pixels' spread: an upper bound, the shading's own variation is in it).

Measured (bpy 4.5.18, Cycles 256 spp, rtcore 64 spp): visible lights 136 bright pixels in both
(135 shared), their mean +0.00%; a sun's 12° disc and a sphere light (Cycles 64, rtcore 16 spp):
304 and 21 pixels in both, means +0.00%; ball +0.54%, floor -0.13%; textured world: sky per pixel worst
2e-4 (values 0.82), mirror ball +0.9%, floor under it +1.1% (with Cycles' Filter Glossy off on
both sides: -0.22% and +0.04%; rtcore's copy of the filter leaves that 1%), 90% of the ball's
blurred pixels within 5%; film transparency: alpha mean 0.2487 vs 0.2495; the light passes:
Emit 0.00%, Env 0.00%, DiffDir within 0.7%, DiffInd within 1.8%, GlossDir -1.3%, GlossInd +2.4%
(noise 11%), AO within 0.6%, DiffCol 0.1%, GlossCol -1.7%; an Emission panel lighting the scene (no light
object, a black world; rtcore.mesh_lights): ball -0.39%, floor -0.04%, the panel seen 0.00%.
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, exr_output, principled  # noqa: E402
from .test_lights_cycles import _aim, box_blur  # noqa: E402

CYCLES_SAMPLES = 256
RTCORE_SAMPLES = 64
#: Cycles' view layer flags of the light passes compared, by rtcore pass name
LIGHT_PASS_FLAGS = {"emit": "use_pass_emit", "env": "use_pass_environment", "diffdir": "use_pass_diffuse_direct",
                    "diffind": "use_pass_diffuse_indirect", "glossdir": "use_pass_glossy_direct",
                    "glossind": "use_pass_glossy_indirect", "ao": "use_pass_ambient_occlusion",
                    "diffcol": "use_pass_diffuse_color", "glosscol": "use_pass_glossy_color"}


def cycles_passes(scene, samples=CYCLES_SAMPLES, passes=()):
    """Cycles' passes (rtcore names) of ``scene``: combined, index and the light passes ``passes``."""
    from rtcore.io.images import read_exr

    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_adaptive_sampling, c.use_denoising = "CPU", samples, False, False
    c.seed, c.use_animated_seed = 0, False
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    c.sample_clamp_direct, c.sample_clamp_indirect = 0.0, 0.0
    scene.render.threads_mode, scene.render.threads = "FIXED", 2
    layer = scene.view_layers[0]
    layer.use_pass_object_index = True
    for name in passes:
        setattr(layer, LIGHT_PASS_FLAGS[name], True)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cycles.exr"
        exr_output(scene, path)
        bpy.ops.render.render(write_still=False)
        bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
        out = read_exr(path, layer=layer.name)
    scene.render.engine = "RTCORE"
    out["index"] = np.rint(out["index"]).astype(int)
    return out


def rtcore_passes(addon, scene, samples=RTCORE_SAMPLES, passes=()):
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    return rtcore.render(rt_scene, camera, passes=("combined", "index") + tuple(passes), mode="path",
                         samples=samples, bounces=addon.settings.cycles_bounces(scene))


def interior(index):
    """(H, W) bool: pixels whose four neighbours show the same object."""
    inside = np.ones(index.shape, bool)
    for axis in (0, 1):
        for shift in (1, -1):
            inside &= np.roll(index, shift, axis) == index
    return inside


def compare_means(rt, cy, mask, label, bound=0.03):
    """Assert the two images' means over ``mask`` agree within ``bound`` plus 4 standard errors."""
    a, b = rt[mask].mean(), cy[mask].mean()
    noise = np.hypot(rt[mask].reshape(mask.sum(), -1).mean(axis=1).std(),
                     cy[mask].reshape(mask.sum(), -1).mean(axis=1).std()) / np.sqrt(mask.sum())
    print(f"{label}: rtcore {a:.4f} cycles {b:.4f} ({(a - b) / max(abs(b), 1e-12):+.2%}, noise {noise:.4f})")
    assert abs(a - b) <= bound * abs(b) + 4 * noise + 1e-4, label
    return a, b


def floor_and_ball(scene, world=(0.02, 0.02, 0.02)):
    add_camera(scene)
    ball = add_primitive("primitive_uv_sphere_add", "Ball", 1, (-1.2, 0.5, 1.0), radius=1.0, segments=48,
                         ring_count=24)
    bpy.ops.object.shade_smooth()
    floor = add_primitive("primitive_plane_add", "Floor", 2, (0.0, 0.0, 0.0), size=14.0)
    for obj, color in ((ball, (0.8, 0.3, 0.2)), (floor, (0.6, 0.6, 0.6))):
        obj.data.materials.append(principled(obj.name + "Mat", color, **{"Specular IOR Level": 0.0}))
        obj.rtcore.primitive = "MESH"
    scene.world = bpy.data.worlds.new("World")
    if bpy.app.version < (5, 0, 0):
        scene.world.use_nodes = True
    background = next(n for n in scene.world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (*world, 1.0)
    return ball, floor, background


def add_light(scene, kind, location, target, **settings):
    light = bpy.data.lights.new(kind.title(), kind)
    for key, value in settings.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new(kind.title(), light)
    obj.location = location
    obj.rotation_euler = _aim(np.subtract(target, location))
    obj.visible_camera = True  # (a new light object's default is False: Cycles does not draw it)
    scene.collection.objects.link(obj)
    return obj


# -- lights seen by the camera ------------------------------------------------------------------


def test_visible_area_and_point_lights_as_cycles(fresh_scene, addon):
    """An area light and a point light of some radius in the picture, and a light hidden from
    the camera (visible_camera off, a new light object's default) that still lights the floor."""
    floor_and_ball(fresh_scene)
    add_light(fresh_scene, "AREA", (1.2, 2.0, 2.2), (0.0, -5.0, 0.0), energy=150.0, shape="RECTANGLE", size=1.6,
              size_y=0.8)
    add_light(fresh_scene, "POINT", (-2.6, 2.5, 2.6), (0.0, -9.0, 3.0), energy=400.0, shadow_soft_size=0.35)
    hidden = add_light(fresh_scene, "AREA", (3.5, 0.0, 2.0), (0.0, 0.0, 0.0), energy=300.0, shape="DISK", size=1.0)
    hidden.visible_camera = False
    cy = cycles_passes(fresh_scene)
    rt = rtcore_passes(addon, fresh_scene)
    rt_rgb, cy_rgb = rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)
    inside = interior(cy["index"]) & (rt["index"] == cy["index"])
    for index in (1, 2):
        compare_means(rt_rgb, cy_rgb, inside & (cy["index"] == index) & (cy_rgb.mean(axis=-1) < 4), f"object {index}")
    # The lights' pixels (lights have no object index: what is behind them shows there): the
    # brightest, the lights' radiance (37 and 82) being far above the lit surfaces' (below 2)
    bright_rt, bright_cy = rt_rgb.mean(axis=-1) > 4.0, cy_rgb.mean(axis=-1) > 4.0
    print(f"light pixels: rtcore {bright_rt.sum()}, cycles {bright_cy.sum()}, both {(bright_rt & bright_cy).sum()}")
    assert bright_cy.sum() >= 20  # both lights are in the picture
    assert abs(int(bright_rt.sum()) - int(bright_cy.sum())) <= 0.1 * bright_cy.sum() + 3
    assert (bright_rt & bright_cy).sum() >= 0.85 * bright_cy.sum()
    core = interior(bright_cy.astype(int)) & bright_cy & bright_rt
    compare_means(rt_rgb, cy_rgb, core, "the lights' own pixels")
    # The hidden light's disk is not drawn (its side of the picture has no bright pixel) but lights the floor
    assert not bright_cy[:, 56:].any() and not bright_rt[:, 56:].any()


def test_a_suns_disc_and_a_sphere_light_seen_as_cycles(fresh_scene, addon):
    """A sun of 12° in the camera's view (its disc, radiance S / (π sin²(α/2))) and a point light
    without Soft Falloff (a sphere)."""
    floor_and_ball(fresh_scene)
    add_camera(fresh_scene, location=(0.0, -9.0, 1.0), rotation=(math.radians(98), 0.0, 0.0))
    fresh_scene.camera = bpy.data.objects["Camera.001"]
    add_light(fresh_scene, "SUN", (0, 0, 0), (0.05, -1.0, -0.28), energy=2.0, angle=math.radians(12))
    add_light(fresh_scene, "POINT", (2.2, 1.0, 1.9), (0.0, -9.0, 1.0), energy=300.0, shadow_soft_size=0.3,
              use_soft_falloff=False)
    cy = cycles_passes(fresh_scene, samples=64)
    rt = rtcore_passes(addon, fresh_scene, samples=16)
    rt_rgb, cy_rgb = rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)
    for threshold, label in ((70.0, "sphere light (84)"), (30.0, "sun disc (58) and sphere")):
        a, b = rt_rgb.mean(axis=-1) > threshold, cy_rgb.mean(axis=-1) > threshold
        print(f"{label} pixels (> {threshold}): rtcore {a.sum()}, cycles {b.sum()}, both {(a & b).sum()}")
        assert b.sum() >= 8 and abs(int(a.sum()) - int(b.sum())) <= 0.1 * b.sum() + 3
        core = interior(b.astype(int)) & a & b
        compare_means(rt_rgb, cy_rgb, core, f"{label}: its pixels")


# -- the world ----------------------------------------------------------------------------------


def sky_image(width=96, height=48):
    """A float image with colour changing along both axes (Linear, as a float image is)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    U, V = np.meshgrid(u, v)
    rgba = np.stack((0.2 + 0.8 * V, 0.3 + 0.5 * np.sin(2 * np.pi * U) ** 2, 0.2 + 0.6 * U, np.ones_like(U)), axis=-1)
    image = bpy.data.images.new("Sky", width, height, float_buffer=True)
    image.pixels.foreach_set(rgba.astype(np.float32).ravel())
    image.update()
    return image


def textured_world(scene, projection="EQUIRECTANGULAR"):
    """The floor and ball, the ball a mirror, under an Environment Texture world."""
    ball, floor, background = floor_and_ball(scene)
    mirror = ball.data.materials[0]
    bsdf = next(n for n in mirror.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Metallic"].default_value, bsdf.inputs["Roughness"].default_value = 1.0, 0.0
    bsdf.inputs["Base Color"].default_value = (0.9, 0.9, 0.9, 1.0)
    tree = scene.world.node_tree
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.projection, env.interpolation = sky_image(), projection, "Linear"
    tree.links.new(env.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = 1.5
    return ball, floor


def test_world_texture_seen_directly_and_in_a_mirror_as_cycles(fresh_scene, addon):
    textured_world(fresh_scene)
    add_camera(fresh_scene, location=(0.0, -9.0, 2.0), rotation=(math.radians(85), 0.0, math.radians(20)))
    fresh_scene.camera = bpy.data.objects["Camera.001"]
    cy = cycles_passes(fresh_scene)
    rt = rtcore_passes(addon, fresh_scene)
    rt_rgb, cy_rgb = rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)
    sky = interior(cy["index"]) & (cy["index"] == 0) & (rt["index"] == 0)
    assert sky.sum() > 300
    error = np.abs(rt_rgb[sky] - cy_rgb[sky])
    print(f"sky: {sky.sum()} pixels, worst {error.max():.4f}, mean {error.mean():.5f} (values {cy_rgb[sky].mean():.3f})")
    assert error.max() < 0.03 * cy_rgb[sky].max()  # per pixel (64 and 256 jittered samples of a smooth texture)
    inside = interior(cy["index"]) & (rt["index"] == cy["index"])
    for index in (1, 2):  # the mirror ball (the world in it), the floor (lit by the world)
        mask = inside & (cy["index"] == index)
        for channel in range(3):
            compare_means(rt_rgb[..., channel], cy_rgb[..., channel], mask, f"object {index} channel {channel}")
    ball = inside & (cy["index"] == 1)
    blurred = np.abs(box_blur(rt_rgb) - box_blur(cy_rgb))[ball] <= 0.05 * box_blur(cy_rgb)[ball] + 0.01
    print(f"mirror ball: {blurred.all(axis=-1).mean():.3f} of blurred pixels within 5%")
    # (measured 0.90 to 0.94 as rtcore's sampling changed: at 64 spp the misses are the noisy floor
    # in the mirror and the sharp horizon's edge; the 95% goal is for 1024 spp)
    assert blurred.all(axis=-1).mean() >= 0.85


def test_film_transparency_as_cycles(fresh_scene, addon):
    ball, floor, _ = floor_and_ball(fresh_scene, world=(0.3, 0.4, 0.5))
    floor.scale = (0.3, 0.3, 1.0)  # the background around it
    add_light(fresh_scene, "SUN", (0, 0, 5), (0.3, 0.2, 0.0), energy=3.0, angle=math.radians(5))
    fresh_scene.render.film_transparent = True
    cy = cycles_passes(fresh_scene, samples=64)
    rt = rtcore_passes(addon, fresh_scene, samples=16)
    a_rt, a_cy = rt["combined"][..., 3], cy["combined"][..., 3]
    print(f"alpha: rtcore mean {a_rt.mean():.4f}, cycles {a_cy.mean():.4f}, "
          f"pixels differing by > 0.5: {(np.abs(a_rt - a_cy) > 0.5).sum()}")
    # Clear: no object in the 3 x 3 pixels around (Blender's default pixel filter, Blackman-Harris 1.5 px,
    # reaches 0.75 px into the neighbours, the diagonal ones too)
    index = cy["index"]
    clear = (index == 0)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            clear &= np.roll(index, (dy, dx), (0, 1)) == 0
    assert clear.sum() > 500 and a_cy[clear].max() == 0.0 and a_rt[clear].max() == 0.0
    assert np.abs(a_rt.mean() - a_cy.mean()) < 0.01
    assert (np.abs(a_rt - a_cy) > 0.5).sum() <= 0.01 * a_cy.size
    background = clear & (rt["index"] == 0)
    assert np.all(rt["combined"][background] == 0.0)  # premultiplied: nothing where the world shows
    compare_means(rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64),
                  interior(cy["index"]) & (cy["index"] == 1) & (rt["index"] == 1), "ball")


# -- the light passes -----------------------------------------------------------------------------


def test_light_passes_as_cycles(fresh_scene, addon):
    """Emit, Env, DiffDir, DiffInd, GlossDir, GlossInd and AO (and the colours they are divided by)
    per object, on a glossy ball, a diffuse floor and an emitting cube under a sun and a world."""
    ball, floor, background = floor_and_ball(fresh_scene, world=(0.3, 0.4, 0.5))
    bsdf = next(n for n in ball.data.materials[0].node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Specular IOR Level"].default_value, bsdf.inputs["Roughness"].default_value = 0.5, 0.3
    cube = add_primitive("primitive_cube_add", "Glow", 3, (1.6, 0.5, 0.6), size=1.2)
    cube.rtcore.primitive = "MESH"
    glow = principled("GlowMat", (0.2, 0.5, 0.8), **{"Specular IOR Level": 0.0})
    emission = next(n for n in glow.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    emission.inputs["Emission Color"].default_value = (1.0, 0.6, 0.2, 1.0)
    emission.inputs["Emission Strength"].default_value = 2.0
    cube.data.materials.append(glow)
    add_light(fresh_scene, "SUN", (0, 0, 5), (0.4, 0.6, 0.0), energy=3.0, angle=math.radians(8))
    passes = tuple(LIGHT_PASS_FLAGS)
    cy = cycles_passes(fresh_scene, passes=passes)
    rt = rtcore_passes(addon, fresh_scene, passes=passes)
    inside = interior(cy["index"]) & (rt["index"] == cy["index"])
    for name in passes:
        for index in (1, 2, 3):
            mask = inside & (cy["index"] == index)
            if cy[name][mask].mean() > 1e-3 or rt[name][mask].mean() > 1e-3:
                compare_means(rt[name].astype(np.float64), cy[name][..., :3].astype(np.float64), mask,
                              f"{name} object {index}")
    sky = interior(cy["index"]) & (cy["index"] == 0) & (rt["index"] == 0)
    compare_means(rt["env"], cy["env"][..., :3], sky, "env of the sky", bound=0.005)


def test_the_export_reads_film_transparency_visibility_and_the_world_texture(fresh_scene, addon):
    """What path mode takes from the file: film transparency, ray visibility, the world texture, Filter Glossy."""
    textured_world(fresh_scene)
    lamp = add_light(fresh_scene, "AREA", (0, 0, 4), (0, 0, 0), energy=10.0, size=1.0)
    lamp.visible_glossy = False
    fresh_scene.render.film_transparent = True
    fresh_scene.cycles.blur_glossy = 0.5
    fresh_scene.world.light_settings.distance = 3.0
    rt_scene, _, report = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    world, light = rt_scene.world, rt_scene.lights[0]
    assert world.film_transparent and world.ao_distance == pytest.approx(3.0) and world.strength == 1.5
    assert world.texture is not None and world.texture.projection == "EQUIRECTANGULAR"
    assert world.texture.image.pixels.shape == (48, 96, 4)
    assert light.visible_camera and light.visible_diffuse and not light.visible_glossy
    assert world.blur_glossy == pytest.approx(0.5)  # the file's Filter Glossy, traced (rtcore.bsdf.sampling.blurred)
    assert not any("Filter Glossy" in line for line in report.lines())


def test_f12_fills_the_light_passes_the_view_layer_asks_for(fresh_scene, addon):
    """The rtcore engine's Render Result holds DiffDir, Env and AO when the view layer asks, the
    same images rtcore.render makes of the exported scene."""
    from rtcore.io.images import read_exr

    floor_and_ball(fresh_scene, world=(0.3, 0.4, 0.5))
    fresh_scene.rtcore.mode, fresh_scene.rtcore.samples, fresh_scene.rtcore.workers = "PATH", 4, 1
    layer = fresh_scene.view_layers[0]
    for flag in ("use_pass_diffuse_direct", "use_pass_environment", "use_pass_ambient_occlusion",
                 "use_pass_diffuse_color"):
        setattr(layer, flag, True)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "f12.exr"
        exr_output(fresh_scene, path)
        bpy.ops.render.render(write_still=False)
        bpy.data.images["Render Result"].save_render(filepath=str(path), scene=fresh_scene)
        f12 = read_exr(path, layer=layer.name)
    rt = rtcore_passes(addon, fresh_scene, samples=4, passes=("diffdir", "env", "ao", "diffcol"))
    for name in ("diffdir", "env", "ao", "diffcol"):
        assert name in f12, sorted(f12)
        np.testing.assert_allclose(f12[name][..., :3], rt[name], atol=1e-4, err_msg=name)


# -- emitting meshes as lights ------------------------------------------------------------------


def test_an_emitting_mesh_lights_the_scene_as_cycles(fresh_scene, addon):
    """A panel with an Emission material (no light object, a black world) lights the ball and the
    floor: rtcore samples it as a light (rtcore.mesh_lights) as Cycles samples its emitting triangles."""
    floor_and_ball(fresh_scene, world=(0.0, 0.0, 0.0))
    panel = add_primitive("primitive_plane_add", "Panel", 3, (1.5, 1.0, 2.5), size=1.2)
    panel.rotation_euler = (math.radians(150), 0.0, math.radians(20))
    glow = bpy.data.materials.new("Glow")
    if bpy.app.version < (5, 0, 0):
        glow.use_nodes = True
    nodes = glow.node_tree.nodes
    for node in list(nodes):
        if node.type != "OUTPUT_MATERIAL":
            nodes.remove(node)
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (1.0, 0.8, 0.6, 1.0)
    emission.inputs["Strength"].default_value = 12.0
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    glow.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    panel.data.materials.append(glow)
    panel.rtcore.primitive = "MESH"
    rt_scene, _, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    import importlib

    mesh_lights = importlib.import_module(f"{addon.core.rtcore.__name__}.mesh_lights")
    assert mesh_lights.of(rt_scene) is not None  # the panel is sampled as a light
    cy = cycles_passes(fresh_scene)
    rt = rtcore_passes(addon, fresh_scene)
    rt_rgb, cy_rgb = rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)
    inside = interior(cy["index"]) & (rt["index"] == cy["index"])
    for index in (1, 2, 3):
        mask = inside & (cy["index"] == index)
        if mask.sum() > 10:
            compare_means(rt_rgb, cy_rgb, mask, f"object {index}")
