"""rtcore.workers: forked_map and spawned_map give results as they finish, raise a worker's
exception or death in the parent, and leave no worker (and no shared-memory block) however the
caller stops; spawned workers map the shared object from one block and re-run nothing of
the parent's __main__."""

import glob
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
import types
from functools import partial

import numpy as np
import pytest

from rtcore import Camera, Scene, Sphere, render, shared_scene, workers

POOLS = ["fork", "spawn"] if workers.available() else ["spawn"]


def pool(kind, function, shared, items, n):
    """``function(shared, item)`` over ``items`` on ``n`` workers of the pool ``kind``."""
    if kind == "fork":
        return workers.forked_map(partial(function, shared), items, n)
    return workers.spawned_map(function, shared, items, n)


def blocks():
    """This process's shared-memory blocks still in /dev/shm."""
    return glob.glob(f"/dev/shm/{shared_scene.PREFIX}{os.getpid()}_*")


def no_leftovers():
    """No worker process left, no block left."""
    return multiprocessing.active_children() == [] and (not sys.platform.startswith("linux") or blocks() == [])


# Module-level, so that spawned workers can import them
def offset_and_pid(shared, k):
    time.sleep(0.02)  # long enough for every worker to take some
    return shared["base"] + k, os.getpid()


def fail_on_7(shared, k):
    if k == 7:
        raise ValueError("item 7 is bad")
    return k


def die_on_3(shared, k):
    if k == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.01)
    return k


def slow_but_0(shared, k):
    if k:
        time.sleep(60)
    return k


def array_facts(shared, k):
    a = shared["big"]
    return float(a[k]), a.flags.writeable, a.flags.owndata, float(shared["small"].sum())


def pid_then_sleep(shared, k):
    time.sleep(0.0 if k < 2 else 0.3)
    return os.getpid()


@pytest.mark.parametrize("kind", POOLS)
def test_every_item_once_through_several_workers(kind):
    got = dict(pool(kind, offset_and_pid, {"base": 10}, range(40), 3))
    assert sorted(got) == list(range(40)) and all(v[0] == 10 + k for k, v in got.items())
    assert len({pid for _, pid in got.values()} - {os.getpid()}) >= 2
    assert no_leftovers()


@pytest.mark.parametrize("kind", POOLS)
def test_a_worker_exception_is_raised_with_its_type(kind):
    with pytest.raises(ValueError, match="item 7 is bad"):
        list(pool(kind, fail_on_7, None, range(20), 2))
    assert no_leftovers()


@pytest.mark.parametrize("kind", POOLS)
def test_a_dead_worker_is_an_error_not_a_hang(kind):
    start = time.perf_counter()
    with pytest.raises(workers.WorkerDied, match=r"^worker process \d+ died \(exit status -9\)$"):
        list(pool(kind, die_on_3, None, range(20), 2))
    assert time.perf_counter() - start < 30
    assert no_leftovers()


@pytest.mark.parametrize("kind", POOLS)
def test_stopping_early_terminates_the_busy_workers(kind):
    results = pool(kind, slow_but_0, None, range(4), 2)
    assert next(results) == (0, 0)
    start = time.perf_counter()
    results.close()                 # e.g. a cancelled render: the worker sleeping in slow_but_0 is not waited for
    assert time.perf_counter() - start < 10
    assert no_leftovers()


def slow(shared, k):
    time.sleep(60)
    return k


class StopAfter(Exception):
    """What the check below raises (a render's Cancelled)."""


@pytest.mark.parametrize("kind", POOLS)
def test_the_check_stops_the_pool_before_any_result(kind):
    """Esc while spawned workers start up (about a second) or trace a long item: the
    pool's check is called while no result comes, and what it raises stops every worker."""
    calls = []

    def check():
        calls.append(time.perf_counter())
        if len(calls) == 3:
            raise StopAfter

    function = partial(slow, None) if kind == "fork" else slow
    results = (workers.forked_map(function, range(4), 2, check) if kind == "fork"
               else workers.spawned_map(function, None, range(4), 2, check))
    with pytest.raises(StopAfter):
        next(results)                # no item can finish: each sleeps a minute
    assert len(calls) == 3
    assert no_leftovers()


@pytest.mark.parametrize("kind", POOLS)
def test_workers_ignore_sigint(kind):
    seen = []
    for item, pid in pool(kind, pid_then_sleep, None, range(6), 2):
        if item < 2:  # a worker that has served an item: Ctrl-C to the process group reaches it too
            os.kill(pid, signal.SIGINT)
        seen.append(item)
    assert sorted(seen) == list(range(6))
    assert no_leftovers()


def test_spawned_workers_map_the_large_arrays_read_only_from_one_block():
    shared = {"big": np.arange(100_000, dtype=np.float64), "small": np.ones(10)}
    block, handle = shared_scene.publish(shared)
    try:
        # the big array out of band at an aligned offset; the small one stays in the pickle stream
        assert [size for _, size in handle.buffers] == [shared["big"].nbytes]
        assert all(start % shared_scene.ALIGN == 0 for start, _ in handle.buffers)
        assert handle.stream < shared_scene.MIN_SHARED_BYTES
    finally:
        shared_scene.unlink(block)
    got = dict(workers.spawned_map(array_facts, shared, [5, 99_999], 2))
    # views of the shared block: not copies the worker owns, and nobody writes through them
    assert got == {5: (5.0, False, False, 10.0), 99_999: (99_999.0, False, False, 10.0)}
    assert no_leftovers()


def test_spawned_workers_do_not_rerun_the_parents_main(tmp_path, monkeypatch):
    marker = tmp_path / "main-ran"
    script = tmp_path / "user_script.py"
    script.write_text(f"open({str(marker)!r}, 'w').close()\nimport bpy_not_in_a_worker\n")
    main = types.ModuleType("__main__")
    main.__file__ = str(script)  # as a script run with `python user_script.py` (or blender --python) looks
    monkeypatch.setitem(sys.modules, "__main__", main)
    assert sorted(workers.spawned_map(fail_on_7, None, range(4), 2)) == [(k, k) for k in range(4)]
    assert not marker.exists()
    assert sys.modules["__main__"] is main
    assert no_leftovers()


def test_python_executable_finds_blenders_bundled_python(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "executable", "/usr/local/python3.11")  # a Python: itself
    assert workers.python_executable() == "/usr/local/python3.11"
    python = tmp_path / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    monkeypatch.setattr(sys, "executable", "/opt/blender-4.5/blender")  # an embedding binary
    monkeypatch.setattr(sys, "prefix", str(tmp_path))  # Blender's 4.5/python
    with pytest.raises(RuntimeError, match="no Python interpreter to start worker processes with"):
        workers.python_executable()
    python.parent.mkdir()
    python.write_text("")
    python.chmod(0o755)
    assert workers.python_executable() == str(python)


def test_start_method_is_fork_only_where_it_is_safe(monkeypatch):
    assert workers.start_method("spawn") == "spawn"
    with pytest.raises(ValueError, match="start_method='thread': expected one of fork, spawn"):
        workers.start_method("thread")
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert workers.start_method() == "spawn"  # another thread: forking is not safe
    finally:
        stop.set()
        thread.join()
    # A plain interpreter (this one may run pytest-xdist's own threads) forks where it can
    plain = subprocess.run([sys.executable, "-c", "from rtcore import workers; print(workers.start_method())"],
                           capture_output=True, text=True, check=True)
    assert plain.stdout.strip() == ("fork" if workers.available() else "spawn")


def _scene():
    scene = Scene()
    for k in range(3):
        scene.add(Sphere((k - 1.0, 0, 0), 0.4), name=f"ball{k}", index=k + 1)
    return scene, Camera.look_at((0, -4, 1), (0, 0, 0), fov_deg=50, width=48, height=32)


@pytest.mark.parametrize("asked", [0, None])
def test_workers_0_and_none_mean_every_core(asked, monkeypatch):
    used = []
    monkeypatch.setattr(workers, "every_core", lambda: 3)
    real = workers.forked_map
    monkeypatch.setattr(workers, "forked_map", lambda f, items, n, check=None: used.append(n) or real(f, items, n, check))
    scene, camera = _scene()
    # (traversed camera rays: after the item buffer's frame a cast render's tiles stay in this process)
    render(scene, camera, passes=("index",), workers=asked, tile_size=16, start_method="fork", camera_rays="traverse")
    assert used == [3]


class CancelAfter:
    """A cancel event set once ``n`` tiles are in."""

    def __init__(self, n):
        self.n, self.done = n, 0

    def progress(self, *_):
        self.done += 1

    def is_set(self):
        return self.done >= self.n


@pytest.mark.parametrize("kind", POOLS)
def test_a_cancelled_render_leaves_no_worker_and_no_block(kind):
    from rtcore import Cancelled

    scene, camera = _scene()
    cancel = CancelAfter(2)
    with pytest.raises(Cancelled, match="render cancelled after 2 of 6 tiles"):
        render(scene, camera, passes=("index",), workers=2, tile_size=16, start_method=kind,
               progress=cancel.progress, cancel=cancel)
    assert no_leftovers()


def test_a_spawned_render_equals_the_serial_one_pixel_for_pixel():
    from rtcore.scene import Light, Material

    scene, camera = _scene()
    scene.materials["shiny"] = Material(base_color=(0.8, 0.3, 0.2), metallic=1.0, roughness=0.0)
    scene.objects[1].material = "shiny"
    scene.lights.append(Light("point", "lamp", energy=400.0, matrix=np.eye(4) + np.eye(4, k=3) * 3.0, size=0.2))
    passes = ("combined", "depth", "index", "normal")
    settings = dict(passes=passes, tile_size=16, mode="trace", samples=2, max_depth=2)
    serial = render(scene, camera, workers=1, **settings)
    spawned = render(scene, camera, workers=2, start_method="spawn", **settings)
    for name in passes:
        np.testing.assert_array_equal(spawned[name], serial[name])
    assert (serial["index"] == 2).any() and serial["combined"][..., :3].max() > 0
