"""The command-line plumbing every ``rtcore`` command shares (the core's and the plug-ins').

One place for: the exit codes, the argument parser with one-line usage errors,
the one-line error report, the check of an output path, the progress bar, and
the signal handling that turns SIGINT into a cancel :class:`threading.Event`
(``rtcore.render``'s ``cancel``) plus a ``KeyboardInterrupt``, and SIGTERM into
:class:`Terminated`.

A plug-in command (entry point group :data:`COMMANDS_GROUP`, see
:mod:`rtcore.cli`) is a callable ``command(argv, cancel) -> int``: ``argv`` is
the argument list after ``rtcore`` (its first item is the command's name; a
``--debug`` given before it comes last),
``cancel`` the event SIGINT sets. It raises :class:`CommandError` (or a
subclass) for an expected failure; :func:`run_guarded` turns that into the
one-line error and exit status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from pathlib import Path

PROG = "rtcore"

#: Exit statuses: success, an expected error, a usage error, SIGINT, SIGTERM.
EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_SIGTERM = 143

#: Entry-point group of the subcommands that plug into ``rtcore`` (export, compare, bench).
COMMANDS_GROUP = "rtcore.commands"
#: Entry-point group of ``rtcore render`` for other inputs: the name is the file suffix (``blend``).
RENDERERS_GROUP = "rtcore.renderers"


class CommandError(Exception):
    """An expected failure with a one-line message (a missing file, a bad scene, no camera)."""


class Terminated(BaseException):
    """Raised in the main process on SIGTERM (or SIGHUP: a closed terminal), so that cleanup runs.

    Attributes
    ----------
    status : int
        The exit status: :data:`EXIT_SIGTERM`, or 129 for SIGHUP.
    """

    def __init__(self, signum: int | str = signal.SIGTERM):
        signum = signal.Signals[signum] if isinstance(signum, str) else signal.Signals(signum)  # (str: unpickled)
        super().__init__(signum.name)
        self.status = EXIT_SIGTERM if signum == signal.SIGTERM else 128 + int(signum)
        self.line = "terminated" if signum == signal.SIGTERM else f"terminated ({signal.Signals(signum).name})"


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (status :data:`EXIT_USAGE`)."""

    def error(self, message):
        sys.stderr.write(f"{PROG}: error: {' '.join(message.split())} (see '{self.prog} --help')\n")
        sys.exit(EXIT_USAGE)


# -- argument types -----------------------------------------------------------------------


def _integer_at_least(text: str, minimum: int, expected: str, maximum: int | None = None) -> int:
    """``text`` as an int in ``[minimum, maximum]``, or an argparse error saying what was ``expected``."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < minimum or (maximum is not None and value > maximum):
        shown = text if len(text) <= 40 else text[:37] + "..."
        raise argparse.ArgumentTypeError(f"expected {expected}, got {shown!r}")
    return value


def positive_int(text: str) -> int:
    return _integer_at_least(text, 1, "a positive integer")


def count(text: str) -> int:
    """An integer >= 0 (a worker count, where 0 means every core)."""
    return _integer_at_least(text, 0, "an integer >= 0")


def image_side(text: str) -> int:
    """A width or height in pixels: 1 .. :data:`rtcore.limits.MAX_IMAGE_SIDE` (Blender's limit)."""
    from .limits import MAX_IMAGE_SIDE

    return _integer_at_least(text, 1, f"1 to {MAX_IMAGE_SIDE} pixels (Blender's limit)", MAX_IMAGE_SIDE)


def frame_number(text: str) -> int:
    """A frame in Blender's range (:data:`rtcore.limits.FRAME_MIN` .. ``FRAME_MAX``)."""
    from .limits import FRAME_MAX, FRAME_MIN

    return _integer_at_least(text, FRAME_MIN, f"a frame from {FRAME_MIN} to {FRAME_MAX} (Blender's range)", FRAME_MAX)


def bounces(text: str) -> int:
    """A bounce count: 0 .. :data:`MAX_BOUNCES`."""
    return _integer_at_least(text, 0, f"0 to {MAX_BOUNCES} bounces", MAX_BOUNCES)


#: The most bounces ``--max-depth`` takes (a path rarely survives 100; Cycles' own limit is 1024).
MAX_BOUNCES = 1024


def bounce_limits(text: str) -> tuple[int, int, int, int]:
    """``"12,4,4,12"`` -> path mode's (max, diffuse, glossy, transmission) bounce limits, each >= 0."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(f"{text!r}: expected four bounce limits MAX,DIFFUSE,GLOSSY,TRANSMISSION")
    return tuple(bounces(p) for p in parts)


def pass_list(text: str) -> tuple[str, ...]:
    """``"depth,index"`` -> ``("depth", "index")``, each a pass ``rtcore.render`` knows."""
    from .passes import PASSES

    names = tuple(p.strip() for p in text.split(",") if p.strip())
    for name in names:
        if name not in PASSES:
            raise argparse.ArgumentTypeError(f"unknown pass {name!r} (expected {', '.join(PASSES)})")
    if not names:
        raise argparse.ArgumentTypeError("expected at least one pass")
    return names


# -- the options every command shares (each declared here once) ----------------------------


def add_debug(parser, *, everywhere: bool = False) -> None:
    """``--debug``: tracebacks on errors. ``everywhere``: the top-level parser's (it
    defaults to False; after a subcommand it is only set when given)."""
    default = False if everywhere else argparse.SUPPRESS
    parser.add_argument("--debug", action="store_true", default=default, help="show tracebacks on errors")


def add_output(parser, *, required: bool, help: str, metavar: str = "OUT") -> None:
    """``-o/--output``: the file a command writes."""
    parser.add_argument("-o", "--output", required=required, metavar=metavar, help=help)


def add_quiet(parser) -> None:
    """``-q/--quiet``: no progress bar, no summary."""
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")


def add_json(parser, *, help: str = "print one JSON document instead of text") -> None:
    """``--json``: the result as one JSON document on stdout."""
    parser.add_argument("--json", action="store_true", help=help)


# -- outputs and progress -----------------------------------------------------------------


def check_output(path: str | os.PathLike, suffixes: tuple[str, ...] | None = None,
                 inputs: tuple[str | os.PathLike, ...] = ()) -> Path:
    """``path`` if it can be written: its suffix one of ``suffixes`` (default the
    image formats, ``.exr`` and ``.png``; ``()`` any), its directory existing,
    never a ``.blend`` and never one of the command's ``inputs``.

    Raises
    ------
    CommandError
        Naming the path and what is wrong with it.
    """
    from .io.images import OUTPUT_FORMATS

    out = Path(path)
    suffixes = OUTPUT_FORMATS if suffixes is None else suffixes
    suffix = out.suffix.lower()
    if suffix == ".blend" or suffix.startswith(".blend") and suffix[6:].isdigit():  # .blend, .blend1 backups
        raise CommandError(f"{out}: refusing to write a .blend file (rtcore never writes or overwrites .blend files)")
    if suffixes and suffix not in suffixes:
        expected = " or ".join(suffixes)
        raise CommandError(f"{out}: unsupported output format {suffix or '(none)'!r} (expected {expected})")
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise CommandError(f"{out}: directory {directory} does not exist")
    for given in inputs:
        if same_file(out, given):
            raise CommandError(f"{out}: the output is the input {given}; refusing to overwrite it")
    return out


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one file: the same path once links are resolved,
    or (both existing) the same inode, as hard links are."""
    a, b = Path(a), Path(b)
    try:
        if a.resolve() == b.resolve():
            return True
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except (OSError, RuntimeError):  # a link loop: not a file we could write anyway
        return False


def note_unwritten_passes(out, requested, written) -> None:
    """One line on stderr when the output holds fewer passes than were asked for (a PNG holds
    one image): the others are not silently dropped."""
    left = [name for name in (requested or ()) if name not in written]
    if left:
        sys.stderr.write(f"{PROG}: note: {out} holds {', '.join(written)} only; the passes {', '.join(left)} are not "
                         "written (an .exr holds them all)\n")


class ProgressBar:
    """A tqdm bar on stderr, started once its total is known (:meth:`start`);
    off when ``quiet``, when stderr is not a terminal, or for a single step.
    :meth:`step` takes (and ignores) ``rtcore.render``'s progress arguments."""

    def __init__(self, quiet: bool = False, unit: str = "tile"):
        self.quiet, self.unit, self._bar = quiet, unit, None

    def start(self, total: int) -> None:
        if self.quiet or total <= 1 or self._bar is not None:
            return
        from tqdm import tqdm

        # No monitor thread (tqdm starts one even for a disabled bar): the render's workers fork
        # only from a process without threads (rtcore.workers.start_method), else they are spawned
        tqdm.monitor_interval = 0
        self._bar = tqdm(total=total, unit=self.unit, file=sys.stderr, disable=None, leave=False, desc=PROG)

    def step(self, *_) -> None:
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


@contextlib.contextmanager
def progress_bar(total: int | None = None, *, quiet: bool = False, unit: str = "tile"):
    """A :class:`ProgressBar` for the duration (started now if ``total`` is given)."""
    bar = ProgressBar(quiet, unit)
    if total is not None:
        bar.start(total)
    try:
        yield bar
    finally:
        bar.close()


# -- errors -------------------------------------------------------------------------------


#: Longest word an error line shows whole (a 1000-character name or path is shortened in its middle).
LONGEST_WORD = 160


def shorten(word: str, limit: int = LONGEST_WORD) -> str:
    """``word`` if it is at most ``limit`` characters, else its start and end around ``...``."""
    if len(word) <= limit:
        return word
    keep = (limit - 3) // 2
    return f"{word[:keep]}...{word[-keep:]} ({len(word)} characters)"


def error_message(exc: BaseException) -> str:
    """``exc`` as one line (an OSError as ``file: reason``), every word of it shortened to
    :data:`LONGEST_WORD` characters."""
    if isinstance(exc, OSError) and exc.strerror and exc.filename:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(shorten(word) for word in text.split())


def report_error(exc: BaseException, *, expected: bool) -> int:
    """Print the one-line error for ``exc`` on stderr and return :data:`EXIT_ERROR`.

    Unexpected exceptions (bugs) say "internal error" and point to ``--debug``."""
    if expected:
        sys.stderr.write(f"{PROG}: error: {error_message(exc)}\n")
    else:
        sys.stderr.write(f"{PROG}: error: internal error: {type(exc).__name__}: {error_message(exc)} "
                         "(run with --debug for the traceback)\n")
    return EXIT_ERROR


def expected_errors() -> tuple[type[BaseException], ...]:
    """The exception classes that are a user's error, not a bug: a one-line message each."""
    from .io.images import ImageFileError
    from .limits import LimitError
    from .scenefile import SceneFileError

    return (CommandError, SceneFileError, ImageFileError, LimitError, OSError)


def run_guarded(command, *args, debug: bool = False) -> int:
    """``command(*args)`` with every failure as one line and its exit status.

    KeyboardInterrupt -> "interrupted", :data:`EXIT_SIGINT`; :class:`Terminated`
    -> :data:`EXIT_SIGTERM`; an expected error (:func:`expected_errors`) -> its
    line, :data:`EXIT_ERROR`; anything else is an internal error (re-raised with
    ``debug``). ``SystemExit`` (usage errors) passes through.
    """
    try:
        return int(command(*args) or EXIT_OK)
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return EXIT_SIGINT
    except Terminated as exc:
        sys.stderr.write(f"{PROG}: {exc.line}\n")
        return exc.status
    except SystemExit:
        raise
    except expected_errors() as exc:
        if debug:
            raise
        return report_error(exc, expected=True)
    except Exception as exc:  # a bug: still one line, unless --debug
        if debug:
            raise
        return report_error(exc, expected=False)


# -- signals ------------------------------------------------------------------------------


def interruption(cancel: threading.Event) -> BaseException:
    """What a render stopped by ``cancel`` raises in the command: the :class:`Terminated` of the
    SIGTERM or SIGHUP that set it, else a KeyboardInterrupt (SIGINT). A signal's own raise can be
    swallowed (Python ignores exceptions in at-fork hooks and finalisers); its event is not."""
    signum = getattr(cancel, "signum", None)
    return Terminated(signum) if signum is not None else KeyboardInterrupt()


@contextlib.contextmanager
def signal_handlers(cancel: threading.Event):
    """For the duration: SIGINT sets ``cancel`` and raises KeyboardInterrupt,
    SIGTERM and SIGHUP set it too (its ``signum`` says which: :func:`interruption`) and raise
    :class:`Terminated`, in this process only. Forked render
    workers ignore SIGINT (the parent stops them cleanly), die on SIGTERM and SIGHUP
    as usual, and with their parent whatever ends it (:func:`rtcore.workers.die_with_parent`).
    Off the main thread (a test's thread) nothing is installed."""
    main_pid = os.getpid()

    def on_sigint(signum, frame):
        if os.getpid() == main_pid:
            cancel.set()
            raise KeyboardInterrupt

    def on_sigterm(signum, frame):
        if os.getpid() == main_pid:
            # (the event too: a raise inside an at-fork hook or a finaliser is swallowed, the event is not)
            cancel.signum = signum
            cancel.set()
            raise Terminated(signum)
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)

    if threading.current_thread() is not threading.main_thread():
        yield cancel
        return
    ending = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, *ending)}
    signal.signal(signal.SIGINT, on_sigint)
    for signum in ending:
        signal.signal(signum, on_sigterm)
    try:
        yield cancel
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
