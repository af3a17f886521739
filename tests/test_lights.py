"""Light sampling (rtcore.lights) against closed forms, and the world's light in trace mode."""

import math

import numpy as np
import pytest

from rtcore import Camera, Light, Material, Plane, Scene, Sphere, World, render
from rtcore import lights

BELOW = np.array([[0.0, 0.0, 0.0]])  # a point under a light at height H, facing it (N = +z)
H = 2.0


def light_at(kind, **kw):
    M = np.eye(4)
    M[2, 3] = H  # the light shines along its −Z, down to the origin
    return Light(kind, energy=100.0, matrix=M, **kw)


def estimate(light, n=200_000, seed=1):
    """Mean of factor · (N·L) at the origin (N = +z): the diffuse light per unit albedo over power."""
    rand = np.random.default_rng(seed).random((n, 2))
    L, _, factor = lights.sample(light, np.repeat(BELOW, n, axis=0), rand)
    return float(np.mean(factor * np.maximum(L[:, 2], 0.0)))


def test_point_light_of_radius_0_is_p_over_4pi_squared_d_squared():
    assert estimate(light_at("point")) == pytest.approx(1 / (4 * np.pi**2 * H**2), rel=1e-12)


@pytest.mark.parametrize("soft", [True, False])
def test_point_light_with_a_radius(soft):
    r = 0.8
    got = estimate(light_at("point", size=r, soft_falloff=soft))
    if soft:  # Cycles' facing disk of radiance P/(4π² r²): E/π = L · r² / (r² + H²)
        want = 1 / (4 * np.pi**2 * r * r) * r * r / (r * r + H * H)
    else:  # a sphere light lights as a point at its centre
        want = 1 / (4 * np.pi**2 * H**2)
    assert got == pytest.approx(want, rel=5e-3)


def test_disk_area_light_on_its_axis():
    r = 0.7
    got = estimate(light_at("area", size=2 * r, shape="DISK"))
    # Radiance P/(A π), A = π r²: E/π = L r² / (r² + H²)
    want = 1 / (np.pi * np.pi * r * r) * r * r / (r * r + H * H)
    assert got == pytest.approx(want, rel=5e-3)


def test_square_area_light_on_its_axis():
    a = 1.2
    got = estimate(light_at("area", size=a, shape="SQUARE"))
    # Form factor of 4 corner rectangles (a/2 × a/2 at height H): E/π = L · F, L = P / (a² π)
    A = a / 2 / H
    F = 4 * (1 / (2 * np.pi)) * 2 * A / np.sqrt(1 + A * A) * np.arctan(A / np.sqrt(1 + A * A))
    want = F / (a * a * np.pi)
    assert got == pytest.approx(want, rel=5e-3)


def test_area_light_sends_nothing_behind_it():
    light = light_at("area", size=1.0)
    L, _, factor = lights.sample(light, np.array([[0.0, 0.0, 2 * H]]), np.array([[0.3, 0.6]]))
    assert factor[0] == 0


def test_sun_with_an_angle_gives_its_strength_facing_it():
    got = estimate(light_at("sun", angle=math.radians(20)))
    assert got == pytest.approx(1 / np.pi, rel=1e-3)


def test_spot_falloff_is_cycles_smoothstep():
    light = light_at("spot", spot_size=math.radians(60), spot_blend=0.5)
    angles = np.radians(np.linspace(0, 40, 81))
    from_light = np.stack((np.sin(angles), np.zeros_like(angles), -np.cos(angles)), axis=1)
    got = lights.spot_attenuation(light, from_light)
    cos_half = math.cos(math.radians(30))
    for a, g in zip(angles, got):
        x = min(max((math.cos(a) - cos_half) / ((1 - cos_half) * 0.5), 0.0), 1.0)
        assert g == pytest.approx(x * x * (3 - 2 * x), abs=1e-12)


def test_strata_give_each_pixel_distinct_cells():
    corners, cell = lights.strata(16, 5, np.random.default_rng(0))
    assert cell == 0.25 and corners.shape == (5, 16, 2)
    for row in corners:
        assert len({tuple(c) for c in row}) == 16


def world_scene(lit: bool):
    scene = Scene()
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=1, material="grey")
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=2, material="grey")
    scene.materials["grey"] = Material(base_color=(0.5, 0.5, 0.5))
    scene.world = World(color=(0.2, 0.4, 0.8), strength=1.5, lights_surfaces=lit)
    camera = Camera.look_at(eye=(0, -6, 3), target=(0, 0, 0.5), up=(0, 0, 1), fov_deg=50, width=32, height=24)
    return scene, camera


def test_the_world_lights_an_open_floor_with_its_radiance():
    scene, camera = world_scene(lit=True)
    out = render(scene, camera, passes=("combined", "index", "position"), mode="trace", samples=4)
    floor = out["index"] == 1
    # Far from the ball the floor sees the whole sky: exactly albedo · Lw
    far = floor & (np.linalg.norm(out["position"][..., :2], axis=-1) > 6)
    assert far.sum() > 10
    np.testing.assert_allclose(out["combined"][far][:, :3], np.tile(np.array([0.1, 0.2, 0.4]) * 1.5, (far.sum(), 1)),
                               rtol=1e-5)
    # Next to the ball part of the sky is hidden: darker, not black
    near = floor & (np.linalg.norm(out["position"][..., :2], axis=-1) < 1.2)
    assert near.sum() > 3
    seen = out["combined"][near][:, 2].mean() / (0.4 * 1.5)
    assert 0.3 < seen < 0.9


def test_the_world_lights_nothing_unless_asked():
    scene, camera = world_scene(lit=False)
    out = render(scene, camera, passes=("combined", "index"), mode="trace")
    np.testing.assert_array_equal(out["combined"][out["index"] > 0][:, :3], 0)
