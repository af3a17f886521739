"""The first instructions of the ``rtcore`` command: its signals, before anything is imported.

The command's process (its console script, or ``python -m rtcore``) handles
SIGINT, SIGTERM and SIGHUP from ``rtcore``'s first instruction (the package's
``__init__`` calls :func:`install`): until :func:`rtcore.cli.main` installs the
handlers that cancel a render cleanly (:func:`rtcore.commandline.signal_handlers`),
and again after them, a signal ends the process at once with its one line and
exit status (nothing is being written then). Stdlib only, and only these three
modules, so that the window before it is Python's own start-up. Another
program importing rtcore (a test, Blender) is left alone.
"""

import os
import signal
import sys

#: Exit status and line of a signal that arrives before (or after) a command runs.
EARLY_SIGNALS = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}
if hasattr(signal, "SIGHUP"):
    EARLY_SIGNALS[signal.SIGHUP] = (129, "terminated (SIGHUP)")


def leave(signum, frame) -> None:
    """The early handler: flush what was printed, write the signal's line, exit with its status."""
    status, word = EARLY_SIGNALS[signum]
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 (a stream closed or busy mid-write: nothing more to save)
            pass
    os.write(2, f"rtcore: {word}\n".encode())
    os._exit(status)


def launched_as_command() -> bool:
    """Whether this process is the ``rtcore`` command (its console script or ``python -m rtcore``)."""
    main = sys.modules.get("__main__")
    if getattr(main, "__name__", None) != "__main__":  # a worker process that multiprocessing started
        return False                                    # (its __main__ is the parent's, as __mp_main__)
    if getattr(getattr(main, "__spec__", None), "name", None) == "rtcore.__main__":
        return True
    given = getattr(sys, "orig_argv", [])
    if sys.argv[:1] == ["-m"] and "-m" in given and given[given.index("-m") + 1:][:1] == ["rtcore"]:
        return True  # python -m rtcore, while runpy imports the package
    return os.path.basename(getattr(main, "__file__", None) or "") in ("rtcore", "rtcore-script.py")


def install() -> None:
    """The early handlers, in the command's process only (and on its main thread)."""
    if not launched_as_command():
        return
    try:
        for signum in EARLY_SIGNALS:
            signal.signal(signum, leave)
    except ValueError:  # not the main thread
        pass
