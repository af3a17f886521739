"""render(camera_rays=...): the item buffer and the traversal give the same images, bit for bit,
and a frame of camera rays alone builds no structure (counted by ``rtcore.accel.BUILT``)."""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import accel, cli, scenefile
from rtcore.io.images import read_exr
from rtcore.render import render
from tests.scenes_random import random_scene
from tests.test_item_buffer import blender_camera

DATA = ("depth", "index", "normal", "position", "distance", "object", "diffcol", "combined")


def assert_same_images(a, b):
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize("seed", (0, 4))
def test_every_pass_of_cast_mode_is_the_traversals(seed):
    scene, camera = random_scene(seed, 48, 36)
    fast = render(scene, camera, DATA, camera_rays="item-buffer", tile_size=16)
    slow = render(scene, camera, DATA, camera_rays="traverse", tile_size=16)
    assert_same_images(fast, slow)


def test_trace_and_forward_modes_samples_regions_and_workers():
    scene, _ = random_scene(2, 40, 30)
    camera = blender_camera((2.0, -10.0, 5.0), (0, 1, 0.8), res=(40, 30), shift_x=0.1)
    for settings in ({"mode": "trace", "max_depth": 2}, {"mode": "forward", "photons": 3000}, {"samples": 4},
                     {"region": (5, 3, 33, 25)},
                     {"workers": 2, "start_method": "fork"}):
        fast = render(scene, camera, DATA, camera_rays="item-buffer", **settings)
        slow = render(scene, camera, DATA, camera_rays="traverse", **settings)
        assert_same_images(fast, slow)


def test_camera_rays_alone_build_no_structure():
    scene, camera = random_scene(1, 40, 30)
    before = sum(accel.BUILT.values())
    render(scene, camera, ("index", "depth", "normal", "combined"), camera_rays="item-buffer")
    assert sum(accel.BUILT.values()) == before
    render(scene, camera, ("index", "depth"), camera_rays="auto")  # auto takes the item buffer here
    assert sum(accel.BUILT.values()) == before
    render(scene, camera, ("index", "depth"), mode="trace", camera_rays="item-buffer")  # shadow rays need them
    built = sum(accel.BUILT.values())
    assert built > before
    render(scene, camera, ("index", "depth"), mode="trace", camera_rays="item-buffer")  # kept between frames
    assert sum(accel.BUILT.values()) == built


def test_the_command_line_names_the_camera_rays_and_gives_one_exr(tmp_path, capsys):
    scene, camera = random_scene(5, 40, 30)
    path = scenefile.save(scene, tmp_path / "scene.json", camera=camera)
    images = {}
    for way in ("auto", "traverse"):
        out = tmp_path / f"{way}.exr"
        assert cli.main(["render", str(path), "-o", str(out), "--passes", "index,depth", "--camera-rays", way]) == 0
        line = capsys.readouterr().out
        images[way] = read_exr(out)
        if way == "auto":
            assert "camera rays item-buffer, 0 structures built" in line
        else:
            assert "camera rays traverse" in line and "0 structures built" not in line
    assert_same_images(images["auto"], images["traverse"])
    with pytest.raises(SystemExit) as usage:
        cli.main(["render", str(path), "-o", str(tmp_path / "x.exr"), "--camera-rays", "fast"])
    assert usage.value.code == 2


def test_esc_during_the_item_buffers_frame():
    import threading

    from rtcore.render import Cancelled

    scene, camera = random_scene(3, 40, 30)
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(Cancelled, match="after 0 of"):
        render(scene, camera, ("depth",), camera_rays="item-buffer", cancel=cancel)


@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_the_frame_in_strips_on_workers_is_one_process_frame(monkeypatch, start_method):
    """The item buffer on 2 workers, the region in 6 vertical strips joined, gives every pixel
    the record one process gives it (rtcore.itembuffer.strips), and the same images."""
    from rtcore import itembuffer, tolerances
    from rtcore.itembuffer import strips
    from rtcore.rays import TraceOptions

    monkeypatch.setattr(tolerances, "ITEM_BUFFER_STRIPS_PER_WORKER", 3)
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_STRIPS_MIN_TRIANGLES", 0)
    scene, camera = random_scene(3, 40, 30)
    region = (3, 2, 37, 28)
    one = itembuffer.frame_hits(scene, camera, TraceOptions(), region)
    joined = strips.frame_hits_on(scene, camera, TraceOptions(), region, workers=2, start_method=start_method)
    assert joined.region == region and joined.rays is None and joined.pairs.shape == one.pairs.shape
    np.testing.assert_array_equal(joined.pairs, one.pairs)
    ys, xs = np.mgrid[region[1]:region[3], region[0]:region[2]]
    a, b = one.at(xs.ravel(), ys.ravel()), joined.at(xs.ravel(), ys.ravel())
    for name in ("t", "prim", "uv", "normal", "shading_normal", "obj"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.hit.any() and (~a.hit).any()
    fast = render(scene, camera, DATA[:4], camera_rays="item-buffer", workers=2, start_method=start_method)
    assert_same_images(fast, render(scene, camera, DATA[:4], camera_rays="traverse"))
