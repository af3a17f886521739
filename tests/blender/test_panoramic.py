"""Panoramic cameras against Cycles (issue 21): every projection Cycles has, pixel by pixel.

A closed room (an inside-out box) with boxes around a tilted camera: every pixel's ray hits
something, so Cycles' Position pass gives the direction of its first sample at each pixel. The
pixel error is the distance from rtcore's sample point to the point of the image whose rtcore ray
is Cycles' ray (found by Gauss-Newton on rtcore's own mapping). Where Cycles traces no ray
(outside a fisheye's circle) rtcore must trace none and write what Cycles writes. Then rtcore's
own render of the exported scene against Cycles' Depth and IndexOB."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import exr_output  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: The largest distance (px) between rtcore's and Cycles' sample points (the perspective camera's bound).
MAX_PX = 0.0015
#: Each projection with settings away from the defaults (ranges, shifts, lenses).
MODELS = {
    "EQUIRECTANGULAR": {},
    "EQUIRECTANGULAR_RANGES": dict(latitude_min=-0.6, latitude_max=1.1, longitude_min=-2.0, longitude_max=1.5,
                                   shift_x=0.1, shift_y=-0.05),
    "EQUIANGULAR_CUBEMAP_FACE": {},
    "MIRRORBALL": {},
    "FISHEYE_EQUIDISTANT": dict(fisheye_fov=3.0),
    "FISHEYE_EQUISOLID": dict(fisheye_lens=8.0, fisheye_fov=3.4, sensor_fit="VERTICAL"),
    "FISHEYE_LENS_POLYNOMIAL": dict(fisheye_fov=0.6, fisheye_polynomial_k2=-0.0002),
    "CENTRAL_CYLINDRICAL": dict(central_cylindrical_range_u_min=-2.0, central_cylindrical_range_u_max=1.0,
                                central_cylindrical_range_v_min=-0.5, central_cylindrical_range_v_max=1.5,
                                central_cylindrical_radius=1.7),
}
#: Models whose lens leaves pixels without a ray (checked to have some).
CIRCLED = {"MIRRORBALL", "FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL"}


def panoramic_scene(scene, model: str):
    """The room, six boxes and a panoramic camera of ``model`` (Cycles' exact data-pass settings)."""
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device, cycles.samples, cycles.use_adaptive_sampling, cycles.use_denoising = "CPU", 1, False, False
    cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
    layer = scene.view_layers[0]
    layer.use_pass_z = layer.use_pass_object_index = layer.use_pass_position = True
    data = bpy.data.cameras.new("Pano")
    data.type = "PANO"
    kind = model.removesuffix("_RANGES")
    if not hasattr(data, "panorama_type"):
        pytest.skip("this Blender keeps the panoramic settings in Cycles' own properties")
    if kind not in {item.identifier for item in data.bl_rna.properties["panorama_type"].enum_items}:
        pytest.skip(f"this Blender has no {kind} panorama")
    data.panorama_type = kind
    for name, value in MODELS[model].items():
        setattr(data, name, value)
    camera = bpy.data.objects.new("Pano", data)
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location, camera.rotation_euler = (0.3, -0.2, 0.1), (1.2, 0.3, 0.5)
    bpy.ops.mesh.primitive_cube_add(size=20.0)
    bpy.context.active_object.pass_index = 1
    for k, at in enumerate([(3, 0, 0), (-3, 1, 0), (0, 3, 1), (0, -3, -1), (0, 0, 3), (1, 1, -3)], start=2):
        bpy.ops.mesh.primitive_cube_add(size=1.6, location=at, rotation=(0.3 * k, 0.2, 0.1 * k))
        bpy.context.active_object.pass_index = k
    return camera


def cycles_passes(scene, path):
    from rtcore.io.images import read_exr

    exr_output(scene, path)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    return read_exr(path, names="blender")


def sample_error(camera, xs, ys, want, steps=8, h=1e-4):
    """(N,) pixels from each sample point to the image point whose ``camera`` ray is ``want`` (N, 3),
    and the (N,) angle left between them (Gauss-Newton on the camera's own mapping)."""
    x, y = xs.astype(np.float64), ys.astype(np.float64)
    for _ in range(steps):
        D = camera.rays(x, y).directions
        Jx = (camera.rays(x + h, y).directions - camera.rays(x - h, y).directions) / (2 * h)
        Jy = (camera.rays(x, y + h).directions - camera.rays(x, y - h).directions) / (2 * h)
        J = np.stack((Jx, Jy), axis=-1)
        JtJ = np.einsum("nki,nkj->nij", J, J) + 1e-12 * np.eye(2)
        step = np.linalg.solve(JtJ, np.einsum("nki,nk->ni", J, want - D)[..., None])[..., 0]
        step = np.clip(step, -0.01, 0.01)
        x, y = x + step[:, 0], y + step[:, 1]
    left = np.arccos(np.clip(np.sum(camera.rays(x, y).directions * want, axis=1), -1.0, 1.0))
    return np.hypot(x - xs, y - ys), left


@pytest.fixture
def render_export(addon):
    import importlib

    return importlib.import_module(f"{addon.__name__}.render_export")


@pytest.mark.parametrize("model", list(MODELS))
def test_panoramic_rays_are_cycles_rays(fresh_scene, render_export, tmp_path, model):
    scene = fresh_scene
    camera_object = panoramic_scene(scene, model)
    got = cycles_passes(scene, tmp_path / "cycles.exr")
    rt_scene, camera, report = render_export.export_as_render()
    assert camera.panoramic and camera.shape == (48, 64)
    xs, ys = camera.pixel_grid()
    rays = camera.rays()
    traced = rays.valid
    index = got["IndexOB"].reshape(-1)
    # Cycles traces a ray exactly where rtcore does (every ray hits the room)
    np.testing.assert_array_equal(index > 0, traced)
    if model in CIRCLED:
        assert 0 < traced.sum() < len(traced) * 0.95, "the lens leaves pixels without a ray"
        outside = ~traced
        assert (got["Depth"].reshape(-1)[outside] == 1e10).all()
        assert (got["Combined"].reshape(-1, 4)[outside] == (0.0, 0.0, 0.0, 1.0)).all()
    # The first sample's direction, pixel by pixel
    loc = np.array(camera_object.matrix_world.translation)
    offset = got["Position"].reshape(-1, 3).astype(np.float64)[traced] - loc
    distance = np.linalg.norm(offset, axis=1)
    error, left = sample_error(camera, xs[traced], ys[traced], offset / distance[:, None])
    assert left.max() < 1e-5, left.max()
    assert error.max() <= MAX_PX, f"{model}: {error.max():.2e} px"
    # Cycles' Depth of a panoramic camera is the distance along the ray
    np.testing.assert_allclose(got["Depth"].reshape(-1)[traced], distance, rtol=1e-5)


@pytest.mark.parametrize("model", ["EQUIRECTANGULAR_RANGES", "FISHEYE_EQUISOLID", "MIRRORBALL", "CENTRAL_CYLINDRICAL"])
def test_panoramic_render_matches_cycles_depth_and_index(fresh_scene, render_export, tmp_path, model):
    import importlib

    rtcore = importlib.import_module(render_export.__package__ + ".core").rtcore  # the add-on's own copy

    scene = fresh_scene
    panoramic_scene(scene, model)
    got = cycles_passes(scene, tmp_path / "cycles.exr")
    rt_scene, camera, _ = render_export.export_as_render()
    mine = rtcore.render(rt_scene, camera, passes=("depth", "index", "combined"))
    index = got["IndexOB"]
    assert len(np.unique(index)) >= 3  # boxes are in view
    differ = mine["index"] != index
    assert differ.sum() <= 2, f"{differ.sum()} pixels differ"  # boxes are traced as analytic boxes
    same = ~differ & (index > 0)
    # Depth: float32 in Cycles, whose rays differ from rtcore's by up to 1e-5 rad at the mirror ball's
    # rim (measured: there its mapping is singular); grazing hits magnify that
    rel = np.abs(mine["depth"][same] - got["Depth"][same]) / got["Depth"][same]
    assert np.mean(rel <= 1e-4) >= 0.995 and rel.max() <= 1e-3, (np.percentile(rel, 99), rel.max())
    outside = index == 0
    assert np.isinf(mine["depth"][outside]).all()
    assert (mine["combined"][outside] == (0.0, 0.0, 0.0, 1.0)).all()


def test_explain_prints_a_panoramic_pixel(fresh_scene, addon, tmp_path):
    scene = fresh_scene
    panoramic_scene(scene, "FISHEYE_EQUISOLID")
    path = tmp_path / "fisheye.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)

    def explain(x, y, *extra):
        done = subprocess.run([sys.executable, "-m", "rtcore", "explain", str(path), "--pixel", str(x), str(y),
                               *extra], cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout

    result = json.loads(explain(32, 24, "--json"))
    cam = result["camera"]
    assert cam["model"] == "panoramic" and cam["panorama_type"] == "FISHEYE_EQUISOLID" and cam["inside"]
    assert cam["u"] == pytest.approx((32 + 0.5005) / 64) and cam["v"] == pytest.approx((48 - 24 - 0.4995) / 48)
    assert cam["fisheye_lens"] == pytest.approx(8.0) and cam["sensor_size"] == pytest.approx([24 * 64 / 48, 24])
    assert result["ray"]["direction"] == pytest.approx(cam["direction"])
    assert math.isclose(np.linalg.norm(cam["direction"]), 1.0) and result["hit"] is not None
    text = explain(0, 0)
    assert "camera (panoramic, Cycles' FISHEYE_EQUISOLID):" in text
    assert "(outside the lens: Cycles traces no ray)" in text and "hit: none" in text
