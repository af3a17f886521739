"""Acceleration structures over boxes (lecture §15): the contract.

Every structure is built over ``P`` items given by their boxes ``lo, hi``
``(P, 3)`` (triangles of a mesh, or objects of a scene) and answers three
queries for a :class:`~rtcore.rays.Rays` batch, given a *pair test*: a function
that intersects rays with items, pair by pair::

    pair_test(ray_idx, item_idx, origins, directions, tmin, tmax) -> (t, u, v)

with every argument ``(M,)`` (``origins`` and ``directions`` ``(M, 3)``, the
rays' own rows gathered) and ``t = inf`` where the pair does not hit within
``(tmin, tmax)``. Because the pair test is the same function whatever structure
calls it, every structure finds ``t`` equal to the last bit.

* ``nearest(rays, pair_test) -> (t, item, u, v)``  each ``(N,)``; ``item = -1``
  and ``t = inf`` for a miss. Ties in ``t`` go to the lowest item index.
* ``any(rays, pair_test) -> (N,) bool``
* ``all(rays, pair_test) -> (ray_idx, item, t, u, v)``  every hit pair, each
  ``(H,)``, in no particular order.
* ``candidates(rays) -> (ray_idx, item)``  every pair whose box the ray meets
  (for the top level, where items are whole objects), sorted by ray then item.
  "Meets" is one float64 slab test against the item box widened by
  :func:`rtcore.accel._slab.margin`, the same for every structure.

Every query also takes ``stats=None``: a dict that receives ``(N,)`` int64
arrays ``"nodes"`` (node or cell visits per ray) and ``"tests"`` (pair tests
per ray), for the heatmap pass.

:func:`build` makes one by name; ``"none"`` tests every ray against every item.
The others, one module each: ``"bounds"`` (:mod:`.bounds`, one box around all
items), ``"grid"`` (:mod:`.grid`, uniform grid, 3D-DDA), ``"octree"``
(:mod:`.octree`) and ``"bvh"`` (:mod:`.bvh`, binned SAH, the default); the trees
share the flat layout and traversal of :mod:`._tree`, the conservative box tests
of :mod:`._slab`.

The pair test always receives ``ray_idx`` indexing the :class:`Rays` given to the
query, with the pairs of one ray contiguous. Queries are fastest with batches of
at least ``TRACE_CHUNK`` rays (the structures stream them through a pool of that
many slots).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays


class BruteForce:
    """No acceleration: every ray against every item, in chunks of pairs."""

    name = "none"

    def __init__(self, lo: NDArray, hi: NDArray):
        from ._slab import margin, widen

        self.count = len(lo)
        self.item_lo, self.item_hi = widen(lo, hi, margin(lo, hi))

    def _pair_chunks(self, n_rays: int):
        """Yield ``(ray_idx, item_idx)`` blocks covering all pairs, bounded in size."""
        if n_rays == 0 or self.count == 0:
            return
        rays_per_block = max(1, tolerances.TRACE_CHUNK * 8 // max(self.count, 1))
        items = np.arange(self.count)
        for start in range(0, n_rays, rays_per_block):
            ray_ids = np.arange(start, min(n_rays, start + rays_per_block))
            if len(ray_ids) * self.count <= tolerances.TRACE_CHUNK * 8:
                yield np.repeat(ray_ids, self.count), np.tile(items, len(ray_ids))
            else:  # one ray at a time is still too big: split the items
                for ray in ray_ids:
                    for i0 in range(0, self.count, tolerances.TRACE_CHUNK * 8):
                        block = items[i0 : i0 + tolerances.TRACE_CHUNK * 8]
                        yield np.full(len(block), ray), block

    def _test(self, rays: Rays, pair_test, ray_idx, item_idx):
        return pair_test(
            ray_idx,
            item_idx,
            rays.origins[ray_idx],
            rays.directions[ray_idx],
            rays.tmin[ray_idx],
            rays.tmax[ray_idx],
        )

    def _stats(self, rays: Rays, stats) -> None:
        if stats is not None:
            stats["nodes"] = np.zeros(len(rays), dtype=np.int64)
            stats["tests"] = np.full(len(rays), self.count, dtype=np.int64)

    def nearest(self, rays: Rays, pair_test, stats=None):
        self._stats(rays, stats)
        n = len(rays)
        best_t = np.full(n, np.inf)
        best_item = np.full(n, -1, dtype=np.int64)
        best_u = np.zeros(n)
        best_v = np.zeros(n)
        for ray_idx, item_idx in self._pair_chunks(n):
            t, u, v = self._test(rays, pair_test, ray_idx, item_idx)
            reduce_nearest(ray_idx, item_idx, t, u, v, best_t, best_item, best_u, best_v)
        return best_t, best_item, best_u, best_v

    def any(self, rays: Rays, pair_test, stats=None):
        self._stats(rays, stats)
        hit = np.zeros(len(rays), dtype=bool)
        for ray_idx, item_idx in self._pair_chunks(len(rays)):
            t, _, _ = self._test(rays, pair_test, ray_idx, item_idx)
            hit[ray_idx[np.isfinite(t)]] = True
        return hit

    def all(self, rays: Rays, pair_test, stats=None):
        self._stats(rays, stats)
        parts = []
        for ray_idx, item_idx in self._pair_chunks(len(rays)):
            t, u, v = self._test(rays, pair_test, ray_idx, item_idx)
            keep = np.isfinite(t)
            parts.append((ray_idx[keep], item_idx[keep], t[keep], u[keep], v[keep]))
        return concat_pairs(parts)

    def candidates(self, rays: Rays, stats=None):
        from ._slab import item_boxes_hit

        if stats is not None:
            stats["nodes"] = np.zeros(len(rays), dtype=np.int64)
            stats["tests"] = np.zeros(len(rays), dtype=np.int64)
        parts = []
        for ray_idx, item_idx in self._pair_chunks(len(rays)):
            keep = item_boxes_hit(rays, ray_idx, self.item_lo[item_idx], self.item_hi[item_idx])
            parts.append((ray_idx[keep], item_idx[keep]))
        if not parts:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def reduce_nearest(ray_idx, item_idx, t, u, v, best_t, best_item, best_u, best_v) -> None:
    """Fold pair results into per-ray bests, in place.

    A pair wins when its ``t`` is smaller, or equal with a lower item index, so
    the result does not depend on the order pairs arrive in.
    """
    hit = np.isfinite(t)
    if not hit.any():
        return
    r, i, t, u, v = ray_idx[hit], item_idx[hit], t[hit], u[hit], v[hit]
    # Sort by (ray, t, item): the first pair of each ray is its best
    order = np.lexsort((i, t, r))
    r, i, t, u, v = r[order], i[order], t[order], u[order], v[order]
    first = np.ones(len(r), dtype=bool)
    first[1:] = r[1:] != r[:-1]
    r, i, t, u, v = r[first], i[first], t[first], u[first], v[first]
    better = (t < best_t[r]) | ((t == best_t[r]) & (i < best_item[r]))
    r = r[better]
    best_t[r], best_item[r], best_u[r], best_v[r] = t[better], i[better], u[better], v[better]


def concat_pairs(parts):
    """Concatenate lists of ``(ray_idx, item, t, u, v)`` tuples."""
    if not parts:
        empty_i = np.zeros(0, dtype=np.int64)
        empty_f = np.zeros(0)
        return empty_i, empty_i.copy(), empty_f, empty_f.copy(), empty_f.copy()
    return tuple(np.concatenate(col) for col in zip(*parts))


_BUILDERS = {"none": BruteForce}


def register(name: str, builder) -> None:
    """Make a structure available to :func:`build` under ``name``."""
    _BUILDERS[name] = builder


def build(kind: str, lo: NDArray, hi: NDArray):
    """Build the acceleration structure ``kind`` over boxes ``lo, hi`` ``(P, 3)``."""
    try:
        builder = _BUILDERS[kind]
    except KeyError:
        raise ValueError(f"accel={kind!r}: available are {', '.join(sorted(_BUILDERS))}") from None
    return builder(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))


def _register_builtin() -> None:
    from .bounds import Bounds
    from .bvh import BVH
    from .grid import Grid
    from .octree import Octree

    register("bounds", Bounds)
    register("grid", Grid)
    register("octree", Octree)
    register("bvh", BVH)


_register_builtin()
