"""Whitted ray tracing (trace mode): shadows, Lambert, mirrors, samples per pixel."""

import numpy as np
import pytest

from rtcore import Camera, Light, Material, Plane, Scene, Sphere, World, render

SUN_DIR = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])  # towards the sun


def sun_matrix(strength_dir):
    """A light matrix whose −Z points along −strength_dir (the light shines down it)."""
    z = strength_dir
    x = np.cross([0, 1, 0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = x, y, z
    return M


@pytest.fixture
def sunny():
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1, material="white")
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2, material="grey")
    scene.materials["white"] = Material(base_color=(1.0, 1.0, 1.0))
    scene.materials["grey"] = Material(base_color=(0.5, 0.5, 0.5))
    scene.lights.append(Light(kind="sun", energy=2.0, matrix=sun_matrix(SUN_DIR)))
    scene.world = World(color=(0.1, 0.2, 0.3), strength=1.0)
    cam = Camera.look_at(eye=(0, -7, 3), target=(0, 0, 0.5), up=(0, 0, 1), fov_deg=50, width=80, height=60)
    return scene, cam


def test_shadows_and_lambert_match_the_closed_form(sunny):
    scene, cam = sunny
    out = render(scene, cam, passes=("combined", "index", "position"), mode="trace")
    floor = out["index"] == 2
    P = out["position"][floor]
    # Does the ray from P towards the sun meet the ball? (§7 by hand)
    oc = P - (0, 0, 1)
    b = oc @ SUN_DIR
    disc = b * b - ((oc * oc).sum(axis=1) - 1.0)
    shadowed = (disc > 0) & (-b + np.sqrt(np.maximum(disc, 0)) > 0)
    assert 50 < shadowed.sum() < floor.sum() - 50
    clear = np.abs(disc) > 1e-9
    rgb = out["combined"][floor][:, :3]
    np.testing.assert_array_equal(rgb[shadowed & clear], 0)
    expected = 0.5 / np.pi * 2.0 * SUN_DIR[2]  # base/π · irradiance (strength · cos)
    np.testing.assert_allclose(rgb[~shadowed & clear], expected, rtol=1e-6)


def test_background_and_alpha(sunny):
    scene, cam = sunny
    out = render(scene, cam, passes=("combined", "index"), mode="trace")
    sky = out["index"] == 0
    np.testing.assert_allclose(out["combined"][sky][:, :3], np.tile((0.1, 0.2, 0.3), (sky.sum(), 1)), rtol=1e-6)
    np.testing.assert_array_equal(out["combined"][..., 3], (~sky).astype(np.float32))


def test_a_mirror_floor_reflects_the_world_tinted_by_its_colour():
    scene = Scene()
    scene.add(Plane(normal=(0, 0, 1), d=0), name="mirror", index=1, material="chrome")
    scene.materials["chrome"] = Material(base_color=(0.9, 0.5, 0.25), metallic=1.0)
    scene.world = World(color=(0.2, 0.4, 0.8), strength=1.0)
    cam = Camera.look_at(eye=(0, -5, 2), target=(0, 0, 0), up=(0, 0, 1), fov_deg=40, width=40, height=30)
    out = render(scene, cam, passes=("combined", "index"), mode="trace", max_depth=2)
    floor = out["index"] == 1
    assert floor.sum() > 100
    np.testing.assert_allclose(out["combined"][floor][:, :3], np.tile((0.18, 0.2, 0.2), (floor.sum(), 1)), rtol=1e-6)
    # With no bounces left, the mirror shows nothing but its (zero) diffuse part
    flat = render(scene, cam, passes=("combined", "index"), mode="trace", max_depth=0)
    np.testing.assert_array_equal(flat["combined"][floor][:, :3], 0)


def test_samples_average_and_do_not_depend_on_tiles_or_workers(sunny):
    scene, cam = sunny
    a = render(scene, cam, passes=("combined", "depth"), samples=4, tile_size=16)
    b = render(scene, cam, passes=("combined", "depth"), samples=4, tile_size=16, workers=2)
    np.testing.assert_array_equal(a["combined"], b["combined"])
    one = render(scene, cam, passes=("combined", "depth"), samples=1, tile_size=16)
    # Data passes come from the first sample; combined differs only on edges
    np.testing.assert_array_equal(a["depth"], one["depth"])
    differs = np.abs(a["combined"] - one["combined"]).max(axis=-1) > 0.02
    assert 0 < differs.sum() < 0.3 * differs.size


def test_bad_render_settings_name_the_setting(sunny):
    scene, cam = sunny
    with pytest.raises(ValueError, match="mode"):
        render(scene, cam, mode="photon")
    with pytest.raises(ValueError, match="samples"):
        render(scene, cam, samples=0)
    with pytest.raises(ValueError, match="max_depth"):
        render(scene, cam, max_depth=-1)
