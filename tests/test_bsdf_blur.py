"""Cycles' Filter Glossy (rtcore.bsdf.sampling.blurred) and the file's value reaching path mode.

Cycles (``kernel/integrator/surface_shader.h``, ``surface_shader_prepare_closures``;
``filter_glossy = 1 / blur_glossy``): after bounces whose least density is ``min_ray_pdf``,
``blur_pdf = min_ray_pdf / blur_glossy``; where it is below 1 every BSDF's GGX alpha is raised
to at least ``sqrt(1 − blur_pdf) / 2``. Camera rays (``min_ray_pdf`` infinite) are never
blurred; ``blur_glossy = 0`` turns it off."""

import numpy as np
import pytest

from rtcore import Camera, Light, Plane, Scene, Sphere, World, materials, render, scenefile
from rtcore.bsdf import closures as c
from rtcore.bsdf import sampling


def table():
    """Three hits, each with a mirror-like reflection (alpha 0.01), a glass and a diffuse lobe."""
    n = 3
    mu = np.ones(n)
    found = c.add(c.add(c.glossy(np.full((n, 3), 0.8), np.full(n, 0.1), mu),
                        c.glass(np.ones((n, 3)), np.full(n, 0.1), np.full(n, 1.5), mu, np.zeros(n, bool))),
                  c.diffuse(np.full((n, 3), 0.5)))
    return sampling.LobeTable.of(n, [(np.arange(n), found)])


@pytest.mark.parametrize("blur", [1.0, 0.5, 2.0])
def test_glossy_and_glass_lobes_are_blurred_as_cycles_blurs_them(blur):
    min_pdf = np.array([np.inf, 0.25, 3.0])  # a camera ray, after a diffuse bounce, after a sharp one
    before = table()
    after = sampling.blurred(table(), min_pdf, blur)
    p = min_pdf[before.row] / blur
    want = np.where(p < 1, np.sqrt(np.maximum(1 - p, 0)) / 2, 0.0)
    glossy = before.kind != sampling.KINDS.index("diffuse")
    np.testing.assert_allclose(after.alpha[glossy], np.maximum(before.alpha, want)[glossy])
    np.testing.assert_array_equal(after.alpha[~glossy], before.alpha[~glossy])
    # The camera ray's lobes are as they were; after the diffuse bounce they are rougher
    assert (after.alpha[(before.row == 0) & glossy] == before.alpha[(before.row == 0) & glossy]).all()
    assert (after.alpha[(before.row == 1) & glossy] > before.alpha[(before.row == 1) & glossy]).all()


def test_filter_glossy_off_leaves_every_lobe():
    np.testing.assert_array_equal(sampling.blurred(table(), np.zeros(3), 0.0).alpha, table().alpha)


def mirror_scene(blur_glossy):
    """A mirror ball over a diffuse floor, lit by a small sun: the floor sees the sun in the ball."""
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1, material="mirror")
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2, material="grey")
    scene.materials["mirror"] = materials.Glossy(materials.Constant((0.9, 0.9, 0.9)), materials.Constant(0.02))
    scene.materials["grey"] = materials.Diffuse(materials.Constant((0.5, 0.5, 0.5)))
    sun = np.eye(4)
    sun[:3, :3] = [[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]]
    scene.lights.append(Light(kind="sun", energy=3.0, matrix=sun))
    scene.world = World(color=(0.05, 0.05, 0.05), blur_glossy=blur_glossy)
    camera = Camera.look_at(eye=(0, -6, 3), target=(0, 0, 0.5), up=(0, 0, 1), fov_deg=50, width=16, height=12)
    return scene, camera


def test_the_worlds_filter_glossy_reaches_path_mode_and_the_scene_file(tmp_path):
    """The same seed and samples: Filter Glossy 1 (Cycles' default) is the default image, 0 and 1
    differ (the floor's light through the ball), and a scene file keeps the value."""
    images = {b: render(*mirror_scene(b), ("combined",), mode="path", samples=4)["combined"] for b in (0.0, 1.0)}
    default = render(*mirror_scene(World().blur_glossy), ("combined",), mode="path", samples=4)["combined"]
    np.testing.assert_array_equal(default, images[1.0])
    assert np.abs(images[0.0] - images[1.0]).max() > 1e-3
    path = scenefile.save(mirror_scene(0.25)[0], tmp_path / "scene.json", mirror_scene(0.25)[1])
    assert scenefile.load(path)[0].world.blur_glossy == 0.25
