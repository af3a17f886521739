"""Test hooks of the distributed render, installed in Dask workers as a preload module (not in rtcore).

A worker whose Dask config names this module in ``distributed.worker.preload`` imports it at
start and calls :func:`dask_setup`, which wraps two of the worker's functions, so that tests can make a frame kill its
worker or hold it mid-frame, without a line of test code in :mod:`rtcore.distributed.tasks`:

- ``RTCORE_TEST_KILL_FRAME=3`` (or ``3,5``): the worker SIGKILLs itself on these frames, at every
  attempt, :data:`POISON_SECONDS` after the frame starts (a poison frame);
- ``RTCORE_TEST_HOLD_FRAME=5`` with ``RTCORE_TEST_HOLD_DIR=DIR``: the first attempt of the frame
  writes the worker's pid to ``DIR/frame-5`` after its first tile and waits there (up to
  :data:`HOLD_SECONDS`) to be killed (a worker busy mid-frame).

:func:`env` gives a subprocess's environment (the hooks and the preload, which Dask reads from
``DASK_DISTRIBUTED__WORKER__PRELOAD``); :func:`preloaded` sets the preload in this process's Dask
config, for clusters started here.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
from pathlib import Path

KILL_FRAME_ENV = "RTCORE_TEST_KILL_FRAME"
HOLD_FRAME_ENV = "RTCORE_TEST_HOLD_FRAME"
HOLD_DIR_ENV = "RTCORE_TEST_HOLD_DIR"
#: Seconds a poison frame works before it kills its worker: a crash mid-frame. (Dask's nanny does not
#: restart a worker killed while it is still starting, which an instant kill can hit.)
POISON_SECONDS = 1.0
#: How long a held frame waits to be killed before it carries on.
HOLD_SECONDS = 120.0
#: The Dask config key (and its environment variable) of the modules a worker preloads.
PRELOAD_ENV = "DASK_DISTRIBUTED__WORKER__PRELOAD"

_frame = threading.local()


def env(**hooks: str) -> dict:
    """Environment variables for a subprocess whose Dask workers get these hooks
    (``kill="3"``, ``hold="5"``, ``hold_dir=DIR``)."""
    names = {"kill": KILL_FRAME_ENV, "hold": HOLD_FRAME_ENV, "hold_dir": HOLD_DIR_ENV}
    root = str(Path(__file__).resolve().parents[1])
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    return {PRELOAD_ENV: json.dumps([__name__]), "PYTHONPATH": path,
            **{names[k]: str(v) for k, v in hooks.items()}}


@contextlib.contextmanager
def preloaded():
    """Clusters started in this process (while inside) preload the hooks in their workers."""
    import dask

    with dask.config.set({"distributed.worker.preload": [__name__]}):
        yield


def _frames_in(variable: str) -> set[str]:
    return {part.strip() for part in os.environ.get(variable, "").split(",") if part.strip()}


def _kill(frame) -> None:
    if str(frame) in _frames_in(KILL_FRAME_ENV):
        time.sleep(POISON_SECONDS)
        os.kill(os.getpid(), signal.SIGKILL)


def _hold(frame):
    """A progress callback that, on the first attempt of the held frame, announces this worker and
    waits after the first tile; None for any other frame."""
    folder = os.environ.get(HOLD_DIR_ENV)
    if not folder or str(frame) not in _frames_in(HOLD_FRAME_ENV):
        return None

    def progress(done, total, tile, result):
        if done != 1:
            return
        try:  # only the first attempt claims the marker
            fd = os.open(Path(folder, f"frame-{frame}"), os.O_WRONLY | os.O_CREAT | os.O_EXCL)
        except FileExistsError:
            return
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        deadline = time.monotonic() + HOLD_SECONDS
        while time.monotonic() < deadline:
            time.sleep(0.05)

    return progress


def install() -> None:
    """Wrap the worker's ``tasks.frame_scene`` (a frame starts: kill it?) and ``rtcore.render.render``
    (the frame's progress: hold it?)."""
    import importlib

    from rtcore.distributed import tasks

    render_module = importlib.import_module("rtcore.render")  # the module (rtcore.render is also the function)

    if getattr(tasks.frame_scene, "hooked", False):
        return
    frame_scene, render = tasks.frame_scene, render_module.render

    def hooked_frame_scene(source, key, payload, frame):
        _kill(frame)
        _frame.value = frame
        return frame_scene(source, key, payload, frame)

    def hooked_render(*args, **kwargs):
        hold = _hold(getattr(_frame, "value", None))
        if hold is not None and kwargs.get("progress") is None:
            kwargs["progress"] = hold
        return render(*args, **kwargs)

    hooked_frame_scene.hooked = True
    tasks.frame_scene, render_module.render = hooked_frame_scene, hooked_render


def dask_setup(worker) -> None:
    """Called by Dask in each worker that preloads this module: the hooks go in there only (never in
    the test's own process, which imports this module for :func:`env` and :func:`preloaded`)."""
    install()
