"""The ``rtcore`` commands for .blend files, headless (through the bpy module)::

    rtcore render SCENE.blend [-o OUT.exr|OUT.png] [--frame N | --frames A-B]
                  [--camera NAME] [--framing-camera] [--width W --height H] [--accel A] [--mode cast|trace|forward]
                  [--sphere S] [--triangle T] [--passes P,...] [--workers N] [-q]
    rtcore export SCENE.blend -o scene.json [--frame N] [--camera NAME] [--width W --height H]
    rtcore compare SCENE.blend [--json] [--out DIR] [--camera NAME | --framing-camera] [--view-layer NAME]
                   [--width W --height H] [--percentage P] [--accel A] [--threads N] [-v]
                   [--combined [--samples N] [--cycles-samples M] [--tolerance T]]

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

from rtcore.commandline import (PROG, CommandError, Parser, add_debug, add_json, add_output, add_quiet, check_output,
                                frame_number, interruption, note_unwritten_passes, positive_int, progress_bar)

from .process import BlenderProcess, drop_early, start_early

# -- argument parsing ---------------------------------------------------------------------


#: The render options of ``rtcore render SCENE.blend`` and ``rtcore compare`` (declared in
#: :mod:`rtcore.options`; the size is the .blend's unless given).
RENDER_OPTIONS = ("width", "height", "accel", "camera_rays", "shadow_rays", "mode", "photons", "samples", "max_depth",
                  "bounces", "sphere", "triangle", "passes", "workers", "tile_size")
COMPARE_OPTIONS = ("width", "height", "accel")


def _common(p, *options_taken: str) -> None:
    from rtcore import options

    p.add_argument("scene", metavar="SCENE.blend", help="the .blend file (never modified)")
    p.add_argument("--camera", metavar="NAME", help="camera object to render (default: the scene camera)")
    p.add_argument("--framing-camera", action="store_true",
                   help="a scene without a camera is seen through one added in memory that frames everything "
                        "it renders (50 mm, from the front-right and above)")
    add_debug(p)
    options.add_options(p, *options_taken)
    p.add_argument("--percentage", type=positive_int, metavar="P",
                   help="render at P%% of the size (the file's, or W x H), as Blender's Resolution %%")


def _frame(p) -> None:
    p.add_argument("--frame", type=frame_number, metavar="N", help="frame to render (default: the current frame)")


def build_parser() -> argparse.ArgumentParser:
    from rtcore.distributed.cli import add_frames

    parser = Parser(prog=PROG, description="rtcore with Blender files (headless, through the bpy module).")
    add_debug(parser, everywhere=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    render = sub.add_parser("render", help="render a .blend with rtcore",
                            description="Render SCENE.blend with rtcore to a multilayer EXR (Blender's pass "
                                        "names) or a PNG (Combined).")
    _common(render, *RENDER_OPTIONS)
    add_output(render, required=False, help="OUT.exr or OUT.png; # marks the frame number (default: SCENE.exr "
                                            "in the current directory)")
    frames = render.add_mutually_exclusive_group()
    _frame(frames)
    add_frames(frames)
    add_quiet(render)
    from . import distributed

    distributed.add_options(render)  # --cluster, --scheduler, --split, --chunk, --resume

    export = sub.add_parser("export", help="write a .blend's scene in rtcore's format",
                            description="Export SCENE.blend to rtcore's scene file (docs/scene-format.md).")
    _common(export, "width", "height")
    add_output(export, required=True, metavar="scene.json", help="the scene file to write")
    _frame(export)

    compare = sub.add_parser("compare", help="check rtcore against Cycles on a .blend",
                             description="Render SCENE.blend's camera with Cycles (1 sample, no denoising, "
                                         "fixed seed, data passes) and rtcore; compare objects, depth, normals "
                                         "and wall times, and judge each object (exit status 1 naming those "
                                         "that differ).")
    _common(compare, *COMPARE_OPTIONS)
    compare.add_argument("--view-layer", metavar="NAME", help="view layer to compare (default: the active one)")
    add_json(compare, help="print one JSON object")
    compare.add_argument("-v", "--verbose", action="store_true", help="name every object given a pass index")
    compare.add_argument("--out", metavar="DIR", help="write DIR/SCENE_compare.png: rtcore | Cycles | differences")
    compare.add_argument("--threads", type=positive_int, default=1, metavar="N",
                         help="Cycles threads and rtcore processes (default 1, the same for both)")
    from .combined_render import add_options

    add_options(compare)  # --combined, --samples, --cycles-samples, --tolerance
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
    keys = ("command", "scene", "camera", "framing_camera", "width", "height", "percentage", "frame", "frames", "accel", "threads",
            "out", "view_layer", "verbose")
    return {**{k: getattr(args, k) for k in keys if hasattr(args, k)}, **extra}


# -- commands -----------------------------------------------------------------------------


def cmd_render(args, cancel) -> int:
    from . import distributed

    if distributed.wanted(args):  # a Dask cluster, a tiles split or a resume (rtcore.distributed)
        if args.framing_camera:
            raise CommandError(f"{args.scene}: --framing-camera is taken on this machine only (no --scheduler, "
                               "--cluster, --split tiles or --resume)")
        if "vector" in (args.passes or ()):  # its workers export one frame each, not its neighbours
            raise CommandError(f"{args.scene}: the Vector pass is rendered on this machine only (no --scheduler, "
                               "--cluster, --split tiles or --resume)")
        drop_early()  # its workers open the file themselves
        return distributed.run(args, cancel)
    from rtcore import options
    from rtcore.accel import BUILT
    from rtcore.distributed.frames import frame_path
    from rtcore.io.images import passes_for
    from rtcore.limits import check_render_memory
    from rtcore.itembuffer import choose
    from rtcore.render import Cancelled, render, tiles

    out = check_output(args.output or Path(args.scene).stem + ".exr", inputs=(args.scene,))
    passes = passes_for(out, args.passes)
    note_unwritten_passes(out, args.passes, passes)
    trace = options.trace_options(options.merge(args))
    workers = options.workers(options.merge(args))

    start = time.perf_counter()
    from . import colour

    written, objects, camera, many, view, own = [], 0, None, "#" in out.name, None, {}
    built, ran = sum(BUILT.values()), set()  # structures built in this process; the camera rays' way
    with BlenderProcess(_job(args, motion="vector" in passes), debug=args.debug) as blender, \
            progress_bar(quiet=args.quiet) as bar:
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
            settings = options.merge(args, own)  # the flags over the file's samples and max depth
            check_render_memory(camera.width, camera.height, passes, tile_size=settings["tile_size"],
                                workers=workers or 1, suffix=out.suffix)
            bar.start(len(tiles(camera, settings["tile_size"])) * len(frames))
            objects = len(rt_scene.objects)
            try:
                photons = {}  # forward mode: where the photons went
                ran.add(choose(rt_scene, camera, passes, settings["camera_rays"]))
                images = render(rt_scene, camera, passes, options=trace, mode=settings["mode"], workers=workers,
                                tile_size=settings["tile_size"], progress=bar.step, cancel=cancel,
                                photons=settings["photons"], report=photons, samples=settings["samples"],
                                max_depth=settings["max_depth"], camera_rays=settings["camera_rays"],
                                bounces=settings["bounces"])
            except Cancelled:  # SIGINT arrived where its KeyboardInterrupt was swallowed
                raise interruption(cancel) from None
            target = frame_path(out, frame) if many else out
            colour.write_output(target, images, view)
            if settings["mode"] == "forward":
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
              f"{sum(BUILT.values()) - built} structures built, accel {trace.accel}, mode {args.mode or 'cast'})")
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

    if args.combined:  # the picture, path mode against Cycles, with a noise-aware verdict
        from .combined_render import cmd_combined

        return cmd_combined(args, _job(args, combined=True, samples=args.samples, cycles_samples=args.cycles_samples),
                            _log)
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
    if command in ("render", "export") and not {"-h", "--help"} & set(argv):
        start_early()  # Blender's start-up while rtcore is imported and the command line parsed
    try:
        args = build_parser().parse_args(argv)
        args.debug = "--debug" in argv
        return COMMANDS[args.command](args, cancel)
    finally:
        drop_early()  # (not taken: the command failed first, or ran on a cluster)
