"""F12 with engine RTCORE (must-show 1): the Render Result holds Combined, Depth,
IndexOB and Normal, equal to a direct rtcore render of the exported scene."""

import hashlib
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from ..timing import STOP_SECONDS  # noqa: E402
from .scenes import basic_scene, data_fingerprint, exr_output  # noqa: E402


def direct_render(addon, scene):
    """The same export and render, called directly (rows from the top, inf background)."""
    rtcore = addon.core.rtcore
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rt_scene, camera, _ = addon.exporter.export_scene(depsgraph, visibility="RENDER")
    return rtcore.render(rt_scene, camera, passes=("combined", "depth", "index", "normal"),
                         options=addon.settings.trace_options(scene.rtcore)), camera


def test_f12_writes_all_four_passes(fresh_scene, addon, tmp_path):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    basic_scene(scene)
    exr_output(scene, tmp_path / "f12.exr")
    started = time.perf_counter()
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    print(f"F12 64x48: {time.perf_counter() - started:.3f} s")
    got = read_exr(tmp_path / "f12.exr", names="blender")
    assert {"Combined", "Depth", "IndexOB", "Normal"} <= set(got)
    want, camera = direct_render(addon, scene)
    assert got["Depth"].shape == (48, 64)
    # Per pixel: the EXR holds the direct render in float32, background depth 1e10
    depth = np.where(np.isfinite(want["depth"]), want["depth"], 1e10).astype(np.float32)
    np.testing.assert_array_equal(got["Depth"], depth)
    np.testing.assert_array_equal(got["IndexOB"], want["index"].astype(np.float32))
    np.testing.assert_array_equal(got["Normal"], want["normal"].astype(np.float32))
    np.testing.assert_array_equal(got["Combined"], want["combined"])
    # Every object shows up, and the background too
    assert set(np.unique(got["IndexOB"])) == {0.0, 1.0, 2.0, 3.0}
    assert (got["Depth"] == 1e10).any()


def test_resolution_percentage_and_border(fresh_scene, addon, tmp_path):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    basic_scene(scene)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 128, 96, 50
    render = scene.render
    render.use_border, render.use_crop_to_border = True, False
    render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y = 0.25, 0.75, 0.0, 0.5
    exr_output(scene, tmp_path / "border.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    got = read_exr(tmp_path / "border.exr", names="blender")
    assert got["Depth"].shape == (48, 64)
    want, _ = direct_render(addon, scene)
    depth = np.where(np.isfinite(want["depth"]), want["depth"], 1e10).astype(np.float32)
    # Inside the border (x 16..48, bottom half = rows 24..48 from the top): the render
    inside = np.zeros((48, 64), bool)
    inside[24:48, 16:48] = True
    np.testing.assert_array_equal(got["Depth"][inside], depth[inside])
    np.testing.assert_array_equal(got["IndexOB"][inside], want["index"][inside].astype(np.float32))
    # Outside: nothing rendered (Blender fills it with the empty background)
    assert (got["IndexOB"][~inside] == 0).all()
    assert (got["IndexOB"][inside] > 0).any()


def test_cancel_stops_between_tiles_and_leaves_the_file_unchanged(fresh_scene, addon, tmp_path, monkeypatch):
    scene = fresh_scene
    basic_scene(scene)
    scene.render.resolution_x, scene.render.resolution_y = 256, 192  # 12 tiles of 64x64
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    before = hashlib.sha256(blend.read_bytes()).hexdigest()
    data_before = data_fingerprint()
    # Esc after the third tile: the engine's test_break check turns True, as when the user presses it
    calls, stopped_at = [], []

    def should_stop(self):
        calls.append(time.perf_counter())
        if len(calls) >= 3 and not stopped_at:
            stopped_at.append(time.perf_counter())
        return bool(stopped_at)

    engine = addon.engine.RTCoreRenderEngine
    monkeypatch.setattr(engine, "should_stop", should_stop)
    bpy.ops.render.render()
    elapsed = time.perf_counter() - stopped_at[0]
    print(f"cancel: stopped {elapsed * 1000:.1f} ms after Esc, after 3 of 12 tiles")
    assert len(calls) == 3
    assert elapsed < STOP_SECONDS
    # The file on disk and the data in memory are unchanged by the render
    assert hashlib.sha256(blend.read_bytes()).hexdigest() == before
    assert data_fingerprint() == data_before
    # A full render after the cancelled one changes nothing either
    monkeypatch.undo()
    bpy.ops.render.render()
    assert data_fingerprint() == data_before
    assert hashlib.sha256(blend.read_bytes()).hexdigest() == before


def test_trace_mode_and_samples_reach_rtcore(fresh_scene, addon, tmp_path):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    basic_scene(scene)
    scene.rtcore.mode, scene.rtcore.samples, scene.rtcore.max_depth = "TRACE", 2, 2
    exr_output(scene, tmp_path / "trace.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    got = read_exr(tmp_path / "trace.exr", names="blender")
    kwargs = addon.settings.render_arguments(scene.rtcore)
    assert kwargs == {"mode": "trace", "samples": 2, "max_depth": 2, "camera_rays": "auto"}
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    want = rtcore.render(rt_scene, camera, passes=("combined", "index"), options=addon.settings.trace_options(scene.rtcore), **kwargs)
    np.testing.assert_array_equal(got["IndexOB"], want["index"].astype(np.float32))
    np.testing.assert_array_equal(got["Combined"], want["combined"])


def test_export_errors_are_reported(fresh_scene, addon):
    basic_scene(fresh_scene)
    if "CUSTOM" not in {i.identifier for i in bpy.types.Camera.bl_rna.properties["type"].enum_items}:
        pytest.skip("this Blender has no custom camera (the one kind rtcore refuses)")
    fresh_scene.camera.data.type = "CUSTOM"
    with pytest.raises(RuntimeError, match="rtcore: camera Camera: custom cameras are not supported"):
        bpy.ops.render.render()


def _spawn_pool_only(addon, monkeypatch):
    """Record the spawn pools rtcore starts, and fail any fork (Blender is multi-threaded)."""
    import os

    pools = addon.core.rtcore.workers
    started, real = [], pools.spawned_map

    def spawned_map(function, shared, items, workers, check=None):
        started.append(workers)
        return real(function, shared, items, workers, check)

    def no_fork():
        raise AssertionError("rtcore forked Blender")

    monkeypatch.setattr(pools, "spawned_map", spawned_map)
    monkeypatch.setattr(os, "fork", no_fork)
    return started


def _no_leftovers(addon):
    import glob
    import multiprocessing
    import os

    prefix = addon.core.rtcore.shared_scene.PREFIX
    return multiprocessing.active_children() == [] and glob.glob(f"/dev/shm/{prefix}{os.getpid()}_*") == []


def test_tiles_on_two_spawned_processes(fresh_scene, addon, tmp_path, monkeypatch):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    basic_scene(scene)
    scene.render.resolution_x, scene.render.resolution_y = 160, 96  # 6 tiles
    scene.rtcore.workers = 2
    scene.rtcore.camera_rays = "traverse"  # (after the item buffer's frame the tiles stay in Blender's process)
    started = _spawn_pool_only(addon, monkeypatch)
    exr_output(scene, tmp_path / "two.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert started == [2]
    assert _no_leftovers(addon)
    got = read_exr(tmp_path / "two.exr", names="blender")
    monkeypatch.undo()
    want, _ = direct_render(addon, scene)
    np.testing.assert_array_equal(got["IndexOB"], want["index"].astype(np.float32))
    np.testing.assert_array_equal(got["Depth"], np.where(np.isfinite(want["depth"]), want["depth"], 1e10)
                                  .astype(np.float32))
    np.testing.assert_array_equal(got["Combined"], want["combined"])


def test_esc_and_a_dead_worker_with_two_processes(fresh_scene, addon, monkeypatch):
    import os
    import signal

    scene = fresh_scene
    basic_scene(scene)
    scene.render.resolution_x, scene.render.resolution_y = 256, 192  # 12 tiles
    scene.rtcore.workers = 2
    scene.rtcore.camera_rays = "traverse"  # the tiles' rays on the workers (the item buffer checks Esc too)
    started = _spawn_pool_only(addon, monkeypatch)
    engine = addon.engine.RTCoreRenderEngine
    # Esc after the second tile: the workers are stopped at once
    calls, stopped_at = [], []

    def esc_after_two(self):
        calls.append(1)
        if len(calls) == 2:
            stopped_at.append(time.perf_counter())
        return bool(stopped_at)

    monkeypatch.setattr(engine, "should_stop", esc_after_two)
    bpy.ops.render.render()
    elapsed = time.perf_counter() - stopped_at[0]
    print(f"cancel with 2 processes: stopped {elapsed * 1000:.1f} ms after Esc")
    assert len(calls) == 2 and elapsed < STOP_SECONDS
    assert _no_leftovers(addon)
    # A worker killed mid-render: one line naming it, no traceback, nothing left behind
    import multiprocessing

    def kill_the_workers(self):
        for child in multiprocessing.active_children():
            os.kill(child.pid, signal.SIGKILL)
        return False

    monkeypatch.setattr(engine, "should_stop", kill_the_workers)
    with pytest.raises(RuntimeError, match=r"rtcore: worker process \d+ died \(exit status -9\)$"):
        bpy.ops.render.render()
    assert started == [2, 2]
    assert _no_leftovers(addon)


def test_f12_reports_skipped_objects(fresh_scene, addon, capfd):
    basic_scene(fresh_scene)
    fresh_scene.collection.objects.link(bpy.data.objects.new("Smoke", bpy.data.volumes.new("Smoke")))
    assert bpy.ops.render.render() == {"FINISHED"}
    out = capfd.readouterr()
    printed = out.out + out.err
    # Printed headless (one line per object), raised as a warning, kept for the panel
    assert "Smoke: skipped: a volume: not drawn" in printed
    assert "1 skipped (see Render Properties > rtcore > Export Report)" in printed
    reports = addon.engine.LAST_REPORTS[fresh_scene.name]
    assert any(line.startswith("Smoke: skipped: a volume: not drawn") for line in reports)
