"""Headless PNGs follow the scene's colour management as Blender's own PNGs do (issue 11, must-show 4)."""

import importlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender


def hdr_ramp(height=24, width=64):
    """(H, W, 4) linear colours from 0 to 16 (both under and over 1), saturated and grey."""
    x = np.geomspace(1e-4, 16.0, width)
    rows = [x[:, None] * c for c in np.array([[1, 1, 1], [1, 0.2, 0.05], [0.1, 0.8, 0.3], [0.05, 0.1, 1.0],
                                               [0.9, 0.9, 0.1], [0.6, 0.1, 0.9]])]
    rgb = np.concatenate([np.repeat(r[None], height // 6, axis=0) for r in rows], axis=0)
    return np.concatenate((rgb, np.ones(rgb.shape[:2] + (1,))), axis=2).astype(np.float32)


def blender_png(scene, linear, path):
    """Blender's own PNG of ``linear`` (H, W, 4): a float image saved as a render with the scene's view."""
    H, W, _ = linear.shape
    image = bpy.data.images.new("linear", W, H, alpha=True, float_buffer=True)
    image.pixels.foreach_set(np.ascontiguousarray(linear[::-1]).ravel())  # Blender's rows start at the bottom
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "IMAGE"
    settings.file_format, settings.color_mode, settings.color_depth = "PNG", "RGB", "8"
    scene.render.dither_intensity = 0.0
    image.save_render(filepath=str(path), scene=scene)
    bpy.data.images.remove(image)
    from rtcore.io.images import read_png

    return read_png(path)[..., :3]


CASES = {
    "standard": dict(view_transform="Standard"),
    "filmic": dict(view_transform="Filmic"),
    "agx": dict(view_transform="AgX"),
    "agx_punchy_exposure_gamma": dict(view_transform="AgX", look="AgX - Punchy", exposure=0.7, gamma=1.3),
    "filmic_look": dict(view_transform="Filmic", look="Medium High Contrast", exposure=-0.5),
}


@pytest.mark.parametrize("case", list(CASES))
def test_png_equals_blenders_within_1_255(fresh_scene, addon, tmp_path, case):
    colour = importlib.import_module(addon.__name__ + ".headless.colour")
    view = fresh_scene.view_settings
    for key, value in CASES[case].items():
        setattr(view, key, value)
    linear = hdr_ramp()
    want = blender_png(fresh_scene, linear, tmp_path / "blender.png")
    got = colour.display_pixels(linear, colour.view_settings(fresh_scene))
    difference = np.abs(got.astype(int) - want.astype(int))
    print(f"{case}: max difference {difference.max()}/255, {np.mean(difference > 0):.4f} of values differ")
    assert difference.max() <= 1, case
    if case != "standard":  # the view transform is really applied: not plain sRGB
        from rtcore.io.images import png_pixels

        assert np.abs(png_pixels(linear).astype(int)[..., :3] - want.astype(int)).max() > 10


def test_rtcore_render_png_follows_the_files_view_transform(addon, tmp_path):
    """`rtcore render X.blend -o out.png` equals Blender's PNG of the same linear Combined (the EXR)."""
    import subprocess
    import sys
    from pathlib import Path

    from rtcore.io.images import read_exr, read_png

    root = Path(__file__).resolve().parents[2]
    blend = root / "blend" / "planes_cubes.blend"
    for name in ("out.exr", "out.png"):
        args = ["render", blend, "-o", tmp_path / name, "--width", 64, "--mode", "trace", "-q"]
        done = subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=root, capture_output=True,
                              text=True)
        assert done.returncode == 0, done.stderr
    bpy.ops.wm.open_mainfile(filepath=str(blend), load_ui=False)
    scene = bpy.context.scene
    assert scene.view_settings.view_transform != "Standard"  # a PNG in plain sRGB would not pass
    want = blender_png(scene, read_exr(tmp_path / "out.exr")["combined"], tmp_path / "blender.png")
    got = read_png(tmp_path / "out.png")[..., :3]
    assert np.abs(got.astype(int) - want.astype(int)).max() <= 1
