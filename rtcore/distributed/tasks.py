"""Worker side of a distributed render: the tasks a client submits, the cache
of opened inputs (by content hash) and the encoding of what a task returns.

A task traces in ONE process (``workers=1``): a Dask worker is a daemon
process, which may not start the process pool of ``rtcore.render``; the
cluster's workers are the parallelism.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import options
from ..passes import PASSES, check_names
from .errors import WorkerMismatch
from .sources import Source

#: Render options a client may give, overriding an input's own (a scene file's ``render`` block).
RENDER_OPTIONS = ("passes", "tile_size", *options.TRACE_FIELDS)

@dataclass(frozen=True)
class Job:
    """What every task of one run shares (pickled into each task).

    Attributes
    ----------
    suffix : str
        ``".exr"`` or ``".png"``: how frames are encoded (and which passes they hold).
    given : dict
        Render options from the caller (keys of :data:`RENDER_OPTIONS`), over the input's own.
    mode, samples, max_depth
        As :func:`rtcore.render.render`.
    versions : dict
        The client's versions (:func:`worker_versions`); a task on a worker that differs refuses to run.
    """

    suffix: str
    given: dict = field(default_factory=dict)
    mode: str = "cast"
    samples: int = 1
    max_depth: int = 4
    versions: dict = field(default_factory=dict)


# -- versions -----------------------------------------------------------------------------


def worker_versions(source: Source) -> dict[str, str]:
    """This process's rtcore version and those ``source`` needs (read now, not at import)."""
    from .. import __version__

    return {"rtcore": __version__, **source.versions()}


def mismatch(found: dict, expected: dict) -> str | None:
    """``"rtcore 0.2.0 (the client has 0.1.0)"``-style words for what differs, or None."""
    differences = [f"{name} {found.get(name, 'missing')} (the client has {version})"
                   for name, version in expected.items() if found.get(name) != version]
    return ", ".join(differences) or None


def check_versions(source: Source, expected: dict) -> None:
    """Raise :class:`WorkerMismatch` unless this worker has the ``expected`` versions."""
    if not expected:
        return
    words = mismatch(worker_versions(source), expected)
    if words:
        raise WorkerMismatch(f"worker {_worker_name()}: {words}; every worker needs the client's versions")


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


# -- opened inputs, by hash -------------------------------------------------------------

_OPENED: dict[str, OrderedDict] = {}
_FRAMES: dict[str, tuple] = {}


def opened_input(source: Source, key: str, payload):
    """``source.open(payload)``, once per input hash ``key`` in this process
    (the last :attr:`Source.keep_open` of each kind are kept)."""
    kind = type(source).__qualname__
    cache = _OPENED.setdefault(kind, OrderedDict())
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    while len(cache) >= max(1, source.keep_open):
        _, old = cache.popitem(last=False)
        _FRAMES.pop(kind, None)
        source.close(old)
    cache[key] = source.open(payload)
    return cache[key]


def frame_scene(source: Source, key: str, payload, frame):
    """``(scene, camera, options)`` of ``frame`` of the input ``key``; the last
    frame of each kind is kept, so that the tiles of one image export (and
    build their structures) once per worker."""
    kind = type(source).__qualname__
    opened = opened_input(source, key, payload)
    cached = _FRAMES.get(kind)
    if cached is None or cached[0] != (key, frame) or cached[1] is not opened:
        _FRAMES[kind] = ((key, frame), opened, source.frame(opened, frame))
    return _FRAMES[kind][2]


# -- rendering --------------------------------------------------------------------------


def render_settings(job: Job, input_options: dict):
    """``(passes, TraceOptions, tile_size)``: the job's options over the input's."""
    from ..io.images import passes_for

    settings = options.merge(None, input_options, job.given)
    passes = passes_for(f"frame{job.suffix}", settings["passes"])
    return passes, options.trace_options(settings), int(settings["tile_size"])


def render_frames_task(source: Source, key: str, payload, frames: list, job: Job) -> list[tuple[object, bytes, list]]:
    """Render ``frames`` of one input; returns ``[(frame, encoded image, report lines), ...]``
    (the bytes of the ``job.suffix`` file, written by the client, and :meth:`Source.report`'s lines)."""
    from ..render import render

    check_versions(source, job.versions)
    out = []
    for frame in frames:
        scene, camera, input_options = frame_scene(source, key, payload, frame)
        passes, trace, tile_size = render_settings(job, input_options)
        images = render(scene, camera, passes, options=trace, workers=1, tile_size=tile_size, mode=job.mode,
                        samples=job.samples, max_depth=job.max_depth)
        opened = opened_input(source, key, payload)
        settings = source.output_settings(opened)
        out.append((frame, encode_image(images, job.suffix, source, settings), source.report(opened)))
    return out


def describe_task(source: Source, key: str, payload, frame, job: Job, block: int) -> dict:
    """The image a tiles split makes: its size, passes and the blocks
    (``(x0, y0, x1, y1)``, each ``block`` x ``block`` render tiles, so that
    every render tile lies in one block and samples are seeded as in one process)."""
    from ..render import tiles

    check_versions(source, job.versions)
    scene, camera, input_options = frame_scene(source, key, payload, frame)
    passes, _, tile_size = render_settings(job, input_options)
    opened = opened_input(source, key, payload)
    return {"width": camera.width, "height": camera.height, "passes": passes,
            "blocks": tiles(camera, tile_size * block), "output": source.output_settings(opened),
            "report": source.report(opened)}


def render_block_task(source: Source, key: str, payload, frame, region, job: Job) -> bytes:
    """Render one block ``(x0, y0, x1, y1)`` of ``frame``, render tile by
    render tile exactly as :func:`rtcore.render.render` does; returns its
    passes encoded by :func:`encode_arrays`, each ``(y1-y0, x1-x0, ...)``."""
    from ..render import cast_tile, tiles

    check_versions(source, job.versions)
    scene, camera, input_options = frame_scene(source, key, payload, frame)
    passes, trace, tile_size = render_settings(job, input_options)
    passes = check_names(passes)
    scene.prepare(trace)
    x0, y0, x1, y1 = region
    block = {name: PASSES[name].empty(y1 - y0, x1 - x0) for name in passes}
    for tile in tiles(camera, tile_size, region):
        result = cast_tile(scene, camera, trace, tile, passes, mode=job.mode, samples=job.samples,
                           max_depth=job.max_depth)
        tx0, ty0, tx1, ty1 = tile
        for name, value in result.items():
            block[name][ty0 - y0: ty1 - y0, tx0 - x0: tx1 - x0] = value
    return encode_arrays(block)


# -- encoding ---------------------------------------------------------------------------


def encode_image(images: dict, suffix: str, source: Source, settings=None) -> bytes:
    """The bytes of ``images`` written as a ``suffix`` file by ``source.write``
    (:func:`rtcore.io.images.write_passes`, or the source's own: a .blend's PNG
    through its colour management ``settings``)."""
    with tempfile.TemporaryDirectory(prefix="rtcore-frame-") as folder:
        path = Path(folder, f"frame{suffix}")
        source.write(path, images, settings)
        return path.read_bytes()


def encode_arrays(arrays: dict) -> bytes:
    """Pass arrays as the bytes of an uncompressed ``.npz`` (no pickled objects)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def decode_arrays(data: bytes) -> dict:
    """The inverse of :func:`encode_arrays`."""
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        return {name: npz[name] for name in npz.files}


def hold(payload):
    """The task that holds an input's payload on the cluster (its dependents
    fetch it once per worker; a lost copy is recomputed from the task itself)."""
    return payload
