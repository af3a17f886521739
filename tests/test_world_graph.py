"""World node graphs (rtcore.world.nodes, rtcore.world.sky): each node's evaluation by its formula."""

import numpy as np
import pytest

from rtcore.scene import World
from rtcore.world import SkyTexture, WorldRays, radiance, sampler
from rtcore.world import nodes as wn
from rtcore.world.sampling import texel_directions

RNG = np.random.default_rng(20)


def directions(n=500):
    D = RNG.normal(size=(n, 3))
    return D / np.linalg.norm(D, axis=1, keepdims=True)


def test_background_strength_and_shader_mixes():
    D = directions()
    a, b = wn.Background((1.0, 0.5, 0.25), 2.0), wn.Background((0.0, 1.0, 0.0), 0.5)
    rays = WorldRays(D)
    assert np.allclose(a.evaluate(rays), [2.0, 1.0, 0.5])
    assert np.allclose(wn.AddShader(a, b).evaluate(rays), [2.0, 1.5, 0.5])
    assert np.allclose(wn.MixShader(0.25, a, b).evaluate(rays), 0.75 * np.array([2.0, 1.0, 0.5]) + 0.25 * np.array([0, 0.5, 0]))
    assert np.allclose(wn.MixShader(7.0, a, b).evaluate(rays), [0.0, 0.5, 0.0])  # fac clamped
    assert np.allclose(wn.AddShader(a, None).evaluate(rays), a.evaluate(rays))


def test_is_camera_ray_mix_shows_one_colour_to_the_camera_and_lights_with_another():
    seen, light = wn.Background((0.1, 0.2, 0.3), 1.0), wn.Background((1.0, 1.0, 1.0), 3.0)
    world = World(texture=wn.MixShader(wn.Socket(wn.LightPath(), "Is Camera Ray"), light, seen))
    D = directions(4)
    camera = np.array([True, False, True, False])
    out = radiance(world, D, camera)
    assert np.allclose(out[camera], [0.1, 0.2, 0.3]) and np.allclose(out[~camera], 3.0)
    assert np.allclose(radiance(world, D), 3.0)  # lighting rays by default


def test_gradient_of_the_direction_per_type():
    D = directions()
    x, y, z = D.T
    r = np.sqrt(x * x + y * y + z * z)
    expected = {"LINEAR": x, "QUADRATIC": np.maximum(x, 0) ** 2, "EASING": 3 * np.clip(x, 0, 1) ** 2 - 2 * np.clip(x, 0, 1) ** 3,
                "DIAGONAL": (x + y) / 2, "RADIAL": np.arctan2(y, x) / (2 * np.pi) + 0.5,
                "SPHERICAL": np.maximum(0.999999 - r, 0), "QUADRATIC_SPHERE": np.maximum(0.999999 - r, 0) ** 2}
    for kind, f in expected.items():
        node = wn.GradientTexture(kind)
        assert np.allclose(node.evaluate(WorldRays(D), "Fac"), np.clip(f, 0, 1)), kind
        assert np.allclose(node.evaluate(WorldRays(D), "Color"), np.clip(f, 0, 1)[:, None]), kind
    with pytest.raises(ValueError, match="gradient texture: type 'WAVY'"):
        wn.GradientTexture("WAVY")


def test_texture_coordinate_and_mapping_feed_a_gradient():
    D = directions()
    up = wn.Socket(wn.Mapping(wn.Socket(wn.TextureCoordinate(), "Generated"),
                              np.array([[0, 0, 1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1.0]])), "Vector")
    fac = wn.GradientTexture("LINEAR", up).evaluate(WorldRays(D), "Fac")
    assert np.allclose(fac, np.clip(D[:, 2], 0, 1))
    normal = wn.TextureCoordinate().evaluate(WorldRays(D), "Normal")
    assert np.allclose(normal, -D)


def test_color_ramp_is_cycles_table_of_the_band():
    ramp = wn.ColorRamp([0.2, 0.6], [[1, 0, 0, 1], [0, 0, 1, 0.5]], "LINEAR", 0.0)
    t = np.array([0.0, 0.2, 0.4, 0.6, 1.0])
    band = ramp.band(t)
    assert np.allclose(band[:, :3], [[1, 0, 0], [1, 0, 0], [0.5, 0, 0.5], [0, 0, 1], [0, 0, 1]])
    # The lookup of a fac between table entries interpolates the table: within 1/255² of the band
    f = np.linspace(0, 1, 1001)
    ramp.fac = wn.Socket(wn.GradientTexture("LINEAR", wn.Socket(_Const(np.stack([f, f, f], 1)), "Vector")), "Fac")
    out = ramp.evaluate(WorldRays(np.zeros((1001, 3))), "Color")
    assert np.abs(out - ramp.band(f)[:, :3]).max() < 0.02
    assert np.allclose(ramp.evaluate(WorldRays(np.zeros((1001, 3))), "Alpha")[[0, -1]], [1.0, 0.5])
    constant = wn.ColorRamp([0.0, 0.5], [[1, 1, 1, 1], [0, 0, 0, 1]], "CONSTANT", 0.49)
    assert np.allclose(constant.evaluate(WorldRays(np.zeros((1, 3)))), 1.0)
    ease = wn.ColorRamp([0.0, 1.0], [[0, 0, 0, 1], [1, 1, 1, 1]], "EASE")
    assert np.allclose(ease.band(np.array([0.25]))[0, :3], 0.25**2 * (3 - 0.5))


class _Const:
    """A node whose output is fixed rows (a test's coordinate)."""

    def __init__(self, rows):
        self.rows = rows
        self.OUTPUT_KINDS = {"Vector": "vector"}

    def evaluate(self, rays, output):
        return self.rows


@pytest.mark.parametrize("kind, expected", [
    ("MIX", lambda t, a, b: (1 - t) * a + t * b), ("ADD", lambda t, a, b: a + t * b),
    ("MULTIPLY", lambda t, a, b: a * (1 - t + t * b)), ("SUBTRACT", lambda t, a, b: a - t * b),
    ("SCREEN", lambda t, a, b: 1 - (1 - t + t * (1 - b)) * (1 - a)),
    ("DIFFERENCE", lambda t, a, b: (1 - t) * a + t * abs(a - b)),
    ("DARKEN", lambda t, a, b: (1 - t) * a + t * min(a, b)), ("LIGHTEN", lambda t, a, b: (1 - t) * a + t * max(a, b)),
    ("DIVIDE", lambda t, a, b: (1 - t) * a + t * a / b),
    ("OVERLAY", lambda t, a, b: a * (1 - t + 2 * t * b) if a < 0.5 else 1 - (1 - t + 2 * t * (1 - b)) * (1 - a))])
def test_mix_colour_blend_types(kind, expected):
    a, b, t = (0.3, 0.8, 1.5), (0.6, 0.2, 0.9), 0.4
    out = wn.MixColor(kind, t, a, b).evaluate(WorldRays(np.zeros((1, 3))))[0]
    assert np.allclose(out, [expected(t, x, y) for x, y in zip(a, b)])
    clamped = wn.MixColor(kind, t, a, b, clamp_result=True).evaluate(WorldRays(np.zeros((1, 3))))[0]
    assert np.allclose(clamped, np.clip(out, 0, 1))


def test_mix_float_and_implicit_conversions():
    rays = WorldRays(np.zeros((1, 3)))
    assert np.allclose(wn.MixColor("MIX", 0.25, 2.0, 6.0, data_type="FLOAT").evaluate(rays), 3.0)
    colour = wn.Socket(wn.MixColor("MIX", 0.0, (1.0, 0.0, 0.0), (0, 0, 0)), "Result")
    assert np.allclose(wn.number(colour, rays), 0.2126)  # a colour read as a number: its luminance
    assert np.allclose(wn.color(0.5, rays), 0.5)
    with pytest.raises(ValueError, match="mix: blend type 'HUE'"):
        wn.MixColor("HUE")


def test_sky_texture_shows_its_sun_and_fades_the_ground():
    sky = SkyTexture(sun_elevation=np.radians(30), sun_rotation=np.radians(40), sun_intensity=1.0)
    sun = sky.sun_direction()
    D = np.stack([sun, [0, 0, 1.0], [0.6, 0, -0.8], [1.0, 0, 0.0], [1.0, 0, -0.2]])
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    out = sky.evaluate(WorldRays(D))
    assert out[0].min() > 1e5 * out[1].max()       # the sun's disc is far brighter than the zenith
    assert np.all(out[2] == 0) and np.all(out[1] > 0)  # black below z = -0.4
    # just below the horizon: the horizon's colour times (1 + 2.5 z)^3
    z = D[4, 2]
    ratio = out[4] / out[3]
    assert np.allclose(ratio, (1 + 2.5 * z) ** 3, rtol=0.05)
    # the sky is mirror-symmetric about the sun's vertical plane
    left, right = _turned(D[1:2] * 0 + [[0.3, 0.5, 0.4]], sky)
    assert np.allclose(sky.evaluate(WorldRays(left)), sky.evaluate(WorldRays(right)), rtol=2e-3)
    no_disc = SkyTexture(sun_elevation=np.radians(30), sun_rotation=np.radians(40), sun_disc=False)
    assert no_disc.evaluate(WorldRays(sun[None]))[0].max() < 1e3


def _turned(D, sky):
    """A direction and its mirror image about the vertical plane through the sun."""
    s = sky.sun_direction() * [1, 1, 0]
    s /= np.linalg.norm(s)
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    along = (D @ s)[:, None] * s
    return D, 2 * along - D * [1, 1, 0] + D * [0, 0, 1]


def test_sky_single_scattering_of_a_thin_atmosphere_is_rayleigh_optically_thin():
    """With air only at 1e-3 density, the zenith's spectral radiance is the optically thin
    integral: irradiance · σ_R(λ) · ρ · phase(μ) · H_R (the scale height), to the ray's top."""
    from rtcore.world import sky as model

    sun = np.array([0.0, 0.0, 1.0])
    spectrum = model.single_scattering(np.array([[0, 0, 1.0]]), sun, 1.0, (1e-3, 0.0, 0.0))[0]
    H = model.RAYLEIGH_SCALE
    column = H * (1 - np.exp(-59999 / H))
    expected = model.IRRADIANCE * model.RAYLEIGH_COEFF * 1e-3 * 3 / (16 * np.pi) * 2 * column
    # 32 midpoint steps of 1.9 km over an 8 km scale height: (h/H)²/24 = 0.23% low, plus 0.1% attenuation
    assert np.allclose(spectrum, expected, rtol=5e-3)
    assert np.all(spectrum < expected)


def test_baked_graph_sampler_density_integrates_to_one_and_finds_the_sun():
    """A sky with a sun: the bake's density (without the disc) integrates to one over the sphere,
    the cone's by construction; most draws are the sun's (its share of the light, at most 95%)."""
    from rtcore.world.sampling import SUN_WEIGHT_RANGE, SunSampler

    sky = SkyTexture(sun_elevation=np.radians(20), sun_rotation=np.radians(-70))
    world = World(texture=wn.Background(wn.Socket(sky, "Color"), 1.0))
    found = sampler(world)
    assert isinstance(found, SunSampler) and 0.5 < found.weight <= SUN_WEIGHT_RANGE[1]
    H, W = 256, 512
    D = texel_directions(H, W)
    theta = np.pi * (1 - (np.arange(H) + 0.5) / H)
    dOmega = (2 * np.pi / W) * (np.pi / H) * np.repeat(np.sin(theta), W)
    assert abs(np.sum(found.texture.pdf(D) * dOmega) - 1.0) < 0.01
    L, pdf = found.sample(RNG.random((20000, 4)))
    assert np.allclose(pdf, found.pdf(L), rtol=1e-9)
    near_sun = np.degrees(np.arccos(np.clip(L @ sky.sun_direction(), -1, 1))) < 2
    assert near_sun.mean() > 0.3   # most of the light is the sun's


def test_a_sun_cone_sampler_estimates_the_sky_and_sun_light_with_less_noise():
    """Irradiance of a plane facing the sun under a Multiple Scattering sky with its sun: the
    estimate of ``L cos / pdf`` of the sun-cone sampler agrees with the bake-only sampler's
    (the sky by a fine grid, the disc by a fine polar grid inside it as the reference), with a
    standard error several times smaller."""
    from rtcore.world.sampling import SunSampler, TextureSampler, bake

    sky = SkyTexture(sun_elevation=0.5, sun_rotation=1.2, sun_intensity=0.3, altitude=100.0, layout="BLENDER5",
                     scattering="MULTIPLE")
    graph = wn.Background(wn.Socket(sky, "Color"), 1.0)
    n = sky.sun_direction()
    # The reference: the sky off the disc on a 1024 × 2048 grid, the disc on a polar grid
    H, W = 1024, 2048
    D = texel_directions(H, W)
    theta = np.pi * (1 - (np.arange(H) + 0.5) / H)
    dOmega = (2 * np.pi / W) * (np.pi / H) * np.repeat(np.sin(theta), W)
    off = np.degrees(np.arccos(np.clip(D @ n, -1, 1))) > 1.0
    lum = lambda X: graph.evaluate(WorldRays(X)) @ [0.2126, 0.7152, 0.0722]  # noqa: E731
    reference = np.sum((lum(D) * np.maximum(D @ n, 0) * dOmega)[off])
    half, T, B = 0.5 * sky.size, *_frame_of(n)
    r, a = np.meshgrid((np.arange(400) + 0.5) / 400 * np.radians(1.0), (np.arange(64) + 0.5) / 64 * 2 * np.pi)
    disc = (np.sin(r) * np.cos(a))[..., None] * T + (np.sin(r) * np.sin(a))[..., None] * B + np.cos(r)[..., None] * n
    reference += np.sum(lum(disc.reshape(-1, 3)) * (np.cos(r) * np.sin(r)).ravel()) * (np.radians(1.0) / 400) * (2 * np.pi / 64)
    estimates = {}
    for name, chosen in (("cone", sampler(World(texture=graph))),
                         ("bake", TextureSampler(bake(graph)))):
        rand = np.random.default_rng(8).random((40000, 4))
        L, pdf = chosen.sample(rand)
        f = lum(L) * np.maximum(L @ n, 0) / pdf
        estimates[name] = (f.mean(), f.std() / np.sqrt(len(f)))
    assert isinstance(sampler(World(texture=graph)), SunSampler)
    print(f"irradiance {reference:.4f}: " + ", ".join(f"{k} {m:.4f} ± {e:.4f}" for k, (m, e) in estimates.items()))
    for name, (mean, error) in estimates.items():
        assert abs(mean - reference) < 4 * error + 2e-3 * reference, (name, mean, error, reference)
    assert estimates["cone"][1] < estimates["bake"][1] / 3


def _frame_of(n):
    T = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    T /= np.linalg.norm(T)
    return T, np.cross(n, T)


def test_preetham_sky_at_the_zenith_is_its_zenith_colour():
    """Looking straight up, Perez's distribution equals its zenith normalisation: the view shows
    Preetham's zenith xyY (luminance ×0.06, Cycles' scale), whatever the turbidity."""
    from rtcore.world import PreethamSky
    from rtcore.world import sky_analytic as model

    for turbidity, sun in ((2.2, (0.3, 0.5, 0.4)), (6.0, (0.0, -1.0, 0.2))):
        node = PreethamSky(sun, turbidity)
        s = np.asarray(sun) / np.linalg.norm(sun)
        theta = np.arccos(s[2])
        T = turbidity
        chi = (4 / 9 - T / 120) * (np.pi - 2 * theta)
        Y = ((4.0453 * T - 4.9710) * np.tan(chi) - 0.2155 * T + 2.4192) * 0.06
        zenith, _ = model.preetham_coefficients(theta, turbidity)
        x, y = zenith[1] * model.perez(_[1], 0.0, theta), zenith[2] * model.perez(_[2], 0.0, theta)
        expected = model.xyz_to_rgb(np.array([[x * Y / y, Y, (1 - x - y) * Y / y]]))
        assert np.allclose(node.evaluate(WorldRays(np.array([[0, 0, 1.0]]))), expected)
        # Below the horizon the view's zenith angle is clamped to the horizon's: never black
        low = node.evaluate(WorldRays(np.array([[1.0, 0, -0.5]]) / np.sqrt(1.25)))
        assert low.min() > 0
    with pytest.raises(ValueError, match="preetham sky: sun direction"):
        PreethamSky((0, 0, 0))


def test_blender5_single_scattering_reads_the_same_atmosphere():
    """Blender 5's table (512 × 256, the upper half) holds the same sky as Blender 4's: the two
    layouts agree above the horizon within the tables' interpolation (2%: Blender 4's rows sit at
    (π/2 + π/4H)(y/H)² where its lookup assumes π/2 (y/H)², 1.3% at most), and Blender 5 adds the
    sun's disc to the sky where Blender 4 replaces it."""
    four = SkyTexture(sun_elevation=0.35, sun_rotation=2.0)
    five = SkyTexture(sun_elevation=0.35, sun_rotation=2.0, layout="BLENDER5")
    D = directions(400)
    D[:, 2] = np.abs(D[:, 2]) + 0.05
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    a, b = four.evaluate(WorldRays(D)), five.evaluate(WorldRays(D))
    assert np.allclose(a, b, rtol=0.02, atol=1e-3)
    sun = four.sun_direction()[None]
    sky_only = SkyTexture(sun_elevation=0.35, sun_rotation=2.0, sun_disc=False, layout="BLENDER5")
    added = five.evaluate(WorldRays(sun)) - sky_only.evaluate(WorldRays(sun))
    assert np.allclose(added, four.evaluate(WorldRays(sun)), rtol=1e-3)
    with pytest.raises(ValueError, match="sky texture: layout 'BLENDER6'"):
        SkyTexture(layout="BLENDER6")


# -- Hosek / Wilkie: the vectorised model against a line-by-line transcription of Cycles' C -----


def _hosek_twin_config(dataset, turbidity, albedo, elevation):
    """ArHosekSkyModel_CookConfiguration and _CookRadianceConfiguration, one channel at a time,
    the Bézier spelt out term by term as the C does (flat arrays indexed as its pointers)."""
    import math

    t = int(turbidity)
    rem = turbidity - t
    s = math.pow(elevation / (math.pi / 2.0), 1.0 / 3.0)
    configs, radiances = [], []
    for channel in range(3):
        flat = dataset["config"][channel].ravel()
        rad = dataset["radiance"][channel].ravel()

        def bez(m, i, step):
            return (math.pow(1 - s, 5) * m[i] + 5 * math.pow(1 - s, 4) * s * m[i + step]
                    + 10 * math.pow(1 - s, 3) * s * s * m[i + 2 * step] + 10 * math.pow(1 - s, 2) * s**3 * m[i + 3 * step]
                    + 5 * (1 - s) * s**4 * m[i + 4 * step] + s**5 * m[i + 5 * step])

        config = []
        for i in range(9):
            v = (1 - albedo) * (1 - rem) * bez(flat[9 * 6 * (t - 1):], i, 9)
            v += albedo * (1 - rem) * bez(flat[9 * 6 * 10 + 9 * 6 * (t - 1):], i, 9)
            if t != 10:
                v += (1 - albedo) * rem * bez(flat[9 * 6 * t:], i, 9)
                v += albedo * rem * bez(flat[9 * 6 * 10 + 9 * 6 * t:], i, 9)
            config.append(v)
        r = (1 - albedo) * (1 - rem) * bez(rad[6 * (t - 1):], 0, 1) + albedo * (1 - rem) * bez(rad[60 + 6 * (t - 1):], 0, 1)
        if t != 10:
            r += (1 - albedo) * rem * bez(rad[6 * t:], 0, 1) + albedo * rem * bez(rad[60 + 6 * t:], 0, 1)
        configs.append(config)
        radiances.append(r)
    return configs, radiances


def _hosek_twin(sun, turbidity, albedo, direction):
    """sky_texture_precompute_hosek + sky_radiance_hosek for one direction, in scalar math."""
    import math

    from rtcore.world.sky_analytic import hosek_dataset
    from rtcore.world.sky import XYZ_TO_REC709

    n = math.sqrt(sum(c * c for c in sun))
    sx, sy, sz = (c / n for c in sun)
    sun_theta, sun_phi = min(max(math.acos(sz), 0.0), math.pi / 2), math.atan2(sx, sy)
    configs, radiances = _hosek_twin_config(hosek_dataset(), min(max(turbidity, 0.0), 10.0), albedo,
                                            math.pi / 2 - sun_theta)
    x, y, z = direction
    theta, phi = math.acos(z), -math.atan2(y, x) + math.pi / 2
    cospsi = math.sin(theta) * math.sin(sun_theta) * math.cos(sun_phi - phi) + math.cos(theta) * math.cos(sun_theta)
    gamma = math.acos(max(-1.0, min(1.0, cospsi)))
    theta = min(theta, math.pi / 2 - 0.001)
    xyz = []
    for c in range(3):
        A, B, C, D, E, F, G, H, I = configs[c]
        mie = (1 + math.cos(gamma) ** 2) / math.pow(1 + I * I - 2 * I * math.cos(gamma), 1.5)
        f = (1 + A * math.exp(B / (math.cos(theta) + 0.01))) * (C + D * math.exp(E * gamma) + F * math.cos(gamma) ** 2
                                                                 + G * mie + H * math.sqrt(math.cos(theta)))
        xyz.append(f * radiances[c])
    rgb = [max(sum(XYZ_TO_REC709[r][k] * xyz[k] for k in range(3)), 0.0) for r in range(3)]
    return [v * 2 * math.pi / 683 for v in rgb]


@pytest.mark.parametrize("sun, turbidity, albedo", [((0.4, 0.6, 0.35), 2.2, 0.3), ((-0.7, 0.2, 0.05), 6.5, 0.0),
                                                    ((0.1, -0.3, 0.95), 10.0, 1.0), ((0.5, 0.5, -0.2), 1.0, 0.6),
                                                    ((0.0, 0.0, 1.0), 3.7, 0.45)])
def test_hosek_wilkie_sky_is_cycles_model_term_by_term(sun, turbidity, albedo):
    from rtcore.world import HosekWilkieSky

    D = directions(60)
    out = HosekWilkieSky(sun, turbidity, albedo).evaluate(WorldRays(D))
    twin = np.array([_hosek_twin(sun, turbidity, albedo, d) for d in D])
    assert np.allclose(out, twin, rtol=1e-9, atol=1e-12)
    assert np.all(out >= 0) and out.max() > 0


def test_hosek_wilkie_sky_is_brightest_towards_its_sun_and_checks_its_inputs():
    from rtcore.world import HosekWilkieSky

    sky = HosekWilkieSky((0.3, -0.5, 0.4), 3.0, 0.2)
    sun = np.array([0.3, -0.5, 0.4]) / np.linalg.norm([0.3, -0.5, 0.4])
    # along the sun's almucantar the sky darkens away from the sun
    azimuth = np.arctan2(sun[1], sun[0]) + np.radians([0, 5, 20, 45, 90])
    ring = np.stack([np.cos(azimuth) * np.hypot(*sun[:2]), np.sin(azimuth) * np.hypot(*sun[:2]),
                     np.full(5, sun[2])], axis=1)
    lum = sky.evaluate(WorldRays(ring)) @ [0.2126, 0.7152, 0.0722]
    assert np.all(np.diff(lum) < 0)
    # brighter ground, brighter sky
    D = directions(2000)
    D[:, 2] = np.abs(D[:, 2])
    dark = sky.evaluate(WorldRays(D)) @ [0.2126, 0.7152, 0.0722]
    bright = HosekWilkieSky((0.3, -0.5, 0.4), 3.0, 0.9).evaluate(WorldRays(D)) @ [0.2126, 0.7152, 0.0722]
    assert np.all(bright > dark)
    with pytest.raises(ValueError, match="hosek-wilkie sky: sun direction"):
        HosekWilkieSky((0, 0, 0))
    with pytest.raises(ValueError, match="hosek-wilkie sky: turbidity"):
        HosekWilkieSky((0, 0, 1), float("nan"))


CYCLES_MIRROR = "/work/.mirror/blender+cycles/repo"
HOSEK_HEADER_COMMIT = "97dbe6f57cdf4ede2d2b75ebdda507c8712edb7a"


def test_the_hosek_dataset_is_the_header_cycles_compiles():
    """The .npz kept in the repository is the parse of Cycles' sky_hosek_data.h at the commit its
    module names (skipped where that repository is not mirrored)."""
    import subprocess
    from pathlib import Path

    from rtcore.world import hosek_dataset

    if not Path(CYCLES_MIRROR).is_dir():
        pytest.skip("the Cycles repository is not mirrored here")
    text = subprocess.run(["git", "--git-dir", CYCLES_MIRROR, "show",
                           f"{HOSEK_HEADER_COMMIT}:third_party/sky/source/sky_hosek_data.h"],
                          capture_output=True, text=True, check=True).stdout
    parsed, kept = hosek_dataset.parse_header(text), hosek_dataset.load()
    assert HOSEK_HEADER_COMMIT in hosek_dataset.__doc__
    for name in ("config", "radiance"):
        assert np.array_equal(parsed[name], kept[name]), name
    assert kept["config"][0, 0, 0, 0, 0] == -1.117001  # datasetXYZ1's first number
    with pytest.raises(ValueError, match="hosek dataset"):
        hosek_dataset.parse_header("static const double datasetXYZ1[] = {1.0, 2.0};")


# -- Blender 5's skies: the tables as Cycles fills them ----------------------------------------


def test_blender5_single_scattering_ground_is_the_horizon_row_faded_in_the_table():
    from rtcore.world import sky as model

    table = model.precompute_texture(0.2, 100.0, (1.0, 1.0, 1.0), (16, 32), "BLENDER5")
    half = 16
    latitude = np.pi / 2 * (np.arange(half) / half - 1) ** 2
    for y in range(half):
        z = np.sin(latitude[y])
        fade = (1 - 2.5 * z) ** 3 if z < 0.4 else 0.0
        assert np.allclose(table[y], table[half] * fade)
    assert table[half].min() > 0 and np.all(table[:4] == 0)  # 0.4 and steeper: black


def test_sun_position_is_folded_as_cycles_simplify_settings():
    from rtcore.world.sky import simplified_sun

    for e, r in ((0.3, 1.0), (2.0, 0.5), (-2.5, -1.0), (7.0, 13.0), (-0.2, -7.0)):
        E, R = simplified_sun(e, r)
        assert -np.pi / 2 <= E <= np.pi / 2 and 0 <= R <= 2 * np.pi
        # the same direction: the sun of (e, r) turned as Blender's UI (r clockwise from above)
        want = np.array([np.cos(e) * np.sin(-r + 2 * np.pi) * -1, np.cos(e) * np.cos(-r), np.sin(e)])
        got = SkyTexture(sun_elevation=e, sun_rotation=r).sun_direction()
        assert np.allclose(got, want, atol=1e-12), (e, r)


def _ms_coefficients(h, density):
    """get_atmosphere_collision_coefficients at ``h`` km, in scalar math: (extinction, molecular
    scattering, aerosol scattering), each a list of 4."""
    import math

    from rtcore.world import sky_multiple as ms

    air, aerosol, ozone = density
    aer = ms.AEROSOL_BASE_DENSITY * (math.exp(-h / 0.73) + ms.AEROSOL_BACKGROUND_DENSITY / ms.AEROSOL_BASE_DENSITY) * aerosol
    log_h = math.log(max(h, 1e-4))
    o3 = 3.78547397e20 * math.exp(-((log_h - 3.22261) ** 2) * 5.55555555 - log_h)
    mol_abs = [c * 334.5 * o3 * ozone for c in ms.OZONE_ABSORPTION_CROSS_SECTION]
    mol_sca = [c * math.exp(-0.07771971 * h**1.16364243) * air for c in ms.MOLECULAR_SCATTERING_COEFFICIENT_BASE]
    aer_sca = [c * aer for c in ms.AEROSOL_SCATTERING_CROSS_SECTION]
    ext = [a * aer + s + m + r for a, s, m, r in zip(ms.AEROSOL_ABSORPTION_CROSS_SECTION, aer_sca, mol_abs, mol_sca)]
    return ext, mol_sca, aer_sca


def _ms_sphere(pos, d, radius):
    b = sum(p * q for p, q in zip(pos, d))
    c = sum(p * p for p in pos) - radius * radius
    if c > 0 and b > 0:
        return -1.0
    disc = b * b - c
    if disc < 0:
        return -1.0
    return -b + disc**0.5 if disc >= b * b else -b - disc**0.5


def _ms_transmittance(cos_theta, normalized_altitude, density):
    """SkyMultipleScattering::get_transmittance, one ray, in scalar math."""
    import math

    from rtcore.world import sky_multiple as ms

    d = (-math.sqrt(max(1 - cos_theta * cos_theta, 0.0)), 0.0, cos_theta)
    o = (0.0, 0.0, ms.EARTH_RADIUS + normalized_altitude * 100.0)
    step = _ms_sphere(o, d, ms.ATMOSPHERE_RADIUS) / 64
    depth = [0.0] * 4
    for i in range(64):
        x = [p + q * (i + 0.5) * step for p, q in zip(o, d)]
        ext, _, _ = _ms_coefficients(max(math.sqrt(sum(v * v for v in x)) - ms.EARTH_RADIUS, 0.0), density)
        depth = [a + e * step for a, e in zip(depth, ext)]
    return [math.exp(-a) for a in depth]


def _ms_lookup(lut, cos_theta, h):
    x = 255 * min(max(cos_theta * 0.5 + 0.5, 0.0), 1.0)
    y = 63 * min(max(h, 0.0), 1.0)
    x1, y1 = int(x), int(y)
    x2, y2 = min(x1 + 1, 255), min(y1 + 1, 63)
    fx, fy = x - x1, y - y1
    bottom = [a + fx * (b - a) for a, b in zip(lut[y1][x1], lut[y1][x2])]
    top = [a + fx * (b - a) for a, b in zip(lut[y2][x1], lut[y2][x2])]
    return [a + fy * (b - a) for a, b in zip(bottom, top)]


def _ms_inscattering(lut, sun, origin, d, t_d, density):
    """SkyMultipleScattering::get_inscattering and lookup_multiscattering, one ray, in scalar math."""
    import math

    from rtcore.world import sky_multiple as ms

    cos_theta = -sum(a * b for a, b in zip(d, sun))
    mol_phase = 3 / (16 * math.pi) * (1 + cos_theta**2)
    den = 1 + 0.64 + 1.6 * cos_theta
    aer_phase = (1 - 0.64) / (4 * math.pi * den * math.sqrt(den))
    dt = t_d / 64
    L, T = [0.0] * 4, [1.0] * 4
    for i in range(64):
        x = [p + q * (i + 0.5) * dt for p, q in zip(origin, d)]
        r = math.sqrt(sum(v * v for v in x))
        alt = max(r - ms.EARTH_RADIUS, 0.0)
        h = alt / 100.0
        cs = sum(a * b for a, b in zip(x, sun)) / r
        ext, mol, aer = _ms_coefficients(alt, density)
        to_sun = _ms_lookup(lut, cs, h)
        omega = 2 * math.pi * (1 - math.sqrt(max(1 - (ms.EARTH_RADIUS / r) ** 2, 0.0)))
        ground = _ms_lookup(lut, cs, 0.0)
        g0, gh = _ms_lookup(lut, 1.0, 0.0), _ms_lookup(lut, 1.0, h)
        fit = 1 / (1 + 5 * math.exp(-17.92 * cs))
        ms_term = [0.02 * tint * fit + omega / (4 * math.pi) * (0.3 / math.pi) * g * a / b * cs
                   for tint, g, a, b in zip((0.217, 0.347, 0.594, 1.0), ground, g0, gh)]
        for k in range(4):
            S = ms.SUN_SPECTRAL_IRRADIANCE[k] * (mol[k] * (mol_phase * to_sun[k] + ms_term[k])
                                                  + aer[k] * (aer_phase * to_sun[k] + ms_term[k]))
            step = math.exp(-dt * ext[k])
            L[k] += T[k] * (S - S * step) / max(ext[k], 1e-7)
            T[k] *= step
    return L


def test_multiple_scattering_transmittance_table_is_the_march_per_entry():
    from rtcore.world import sky_multiple as ms

    density = (1.3, 2.0, 0.7)
    lut = ms.transmittance_lut(density)
    assert lut.shape == (64, 256, 4)
    for y, x in ((0, 0), (0, 255), (63, 128), (17, 140), (40, 90), (5, 200)):
        assert np.allclose(lut[y, x], _ms_transmittance(x / 255 * 2 - 1, y / 63, density), rtol=1e-12)
    assert np.all(np.diff(lut[0, 128:, 3]) > 0)  # a higher sun sees less air


def test_multiple_scattering_table_is_cycles_precompute_per_texel():
    """A 16 × 8 table (the sky and the ground, the sun at its middle column) against the scalar
    transcription of SKY_multiple_scattering_precompute_texture, texel by texel."""
    import math

    from rtcore.world import sky_multiple as ms

    density, elevation, altitude = (1.0, 1.5, 1.2), 0.25, 500.0
    table = ms.precompute_texture(elevation, altitude, density, (16, 8))
    lut = ms.transmittance_lut(density)
    sun = (-math.cos(elevation), 0.0, math.sin(elevation))
    origin = (0.0, 0.0, ms.EARTH_RADIUS + altitude / 1000)
    for y in range(8):
        for x in range(8):
            u, v = (x + 0.5) / 16, (y + 0.5) / 8
            l = v * 2 - 1
            e = math.copysign(l * l, l) * math.pi / 2
            d = (math.cos(e) * math.cos(2 * math.pi * u), math.cos(e) * math.sin(2 * math.pi * u), math.sin(e))
            ground = _ms_sphere(origin, d, ms.EARTH_RADIUS)
            t_d = _ms_sphere(origin, d, ms.ATMOSPHERE_RADIUS) if ground < 0 else ground
            xyz = np.array(_ms_inscattering(lut, sun, origin, d, t_d, density)) @ ms.SPECTRAL_XYZ
            assert np.allclose(table[y, x], xyz, rtol=1e-10), (y, x)
            assert np.allclose(table[y, 15 - x], xyz, rtol=1e-10)  # the right half mirrors the left
    assert table[4:].min() > 0 and np.all(table[4:, 7, 1] > table[4:, 0, 1])  # brighter on the sun's side
    assert np.all(ms.precompute_texture(elevation, altitude, (0.0, 0.0, 0.0), (8, 4)) == 0)  # no air: black


def test_multiple_scattering_sun_is_the_transmitted_irradiance_over_its_disc():
    import math

    from rtcore.world import sky_multiple as ms

    density, e, size = (1.0, 1.0, 1.0), 0.3, 0.0095
    sun = ms.precompute_sun(e, size, 100.0, density)
    solid_angle = 2 * math.pi * (1 - math.cos(size / 2))
    for row, elevation in ((0, e - size / 2), (1, e + size / 2)):
        T = _ms_transmittance(math.cos(math.pi / 2 - elevation), 0.1 / 100, density)
        assert np.allclose(sun[row], (ms.SUN_SPECTRAL_IRRADIANCE * T / solid_angle) @ ms.SPECTRAL_XYZ, rtol=1e-12)
    assert sun[1, 1] > sun[0, 1]  # the disc's top sees less air than its bottom
    assert math.isclose(ms.earth_intersection_angle(100.0), math.pi / 2 - math.asin(6371 / 6371.1))


def test_a_sky_table_is_computed_once_for_the_same_settings():
    """A rendered viewport exports the world on every update: a new node of the same settings
    reuses the table (as Cycles keeps its sky image), another elevation computes its own."""
    a, b = SkyTexture(sun_elevation=0.4, altitude=50.0), SkyTexture(sun_elevation=0.4, altitude=50.0, sun_size=0.02)
    assert a.table().pixels is b.table().pixels and not a.table().pixels.flags.writeable
    assert SkyTexture(sun_elevation=0.41, altitude=50.0).table().pixels is not a.table().pixels
