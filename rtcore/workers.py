"""Tiles over worker processes: forked or spawned workers, stopped at once when the render ends early.

This is the only place rtcore starts processes, in one of two ways:

- :func:`forked_map`: workers are forked, so they inherit the scene and every
  structure already built without pickling. Safe only in a plain Python
  process without threads.
- :func:`spawned_map`: workers are fresh Python interpreters (no fork of a
  multi-threaded parent such as Blender). The prepared scene reaches them once
  through one shared-memory block (:mod:`rtcore.shared_scene`): they map its
  arrays instead of building or copying the structures.

Both pools hand out items one at a time on each worker's own pipe (a worker
holds at most :data:`QUEUED` items) and take results back on it, so the parent
sees a result, a worker's exception or a worker's death as soon as it happens.
When the caller stops early (a cancelled render, an error, KeyboardInterrupt)
the workers are terminated and joined at once: none is left behind, none is
waited for, and the shared block is unlinked.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import pickle
import runpy
import signal
import sys
import threading
import types
from functools import partial
from typing import Callable, Iterator, Sequence

from . import shared_scene

#: Start methods :func:`start_method` accepts.
START_METHODS = ("fork", "spawn")
#: Items a worker holds at once (one being traced, the next waiting), so it never idles on the parent.
QUEUED = 2
#: Seconds between two calls of a pool's ``check`` while no result arrives (Esc reaction time).
CHECK_SECONDS = 0.05


class WorkerDied(RuntimeError):
    """A worker process ended without finishing its items (killed, crashed)."""


def available() -> bool:
    """Whether this platform can fork workers (not Windows)."""
    return "fork" in multiprocessing.get_all_start_methods()


def every_core() -> int:
    """The cores this process may run on (what ``workers=None`` or ``0`` means)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def start_method(asked: str | None = None) -> str:
    """``asked`` (``"fork"`` or ``"spawn"``), or when None the safe one here: fork in a
    plain Python process with no other thread, spawn otherwise."""
    if asked is None:
        return "fork" if available() and threading.active_count() == 1 else "spawn"
    if asked not in START_METHODS:
        raise ValueError(f"start_method={asked!r}: expected one of {', '.join(START_METHODS)}")
    if asked == "fork" and not available():
        raise ValueError("start_method='fork': this platform cannot fork; use 'spawn'")
    return asked


# -- the worker's side --------------------------------------------------------------------


def die_with_parent(parent: int) -> None:
    """End this process when its parent ``parent`` ends, however it ends (SIGHUP, SIGKILL...):
    Linux's ``PR_SET_PDEATHSIG`` (elsewhere a worker ends at its pipe's end, after its item)."""
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it ended before that
        os._exit(1)


def _serve(function, connection, parent: int | None = None) -> None:
    """A worker: ``function(item)`` for every ``(k, item)`` it receives, until ``None``."""
    # The parent stops its workers; a Ctrl-C to the process group is the parent's to handle
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        die_with_parent(parent)
    try:
        while (task := connection.recv()) is not None:
            k, item = task
            try:
                value = function(item)
            except Exception as exc:  # handed to the parent, which raises it
                connection.send(("error", k, exc if _picklable(exc) else RuntimeError(repr(exc))))
                break
            connection.send(("done", k, value))
    except (EOFError, BrokenPipeError, ConnectionResetError):  # the parent is gone: nobody to serve
        pass
    connection.close()


def serve_shared(connection) -> None:
    """A spawned worker: map the published ``(function, shared)`` (the parent's first
    message: the fields of its :class:`~rtcore.shared_scene.Handle`), then serve
    ``function(shared, item)`` (:func:`spawned_map`)."""
    try:
        handle = connection.recv()
    except (EOFError, ConnectionResetError):  # the parent stopped before it published
        return
    try:
        function, shared = shared_scene.load(shared_scene.Handle(*handle))
    except Exception as exc:  # e.g. a class the worker cannot import: the parent's error
        connection.send(("error", None, exc if _picklable(exc) else RuntimeError(repr(exc))))
        return
    _serve(partial(function, shared), connection)


def _picklable(value) -> bool:
    try:
        pickle.dumps(value)
    except Exception:  # anything pickle may raise on an odd exception object
        return False
    return True


# -- the parent's side --------------------------------------------------------------------


def forked_map(function: Callable, items: Sequence, workers: int, check: Callable[[], None] | None = None,
               ) -> Iterator[tuple[object, object]]:
    """Yield ``(item, function(item))`` for every item, as they finish, on ``workers`` forked processes.

    ``check()``, if given, is called every :data:`CHECK_SECONDS` while no result
    arrives (workers starting up, long items); what it raises stops the workers
    and reaches the caller (a render's Esc).

    Raises
    ------
    Exception
        The first exception ``function`` raised in a worker (the others are stopped),
        or that ``check`` raised.
    WorkerDied
        A worker ended without finishing (killed by a signal, crashed).
    """
    context = multiprocessing.get_context("fork")

    def start(connection):
        process = context.Process(target=_serve, args=(function, connection, os.getpid()), daemon=True)
        process.start()
        return process

    yield from _run(context, start, items, workers, check=check)


def spawned_map(function: Callable, shared, items: Sequence, workers: int, check: Callable[[], None] | None = None,
                ) -> Iterator[tuple[object, object]]:
    """Yield ``(item, function(shared, item))`` for every item, as they finish, on
    ``workers`` spawned processes.

    ``shared`` (the prepared scene, ...) is pickled once into one shared-memory
    block that every worker maps (:mod:`rtcore.shared_scene`); ``function``
    must be importable (a module-level function of rtcore); only items and
    results travel per item. The workers run a real Python interpreter
    (:func:`python_executable`), import rtcore and nothing else of this
    process (neither its ``__main__`` nor bpy). ``check`` as in :func:`forked_map`
    (it is called during the workers' start-up too, about a second).

    Raises
    ------
    Exception
        The first exception ``function`` raised in a worker (the others are stopped),
        or that ``check`` raised.
    WorkerDied
        A worker ended without finishing (killed by a signal, crashed).
    """
    context = multiprocessing.get_context("spawn")
    executable = python_executable()
    if executable != sys.executable:
        context.set_executable(executable)  # (multiprocessing's setting is process-wide)
    bootstrap = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_spawned_worker.py")
    package, directory = __package__, os.path.dirname(os.path.abspath(__file__))

    def start(connection):
        # Only stdlib types: the worker unpickles this before it can import rtcore
        worker = {"package": package, "directory": directory, "connection": connection, "parent": os.getpid()}
        process = context.Process(target=runpy.run_path, args=(bootstrap,), daemon=True,
                                  kwargs={"init_globals": {"WORKER": worker}, "run_name": "__rtcore_worker__"})
        with _plain_main():
            process.start()
        return process

    blocks = []

    def publish():  # while the workers start up (their imports take about a second)
        block, handle = shared_scene.publish((function, shared))
        blocks.append(block)
        return handle.name, handle.stream, handle.buffers

    try:
        yield from _run(context, start, items, workers, publish, check)
    finally:
        for block in blocks:
            shared_scene.unlink(block)


def python_executable() -> str:
    """A Python interpreter to spawn workers with: ``sys.executable``, or Blender's
    bundled Python when ``sys.executable`` is not a Python (an embedding binary)."""
    executable = sys.executable
    if executable and os.path.basename(executable).lower().startswith("python"):
        return executable
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    candidates = [os.path.join(sys.prefix, "bin", name) for name in (f"python{version}", "python3", "python.exe")]
    for candidate in candidates:
        if os.path.isfile(candidate) and os.access(candidate, os.X_OK):
            return candidate
    raise RuntimeError(f"no Python interpreter to start worker processes with (sys.executable is "
                       f"{executable!r}, none of {', '.join(candidates)} exists)")


@contextlib.contextmanager
def _plain_main():
    """While workers start, ``__main__`` is an empty module, so spawn does not make them
    re-run the parent's main script or module (pytest's, a script importing bpy)."""
    main = sys.modules.get("__main__")
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


def _run(context, start, items: Sequence, workers: int, greeting=None, check=None) -> Iterator[tuple[object, object]]:
    """The parent's side of both pools: start the workers (``start(connection)`` starts
    one), send each ``greeting()`` if given, hand out items, yield results (calling
    ``check()`` while none comes), stop every worker however this ends."""
    pending = iter(range(len(items)))
    processes, stopped = {}, set()

    def send(connection, message):
        try:
            connection.send(message)
        except (BrokenPipeError, ConnectionResetError):  # the worker died: its EOF says so below
            pass

    def hand_out(connection):
        if connection in stopped:
            return
        k = next(pending, None)
        if k is None:
            stopped.add(connection)
        send(connection, None if k is None else (k, items[k]))

    try:
        for _ in range(min(workers, len(items))):
            mine, theirs = context.Pipe(duplex=True)
            processes[mine] = start(theirs)
            theirs.close()
        first = greeting() if greeting is not None and processes else None
        for connection in processes:
            if first is not None:
                send(connection, first)
            for _ in range(QUEUED):
                hand_out(connection)
        while processes:
            ready = multiprocessing.connection.wait(list(processes), None if check is None else CHECK_SECONDS)
            if check is not None and not ready:
                check()
            for connection in ready:
                try:
                    status, k, value = connection.recv()
                except (EOFError, ConnectionResetError):  # the worker is gone: done with its share, or dead
                    process = processes.pop(connection)
                    process.join()
                    connection.close()
                    if process.exitcode != 0:
                        raise WorkerDied(f"worker process {process.pid} died (exit status {process.exitcode})")
                    continue
                if status == "error":
                    raise value
                hand_out(connection)
                yield items[k], value
    finally:
        # Early end (or the normal one, with none left): stop the rest now, then reap them
        for process in processes.values():
            if process.is_alive():
                process.terminate()
        for connection, process in processes.items():
            process.join()
            connection.close()
