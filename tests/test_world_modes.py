"""The world's node graph in every mode: what the camera sees of it and what it lights with.

A world whose Light Path "Is Camera Ray" mixes two Backgrounds (the camera sees grey-blue, the
light is a white strength 2) over a mirror ball and a white diffuse ball:
- cast, trace, path and forward modes show the camera's colour where the primary rays escape;
- the mirror (trace, path) shows the lighting colour, not the camera's;
- a white diffuse ball lit by the world alone (trace with ``lights_surfaces``, path) reads the
  lighting colour's 2: a furnace (a convex white ball under a uniform world shows the world's
  radiance).
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import Camera, Scene, Sphere, World, materials, render
from rtcore.world import nodes as wn

SEEN, LIGHT = (0.2, 0.3, 0.5), 2.0


def camera_mix_world(lights_surfaces=True) -> World:
    light, seen = wn.Background((1.0, 1.0, 1.0), LIGHT), wn.Background(SEEN, 1.0)
    graph = wn.MixShader(wn.Socket(wn.LightPath(), "Is Camera Ray"), light, seen)
    return World(color=(0.0, 0.0, 0.0), texture=graph, lights_surfaces=lights_surfaces)


def scene_of(material) -> tuple[Scene, Camera]:
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball", index=1, material="m")
    scene.materials["m"] = material
    scene.world = camera_mix_world()
    camera = Camera.look_at(eye=(0, -4, 0), target=(0, 0, 0), up=(0, 0, 1), fov_deg=40, width=16, height=16)
    return scene, camera


def inner(mask):
    """The pixels of ``mask`` (H, W) whose four neighbours are in it too (no pixel shared with the sky)."""
    m = np.pad(mask, 1)
    return mask & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]


@pytest.mark.parametrize("mode", ["cast", "trace", "path", "forward"])
def test_the_camera_sees_its_own_colour(mode):
    scene, camera = scene_of(materials.Diffuse(materials.Constant((1.0, 1.0, 1.0))))
    extra = {"photons": 1000} if mode == "forward" else {}
    out = render(scene, camera, ("combined", "index"), mode=mode, samples=1, **extra)
    sky = out["index"] == 0
    assert sky.sum() > 50
    assert np.allclose(out["combined"][sky][:, :3], SEEN, atol=1e-6)


@pytest.mark.parametrize("mode", ["trace", "path"])
def test_a_mirror_shows_the_lighting_colour(mode):
    mirror = materials.Principled(base_color=materials.Constant((1.0, 1.0, 1.0)), metallic=materials.Constant(1.0),
                                  roughness=materials.Constant(0.0))
    scene, camera = scene_of(mirror)
    out = render(scene, camera, ("combined", "index"), mode=mode, samples=4)
    ball = inner(out["index"] == 1)
    rim = out["combined"][ball][:, :3].mean(axis=0)
    print(f"{mode}: the mirror ball's mean {rim}")
    # Cycles' F82 metal at white base is white at every angle: the ball shows the light's 2 everywhere
    assert np.allclose(rim, LIGHT, rtol=0.02)


@pytest.mark.parametrize("mode", ["trace", "path"])
def test_a_white_ball_is_lit_by_the_lighting_colour(mode):
    scene, camera = scene_of(materials.Diffuse(materials.Constant((1.0, 1.0, 1.0))))
    out = render(scene, camera, ("combined", "index"), mode=mode, samples=64, bounces=(8, 8, 8, 8))
    ball = inner(out["index"] == 1)
    value = out["combined"][ball][:, :3].astype(np.float64)
    print(f"{mode}: the white ball's mean {value.mean(axis=0)} (a furnace of {LIGHT})")
    assert abs(value.mean() - LIGHT) < 0.03 * LIGHT
