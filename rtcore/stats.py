"""Traversal statistics: node visits and intersection tests per pixel.

A student sees what each structure of §15 saves through the ``visits`` and
``tests`` passes (see :mod:`rtcore.render`). Counting is off unless a render
asks for those passes: inside :func:`collect`, every structure that answers a
query for rays carrying pixel ``ids`` (:attr:`rtcore.rays.Rays.ids`) adds its
per-ray counts here.
"""

from __future__ import annotations

import contextvars
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("rtcore_stats", default=None)

#: Names a structure may report (its ``stats`` dict keys) and the counter each adds to.
COUNTERS = {"nodes": "visits", "tests": "tests"}


@dataclass
class Counters:
    """Per-pixel counts, ``(n,)`` int64 each, indexed by ray id."""

    visits: NDArray
    tests: NDArray


@contextmanager
def collect(n: int):
    """Count, while the block runs, the work done for rays with ids ``0 .. n-1``.

    Yields
    ------
    Counters
    """
    counters = Counters(np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
    token = _ACTIVE.set(counters)
    try:
        yield counters
    finally:
        _ACTIVE.reset(token)


def active() -> Counters | None:
    """The counters being filled, or None when nobody is counting."""
    return _ACTIVE.get()


def record(ids: NDArray | None, per_ray: dict) -> None:
    """Add a structure's per-ray counts (``{"nodes": (N,), "tests": (N,)}``)
    for rays with pixel ids ``ids`` ``(N,)``."""
    counters = _ACTIVE.get()
    if counters is None or ids is None:
        return
    for name, values in per_ray.items():
        if name in COUNTERS:
            np.add.at(getattr(counters, COUNTERS[name]), ids, np.asarray(values, dtype=np.int64))


def counted_query(structure, query: str, rays, pair_test):
    """``structure.<query>(rays, pair_test)`` (``"nearest"``, ``"any"``, ``"all"``), its work counted
    into the active collector when there is one and the rays carry ids (otherwise no ``stats``
    dict is made at all): the one path of a shape's queries over its primitives."""
    if active() is None or rays.ids is None:
        return getattr(structure, query)(rays, pair_test)
    per_ray: dict = {}
    out = getattr(structure, query)(rays, pair_test, stats=per_ray)
    record(rays.ids, per_ray)
    return out
