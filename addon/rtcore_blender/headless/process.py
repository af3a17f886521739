"""The parent's side of the Blender child (:mod:`.child`): start it, read its messages, catch its death.

The child runs in its own process group (a Ctrl-C to the terminal reaches the
parent only, which stops the child) and is killed when the run ends early
(an error, SIGINT, SIGTERM). If it dies, by a signal (an abort, a crash) or
with a status, before it said it was done, the run fails with ONE line naming
the file, how Blender died and what it was doing; every output written before
stays whole. A child that hangs after it is done is killed: its work is complete.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
from pathlib import Path

from . import BlendError

#: Seconds the child may take to exit once it is done (it calls os._exit at once); then it is killed.
EXIT_WAIT = 10.0


class BlenderBug(Exception):
    """A bug on the Blender side (an unexpected exception in the child): one line, ``--debug`` shows its traceback."""


def how_it_died(status: int) -> str:
    """``"aborted (SIGABRT)"``, ``"crashed (SIGSEGV)"``, ``"exited with status 3"``..."""
    if status >= 0:
        return f"exited with status {status}"
    try:
        name = signal.Signals(-status).name
    except ValueError:
        name = f"signal {-status}"
    verb = {"SIGABRT": "aborted", "SIGSEGV": "crashed", "SIGBUS": "crashed", "SIGKILL": "was killed"}.get(name, "died")
    return f"{verb} ({name})"


def start_child():
    """A new Blender child (it imports bpy while it waits for its job): ``(process, reader, fd)``,
    ``reader`` the parent's end of the message pipe, ``fd`` the child's end (closed here)."""
    read, write = os.pipe()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "rtcore_blender.headless.child"], stdin=subprocess.PIPE,
                                pass_fds=(write,), process_group=0)
    except BaseException:
        os.close(read)
        raise
    finally:
        os.close(write)
    return proc, os.fdopen(read, "rb"), write


#: The child :func:`start_early` started, until a :class:`BlenderProcess` takes it.
_EARLY: list = []


def start_early() -> None:
    """Start the Blender child now, before the command line is parsed and rtcore imported (its
    bpy import, about a second, then overlaps theirs); the next :class:`BlenderProcess` takes
    it, and :func:`drop_early` stops it if none does."""
    if not _EARLY:
        _EARLY.append(start_child())


def take_early():
    """The child :func:`start_early` started, or None."""
    return _EARLY.pop() if _EARLY else None


def drop_early() -> None:
    """Stop the child :func:`start_early` started if no run took it (an error, ``--help``, a cluster)."""
    while _EARLY:
        proc, reader, _ = _EARLY.pop()
        proc.kill()
        proc.wait()
        reader.close()
        if proc.stdin is not None:
            proc.stdin.close()


class BlenderProcess:
    """One child process running ``job`` (a dict: ``command``, ``scene`` and its options).

    Use as a context manager; iterate :meth:`messages` for the child's answers,
    then call :meth:`finish`.
    """

    def __init__(self, job: dict, debug: bool = False):
        self.job = dict(job)
        self.path = Path(job["scene"])
        self.debug = debug
        self.stage = "starting Blender"
        self.proc = None
        self.reader = None

    def __enter__(self) -> "BlenderProcess":
        self.proc, self.reader, write = take_early() or start_child()
        job = {**self.job, "fd": write, "parent": os.getpid()}
        try:
            pickle.dump(job, self.proc.stdin)
            self.proc.stdin.close()
        except BrokenPipeError:  # it died at once: messages() says how
            pass
        return self

    def __exit__(self, *exc) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if self.reader is not None:
            self.reader.close()

    def _died(self) -> BlendError:
        status = self.proc.wait()
        return BlendError(f"{self.path}: Blender {how_it_died(status)} while {self.stage}")

    def messages(self):
        """Yield the child's messages (``("scene", ...)``, ``("result", ...)``...) until it is done.

        Raises
        ------
        BlendError
            The child reported an expected error, or died before it was done.
        BlenderBug
            The child hit a bug.
        """
        while True:
            try:
                message = pickle.load(self.reader)
            except (EOFError, pickle.UnpicklingError):  # the pipe closed or broke mid-message: it died
                raise self._died() from None
            kind = message[0]
            if kind == "stage":
                self.stage = message[1]
            elif kind == "error":
                raise BlendError(message[1])
            elif kind == "bug":
                if self.debug:
                    sys.stderr.write(message[2])
                raise BlenderBug(f"{self.path}: {message[1]}")
            elif kind == "done":
                return
            else:
                yield message

    def finish(self) -> None:
        """Wait for the child's exit; a death on its way out is still an error (the outputs are kept)."""
        try:
            message = pickle.load(self.reader)
            if message[0] == "stage":
                self.stage = message[1]
        except (EOFError, pickle.UnpicklingError):
            pass
        try:
            status = self.proc.wait(timeout=EXIT_WAIT)
        except subprocess.TimeoutExpired:  # hung on its way out: its work is done
            self.proc.kill()
            self.proc.wait()
            return
        if status < 0:
            raise BlendError(f"{self.path}: Blender {how_it_died(status)} while {self.stage}")
