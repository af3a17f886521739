"""Regular voxel grid traversed cell by cell with 3D-DDA (lecture §15).

Build (vectorised, no loop over items): the box around all items is cut into
``nx × ny × nz`` equal cells, about ``GRID_CELLS_PER_PRIM`` cells per item,
cells as cubic as the box allows. Each item is listed in every cell its
(widened) box overlaps: its cell ranges give a count per item, ``np.repeat``
expands them into (item, cell) pairs, and one stable sort by cell gives the
cells' item lists (items ascending within a cell).

Traversal (3D-DDA, Amanatides and Woo 1987), vectorised over the rays: every
ray keeps its cell ``(ix, iy, iz)``, the ``t`` at which it crosses the next
cell boundary on each axis (``tMax``) and the ``t`` one cell is long on each
axis (``tDelta``). One loop step tests the items of every active ray's cell and
moves each ray to the next cell along the axis of the smallest ``tMax``. For
the nearest hit a ray stops as soon as its closest hit lies within the cell
just tested: no later cell can hold a nearer one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays
from ._slab import inverse_directions, item_boxes_hit, margin, slab64, widen
from .results import QueryOutput, expand_pairs, fold_grouped



class Grid:
    """Uniform grid over item boxes.

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes. Unbounded items (infinite boxes) are kept apart and tested
        for every ray that meets the grid.
    cells_per_item : float, optional
        Default ``tolerances.GRID_CELLS_PER_PRIM``.
    """

    name = "grid"

    def __init__(self, lo: NDArray, hi: NDArray, cells_per_item: float | None = None):
        k = tolerances.GRID_CELLS_PER_PRIM if cells_per_item is None else cells_per_item
        self.count = len(lo)
        self.pad = margin(lo, hi)
        self.item_lo, self.item_hi = widen(lo, hi, self.pad)
        finite = np.isfinite(self.item_lo).all(axis=1) & np.isfinite(self.item_hi).all(axis=1)
        self.unbounded = np.flatnonzero(~finite)
        bounded = np.flatnonzero(finite)
        if len(bounded) == 0:
            self.res = np.ones(3, dtype=np.int64)
            self.cell_start = np.zeros(2, dtype=np.int64)
            self.cell_items = np.zeros(0, dtype=np.int64)
            self.glo = np.zeros(3)
            self.cell = np.ones(3)
            self.ghi = self.glo + self.cell
            return
        blo, bhi = self.item_lo[bounded], self.item_hi[bounded]
        self.glo = blo.min(axis=0)
        self.ghi = bhi.max(axis=0)
        ext = np.maximum(self.ghi - self.glo, 1e-300)
        # Resolution: about k * P cells, as cubic as the box allows
        flat = ext < 1e-9 * ext.max()
        ext_eff = np.where(flat, ext.max(), ext)
        h = (np.prod(ext_eff) / (k * len(bounded))) ** (1.0 / 3.0)
        res = np.clip(np.ceil(ext / h), 1, tolerances.MAX_CELLS_PER_AXIS).astype(np.int64)
        res[flat] = 1
        self.res = res
        self.cell = ext / res
        # Cell ranges of each item, expanded to (item, cell) pairs
        i0 = self._index(blo)
        i1 = self._index(bhi)
        span = i1 - i0 + 1
        count = span.prod(axis=1)
        item = np.repeat(bounded, count)
        k_in = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        sx, sy = np.repeat(span[:, 0], count), np.repeat(span[:, 1], count)
        cx = np.repeat(i0[:, 0], count) + k_in % sx
        cy = np.repeat(i0[:, 1], count) + (k_in // sx) % sy
        cz = np.repeat(i0[:, 2], count) + k_in // (sx * sy)
        cell_id = (cx * res[1] + cy) * res[2] + cz
        order = np.argsort(cell_id, kind="stable")
        self.cell_items = item[order]
        n_cells = int(res.prod())
        self.cell_start = np.zeros(n_cells + 1, dtype=np.int64)
        np.cumsum(np.bincount(cell_id, minlength=n_cells), out=self.cell_start[1:])

    def _index(self, p: NDArray) -> NDArray:
        """(M, 3) int64 cell indices of points (clipped into the grid)."""
        with np.errstate(invalid="ignore"):
            i = np.floor((p - self.glo) / self.cell)
        i = np.nan_to_num(i, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(i, 0, self.res - 1).astype(np.int64)

    # ------------------------------------------------------------------ queries
    def nearest(self, rays: Rays, pair_test, stats=None):
        """Closest hit per ray: ``(t, item, u, v)`` each ``(N,)`` (see :mod:`rtcore.accel`)."""
        return self._query(rays, "nearest", pair_test, stats)

    def any(self, rays: Rays, pair_test, stats=None):
        """(N,) bool: whether any item is hit (stops at the first hit)."""
        return self._query(rays, "any", pair_test, stats)

    def all(self, rays: Rays, pair_test, stats=None):
        """Every hit pair ``(ray_idx, item, t, u, v)``, each ``(H,)``."""
        return self._query(rays, "all", pair_test, stats)

    def candidates(self, rays: Rays, stats=None):
        """``(ray_idx, item)``: every pair whose (widened) item box the ray meets."""
        return self._query(rays, "candidates", None, stats)

    def _query(self, rays: Rays, mode: str, pair_test, stats):
        out = QueryOutput(len(rays), mode, stats, dedupe=True)
        if self.count == 0 or len(rays) == 0:
            return out.result()
        valid = np.flatnonzero(rays.valid)
        for b0 in range(0, len(valid), tolerances.TRACE_CHUNK):
            ids = valid[b0 : b0 + tolerances.TRACE_CHUNK]
            if len(self.unbounded):
                self._test_groups(rays, ids, np.zeros(len(ids), np.int64),
                                  np.full(len(ids), len(self.unbounded), np.int64),
                                  self.unbounded, mode, pair_test, out)
            far = self._far(rays, ids)
            if far.any():
                self._test_far(rays, ids[far], mode, pair_test, out)
            self._march(rays, ids[~far], mode, pair_test, out)
        return out.result()

    def _far(self, rays: Rays, ids: NDArray) -> NDArray:
        """(M,) bool: rays whose DDA would not be conservative.

        The DDA locates cells from ``O + D * t`` and accumulates ``t`` per cell,
        in float64 at the scale of ``|O|`` (and the pair test rounds at that
        scale): where that error is not well inside the items' widening (a ray
        from 1e16 away, say), a cell holding the brute-force winner could be
        skipped. Such rays are tested against every item box (see
        :meth:`_test_far`).
        """
        return ~(self._err(rays, ids) <= tolerances.FAR_FRACTION * self.pad)

    def _err(self, rays: Rays, ids: NDArray) -> NDArray:
        """(M,) bound of the position error of the pair test along each ray, within the grid."""
        o, d = rays.origins[ids], rays.directions[ids]
        span = float(np.abs(np.concatenate((self.glo, self.ghi))).max())
        reach = np.maximum(np.abs(o).max(axis=1), span) * 2.0 + float(np.max(self.ghi - self.glo))
        with np.errstate(over="ignore", invalid="ignore"):
            return (np.abs(o).max(axis=1) + reach) * (16 * 2.0**-52)

    def _test_far(self, rays: Rays, ids: NDArray, mode: str, pair_test, out) -> None:
        """Far rays against every item whose box, widened by the ray's rounding, they meet."""
        err = np.minimum(self._err(rays, ids), 1e300)
        per_block = max(1, tolerances.TRACE_CHUNK * 8 // max(self.count, 1))
        for b0 in range(0, len(ids), per_block):
            g = ids[b0 : b0 + per_block]
            pr = np.repeat(g, self.count)
            items = np.tile(np.arange(self.count), len(g))
            if mode == "candidates":
                keep = item_boxes_hit(rays, pr, self.item_lo[items], self.item_hi[items])
            else:
                e = np.repeat(err[b0 : b0 + per_block], self.count)[:, None]
                hit, _, _ = slab64(rays.origins[pr], inverse_directions(rays.directions[pr]),
                                   self.item_lo[items] - e, self.item_hi[items] + e,
                                   rays.tmin[pr], rays.tmax[pr])
                keep = hit
            counts = np.bincount(np.searchsorted(g, pr[keep]), minlength=len(g))
            starts = np.cumsum(counts) - counts
            self._test_groups(rays, g, starts, counts, items[keep], mode, pair_test, out)

    def _test_groups(self, rays, g, starts, counts, item_list, mode, pair_test, out):
        """Test rays ``g`` against their item ranges; returns (Q,) bool "got a closer hit"."""
        got = np.zeros(len(g), dtype=bool)
        if counts.sum() == 0:
            return got
        if out.stats is not None:
            out.stats["tests"][g] += counts
        has = counts > 0
        which, offs, items = expand_pairs(starts[has], counts[has], item_list)
        gh = g[has]
        pr = gh[which]
        if mode == "candidates":
            keep = item_boxes_hit(rays, pr, self.item_lo[items], self.item_hi[items])
            out.pairs.append((pr[keep], items[keep]))
            return got
        t, u, v = pair_test(pr, items, rays.origins[pr], rays.directions[pr], rays.tmin[pr],
                            rays.tmax[pr])
        if mode == "nearest":
            fold_grouped(t, u, v, items, which, offs, gh, out)
        elif mode == "any":
            hit = np.minimum.reduceat(t, offs) < np.inf
            out.hit[gh[hit]] = True
            got[np.flatnonzero(has)[hit]] = True
        else:
            keep = np.isfinite(t)
            out.pairs.append((pr[keep], items[keep], t[keep], u[keep], v[keep]))
        return got

    def _march(self, rays: Rays, ids: NDArray, mode: str, pair_test, out) -> None:
        """3D-DDA of rays ``ids`` through the cells."""
        o = rays.origins[ids]
        d = rays.directions[ids]
        inv = inverse_directions(d)
        hit, tnear, tfar = slab64(o, inv, self.glo, self.ghi, rays.tmin[ids], rays.tmax[ids])
        g = ids[hit]
        o, d, inv, tnear, tfar = o[hit], d[hit], inv[hit], tnear[hit], tfar[hit]
        if len(g) == 0:
            return
        tend = np.minimum(tfar, rays.tmax[g])
        # Start cell: where the ray enters the grid (tnear: the origin if inside, or before it when tmin < 0)
        with np.errstate(invalid="ignore", over="ignore"):
            start = o + d * tnear[:, None]
        idx = self._index(start).T.copy()  # (3, A)
        step = np.sign(d).T.astype(np.int64)  # (3, A)
        with np.errstate(invalid="ignore", over="ignore"):
            # tMax: t of the next cell boundary per axis; tDelta: t per cell
            boundary = self.glo[:, None] + (idx + (step > 0)) * self.cell[:, None]
            t_max = np.where(step != 0, (boundary - o.T) * inv.T, np.inf)
            t_delta = np.where(step != 0, self.cell[:, None] * np.abs(inv.T), np.inf)
        ny, nz = self.res[1], self.res[2]
        while len(g):
            if out.stats is not None:
                out.stats["nodes"][g] += 1
            cell = (idx[0] * ny + idx[1]) * nz + idx[2]
            s0 = self.cell_start[cell]
            got = self._test_groups(rays, g, s0, self.cell_start[cell + 1] - s0, self.cell_items,
                                    mode, pair_test, out)
            # Next cell along the axis whose boundary comes first
            axis = np.argmin(t_max, axis=0)
            cols = np.arange(len(g))
            t_exit = t_max[axis, cols]
            done = t_exit >= tend
            if mode == "nearest":
                # the closest hit lies within this cell: no later cell holds a nearer one
                done |= out.best_t[g] <= t_exit
            elif mode == "any":
                done |= got
            idx[axis, cols] += step[axis, cols]
            t_max[axis, cols] += t_delta[axis, cols]
            done |= (idx[axis, cols] < 0) | (idx[axis, cols] >= self.res[axis])
            keep = ~done
            g, idx, step, t_max, t_delta, tend = (
                g[keep], idx[:, keep], step[:, keep], t_max[:, keep], t_delta[:, keep], tend[keep]
            )
