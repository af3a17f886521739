"""The statistics passes (visits, tests) and their heatmaps (issue 3)."""

import numpy as np
import pytest

from rtcore import Camera, Mesh, Scene, Sphere, TraceOptions, render
from rtcore.io.images import heatmap_pixels, passes_for, read_png, write_passes
from rtcore.accel import available

ACCELERATORS = available()


@pytest.fixture(scope="module")
def scene_and_camera():
    scene = Scene()
    mesh = Mesh.icosphere(4)  # 1280 triangles
    scene.add(mesh, name="ico", index=1)
    scene.add(Sphere((2.5, 0, 0), 0.8), name="ball", index=2)
    scene.add(Sphere((-2.5, 0, 0), 0.8), name="ball2", index=3)
    cam = Camera.look_at((0, -8, 1), (0, 0, 0), fov_deg=50, width=48, height=32)
    return scene, cam, len(mesh.faces)


def test_brute_force_tests_every_primitive_for_every_pixel(scene_and_camera):
    scene, cam, faces = scene_and_camera
    out = render(scene, cam, passes=("visits", "tests"), options=TraceOptions(accel="none"))
    np.testing.assert_array_equal(out["tests"], faces + 2)
    np.testing.assert_array_equal(out["visits"], 3)  # every object considered


def test_each_structure_saves_work_where_it_should(scene_and_camera):
    scene, cam, faces = scene_and_camera
    ref = render(scene, cam, passes=("index", "visits", "tests"), options=TraceOptions(accel="none"))
    for accel in ACCELERATORS[1:]:
        out = render(scene, cam, passes=("index", "visits", "tests"), options=TraceOptions(accel=accel))
        np.testing.assert_array_equal(out["index"], ref["index"])  # counting changes nothing
        # One box around the mesh saves only outside it; the hierarchies save inside too
        saving = 2 if accel == "bounds" else 10
        assert out["tests"].mean() < ref["tests"].mean() / saving, accel
        # Rays that hit the mesh were tested against at least one triangle of it
        assert (out["tests"][out["index"] == 1] >= 1).all(), accel
        # The bounding-volume structures test nothing where nothing is near
        assert out["tests"][0, 0] <= 2, accel


def test_heatmap_colours_grow_with_the_count():
    counts = np.arange(0, 101, dtype=float).reshape(1, -1)
    rgb = heatmap_pixels(counts, vmax=100).astype(int)
    brightness = rgb.sum(axis=-1)[0]
    assert brightness[0] == 0 and (np.diff(brightness) >= 0).all() and brightness[-1] > 600


def test_a_png_of_a_count_pass_is_a_heatmap(tmp_path, scene_and_camera):
    scene, cam, _ = scene_and_camera
    out = render(scene, cam, passes=("tests",), options=TraceOptions(accel="bvh"))
    path = write_passes(tmp_path / "tests.png", out)
    pixels = read_png(path)
    assert pixels.shape == (32, 48, 3)
    np.testing.assert_array_equal(pixels, heatmap_pixels(out["tests"]))
    assert passes_for("x.png", ("depth", "tests", "visits")) == ("tests",)
    assert passes_for("x.png", ("tests", "combined")) == ("combined",)
    with pytest.raises(ValueError, match="x.png"):
        passes_for("x.png", ("depth",))
