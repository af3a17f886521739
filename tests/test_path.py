"""Path mode (rtcore.path): furnaces, convergence, MIS against its two strategies, bounce limits, seeds.

Closed forms used:
- White furnace, diffuse: a closed convex object of albedo ``a`` under a uniform world ``L``
  sees only the world from every point, so it reads ``a · L`` exactly; with the cosine
  sampling of both strategies every sample is exact (no noise at all).
- White furnace, glossy: a white Multiscatter GGX lobe preserves energy (its albedo is 1 at
  every angle), so the sphere reads ``L`` in expectation, with noise: its error against 1
  falls as ``1/sqrt(samples)``.
- Bounce limits: with max bounces 0 a diffuse scene lit by a sharp sun shows only direct
  light, which trace mode computes exactly (``a/π · S · cos``, shadows).
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import Camera, Light, Plane, Scene, Sphere, World, materials, render
from rtcore import path as path_mode
from rtcore.rays import Rays, TraceOptions

WHITE = materials.Constant((1.0, 1.0, 1.0))


def _sun_matrix(towards):
    z = np.asarray(towards, float) / np.linalg.norm(towards)
    x = np.cross([0, 1, 0], z)
    x /= np.linalg.norm(x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = x, np.cross(z, x), z
    return M


def furnace(shader, size=24):
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball", index=1, material="m")
    scene.materials["m"] = shader
    scene.world = World(color=(1.0, 1.0, 1.0), strength=1.0)
    camera = Camera.look_at(eye=(0, -4, 0), target=(0, 0, 0), up=(0, 0, 1), fov_deg=35, width=size, height=size)
    return scene, camera


def ball_on_floor(world=0.3, size=24):
    """A diffuse ball on a diffuse floor under a sharp sun and a uniform world."""
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1, material="white")
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2, material="grey")
    scene.materials["white"] = materials.Diffuse(materials.Constant((0.8, 0.8, 0.8)))
    scene.materials["grey"] = materials.Diffuse(materials.Constant((0.5, 0.5, 0.5)))
    scene.lights.append(Light(kind="sun", energy=2.0, matrix=_sun_matrix([0.3, -0.2, 1.0])))
    scene.world = World(color=(world, world, world), strength=1.0)
    camera = Camera.look_at(eye=(0, -7, 3), target=(0, 0, 0.5), up=(0, 0, 1), fov_deg=50, width=size,
                            height=size)
    return scene, camera


def test_diffuse_white_furnace_reads_the_world_exactly():
    scene, camera = furnace(materials.Diffuse(WHITE))
    out = render(scene, camera, ("combined", "index"), mode="path", samples=2, bounces=(64, 64, 64, 64))
    assert (out["index"] == 1).sum() > 100
    np.testing.assert_allclose(out["combined"][..., :3], 1.0, atol=1e-5)
    grey = furnace(materials.Diffuse(materials.Constant((0.5, 0.5, 0.5))))
    ball = render(*grey, ("combined", "index"), mode="path")  # one sample: at the pixel centres, as the index
    np.testing.assert_allclose(ball["combined"][ball["index"] == 1][:, :3], 0.5, atol=1e-5)


def _glossy_errors(samples_list):
    scene, camera = furnace(materials.Glossy(WHITE, materials.Constant(0.5)), size=20)
    errors, means = [], []
    for samples in samples_list:
        out = render(scene, camera, ("combined", "index"), mode="path", samples=samples)
        ball = out["index"] == 1
        values = out["combined"][ball][:, :3].mean(axis=1)
        errors.append(float(np.sqrt(np.mean((values - 1.0) ** 2))))
        means.append((float(values.mean()), float(values.std() / np.sqrt(ball.sum()))))
    return errors, means


def test_glossy_white_furnace_and_convergence():
    errors, means = _glossy_errors((4, 16, 64))
    # The furnace: the mean is 1 within noise (and within 2%)
    mean, stderr = means[-1]
    assert abs(mean - 1.0) < max(4 * stderr, 0.005) and abs(mean - 1.0) < 0.02, means
    # 1/sqrt(samples): the error halves when samples go x4 (a generous band)
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(1.5 < r < 2.7 for r in ratios), (errors, ratios)


def _paths(scene, camera, strategy, samples, seed=0):
    """(H·W, 3) path-mode radiance per pixel, ``samples`` paths each, by ``strategy``."""
    H, W = camera.shape
    ys, xs = np.mgrid[0:H, 0:W]
    rays = camera.rays(xs.ravel() + 0.0, ys.ravel() + 0.0)
    total = np.zeros((H * W, 3))
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        total += path_mode.trace_paths(scene, rays, TraceOptions(), rng=rng, strategy=strategy)[:, :3]
    return total / samples


def test_light_sampling_and_bsdf_sampling_agree_with_mis():
    scene, camera = ball_on_floor(world=1.0, size=20)
    found = {s: _paths(scene, camera, s, 8) for s in path_mode.STRATEGIES}
    for strategy in ("nee", "bsdf"):
        diff = found[strategy] - found["mis"]
        mean, stderr = diff.mean(), diff.std() / np.sqrt(diff.size)
        assert abs(mean) < 4 * stderr + 1e-4, (strategy, mean, stderr)
    # MIS is no noisier than the worse of the two
    noise = {s: np.abs(np.diff(v.reshape(20, 20, 3), axis=1)).mean() for s, v in found.items()}
    assert noise["mis"] <= max(noise["nee"], noise["bsdf"]), noise


def test_max_bounces_zero_shows_direct_light_only():
    scene, camera = ball_on_floor(world=0.0)
    direct = render(scene, camera, ("combined",), mode="trace", max_depth=0)["combined"]
    zero = render(scene, camera, ("combined",), mode="path", bounces=(0, 4, 4, 12))["combined"]
    np.testing.assert_allclose(zero[..., :3], direct[..., :3], atol=1e-6)
    np.testing.assert_array_equal(zero[..., 3], 1.0)  # Cycles' alpha without film transparency
    # No diffuse bounce allowed: the same in this all-diffuse scene
    no_diffuse = render(scene, camera, ("combined",), mode="path", bounces=(12, 0, 4, 12))["combined"]
    np.testing.assert_allclose(no_diffuse[..., :3], direct[..., :3], atol=1e-6)
    # With bounces, the ball's shadow gets indirect light (only indirect light: the world is black)
    full = render(scene, camera, ("combined",), mode="path", samples=16)["combined"]
    shadow = (direct[..., :3].sum(axis=-1) == 0) & (direct[..., 3] == 1)
    assert shadow.sum() > 10 and (full[shadow, :3].sum(axis=-1) > 0).mean() > 0.9
    assert full[..., :3].sum() > direct[..., :3].sum() * 1.02


def test_the_same_seed_gives_the_same_image():
    scene, camera = ball_on_floor(world=0.5)
    a = render(scene, camera, ("combined",), mode="path", samples=3)["combined"]
    b = render(scene, camera, ("combined",), mode="path", samples=3)["combined"]
    c = render(scene, camera, ("combined",), mode="path", samples=3, workers=2, start_method="fork",
               tile_size=12)["combined"]
    d = render(scene, camera, ("combined",), mode="path", samples=3, tile_size=12)["combined"]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(c, d)  # workers do not change it
    assert not np.array_equal(a, render(scene, camera, ("combined",), mode="path", samples=2)["combined"])


def test_glass_and_transparent_pass_light_in_a_furnace():
    for shader in (materials.Glass(WHITE, materials.Constant(1.45), materials.Constant(0.0)),
                   materials.Transparent(WHITE)):
        scene, camera = furnace(shader, size=16)
        out = render(scene, camera, ("combined",), mode="path", samples=2, bounces=(64, 64, 64, 64))
        np.testing.assert_allclose(out["combined"][..., :3].mean(), 1.0, atol=0.02)


def test_render_command_line_path_mode(tmp_path):
    import contextlib
    import io

    from rtcore import scenefile
    from rtcore.cli import main

    scene, camera = ball_on_floor()
    scene.materials["white"] = materials.Material(base_color=(0.8, 0.8, 0.8))
    path = scenefile.save(scene, tmp_path / "scene.json", camera=camera)
    out = tmp_path / "path.exr"
    with contextlib.redirect_stdout(io.StringIO()):
        status = main(["render", str(path), "-o", str(out), "--mode", "path", "--samples", "2",
                       "--bounces", "6,2,2,6"])
    assert status == 0 and out.exists()


def test_bad_strategy_and_bounces_are_one_line_errors():
    scene, camera = ball_on_floor()
    with pytest.raises(ValueError, match="strategy"):
        path_mode.trace_paths(scene, camera.rays(np.array([0.0]), np.array([0.0])), TraceOptions(), strategy="x")
    with pytest.raises(ValueError, match="bounces"):
        render(scene, camera, mode="path", bounces=(1, 2))
    from rtcore.commandline import bounce_limits

    with pytest.raises(Exception, match="four bounce limits"):
        bounce_limits("1,2")


def test_bounce_limits_end_the_path_as_cycles_counts_them():
    """Inside a closed emitting sphere, half Diffuse (albedo a) and half perfect mirror, lit by its
    own emission Le only (found by BSDF rays), Cycles' counters give: a vertex with its diffuse
    counter at c adds E(c) = 2 Le + a E(c + 1), and a diffuse bounce that takes the counter past
    the setting D ends the path at the next surface, which adds only Le (the kernel's limit is
    D + 1, ``path_state_next``): E = (2 + a) Le for D = 0 and (2 + 2a + a²) Le for D = 1. Mirror
    bounces spend no diffuse bounce. A rule that lets a path go on by its mirror lobe once the
    diffuse one is spent, or that counts the limit without Cycles' + 1, misses both."""
    a, Le = 0.8, 1.0
    scene = Scene()
    shader = materials.Add(materials.Emission(materials.Constant((Le, Le, Le)), materials.Constant(1.0)),
                           materials.Mix(materials.Constant(0.5), materials.Diffuse(materials.Constant((a, a, a))),
                                         materials.Glossy(WHITE, materials.Constant(0.0))))
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="inside", index=1, material="m")
    scene.materials["m"] = shader
    scene.world = World(color=(0.0, 0.0, 0.0), strength=0.0)
    camera = Camera.look_at(eye=(0, 0, 0), target=(0, 1, 0), up=(0, 0, 1), fov_deg=60, width=16, height=16)
    for diffuse, expected in ((0, (2 + a) * Le), (1, (2 + 2 * a + a * a) * Le)):
        out = render(scene, camera, ("combined",), mode="path", samples=16, bounces=(64, diffuse, 64, 64))
        values = out["combined"][..., :3].mean(axis=2).ravel()
        error = values.std() / np.sqrt(len(values))
        assert abs(values.mean() - expected) < 4 * error + 1e-3, (diffuse, values.mean(), expected, error)


@pytest.mark.parametrize("samples", [2, 5, 8, 9, 16])
def test_a_pixels_samples_cover_it_uniformly(samples):
    """A one-pixel box filter, as Cycles': every sample count spreads a pixel's samples uniformly
    (the first floor(√samples)² one in each cell of a grid, the rest anywhere), whatever the wavefronts."""
    class Recorder:
        sample_offset = (0.5, 0.5)

        def rays(self, X, Y):
            self.X, self.Y = X, Y
            return None

    class NoScene:
        def intersect(self, rays, options):
            return None

    n = 20000
    xs, ys = np.zeros(n), np.zeros(n)
    offsets = []
    for which in (range(0, samples // 2), range(samples // 2, samples)):  # two wavefronts
        camera = Recorder()
        path_mode._jittered(NoScene(), camera, None, (xs, ys, None, None), samples, which,
                            np.random.default_rng(which.start))
        offsets.append(np.stack([camera.X, camera.Y], axis=1) + 0.5)
    u = np.concatenate(offsets)
    assert u.shape == (n * samples, 2) and np.all((u >= 0) & (u < 1))
    for threshold in (0.25, 0.5, 0.8):  # the share left of (and above) any line is its position
        np.testing.assert_allclose((u < threshold).mean(axis=0), threshold, atol=0.005)


def test_lobes_are_drawn_as_often_as_cycles_draws_their_closures():
    """bsdf.sampling.picked: a dielectric reflection lobe is drawn by its weight times its Fresnel
    at the view cosine (Cycles' sample_weight), a glass lobe by reflectance plus transmittance, a
    diffuse lobe by its weight; a plain (no Fresnel) reflection keeps its weight."""
    from rtcore.bsdf import fresnel, sampling

    K, M = sampling.KINDS.index, sampling.MODELS.index
    n = 2
    table = sampling.LobeTable(
        n, row=np.array([0, 0, 1, 1]), kind=np.array([K("diffuse"), K("reflection"), K("glass"), K("reflection")]),
        model=np.array([M("none"), M("dielectric"), M("dielectric"), M("none")]),
        weight=np.array([[0.6, 0.6, 0.6], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [0.5, 0.5, 0.5]]),
        f0=np.zeros((4, 3)), b=np.zeros((4, 3)), tint_r=np.ones((4, 3)),
        tint_t=np.array([[1.0] * 3, [1.0] * 3, [0.2, 0.4, 0.6], [1.0] * 3]),
        alpha=np.full(4, 0.25), ior=np.full(4, 1.5), f90=np.ones(4))
    cos = np.array([1.0, 0.6])
    wi = np.stack([np.sqrt(1 - cos**2), np.zeros(2), cos], axis=1)
    chosen = sampling.selection(sampling.picked(table, wi))
    F0 = fresnel.dielectric(np.array([1.0]), np.array([1.5]))[0][0]
    F1 = fresnel.dielectric(np.array([0.6]), np.array([1.5]))[0][0]
    np.testing.assert_allclose(chosen, [0.6, F0, F1 + (1 - F1) * 0.4, 0.5])
    assert 0.03 < F0 < 0.05  # the Principled's specular lobe: a few percent of the draws, not half
    np.testing.assert_allclose(sampling.selection(table), [0.6, 1.0, 1.0, 0.5])
