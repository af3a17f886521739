"""Tiles over worker processes: forked workers that inherit the scene, stopped at once when the render ends early.

:func:`forked_map` is the only place rtcore starts processes. Workers are
forked, so they inherit the scene and any structure already built without
pickling; they take item numbers from one queue and send each result back on
their own pipe. The parent waits on those pipes, so it sees a result, a
worker's exception or a worker's death as soon as it happens. When the caller
stops early (a cancelled render, an error, KeyboardInterrupt) the workers are
terminated and joined at once: none is left behind, none is waited for.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import pickle
import signal
from typing import Callable, Iterator, Sequence


class WorkerDied(RuntimeError):
    """A worker process ended without finishing its items (killed, crashed)."""


def available() -> bool:
    """Whether this platform can fork workers (not Windows)."""
    return "fork" in multiprocessing.get_all_start_methods()


def _serve(function, items, tasks, results) -> None:
    """A worker: ``function(items[k])`` for every ``k`` it takes, until ``None``."""
    # The parent stops its workers; a Ctrl-C to the process group is the parent's to handle
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while (k := tasks.get()) is not None:
        try:
            value = function(items[k])
        except Exception as exc:  # handed to the parent, which raises it
            results.send(("error", k, exc if _picklable(exc) else RuntimeError(repr(exc))))
            break
        results.send(("done", k, value))
    results.close()


def _picklable(value) -> bool:
    try:
        pickle.dumps(value)
    except Exception:  # anything pickle may raise on an odd exception object
        return False
    return True


def forked_map(function: Callable, items: Sequence, workers: int) -> Iterator[tuple[object, object]]:
    """Yield ``(item, function(item))`` for every item, as they finish, on ``workers`` forked processes.

    Raises
    ------
    Exception
        The first exception ``function`` raised in a worker (the others are stopped).
    WorkerDied
        A worker ended without finishing (killed by a signal, crashed).
    """
    context = multiprocessing.get_context("fork")
    tasks = context.SimpleQueue()
    for k in range(len(items)):
        tasks.put(k)
    for _ in range(workers):
        tasks.put(None)
    processes = {}
    try:
        for _ in range(workers):
            reader, writer = context.Pipe(duplex=False)
            process = context.Process(target=_serve, args=(function, items, tasks, writer), daemon=True)
            process.start()
            writer.close()
            processes[reader] = process
        while processes:
            for reader in multiprocessing.connection.wait(list(processes)):
                try:
                    status, k, value = reader.recv()
                except EOFError:  # the worker is gone: done with its share, or dead
                    process = processes.pop(reader)
                    process.join()
                    reader.close()
                    if process.exitcode != 0:
                        raise WorkerDied(f"worker process {process.pid} died (exit status {process.exitcode})")
                    continue
                if status == "error":
                    raise value
                yield items[k], value
    finally:
        # Early end (or the normal one, with none left): stop the rest now, then reap them
        for process in processes.values():
            if process.is_alive():
                process.terminate()
        for reader, process in processes.items():
            process.join()
            reader.close()
        tasks.close()
