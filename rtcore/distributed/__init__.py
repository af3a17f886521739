"""Frames and tiles across machines, on Dask distributed (docs/distributed.md).

>>> from rtcore.distributed import connect, render_frames      # doctest: +SKIP
>>> with connect(cluster="local:2") as client:
...     report = render_frames("scenes/s_####.json", "1-8", "out/f_####.exr", client)
>>> report.summary()
'8 frames: 8 file(s) written, 0 retries; 6.10 s on 2 worker(s)'

A task carries the input's content hash, a chunk of frames (or a block of
tiles) and the options, and returns the encoded image: no storage is shared.
The input itself travels once per worker (a holder task per hash), and each
worker keeps what it opened by hash. The client writes each frame atomically
as it arrives and releases its future at once, so a worker killed after
finishing a frame does not make that frame run (and be written) twice.

Modules: :mod:`~rtcore.distributed.frames` (frame specs and numbered names),
:mod:`~rtcore.distributed.sources` (what is read: scene files, and the kinds
other packages register), :mod:`~rtcore.distributed.tasks` (worker side),
:mod:`~rtcore.distributed.run` (client side, frames),
:mod:`~rtcore.distributed.tiles` (client side, the tiles of one image),
:mod:`~rtcore.distributed.futures` (a run's tasks on the cluster),
:mod:`~rtcore.distributed.cluster` (connecting, versions),
:mod:`~rtcore.distributed.plugin` (the local workers' SIGINT),
:mod:`~rtcore.distributed.cli` (``rtcore render``'s options). Dask is imported
only when a cluster is used.
"""

from .cluster import ALLOWED_FAILURES, connect, parse_cluster
from .errors import DistributedError, WorkerMismatch
from .frames import frame_path, parse_frames
from .run import Report, render_frames
from .sources import SOURCES_GROUP, Input, SceneFiles, Source, source_for
from .tiles import render_tiles

__all__ = [
    "ALLOWED_FAILURES", "DistributedError", "Input", "Report", "SOURCES_GROUP", "SceneFiles", "Source",
    "WorkerMismatch", "connect", "frame_path", "parse_cluster", "parse_frames", "render_frames", "render_tiles",
    "source_for",
]
