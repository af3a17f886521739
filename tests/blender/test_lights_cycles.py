"""Trace mode's direct light against Cycles' (issue 11, must-show 2 and 3).

Each scene (a floor, a cube and a sphere of Lambertian Principled materials with
Specular IOR Level 0) is lit by one light type, or by a uniform world only.
Cycles renders Combined with max bounces 0 (direct light only) at 1024 samples,
a 1 px box filter and no denoising; rtcore traces the exported scene at 256
samples. Every object's mean radiance must be within 2% of Cycles', and after
a 5x5 box blur 95% of the pixels within 3% of Cycles' value (or within
:data:`DARK` of it in the darkest pixels, a spot cone's tail, where 3% is far
below any display's step).
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, exr_output, principled  # noqa: E402

CYCLES_SAMPLES = 1024
RTCORE_SAMPLES = 256
#: Differences below this (linear radiance, a quarter of 1/255) count as within 3% in the darkest pixels
DARK = 1e-3


def lit_scene(scene, light_type=None, **settings):
    """The three objects, a camera, and one light of ``light_type`` (None: the world only)."""
    add_camera(scene)
    sphere = add_primitive("primitive_uv_sphere_add", "Ball", 1, (-1.5, 0.0, 1.0), radius=1.0, segments=48,
                           ring_count=24)
    bpy.ops.object.shade_smooth()
    cube = add_primitive("primitive_cube_add", "Crate", 2, (1.6, 0.5, 0.75), size=1.5)
    floor = add_primitive("primitive_plane_add", "Floor", 3, (0.0, 0.0, 0.0), size=14.0)
    for obj, color in ((sphere, (0.8, 0.3, 0.2)), (cube, (0.2, 0.5, 0.8)), (floor, (0.7, 0.7, 0.7))):
        obj.data.materials.append(principled(obj.name + "Mat", color, **{"Specular IOR Level": 0.0}))
        obj.rtcore.primitive = "MESH"  # the triangles Cycles traces (no larger analytic sphere)
    world = bpy.data.worlds.new("World")
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.3, 0.4, 0.5, 1.0) if light_type is None else (0, 0, 0, 1)
    background.inputs["Strength"].default_value = 1.0
    if light_type is None:
        return None
    light = bpy.data.lights.new("Lamp", light_type)
    for key, value in settings.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new("Lamp", light)
    obj.location = (2.5, -3.0, 5.0)
    direction = -np.array(obj.location) / np.linalg.norm(obj.location) + (0, 0, 0)
    obj.rotation_euler = _aim(direction)
    scene.collection.objects.link(obj)
    return light


def _aim(direction):
    """Euler angles turning the light's −Z towards ``direction``."""
    from mathutils import Vector

    return Vector(direction).to_track_quat("-Z", "Y").to_euler()


def cycles_combined(scene, tmp: Path, samples=CYCLES_SAMPLES, max_bounces=0):
    """Cycles' linear Combined (H, W, 3) and IndexOB (H, W), direct light only (or up to ``max_bounces``)."""
    from rtcore.io.images import read_exr

    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_adaptive_sampling, c.use_denoising = "CPU", samples, False, False
    c.seed, c.use_animated_seed = 0, False
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    c.max_bounces = max_bounces
    scene.render.threads_mode, scene.render.threads = "FIXED", 2
    scene.view_layers[0].use_pass_object_index = True
    path = tmp / "cycles.exr"
    exr_output(scene, path)
    bpy.ops.render.render(write_still=False)
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    passes = read_exr(path, layer=scene.view_layers[0].name)
    scene.render.engine = "RTCORE"
    return passes["combined"][..., :3].astype(np.float64), np.rint(passes["index"]).astype(int)


def rtcore_combined(addon, scene, samples=RTCORE_SAMPLES):
    rtcore = addon.core.rtcore
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rt_scene, camera, _ = addon.exporter.export_scene(depsgraph, visibility="RENDER")
    out = rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="trace", samples=samples, max_depth=0)
    return out["combined"][..., :3].astype(np.float64), out["index"], rt_scene


def box_blur(image, k=5):
    """Mean over k x k windows (edges padded by reflection)."""
    pad = k // 2
    padded = np.pad(image, ((pad, pad), (pad, pad), (0, 0)), mode="reflect")
    c = np.cumsum(np.cumsum(padded, axis=0), axis=1)
    c = np.pad(c, ((1, 0), (1, 0), (0, 0)))
    return (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) / (k * k)


def agreement(rt, rt_index, cy, cy_index):
    """(worst object mean's relative error, fraction of blurred pixels within 3%)."""
    interior = (rt_index == cy_index)
    for axis in (0, 1):
        for shift in (1, -1):
            interior &= np.roll(rt_index, shift, axis) == rt_index
    worst = 0.0
    for index in np.unique(cy_index[cy_index > 0]):
        mask = interior & (cy_index == index)
        if mask.sum() < 30:
            continue
        a, b = rt[mask].mean(axis=0), cy[mask].mean(axis=0)
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(b, 1e-3 * b.max() + 1e-12))))
    A, B = box_blur(rt), box_blur(cy)
    within = np.abs(A - B) <= np.maximum(0.03 * B, DARK)
    return worst, float(within.all(axis=-1).mean())


LIGHTS = {
    "point": ("POINT", dict(energy=1500.0, shadow_soft_size=0.5)),
    "point_sphere": ("POINT", dict(energy=1500.0, shadow_soft_size=0.6, use_soft_falloff=False)),
    "spot": ("SPOT", dict(energy=3000.0, shadow_soft_size=0.3, spot_size=math.radians(40), spot_blend=0.4)),
    "area_square": ("AREA", dict(energy=1500.0, shape="SQUARE", size=1.5)),
    "area_rectangle": ("AREA", dict(energy=1500.0, shape="RECTANGLE", size=2.0, size_y=0.7)),
    "area_disk": ("AREA", dict(energy=1500.0, shape="DISK", size=1.5)),
    "area_ellipse": ("AREA", dict(energy=1500.0, shape="ELLIPSE", size=2.0, size_y=0.8)),
    "sun": ("SUN", dict(energy=3.0, angle=math.radians(8))),
    "world": (None, {}),
}


@pytest.mark.parametrize("case", list(LIGHTS))
def test_direct_light_matches_cycles(fresh_scene, addon, case):
    light_type, settings = LIGHTS[case]
    lit_scene(fresh_scene, light_type, **settings)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp))
    rt, rt_index, _ = rtcore_combined(addon, fresh_scene)
    worst, within = agreement(rt, rt_index, cy, cy_index)
    print(f"{case}: worst object mean {worst:.4f}, blurred pixels within 3%: {within:.4f}")
    assert worst <= 0.02, case
    assert within >= 0.95, case



def test_a_light_coloured_by_its_emission_node_matches_cycles(fresh_scene, addon):
    """Must-show 3: a white point light whose node tree's Emission is red lights the scene red."""
    light = lit_scene(fresh_scene, "POINT", energy=1500.0, shadow_soft_size=0.3)
    if light.node_tree is None:  # (a light's use_nodes is off by default up to 5.0; deprecated, always on, in 5.3)
        light.use_nodes = True
    emission = next(n for n in light.node_tree.nodes if n.type == "EMISSION")
    emission.inputs["Color"].default_value = (1.0, 0.05, 0.02, 1.0)
    emission.inputs["Strength"].default_value = 1.5
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), samples=256)
    rt, rt_index, _ = rtcore_combined(addon, fresh_scene, samples=64)
    worst, within = agreement(rt, rt_index, cy, cy_index)
    floor = cy[cy_index == 3].mean(axis=0)
    print(f"emission node: worst object mean {worst:.4f}, within {within:.4f}, floor {floor}")
    assert floor[0] > 10 * floor[1]  # red, as Cycles shows it
    assert worst <= 0.02


@pytest.mark.parametrize("light_type, settings", [
    ("POINT", dict(energy=300.0, shadow_soft_size=0.4, normalize=False, exposure=0.5)),
    ("AREA", dict(energy=200.0, shape="RECTANGLE", size=1.5, size_y=0.8, normalize=False)),
    ("POINT", dict(energy=1500.0, shadow_soft_size=0.4, use_temperature=True, temperature=3200.0)),
    ("POINT", dict(energy=1500.0, shadow_soft_size=0.4, use_shadow=False)),
])
def test_exposure_normalize_and_temperature_as_cycles(fresh_scene, addon, light_type, settings):
    if not all(k in bpy.types.Light.bl_rna.properties or k in ("energy", "shadow_soft_size", "shape", "size", "size_y")
               for k in settings):
        pytest.skip("this Blender's lights lack one of the settings")
    light = lit_scene(fresh_scene, light_type, **settings)
    assert all(getattr(light, k) == pytest.approx(v) if isinstance(v, float) else getattr(light, k) == v
               for k, v in settings.items())
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), samples=256)
    rt, rt_index, _ = rtcore_combined(addon, fresh_scene, samples=64)
    worst, _ = agreement(rt, rt_index, cy, cy_index)
    print(f"{light_type} {settings}: worst object mean {worst:.4f}")
    assert worst <= 0.02


def test_what_rtcore_lights_differently_is_reported(fresh_scene, addon):
    lit_scene(fresh_scene, "AREA", energy=100.0, spread=math.radians(90))
    shadowless = bpy.data.objects.new("Shadowless", bpy.data.lights.new("Shadowless", "POINT"))
    shadowless.data.use_shadow = False
    portal = bpy.data.objects.new("Portal", bpy.data.lights.new("Portal", "AREA"))
    portal.data.cycles.is_portal = True
    for obj in (shadowless, portal):
        fresh_scene.collection.objects.link(obj)
    rt_scene, _, report = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    lines = report.lines()
    assert any("Lamp" in line and "spread 90°" in line for line in lines), lines
    assert any("Portal" in line and "portal" in line for line in lines), lines
    assert sorted(light.name for light in rt_scene.lights) == ["Lamp", "Shadowless"]
    assert [light.cast_shadow for light in sorted(rt_scene.lights, key=lambda x: x.name)] == [True, False]


def test_point_light_and_mirror_stay_exact(fresh_scene, addon):
    """Must-show 2's exact cases: a point light of radius 0 and a perfect mirror (a Glossy BSDF of
    roughness 0), Cycles at its exact 1-sample recipe with one glossy bounce and no diffuse one,
    rtcore at the same sample position with max depth 1: 99% of pixels within 1/255."""
    import importlib

    lit_scene(fresh_scene, "POINT", energy=1500.0, shadow_soft_size=0.0)
    floor = bpy.data.objects["Floor"]
    mirror = bpy.data.materials.new("Mirror")
    if bpy.app.version < (5, 0, 0):
        mirror.use_nodes = True
    tree = mirror.node_tree
    for node in list(tree.nodes):
        if node.type != "OUTPUT_MATERIAL":
            tree.nodes.remove(node)
    glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Color"].default_value = (0.8, 0.7, 0.6, 1.0)
    glossy.inputs["Roughness"].default_value = 0.0
    tree.links.new(glossy.outputs[0], next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
    floor.data.materials[0] = mirror
    cycles = importlib.import_module(addon.__name__ + ".headless.cycles")
    bridge = importlib.import_module(addon.__name__ + ".headless.bridge")
    from rtcore.io.images import read_exr

    cycles.configure_cycles(fresh_scene, fresh_scene.camera, threads=2)
    c = fresh_scene.cycles
    c.max_bounces, c.diffuse_bounces, c.glossy_bounces, c.transmission_bounces = 1, 0, 1, 0
    c.caustics_reflective = c.caustics_refractive = True
    with tempfile.TemporaryDirectory() as tmp:
        bpy.ops.render.render(write_still=False)
        path = Path(tmp) / "cycles.exr"
        bpy.data.images["Render Result"].save_render(filepath=str(path), scene=fresh_scene)
        cy = read_exr(path, layer=fresh_scene.view_layers[0].name)["combined"][..., :3]
    fresh_scene.render.engine = "RTCORE"
    rt_scene, camera, _, _ = bridge.export_rtcore(fresh_scene.camera)
    out = addon.core.rtcore.render(rt_scene, camera, ("combined", "index"), mode="trace", max_depth=1)
    rt = out["combined"][..., :3]
    reflections = (out["index"] == 3) & (rt.max(axis=-1) > 0.01)
    assert reflections.sum() > 100  # the mirror floor shows the lit ball and crate
    close = (np.abs(rt - cy) <= 1 / 255).all(axis=-1)
    print(f"point light radius 0 and mirror: {close.mean():.4f} of pixels within 1/255")
    assert close.mean() >= 0.99
