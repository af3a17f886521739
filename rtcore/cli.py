"""The ``rtcore`` command line.

Subcommands::

    rtcore render SCENE.json -o OUT.exr|OUT.png [--width W] [--height H]
                  [--accel A] [--sphere S] [--triangle T] [--passes P,P,...]
                  [--workers N] [--tile-size N] [--quiet]
    rtcore validate SCENE.json             check a scene file, print a summary
    rtcore render SCENE.blend ...          a plug-in renderer (the Blender add-on's headless package)
    rtcore export ... / compare ... / bench ...   plug-in commands

Global option ``--debug`` (before or after the subcommand) shows tracebacks.

Every expected failure prints ONE line ``rtcore: error: ...`` to stderr and
exits with status 1 (usage errors: 2). SIGINT stops a render within about a
tile's time, prints ``rtcore: interrupted`` and exits with 130 (SIGTERM: 143);
outputs are written atomically, so an interrupted render leaves no partial file.
The plumbing (exit codes, parser, errors, signals) is :mod:`rtcore.commandline`.

Plug-ins
--------
Other packages add commands through entry points (``importlib.metadata``):
group ``rtcore.commands`` (name: the subcommand) and group ``rtcore.renderers``
(name: an input file suffix that ``rtcore render`` hands over, such as
``blend``). Each names a callable ``command(argv, cancel) -> int`` receiving
the whole argument list after ``rtcore`` (the command's name first, a
``--debug`` given before it moved to the end) and the cancel event SIGINT sets
(:mod:`rtcore.commandline`). This package's ``pyproject.toml`` registers the
Blender add-on's ``export``, ``compare`` and ``.blend`` renderer and the
benchmark's ``bench``; the core itself knows none of them.
"""

from __future__ import annotations

import os
import sys

# The command's signals are handled from rtcore's first instruction (rtcore/__init__.py, rtcore.entry)
from .entry import launched_as_command  # noqa: F401 (the shim's own question, below)

import argparse
import threading
import time

from .commandline import (
    COMMANDS_GROUP,
    PROG,
    RENDERERS_GROUP,
    EXIT_SIGINT,
    CommandError,
    Parser,
    add_debug,
    add_output,
    add_quiet,
    check_output,
    interruption,
    note_unwritten_passes,
    progress_bar,
    run_guarded,
    signal_handlers,
)


# -- plug-ins -------------------------------------------------------------------------------


def plugins(group: str) -> dict:
    """Entry points of ``group``, by name (not loaded)."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=group)}


def load_plugin(entry, what: str):
    """The callable an entry point names; a module that fails to import is one line."""
    try:
        return entry.load()
    except ImportError as exc:
        missing = getattr(exc, "name", None)
        if missing:
            raise CommandError(f"{what} needs {missing}: pip install {missing.split('.')[0]}") from None
        raise CommandError(f"{what}: cannot import {entry.value}: {exc}") from None


def _plugin_input(argv: list[str], suffixes) -> str | None:
    """The suffix in ``suffixes`` (no dot, lower case) of the input a ``render``
    command line names (not its output), or None."""
    previous = ""
    for token in argv[1:]:
        suffix = token.rsplit(".", 1)[-1].lower() if "." in token else None
        if not token.startswith("-") and previous not in ("-o", "--output") and suffix in suffixes:
            return suffix
        previous = token
    return None


# -- argument parsing ---------------------------------------------------------------------

#: The render options ``rtcore render SCENE.json`` takes (declared in :mod:`rtcore.options`).
RENDER_OPTIONS = ("width", "height", "accel", "camera_rays", "shadow_rays", "sphere", "triangle", "passes", "workers",
                  "tile_size", "mode", "samples", "max_depth", "bounces", "photons")


def build_parser() -> argparse.ArgumentParser:
    from . import options

    parser = Parser(prog=PROG, description="rtcore: the lecture's ray tracer in NumPy.")
    add_debug(parser, everywhere=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    # Options that may also follow the subcommand
    debug = Parser(add_help=False)
    add_debug(debug)

    suffixes = ", ".join(f".{name}" for name in plugins(RENDERERS_GROUP))
    render = sub.add_parser("render", parents=[debug], help="render a scene file to an EXR or PNG",
                            description="Render SCENE.json (or a plug-in's input: "
                                        f"{suffixes or 'none installed'}) to OUT.exr (multilayer, Blender's "
                                        "pass names) or OUT.png (Combined, sRGB).")
    render.add_argument("scene", metavar="SCENE", help=f"scene file (.json; {suffixes or 'no plug-in inputs'})")
    add_output(render, required=True, help="output image, .exr or .png")
    options.add_options(render, *RENDER_OPTIONS)
    add_quiet(render)
    from .distributed.cli import add_options as add_distributed_options

    add_distributed_options(render)

    validate = sub.add_parser("validate", parents=[debug], help="check a scene file",
                              description="Check SCENE.json and its arrays; print a one-line summary.")
    validate.add_argument("scene", metavar="SCENE")

    # Listed for --help; their arguments are parsed by the plug-in
    for name, entry in sorted(plugins(COMMANDS_GROUP).items()):
        sub.add_parser(name, help=f"(plug-in {entry.value}) see 'rtcore {name} --help'", add_help=False)
    return parser


# -- commands -------------------------------------------------------------------------------


def cmd_validate(args) -> int:
    from . import scenefile

    scene, camera, options = scenefile.load(args.scene)
    shapes = {}
    for obj in scene.objects:
        shapes[obj.shape.kind] = shapes.get(obj.shape.kind, 0) + 1
    kinds = ", ".join(f"{n} {k}" for k, n in sorted(shapes.items())) or "no objects"
    cam = f"camera {camera.width}x{camera.height}" if camera is not None else "no camera"
    print(f"{args.scene}: valid: {len(scene.objects)} objects ({kinds}), {len(scene.lights)} lights, {cam}")
    return 0


def cmd_render(args) -> int:
    from .accel import BUILT
    from .distributed import SceneFiles, cli as distributed
    from .itembuffer import choose

    if distributed.wanted(args):  # frames, a cluster, tiles across it, or a resume
        return distributed.run(args, SceneFiles(args.scene, args.width, args.height), args.cancel)
    from . import options, scenefile
    from .io.images import passes_for, write_passes
    from .limits import check_render_memory
    from .render import Cancelled, render, tiles
    from .workers import every_core

    # Check the output before spending time on the render
    out = check_output(args.output, inputs=(args.scene,))
    if args.mode == "forward":  # where the photons went: OUT.photons.json
        check_output(f"{out}.photons.json", suffixes=(), inputs=(args.scene,))
    scene, camera, file_options = scenefile.load(args.scene, width=args.width, height=args.height)
    if camera is None:
        raise CommandError(f"{args.scene}: camera: the scene file has no camera to render from")
    settings = options.merge(args, file_options)
    passes = passes_for(out, settings["passes"])
    note_unwritten_passes(out, settings["passes"], passes)
    trace = options.trace_options(settings)
    workers = options.workers(settings)
    check_render_memory(camera.width, camera.height, passes, tile_size=settings["tile_size"],
                        workers=workers or every_core(), suffix=out.suffix)  # before anything is allocated
    total = len(tiles(camera, settings["tile_size"]))

    start = time.perf_counter()
    photons = {}  # forward mode: where the photons went
    camera_rays, built = choose(scene, camera, passes, settings["camera_rays"]), sum(BUILT.values())
    with progress_bar(total, quiet=args.quiet) as bar:
        try:
            images = render(scene, camera, passes, options=trace, workers=workers, tile_size=settings["tile_size"],
                            progress=bar.step, cancel=args.cancel, mode=settings["mode"],
                            samples=settings["samples"], max_depth=settings["max_depth"],
                            photons=settings["photons"], report=photons, camera_rays=camera_rays,
                            bounces=settings["bounces"])
        except Cancelled:  # SIGINT arrived where its KeyboardInterrupt was swallowed
            raise interruption(args.cancel) from None
    elapsed = time.perf_counter() - start
    write_passes(out, images)
    if settings["mode"] == "forward":
        from .forward import ForwardReport, write_report

        write_report(out, photons)
        if not args.quiet:
            print(f"{PROG}: {ForwardReport(**photons).summary()}")
    if not args.quiet:
        from .workers import every_core

        print(f"{PROG}: wrote {out} ({camera.width}x{camera.height}, {len(scene.objects)} objects, passes "
              f"{','.join(passes)}, {total} tiles in {elapsed:.2f} s; camera rays {camera_rays}, "
              f"{sum(BUILT.values()) - built} structures built, accel {trace.accel}, sphere "
              f"{trace.sphere}, triangle {trace.triangle}, {workers or every_core()} worker(s))")
    return 0


COMMANDS = {"render": cmd_render, "validate": cmd_validate}


# -- main -----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    with signal_handlers(threading.Event()) as cancel:
        status = run_guarded(_dispatch, argv, cancel, debug=debug)
    if status == EXIT_SIGINT and launched_as_command():
        _exit_interrupted()
    return status


def _exit_interrupted() -> None:
    """End the command with status 130 now (exit-time functions run, output flushed). A
    KeyboardInterrupt that passed through C code running Python (a pybind11 module's import:
    OpenImageIO's) leaves CPython's flag set that ends the process by SIGINT at its normal exit,
    whatever the status (seen 1 time in 20 at ~0.9 s)."""
    import atexit

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 (a closed stream: nothing to save)
            pass
    os._exit(EXIT_SIGINT)


def _dispatch(argv: list[str], cancel: threading.Event) -> int:
    """Hand the command line to a plug-in, or parse and run a core command."""
    # Plug-in commands take their own arguments: the command first, a global --debug moved to the end
    rest = argv[1:] + ["--debug"] if argv[:1] == ["--debug"] else argv
    command = rest[0] if rest else None
    commands = plugins(COMMANDS_GROUP)
    if command in commands and command not in COMMANDS:
        return int(load_plugin(commands[command], f"'rtcore {command}'")(rest, cancel) or 0)
    if command == "render":
        renderers = plugins(RENDERERS_GROUP)
        suffix = _plugin_input(rest, renderers)
        if suffix is not None:
            return int(load_plugin(renderers[suffix], f"rendering .{suffix} files")(rest, cancel) or 0)
    args = build_parser().parse_args(argv)
    args.cancel = cancel
    return COMMANDS[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
