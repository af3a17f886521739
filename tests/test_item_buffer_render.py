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
    from rtcore.itembuffer import exact, strips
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
    for name in exact.FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.hit.any() and (~a.hit).any()
    fast = render(scene, camera, DATA[:4], camera_rays="item-buffer", workers=2, start_method=start_method)
    assert_same_images(fast, render(scene, camera, DATA[:4], camera_rays="traverse"))


@pytest.mark.parametrize("passes", [("index", "depth"), DATA])
def test_a_frame_in_strips_of_tile_columns_on_forked_workers_is_the_traversals(monkeypatch, passes):
    """render()'s strips (rtcore.render.strip_tiles: each forked worker its strip's item-buffer
    frame and tiles) and the frame's passes made at once (frame_images) give the traversal's
    images, bit for bit, over the whole image and a region; and their slow twins (the frame in
    one process, then its tiles cast one batch at a time) the same."""
    import sys

    from rtcore import tolerances

    module = sys.modules["rtcore.render"]
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_STRIP_FRAMES_MIN_PIXELS", 0)
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_STRIPS_PER_WORKER", 3)
    scene, _ = random_scene(6, 60, 40)
    camera = blender_camera((2.0, -10.0, 5.0), (0, 1, 0.8), res=(60, 40), shift_x=0.1)
    ran = []
    strips = module.strip_tiles
    monkeypatch.setattr(module, "strip_tiles", lambda *a, **k: ran.append(1) or strips(*a, **k))
    for region in (None, (7, 3, 53, 37)):
        settings = {"tile_size": 8, "region": region, "workers": 2, "start_method": "fork"}
        slow = render(scene, camera, passes, camera_rays="traverse", **settings)
        assert_same_images(render(scene, camera, passes, camera_rays="item-buffer", **settings), slow)
        assert ran, "the strips did not run"
        assert_same_images(render(scene, camera, passes, camera_rays="item-buffer", workers=1, tile_size=8,
                                  region=region), slow)
        monkeypatch.setattr(module, "STRIP_FRAMES", False)
        monkeypatch.setattr(module, "FRAME_IMAGES", False)
        assert_same_images(render(scene, camera, passes, camera_rays="item-buffer", **settings), slow)
        monkeypatch.setattr(module, "STRIP_FRAMES", True)
        monkeypatch.setattr(module, "FRAME_IMAGES", True)
        assert len(np.unique(slow["index"])) >= 3  # several objects seen


def test_tile_columns_are_grouped_left_to_right_in_strips_of_about_equal_width():
    import sys

    module = sys.modules["rtcore.render"]
    camera = blender_camera((0.0, -10.0, 0.0), (0, 1, 0), res=(1280, 720))
    tile_list = module.tiles(camera, 128)
    groups = module.column_groups(tile_list, 2)
    assert [sorted({t[0] for t in g}) for g in groups] == [[0, 128, 256, 384, 512], [640, 768, 896, 1024, 1152]]
    assert sorted(t for g in groups for t in g) == sorted(tile_list)
    assert len(module.column_groups(tile_list, 40)) == 10  # at most one a column
    assert len(module.column_groups(module.tiles(camera, 128, (100, 0, 300, 720)), 4)) == 2  # its 2 columns


def test_the_fold_of_winning_records_only_is_the_fold_of_every_record(monkeypatch):
    """exact.fold gathering only the winners (FOLD_WINNERS_ONLY) gives the records its slow twin
    (every part joined, then the winners taken) gives, with objects' kept records among the parts."""
    from rtcore.itembuffer import exact
    from rtcore.rays import Hits

    rng = np.random.default_rng(3)

    def part(n, obj, rows, keep=None):
        t = np.round(rng.uniform(1, 3, n), 1)  # (ties)
        hits = Hits(t, rng.integers(0, 9, n), rng.random((n, 2)), rng.random((n, 3)), rng.random((n, 3)),
                    np.full(n, obj))
        return (rows, hits) if keep is None else (rows, hits, keep)

    keep = np.array([0, 2, 3, 7])  # 4 of the 10 records of object 1, for rays 0, 5, 6 and 29
    parts = [part(30, 0, np.arange(30)), part(10, 1, np.array([0, 5, 6, 29]), keep), part(20, 2, np.arange(10, 30))]
    rows, hits = exact.fold(30, parts)
    monkeypatch.setattr(exact, "FOLD_WINNERS_ONLY", False)
    rows_slow, hits_slow = exact.fold(30, parts)
    np.testing.assert_array_equal(rows, rows_slow)
    for name in exact.FIELDS:
        np.testing.assert_array_equal(getattr(hits, name), getattr(hits_slow, name), err_msg=name)
    assert set(hits.obj) == {0, 1, 2}


def _sheared_instances():
    """60 instances (negative scales, shears, chains of two) of two meshes, and a plain cube."""
    from rtcore.camera import Camera
    from rtcore.scene import Scene
    from rtcore.shapes.instance import Instance
    from rtcore.shapes.mesh import Mesh

    rng = np.random.default_rng(3)
    parts, scene = [Mesh.icosphere(2, radius=0.5), Mesh.cube(0.8)], Scene()
    for k in range(60):
        M = np.eye(4)
        M[:3, :3] = np.diag(rng.choice([-1, 1], 3) * rng.uniform(0.3, 1.2, 3)) @ (
            np.eye(3) + np.triu(rng.uniform(-0.8, 0.8, (3, 3)), 1))
        M[:3, 3] = rng.uniform(-4, 4, 3)
        inner = Instance(parts[k % 2], M)
        scene.add(inner if k % 3 else Instance(inner, np.diag([1.0, -1.0, 1.0, 1.0])), index=k + 1)
    scene.add(Mesh.cube(1.0, center=(0, 0, 6)), index=99)
    return scene, Camera.look_at((1, -14, 4), (0, 0, 0), width=64, height=48)


@pytest.mark.parametrize("which", ["random", "sheared"])
def test_lean_records_and_their_twins(monkeypatch, which):
    """A lean frame (frame_hits(lean=True): no uv or normals) has the full frame's t, prim and obj
    at every pixel; the full frame is the same with the direction scales found again
    (exact.KEPT_SCALES) and every (ray, member) key sorted (exact.SORT_SEVERAL_ONLY)."""
    from rtcore import itembuffer
    from rtcore.itembuffer import exact
    from rtcore.rays import TraceOptions

    scene, camera = random_scene(7, 48, 36) if which == "random" else _sheared_instances()
    options = TraceOptions()
    xs, ys = (a.ravel() for a in np.mgrid[0:camera.width, 0:camera.height])
    full = itembuffer.frame_hits(scene, camera, options)
    lean = itembuffer.frame_hits(scene, camera, options, lean=True)
    np.testing.assert_array_equal(lean.rows, full.rows)
    np.testing.assert_array_equal(lean.hit_of, full.hit_of)
    for name in ("t", "prim", "obj"):
        np.testing.assert_array_equal(getattr(lean.hits, name), getattr(full.hits, name), err_msg=name)
    assert lean.hits.uv is None and lean.hits.normal is None and lean.hits.shading_normal is None
    monkeypatch.setattr(exact, "KEPT_SCALES", False)
    monkeypatch.setattr(exact, "SORT_SEVERAL_ONLY", False)
    again = itembuffer.frame_hits(scene, camera, options).at(xs, ys)
    got = full.at(xs, ys)
    for name in exact.FIELDS:
        np.testing.assert_array_equal(getattr(got, name), getattr(again, name), err_msg=name)
    assert len(np.unique(got.obj)) > 10 if which == "sheared" else got.hit.any()


def test_the_nearest_record_of_each_ray_and_member_sorting_only_the_rays_with_several(monkeypatch):
    from rtcore.itembuffer import exact

    rng = np.random.default_rng(5)
    for n in (0, 1, 7, 500):
        rows = np.sort(rng.integers(0, max(1, n // 3), n))
        slot, face = rng.integers(0, 4, n), rng.permutation(n)
        t = np.round(rng.uniform(1, 2, n), 1)  # ties, broken by the face
        fast = exact.nearest_per_member(rows, slot, t, face, 4)
        monkeypatch.setattr(exact, "SORT_SEVERAL_ONLY", False)
        np.testing.assert_array_equal(fast, exact.nearest_per_member(rows, slot, t, face, 4))
        monkeypatch.setattr(exact, "SORT_SEVERAL_ONLY", True)
        assert len(fast) == len(set(zip(rows.tolist(), slot.tolist())))


def test_the_command_lines_progress_bar_starts_no_thread():
    """tqdm starts a monitor thread even for a bar it disables; with a thread running, the
    render's workers are spawned, not forked, and a frame does not go in strips
    (rtcore.workers.start_method): the command line's bar starts none."""
    import threading

    from rtcore.commandline import progress_bar

    before = {t.name for t in threading.enumerate()}
    with progress_bar(60) as bar:
        bar.step()
        assert {t.name for t in threading.enumerate()} == before
