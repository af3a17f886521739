"""The worker plugin of a local cluster (imported only once Dask is used)."""

from __future__ import annotations

import signal
import threading

from distributed import WorkerPlugin


class IgnoreInterrupts(WorkerPlugin):
    """SIGINT ignored in every worker process of a local cluster (restarted
    ones too): a Ctrl-C at the terminal reaches the whole process group, and
    the run ends through the client, which stops its workers, with no
    traceback from each of them."""

    name = "rtcore-ignore-sigint"

    def setup(self, worker):
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
