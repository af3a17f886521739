"""Client side: frames rendered on a Dask cluster, each result written the
moment it arrives and its future released at once (the tiles of one image:
:mod:`~rtcore.distributed.tiles`).

Releasing matters: a finished result lives on the worker that computed it
until the client lets it go, and if that worker dies first, Dask recomputes
it. A frame is written once, atomically (:mod:`rtcore.io.atomic`), so a
killed worker, a killed client or Ctrl-C never leaves a partial file, and
``resume`` can trust every file it finds.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..commandline import check_output, error_message
from ..io.atomic import atomic_open
from ..io.images import check_image, is_whole_image
from ..render import Cancelled
from .cluster import check_workers, retries_of, worker_count
from .errors import DistributedError
from .frames import frame_path, has_frame_marks, parse_frames
from .futures import RunFutures, outcome, reason
from .sources import Source, source_for
from .tasks import RENDER_OPTIONS, Job, render_frames_task, worker_versions

#: The render modes a task can do on its own: a pixel depends only on its own rays (forward tracing
#: splats photons anywhere in the image, so neither its frames nor its tiles split).
MODES = ("cast", "trace")


@dataclass
class Report:
    """What a run did.

    Attributes
    ----------
    unit : {"frame", "block"}
    total : int
        Frames (or blocks of render tiles) asked for.
    written : list of Path
        Files written, in the order they were.
    skipped : list of Path
        Files left as they were (``resume``: already written whole).
    failed : dict
        Frame number (or block ``(x0, y0, x1, y1)``) -> one-line reason.
    retries : int
        Task attempts lost with a worker that died while running them.
    seconds : float
        Wall time.
    workers : int
        Workers of the cluster at the start (1: rendered here).
    """

    unit: str = "frame"
    total: int = 0
    written: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: dict = field(default_factory=dict)
    retries: int = 0
    seconds: float = 0.0
    workers: int = 1

    def summary(self) -> str:
        """One line: what was written, skipped, retried and failed, and the wall time."""
        what = f"{self.total} {self.unit}{'' if self.total == 1 else 's'}"
        parts = [f"{len(self.written)} file(s) written"]
        if self.skipped:
            parts.append(f"{len(self.skipped)} already written (resumed)")
        parts.append(f"{self.retries} retr{'y' if self.retries == 1 else 'ies'}")
        if self.failed:
            parts.append(f"{len(self.failed)} failed")
        return f"{what}: {', '.join(parts)}; {self.seconds:.2f} s on {self.workers} worker(s)"

    def _name(self, items: list) -> str:
        """``frame 3``, ``frames 1-4, 7``, ``the current frame``, ``block (0, 0, 512, 512)``."""
        if self.unit != "frame":
            return f"{self.unit}{'s' if len(items) > 1 else ''} {', '.join(map(str, items))}"
        if items == [None]:
            return "the current frame"
        runs: list[list[int]] = []
        for frame in items:
            if runs and frame == runs[-1][-1] + 1:
                runs[-1].append(frame)
            else:
                runs.append([frame])
        words = [f"{run[0]}-{run[-1]}" if len(run) > 2 else ", ".join(map(str, run)) for run in runs]
        return f"frame{'s' if len(items) > 1 else ''} {', '.join(words)}"

    def failure(self) -> str | None:
        """One line naming every failed frame (or block) and why, or None."""
        if not self.failed:
            return None
        # One reason once, with every frame (or block) that failed for it
        by_reason: dict[str, list] = {}
        for item, why in sorted(self.failed.items(), key=lambda item: str(item[0]).zfill(12)):
            by_reason.setdefault(why, []).append(item)
        reasons = "; ".join(f"{self._name(items)}: {why}" for why, items in by_reason.items())
        rest = f"the other {self.total - len(self.failed)} {self.unit}(s) were written" if self.unit == "frame" \
            else "no image was written"
        return f"{len(self.failed)} of {self.total} {self.unit}(s) failed: {reasons}; {rest}"


def write_frame(path: Path, data: bytes) -> None:
    """Write one encoded frame atomically (whole or not at all: read back before it is installed)."""
    with atomic_open(path, "wb", verify=lambda tmp: check_image(tmp, target=path)) as f:
        f.write(data)


def written_whole(path: Path) -> bool:
    """Whether ``path`` is a finished output: an image that reads back whole
    (every pixel decoded), not merely a file that exists (a full disk under an
    older rtcore, or another program, can leave a short one)."""
    return is_whole_image(path)


# -- the shared set-up ----------------------------------------------------------------------


def as_source(source) -> Source:
    """A :class:`Source` as it is, or the one reading a path (:func:`source_for`)."""
    return source if isinstance(source, Source) else source_for(source)


def make_job(source: Source, suffix: str, options: dict | None, mode: str, samples: int, max_depth: int,
             check: bool) -> Job:
    """The :class:`Job` of a run, its arguments checked; ``check`` records the
    client's versions for the workers to match."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(RENDER_OPTIONS))
    if unknown:
        raise ValueError(f"options {', '.join(unknown)}: expected some of {', '.join(RENDER_OPTIONS)}")
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: a distributed render does {' or '.join(MODES)} (each pixel from its own "
                         "rays), not forward tracing")
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples={samples!r}: expected a positive integer")
    if int(max_depth) != max_depth or max_depth < 0:
        raise ValueError(f"max_depth={max_depth!r}: expected a non-negative integer")
    versions = worker_versions(source) if check else {}
    return Job(suffix, options, mode, int(samples), int(max_depth), versions)


def frame_targets(pattern, frames: list) -> dict:
    """Frame -> output path (``#`` in ``pattern`` marks the number; a lone frame
    without ``#`` writes ``pattern`` itself)."""
    if len(frames) == 1 and not has_frame_marks(pattern):
        return {frames[0]: Path(pattern)}
    if None in frames:
        raise DistributedError(f"{pattern}: # stands for a frame number: name the frame (--frame N or --frames "
                               "A-B), or name one file")
    return {frame: frame_path(pattern, frame) for frame in frames}


# -- frames ---------------------------------------------------------------------------------


def render_frames(source, frames, pattern, client=None, *, options: dict | None = None, mode: str = "cast",
                  samples: int = 1, max_depth: int = 4, chunk: int = 1, resume: bool = False, progress=None,
                  cancel=None) -> Report:
    """Render ``frames`` of ``source``, one file each, on a Dask cluster.

    Parameters
    ----------
    source : Source or path-like
        A :class:`~rtcore.distributed.sources.Source`, or a path: a scene file
        (``scene_####.json``: one per frame) or a kind registered in
        ``rtcore.sources`` (the add-on's ``.blend``).
    frames : sequence of int, or str
        Frame numbers, or a spec such as ``"1-250"`` (:func:`parse_frames`).
        ``[None]``: the input's current frame.
    pattern : path-like
        Output ``.exr`` or ``.png``; ``#`` marks the frame number (``out/f_####.exr``).
    client : distributed.Client, optional
        The cluster; None renders here, frame by frame, with the same tasks.
    options : dict, optional
        Render options over the input's own: ``passes``, ``tile_size``, and the
        fields of :class:`~rtcore.rays.TraceOptions` (``accel``, ``sphere``, ...).
    mode, samples, max_depth
        As :func:`rtcore.render.render`.
    chunk : int
        Frames per task (a chunk whose task kills its workers is retried frame by frame).
    resume : bool
        Leave the frames already written (whole) as they are.
    progress : callable, optional
        ``progress(done, total, frame, path)`` after each frame is written (or
        has failed: path None); ``total`` counts the frames to render.
    cancel : threading.Event, optional
        Checked while waiting; once set, :class:`~rtcore.render.Cancelled` is
        raised and the tasks left are cancelled (no file is half-written).

    Returns
    -------
    Report
        Frames that failed are in ``report.failed``, not raised: the others
        are still written.

    Raises
    ------
    WorkerMismatch
        A worker's rtcore (or the source's requirements) differ from this client's.
    """
    start = time.perf_counter()
    source = as_source(source)
    frames = parse_frames(frames) if isinstance(frames, str) else list(frames)
    targets = frame_targets(pattern, frames)
    suffix = check_output(next(iter(targets.values()))).suffix.lower()
    job = make_job(source, suffix, options, mode, samples, max_depth, check=client is not None)
    report = Report("frame", len(frames))
    todo = []
    for frame in frames:
        (report.skipped if resume and written_whole(targets[frame]) else todo).append(frame)
    report.skipped = [targets[f] for f in report.skipped]
    if todo:
        inputs = source.inputs(todo)
        # Consecutive frames of one input go together, ``chunk`` at a time
        runs: list[list] = []
        for frame in todo:
            if runs and inputs[runs[-1][-1]] is inputs[frame] and len(runs[-1]) < chunk:
                runs[-1].append(frame)
            else:
                runs.append([frame])
        done = _Writer(report, targets, len(todo), progress)
        if client is None:
            _frames_here(source, inputs, runs, job, done, cancel)
        else:
            check_workers(client, source, job.versions)
            report.workers = worker_count(client)
            _frames_on_cluster(client, source, inputs, runs, job, done, cancel)
    report.seconds = time.perf_counter() - start
    return report


_SAID: set = set()


def say(lines) -> None:
    """A worker's report lines (a .blend's export report) on stderr, each once per run of this
    process, as a serial render prints its first frame's."""
    for line in lines or ():
        if line not in _SAID:
            _SAID.add(line)
            sys.stderr.write(f"{line}\n")


class _Writer:
    """Writes frames as they arrive, and records them (and failures) in the report."""

    def __init__(self, report: Report, targets: dict, total: int, progress):
        self.report, self.targets, self.progress = report, targets, progress
        self.done, self.total = 0, total

    def write(self, frame, data: bytes, report=()) -> None:
        say(report)
        path = self.targets[frame]
        write_frame(path, data)
        self.report.written.append(path)
        self._step(frame, path)

    def fail(self, frame, reason: str) -> None:
        self.report.failed[frame] = reason
        self._step(frame, None)

    def _step(self, frame, path) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.total, frame, path)


def _frames_here(source, inputs, runs, job, done: _Writer, cancel) -> None:
    """The serial run: the tasks called in this process, frame by frame."""
    for frames in runs:
        for frame in frames:
            if cancel is not None and cancel.is_set():
                raise Cancelled("render cancelled")
            inp = inputs[frame]
            try:
                results = render_frames_task(source, inp.key, inp.payload, [frame], job)
            except (KeyboardInterrupt, Cancelled):
                raise
            except Exception as exc:  # reported with the frame, the others still rendered
                done.fail(frame, error_message(exc))
                continue
            for number, data, report in results:
                done.write(number, data, report)


def _frames_on_cluster(client, source, inputs, runs, job, done: _Writer, cancel) -> None:
    """Submit every chunk, write each frame as its task finishes, release at once."""
    futures = RunFutures(client)

    uses = Counter(inputs[frames[0]].key for frames in runs)

    def submit(frames, alone=False):
        name = f"frames-{frames[0]}-{frames[-1]}" if len(frames) > 1 else f"frame-{frames[0]}"
        inp = inputs[frames[0]]
        futures.submit(render_frames_task, source, inp, frames, job, name=name + "-alone" * alone, about=frames,
                       shared=uses[inp.key] > 1, alone=alone)

    try:
        for frames in runs:
            submit(frames)
        for future, frames in futures.completed(cancel):
            results, exc = outcome(future)
            attempts = retries_of(client, future.key)
            done.report.retries += attempts
            if exc is None:
                for frame, data, report in results:
                    done.write(frame, data, report)
            else:
                killed = type(exc).__name__ == "KilledWorker"
                if killed and len(frames) > 1:
                    for frame in frames:  # find the frame that kills its worker
                        submit([frame])
                elif killed and not futures.ran_alone(future):
                    submit(frames, alone=True)  # or an innocent frame that shared a dying worker
                else:
                    for frame in frames:
                        done.fail(frame, reason(exc, attempts))
            futures.release(future)
            del future
    finally:
        futures.cancel()
