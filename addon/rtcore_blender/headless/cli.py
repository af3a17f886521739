"""The ``rtcore`` commands for .blend files, headless (through the bpy module)::

    rtcore render SCENE.blend [-o OUT.exr|OUT.png] [--frame N | --frames A-B]
                  [--camera NAME] [--width W --height H] [--accel A] [--mode cast|trace|forward]
                  [--sphere S] [--triangle T] [--passes P,...] [--workers N] [-q]
    rtcore export SCENE.blend -o scene.json [--frame N] [--camera NAME] [--width W --height H]
    rtcore compare SCENE.blend [--json] [--out DIR] [--camera NAME] [--view-layer NAME]
                   [--width W --height H] [--percentage P] [--accel A] [--threads N] [-v]

:func:`main` is the plug-in callable of the entry points (``rtcore.commands``:
``export``, ``compare``; ``rtcore.renderers``: ``blend``) that ``rtcore``'s
command line dispatches to, with the whole argument list and the cancel event
(:mod:`rtcore.commandline`, which also turns the errors raised here into one
line and an exit status).

Every command opens the .blend with embedded scripts NOT run (auto-run off,
whatever the file or the preferences say), exports through the add-on's
exporter (the code F12 uses), and never saves the .blend. Blender runs in a
child process (:mod:`.child`, :mod:`.process`): its hang at exit or its death
cannot take the run with it; rtcore traces and writes in this process. Frame ranges write
one file per frame with Blender's ``#`` convention: ``out_####.exr`` gives
``out_0001.exr``; a name without ``#`` gets the frame number (4 digits) before
its extension.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

from rtcore.commandline import (
    PROG, CommandError, Parser, bounces, check_output, count, frame_number, image_side, note_unwritten_passes,
    pass_list, positive_int, progress_bar,
)
from rtcore.distributed.cli import frames_type
from rtcore.distributed.frames import frame_path

from .process import BlenderProcess

# -- argument types -----------------------------------------------------------------------


def _common(p) -> None:
    p.add_argument("scene", metavar="SCENE.blend", help="the .blend file (never modified)")
    p.add_argument("--camera", metavar="NAME", help="camera object to render (default: the scene camera)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")


def _size(p) -> None:
    p.add_argument("--width", type=image_side, metavar="W", help="image width (height follows if not given)")
    p.add_argument("--height", type=image_side, metavar="H", help="image height (width follows if not given)")
    p.add_argument("--percentage", type=positive_int, metavar="P",
                   help="render at P%% of the size (the file's, or W x H), as Blender's Resolution %%")


def build_parser() -> argparse.ArgumentParser:
    from rtcore.passes import EXR_PASSES
    from rtcore.rays import ACCELERATORS, CAMERA_RAYS, MODES, SPHERE_METHODS, TRIANGLE_TESTS

    parser = Parser(prog=PROG, description="rtcore with Blender files (headless, through the bpy module).")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    render = sub.add_parser("render", help="render a .blend with rtcore",
                            description="Render SCENE.blend with rtcore to a multilayer EXR (Blender's pass "
                                        "names) or a PNG (Combined).")
    _common(render)
    _size(render)
    render.add_argument("-o", "--output", metavar="OUT", help="OUT.exr or OUT.png; # marks the frame number "
                                                             "(default: SCENE.exr in the current directory)")
    frames = render.add_mutually_exclusive_group()
    frames.add_argument("--frame", type=frame_number, metavar="N", help="frame to render (default: the current frame)")
    frames.add_argument("--frames", type=frames_type, metavar="A-B",
                        help="frames to render, one file each (e.g. 1-250 or 1,5,9-12)")
    render.add_argument("--accel", choices=ACCELERATORS, help="acceleration structure (default bvh)")
    render.add_argument("--camera-rays", choices=CAMERA_RAYS, default="auto",
                        help="camera rays through the item buffer, the traversal of --accel, or either by an "
                             "estimate of the work (default auto; the same images either way)")
    render.add_argument("--mode", choices=MODES, default="cast",
                        help="ray casting, ray tracing, or forward tracing from the lights")
    render.add_argument("--photons", type=positive_int, default=1_000_000, metavar="N",
                        help="photons in forward mode; where they went goes to OUT.photons.json")
    render.add_argument("--samples", type=positive_int, metavar="N",
                        help="samples per pixel of combined (soft shadows, the world's light; default the file's)")
    render.add_argument("--max-depth", type=bounces, metavar="N", help="trace mode's bounces (default the file's)")
    render.add_argument("--sphere", choices=SPHERE_METHODS, help="sphere test (default algebraic)")
    render.add_argument("--triangle", choices=TRIANGLE_TESTS, help="triangle test (default lecture)")
    render.add_argument("--passes", type=pass_list, metavar="P,P,...",
                        help=f"passes (EXR default {','.join(EXR_PASSES)}; PNG: combined, or a heatmap of visits or tests)")
    render.add_argument("--workers", type=count, default=1, metavar="N", help="processes (0: every core; default 1)")
    render.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    from . import distributed

    distributed.add_options(render)  # --cluster, --scheduler, --split, --chunk, --resume

    export = sub.add_parser("export", help="write a .blend's scene in rtcore's format",
                            description="Export SCENE.blend to rtcore's scene file (docs/scene-format.md).")
    _common(export)
    _size(export)
    export.add_argument("-o", "--output", required=True, metavar="scene.json", help="the scene file to write")
    export.add_argument("--frame", type=frame_number, metavar="N", help="frame to export (default: the current frame)")

    compare = sub.add_parser("compare", help="check rtcore against Cycles on a .blend",
                             description="Render SCENE.blend's camera with Cycles (1 sample, no denoising, "
                                         "fixed seed, data passes) and rtcore; compare objects, depth, normals "
                                         "and wall times, and judge each object (exit status 1 naming those "
                                         "that differ).")
    _common(compare)
    _size(compare)
    compare.add_argument("--view-layer", metavar="NAME", help="view layer to compare (default: the active one)")
    compare.add_argument("--json", action="store_true", help="print one JSON object")
    compare.add_argument("-v", "--verbose", action="store_true", help="name every object given a pass index")
    compare.add_argument("--out", metavar="DIR", help="write DIR/SCENE_compare.png: rtcore | Cycles | differences")
    compare.add_argument("--accel", choices=ACCELERATORS, help="rtcore's acceleration structure (default bvh)")
    compare.add_argument("--threads", type=positive_int, default=1, metavar="N",
                         help="Cycles threads and rtcore processes (default 1, the same for both)")
    return parser


# -- frames and file names ----------------------------------------------------------------


def _log(message: str) -> None:
    sys.stderr.write(f"{PROG}: {message}\n")


def _print_report(lines) -> None:
    """The export report (``ExportReport.lines()``, as the render engine's panel shows it), on stderr."""
    for line in lines:
        sys.stderr.write(f"{line}\n")


def _job(args, **extra) -> dict:
    """What the Blender child needs of the command line."""
    keys = ("command", "scene", "camera", "width", "height", "percentage", "frame", "frames", "accel", "threads",
            "out", "view_layer", "verbose")
    return {**{k: getattr(args, k) for k in keys if hasattr(args, k)}, **extra}


# -- commands -----------------------------------------------------------------------------


def cmd_render(args, cancel) -> int:
    from . import distributed

    if distributed.wanted(args):  # a Dask cluster, a tiles split or a resume (rtcore.distributed)
        return distributed.run(args, cancel)
    from rtcore.accel import BUILT
    from rtcore.io.images import passes_for
    from rtcore.itembuffer import choose
    from rtcore.limits import check_render_memory
    from rtcore.rays import TraceOptions
    from rtcore.render import Cancelled, render, tiles

    out = check_output(args.output or Path(args.scene).stem + ".exr", inputs=(args.scene,))
    passes = passes_for(out, args.passes)
    note_unwritten_passes(out, args.passes, passes)
    options = TraceOptions(**{k: getattr(args, k) for k in ("accel", "sphere", "triangle") if getattr(args, k)})
    workers = args.workers if args.workers > 0 else None

    start = time.perf_counter()
    from . import colour

    written, objects, camera, many, view, own = [], 0, None, "#" in out.name, None, {}
    built, ran = sum(BUILT.values()), set()  # structures built in this process; the camera rays' way
    with BlenderProcess(_job(args), debug=args.debug) as blender, progress_bar(quiet=args.quiet) as bar:
        for message in blender.messages():
            if message[0] == "frames":  # one bar over every frame's tiles, started with the first camera
                frames = message[1]
                many = many or len(frames) > 1
                continue
            if message[0] == "view":  # the scene's colour management, for PNGs
                view = message[1]
                continue
            if message[0] == "settings":  # the file's samples and max depth, unless given
                own = message[1]
                continue
            _, frame, rt_scene, camera, report, _ = message
            _print_report(report)
            check_render_memory(camera.width, camera.height, passes, workers=workers or 1, suffix=out.suffix)
            bar.start(len(tiles(camera)) * len(frames))
            objects = len(rt_scene.objects)
            try:
                photons = {}  # forward mode: where the photons went
                ran.add(choose(rt_scene, camera, passes, args.camera_rays))
                images = render(rt_scene, camera, passes, options=options, mode=args.mode, workers=workers,
                                progress=bar.step, cancel=cancel, photons=args.photons, report=photons,
                                camera_rays=args.camera_rays,
                                samples=args.samples or own.get("samples", 1),
                                max_depth=args.max_depth if args.max_depth is not None else own.get("max_depth", 4))
            except Cancelled:  # SIGINT arrived where its KeyboardInterrupt was swallowed
                raise KeyboardInterrupt from None
            target = frame_path(out, frame) if many else out
            colour.write_output(target, images, view)
            if args.mode == "forward":
                from rtcore.forward import ForwardReport, write_report

                write_report(target, photons)
                _log(ForwardReport(**photons).summary())
            written.append(target)
        blender.finish()
    elapsed = time.perf_counter() - start
    if not args.quiet:
        files = str(written[0]) if len(written) == 1 else f"{written[0]} ... {written[-1]}"
        print(f"{PROG}: wrote {len(written)} frame(s) {files} ({camera.width}x{camera.height}, {objects} objects, "
              f"passes {','.join(passes)}, {elapsed:.2f} s; camera rays {'+'.join(sorted(ran))}, "
              f"{sum(BUILT.values()) - built} structures built, accel {options.accel}, mode {args.mode})")
    return 0


def cmd_export(args, cancel) -> int:
    from rtcore import scenefile

    out = check_output(args.output, suffixes=(), inputs=(args.scene,))
    check_output(out.with_suffix(".npz"), suffixes=(), inputs=(args.scene,))  # the arrays beside it
    with BlenderProcess(_job(args), debug=args.debug) as blender:
        for _, frame, scene, camera, report, seconds in blender.messages():
            _print_report(report)
            path = scenefile.save(scene, out, camera=camera)
        blender.finish()
    print(f"{PROG}: wrote {path} ({len(scene.objects)} objects, {len(scene.lights)} lights, "
          f"camera {camera.width}x{camera.height}; exported in {seconds:.2f} s)")
    return 0


def cmd_compare(args, cancel) -> int:
    from .compare import run_in_child
    from .summary import dumps, summary_lines

    result = run_in_child(_job(args), log=_log, debug=args.debug)
    _print_report(result["report"])
    for line in [dumps(result)] if args.json else summary_lines(result):
        print(line)
    failed = result["verdict"]["failures"]
    if failed:  # the verdict, per object: exit 1 naming each one that differs
        _log(f"error: {args.scene}: rtcore differs from Cycles on {', '.join(failed)}")
        return 1
    return 0


COMMANDS = {"render": cmd_render, "export": cmd_export, "compare": cmd_compare}


def main(argv: list[str], cancel) -> int:
    """Run ``render``, ``export`` or ``compare`` of a .blend (``argv[0]`` the
    command); return the exit status. Blender runs in a child process
    (:mod:`.process`); errors are raised for the caller
    (:func:`rtcore.commandline.run_guarded`) to report in one line."""
    command = argv[0] if argv else "render"
    if importlib.util.find_spec("bpy") is None:
        raise CommandError(f"'rtcore {command}' needs bpy: pip install bpy")
    args = build_parser().parse_args(argv)
    args.debug = "--debug" in argv
    return COMMANDS[args.command](args, cancel)
