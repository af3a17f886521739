"""Test hooks of the distributed render: a Dask worker plugin of the tests (not a line of it in rtcore).

:class:`FrameHooks`, registered on a client (``FrameHooks(kill="3").register(client)``;
the scheduler gives it to every worker, those the nanny restarts too), wraps two
functions of the worker's :mod:`rtcore.distributed.tasks` run so that a frame

- ``kill`` (``"3"`` or ``"3,5"``) SIGKILLs its worker at every attempt, :data:`POISON_SECONDS`
  after it starts (a poison frame);
- ``hold``, with ``hold_dir``, on its first attempt writes the worker's pid to
  ``hold_dir/frame-N`` after its first tile and waits there (up to :data:`HOLD_SECONDS`) to be
  killed (a worker busy mid-frame).

``python -m tests.distributed_hooks ARGS...`` is the ``rtcore`` command whose clusters get the
hooks named by :data:`KILL_FRAME_ENV`, :data:`HOLD_FRAME_ENV` and :data:`HOLD_DIR_ENV` in its
environment (:func:`command` gives its argv and environment): for tests of the command line.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import threading
import time
from pathlib import Path

from distributed import WorkerPlugin

ROOT = Path(__file__).resolve().parents[1]
KILL_FRAME_ENV = "RTCORE_TEST_KILL_FRAME"
HOLD_FRAME_ENV = "RTCORE_TEST_HOLD_FRAME"
HOLD_DIR_ENV = "RTCORE_TEST_HOLD_DIR"
#: Seconds a poison frame works before it kills its worker: a crash mid-frame. (Dask's nanny does not
#: restart a worker killed while it is still starting, which an early kill can hit: a restarted worker
#: takes tasks as soon as it has registered, before its nanny hears that it started. When the hook read
#: the environment inside the task, importing rtcore there came before this wait; the plugin imports it
#: in its setup, so the wait is longer than the former 1 s by about that import on a busy machine.)
POISON_SECONDS = 3.0
#: How long a held frame waits to be killed before it carries on.
HOLD_SECONDS = 120.0

#: The hooks this worker process runs (set by :meth:`FrameHooks.setup`), and the frame each thread renders.
_active: dict = {}
_frame = threading.local()


def _frames(text) -> frozenset[str]:
    return frozenset(part.strip() for part in str(text or "").split(",") if part.strip())


class FrameHooks(WorkerPlugin):
    """Poison (``kill``) and held (``hold`` with ``hold_dir``) frames in every worker of a cluster."""

    name = "rtcore-test-frame-hooks"

    def __init__(self, kill="", hold="", hold_dir=None):
        self.kill, self.hold = _frames(kill), _frames(hold)
        self.hold_dir = None if hold_dir is None else str(hold_dir)

    def register(self, client) -> None:
        """Install the hooks in ``client``'s workers, now and whenever one (re)starts."""
        client.register_plugin(self)

    def setup(self, worker) -> None:
        _active["hooks"] = self
        _install()

    def poison(self, frame) -> None:
        if str(frame) in self.kill:
            time.sleep(POISON_SECONDS)
            os.kill(os.getpid(), signal.SIGKILL)

    def progress(self, frame):
        """A render progress callback that holds the first attempt of a held frame after its first
        tile, having written this worker's pid to ``hold_dir/frame-N``; None for any other frame."""
        if self.hold_dir is None or str(frame) not in self.hold:
            return None
        folder = self.hold_dir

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


def _install() -> None:
    """Wrap this process's ``tasks.frame_scene`` (a frame starts: poison?) and ``rtcore.render.render``
    (the frame's progress: hold?), once."""
    from rtcore.distributed import tasks

    render_module = importlib.import_module("rtcore.render")  # the module (rtcore.render is also the function)
    if getattr(tasks.frame_scene, "hooked", False):
        return
    frame_scene, render = tasks.frame_scene, render_module.render

    def hooked_frame_scene(source, key, payload, frame):
        _active["hooks"].poison(frame)
        _frame.value = frame
        return frame_scene(source, key, payload, frame)

    def hooked_render(*args, **kwargs):
        hold = _active["hooks"].progress(getattr(_frame, "value", None))
        if hold is not None and kwargs.get("progress") is None:
            kwargs["progress"] = hold
        return render(*args, **kwargs)

    hooked_frame_scene.hooked = True
    tasks.frame_scene, render_module.render = hooked_frame_scene, hooked_render


# -- the rtcore command with hooked clusters ----------------------------------------------------


def command(*args, kill="", hold="", hold_dir=None) -> tuple[list[str], dict]:
    """``(argv, environment)`` of ``rtcore ARGS`` whose clusters get these hooks (run it from :data:`ROOT`)."""
    env = {**os.environ, KILL_FRAME_ENV: str(kill), HOLD_FRAME_ENV: str(hold), HOLD_DIR_ENV: str(hold_dir or "")}
    return [sys.executable, "-m", "tests.distributed_hooks", *map(str, args)], env


def launch(argv: list[str]) -> None:
    """Run ``rtcore argv`` as ``python -m rtcore`` does, every cluster it connects to hooked
    (:class:`FrameHooks` of this environment)."""
    import runpy

    from rtcore.distributed import cli

    hooks = FrameHooks(os.environ.get(KILL_FRAME_ENV), os.environ.get(HOLD_FRAME_ENV),
                       os.environ.get(HOLD_DIR_ENV) or None)
    connect = cli.connect

    @contextlib.contextmanager
    def hooked_connect(*args, **kwargs):
        with connect(*args, **kwargs) as client:
            hooks.register(client)
            yield client

    cli.connect = hooked_connect
    sys.argv = ["rtcore", *argv]
    runpy.run_module("rtcore", run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    from tests import distributed_hooks  # the plugin's class from its importable module, not __main__

    distributed_hooks.launch(sys.argv[1:])
