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
from rtcore import sampling_pattern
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


#: How fast the glossy furnace's error falls when samples go x4, by pattern: independent numbers
#: halve it (1/sqrt(samples), a generous band); the Sobol-Burley pattern's stratified samples at
#: least halve it, and (this integrand being smooth and of few dimensions) nearly quarter it (1/samples)
CONVERGENCE = {"random": (1.5, 2.7), "sobol_burley": (2.5, 5.0)}


@pytest.mark.parametrize("pattern", path_mode.SAMPLING_PATTERNS)
def test_glossy_white_furnace_and_convergence(pattern, monkeypatch):
    monkeypatch.setattr(path_mode, "SAMPLING_PATTERN", pattern)
    errors, means = _glossy_errors((4, 16, 64))
    # The furnace: the mean is 1 within noise (and within 2%)
    mean, stderr = means[-1]
    assert abs(mean - 1.0) < max(4 * stderr, 0.005) and abs(mean - 1.0) < 0.02, means
    # The error falls by the pattern's rate when samples go x4
    low, high = CONVERGENCE[pattern]
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(low < r < high for r in ratios), (errors, ratios)


def test_the_sobol_burley_pattern_is_less_noisy_than_independent_numbers(monkeypatch):
    """At 64 samples the stratified pattern's error in the glossy furnace is at most half the
    independent numbers' (measured: about a third)."""
    found = {}
    for pattern in path_mode.SAMPLING_PATTERNS:
        monkeypatch.setattr(path_mode, "SAMPLING_PATTERN", pattern)
        found[pattern] = _glossy_errors((64,))[0][0]
    assert found["sobol_burley"] < 0.5 * found["random"], found


def test_indirect_light_is_less_noisy_with_the_sobol_burley_pattern(monkeypatch):
    """The ball's shadow under a sun and a black world is lit only by light bounced off the ball
    and the floor (a path of two bounces and more: the goal interior's dark corners): there the
    pattern's per-pixel variance over 8 seeds at 16 samples is under 0.75x the independent
    numbers' (measured 0.41x and 0.50x at two seed ranges)."""
    scene, camera = ball_on_floor(world=0.0, size=32)
    direct = render(scene, camera, ("combined",), mode="trace", max_depth=0)["combined"]
    shadow = (direct[..., :3].sum(axis=-1) == 0) & (direct[..., 3] == 1)
    assert shadow.sum() > 30
    variance = {}
    for pattern in path_mode.SAMPLING_PATTERNS:
        monkeypatch.setattr(path_mode, "SAMPLING_PATTERN", pattern)
        images = [render(scene, camera, ("combined",), mode="path", samples=16, seed=seed)["combined"][..., :3]
                  for seed in range(1, 9)]
        variance[pattern] = np.var(np.mean(images, axis=-1), axis=0, ddof=1)[shadow].mean()
    assert variance["sobol_burley"] < 0.75 * variance["random"], variance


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


def test_the_image_depends_on_neither_tiles_nor_wavefronts(monkeypatch):
    """Sobol-Burley numbers are seeded by each pixel and sample: other tiles or wavefronts trace
    the same paths (the sums' rounding aside), and the AO pass's rays too; the random pattern's,
    seeded by tiles, differ."""
    scene, camera = ball_on_floor(world=0.5, size=16)
    names = ("combined", "ao")
    whole = render(scene, camera, names, mode="path", samples=4, tile_size=16)
    tiles = render(scene, camera, names, mode="path", samples=4, tile_size=5)
    monkeypatch.setattr(path_mode, "WAVEFRONT_PATHS", 300)  # one sample of a tile a wavefront
    waves = render(scene, camera, names, mode="path", samples=4, tile_size=16)
    for name in names:
        np.testing.assert_allclose(tiles[name], whole[name], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(waves[name], whole[name], rtol=1e-12, atol=1e-12)
    monkeypatch.setattr(path_mode, "SAMPLING_PATTERN", "random")
    random = [render(scene, camera, names, mode="path", samples=4, tile_size=size) for size in (16, 5)]
    assert np.abs(random[0]["combined"] - random[1]["combined"]).max() > 1e-3
    assert np.abs(random[0]["ao"] - random[1]["ao"]).max() > 1e-3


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
    diffuse one is spent, or that counts the limit without Cycles' + 1, misses both. Filter Glossy
    is off: it would widen the mirror after a diffuse bounce, and the wider lobe keeps the energy
    scale of its own roughness (Cycles' ``bsdf_microfacet_blur``), so it would lose energy."""
    a, Le = 0.8, 1.0
    scene = Scene()
    shader = materials.Add(materials.Emission(materials.Constant((Le, Le, Le)), materials.Constant(1.0)),
                           materials.Mix(materials.Constant(0.5), materials.Diffuse(materials.Constant((a, a, a))),
                                         materials.Glossy(WHITE, materials.Constant(0.0))))
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="inside", index=1, material="m")
    scene.materials["m"] = shader
    scene.world = World(color=(0.0, 0.0, 0.0), strength=0.0, blur_glossy=0.0)
    camera = Camera.look_at(eye=(0, 0, 0), target=(0, 1, 0), up=(0, 0, 1), fov_deg=60, width=16, height=16)
    for diffuse, expected in ((0, (2 + a) * Le), (1, (2 + 2 * a + a * a) * Le)):
        out = render(scene, camera, ("combined",), mode="path", samples=16, bounces=(64, diffuse, 64, 64))
        values = out["combined"][..., :3].mean(axis=2).ravel()
        error = values.std() / np.sqrt(len(values))
        assert abs(values.mean() - expected) < 4 * error + 1e-3, (diffuse, values.mean(), expected, error)


@pytest.mark.parametrize("pattern", path_mode.SAMPLING_PATTERNS)
@pytest.mark.parametrize("samples", [2, 5, 8, 9, 16])
def test_a_pixels_samples_cover_it_uniformly(samples, pattern):
    """A one-pixel box filter, as Cycles': every sample count spreads a pixel's samples uniformly
    (the random pattern: the first floor(√samples)² one in each cell of a grid, the rest anywhere;
    Sobol-Burley: a net), whatever the wavefronts."""
    class Recorder:
        sample_offset = (0.5, 0.5)

        def rays(self, X, Y):
            self.X, self.Y = X, Y
            return None

    class NoScene:
        def intersect(self, rays, options):
            return None

    n = 20000
    xs, ys = np.arange(n) % 200, np.arange(n) // 200
    sobol = sampling_pattern.Pattern(samples, seed=3)
    offsets = []
    for which in (range(0, samples // 2), range(samples // 2, samples)):  # two wavefronts
        camera = Recorder()
        if pattern == "random":
            u = path_mode.stratified_offsets(samples, which, n, np.random.default_rng(which.start))
        else:
            u = sobol.filter(np.tile(sobol.pixel_seeds(xs, ys), len(which)), np.repeat(np.arange(which.start, which.stop), n))
        path_mode._jittered(NoScene(), camera, None, (xs, ys, None, None), samples, which, u)
        offsets.append(np.stack([camera.X - np.tile(xs, len(which)), camera.Y - np.tile(ys, len(which))], axis=1) + 0.5)
    u = np.concatenate(offsets)
    assert u.shape == (n * samples, 2) and np.all((u >= 0) & (u < 1))
    for threshold in (0.25, 0.5, 0.8):  # the share left of (and above) any line is its position
        np.testing.assert_allclose((u < threshold).mean(axis=0), threshold, atol=0.005)


def test_lobes_are_drawn_as_often_as_cycles_draws_their_closures():
    """Each lobe is drawn by Cycles' sample weight (``bsdf_microfacet_setup_fresnel_*``): the
    weight it is made with times, for a microfacet lobe, the mean of its albedo *estimate* at the
    view cosine (the generalized-Schlick table for a rough surface, not the smooth Fresnel) and
    of its energy-preservation darkening. A rough Principled wall seen at a grazing angle draws
    its specular lobe about 1 time in 12 (the smooth Fresnel would make it 1 in 2, spending
    glossy bounces where Cycles spends diffuse ones); a smooth one by its Fresnel."""
    from rtcore.bsdf import energy, fresnel, sampling
    from rtcore.bsdf.closures import glass
    from rtcore.bsdf.principled import PrincipledInputs, principled

    mu = np.array([1.0, 0.5, 0.2, 0.05])
    K = sampling.KINDS.index

    def drawn(closures):
        table = sampling.LobeTable.of(len(mu), [(np.arange(len(mu)), closures)])
        return table, sampling.selection(table)

    base = np.array([0.75, 0.72, 0.68])
    for rough in (0.0, 0.9):
        table, pick = drawn(principled(PrincipledInputs(4, base_color=base, roughness=np.full(4, rough)), mu))
        spec, diffuse = pick[table.kind == K("reflection")], pick[table.kind == K("diffuse")]
        weight = table.weight[table.kind == K("reflection")]
        np.testing.assert_allclose(diffuse, table.weight[table.kind == K("diffuse")].mean(axis=1))
        # The estimate: mix(f0, 1, s) of the table (s of the real Fresnel's remap), times the darkening
        estimate = energy.schlick_ior_albedo(np.full(4, rough), mu, np.full(4, 1.5), np.full((4, 3), 0.04))
        dark = energy.darkening(np.full(4, rough), mu, energy.schlick_ior_Fss(np.full(4, 1.5), np.full((4, 3), 0.04)))
        np.testing.assert_allclose(spec, estimate.mean(axis=1) * dark.mean(axis=1), rtol=1e-12)
        np.testing.assert_allclose(weight, dark, rtol=1e-12)  # the weight carries the darkening
        F = fresnel.dielectric(mu, np.full(4, 1.5))[0]
        if rough == 0.0:  # smooth: the table is the Fresnel curve itself
            np.testing.assert_allclose(spec, F, atol=0.012)
        else:  # rough, grazing: far fewer specular draws than the smooth Fresnel would give
            share = spec / (spec + diffuse)
            smooth = F[-1] * weight[-1].mean()
            assert share[-1] < 0.15 and smooth / (smooth + diffuse[-1]) > 0.45
    # A Glass BSDF: reflection from the table plus the smooth transmittance, both tinted
    color = np.tile([0.2, 0.4, 0.6], (4, 1))
    table, pick = drawn(glass(color, np.full(4, 0.5), np.full(4, 1.5), mu, np.zeros(4, bool)))
    F = 0.04 + 0.96 * fresnel.schlick_ior_factor(mu, np.full(4, 1.5))
    reflect = energy.schlick_ior_albedo(np.full(4, 0.5), mu, np.full(4, 1.5), np.full((4, 3), 0.04))
    expected = (reflect * color + (1 - F)[:, None] * color).mean(axis=1) * table.weight.mean(axis=1)
    np.testing.assert_allclose(pick, expected, rtol=1e-12)
    # A Mix Shader scales the sample weight with the weight
    half = principled(PrincipledInputs(4, base_color=base, roughness=np.full(4, 0.9)), mu).scaled(np.full(4, 0.5))
    full = principled(PrincipledInputs(4, base_color=base, roughness=np.full(4, 0.9)), mu)
    np.testing.assert_allclose(drawn(half)[1], 0.5 * drawn(full)[1])


def test_batched_shadow_rays_give_the_one_call_per_light_picture(monkeypatch):
    """path.BATCH_SHADOW_RAYS: a bounce's shadow rays of every light, the emitting mesh and the
    world in one occlusion call give, ray for ray, the picture of one call per light (its twin),
    with a sun, a point light that casts no shadow, an emitting square and the world."""
    from rtcore import Mesh

    scene, camera = ball_on_floor(world=0.2, size=12)
    scene.lights.append(Light(kind="point", energy=40.0, matrix=np.eye(4), cast_shadow=False))
    scene.lights[-1].matrix[:3, 3] = (1.5, -1.0, 3.0)
    square = Mesh(np.array([[-3.0, 1.0, 2.0], [-2.0, 1.0, 2.0], [-2.0, 2.0, 2.0], [-3.0, 2.0, 2.0]]),
                  np.array([[0, 1, 2], [0, 2, 3]]))
    scene.add(square, name="lamp", index=3, material="glow")
    scene.materials["glow"] = materials.Emission(materials.Constant((4.0, 3.0, 2.0)), materials.Constant(1.0))
    images = []
    for batched in (True, False):
        monkeypatch.setattr(path_mode, "BATCH_SHADOW_RAYS", batched)
        images.append(render(scene, camera, ("combined",), mode="path", samples=4, seed=3)["combined"])
    assert np.array_equal(images[0], images[1])
    assert images[0][..., :3].max() > 0


def test_plain_ggx_loses_what_multiscatter_ggx_keeps():
    """A white Glossy BSDF in a white furnace: Multiscatter GGX reads 1 (its energy scale 1 / E),
    plain GGX the single-scattering albedo E(roughness, mu) of the table (Cycles' energy scale 1,
    ``bsdf_microfacet_ggx_setup``), about 10% less at roughness 0.5."""
    from rtcore.bsdf.tables import lookup
    from rtcore.rays import dot

    means = {}
    for distribution in ("MULTI_GGX", "GGX"):
        scene, camera = furnace(materials.Glossy(WHITE, materials.Constant(0.5), distribution), size=20)
        out = render(scene, camera, ("combined", "index"), mode="path", samples=64, bounces=(0, 0, 0, 0))
        ball = out["index"] == 1
        means[distribution] = out["combined"][ball][:, :3].mean()
    ys, xs = np.nonzero(ball)
    rays = camera.rays(xs.astype(float), ys.astype(float))
    hits = scene.intersect(rays)
    mu = np.clip(-dot(hits.normal, rays.directions), 0.0, 1.0)
    expected = lookup("ggx_E", np.full(len(mu), 0.5), mu).mean()
    assert abs(means["MULTI_GGX"] - 1.0) < 0.01, means
    assert expected < 0.95 and abs(means["GGX"] - expected) < 0.01, (means, expected)


def test_rough_glass_is_lit_by_light_sampling_as_by_its_own_rays():
    """Rough glass is evaluated (reflection and Walter's refraction, as Cycles'
    ``bsdf_microfacet_eval``), so light sampling reaches through it: a rough glass ball on a
    floor under a sun and the world reads the same by light sampling alone, by BSDF sampling
    alone and by MIS, and a white rough glass ball in a white furnace (Filter Glossy off) reads
    nearly 1 (Multiscatter GGX Glass keeps its energy by the glass tables' energy scale; Cycles
    4.5 reads 0.987 there, rtcore 0.983-0.991 at four seeds; counting a sample that leaves on the wrong side as the
    other kind gave 1.036)."""
    from rtcore.bsdf import sampling

    glass = materials.Glass(WHITE, materials.Constant(1.45), materials.Constant(0.5))
    scene, camera = ball_on_floor(world=1.0, size=16)
    scene.materials["white"] = glass
    found = {s: _paths(scene, camera, s, 16) for s in path_mode.STRATEGIES}
    for strategy in ("nee", "bsdf"):
        diff = found[strategy] - found["mis"]
        mean, stderr = diff.mean(), diff.std() / np.sqrt(diff.size)
        assert abs(mean) < 4 * stderr + 1e-4, (strategy, mean, stderr)
    # The ball's light through light sampling is not the BSDF rays' alone: evaluated, not singular
    table = sampling.LobeTable.of(1, [(np.arange(1), __import__("rtcore.bsdf.graph", fromlist=["x"]).closures(
        glass, materials.HitContext(1), np.array([0.7])))])
    assert not table.singular().any()
    scene, camera = furnace(glass, size=16)
    scene.world.blur_glossy = 0.0
    # (64 samples: at 32 the ball's mean moves by about 1% from one seed to the next, 0.975-0.992)
    out = render(scene, camera, ("combined", "index"), mode="path", samples=64, bounces=(64, 64, 64, 64))
    ball = out["combined"][out["index"] == 1][:, :3]
    assert 0.975 < ball.mean() < 1.0, ball.mean()


def test_clamp_direct_and_indirect_scale_each_contribution_as_cycles():
    """Cycles' Clamp Direct / Indirect (``film_clamp_light``): a contribution whose channels sum
    to more than three times the setting is scaled down to it; light sampling at the first hit
    is direct, what a later vertex adds is indirect. Under a sharp sun with no world the floor's
    direct light is one deterministic value per pixel, so a direct clamp gives exactly
    ``v · min(1, 3c / sum(v))``; an indirect clamp leaves direct light alone and darkens the rest."""
    scene, camera = ball_on_floor(world=0.0)
    direct = render(scene, camera, ("combined",), mode="path", bounces=(0, 0, 0, 0))["combined"][..., :3]
    c = 0.5 * np.abs(direct).sum(axis=-1).max() / 3.0
    scene.world.clamp_direct = c
    clamped = render(scene, camera, ("combined",), mode="path", bounces=(0, 0, 0, 0))["combined"][..., :3]
    total = np.abs(direct).sum(axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = direct * np.where(total > 3 * c, 3 * c / total, 1.0)
    np.testing.assert_allclose(clamped, expected, rtol=1e-6, atol=1e-9)
    assert (total > 3 * c).mean() > 0.2
    scene.world.clamp_direct = 0.0
    full = render(scene, camera, ("combined",), mode="path", samples=8)["combined"]
    scene.world.clamp_indirect = 1e-3
    low = render(scene, camera, ("combined",), mode="path", samples=8)["combined"]
    assert low[..., :3].sum() < full[..., :3].sum() and low[..., :3].sum() >= direct.sum() * (1 - 1e-6)


def test_path_mode_s_materials_read_how_each_hit_is_seen():
    """A ball emitting red where it faces the camera and green at its rim (a Mix by Layer Weight's
    Facing, ``1 − |cos|`` at blend 0.5): path mode's graphs read the view at each hit, as the passes'
    do; without it every hit looks head-on and the ball is red all over."""
    from rtcore import material_nodes as nodes

    facing = nodes.Facing("LAYER_FACING", materials.Constant(0.5), materials.Geometry("Normal"),
                          materials.Geometry("Incoming"), materials.Geometry("Backfacing"))
    scene, camera = furnace(materials.Mix(facing, materials.Emission(materials.Constant((1.0, 0.0, 0.0))),
                                          materials.Emission(materials.Constant((0.0, 1.0, 0.0)))), size=32)
    scene.world = World(color=(0.0, 0.0, 0.0), strength=0.0)
    picture = render(scene, camera, ("combined",), mode="path", samples=16)["combined"][..., :3]
    cast = render(scene, camera, ("normal", "index"))
    D = camera.rays().directions.reshape(32, 32, 3)
    cos = np.abs(np.sum(cast["normal"] * D, axis=-1)) / np.linalg.norm(D, axis=-1)
    # Pixels whose 3x3 neighbourhood is all ball: the filter's jitter stays on the ball
    inside = cast["index"] == 1
    inside[1:-1, 1:-1] &= inside[:-2, 1:-1] & inside[2:, 1:-1] & inside[1:-1, :-2] & inside[1:-1, 2:]
    assert inside.sum() > 200
    np.testing.assert_allclose(picture[inside][:, 1].mean(), (1 - cos[inside]).mean(), rtol=0.03)
    np.testing.assert_allclose(picture[inside][:, 0].mean(), cos[inside].mean(), rtol=0.03)
