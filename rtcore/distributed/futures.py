"""The futures of one distributed run: tasks handed to the scheduler as
worker threads free up, their inputs' holders, and their release."""

from __future__ import annotations

import time
import uuid
from collections import Counter, deque

from ..commandline import error_message
from ..render import Cancelled
from .cluster import answer_seconds
from .errors import DistributedError, WorkerMismatch
from .sources import Input, Source
from .tasks import hold

#: Seconds between two looks at the cancel event while waiting for results.
POLL_SECONDS = 0.05
#: Seconds between two looks for idle worker threads while tasks wait and none has finished.
RETRY_DISPATCH_SECONDS = 0.5
#: Seconds a cluster may have no worker at all (all died, none restarted) before the run gives up.
NO_WORKER_SECONDS = 120


class RunFutures:
    """The tasks of one run on a cluster, and their inputs' payloads.

    A task is handed to the scheduler only when a worker thread is free (the
    rest wait here), so that a worker that dies takes with it, as a rule, only
    the task it was running: Dask counts every task assigned to a dying worker
    towards ``allowed-failures``, and an innocent frame queued behind a poison
    one must not fail with it. (Tasks are not pinned to the free worker: Dask
    never reschedules a pinned task whose worker died while no other was up.)
    A payload used by one task travels in it; one shared by several goes to a
    holder task that workers fetch from once each (a lost copy is recomputed
    from the holder itself).

    That rule cannot be kept while Dask reschedules the tasks of a dead worker
    onto a live one, so a task that failed with KilledWorker is not blamed yet:
    it is queued again with ``alone=True`` and runs once everything else is
    done, with nothing else of the run in flight, its payload in the task (a
    holder that was on the dying workers may have failed with them). Only what
    kills its workers alone is a poison task.
    """

    def __init__(self, client):
        from distributed import as_completed

        self.client, self.token = client, uuid.uuid4().hex[:10]
        self.holders, self.users, self.work, self.waiting = {}, Counter(), {}, deque()
        self.suspects, self.alone = deque(), None  # tasks to run by themselves; the key of the one running
        self.pending = as_completed()
        self.tried, self.lost = 0.0, False

    def submit(self, function, source: Source, inp: Input, *args, name: str, about, shared: bool = False,
               alone: bool = False):
        """Queue ``function(source, inp.key, payload, *args)`` (``about``: what
        the result is for; ``shared``: other tasks use the same input; ``alone``:
        run it after all others, with nothing else of this run in flight)."""
        self.users[inp.key] += 1
        (self.suspects if alone else self.waiting).append((function, source, inp, args, name, about, shared))
        self._dispatch()

    def ran_alone(self, future) -> bool:
        """Whether ``future`` was a task submitted with ``alone=True``."""
        return future.key == self.alone

    def ask(self, question: str, **arguments):
        """The scheduler's answer to ``question`` (``"ncores"``, ``"processing"``, ``"events"``) within
        Dask's ``distributed.comm.timeouts.tcp``: a scheduler that stopped answering (frozen,
        its machine gone) ends the run in one line naming it, not a silent wait."""
        seconds = answer_seconds()
        try:
            arguments = arguments or {"workers": None}
            return self.client.sync(getattr(self.client.scheduler, question), **arguments, callback_timeout=seconds)
        except TimeoutError:
            self.lost = True
            raise DistributedError(f"{self.client.scheduler.address}: the Dask scheduler stopped answering (nothing "
                                   f"in {seconds:g} s); {len(self.work) + len(self.waiting)} task(s) unfinished")
        except OSError as exc:
            self.lost = True
            raise DistributedError(f"{self.client.scheduler.address}: lost the Dask scheduler "
                                   f"({error_message(exc)})") from None

    def _free_threads(self) -> int:
        """Worker threads idle now: every thread less the tasks running
        (anyone's) or sent by this run and not reported by the scheduler yet."""
        threads = sum(self.ask("ncores").values())
        running = sum(len(keys) for keys in self.ask("processing").values())
        return max(0, threads - max(running, len(self.work)))

    def _dispatch(self) -> None:
        self.tried = time.monotonic()
        if self.alone in self.work:
            return
        if not self.waiting:
            if self.suspects and not self.work:
                self.alone = self._send(*self.suspects.popleft(), inline=True)
            return
        free = self._free_threads()
        while self.waiting and free:
            free -= 1
            self._send(*self.waiting.popleft())

    def _send(self, function, source, inp, args, name, about, shared, inline: bool = False) -> str:
        """Hand one task to the scheduler (``inline``: with its payload, not
        its input's holder, which may have died with the workers); its key."""
        payload = inp.payload
        if not inline and (shared or inp.key in self.holders):
            if inp.key not in self.holders:
                self.holders[inp.key] = self.client.submit(hold, payload,
                                                           key=f"rtcore-input-{inp.key[:16]}-{self.token}")
            payload = self.holders[inp.key]
        future = self.client.submit(function, source, inp.key, payload, *args, key=f"rtcore-{name}-{self.token}")
        self.work[future.key] = (future, inp.key, about)
        self.pending.add(future)
        return future.key

    def completed(self, cancel):
        """Yield ``(future, about)`` as tasks finish (checking ``cancel``
        meanwhile, and for threads freed by workers that joined or came back)."""
        alone = None  # since when the cluster has had no worker (see _check_workers)
        while self.pending.count() or self.waiting or self.suspects:
            if cancel is not None and cancel.is_set():
                raise Cancelled("distributed render cancelled")
            if not self.pending.has_ready():
                if time.monotonic() - self.tried > RETRY_DISPATCH_SECONDS:
                    alone = self._check_workers(alone)
                    self._dispatch()
                time.sleep(POLL_SECONDS)
                continue
            future = next(self.pending)
            yield future, self.work[future.key][2]

    def _check_workers(self, alone):
        """``alone``: ``(since, last_join)``, when the cluster was first seen without a
        worker and the scheduler's time of the last worker that joined before that, or
        None if it has one now. A cluster empty for :data:`NO_WORKER_SECONDS` ends the
        run; a worker that joined and died between two looks starts the wait again (a
        nanny restarting a worker that a task kills again at once is not an empty cluster)."""
        if self.ask("ncores"):
            return None
        now, joined = time.monotonic(), self._last_join()
        if alone is None or joined != alone[1]:
            return now, joined
        if now - alone[0] > NO_WORKER_SECONDS:
            raise DistributedError(f"the cluster has had no worker for {NO_WORKER_SECONDS} s; "
                                   f"{len(self.work) + len(self.waiting)} task(s) could not run")
        return alone

    def _last_join(self) -> float | None:
        """The scheduler's timestamp of the last worker that joined it (its event log), None if none is logged."""
        joins = [when for when, event in self.ask("events", topic="all")
                 if isinstance(event, dict) and event.get("action") == "add-worker"]
        return max(joins, default=None)

    def release(self, future) -> None:
        """Drop a finished task at once (and its input's holder once no task
        needs it), and hand waiting tasks to the threads now free."""
        _, key, _ = self.work.pop(future.key)
        future.release()
        self.users[key] -= 1
        if not self.users[key] and key in self.holders:
            self.holders.pop(key).release()
        self._dispatch()

    def cancel(self) -> None:
        """Cancel what is still queued or running (a failed or interrupted run; with a
        scheduler that stopped answering, there is nobody to tell)."""
        self.waiting.clear()
        self.suspects.clear()
        futures = [f for f, _, _ in self.work.values()] + list(self.holders.values())
        if futures and not self.lost:
            self.client.cancel(futures)
        self.work.clear()
        self.holders.clear()


def outcome(future):
    """``(result, None)``, or ``(None, exception)`` of a task that failed. A
    result lost with its worker before it was fetched is recomputed and waited
    for; a worker that refuses the client's versions stops the run."""
    try:
        return future.result(), None
    except WorkerMismatch:
        raise
    except Exception as exc:  # the task's failure, reported with its frames
        return None, exc


def reason(exc: BaseException, attempts: int) -> str:
    """One line for a task's failure; a KilledWorker names the workers it killed."""
    if type(exc).__name__ == "KilledWorker":
        return f"its task killed {attempts} worker(s) (KilledWorker)"
    return error_message(exc)
