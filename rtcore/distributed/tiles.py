"""Client side of a tiles split: one large image rendered as blocks of render
tiles across the cluster, assembled here and written whole (atomically)."""

from __future__ import annotations

import time

import numpy as np

from ..commandline import check_output
from ..render import Cancelled
from .cluster import check_workers, retries_of, worker_count
from .errors import DistributedError
from .futures import RunFutures, outcome, reason
from .run import Report, as_source, frame_targets, make_job, say, written_whole
from .sources import Input
from .tasks import decode_arrays, describe_task, render_block_task

#: Render tiles per side of one task's block in a tiles split (4: 512 x 512 pixels of 128-pixel tiles).
BLOCK_TILES = 4


def render_tiles(source, output, client=None, *, frame=None, options: dict | None = None, mode: str = "cast",
                 samples: int = 1, max_depth: int = 4, block: int = BLOCK_TILES, resume: bool = False,
                 progress=None, cancel=None) -> Report:
    """Render one image as blocks of tiles across the cluster, assembled whole
    here and written atomically (nothing is written unless every block came).

    Parameters
    ----------
    source : Source or path-like
        As :func:`render_frames`.
    output : path-like
        The ``.exr`` or ``.png`` to write.
    client : distributed.Client, optional
        None renders the blocks here.
    frame : int, optional
        The frame (default: the input's current one).
    block : int
        Render tiles per side of a task's block.
    options, mode, samples, max_depth, resume, progress, cancel
        As :func:`render_frames`; ``progress(done, total, block, None)`` after each block.

    Returns
    -------
    Report
        ``unit`` ``"block"``; a failed block is in ``report.failed`` and then no image is written.

    The image equals a single-process :func:`rtcore.render.render`: a block is
    made of whole render tiles, each cast exactly as ``render`` does.
    """
    start = time.perf_counter()
    source = as_source(source)
    output = check_output(frame_targets(output, [frame])[frame])
    job = make_job(source, output.suffix.lower(), options, mode, samples, max_depth, check=client is not None)
    report = Report("block", 0)
    if resume and written_whole(output):
        report.skipped.append(output)
    else:
        inp = source.inputs([frame])[frame]
        if client is not None:
            check_workers(client, source, job.versions)
            report.workers = worker_count(client)
        image = _Assembly(report, progress)
        if client is None:
            _tiles_here(source, inp, frame, job, block, image, cancel)
        else:
            _tiles_on_cluster(client, source, inp, frame, job, block, image, cancel)
        if not report.failed:
            report.written.append(source.write(output, image.images, image.output))
    report.seconds = time.perf_counter() - start
    return report


class _Assembly:
    """The whole image, block by block."""

    def __init__(self, report: Report, progress):
        self.report, self.progress, self.images, self.done = report, progress, {}, 0

    def plan(self, shape: dict) -> list:
        say(shape.get("report"))
        self.width, self.height, self.output = shape["width"], shape["height"], shape["output"]
        self.report.total = len(shape["blocks"])
        return [tuple(b) for b in shape["blocks"]]

    def paste(self, region, data: bytes) -> None:
        x0, y0, x1, y1 = region
        for name, value in decode_arrays(data).items():
            if name not in self.images:
                self.images[name] = np.empty((self.height, self.width) + value.shape[2:], dtype=value.dtype)
            self.images[name][y0:y1, x0:x1] = value
        self._step(region)

    def fail(self, region, reason: str) -> None:
        self.report.failed[region] = reason
        self._step(region)

    def _step(self, region) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.report.total, region, None)


def _tiles_here(source, inp: Input, frame, job, block, image: _Assembly, cancel) -> None:
    for region in image.plan(describe_task(source, inp.key, inp.payload, frame, job, block)):
        if cancel is not None and cancel.is_set():
            raise Cancelled("render cancelled")
        image.paste(region, render_block_task(source, inp.key, inp.payload, frame, region, job))


def _tiles_on_cluster(client, source, inp: Input, frame, job, block, image: _Assembly, cancel) -> None:
    futures = RunFutures(client)
    try:
        futures.submit(describe_task, source, inp, frame, job, block, name="describe", about=None, shared=True)
        for future, region in futures.completed(cancel):
            result, exc = outcome(future)
            attempts = retries_of(client, future.key)
            image.report.retries += attempts
            if exc is not None and region is None:
                raise DistributedError(f"{inp.label}: {reason(exc, attempts)}")
            if exc is not None and type(exc).__name__ == "KilledWorker" and not futures.ran_alone(future):
                name = "tile-{}-{}-{}-{}-alone".format(*region)  # a poison tile kills its workers alone too
                futures.submit(render_block_task, source, inp, frame, region, job, name=name, about=region,
                               shared=True, alone=True)
            elif exc is not None:
                image.fail(region, reason(exc, attempts))
            elif region is None:
                for r in image.plan(result):
                    name = "tile-{}-{}-{}-{}".format(*r)
                    futures.submit(render_block_task, source, inp, frame, r, job, name=name, about=r, shared=True)
            else:
                image.paste(region, result)
            futures.release(future)
            del future
    finally:
        futures.cancel()
