"""Trace mode's fast paths against their slow twins: the same images and shadow verdicts, ray for ray.

Shadow rays that take the traversal go in one :meth:`Scene.occluded` call for all lights of a
bounce (:data:`rtcore.shade.BATCH_SHADOW_RAYS`); the twin calls once per light.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import shade
from rtcore.rays import TraceOptions
from rtcore.render import render
from rtcore.scene import Light, Scene
from tests.scenes_random import random_scene


def _lit_scene(seed: int):
    """A random scene (every kind of object, mirrors and glass) under every kind of light: hard and
    soft point, spot, area, hard and soft sun, one casting no shadow, the world lighting surfaces."""
    scene, camera = random_scene(seed, 36, 27)
    M = np.eye(4)
    M[:3, 3] = (1.0, -2.0, 6.0)
    tilted = np.eye(4)
    tilted[:3, :3] = np.linalg.qr(np.array([[1.0, 0.2, 0.3], [0.1, 1.0, -0.4], [0.2, 0.3, 1.0]]))[0]
    tilted[:3, 3] = (0.0, 0.0, 7.0)
    scene.lights += [
        Light("spot", name="spot", energy=800.0, matrix=M, spot_size=1.2),
        Light("sun", name="hard sun", energy=2.0, matrix=tilted),
        Light("sun", name="soft sun", energy=1.5, matrix=tilted, angle=0.05),
        Light("point", name="no shadow", energy=300.0, matrix=M, size=0.2, cast_shadow=False),
    ]
    scene.world.lights_surfaces = True
    return scene, camera


def _trace(scene, camera, shadow_rays: str, batched: bool, monkeypatch):
    monkeypatch.setattr(shade, "BATCH_SHADOW_RAYS", batched)
    return render(scene, camera, ("combined",), mode="trace", max_depth=2, samples=2,
                   options=TraceOptions(shadow_rays=shadow_rays), workers=1, tile_size=16)["combined"]


@pytest.mark.parametrize("shadow_rays", ["auto", "traverse", "light-buffer"])
@pytest.mark.parametrize("seed", [3, 11])
def test_batched_shadow_rays_give_the_same_image(seed, shadow_rays, monkeypatch):
    scene, camera = _lit_scene(seed)
    fast = _trace(scene, camera, shadow_rays, True, monkeypatch)
    slow = _trace(scene, camera, shadow_rays, False, monkeypatch)
    assert fast[..., 3].any() and np.ptp(fast[..., :3]) > 0
    np.testing.assert_array_equal(fast, slow)


def _verdicts(scene, rays, batched: bool, monkeypatch, shadow_rays="auto"):
    """Per light of every bounce: (light name, rows, visible) as trace's record keeps them."""
    monkeypatch.setattr(shade, "BATCH_SHADOW_RAYS", batched)
    record: list = []
    shade.trace(scene, rays, TraceOptions(shadow_rays=shadow_rays), max_depth=3, record=record,
                rng=np.random.default_rng(5))
    return [(entry["light"].name, entry["rows"], entry["visible"]) for step in record for entry in step["lights"]]


@pytest.mark.parametrize("seed", [3, 11, 23])
def test_batched_shadow_verdicts_equal_one_call_per_light_ray_for_ray(seed, monkeypatch):
    scene, camera = _lit_scene(seed)
    rays = camera.rays()
    fast = _verdicts(scene, rays, True, monkeypatch)
    slow = _verdicts(scene, rays, False, monkeypatch)
    assert [f[0] for f in fast] == [s[0] for s in slow]
    assert sum(f[2].sum() for f in fast) > 0 and sum((~f[2]).sum() for f in fast) > 0  # lit and shadowed rays
    for (name, rows_f, vis_f), (_, rows_s, vis_s) in zip(fast, slow):
        np.testing.assert_array_equal(rows_f, rows_s, err_msg=name)
        np.testing.assert_array_equal(vis_f, vis_s, err_msg=name)


def test_the_traversal_gets_one_call_a_bounce_for_all_lights(monkeypatch):
    scene, camera = _lit_scene(3)
    rays = camera.rays()
    calls = []
    occluded = Scene.occluded

    def counted(self, rays, options=TraceOptions(), **kw):
        calls.append(len(rays))
        return occluded(self, rays, options, **kw)

    monkeypatch.setattr(Scene, "occluded", counted)
    monkeypatch.setattr(shade, "BATCH_SHADOW_RAYS", True)
    record: list = []
    shade.trace(scene, rays, TraceOptions(shadow_rays="traverse"), max_depth=2, record=record,
                rng=np.random.default_rng(5))
    shadowed = [entry for step in record for entry in step["lights"] if getattr(entry["light"], "cast_shadow", True)]
    bounces = sum(1 for step in record if step["lights"])
    assert len(calls) == bounces < len(shadowed)
    assert sum(calls) == sum(len(entry["rows"]) for entry in shadowed)
