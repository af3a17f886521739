"""One bounding box around all items, tested first (lecture §15, bounding volumes).

The cheap bound of the lecture at object level: a ray that misses the box
around the whole item set is done after one slab test (§10); the rays that
meet it are tested against every item, as brute force does. At the top level
of a scene each object gets its own box: the scene asks :meth:`candidates`
(one box test per ray and object).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays
from .brute import BruteForce
from ._slab import inverse_directions, item_boxes_hit, slab64
from .results import QueryOutput, concat_pairs, expand_pairs, fold_grouped


class Bounds:
    """Bounding box of all items, then brute force for the rays that meet it.

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes.
    """

    name = "bounds"

    def __init__(self, lo: NDArray, hi: NDArray):
        self.count = len(lo)
        self._brute = BruteForce(lo, hi)
        self.item_lo, self.item_hi = self._brute.item_lo, self._brute.item_hi
        if self.count:
            self.box_lo = self.item_lo.min(axis=0)
            self.box_hi = self.item_hi.max(axis=0)

    def _inside(self, rays: Rays) -> NDArray:
        """Rays (indices) that meet the bounding box."""
        if self.count == 0 or len(rays) == 0:
            return np.zeros(0, dtype=np.int64)
        valid = np.flatnonzero(rays.valid)
        inv = inverse_directions(rays.directions[valid])
        hit, _, _ = slab64(rays.origins[valid], inv, self.box_lo, self.box_hi,
                           rays.tmin[valid], rays.tmax[valid])
        return valid[hit]

    def _blocks(self, ray_ids: NDArray):
        """``(which, offs, items, group rays)`` blocks: every item for each ray."""
        per_block = max(1, tolerances.TRACE_CHUNK * 8 // max(self.count, 1))
        all_items = np.arange(self.count)
        for b0 in range(0, len(ray_ids), per_block):
            g = ray_ids[b0 : b0 + per_block]
            which, offs, items = expand_pairs(np.zeros(len(g), np.int64),
                                              np.full(len(g), self.count, np.int64), all_items)
            yield which, offs, items, g

    def _run(self, rays, pair_test, g, which, items):
        pr = g[which]
        return pr, pair_test(pr, items, rays.origins[pr], rays.directions[pr], rays.tmin[pr],
                             rays.tmax[pr])

    def _stats(self, rays, stats, inside, tests=True):
        if stats is not None:
            stats["nodes"] = np.zeros(len(rays), dtype=np.int64)
            stats["tests"] = np.zeros(len(rays), dtype=np.int64)
            stats["nodes"][np.flatnonzero(rays.valid)] = 1
            if tests:
                stats["tests"][inside] = self.count

    def nearest(self, rays: Rays, pair_test, stats=None):
        """Closest hit per ray: ``(t, item, u, v)`` each ``(N,)`` (see :mod:`rtcore.accel`)."""
        out = QueryOutput(len(rays), "nearest", None)
        inside = self._inside(rays)
        self._stats(rays, stats, inside)
        for which, offs, items, g in self._blocks(inside):
            _, (t, u, v) = self._run(rays, pair_test, g, which, items)
            fold_grouped(t, u, v, items, which, offs, g, out)
        return out.result()

    def any(self, rays: Rays, pair_test, stats=None):
        """(N,) bool: whether any item is hit."""
        hit = np.zeros(len(rays), dtype=bool)
        inside = self._inside(rays)
        self._stats(rays, stats, inside)
        for which, offs, items, g in self._blocks(inside):
            _, (t, _, _) = self._run(rays, pair_test, g, which, items)
            hit[g[np.minimum.reduceat(t, offs) < np.inf]] = True
        return hit

    def all(self, rays: Rays, pair_test, stats=None):
        """Every hit pair ``(ray_idx, item, t, u, v)``, each ``(H,)``."""
        parts = []
        inside = self._inside(rays)
        self._stats(rays, stats, inside)
        for which, offs, items, g in self._blocks(inside):
            pr, (t, u, v) = self._run(rays, pair_test, g, which, items)
            keep = np.isfinite(t)
            parts.append((pr[keep], items[keep], t[keep], u[keep], v[keep]))
        return concat_pairs(parts)

    def candidates(self, rays: Rays, stats=None):
        """``(ray_idx, item)``: every pair whose (widened) item box the ray meets."""
        inside = self._inside(rays)
        self._stats(rays, stats, inside, tests=False)
        ray_parts, item_parts = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        for which, offs, items, g in self._blocks(inside):
            pr = g[which]
            keep = item_boxes_hit(rays, pr, self.item_lo[items], self.item_hi[items])
            ray_parts.append(pr[keep])
            item_parts.append(items[keep])
        return np.concatenate(ray_parts), np.concatenate(item_parts)
