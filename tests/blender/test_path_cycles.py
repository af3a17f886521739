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
    c = fresh_scene.cycles
    c.sample_clamp_direct, c.sample_clamp_indirect = 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_combined(fresh_scene, Path(tmp), CYCLES_SAMPLES, max_bounces=c.max_bounces)
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    out = rtcore.render(rt_scene, camera, passes=("combined", "index"), mode="path", samples=RTCORE_SAMPLES,
                        bounces=addon.settings.cycles_bounces(fresh_scene))
    rt, rt_index = out["combined"][..., :3].astype(np.float64), out["index"]
    # Direct light alone differs from Cycles' full picture: the test can tell indirect light apart
    direct = rtcore.render(rt_scene, camera, passes=("combined",), mode="path", samples=8, bounces=(0, 0, 0, 0))
    interior = rt_index == cy_index
    for axis in (0, 1):
        for shift in (1, -1):
            interior &= np.roll(rt_index, shift, axis) == rt_index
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
