"""The Blender side of the ``rtcore`` command line: ``.blend`` inputs, headless.

``rtcore/cli.py`` imports this module lazily (with the repository root on
``sys.path``) and calls :func:`main` with the whole argument list::

    rtcore render SCENE.blend [-o OUT.exr|OUT.png] [--frame N | --frames A-B]
                  [--camera NAME] [--width W --height H] [--accel A] [--mode cast|trace]
                  [--sphere S] [--triangle T] [--passes P,...] [--workers N] [-q]
    rtcore export SCENE.blend -o scene.json [--frame N] [--camera NAME] [--width W --height H]
    rtcore compare SCENE.blend [--json] [--out DIR] [--camera NAME] [--accel A] [--threads N]

Every command opens the .blend with embedded scripts NOT run (auto-run off,
whatever the file or the preferences say), exports through the add-on's
exporter (the code F12 uses), and never saves the .blend. Frame ranges write
one file per frame with Blender's ``#`` convention: ``out_####.exr`` gives
``out_0001.exr``; a name without ``#`` gets the frame number (4 digits) before
its extension. Errors print one line ``rtcore: error: ...`` on stderr and exit
with status 1 (usage errors: 2).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

from rtcore.cli import EXIT_ERROR, PROG, Parser, interrupted, pass_list, positive_int, report_error


class CliError(Exception):
    """An expected failure with a one-line message."""


# -- argument types -----------------------------------------------------------------------


def _frame_range(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(-?\d+)\s*(?:-|\.\.|:)\s*(-?\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected a frame range A-B, got {text!r}")
    a, b = int(match.group(1)), int(match.group(2))
    if b < a:
        raise argparse.ArgumentTypeError(f"frame range {text!r}: the end comes before the start")
    return a, b


def build_parser() -> argparse.ArgumentParser:
    from rtcore.io.images import EXR_PASSES
    from rtcore.rays import ACCELERATORS, SPHERE_METHODS, TRIANGLE_TESTS

    parser = Parser(prog=PROG, description="rtcore with Blender files (headless, through the bpy module).")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    def common(p):
        p.add_argument("scene", metavar="SCENE.blend", help="the .blend file (never modified)")
        p.add_argument("--camera", metavar="NAME", help="camera object to render (default: the scene camera)")
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")

    def size(p):
        p.add_argument("--width", type=positive_int, metavar="W", help="image width (height follows if not given)")
        p.add_argument("--height", type=positive_int, metavar="H", help="image height (width follows if not given)")

    render = sub.add_parser("render", help="render a .blend with rtcore",
                            description="Render SCENE.blend with rtcore to a multilayer EXR (Blender's pass "
                                        "names) or a PNG (Combined).")
    common(render)
    size(render)
    render.add_argument("-o", "--output", metavar="OUT", help="OUT.exr or OUT.png; # marks the frame number "
                                                             "(default: SCENE.exr in the current directory)")
    frames = render.add_mutually_exclusive_group()
    frames.add_argument("--frame", type=int, metavar="N", help="frame to render (default: the current frame)")
    frames.add_argument("--frames", type=_frame_range, metavar="A-B", help="render frames A to B, one file each")
    render.add_argument("--accel", choices=ACCELERATORS, help="acceleration structure (default bvh)")
    render.add_argument("--mode", choices=("cast", "trace"), default="cast", help="ray casting or ray tracing")
    render.add_argument("--sphere", choices=SPHERE_METHODS, help="sphere test (default algebraic)")
    render.add_argument("--triangle", choices=TRIANGLE_TESTS, help="triangle test (default lecture)")
    render.add_argument("--passes", type=pass_list, metavar="P,P,...",
                        help=f"passes (EXR default {','.join(EXR_PASSES)}; PNG: combined, or a heatmap of visits or tests)")
    render.add_argument("--workers", type=int, default=1, metavar="N", help="processes (0: every core; default 1)")
    render.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")

    export = sub.add_parser("export", help="write a .blend's scene in rtcore's format",
                            description="Export SCENE.blend to rtcore's scene file (docs/scene-format.md).")
    common(export)
    size(export)
    export.add_argument("-o", "--output", required=True, metavar="scene.json", help="the scene file to write")
    export.add_argument("--frame", type=int, metavar="N", help="frame to export (default: the current frame)")

    compare = sub.add_parser("compare", help="check rtcore against Cycles on a .blend",
                             description="Render SCENE.blend's camera with Cycles (1 sample, no denoising, "
                                         "fixed seed, data passes) and rtcore; compare objects, depth, normals "
                                         "and wall times.")
    common(compare)
    compare.add_argument("--json", action="store_true", help="print one JSON object")
    compare.add_argument("--out", metavar="DIR", help="write DIR/SCENE_compare.png: rtcore | Cycles | differences")
    compare.add_argument("--accel", choices=ACCELERATORS, help="rtcore's acceleration structure (default bvh)")
    compare.add_argument("--threads", type=positive_int, default=1, metavar="N",
                         help="Cycles threads and rtcore processes (default 1, the same for both)")
    return parser


# -- frames and file names ----------------------------------------------------------------


def frame_path(pattern: str | os.PathLike, frame: int) -> Path:
    """Blender's frame numbering: the last run of ``#`` becomes the zero-padded
    frame; without ``#``, four digits go before the extension.

    >>> str(frame_path("out_####.exr", 1)), str(frame_path("out.exr", 12))
    ('out_0001.exr', 'out0012.exr')
    """
    path = Path(pattern)
    name = path.name
    runs = list(re.finditer(r"#+", name))
    if runs:
        run = runs[-1]
        number = f"{frame:0{len(run.group())}d}"
        return path.with_name(name[: run.start()] + number + name[run.end():])
    return path.with_name(f"{path.stem}{frame:04d}{path.suffix}")


def _set_resolution(width: int | None, height: int | None) -> None:
    """Override the render size in memory (the .blend is not saved)."""
    import bpy

    if width is None and height is None:
        return
    r = bpy.context.scene.render
    w = r.resolution_x * r.resolution_percentage / 100.0
    h = r.resolution_y * r.resolution_percentage / 100.0
    if width is None:
        width = max(1, round(w * height / h))
    if height is None:
        height = max(1, round(h * width / w))
    r.resolution_x, r.resolution_y, r.resolution_percentage = int(width), int(height), 100


def _frame_set(frame: int | None) -> None:
    import bpy

    if frame is not None:
        bpy.context.scene.frame_set(frame)


def _print_report(report) -> None:
    from .compare import _report_lines

    for line in _report_lines(report):
        sys.stderr.write(f"{PROG}: export: {line}\n")


def _open(args):
    from .compare import open_blend, scene_camera

    open_blend(args.scene)
    return scene_camera(args.camera)


# -- commands -----------------------------------------------------------------------------


def cmd_render(args) -> int:
    import bpy

    from rtcore.io.images import OUTPUT_FORMATS, passes_for, write_passes
    from rtcore.rays import TraceOptions
    from rtcore.render import Cancelled, tiles

    from .compare import export_rtcore, quiet_stdout, render_rtcore_passes

    out = Path(args.output) if args.output else Path(Path(args.scene).stem + ".exr")
    suffix = out.suffix.lower()
    if suffix not in OUTPUT_FORMATS:
        raise CliError(f"{out}: unsupported output format {suffix or '(none)'!r} (expected .exr or .png)")
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise CliError(f"{out}: directory {directory} does not exist")
    passes = passes_for(out, args.passes)
    options = TraceOptions(**{k: getattr(args, k) for k in ("accel", "sphere", "triangle") if getattr(args, k)})
    workers = args.workers if args.workers > 0 else None

    camera_obj = _open(args)
    _set_resolution(args.width, args.height)
    scene = bpy.context.scene
    if args.frames:
        frames = list(range(args.frames[0], args.frames[1] + 1))
    else:
        frames = [args.frame if args.frame is not None else scene.frame_current]
    many = len(frames) > 1 or "#" in out.name

    bar = None
    start = time.perf_counter()
    written, objects = [], 0
    try:
        for frame in frames:
            with quiet_stdout():
                _frame_set(frame)
            rt_scene, camera, report, _ = export_rtcore(camera_obj, cycles_samples=False)
            if frame == frames[0]:
                _print_report(report)
            objects = len(rt_scene.objects)
            if bar is None and not args.quiet:
                from tqdm import tqdm

                total = len(tiles(camera)) * len(frames)
                bar = tqdm(total=total, unit="tile", file=sys.stderr, disable=None, leave=False, desc=PROG)
            # Blender's calls into Python may swallow a SIGINT's KeyboardInterrupt: check the flag too
            if interrupted():
                raise KeyboardInterrupt
            try:
                images = render_rtcore_passes(
                    rt_scene, camera, passes, options=options, mode=args.mode, workers=workers,
                    progress=(lambda *_: bar.update(1)) if bar is not None else None, cancel=interrupted,
                )
            except Cancelled:
                raise KeyboardInterrupt from None
            if interrupted():
                raise KeyboardInterrupt
            target = frame_path(out, frame) if many else out
            write_passes(target, images)
            written.append(target)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - start
    if not args.quiet:
        files = str(written[0]) if len(written) == 1 else f"{written[0]} ... {written[-1]}"
        print(f"{PROG}: wrote {len(written)} frame(s) {files} ({camera.width}x{camera.height}, {objects} objects, "
              f"passes {','.join(passes)}, {elapsed:.2f} s; accel {options.accel}, mode {args.mode})")
    return 0


def cmd_export(args) -> int:
    from rtcore import scenefile

    from .compare import export_rtcore, quiet_stdout

    out = Path(args.output)
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise CliError(f"{out}: directory {directory} does not exist")
    camera_obj = _open(args)
    _set_resolution(args.width, args.height)
    with quiet_stdout():
        _frame_set(args.frame)
    scene, camera, report, seconds = export_rtcore(camera_obj, cycles_samples=False)
    _print_report(report)
    path = scenefile.save(scene, out, camera=camera)
    print(f"{PROG}: wrote {path} ({len(scene.objects)} objects, {len(scene.lights)} lights, "
          f"camera {camera.width}x{camera.height}; exported in {seconds:.2f} s)")
    return 0


def cmd_compare(args) -> int:
    from .compare import compare_blend, dumps, summary_lines

    def log(message):
        sys.stderr.write(f"{PROG}: {message}\n")

    result = compare_blend(args.scene, camera_name=args.camera, accel=args.accel, threads=args.threads,
                           out_dir=args.out, log=log)
    for line in result["report"]:
        log(f"export: {line}")
    if args.json:
        print(dumps(result))
    else:
        for line in summary_lines(result):
            print(line)
    return 0


COMMANDS = {"render": cmd_render, "export": cmd_export, "compare": cmd_compare}


def main(argv: list[str] | None = None) -> int:
    """Run ``render``, ``export`` or ``compare`` of a .blend; return the exit status."""
    from .compare import CompareError, quiet_stdout

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        # bpy 5 logs its colour management set-up on stdout when imported
        with quiet_stdout():
            import bpy  # noqa: F401
    except ImportError as exc:
        sys.stderr.write(f"{PROG}: error: .blend files need the bpy module ({exc}; pip install bpy)\n")
        return EXIT_ERROR
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        sys.stderr.write(f"\n{PROG}: interrupted\n")
        return 130
    except (CliError, CompareError, ValueError, TypeError, OSError, RuntimeError) as exc:
        if debug:
            raise
        return report_error(exc, expected=True)
    except Exception as exc:
        if debug:
            raise
        return report_error(exc, expected=False)


if __name__ == "__main__":
    sys.exit(main())
