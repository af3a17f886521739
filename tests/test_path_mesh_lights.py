"""Emitting meshes as lights in path mode (rtcore.mesh_lights): next-event estimation of Emission materials.

Closed forms used:
- A point straight below the centre of a square emitter of radiance ``Le`` (side ``a``, height
  ``h``, facing it) receives the irradiance ``π Le · 4 F`` with the corner form factor
  ``F = 1/(2π) [A/√(1+A²) atan(A/√(1+A²)) · 2]`` (``A = a / 2h``); a diffuse floor of albedo ``ρ``
  there reads ``ρ · Le · 4F``. No other light: the emitter has no BSDF, the world is black.
- A diffuse ball inside a closed emitting mesh of radiance ``Le`` sees ``Le`` in every direction:
  it reads ``ρ · Le``, and BSDF sampling alone is exact.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import Camera, Mesh, Plane, Scene, Sphere, World, materials
from rtcore import mesh_lights
from rtcore import path as path_mode
from rtcore.rays import Rays, TraceOptions

LE, ALBEDO, HEIGHT, SIDE = 2.0, 0.5, 1.0, 1.0


def lamp_over_floor(emitter=None):
    """A square Emission mesh (two triangles, facing down) over a diffuse floor, black world."""
    scene = Scene()
    s = SIDE / 2
    quad = Mesh(vertices=[(-s, -s, HEIGHT), (s, -s, HEIGHT), (s, s, HEIGHT), (-s, s, HEIGHT)],
                faces=[(0, 2, 1), (0, 3, 2)])
    scene.add(quad, name="lamp", index=1, material="glow")
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2, material="grey")
    scene.materials["glow"] = emitter or materials.Emission(materials.Constant((1.0, 1.0, 1.0)),
                                                            materials.Constant(LE))
    scene.materials["grey"] = materials.Diffuse(materials.Constant((ALBEDO,) * 3))
    scene.world = World(color=(0.0, 0.0, 0.0), strength=1.0)
    return scene


def below_centre(scene, strategy, n=4000, seed=0):
    """(n,) path radiance (grey) of rays looking straight down at the floor point under the lamp."""
    options = TraceOptions()
    scene.prepare(options)
    rays = Rays(np.tile([0.0, 0.0, 0.01], (n, 1)), np.tile([0.0, 0.0, -1.0], (n, 1)))
    out = path_mode.trace_paths(scene, rays, options, rng=np.random.default_rng(seed), strategy=strategy)
    return out[:, :3].mean(axis=1)


def expected_below_centre():
    A = SIDE / (2 * HEIGHT)
    corner = 1 / (2 * np.pi) * 2 * A / np.sqrt(1 + A * A) * np.arctan(A / np.sqrt(1 + A * A))
    return ALBEDO * LE * 4 * corner


def test_the_emitting_mesh_is_sampled_as_a_light():
    found = mesh_lights.of(lamp_over_floor())
    assert found is not None and len(found.area) == 2 and found.obj.tolist() == [0, 0]
    np.testing.assert_allclose(found.area.sum(), SIDE * SIDE)
    np.testing.assert_allclose(found.chance.sum(), 1.0)
    # Its density integrates to 1 over the directions that reach it (a Monte Carlo check from one point)
    rng = np.random.default_rng(3)
    P = np.zeros((200_000, 3))
    L, distance, pdf, row = found.sample(P, rng.random((len(P), 3)))
    assert np.all(pdf > 0) and np.allclose(np.linalg.norm(L, axis=1), 1.0)
    # Uniform directions over the upper hemisphere: the density's mean there times 2π is 1
    u = rng.random((len(P), 2))
    z, phi = u[:, 0], 2 * np.pi * u[:, 1]
    D = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], axis=1)
    scene = lamp_over_floor()
    options = TraceOptions()
    scene.prepare(options)
    hits = scene.intersect(Rays(P + [0, 0, 1e-9], D), options)
    density = found.pdf(P, D, hits)
    assert abs(density.mean() * 2 * np.pi - 1.0) < 0.02


@pytest.mark.parametrize("strategy", path_mode.STRATEGIES)
def test_a_floor_under_an_emitting_square_reads_its_form_factor(strategy):
    values = below_centre(lamp_over_floor(), strategy)
    mean, stderr = values.mean(), values.std() / np.sqrt(len(values))
    expected = expected_below_centre()
    assert abs(mean - expected) < 4 * stderr + 1e-3 * expected, (strategy, mean, expected, stderr)


def test_light_sampling_of_the_mesh_is_far_less_noisy_than_bsdf_sampling():
    noise = {s: below_centre(lamp_over_floor(), s).std() for s in ("nee", "bsdf", "mis")}
    assert noise["nee"] < noise["bsdf"] / 3, noise
    assert noise["mis"] <= noise["bsdf"], noise


def test_a_textured_or_non_mesh_emitter_is_found_by_bsdf_rays_only():
    scene = lamp_over_floor()
    scene.objects[0].shape = Sphere(center=(0, 0, HEIGHT), radius=0.3)
    assert mesh_lights.of(scene) is None
    values = below_centre(scene, "mis", n=2000)
    assert values.mean() > 0  # still lit, by the BSDF rays that find the sphere


def test_a_ball_inside_an_emitting_mesh_reads_its_albedo_times_the_radiance():
    """Every strategy converges on ρ · Le; BSDF sampling (cosine-weighted) is exact."""
    scene = Scene()
    theta, phi = np.meshgrid(np.linspace(0, np.pi, 13), np.linspace(0, 2 * np.pi, 25), indexing="ij")
    V = 5.0 * np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1).reshape(-1, 3)
    rows, cols = theta.shape
    faces = [(r * cols + c, r * cols + c + 1, (r + 1) * cols + c + 1) for r in range(rows - 1) for c in range(cols - 1)]
    faces += [(r * cols + c, (r + 1) * cols + c + 1, (r + 1) * cols + c) for r in range(rows - 1) for c in range(cols - 1)]
    scene.add(Mesh(vertices=V, faces=faces), name="dome", index=1, material="glow")
    scene.add(Sphere(center=(0, 0, 0), radius=1.0), name="ball", index=2, material="grey")
    scene.materials["glow"] = materials.Emission(materials.Constant((1.0, 1.0, 1.0)), materials.Constant(LE))
    scene.materials["grey"] = materials.Diffuse(materials.Constant((ALBEDO,) * 3))
    scene.world = World(color=(0.0, 0.0, 0.0), strength=1.0)
    camera = Camera.look_at(eye=(0, -3, 0), target=(0, 0, 0), up=(0, 0, 1), fov_deg=40, width=16, height=16)
    options = TraceOptions()
    scene.prepare(options)
    rays = camera.rays()
    hits = scene.intersect(rays, options)
    ball = hits.obj == 1
    assert ball.sum() > 50
    for strategy in path_mode.STRATEGIES:
        total = np.zeros(len(rays))
        for s in range(8):
            rgb = path_mode.trace_paths(scene, rays, options, hits, np.random.default_rng(s), strategy=strategy)
            total += rgb[:, :3].mean(axis=1) / 8
        values = total[ball]
        if strategy == "bsdf":
            np.testing.assert_allclose(values, ALBEDO * LE, rtol=1e-6)
        else:
            stderr = values.std() / np.sqrt(len(values))
            assert abs(values.mean() - ALBEDO * LE) < 4 * stderr + 1e-3, (strategy, values.mean(), stderr)
        np.testing.assert_allclose(total[hits.obj == 0], LE, rtol=1e-6)  # the dome seen directly
