"""``rtcore explain SCENE --pixel X Y``: why one pixel is the colour it is.

A command of ``rtcore`` (entry point ``explain`` of ``rtcore.commands``)::

    rtcore explain SCENE.json --pixel X Y [--json] [--plot OUT.png]
                   [--accel A] [--sphere S] [--triangle T] [--mode cast|trace]
                   [--max-depth N] [--tile-size N] [--width W] [--height H]

Scene files are read by :func:`rtcore.scenefile.load`; other inputs (``.blend``)
by the loader a plug-in registers for their suffix in the entry-point group
:data:`LOADERS_GROUP` (a callable ``load(path, width=, height=) -> (scene,
camera, options)``, as :func:`rtcore.scenefile.load`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..commandline import PROG, CommandError, Parser, add_debug, add_json, check_output, count

#: Entry-point group of scene loaders for other inputs, by file suffix (no dot).
LOADERS_GROUP = "rtcore.scene_loaders"
#: The render options ``rtcore explain`` takes (declared in :mod:`rtcore.options`).
EXPLAIN_OPTIONS = ("accel", "sphere", "triangle", "mode", "max_depth", "tile_size", "width", "height")


def build_parser() -> argparse.ArgumentParser:
    from .. import options

    parser = Parser(prog=f"{PROG} explain", description="Explain one pixel: the camera (§3), its ray, every "
                    "object's test with the lecture's numbers, the hit, and in trace mode the tree of rays.")
    parser.add_argument("scene", metavar="SCENE", help="scene file (.json), or an input a plug-in loads (.blend)")
    parser.add_argument("--pixel", nargs=2, type=count, required=True, metavar=("X", "Y"),
                        help="column and row (row 0 at the top)")
    add_json(parser)
    parser.add_argument("--plot", metavar="OUT.png", help="draw the scene from above with the ray and its hits")
    options.add_options(parser, *EXPLAIN_OPTIONS, modes=("cast", "trace"))
    add_debug(parser)
    return parser


def load_scene(path: str, width: int | None = None, height: int | None = None):
    """``(scene, camera, options)`` of a scene file, or of an input a plug-in loads."""
    from importlib.metadata import entry_points

    from .. import scenefile

    suffix = Path(path).suffix.lower().lstrip(".")
    loaders = {ep.name: ep for ep in entry_points(group=LOADERS_GROUP)}
    if suffix in loaders:
        try:
            load = loaders[suffix].load()
        except ImportError as exc:
            raise CommandError(f"{path}: reading .{suffix} files needs {getattr(exc, 'name', exc)}") from None
        return load(path, width=width, height=height)
    return scenefile.load(path, width=width, height=height)


def main(argv: list[str], cancel=None) -> int:
    """Run ``rtcore explain`` (``argv[0]`` is ``"explain"``); return the exit status."""
    from .. import options
    from . import explain
    from .text import to_json, to_text

    args = build_parser().parse_args(argv[1:])
    plot = check_output(args.plot, suffixes=(".png",), inputs=(args.scene,)) if args.plot else None
    scene, camera, file_options = load_scene(args.scene, args.width, args.height)
    if camera is None:
        raise CommandError(f"{args.scene}: camera: the scene has no camera to explain a pixel of")
    settings = options.merge(args, file_options)
    x, y = args.pixel
    if not (x < camera.width and y < camera.height):
        raise CommandError(f"--pixel {x} {y}: outside the {camera.width}x{camera.height} image")
    result = explain(scene, camera, x, y, options=options.trace_options(settings), mode=settings["mode"],
                     max_depth=settings["max_depth"], tile_size=settings["tile_size"])
    sys.stdout.write((to_json(result) if args.json else to_text(result)) + "\n")
    if plot is not None:
        from .plot import plot_explanation

        try:
            plot_explanation(scene, result, plot)
        except ImportError as exc:
            raise CommandError(f"--plot {plot}: needs {getattr(exc, 'name', None) or 'matplotlib'}: "
                               "pip install matplotlib") from None
        if not args.json:
            sys.stdout.write(f"{PROG}: wrote {plot}\n")
    return 0
