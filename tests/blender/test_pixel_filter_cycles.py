"""Path mode's pixel filter against Cycles: a sharp edge as each filter blurs it.

An emissive half-plane (white, strength 1) on a black world seen by an orthographic camera one
unit per pixel, its edge on a column boundary; no bounces. Each column's value averaged over the
rows is the share of its camera samples that fall on the plane: the filter's integral up to the
edge. Cycles renders it with the file's Pixel Filter (Blackman-Harris 1.5 px, Blender's default,
and Gaussian 1.5 px) and rtcore's path mode with the filter the add-on read: each column within
0.015 plus four standard errors, while rtcore with a 1 px box (what path mode drew before)
misses the Blackman-Harris edge by far more. Measured (bpy 4.5 and 5.3 alike, the columns
either side of the edge, Cycles 256 / rtcore 64 samples): Blackman-Harris 0.881 / 0.117 and
0.882 / 0.120 (the filter's own 0.881 / 0.119); Gaussian 0.909 / 0.090 and 0.907 / 0.089; the
box 1 / 0.
"""

import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import exr_output  # noqa: E402

WIDTH, HEIGHT = 64, 16
CYCLES_SAMPLES = 256
RTCORE_SAMPLES = 64
EDGE = 0.0  # the edge: the boundary of columns WIDTH // 2 - 1 and WIDTH // 2


def _edge_scene(scene):
    from .scenes import add_camera, add_primitive

    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = WIDTH, HEIGHT, 100
    add_camera(scene, location=(0.0, 0.0, 10.0), rotation=(0.0, 0.0, 0.0), type="ORTHO", ortho_scale=float(WIDTH))
    plane = add_primitive("primitive_plane_add", "Glow", 1, (EDGE - WIDTH / 2, 0.0, 0.0), size=float(WIDTH))
    mat = bpy.data.materials.new("Glow")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    emission, output = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeOutputMaterial")
    emission.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    emission.inputs["Strength"].default_value = 1.0
    mat.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    plane.data.materials.append(mat)
    world = bpy.data.worlds.new("Black")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    scene.world = world


def _cycles_profile(scene):
    """Cycles' Combined, averaged over the rows: (WIDTH,) and its standard errors."""
    from rtcore.io.images import read_exr

    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_adaptive_sampling, c.use_denoising = "CPU", CYCLES_SAMPLES, False, False
    c.seed, c.use_animated_seed, c.max_bounces = 0, False, 0
    scene.render.threads_mode, scene.render.threads = "FIXED", 2
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cycles.exr"
        exr_output(scene, path)
        bpy.ops.render.render(write_still=False)
        bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
        combined = read_exr(path, layer=scene.view_layers[0].name)["combined"][..., :3].mean(axis=2)
    scene.render.engine = "RTCORE"
    return combined.mean(axis=0), combined.std(axis=0) / np.sqrt(HEIGHT)


def _rtcore_profile(addon, filter_=None):
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    if filter_ is not None:
        rt_scene.world.pixel_filter, rt_scene.world.filter_width = filter_
    world = rt_scene.world
    out = rtcore.render(rt_scene, camera, passes=("combined",), mode="path", samples=RTCORE_SAMPLES,
                        bounces=(0, 0, 0, 0))
    combined = out["combined"][..., :3].astype(np.float64).mean(axis=2)
    return (world.pixel_filter, world.filter_width), combined.mean(axis=0), combined.std(axis=0) / np.sqrt(HEIGHT)


@pytest.mark.parametrize("kind", ["BLACKMAN_HARRIS", "GAUSSIAN"])
def test_path_mode_blurs_an_edge_as_cycles_pixel_filter(fresh_scene, addon, kind):
    _edge_scene(fresh_scene)
    fresh_scene.cycles.pixel_filter_type, fresh_scene.cycles.filter_width = kind, 1.5
    read, rt, rt_noise = _rtcore_profile(addon)
    assert read == (kind, 1.5)
    cy, cy_noise = _cycles_profile(fresh_scene)
    _, box, _ = _rtcore_profile(addon, ("BOX", 1.0))
    near = slice(WIDTH // 2 - 4, WIDTH // 2 + 5)
    print(f"{kind}: columns {near.start}..{near.stop - 1}\n  cycles {np.round(cy[near], 3)}\n"
          f"  rtcore {np.round(rt[near], 3)}\n  box    {np.round(box[near], 3)}")
    bound = 0.015 + 4 * np.hypot(rt_noise, cy_noise)
    assert np.all(np.abs(rt - cy) <= bound), np.abs(rt - cy).max()
    assert cy[0] > 0.99 and cy[-1] < 0.01  # the plane on the left, the world on the right
    if kind == "BLACKMAN_HARRIS":
        assert np.abs(box - cy).max() > 0.05 + bound.max()  # the 1 px box is another picture
