"""Pass images: multilayer EXR as Blender writes it, PNG of Combined, atomic writes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from rtcore import Camera, Scene, Sphere, render
from rtcore.io import atomic, images
from rtcore.io.images import DEPTH_BACKGROUND, read_exr, read_png, write_exr, write_passes, write_png

H, W = 5, 7

BLENDER_45_CHANNELS = (
    "ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B", "ViewLayer.Combined.A",
    "ViewLayer.Depth.Z", "ViewLayer.IndexOB.X", "ViewLayer.Normal.X", "ViewLayer.Normal.Y", "ViewLayer.Normal.Z",
    "ViewLayer.Position.X", "ViewLayer.Position.Y", "ViewLayer.Position.Z",
)


def random_passes(seed=0):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.1, 100, (H, W)).astype(np.float32)
    depth[0, :3] = np.inf
    return {
        "combined": rng.normal(0.5, 1.0, (H, W, 4)).astype(np.float32),
        "depth": depth,
        "index": rng.integers(0, 1000, (H, W)).astype(np.float32),
        "normal": rng.normal(size=(H, W, 3)).astype(np.float32),
        "position": (rng.normal(size=(H, W, 3)) * 1e5).astype(np.float32),
    }


def exr_spec(path):
    inp = oiio.ImageInput.open(str(path))
    specs = []
    k = 0
    while inp.seek_subimage(k, 0):
        specs.append(inp.spec())
        k += 1
    inp.close()
    return specs


# -- EXR --------------------------------------------------------------------------------


def test_exr_round_trip_exact(tmp_path):
    passes = random_passes()
    path = write_exr(tmp_path / "out.exr", passes)
    back = read_exr(path)
    assert set(back) == set(passes)
    for name, image in passes.items():
        expected = np.where(np.isinf(image), np.float32(DEPTH_BACKGROUND), image) if name == "depth" else image
        assert back[name].dtype == np.float32 and back[name].shape == image.shape, name
        assert np.array_equal(back[name], expected), name
    assert back["depth"][0, 0] == np.float32(1e10)


def test_exr_layout_is_blender_45s(tmp_path):
    path = write_exr(tmp_path / "out.exr", random_passes())
    specs = exr_spec(path)
    assert len(specs) == 1                                       # one part, as bpy 4.5 writes
    spec = specs[0]
    assert set(spec.channelnames) == set(BLENDER_45_CHANNELS) and spec.nchannels == 12
    assert spec.format == oiio.FLOAT
    assert spec.getattribute("BlenderMultiChannel") == "Blender V2.55.1 and newer"
    assert spec.getattribute("compression") == "zip"


def test_exr_without_layer_prefix(tmp_path):
    path = write_exr(tmp_path / "out.exr", random_passes(), layer=None)
    assert "Combined.R" in exr_spec(path)[0].channelnames
    assert set(read_exr(path)) == {"combined", "depth", "index", "normal", "position"}


def test_exr_row_zero_is_top(tmp_path):
    depth = np.arange(H * W, dtype=np.float32).reshape(H, W)
    path = write_exr(tmp_path / "d.exr", {"depth": depth})
    inp = oiio.ImageInput.open(str(path))
    top_left = inp.read_image(0, 0, 0, 1, "float")[0, 0]
    inp.close()
    assert top_left == 0.0 and np.array_equal(read_exr(path)["depth"], depth)


def test_render_output_round_trip(tmp_path):
    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1), name="ball", index=3)
    camera = Camera.look_at(eye=(0, -4, 0), target=(0, 0, 0), width=12, height=9)
    out = render(scene, camera, passes=("combined", "depth", "index", "normal", "position", "distance", "object"))
    back = read_exr(write_exr(tmp_path / "r.exr", out))
    for name, image in out.items():
        expected = image.astype(np.float32)
        if name in ("depth", "distance"):
            expected = np.where(np.isinf(image), np.float32(1e10), expected)
        assert np.array_equal(back[name], expected), name
    assert set(np.unique(back["index"])) == {0.0, 3.0}


def _write_multipart(path, parts):
    """A file laid out as bpy 5.x writes it: one part per pass."""
    out = oiio.ImageOutput.create(str(path))
    specs = []
    for part, (channels, _) in parts.items():
        spec = oiio.ImageSpec(W, H, len(channels), "float")
        spec.channelnames = tuple(f"ViewLayer.{part}.{c}" for c in channels)
        spec.attribute("oiio:subimagename", f"ViewLayer.{part}")
        specs.append(spec)
    assert out.open(str(path), specs)
    for k, (_, pixels) in enumerate(parts.values()):
        if k:
            assert out.open(str(path), specs[k], "AppendSubimage")
        assert out.write_image(np.ascontiguousarray(pixels))
    out.close()


def test_read_blender_5_multipart_layout(tmp_path):
    rng = np.random.default_rng(5)
    parts = {
        "Combined": ("RGBA", rng.random((H, W, 4), dtype=np.float32)),
        "Depth": ("Z", rng.random((H, W, 1), dtype=np.float32)),
        "Position": ("XYZ", rng.random((H, W, 3), dtype=np.float32)),
        "Normal": ("XYZ", rng.random((H, W, 3), dtype=np.float32)),
        "Object Index": ("X", rng.random((H, W, 1), dtype=np.float32)),
    }
    path = tmp_path / "b5.exr"
    _write_multipart(path, parts)
    assert len(exr_spec(path)) == 5
    back = read_exr(path)
    assert np.array_equal(back["combined"], parts["Combined"][1])
    assert np.array_equal(back["depth"], parts["Depth"][1][..., 0])
    assert np.array_equal(back["position"], parts["Position"][1])   # every subimage, not just the first
    assert np.array_equal(back["normal"], parts["Normal"][1])
    assert np.array_equal(back["index"], parts["Object Index"][1][..., 0])
    assert set(read_exr(path, names="blender")) == {"Combined", "Depth", "Position", "Normal", "IndexOB"}


CYCLES_SCRIPT = r"""
import sys, bpy
sc = bpy.context.scene
for o in list(bpy.data.objects):
    if o.type != 'CAMERA':
        bpy.data.objects.remove(o)
bpy.ops.mesh.primitive_uv_sphere_add(location=(0, 0, 0))
bpy.context.object.pass_index = 3
sc.render.engine = 'CYCLES'; sc.cycles.device = 'CPU'; sc.cycles.samples = 1
sc.cycles.use_adaptive_sampling = False; sc.cycles.use_denoising = False
sc.render.resolution_x = 8; sc.render.resolution_y = 6; sc.render.resolution_percentage = 100
vl = sc.view_layers[0]
vl.use_pass_z = vl.use_pass_object_index = vl.use_pass_position = vl.use_pass_normal = True
s = sc.render.image_settings
if hasattr(s, 'media_type'):
    s.media_type = 'MULTI_LAYER_IMAGE'
s.file_format = 'OPEN_EXR_MULTILAYER'; s.color_depth = '32'
sc.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
"""


@pytest.mark.blender
def test_read_a_cycles_exr_and_match_its_names(tmp_path):
    """Render with Cycles through bpy, read it back, and check our writer's channel
    names and part layout are the ones this Blender writes."""
    pytest.importorskip("bpy")
    script = tmp_path / "render_with_cycles.py"   # not "cycles.py": that would shadow the add-on
    script.write_text(CYCLES_SCRIPT)
    path = tmp_path / "cycles.exr"
    run = subprocess.run([sys.executable, str(script), str(path)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    back = read_exr(path)
    assert set(back) == {"combined", "depth", "index", "normal", "position"}
    assert back["depth"].max() == np.float32(1e10) and back["depth"].min() < 20
    assert set(np.unique(back["index"])) == {0.0, 3.0}
    assert back["combined"].shape == (6, 8, 4)
    import bpy

    cycles_channels = [c for spec in exr_spec(path) for c in spec.channelnames]
    ours = exr_spec(write_exr(tmp_path / "ours.exr", back))
    if bpy.app.version < (5, 0, 0):
        assert len(exr_spec(path)) == 1 and set(cycles_channels) == set(ours[0].channelnames)
    else:
        assert "ViewLayer.Object Index.X" in cycles_channels


# -- PNG --------------------------------------------------------------------------------


def test_srgb_encode_known_values():
    x = np.array([-1.0, 0.0, 0.0031308, 0.18, 0.5, 1.0, 2.0, np.nan])
    expected = np.array([0.0, 0.0, 12.92 * 0.0031308, 1.055 * 0.18 ** (1 / 2.4) - 0.055,
                         1.055 * 0.5 ** (1 / 2.4) - 0.055, 1.0, 1.0, 0.0])
    assert np.allclose(images.srgb_encode(x), expected, rtol=0, atol=1e-15)
    assert images.png_pixels(np.array([[[0.5, 0.0, 1.0, 0.25]]])).tolist() == [[[188, 0, 255]]]


def test_png_written_8bit_srgb(tmp_path):
    rng = np.random.default_rng(2)
    combined = rng.uniform(0, 1, (H, W, 4)).astype(np.float32)
    path = write_png(tmp_path / "c.png", combined)
    pixels = read_png(path)
    assert pixels.dtype == np.uint8 and pixels.shape == (H, W, 3)
    assert np.array_equal(pixels, np.floor(images.srgb_encode(combined[..., :3]) * 255 + 0.5).astype(np.uint8))
    rgba = read_png(write_png(tmp_path / "a.png", combined, alpha=True))
    assert rgba.shape == (H, W, 4)
    assert np.array_equal(rgba[..., 3], np.floor(combined[..., 3].astype(np.float64) * 255 + 0.5).astype(np.uint8))


def test_write_passes_by_extension(tmp_path):
    passes = random_passes()
    assert len(exr_spec(write_passes(tmp_path / "a.exr", passes))[0].channelnames) == 12
    assert read_png(write_passes(tmp_path / "a.png", passes)).shape == (H, W, 3)
    with pytest.raises(images.ImageFileError, match=r"a\.jpg: unsupported output format '\.jpg'"):
        write_passes(tmp_path / "a.jpg", passes)
    with pytest.raises(images.ImageFileError, match="needs the combined pass"):
        write_passes(tmp_path / "b.png", {"depth": passes["depth"]})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr", "a.png"]


def test_read_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"not an exr at all")
    with pytest.raises(images.ImageFileError) as info:
        read_exr(bad)
    assert "\n" not in str(info.value) and "bad.exr" in str(info.value)
    with pytest.raises(FileNotFoundError):
        read_exr(tmp_path / "missing.exr")


# -- atomic writes ----------------------------------------------------------------------


def _half_write(self, pixels):
    """An OIIO write that fails midway, after some bytes reached the file."""
    raise OSError("disk full (simulated)")


@pytest.mark.parametrize("writer", ["exr", "png"])
def test_failed_write_leaves_the_old_file(tmp_path, monkeypatch, writer):
    target = tmp_path / f"out.{writer}"
    target.write_bytes(b"previous content")
    os.chmod(target, 0o644)

    real_write = images._write_oiio

    def failing(oiio_module, tmp, spec, pixels, path):
        real_write(oiio_module, tmp, spec, pixels, path)     # the temp file is complete ...
        assert tmp.stat().st_size > 0 and tmp.parent == target.parent
        raise OSError("disk full (simulated)")                 # ... and the write still fails

    monkeypatch.setattr(images, "_write_oiio", failing)
    with pytest.raises(OSError, match="simulated"):
        write_passes(target, random_passes())
    assert target.read_bytes() == b"previous content"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]   # no temp file left


def test_interrupted_write_leaves_nothing(tmp_path, monkeypatch):
    target = tmp_path / "new.exr"

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(images, "_write_oiio", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_exr(target, random_passes())
    assert list(tmp_path.iterdir()) == []


def test_failed_rename_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "out.exr"
    write_exr(target, random_passes(1))
    before = target.read_bytes()

    def no_replace(src, dst):
        raise PermissionError(13, "Permission denied (simulated)", str(dst))

    monkeypatch.setattr(atomic.os, "replace", no_replace)
    with pytest.raises(PermissionError):
        write_exr(target, random_passes(2))
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.exr"]


def test_atomic_file_has_ordinary_permissions(tmp_path):
    path = write_png(tmp_path / "p.png", np.zeros((2, 2, 4), np.float32))
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_atomic_open_missing_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        with atomic.atomic_open(tmp_path / "nope" / "x.bin") as f:
            f.write(b"x")
