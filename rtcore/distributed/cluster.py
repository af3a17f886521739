"""Connecting to a Dask cluster, and what the client asks of its workers.

``local:N`` starts a :class:`distributed.LocalCluster` of N worker processes
with one thread each (a task traces in one process, so a thread per worker is
all it uses); an address such as ``tcp://host:8786`` joins an existing
scheduler, whose workers are plain ``dask worker tcp://host:8786`` processes
started from rtcore's environment (see docs/distributed.md).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re

from ..commandline import error_message
from .errors import DistributedError, WorkerMismatch
from .tasks import mismatch, worker_versions

#: A task whose worker dies this many times more is failed with KilledWorker (Dask's default is 3).
ALLOWED_FAILURES = 2

#: The scheduler settings of a cluster started here. A worker is handed one task at a
#: time (saturation 1.0), so that only the task it runs counts as suspect when it dies.
LOCAL_SCHEDULER = {
    "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
    "distributed.scheduler.worker-saturation": 1.0,
}

#: Seconds to wait for a scheduler to answer (Dask's distributed.comm.timeouts.connect) and for its first worker.
CONNECT_SECONDS = 30
WORKER_SECONDS = 60


def parse_cluster(text: str) -> int:
    """``"local:4"`` -> 4 workers; ``"local"`` -> one per core.

    Raises
    ------
    ValueError
        Anything else.
    """
    match = re.fullmatch(r"local(?::(\d+))?", text.strip())
    if not match or (match.group(1) is not None and int(match.group(1)) < 1):
        raise ValueError(f"expected local or local:N with N >= 1 (N worker processes here), got {text!r}")
    return int(match.group(1)) if match.group(1) else (os.cpu_count() or 1)


def _distributed():
    try:
        import distributed
    except ImportError:
        raise DistributedError("a distributed render needs Dask: pip install dask distributed") from None
    return distributed


def security_for(scheduler: str, tls: dict | None = None):
    """The :class:`distributed.Security` of a connection to ``scheduler``: the certificates
    ``tls`` names (``ca_file``, ``cert``, ``key``: paths), else Dask's own configuration
    (``distributed.comm.tls.*``); encryption required for a ``tls://`` address.

    Raises
    ------
    DistributedError
        A ``tls://`` address without certificates, or a certificate file that is missing.
    """
    distributed = _distributed()
    tls = {k: v for k, v in (tls or {}).items() if v}
    for name, path in tls.items():
        if not os.path.isfile(path):
            raise DistributedError(f"{path}: no such file (the TLS {name.replace('_', ' ')} for {scheduler})")
    encrypted = scheduler.startswith("tls://")
    if tls:
        if not encrypted:
            raise DistributedError(f"{scheduler}: TLS certificates were given for a scheduler that does not use "
                                   "TLS (its address would start with tls://)")
        if not tls.get("ca_file") or not tls.get("cert"):
            raise DistributedError(f"{scheduler}: a TLS scheduler needs --tls-ca-file and --tls-cert (and "
                                   "--tls-key unless the certificate file holds the key)")
        return distributed.Security(tls_ca_file=tls["ca_file"], tls_client_cert=tls["cert"],
                                    tls_client_key=tls.get("key"), require_encryption=True)
    security = distributed.Security()  # Dask's configuration
    if encrypted and not security.tls_ca_file:
        raise DistributedError(f"{scheduler}: a TLS scheduler needs certificates: give --tls-ca-file, --tls-cert "
                               "and --tls-key (or set distributed.comm.tls.ca-file and .client.cert/.key in "
                               "Dask's configuration)")
    return security


def _client(distributed, scheduler: str, security):
    """A client of ``scheduler``, or one line naming it: unreachable, silent, or not speaking Dask."""
    if not scheduler.strip():
        raise DistributedError("--scheduler '': expected a scheduler's address such as tcp://HOST:8786")
    try:
        seconds = connect_seconds()
        _identity(scheduler, security, seconds)  # the Client's own start never gives up on a silent peer
        return distributed.Client(scheduler, timeout=f"{seconds}s", security=security)
    except TimeoutError:
        raise DistributedError(f"{scheduler}: no answer from a Dask scheduler in {seconds:g} s (a frozen "
                               "scheduler, or another service on that port?)") from None
    except OSError as exc:
        raise DistributedError(f"{scheduler}: cannot reach the Dask scheduler ({_short(error_message(exc))})") from None
    except (MemoryError, ValueError, TypeError, EOFError) as exc:  # another protocol's bytes read as Dask's frames
        raise DistributedError(f"{scheduler}: does not answer as a Dask scheduler (another service on that port? "
                               f"{type(exc).__name__}: {_short(error_message(exc))})") from None
    except Exception as exc:  # noqa: BLE001 (whatever the handshake raised: still the address's fault)
        raise DistributedError(f"{scheduler}: the Dask handshake failed ({type(exc).__name__}: "
                               f"{_short(error_message(exc))})") from None


def _identity(scheduler: str, security, seconds: float) -> dict:
    """The scheduler's ``identity``, asked on a connection of its own, within ``seconds`` for the
    handshake and as many for the answer.

    Raises
    ------
    TimeoutError
        No answer in time. (OSError: no connection; other errors: the peer does not speak Dask.)
    """
    import asyncio

    from distributed.comm import connect as comm_connect

    async def ask():
        comm = await comm_connect(scheduler, timeout=seconds, **security.get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await asyncio.wait_for(comm.read(), seconds)
        finally:
            comm.abort()

    answer = asyncio.run(asyncio.wait_for(ask(), 3 * seconds))
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        raise ValueError(f"it answered {_short(repr(answer), 60)}, not as a scheduler")
    return answer


def connect_seconds() -> float:
    """Seconds to wait for a scheduler's answer: Dask's ``distributed.comm.timeouts.connect``
    (:data:`CONNECT_SECONDS` unless configured)."""
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect", CONNECT_SECONDS), "s"))


def answer_seconds() -> float:
    """Seconds the scheduler has to answer a question during a run: Dask's
    ``distributed.comm.timeouts.tcp`` (30 s unless configured)."""
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.tcp", 30), "s"))


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


@contextlib.contextmanager
def connect(cluster: str | None = None, scheduler: str | None = None, *, quiet: bool = True,
            tls: dict | None = None):
    """A :class:`distributed.Client` for the duration: of a new local cluster
    (``cluster="local:N"``, on loopback, its dashboard too) or of the scheduler at
    ``scheduler`` (``tls``: its certificates, :func:`security_for`). On exit the
    client is closed, and a local cluster with it (its worker processes end).

    Raises
    ------
    DistributedError
        The scheduler cannot be reached, does not answer as a Dask scheduler, or no worker joins it.
    """
    distributed = _distributed()
    level = logging.CRITICAL if quiet else logging.WARNING
    if scheduler is not None:
        logging.getLogger("distributed").setLevel(level)
        client = _client(distributed, scheduler, security_for(scheduler, tls))
        try:
            try:
                client.wait_for_workers(1, timeout=WORKER_SECONDS)
            except TimeoutError:
                raise DistributedError(f"{scheduler}: no worker joined the scheduler in {WORKER_SECONDS} s") from None
            yield client
        finally:
            client.close()
        return
    workers = parse_cluster(cluster or "local")
    import dask

    with dask.config.set(LOCAL_SCHEDULER), _worker_logging(level):
        local = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                         host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                         silence_logs=level)  # (dashboard None still takes 8787)
    try:
        client = distributed.Client(local)
        try:
            from .plugin import IgnoreInterrupts

            client.register_plugin(IgnoreInterrupts())
            with _worker_logging(level):  # for the workers the nanny restarts
                yield client
            _settle(client, workers)
        finally:
            client.close()
    finally:
        with contextlib.suppress(KeyError):
            # distributed 2026.11: the cluster's worker watcher may look up a worker the scheduler
            # has just removed (a restart racing the close) and raise from close(); all is shut by then
            local.close()


#: Seconds a run that ended may wait for the workers its nanny is restarting, before the cluster closes.
SETTLE_SECONDS = 10


def _settle(client, workers: int) -> None:
    """Wait (briefly) until the cluster has its ``workers`` again: a worker
    that is starting while its cluster closes prints a traceback of its own."""
    try:
        client.wait_for_workers(workers, timeout=SETTLE_SECONDS)
    except Exception:  # a worker that does not come back is the run's business, not the close's
        pass


@contextlib.contextmanager
def _worker_logging(level: int):
    """Worker processes started meanwhile log at ``level`` (a nanny's
    ``silence_logs`` quiets only its own logger: a restarted worker would print
    its INFO lines on the user's terminal). Dask reads the variable when a
    worker process imports it."""
    name, old = "DASK_LOGGING__DISTRIBUTED", os.environ.get("DASK_LOGGING__DISTRIBUTED")
    os.environ[name] = logging.getLevelName(level).lower()
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def worker_count(client) -> int:
    return len(client.scheduler_info().get("workers", {}))


def check_workers(client, source, expected: dict) -> None:
    """Refuse the run if a worker's versions (:func:`worker_versions`) differ from ``expected``.

    Raises
    ------
    WorkerMismatch
        One line naming the first worker that differs and how.
    """
    found = client.run(worker_versions, source)
    if not found:
        raise DistributedError("the cluster has no worker")
    for address, versions in sorted(found.items()):
        words = mismatch(versions, expected)
        if words:
            raise WorkerMismatch(f"worker {address}: {words}; every worker needs the client's versions")


def _suspicious(keys, dask_scheduler=None) -> dict:
    """On the scheduler: how many workers died while running each task."""
    tasks = dask_scheduler.tasks
    return {key: getattr(tasks.get(key), "suspicious", 0) for key in keys}


def retries_of(client, key) -> int:
    """Attempts of the task ``key`` lost with a dying worker (ask before releasing it)."""
    try:
        found = client.run_on_scheduler(_suspicious, [key], callback_timeout=answer_seconds())
    except TimeoutError:
        raise DistributedError(f"{client.scheduler.address}: the Dask scheduler stopped answering (nothing in "
                               f"{answer_seconds():g} s)") from None
    return int(found.get(key, 0) or 0)
