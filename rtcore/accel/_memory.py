"""glibc allocator settings for the traversal's temporaries (see ../shared/PERF.md).

Every traversal step allocates arrays of a few hundred kB to a few MB. glibc
serves allocations above ``M_MMAP_THRESHOLD`` (128 kB by default, adapting up
to 32 MB) with fresh ``mmap`` calls, so each such temporary page-faults all of
its pages again, and frees above ``M_TRIM_THRESHOLD`` give memory back to the
system only to ask for it again a moment later. Raising the three thresholds
keeps the temporaries in the heap, where they are reused (a brute-force kernel
went from 17.8 s to 7.5 s). The heap grows by at most the largest working set
of a step (tens of MB), not by the image.

:func:`tune_malloc` sets them once through ``mallopt`` (ctypes), only on glibc;
elsewhere it does nothing. ``RTCORE_NO_MALLOPT=1`` in the environment turns it off.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

#: mallopt parameters (glibc's malloc.h) and the values rtcore sets.
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
MMAP_THRESHOLD = 32 * 1024 * 1024  # the largest glibc accepts on 64-bit
TRIM_THRESHOLD = 256 * 1024 * 1024
TOP_PAD = 64 * 1024 * 1024

_done = False


def tune_malloc() -> bool:
    """Raise glibc's mmap/trim thresholds once; returns whether they were set."""
    global _done
    if _done:
        return True
    _done = True
    if os.environ.get("RTCORE_NO_MALLOPT") == "1":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
    ok &= mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    ok &= mallopt(M_TOP_PAD, TOP_PAD)
    return bool(ok)
