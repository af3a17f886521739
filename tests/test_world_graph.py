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
    sky = SkyTexture(sun_elevation=np.radians(20), sun_rotation=np.radians(-70))
    world = World(texture=wn.Background(wn.Socket(sky, "Color"), 1.0))
    found = sampler(world)
    H, W = 256, 512
    D = texel_directions(H, W)
    theta = np.pi * (1 - (np.arange(H) + 0.5) / H)
    dOmega = (2 * np.pi / W) * (np.pi / H) * np.repeat(np.sin(theta), W)
    assert abs(np.sum(found.pdf(D) * dOmega) - 1.0) < 0.01
    L, pdf = found.sample(RNG.random((20000, 4)))
    assert np.allclose(pdf, found.pdf(L), rtol=1e-9)
    near_sun = np.degrees(np.arccos(np.clip(L @ sky.sun_direction(), -1, 1))) < 2
    assert near_sun.mean() > 0.3   # most of the light is the sun's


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
