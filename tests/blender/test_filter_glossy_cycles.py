"""Filter Glossy (the file's ``scene.cycles.blur_glossy``) in path mode against Cycles (issue 20).

A mirror ball (Glossy BSDF, roughness 0) beside a diffuse floor under an area light: the floor
sees the light through the ball (diffuse, then the mirror), which Filter Glossy blurs after the
diffuse bounce. Cycles at 256 samples, rtcore's path mode at 64, Filter Glossy 0 and 1 on both
sides (the file's value, read by the export): the floor's and the ball's means agree within 3% plus
4 standard errors at each setting. Measured (bpy 4.5, loaded machine): floor +1.3% at 0, +2.2% at 1.
This does not tell the settings apart: Cycles' floor differs by 1.7% between them (up to 8% in the
blocks where the light through the ball lands, within rtcore's noise at 64 samples); that the
value is read and applied is tests/test_bsdf_blur.py's."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .test_path_seen_cycles import add_light, compare_means, cycles_passes, floor_and_ball, interior, rtcore_passes  # noqa: E402,E501


def mirror_scene(scene):
    ball, floor, background = floor_and_ball(scene)
    mat = bpy.data.materials.new("Mirror")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    for n in [n for n in tree.nodes if n.type != "OUTPUT_MATERIAL"]:
        tree.nodes.remove(n)
    glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Roughness"].default_value = 0.0
    glossy.inputs["Color"].default_value = (0.9, 0.9, 0.9, 1.0)
    tree.links.new(glossy.outputs[0], next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
    ball.data.materials.clear()
    ball.data.materials.append(mat)
    add_light(scene, "AREA", (-3.5, -1.5, 3.0), (-1.2, 0.5, 1.0), energy=300.0, size=0.8).visible_camera = False


@pytest.mark.parametrize("blur", [0.0, 1.0])
def test_filter_glossy_as_cycles(fresh_scene, addon, blur):
    mirror_scene(fresh_scene)
    fresh_scene.cycles.blur_glossy = blur
    cy = cycles_passes(fresh_scene)
    rt = rtcore_passes(addon, fresh_scene)
    rt_rgb, cy_rgb = rt["combined"][..., :3].astype(np.float64), cy["combined"][..., :3].astype(np.float64)
    inside = interior(cy["index"]) & (rt["index"] == cy["index"])
    for index, name in ((1, "ball"), (2, "floor")):
        mask = inside & (cy["index"] == index)
        assert mask.sum() > 100
        compare_means(rt_rgb.mean(axis=-1), cy_rgb.mean(axis=-1), mask, f"Filter Glossy {blur:g}, {name}")
