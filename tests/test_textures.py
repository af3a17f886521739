"""Image textures (rtcore.textures) against a per-point twin of Cycles' lookups; node graphs (rtcore.materials)."""

import math

import numpy as np
import pytest

from rtcore import Camera, Material, Mesh, Scene, render
from rtcore import materials as m
from rtcore.textures import ImageTexture, srgb_to_linear

RNG = np.random.default_rng(7)
PIXELS = RNG.random((5, 7, 4)).astype(np.float32)


def texel(ix, iy, extension):
    """One texel as Cycles reads it (None: transparent black, CLIP outside)."""
    H, W = PIXELS.shape[:2]
    if extension == "REPEAT":
        ix, iy = ix % W, iy % H
    elif extension == "MIRROR":
        ix, iy = (ix % (2 * W) if ix % (2 * W) < W else 2 * W - 1 - ix % (2 * W)), \
                 (iy % (2 * H) if iy % (2 * H) < H else 2 * H - 1 - iy % (2 * H))
    elif extension == "CLIP" and not (0 <= ix < W and 0 <= iy < H):
        return np.zeros(4)
    else:
        ix, iy = min(max(ix, 0), W - 1), min(max(iy, 0), H - 1)
    return PIXELS[iy, ix].astype(np.float64)


def bspline(t):
    return [(((-1 / 6) * t + 0.5) * t - 0.5) * t + 1 / 6, ((0.5 * t - 1) * t) * t + 2 / 3,
            ((-0.5 * t + 0.5) * t + 0.5) * t + 1 / 6, t ** 3 / 6]


def twin(u, v, interpolation, extension):
    """Cycles' interp_closest / interp_linear / interp_cubic for one point, in plain Python."""
    H, W = PIXELS.shape[:2]
    if interpolation == "Closest":
        if extension == "CLIP" and (u < 0 or v < 0 or u > 1 or v > 1):
            return np.zeros(4)
        return texel(math.floor(u * W), math.floor(v * H), extension)
    x, y = u * W - 0.5, v * H - 0.5
    ix, iy = math.floor(x), math.floor(y)
    tx, ty = x - ix, y - iy
    if interpolation == "Linear":
        wx, wy, start = [1 - tx, tx], [1 - ty, ty], 0
    else:
        wx, wy, start = bspline(tx), bspline(ty), -1
    out = np.zeros(4)
    for j, b in enumerate(wy):
        for i, a in enumerate(wx):
            out += a * b * texel(ix + start + i, iy + start + j, extension)
    return out


@pytest.mark.parametrize("interpolation", ["Closest", "Linear", "Cubic"])
@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_lookups_equal_the_per_point_twin(interpolation, extension):
    uv = np.random.default_rng(1).uniform(-0.7, 1.7, (300, 2))
    # Channel-packed: the texels as stored (the alpha association is tested below)
    texture = ImageTexture(PIXELS, interpolation, extension, "Linear", alpha_mode="CHANNEL_PACKED")
    got = texture.sample(uv)
    want = np.array([twin(u, v, interpolation, extension) for u, v in uv])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("interpolation", ["Closest", "Linear"])
def test_straight_alpha_is_premultiplied_as_stored_and_divided_out_after_the_lookup(interpolation):
    # Cycles: a straight image is premultiplied when loaded (in its stored encoding); the lookup
    # divides the colour by the interpolated alpha when the node's Alpha is used, then decodes sRGB
    uv = np.random.default_rng(3).random((200, 2))
    packed = ImageTexture(PIXELS * np.concatenate((PIXELS[..., 3:],) * 3 + (np.ones_like(PIXELS[..., 3:]),), axis=2),
                          interpolation, "REPEAT", "Linear", alpha_mode="CHANNEL_PACKED").sample(uv)
    alpha = ImageTexture(PIXELS, interpolation, "REPEAT", "Linear", alpha_mode="CHANNEL_PACKED").sample(uv)[:, 3:]
    straight = ImageTexture(PIXELS, interpolation, "REPEAT", "sRGB")
    np.testing.assert_allclose(straight.sample(uv, unassociate=False)[:, :3], srgb_to_linear(packed[:, :3]), atol=1e-6)
    np.testing.assert_allclose(straight.sample(uv)[:, :3], srgb_to_linear(packed[:, :3] / alpha), atol=1e-5)
    np.testing.assert_allclose(straight.sample(uv)[:, 3:], alpha, atol=1e-6)
    # Closest with a straight image: the stored colour back
    if interpolation == "Closest":
        np.testing.assert_allclose(straight.sample(uv)[:, :3], ImageTexture(
            PIXELS, "Closest", "REPEAT", "sRGB", alpha_mode="CHANNEL_PACKED").sample(uv)[:, :3], atol=1e-5)
    # Premultiplied images are not multiplied again; NONE reads alpha 1
    premul = ImageTexture(PIXELS, interpolation, "REPEAT", "Linear", alpha_mode="PREMUL").sample(uv, unassociate=False)
    np.testing.assert_allclose(premul, ImageTexture(PIXELS, interpolation, "REPEAT", "Linear",
                                                    alpha_mode="CHANNEL_PACKED").sample(uv), atol=1e-12)
    np.testing.assert_allclose(ImageTexture(PIXELS, interpolation, alpha_mode="NONE").sample(uv)[:, 3], 1.0, atol=1e-12)


def test_srgb_images_are_decoded_after_the_lookup():
    uv = np.random.default_rng(2).random((50, 2))
    raw = ImageTexture(PIXELS, "Linear", "REPEAT", "Linear").sample(uv)
    decoded = ImageTexture(PIXELS, "Linear", "REPEAT", "sRGB").sample(uv)
    np.testing.assert_allclose(decoded[:, :3], srgb_to_linear(raw[:, :3]))
    np.testing.assert_array_equal(decoded[:, 3], raw[:, 3])


def test_bad_texture_settings_name_the_image():
    with pytest.raises(ValueError, match="'wood'.*interpolation"):
        ImageTexture(PIXELS, "Bilinear", name="wood")
    with pytest.raises(ValueError, match="'wood'.*extension"):
        ImageTexture(PIXELS, "Linear", "WRAP", name="wood")


def test_mix_and_add_weigh_the_closures():
    ctx = m.HitContext(4)
    red = m.Diffuse(m.Constant((1.0, 0.0, 0.0)))
    metal = m.Principled(m.Constant((0.0, 0.5, 1.0)), metallic=m.Constant(1.0))
    mixed = m.evaluate(m.Mix(m.Constant(0.25), red, metal), ctx)
    np.testing.assert_allclose(mixed.diffuse, np.tile([0.75, 0, 0], (4, 1)))
    np.testing.assert_allclose(mixed.mirror, np.tile([0, 0.125, 0.25], (4, 1)))
    added = m.evaluate(m.Add(red, m.Emission(m.Constant((1.0, 1.0, 1.0)), m.Constant(2.0))), ctx)
    np.testing.assert_allclose(added.diffuse, np.tile([1.0, 0, 0], (4, 1)))
    np.testing.assert_allclose(added.emission, np.full((4, 3), 2.0))


def quad_scene(shader):
    """A unit quad facing the camera with UVs 0..1 and corner colours."""
    mesh = Mesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]],
                uvs=[[0, 0], [1, 0], [1, 1], [0, 1]],
                colors={"Col": np.array([[[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]]] * 2, dtype=float)})
    scene = Scene()
    scene.add(mesh, name="quad", index=1, material="graph")
    scene.materials["graph"] = shader
    camera = Camera.look_at(eye=(0.5, 0.5, 3), target=(0.5, 0.5, 0), up=(0, 1, 0), fov_deg=20, width=16, height=16)
    return scene, camera


def test_diffcol_reads_the_texture_at_the_hits_uv():
    texture = ImageTexture(PIXELS, "Closest", "REPEAT", "Linear")
    # Specular IOR Level 0: DiffCol is the texture itself (no dielectric layer over it)
    scene, camera = quad_scene(m.Principled(m.Image(texture), specular_ior_level=m.Constant(0.0)))
    out = render(scene, camera, passes=("diffcol", "position", "index"))
    hit = out["index"] == 1
    assert hit.sum() > 50
    P = out["position"][hit]
    want = texture.sample(P[:, :2])[:, :3]  # the quad's UV is its (x, y)
    np.testing.assert_allclose(out["diffcol"][hit], want, atol=1e-9)


def test_colour_attributes_are_interpolated_with_the_barycentrics():
    scene, camera = quad_scene(m.Diffuse(m.ColorAttribute("Col")))
    out = render(scene, camera, passes=("diffcol", "position", "index"))
    hit = out["index"] == 1
    P = out["position"][hit]
    first = P[:, 0] >= P[:, 1]  # triangle 0 (corners 0, 1, 2): w = 1 - x, u = x - y, v = y
    want = np.stack((1 - P[:, 0], P[:, 0] - P[:, 1], P[:, 1]), axis=1)
    np.testing.assert_allclose(out["diffcol"][hit][first], want[first], atol=1e-9)


def test_glass_tints_its_reflection_principled_transmission_does_not():
    ctx = m.HitContext(3)
    glass = m.evaluate(m.Glass(m.Constant((0.2, 0.9, 0.4)), m.Constant(1.5)), ctx)
    np.testing.assert_allclose(glass.reflect_tint, np.tile([0.2, 0.9, 0.4], (3, 1)))
    np.testing.assert_allclose(glass.tint, np.tile([0.2, 0.9, 0.4], (3, 1)))
    clear = m.evaluate(m.Principled(m.Constant((0.2, 0.9, 0.4)), transmission=m.Constant(1.0)), ctx)
    np.testing.assert_allclose(clear.reflect_tint, 1.0)
    half = m.evaluate(m.Mix(m.Constant(0.5), m.Glass(m.Constant((0.2, 0.9, 0.4))),
                            m.Principled(transmission=m.Constant(1.0))), ctx)
    np.testing.assert_allclose(half.reflect_tint, np.tile([0.6, 0.95, 0.7], (3, 1)))
    assert np.allclose(half.transmission, 1.0)


def test_a_udim_image_reads_the_tile_under_each_coordinate(tmp_path):
    """Tile ``1001 + floor(u) + 10 floor(v)`` at the coordinates within it, magenta where no tile
    is (Cycles' missing image); a scene file keeps every tile."""
    from rtcore import scenefile

    rng = np.random.default_rng(4)
    tiles = {1001: rng.random((3, 5, 4)).astype(np.float32), 1002: rng.random((2, 2, 3)).astype(np.float32),
             1011: rng.random((4, 4, 4)).astype(np.float32)}
    udim = ImageTexture(tiles[1001], "Closest", "REPEAT", "Linear", "udim", "PREMUL", tiles)
    uv = np.array([[0.3, 0.4], [1.6, 0.2], [0.1, 1.9], [1.5, 1.5], [-0.5, 0.5]])
    got = udim.sample(uv)
    for row, number in enumerate((1001, 1002, 1011)):
        alone = ImageTexture(tiles[number], "Closest", "REPEAT", "Linear", "t", "PREMUL")
        np.testing.assert_array_equal(got[row], alone.sample(uv[row:row + 1] % 1.0)[0])
    np.testing.assert_array_equal(got[3:], [[1.0, 0.0, 1.0, 1.0]] * 2)
    scene = Scene()
    scene.add(Mesh.grid_plane(2, 2, size=2.0), name="card", index=1, material="x")
    scene.materials["x"] = m.Diffuse(m.Image(udim))
    camera = Camera.look_at((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=40, width=12, height=8)
    loaded, _, _ = scenefile.load(scenefile.save(scene, tmp_path / "scene.json", camera))
    back = loaded.materials["x"].color.texture
    assert sorted(back.tiles) == [1001, 1002, 1011]
    np.testing.assert_array_equal(back.sample(uv), got)
