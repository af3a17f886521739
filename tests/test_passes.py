"""The pass table drives the images render makes and the EXR layout images.py writes."""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np
import OpenImageIO as oiio
import pytest

from rtcore import Camera, Material, Motion, Scene, Sphere, render
from rtcore import passes as passes_module
from rtcore.io import images
from rtcore.io.images import read_exr, write_exr
from rtcore.passes import (
    DEFAULT_PASSES, DEPTH_BACKGROUND, EXR_PASSES, HEATMAP_PASSES, PASSES, PNG_PASSES, RENDER_RESULT_PASSES,
    by_blender_name, check_names,
)


def every_pass():
    """All passes of a small sphere, whose corners see the background."""
    scene = Scene()
    ball = scene.add(Sphere((0, 0, 0), 1), name="ball", index=3, material="grey")
    ball.motion = Motion([np.eye(4), np.diag([1.5, 1.0, 1.0, 1.0])])  # grows: a Vector to see
    scene.materials["grey"] = Material()  # a Principled: diffuse and glossy closures (DiffCol, GlossCol)
    camera = Camera.look_at(eye=(0, -4, 0), target=(0, 0, 0), width=12, height=9)
    return render(scene, camera, passes=PASSES)


def file_channels(path) -> list[str]:
    """Channel names of every part of an image file, in file order."""
    inp = oiio.ImageInput.open(str(path))
    names, k = [], 0
    while inp.seek_subimage(k, 0):
        names += list(inp.spec().channelnames)
        k += 1
    inp.close()
    return names


def raw_pixels(path) -> np.ndarray:
    """(H, W, C) float32 of a single-part file, as stored."""
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
    inp.close()
    return np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)


# -- the table ----------------------------------------------------------------------------


def test_table_holds_blenders_names_and_the_output_sets():
    blender = {name: (row.blender, row.channels) for name, row in PASSES.items() if row.blender_native}
    assert blender == {"combined": ("Combined", "RGBA"), "depth": ("Depth", "Z"), "index": ("IndexOB", "X"),
                       "normal": ("Normal", "XYZ"), "position": ("Position", "XYZ"), "diffcol": ("DiffCol", "RGB"),
                       "glosscol": ("GlossCol", "RGB"), "vector": ("Vector", "XYZW"), "emit": ("Emit", "RGB"),
                       "env": ("Env", "RGB"), "diffdir": ("DiffDir", "RGB"), "diffind": ("DiffInd", "RGB"),
                       "glossdir": ("GlossDir", "RGB"), "glossind": ("GlossInd", "RGB"), "ao": ("AO", "RGB"),
                       "transcol": ("TransCol", "RGB"), "transdir": ("TransDir", "RGB"), "transind": ("TransInd", "RGB")}
    assert by_blender_name("Diffuse Direct") is PASSES["diffdir"] is by_blender_name("DiffDir")  # bpy 5 / 4
    assert PASSES["depth"].file_background == DEPTH_BACKGROUND == 1e10
    assert PASSES["depth"].background == np.inf
    assert by_blender_name("Object Index") is PASSES["index"] is by_blender_name("IndexOB")
    assert by_blender_name("Diffuse Color") is PASSES["diffcol"] is by_blender_name("DiffCol")  # bpy 5 / 4
    assert by_blender_name("Transmission Direct") is PASSES["transdir"] is by_blender_name("TransDir")
    assert by_blender_name("Cryptomatte") is None
    assert DEFAULT_PASSES == RENDER_RESULT_PASSES == ("combined", "depth", "index", "normal")
    assert EXR_PASSES == ("combined", "depth", "index", "normal", "position")
    assert PNG_PASSES == ("combined", "visits", "tests") and HEATMAP_PASSES == ("visits", "tests")
    assert isinstance(PASSES, MappingProxyType)
    with pytest.raises(dataclasses.FrozenInstanceError):
        PASSES["depth"].blender = "Z"


def test_check_names_drops_repeats_and_names_the_unknown():
    assert check_names(["depth", "combined", "depth"]) == ("depth", "combined")
    with pytest.raises(ValueError, match=r"^pass 'zdepth': expected one of combined, depth, index, normal"):
        check_names(["depth", "zdepth"])


def test_render_images_have_the_tables_shape_dtype_and_background():
    out = every_pass()
    assert tuple(out) == tuple(PASSES)
    for name, row in PASSES.items():
        image = out[name]
        assert image.shape == row.shape(9, 12) and image.dtype == row.dtype, name
        corner = image[0, 0]
        if name == "combined":
            assert corner[3] == 0.0                                  # the world colour, alpha 0
        elif name == "env":
            assert np.allclose(corner, 0.05), name                   # the world, seen directly
        elif not row.counter:
            assert np.all(corner == row.background), name            # a miss holds the table's background
        if name not in ("emit", "diffind", "glossind", "transcol", "transdir", "transind"):  # (no emitter, no glass;
            # a lone ball sees no indirect light)
            assert not np.all(image == image[0, 0]), name            # and the sphere something else
    region = render(Scene(), Camera.look_at(eye=(0, -4, 0), target=(0, 0, 0), width=4, height=3), passes=PASSES,
                    region=(0, 0, 2, 2))
    for name, row in PASSES.items():
        if name != "combined":
            assert np.all(region[name][2:] == row.empty(1, 4)), name  # outside the region: untouched background


# -- the EXR layout -----------------------------------------------------------------------


def test_every_pass_is_written_with_the_tables_channel_names(tmp_path):
    out = every_pass()
    path = write_exr(tmp_path / "all.exr", out)
    expected = [c for row in PASSES.values() for c in row.channel_names()]
    assert sorted(file_channels(path)) == sorted(expected)           # EXR keeps channels sorted by name
    assert expected[:5] == ["ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B",
                            "ViewLayer.Combined.A", "ViewLayer.Depth.Z"]
    assert "ViewLayer.IndexOB.X" in expected and "ViewLayer.Normal.Z" in expected
    assert "Depth.Z" in file_channels(write_exr(tmp_path / "bare.exr", out, layer=None))


def test_depth_background_is_1e10_in_the_file_and_inf_again_after_from_file(tmp_path):
    out = every_pass()
    path = write_exr(tmp_path / "all.exr", out)
    raw = raw_pixels(path)
    names = file_channels(path)
    for name in ("depth", "distance"):
        stored = raw[:, :, names.index(PASSES[name].channel_names()[0])]
        miss = np.isinf(out[name])
        assert miss.any() and (~miss).any()
        assert np.all(stored[miss] == np.float32(1e10)), name
        assert np.array_equal(stored[~miss], out[name][~miss].astype(np.float32)), name
    back = read_exr(path)
    for name, row in PASSES.items():
        restored = row.from_file(back[name])
        assert restored.dtype == row.dtype and restored.shape == out[name].shape, name
        assert np.array_equal(restored, out[name].astype(np.float32).astype(row.dtype)), name


def test_a_changed_row_changes_the_file(tmp_path, monkeypatch):
    """The writer reads the table, not a list of its own: rename a pass and its channels follow."""
    renamed = dict(PASSES)
    renamed["depth"] = dataclasses.replace(PASSES["depth"], blender="Zed", file_background=-1.0)
    monkeypatch.setattr(images, "PASSES", MappingProxyType(renamed))
    depth = np.array([[1.0, np.inf]])
    path = write_exr(tmp_path / "zed.exr", {"depth": depth})
    assert file_channels(path) == ["ViewLayer.Zed.Z"]
    assert raw_pixels(path)[0, :, 0].tolist() == [1.0, -1.0]
    assert passes_module.PASSES["depth"].blender == "Depth"          # the real table is untouched


def test_every_row_of_the_table_has_one_function_computing_it():
    """A pass owns how it is computed: one function per row (rtcore.pass_values), no function
    without a row, and the render looks them up (a row without one fails here first)."""
    from rtcore import pass_values

    assert set(pass_values.COMPUTE) == set(PASSES), "rows without a function: " + ", ".join(
        sorted(set(PASSES) - set(pass_values.COMPUTE)))
    assert all(callable(f) and f.__doc__ for f in pass_values.COMPUTE.values())
    with pytest.raises(ValueError, match="computed twice"):
        pass_values.computes("depth")(lambda tile: None)
    with pytest.raises(ValueError, match="no row"):
        pass_values.computes("albedo")(lambda tile: None)


def test_a_pass_is_computed_by_its_own_function(monkeypatch):
    """render() asks the table's function of each pass, over one Tile context."""
    from rtcore import Camera, Scene, Sphere, render
    from rtcore import pass_values

    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1.0), index=3)
    camera = Camera.look_at(eye=(0, -5, 0), target=(0, 0, 0), width=8, height=6)
    seen = []

    def depth_plus_one(tile):
        seen.append((tile.tile, tile.rays.origins.shape, tile.hits.t.shape))
        return np.where(tile.hit, 1.0, np.inf)

    monkeypatch.setitem(pass_values.COMPUTE, "depth", depth_plus_one)
    images = render(scene, camera, ("depth", "index"), camera_rays="traverse")
    assert seen == [((0, 0, 8, 6), (48, 3), (48,))]
    assert set(np.unique(images["depth"])) == {1.0, np.inf} and images["index"].max() == 3
    # The item buffer's frame: one context for the pixels its items cover (the others see nothing)
    seen.clear()
    framed = render(scene, camera, ("depth", "index"), camera_rays="item-buffer")
    assert len(seen) == 1 and seen[0][0] == (0, 0, 8, 6) and seen[0][1][0] == seen[0][2][0] <= 48
    for name in images:
        np.testing.assert_array_equal(framed[name], images[name])
