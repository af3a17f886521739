"""A prepared scene handed to spawned workers once, through one shared-memory block.

:func:`publish` pickles an object (a prepared scene with its structures, the
camera, the options ...) once with pickle protocol 5: every NumPy buffer of at
least :data:`MIN_SHARED_BYTES` is taken out of band and copied into one
:class:`multiprocessing.shared_memory.SharedMemory` block, after the small
pickle stream itself. A worker calls :func:`load` with the block's
:class:`Handle`: its arrays are read-only views of the block (zero-copy, one
copy of the structures in memory however many workers map it), and only the
small stream is unpickled. The publisher unlinks the block when the pool ends
(:func:`unlink`).
"""

from __future__ import annotations

import os
import pickle
import secrets
import sys
from dataclasses import dataclass
from multiprocessing import shared_memory

#: Buffers smaller than this stay in the pickle stream (not worth a shared slot).
MIN_SHARED_BYTES = 4096
#: Alignment of each buffer in the block (bytes), so arrays keep their natural alignment.
ALIGN = 64
#: Name prefix of rtcore's blocks (``/dev/shm/rtcore_<pid>_<token>`` on Linux).
PREFIX = "rtcore_"

#: Blocks this process mapped with :func:`load`: open for its life, as its arrays point into them.
_MAPPED: list = []


@dataclass(frozen=True)
class Handle:
    """What a worker needs to map a published object: small, pickled to each worker."""

    #: The shared-memory block's name.
    name: str
    #: Length of the pickle stream at the start of the block (bytes).
    stream: int
    #: ``(offset, nbytes)`` of each out-of-band buffer, in pickling order.
    buffers: tuple[tuple[int, int], ...]


def publish(obj) -> tuple[shared_memory.SharedMemory, Handle]:
    """Pickle ``obj`` once into a new shared-memory block.

    Returns
    -------
    block : SharedMemory
        The block (the caller unlinks it with :func:`unlink` when its workers are done).
    handle : Handle
        For :func:`load` in the workers.
    """
    large = []

    def out_of_band(buffer: pickle.PickleBuffer) -> bool:
        if buffer.raw().nbytes < MIN_SHARED_BYTES:
            return True  # in band: pickled with the stream
        large.append(buffer)
        return False

    stream = pickle.dumps(obj, protocol=5, buffer_callback=out_of_band)
    # The layout: the stream, then each buffer at an aligned offset
    offsets, end = [], len(stream)
    for buffer in large:
        start = -(-end // ALIGN) * ALIGN
        offsets.append((start, buffer.raw().nbytes))
        end = start + buffer.raw().nbytes
    block = shared_memory.SharedMemory(name=f"{PREFIX}{os.getpid()}_{secrets.token_hex(6)}", create=True,
                                       size=max(end, 1))
    try:
        block.buf[: len(stream)] = stream
        for buffer, (start, size) in zip(large, offsets):
            block.buf[start : start + size] = buffer.raw()
    except BaseException:
        unlink(block)
        raise
    return block, Handle(block.name, len(stream), tuple(offsets))


def load(handle: Handle):
    """The object :func:`publish` stored, its large arrays read-only views of the block.

    The block stays mapped for the life of the process (the arrays point into it).
    """
    block = _attach(handle.name)
    _MAPPED.append(block)
    view = block.buf.toreadonly()
    buffers = [view[start : start + size] for start, size in handle.buffers]
    return pickle.loads(view[: handle.stream], buffers=buffers)


def unlink(block: shared_memory.SharedMemory) -> None:
    """Close and remove ``block`` (its name disappears; mappings still open stay valid)."""
    block.close()
    try:
        block.unlink()
    except FileNotFoundError:  # already gone: nothing left to remove
        pass


def _attach(name: str) -> shared_memory.SharedMemory:
    """Map an existing block without taking charge of it (the publisher unlinks it)."""
    if sys.version_info >= (3, 13):
        return shared_memory.SharedMemory(name=name, track=False)
    # Before 3.13 attaching registers the name again with the resource tracker; a spawned worker
    # shares its parent's tracker, where the name is already registered: no second owner
    return shared_memory.SharedMemory(name=name)
