"""Path mode's lights seen by rays, the world's texture, film transparency and the light passes (issue 20).

Closed forms used:
- An area light seen straight on shows its radiance ``P / (A π)``; from behind, nothing.
- Light sampling, BSDF sampling and their MIS estimate the same light (an area light, a
  point light's disk, a sphere light, a sun's disc): their means agree within noise.
- Textured furnace: a white diffuse ball under a world whose radiance is ``a + b·z`` reads
  ``a + (2/3)·b·N_z`` at normal ``N`` (the cosine-weighted mean of ``z`` over the hemisphere
  about ``N`` is ``(2/3) N_z``), the texture's cosine-weighted mean.
- The light passes split Combined: emission, world, and the light through the first
  scattering's diffuse and glossy parts add up to it in every pixel.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import Camera, Light, Plane, Scene, Sphere, World, materials, render
from rtcore import lights, path as path_mode, textures
from rtcore.rays import Rays, TraceOptions
from rtcore.world import EnvironmentTexture, equirectangular_uv, mirror_ball_uv, radiance


def _facing(location, towards):
    """A light's matrix at ``location`` whose −Z points along ``towards``."""
    z = -np.asarray(towards, float) / np.linalg.norm(towards)
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2], M[:3, 3] = x, np.cross(z, x), z, location
    return M


def _rays(camera):
    """One ray per pixel, row-major (the first sample's positions)."""
    H, W = camera.shape
    ys, xs = np.mgrid[0:H, 0:W]
    return camera.rays(xs.ravel() + 0.0, ys.ravel() + 0.0)


LIGHTS = {
    "area": dict(kind="area", energy=60.0, size=1.2, size_y=0.6, shape="RECTANGLE"),
    "ellipse": dict(kind="area", energy=60.0, size=1.2, size_y=0.6, shape="ELLIPSE"),
    "point_disk": dict(kind="point", energy=200.0, size=0.4),
    "point_sphere": dict(kind="point", energy=200.0, size=0.4, soft_falloff=False),
    "sun_disc": dict(kind="sun", energy=2.0, angle=np.radians(20)),
}


def lit_floor(case, size=20):
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1, material="m")
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2, material="m")
    scene.materials["m"] = materials.Material(base_color=(0.7, 0.7, 0.7), roughness=0.4)
    scene.lights.append(Light(matrix=_facing((1.5, -1.0, 3.0), (-1.5, 1.0, -2.5)), **LIGHTS[case]))
    scene.world = World(color=(0.0, 0.0, 0.0))
    camera = Camera.look_at(eye=(0, -7, 3), target=(0, 0, 0.5), up=(0, 0, 1), fov_deg=50, width=size, height=size)
    return scene, camera


@pytest.mark.parametrize("case", list(LIGHTS))
def test_light_sampling_bsdf_sampling_and_mis_agree_on_a_light_rays_can_hit(case):
    scene, camera = lit_floor(case)
    rays = _rays(camera)
    found = {}
    for strategy in path_mode.STRATEGIES:
        rng = np.random.default_rng(7)
        found[strategy] = np.mean([path_mode.trace_paths(scene, rays, TraceOptions(), rng=rng, strategy=strategy,
                                                         bounces=(1, 1, 1, 1))[:, :3] for _ in range(16)], axis=0)
    for strategy in ("nee", "bsdf"):
        diff = found[strategy] - found["mis"]
        stderr = diff.std() / np.sqrt(diff.size)
        assert abs(diff.mean()) < 4 * stderr + 1e-4 * found["mis"].mean(), (case, strategy, diff.mean(), stderr)
    assert found["mis"].mean() > 0.01


def test_the_camera_sees_an_area_lights_front_as_its_radiance_and_not_its_back():
    scene = Scene()
    light = Light(kind="area", energy=50.0, size=2.0, size_y=1.0, shape="RECTANGLE", color=(1.0, 0.5, 0.25),
                  matrix=_facing((0.0, 0.0, 0.0), (0.0, -1.0, 0.0)))  # faces the camera at -Y
    scene.lights.append(light)
    scene.world = World(color=(0.0, 0.0, 0.0))
    camera = Camera.look_at(eye=(0, -6, 0), target=(0, 0, 0), up=(0, 0, 1), fov_deg=40, width=40, height=40)
    front = render(scene, camera, ("combined",), mode="path")["combined"]
    seen = front[..., 0] > 0
    expected = 50.0 / (2.0 * np.pi) * np.array([1.0, 0.5, 0.25])
    np.testing.assert_allclose(front[seen][:, :3], np.broadcast_to(expected, (seen.sum(), 3)), rtol=1e-6)
    # Its pixel footprint: a 2 x 1 rectangle at 6 m through a 40-degree view 40 pixels wide
    pixel = 2 * 6 * np.tan(np.radians(20)) / 40
    assert abs(seen.sum() - 2.0 / pixel**2) <= 2 * (2 + 1) / pixel + 4
    light.matrix = _facing((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert render(scene, camera, ("combined",), mode="path")["combined"][..., :3].max() == 0.0
    light.matrix, light.visible_camera = _facing((0.0, 0.0, 0.0), (0.0, -1.0, 0.0)), False
    assert render(scene, camera, ("combined",), mode="path")["combined"][..., :3].max() == 0.0


def test_a_light_hidden_from_diffuse_rays_lights_no_diffuse_surface():
    scene, camera = lit_floor("area")
    scene.materials["m"] = materials.Diffuse(materials.Constant((0.8, 0.8, 0.8)))
    lit = render(scene, camera, ("combined",), mode="path", samples=2)["combined"]
    scene.lights[0].visible_diffuse = False
    dark = render(scene, camera, ("combined",), mode="path", samples=2)["combined"]
    assert lit[..., :3].mean() > 0.01 and dark[..., :3].max() == 0.0


def gradient_world(a=0.3, b=0.6, height=1024):
    """A world of radiance ``a + b·z``: an equirectangular image whose rows hold it at their ``z``."""
    v = (np.arange(height) + 0.5) / height
    z = np.cos(np.pi * (1.0 - v))
    rows = (a + b * z)[:, None, None] * np.ones((height, 4, 3))
    return EnvironmentTexture(textures.ImageTexture(rows.astype(np.float32), "Linear", "REPEAT", "Linear", "grad"))


def test_textured_furnace_reads_the_textures_cosine_weighted_mean():
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball", index=1, material="white")
    scene.materials["white"] = materials.Diffuse(materials.Constant((1.0, 1.0, 1.0)))
    scene.world = World(color=(0.0, 0.0, 0.0), strength=1.0, texture=gradient_world())
    camera = Camera.look_at(eye=(0, -4, 0), target=(0, 0, 0), up=(0, 0, 1), fov_deg=35, width=24, height=24)
    out = render(scene, camera, ("combined", "index", "normal"), mode="path", samples=64, bounces=(64, 64, 64, 64))
    ball = out["index"] == 1
    expected = 0.3 + 0.6 * (2.0 / 3.0) * out["normal"][ball][:, 2]
    value = out["combined"][ball][:, 0].astype(np.float64)
    error = value - expected
    print(f"textured furnace: mean error {error.mean():+.5f} ± {error.std() / np.sqrt(error.size):.5f}, "
          f"per pixel rms {np.sqrt(np.mean(error**2)):.4f}")
    assert abs(error.mean()) < 4 * error.std() / np.sqrt(error.size) + 1e-3
    assert np.sqrt(np.mean(error**2)) < 0.05
    # The world seen directly: the texture's value along each ray
    sky = out["index"] == 0
    rays = _rays(camera)
    assert np.allclose(radiance(scene.world, rays.directions)[sky.ravel()][:, 0], 0.3 + 0.6 * rays.directions[sky.ravel(), 2],
                       atol=2e-3)


def test_environment_coordinates_are_cycles():
    # Equirectangular: -X at u 0 (and 1), +X at u 0.5, up at v 1, down at v 0
    D = np.array([[-1.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]])
    uv = equirectangular_uv(D)
    np.testing.assert_allclose(uv[:3, 0] % 1.0, [0.0, 0.5, 0.25], atol=1e-12)
    np.testing.assert_allclose(uv[3:, 1], [1.0, 0.0], atol=1e-12)
    # Mirror ball: the inverse of Cycles' mirrorball_to_direction (a ball seen along +Y)
    rng = np.random.default_rng(3)
    u, v = rng.random((2, 200)) * 0.8 + 0.1
    x, z = 2 * u - 1, 2 * v - 1
    keep = x * x + z * z < 0.95
    n = np.stack([x, -np.sqrt(np.maximum(1 - x * x - z * z, 0)), z], axis=1)[keep]
    incoming = np.array([0.0, -1.0, 0.0])
    direction = 2 * (n @ incoming)[:, None] * n - incoming
    np.testing.assert_allclose(mirror_ball_uv(direction), np.stack([u[keep], v[keep]], axis=1), atol=1e-9)


def test_film_transparency_leaves_the_world_out_and_counts_what_the_camera_saw():
    scene, camera = lit_floor("sun_disc")
    scene.objects.pop()  # no floor: the world behind the ball
    scene.world = World(color=(0.3, 0.4, 0.5), film_transparent=True)
    out = render(scene, camera, ("combined", "index"), mode="path", samples=1)  # (the index pass's rays)
    sky, ball = out["index"] == 0, out["index"] == 1
    assert np.all(out["combined"][sky] == 0.0)
    assert np.all(out["combined"][ball][:, 3] == 1.0)
    # Through a half Transparent ball (front and back: 1/4 passes) the alpha is 3/4
    scene.materials["m"] = materials.Mix(materials.Constant(0.5), materials.Diffuse(materials.Constant((0.5, 0.5, 0.5))),
                                         materials.Transparent(materials.Constant((1.0, 1.0, 1.0))))
    half = render(scene, camera, ("combined", "index"), mode="path", samples=64)
    index = half["index"]
    inner = (index == 1) & (np.roll(index, 1, 0) == 1) & (np.roll(index, -1, 0) == 1) & (np.roll(index, 1, 1) == 1) \
        & (np.roll(index, -1, 1) == 1)
    alpha = half["combined"][inner][:, 3]
    assert abs(alpha.mean() - 0.75) < 0.02, alpha.mean()
    scene.world.film_transparent = False
    assert np.all(render(scene, camera, ("combined",), mode="path")["combined"][..., 3] == 1.0)


def test_the_light_passes_add_up_to_combined():
    scene, camera = lit_floor("area")
    scene.materials["glow"] = materials.Material(base_color=(0.2, 0.5, 0.8), emission=(1.0, 0.5, 0.2),
                                                 emission_strength=1.5)
    scene.add(Sphere(center=(2, 1, 0.5), radius=0.5), name="glow", index=3, material="glow")
    scene.world = World(color=(0.2, 0.3, 0.4))
    rays = _rays(camera)
    parts = path_mode.Parts(len(rays))
    combined = path_mode.trace_paths(scene, rays, TraceOptions(), rng=np.random.default_rng(1), parts=parts)
    total = parts.emit + parts.env + sum(getattr(parts, c + s) for c in path_mode.CLASSES for s in ("dir", "ind"))
    np.testing.assert_allclose(total, combined[:, :3], rtol=1e-9, atol=1e-12)
    for name in ("emit", "env", "diffdir", "diffind", "glossdir", "glossind", "diffcol", "ao"):
        assert getattr(parts, name).max() > 0, name
    # Through the pass table: divided by the colours, as Cycles' film divides them
    out = render(scene, camera, ("combined", "diffdir", "diffcol", "emit", "ao"), mode="path", samples=2)
    assert out["ao"].max() <= 1.0 + 1e-12 and out["emit"][..., 0].max() > 1.0


def spot_world(height=64, width=128):
    """An equirectangular world, dim, with a small bright patch (a sun in an HDRI) and a tilt of it."""
    pixels = np.full((height, width, 3), 0.2, np.float32)
    pixels[44:48, 30:34] = 200.0
    theta = np.radians(30)
    mapping = np.eye(4)
    mapping[:2, :2] = [[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]
    return EnvironmentTexture(textures.ImageTexture(pixels, "Linear", "REPEAT", "Linear", "spot"), mapping=mapping)


def test_the_world_textures_sampling_density_is_what_it_draws():
    from rtcore.world import sampler

    found = sampler(World(texture=spot_world()))
    rng = np.random.default_rng(5)
    D, pdf = found.sample(rng.random((20000, 4)))
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(found.pdf(D), pdf, rtol=1e-9)
    # It integrates to 1 over the sphere (uniform directions, 4π times the mean density)
    u = rng.normal(size=(200000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert abs(4 * np.pi * found.pdf(u).mean() - 1.0) < 0.02
    # A third of the draws land where the patch shows above 100 (its density is spread over the 6 x 6
    # texels its bilinear light reaches), against 0.24% of the sphere's directions
    assert (radiance(World(texture=spot_world()), D)[:, 0] > 100).mean() > 0.3


def test_mis_nee_and_bsdf_agree_under_a_world_with_a_sun_in_it():
    scene, camera = lit_floor("area")
    scene.lights.clear()
    scene.world = World(texture=spot_world())
    rays = _rays(camera)
    found = {}
    for strategy in path_mode.STRATEGIES:
        rng = np.random.default_rng(11)
        found[strategy] = np.mean([path_mode.trace_paths(scene, rays, TraceOptions(), rng=rng, strategy=strategy,
                                                         bounces=(1, 1, 1, 1))[:, :3] for _ in range(32)], axis=0)
    floor_noise = {s: v.std() for s, v in found.items()}
    for strategy in ("nee", "bsdf"):
        diff = found[strategy] - found["mis"]
        stderr = diff.std() / np.sqrt(diff.size)
        assert abs(diff.mean()) < 4 * stderr + 1e-3 * found["mis"].mean(), (strategy, diff.mean(), stderr)
    print("spread per pixel", floor_noise)


def test_the_transmission_passes_hold_the_light_through_glass():
    """TransCol, TransDir and TransInd (Cycles' names): a glass ball over the lit floor sends its
    refracted light there, the passes still add up to Combined, and the render divides them by TransCol."""
    scene, camera = lit_floor("area")
    scene.materials["glass"] = materials.Glass(materials.Constant((0.9, 0.95, 1.0)), materials.Constant(1.45),
                                               materials.Constant(0.0))
    scene.add(Sphere(center=(-1.6, -2.5, 0.8), radius=0.8), name="glass", index=3, material="glass")
    scene.world = World(color=(0.2, 0.3, 0.4))
    rays = _rays(camera)
    parts = path_mode.Parts(len(rays))
    combined = path_mode.trace_paths(scene, rays, TraceOptions(), rng=np.random.default_rng(2), parts=parts)
    total = parts.emit + parts.env + sum(getattr(parts, c + s) for c in path_mode.CLASSES for s in ("dir", "ind"))
    np.testing.assert_allclose(total, combined[:, :3], rtol=1e-9, atol=1e-12)
    out = render(scene, camera, ("combined", "index", "transcol", "transdir", "transind", "glosscol"), mode="path",
                 samples=4)
    glass = out["index"] == 3
    assert glass.sum() > 15
    # The refraction part of the glass closure (its colour times 1 - Fresnel), none elsewhere
    assert np.all(out["transcol"][glass] <= np.array([0.9, 0.95, 1.0]) + 1e-9)
    assert out["transcol"][glass].mean() > 0.5 and np.all(out["transcol"][~glass & (out["index"] > 0)] == 0)
    assert out["transind"][glass].mean() > 0 and out["transdir"][~glass].max() == 0
    np.testing.assert_array_equal(out["transdir"][out["transcol"][..., 0] == 0], 0.0)
