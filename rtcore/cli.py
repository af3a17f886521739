"""The ``rtcore`` command line.

Subcommands::

    rtcore render SCENE.json -o OUT.exr|OUT.png [--width W] [--height H]
                  [--accel A] [--sphere S] [--triangle T] [--passes P,P,...]
                  [--workers N] [--tile-size N] [--quiet]
    rtcore validate SCENE.json             check a scene file, print a summary
    rtcore render SCENE.blend ...          delegated to the add-on (see below)
    rtcore export ... / rtcore compare ... delegated to the add-on
    rtcore bench ...                       delegated to the repository's bench/run.py

Global option ``--debug`` (before or after the subcommand) shows tracebacks.

Every expected failure prints ONE line ``rtcore: error: ...`` to stderr and
exits with status 1 (usage errors: 2). SIGINT stops a render within about a
tile's time, prints ``rtcore: interrupted`` and exits with 130 (SIGTERM: 143);
outputs are written atomically, so an interrupted render leaves no partial file.

Delegation
----------
``rtcore/`` never imports ``bpy``. Commands that need Blender live in the
repository's ``addon`` package: :data:`EXTERNAL_COMMANDS` maps each such
command (and ``render`` of a ``.blend`` input, :data:`BLEND_HANDLER`) to a
module that is imported only when the command is used. The module must define
``main(argv: list[str]) -> int``; it receives the whole argument list after
``rtcore`` (for example ``["render", "scene.blend", "-o", "out.exr"]``). The
repository root is put on ``sys.path`` for that import if ``addon/`` lies
beside ``rtcore/``. ``rtcore bench ARGS`` calls ``main(ARGS)`` of
``bench/run.py`` beside ``rtcore/``, loaded from its path.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import signal
import sys
import time
from pathlib import Path

#: Command -> module (imported lazily) whose ``main(argv)`` runs it.
EXTERNAL_COMMANDS = {"export": "addon.cli", "compare": "addon.cli"}

#: Module whose ``main(argv)`` renders ``.blend`` inputs of ``rtcore render``.
BLEND_HANDLER = "addon.cli"

#: Passes an EXR gets when neither the command line nor the scene file names them.

EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_SIGTERM = 143

PROG = "rtcore"


class Terminated(BaseException):
    """Raised in the main process on SIGTERM, so that cleanup runs."""


class CommandError(Exception):
    """An expected failure with a one-line message."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors."""

    def error(self, message):
        sys.stderr.write(f"{PROG}: error: {' '.join(message.split())} (see '{self.prog} --help')\n")
        sys.exit(EXIT_USAGE)


def repository_root() -> Path:
    """The directory holding the ``rtcore`` package (the repository in a checkout)."""
    import rtcore

    return Path(rtcore.__file__).resolve().parents[1]


# -- argument parsing ---------------------------------------------------------------------


def _integer_at_least(text: str, minimum: int, expected: str) -> int:
    """``text`` as an int ``>= minimum``, or an argparse error saying what was ``expected``."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < minimum:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    return _integer_at_least(text, 1, "a positive integer")


def _count(text: str) -> int:
    return _integer_at_least(text, 0, "an integer >= 0")


def pass_list(text: str) -> tuple[str, ...]:
    from .render import PASSES

    names = tuple(p.strip() for p in text.split(",") if p.strip())
    for name in names:
        if name not in PASSES:
            raise argparse.ArgumentTypeError(f"unknown pass {name!r} (expected {', '.join(PASSES)})")
    if not names:
        raise argparse.ArgumentTypeError("expected at least one pass")
    return names


def build_parser() -> argparse.ArgumentParser:
    from .io.images import EXR_PASSES
    from .rays import ACCELERATORS, SPHERE_METHODS, TRIANGLE_TESTS

    parser = Parser(prog=PROG, description="rtcore: the lecture's ray tracer in NumPy.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    # Options that may also follow the subcommand
    debug = Parser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks on errors")

    render = sub.add_parser("render", parents=[debug], help="render a scene file to an EXR or PNG",
                            description="Render SCENE.json (or SCENE.blend, through the add-on) to OUT.exr "
                                        "(multilayer, Blender's pass names) or OUT.png (Combined, sRGB).")
    render.add_argument("scene", metavar="SCENE", help="scene file (.json; .blend needs the add-on and bpy)")
    render.add_argument("-o", "--output", required=True, metavar="OUT", help="output image, .exr or .png")
    render.add_argument("--width", type=positive_int, help="image width in pixels (height follows if not given)")
    render.add_argument("--height", type=positive_int, help="image height in pixels (width follows if not given)")
    render.add_argument("--accel", choices=ACCELERATORS, help="acceleration structure (default bvh)")
    render.add_argument("--sphere", choices=SPHERE_METHODS, help="sphere test, §7 or §8 (default algebraic)")
    render.add_argument("--triangle", choices=TRIANGLE_TESTS, help="triangle test (default lecture)")
    render.add_argument("--passes", type=pass_list, metavar="P,P,...",
                        help=f"passes to render (EXR default: {','.join(EXR_PASSES)}; PNG: combined, "
                             "or a heatmap of visits or tests)")
    render.add_argument("--workers", type=_count, metavar="N", help="processes (0: every core; default 1)")
    render.add_argument("--tile-size", type=positive_int, metavar="N", help="tile edge in pixels")
    render.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")

    validate = sub.add_parser("validate", parents=[debug], help="check a scene file",
                              description="Check SCENE.json and its arrays; print a one-line summary.")
    validate.add_argument("scene", metavar="SCENE")

    # Listed for --help; their arguments are parsed by the delegate
    for name, module in EXTERNAL_COMMANDS.items():
        sub.add_parser(name, help=f"(Blender add-on, {module}) see 'rtcore {name} --help'", add_help=False)
    sub.add_parser("bench", help="(bench/run.py) benchmarks; see 'rtcore bench --help'", add_help=False)
    return parser


# -- delegation -----------------------------------------------------------------------------


def _import_delegate(module: str, what: str):
    root = repository_root()
    if (root / module.split(".")[0]).is_dir() and str(root) not in sys.path:
        sys.path.append(str(root))
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        hint = " (pip install bpy)" if getattr(exc, "name", "") == "bpy" else ""
        raise CommandError(f"{what} needs the module {module}, which cannot be imported: {exc}{hint}") from None


def run_external(module: str, argv: list[str], what: str) -> int:
    """Run ``module.main(argv)`` (the Blender-side commands)."""
    target = _import_delegate(module, what)
    if not callable(getattr(target, "main", None)):
        raise CommandError(f"{what}: module {module} has no main(argv)")
    return int(target.main(list(argv)) or 0)


def run_bench(argv: list[str]) -> int:
    """Run ``main(argv)`` of the repository's ``bench/run.py``."""
    path = repository_root() / "bench" / "run.py"
    if not path.is_file():
        raise CommandError(f"'rtcore bench' needs bench/run.py of the rtcore repository (not found at {path})")
    spec = importlib.util.spec_from_file_location("rtcore_bench_run", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not callable(getattr(module, "main", None)):
        raise CommandError(f"{path}: has no main(argv)")
    return int(module.main(list(argv)) or 0)


def _blend_input(argv: list[str]) -> bool:
    """Whether a ``render`` command line names a ``.blend`` input (not its output)."""
    previous = ""
    for token in argv[1:]:
        if not token.startswith("-") and token.lower().endswith(".blend") and previous not in ("-o", "--output"):
            return True
        previous = token
    return False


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
    from . import scenefile
    from .io.images import OUTPUT_FORMATS, passes_for, write_passes
    from .rays import TraceOptions
    from .render import render, tiles
    from .tolerances import TILE_SIZE

    # Check the output before spending time on the render
    out = Path(args.output)
    suffix = out.suffix.lower()
    if suffix not in OUTPUT_FORMATS:
        raise CommandError(f"{out}: unsupported output format {suffix or '(none)'!r} (expected .exr or .png)")
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise CommandError(f"{out}: directory {directory} does not exist")

    scene, camera, file_options = scenefile.load(args.scene, width=args.width, height=args.height)
    if camera is None:
        raise CommandError(f"{args.scene}: camera: the scene file has no camera to render from")
    given = {k: getattr(args, k) for k in ("accel", "sphere", "triangle", "passes", "workers", "tile_size")}
    opts = {**file_options, **{k: v for k, v in given.items() if v is not None}}
    passes = passes_for(out, opts.get("passes"))
    options = TraceOptions(**{k: opts[k] for k in ("sphere", "triangle", "accel", "threshold", "spawn") if k in opts})
    workers = opts.get("workers", 1) or None
    tile_size = opts.get("tile_size", TILE_SIZE)
    total = len(tiles(camera, tile_size))

    start = time.perf_counter()
    bar = None
    if not args.quiet and total > 1:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="tile", file=sys.stderr, disable=None, leave=False, desc=PROG)
    try:
        images = render(scene, camera, passes, options=options, workers=workers, tile_size=tile_size,
                        progress=(lambda *_: bar.update(1)) if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - start
    write_passes(out, images)
    if not args.quiet:
        print(f"{PROG}: wrote {out} ({camera.width}x{camera.height}, {len(scene.objects)} objects, passes "
              f"{','.join(passes)}, {total} tiles in {elapsed:.2f} s; accel {options.accel}, sphere "
              f"{options.sphere}, triangle {options.triangle}, {workers or os.cpu_count()} worker(s))")
    return 0


COMMANDS = {"render": cmd_render, "validate": cmd_validate}


# -- signals --------------------------------------------------------------------------------


#: Set by SIGINT: code that may swallow the KeyboardInterrupt (Blender's own
#: calls into Python do) checks it through :func:`interrupted`.
_SIGINT_SEEN = []


def interrupted() -> bool:
    """Whether SIGINT arrived since the command line started (a render's ``cancel``)."""
    return bool(_SIGINT_SEEN)


def _install_signal_handlers() -> dict:
    """SIGINT -> KeyboardInterrupt and SIGTERM -> :class:`Terminated` in this
    process only: forked render workers ignore SIGINT (the parent stops them
    cleanly) and die on SIGTERM as usual. Returns the previous handlers."""
    main_pid = os.getpid()
    _SIGINT_SEEN.clear()

    def on_sigint(signum, frame):
        if os.getpid() == main_pid:
            _SIGINT_SEEN.append(signum)
            raise KeyboardInterrupt

    def on_sigterm(signum, frame):
        if os.getpid() == main_pid:
            raise Terminated
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)

    previous = {signal.SIGINT: signal.getsignal(signal.SIGINT), signal.SIGTERM: signal.getsignal(signal.SIGTERM)}
    signal.signal(signal.SIGINT, on_sigint)
    signal.signal(signal.SIGTERM, on_sigterm)
    return previous


# -- main -----------------------------------------------------------------------------------


def error_message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror and exc.filename:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def report_error(exc: BaseException, *, expected: bool) -> int:
    """Print the one-line error for ``exc`` on stderr and return :data:`EXIT_ERROR`.

    Unexpected exceptions (bugs) say "internal error" and point to ``--debug``."""
    if expected:
        sys.stderr.write(f"{PROG}: error: {error_message(exc)}\n")
    else:
        sys.stderr.write(f"{PROG}: error: internal error: {type(exc).__name__}: {error_message(exc)} "
                         "(run with --debug for the traceback)\n")
    return EXIT_ERROR


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        previous = _install_signal_handlers()
    except ValueError:  # not the main thread (e.g. called from a test's thread)
        previous = {}
    try:
        return _main(argv, debug)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _main(argv: list[str], debug: bool) -> int:
    try:
        # Delegated commands take their own arguments
        rest = [a for a in argv if a != "--debug"] if argv[:1] == ["--debug"] else argv
        command = rest[0] if rest else None
        if command in EXTERNAL_COMMANDS:
            return run_external(EXTERNAL_COMMANDS[command], rest, f"'rtcore {command}'")
        if command == "bench":
            return run_bench(rest[1:])
        if command == "render" and _blend_input(rest):
            return run_external(BLEND_HANDLER, rest, "rendering .blend files")
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return EXIT_SIGINT
    except Terminated:
        sys.stderr.write(f"{PROG}: terminated\n")
        return EXIT_SIGTERM
    except SystemExit:
        raise
    except (CommandError, ValueError, TypeError, OSError) as exc:
        if debug:
            raise
        return report_error(exc, expected=True)
    except Exception as exc:  # an rtcore bug: still one line, unless --debug
        if debug:
            raise
        return report_error(exc, expected=False)


if __name__ == "__main__":
    sys.exit(main())
