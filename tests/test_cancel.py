"""The cancel event of rtcore.render: checked between tiles; a cancelled render
with worker processes stops them at once (terminated and joined, none left)."""

import multiprocessing
import threading
import time

import numpy as np
import pytest

from rtcore import Camera, Cancelled, Scene, Sphere, TraceOptions, render


@pytest.fixture(scope="module")
def slow_scene():
    """Tiles of about half a second each: 300 spheres, no acceleration structure."""
    rng = np.random.default_rng(3)
    scene = Scene()
    for k in range(300):
        scene.add(Sphere(rng.uniform(-3, 3, 3), 0.3), index=k + 1)
    camera = Camera.look_at(eye=(0, -12, 0), target=(0, 0, 0), width=256, height=256)
    return scene, camera


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="workers need fork")
def test_cancel_stops_the_workers_without_waiting_for_their_tiles(slow_scene):
    scene, camera = slow_scene
    cancel = threading.Event()
    seen = []

    def progress(done, total, tile, passes):
        seen.append(time.perf_counter())
        cancel.set()

    start = time.perf_counter()
    with pytest.raises(Cancelled, match="after 1 of 16 tiles"):
        render(scene, camera, ("depth",), options=TraceOptions(accel="none"), workers=2, tile_size=64, progress=progress, cancel=cancel)
    stopped = time.perf_counter()
    assert multiprocessing.active_children() == []          # terminated and joined: no orphan worker
    tile_time = seen[0] - start
    # Two tiles were in flight when the first finished: they are not waited for
    print(f"stopped {stopped - seen[0]:.3f} s after the first tile, which took {tile_time:.3f} s")
    assert stopped - seen[0] < max(0.5, 0.5 * tile_time), (stopped - seen[0], tile_time)


def test_anything_with_is_set_cancels(slow_scene):
    scene, camera = slow_scene

    class Esc:
        calls = 0

        def is_set(self):
            self.calls += 1
            return self.calls >= 3

    with pytest.raises(Cancelled, match="after 3 of"):  # (traversal: the item buffer checks Esc in its frame too)
        render(scene, Camera.look_at(eye=(0, -12, 0), target=(0, 0, 0), width=32, height=32), ("depth",),
               options=TraceOptions(accel="none"), tile_size=8, cancel=Esc(), camera_rays="traverse")


@pytest.mark.parametrize("start_method", ["fork", "spawn"] if "fork" in multiprocessing.get_all_start_methods()
                         else ["spawn"])
def test_esc_while_the_workers_start_up_stops_before_any_tile(slow_scene, start_method):
    """Esc pressed before the workers have finished a tile (spawned ones take about a
    second to start): the render stops without waiting for the first tile."""
    scene, camera = slow_scene
    cancel = threading.Event()
    cancel.set()
    seen = []
    with pytest.raises(Cancelled, match="after 0 of 16 tiles"):
        render(scene, camera, ("depth",), options=TraceOptions(accel="none"), workers=2, tile_size=64, start_method=start_method,
               progress=lambda *a: seen.append(a), cancel=cancel)
    assert seen == [] and multiprocessing.active_children() == []


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # (the swallowed raise)
@pytest.mark.parametrize("signum", ["SIGTERM", "SIGHUP"])
def test_a_termination_whose_raise_python_swallows_still_ends_the_command(signum):
    """SIGTERM and SIGHUP raise :class:`Terminated` in the command's main thread, but Python ignores an
    exception raised inside a finaliser or an at-fork hook (a SIGHUP during the workers' fork ended
    in "Exception ignored in _releaseLock" and the render ran to the end, status 0). The signal also
    sets the cancel event, so the render stops and the command ends with the signal's status."""
    import gc
    import os
    import signal

    from rtcore.commandline import Terminated, interruption, signal_handlers

    if not hasattr(signal, signum):
        pytest.skip(f"no {signum} here")
    number = getattr(signal, signum)

    class SignalledWhileCollected:
        def __del__(self):
            os.kill(os.getpid(), number)
            for _ in range(1000):  # the handler runs between these instructions, inside __del__
                pass

    with signal_handlers(threading.Event()) as cancel:
        SignalledWhileCollected()
        gc.collect()
        time.sleep(0.01)
        assert cancel.is_set()
    stopped = interruption(cancel)
    assert isinstance(stopped, Terminated) and stopped.status == Terminated(number).status
    assert isinstance(interruption(threading.Event()), KeyboardInterrupt)
