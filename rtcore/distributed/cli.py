"""``rtcore render``'s distributed options, for every input kind.

::


    rtcore render IN -o out/f_####.exr --frames 1-250 [--cluster local:N | --scheduler tcp://host:8786]
                  [--chunk N] [--resume]
    rtcore render IN -o big.exr --split tiles [--cluster local:N | --scheduler ADDRESS]

A command line adds them with :func:`add_options`, asks :func:`wanted` after
parsing, and hands over to :func:`run` with the :class:`Source` of its input
(scene files here; the add-on's headless package passes its .blend source).
"""

from __future__ import annotations

import argparse

from .. import options
from ..commandline import PROG, interruption, note_unwritten_passes, positive_int, progress_bar
from ..render import Cancelled
from .cluster import connect, parse_cluster
from .errors import DistributedError
from .frames import parse_frames
from .run import MODES, render_frames
from .sources import Source
from .tiles import render_tiles

#: The options of :mod:`rtcore.options` that are render options of a task (over the input's own).
_GIVEN = ("passes", "tile_size", "accel", "sphere", "triangle")

SPLITS = ("frames", "tiles")


def frames_type(text: str) -> list[int]:
    """argparse type of ``--frames``: ``"1-4,7"`` -> ``[1, 2, 3, 4, 7]`` (:func:`parse_frames`)."""
    try:
        return parse_frames(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cluster(text: str) -> str:
    try:
        parse_cluster(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def add_frames(parser, *, help: str = "frames to render, one file each (e.g. 1-250 or 1,5,9-12)") -> None:
    """``--frames A-B``: a frame list (:func:`frames_type`), for a parser or a group of one."""
    parser.add_argument("--frames", type=frames_type, metavar="A-B", help=help)


def _scheduler(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a scheduler's address such as tcp://HOST:8786, got ''")
    return text.strip()


def add_options(parser: argparse.ArgumentParser, *, frames: bool = True) -> None:
    """Add ``--cluster``, ``--scheduler``, ``--split``, ``--chunk``, ``--resume``
    (and ``--frames`` unless the parser has its own) to a render parser."""
    group = parser.add_argument_group("distributed (Dask; see docs/distributed.md)")
    if frames:
        add_frames(group, help="frames to render, one file each (e.g. 1-250 or 1,5,9-12); the input names "
                               "one file per frame with # (scene_####.json) and so does -o (out/f_####.exr)")
    where = group.add_mutually_exclusive_group()
    where.add_argument("--cluster", type=_cluster, metavar="local:N",
                       help="render on a new local Dask cluster of N worker processes (one thread each)")
    where.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:8786",
                       help="render on the existing Dask cluster of this scheduler (tls://HOST:8786 with the "
                            "--tls-* certificates; docs/distributed.md: whom a cluster trusts)")
    group.add_argument("--tls-ca-file", metavar="CA.pem", help="the certificate authority of a tls:// scheduler")
    group.add_argument("--tls-cert", metavar="CERT.pem", help="this client's certificate for a tls:// scheduler")
    group.add_argument("--tls-key", metavar="KEY.pem", help="the key of --tls-cert")
    group.add_argument("--split", choices=SPLITS, default="frames",
                       help="one task per frame (default), or the tiles of one large image across the cluster")
    group.add_argument("--chunk", type=positive_int, default=1, metavar="N",
                       help="frames per task, for frames of one input such as a .blend (default 1)")
    group.add_argument("--resume", action="store_true", help="keep the frames already written (whole)")


def wanted(args, *, own_frames: bool = True) -> bool:
    """Whether the parsed ``args`` ask for a distributed (or resumable) render;
    ``own_frames``: ``--frames`` is this module's (a serial frame list counts)."""
    return bool(getattr(args, "cluster", None) or getattr(args, "scheduler", None) is not None
                or getattr(args, "resume", False)
                or getattr(args, "split", "frames") == "tiles" or (own_frames and getattr(args, "frames", None)))


def frames_of(args) -> list:
    """The frames ``args`` name: ``--frames`` (a list, or an ``(A, B)`` range),
    ``--frame N``, else the input's current frame (``[None]``)."""
    frames = getattr(args, "frames", None)
    if isinstance(frames, tuple):
        return list(range(frames[0], frames[1] + 1))
    if frames:
        return list(frames)
    frame = getattr(args, "frame", None)
    return [frame]


def run(args, source: Source, cancel=None, *, output: str | None = None) -> int:
    """Run the render ``args`` describe on ``source``; print the summary line.

    Raises
    ------
    DistributedError
        Frames failed (one line naming them; the others were written), or the
        cluster could not be used.
    """
    if getattr(args, "workers", None) not in (None, 1):
        raise DistributedError("--workers does not apply to a distributed render: each task traces in one "
                               "process; give the cluster more workers instead")
    mode = getattr(args, "mode", None) or "cast"
    if mode not in MODES:
        raise DistributedError(f"--mode {mode}: a distributed render does {' or '.join(MODES)} (each pixel from "
                               "its own rays), not forward tracing")
    output = output or args.output
    if getattr(args, "passes", None):
        from ..io.images import passes_for

        note_unwritten_passes(output, args.passes, passes_for(output, args.passes))
    frames = frames_of(args)
    max_depth = getattr(args, "max_depth", None)
    given = options.given(args)
    settings = {"options": {k: given[k] for k in _GIVEN if k in given},
                "mode": mode, "samples": getattr(args, "samples", None) or 1,
                "max_depth": 4 if max_depth is None else max_depth, "resume": args.resume, "cancel": cancel}
    if args.split == "tiles" and len(frames) > 1:
        raise DistributedError("--split tiles renders one image: give --frame N (or no frame), not a range")
    remote = args.cluster or args.scheduler is not None
    tls = {"ca_file": getattr(args, "tls_ca_file", None), "cert": getattr(args, "tls_cert", None),
           "key": getattr(args, "tls_key", None)}
    with progress_bar(quiet=args.quiet, unit="frame" if args.split == "frames" else "block") as bar:
        def step(done, total, *_):
            bar.start(total)
            bar.step()

        try:
            if remote:
                quiet = not getattr(args, "debug", False)
                with connect(cluster=args.cluster, scheduler=args.scheduler, quiet=quiet, tls=tls) as client:
                    report = _render(source, frames, output, client, args, settings, step)
            else:
                report = _render(source, frames, output, None, args, settings, step)
        except Cancelled:  # the cancel event was seen before the KeyboardInterrupt
            raise interruption(cancel) from None
    if not args.quiet:
        print(f"{PROG}: {report.summary()}")
    if report.failed:
        raise DistributedError(report.failure())
    return 0


def _render(source, frames, output, client, args, settings, step):
    if args.split == "tiles":
        return render_tiles(source, output, client, frame=frames[0], progress=step, **settings)
    return render_frames(source, frames, output, client, chunk=args.chunk, progress=step, **settings)
