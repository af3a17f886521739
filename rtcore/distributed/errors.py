"""The one-line errors of a distributed render."""

from __future__ import annotations

from ..commandline import CommandError


class DistributedError(CommandError):
    """A distributed render that cannot run or did not finish: no scheduler, no
    worker, frames that failed (one line naming them)."""


class WorkerMismatch(DistributedError):
    """A worker whose rtcore (or, for a .blend, Blender) differs from the client's."""
