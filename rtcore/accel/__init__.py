"""Acceleration structures over boxes (lecture §15): the contract and the one way to build one.

Every structure is built over ``P`` items given by their boxes ``lo, hi``
``(P, 3)`` (triangles of a mesh, or objects of a scene) and answers the four
queries of :class:`Accelerator` for a :class:`~rtcore.rays.Rays` batch, given a
*pair test*: a function that intersects rays with items, pair by pair::

    pair_test(ray_idx, item_idx, origins, directions, tmin, tmax) -> (t, u, v)

with every argument ``(M,)`` (``origins`` and ``directions`` ``(M, 3)``, the
rays' own rows gathered) and ``t = inf`` where the pair does not hit within
``(tmin, tmax)``. Because the pair test is the same function whatever structure
calls it, every structure finds ``t`` equal to the last bit. The pair test
always receives ``ray_idx`` indexing the :class:`Rays` given to the query, with
the pairs of one ray contiguous.

:func:`build` makes one by name, :func:`available` lists the names: ``"none"``
(:mod:`.brute`, every ray against every item), ``"bounds"`` (:mod:`.bounds`, one
box around all items), ``"grid"`` (:mod:`.grid`, uniform grid, 3D-DDA),
``"octree"`` (:mod:`.octree`) and ``"bvh"`` (:mod:`.bvh`, binned SAH, the
default). The trees share the flat layout and traversal of :mod:`._tree`, every
structure the conservative box tests of :mod:`._slab` and the answer folding of
:mod:`.results`. Queries are fastest with batches of at least
``tolerances.TRACE_CHUNK`` rays (the structures stream them through a pool of
that many slots).

Within :func:`coherent` (a context manager), the BVH traces ``nearest`` and
``any`` queries in packets of neighbouring rays (:mod:`._packets`): for a
camera's rays and shadow rays towards one point; same answers, bit for bit.

For a scene's top level with few objects, :func:`widened_boxes` and
:func:`boxes_met` are the object-box test itself, without a structure.
"""

from __future__ import annotations

from collections import Counter
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..rays import Rays
from ._memory import tune_malloc
from ._packets import coherent
from ._slab import boxes_met, inverse_directions, margin, slab64, widen, widened_boxes
from .bounds import Bounds
from .brute import BruteForce
from .bvh import BVH
from .grid import Grid
from .octree import Octree
from .results import concat_pairs, reduce_nearest

__all__ = [
    "Accelerator", "build", "build_cached", "available", "check", "register", "boxes_met", "widened_boxes", "slab64",
    "inverse_directions", "margin", "widen", "tune_malloc", "coherent",
    "BruteForce", "Bounds", "Grid", "Octree", "BVH", "reduce_nearest", "concat_pairs", "BUILT",
]

#: Structures built by :func:`build` in this process, by name (what a render's summary and the
#: tests count: a frame of camera rays through the item buffer builds none).
BUILT: Counter = Counter()


@runtime_checkable
class Accelerator(Protocol):
    """What every structure answers (``stats`` optional everywhere).

    ``stats`` is ``None`` or a dict that receives ``(N,)`` int64 arrays
    ``"nodes"`` (node or cell visits per ray) and ``"tests"`` (pair tests per
    ray), for the heatmap pass.
    """

    #: The name :func:`build` knows the structure by.
    name: str
    #: Items it was built over (``P``).
    count: int

    def nearest(self, rays: Rays, pair_test, stats: dict | None = None):
        """Closest hit per ray: ``(t, item, u, v)`` each ``(N,)``; ``item = -1`` and
        ``t = inf`` for a miss. Ties in ``t`` go to the lowest item index."""

    def any(self, rays: Rays, pair_test, stats: dict | None = None) -> NDArray:
        """(N,) bool: whether any item is hit within ``(tmin, tmax)``."""

    def all(self, rays: Rays, pair_test, stats: dict | None = None):
        """Every hit pair ``(ray_idx, item, t, u, v)``, each ``(H,)``, one per
        (ray, item), in no particular order."""

    def candidates(self, rays: Rays, stats: dict | None = None):
        """``(ray_idx, item)``: every pair whose box the ray meets (for the top
        level, where items are whole objects), sorted by ray then item. "Meets"
        is one float64 slab test against the item box widened as
        :func:`widened_boxes` does, the same for every structure."""


_BUILDERS: dict[str, type] = {}


def register(name: str, builder) -> None:
    """Make a structure available to :func:`build` under ``name``.

    ``builder(lo, hi, **params)`` must return an :class:`Accelerator`."""
    _BUILDERS[name] = builder


def available() -> tuple[str, ...]:
    """Names :func:`build` accepts, in the order registered (the lecture's: brute force first,
    ``"bvh"`` last; plug-ins after). The only list of structure names: the command lines,
    the scene file and the add-on read it."""
    return tuple(_BUILDERS)


def check(name: str) -> str:
    """``name`` if a structure is registered under it.

    Raises
    ------
    ValueError
        ``accel='kdtree': available are none, bounds, ...`` for any other name.
    """
    if name not in _BUILDERS:
        raise ValueError(f"accel={name!r}: available are {', '.join(available())}")
    return name


def build(name: str, lo: NDArray, hi: NDArray, **params) -> Accelerator:
    """Build the acceleration structure ``name`` over item boxes ``lo, hi`` ``(P, 3)``.

    ``params`` go to the structure (for example ``leaf_size``, ``bins`` of the
    BVH, ``max_depth`` of the octree, ``cells_per_item`` of the grid); their
    defaults are read from :mod:`rtcore.tolerances` at build time.
    """
    builder = _BUILDERS[check(name)]
    BUILT[name] += 1
    return builder(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64), **params)


def build_cached(cache: dict, name: str, boxes) -> Accelerator:
    """The structure ``name`` over the item boxes ``boxes()`` returns (``lo, hi``, each
    ``(P, 3)``), built once and kept in ``cache`` (a shape's own dict, keyed by name).

    Raises
    ------
    ValueError
        For a name no structure is registered under (:func:`check`).
    """
    if name not in cache:
        check(name)
        lo, hi = boxes()
        cache[name] = build(name, lo, hi)
    return cache[name]


for _structure in (BruteForce, Bounds, Grid, Octree, BVH):
    register(_structure.name, _structure)
del _structure
