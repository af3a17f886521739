"""``"none"``: no acceleration, every ray against every item (the reference of every test)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays
from ._slab import item_boxes_hit, margin, widen
from .results import concat_pairs, reduce_nearest


class BruteForce:
    """No acceleration: every ray against every item, in chunks of pairs."""

    name = "none"

    def __init__(self, lo: NDArray, hi: NDArray):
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
