"""Flat box trees and their traversal, shared by the BVH (K = 2) and the octree (K = 8).

A tree is stored in arrays, one column per inner node (the column layout makes
every traversal step's arithmetic run on contiguous rows):

``nodes`` ``(7K, n_inner)`` float32
    Rows ``0 .. 6K-1``: the boxes of the node's K children, relative to
    ``center``, grouped by axis: for axis ``a`` rows ``2Ka .. 2Ka+K-1`` are the
    children's lower corners and the next K rows their upper corners. Rows
    ``6K .. 7K-1`` hold the children's ids as int32 bit patterns (view them with
    ``.view(np.int32)``): ``>= 0`` an inner node, ``-1 - l`` leaf ``l``. An absent
    child has a NaN box (every comparison with NaN is False: never entered).
``leaf_start, leaf_count`` ``(n_leaves,)`` int64
    Leaf ``l`` holds ``leaf_items[leaf_start[l] : leaf_start[l] + leaf_count[l]]``.

Traversal (lecture §15, "test the cheap bound first", organised as in every
production BVH): rays go in chunks of ``TRACE_CHUNK``; each ray has its own
stack. One step tests the K child boxes of every ray's current node at once,
moves the ray to the nearest child it meets and pushes the others with their
``tnear``; a ray at a leaf runs the pair test over the leaf's items and pops.
For the nearest hit a box (or a popped entry) is skipped when its ``tnear`` is
beyond the closest hit so far. Node tests run in float32 with outward-rounded,
widened boxes and a relative slack on ``tfar`` (see :mod:`rtcore.accel._slab`),
so they never skip a box holding a hit: the result is what brute force returns.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays
from . import concat_pairs
from ._slab import SLAB_EPS32, inverse_directions, item_boxes_hit, slab64

DONE = np.int32(np.iinfo(np.int32).min)
_F32_BIG = np.float32(1e38)
_ONE_PLUS = np.float32(1.0 + SLAB_EPS32)


class BoxTree:
    """A flat K-ary tree of boxes (see the module docstring for the layout).

    Parameters
    ----------
    nodes : (7K, n_inner) float32
    root : int
        Id of the root: ``0`` (an inner node) or ``-1`` (a single leaf).
    leaf_start, leaf_count : (n_leaves,) int64
    leaf_items : (L,) int64
    center : (3,) float64
        Origin of the float32 node coordinates.
    root_lo, root_hi : (3,) float64
        Widened box around everything (tested first, in float64).
    item_lo, item_hi : (P, 3) float64
        Widened item boxes (for ``candidates``).
    K : int
        Children per node.
    """

    def __init__(self, nodes, root, leaf_start, leaf_count, leaf_items, center, root_lo, root_hi,
                 item_lo, item_hi, K, dedupe=False):
        self.nodes = nodes
        self.root = int(root)
        self.leaf_start = leaf_start
        self.leaf_count = leaf_count
        self.leaf_items = leaf_items
        self.center = center
        self.root_lo = root_lo
        self.root_hi = root_hi
        self.item_lo = item_lo
        self.item_hi = item_hi
        self.K = K
        # items may sit in several leaves (octree): the all-hits answer is deduplicated
        self.dedupe = dedupe
        self.depth = 1

    @property
    def nbytes(self) -> int:
        """Memory held by the tree's arrays (bytes)."""
        return sum(a.nbytes for a in (self.nodes, self.leaf_start, self.leaf_count, self.leaf_items))

    # ------------------------------------------------------------------ queries
    def query(self, rays: Rays, mode: str, pair_test=None, stats=None):
        """Run ``mode`` ("nearest", "any", "all", "candidates") for all rays."""
        n = len(rays)
        state = _Output(n, mode, stats)
        if len(self.leaf_count) == 0 or n == 0:
            return state.result()
        valid = np.flatnonzero(rays.valid)
        for start in range(0, len(valid), tolerances.TRACE_CHUNK):
            ids = valid[start : start + tolerances.TRACE_CHUNK]
            self._chunk(rays, ids, mode, pair_test, state)
        return state.result()

    def _chunk(self, rays: Rays, ids: NDArray, mode: str, pair_test, out: "_Output") -> None:
        K = self.K
        o64 = rays.origins[ids]
        d64 = rays.directions[ids]
        tmin = rays.tmin[ids]
        tmax = rays.tmax[ids]
        inv64 = inverse_directions(d64)

        # Root box in float64: rays that miss it are finished
        hit, tnear, _ = slab64(o64, inv64, self.root_lo, self.root_hi, tmin, tmax)
        ids, o64, d64, inv64, tmin, tmax, tnear = (
            a[hit] for a in (ids, o64, d64, inv64, tmin, tmax, tnear)
        )
        n = len(ids)
        if n == 0:
            return

        # Move each origin to where it enters the root box; node t are relative to it
        shift = np.maximum(tnear, 0.0)
        with np.errstate(invalid="ignore"):
            start = o64 + d64 * shift[:, None] - self.center
        # Ray columns: origin (3), 1/D (3), lowest t, culling t (float32)
        ray = np.empty((8, n), dtype=np.float32)
        ray[0:3] = start.T
        ray[3:6] = np.clip(inv64, -_F32_BIG, _F32_BIG).T
        low = tmin - shift
        ray[6] = np.nextafter((low - np.abs(low) * SLAB_EPS32).astype(np.float32), np.float32(-np.inf))
        ray[7] = _cull32(tmax - shift)

        best_t = np.full(n, np.inf)
        best_item = np.full(n, -1, dtype=np.int64)
        best_u = np.zeros(n)
        best_v = np.zeros(n)
        any_hit = np.zeros(n, dtype=bool)
        pairs = []

        depth = self.depth * (K - 1) + 2
        stack = np.empty(n * depth, dtype=np.int32)
        stack_t = np.empty(n * depth, dtype=np.float32)
        sp = np.zeros(n, dtype=np.int64)
        rid = np.arange(n)  # chunk row of each active ray
        cur = np.full(n, self.root, dtype=np.int32)
        nodes_seen = np.zeros(n, dtype=np.int64) if out.stats is not None else None
        tests_seen = np.zeros(n, dtype=np.int64) if out.stats is not None else None
        cull_on = mode == "nearest"
        leaf_items = self.leaf_items

        while len(rid):
            inner = cur >= 0
            p = np.flatnonzero(inner)
            q = np.flatnonzero(~inner)
            to_pop = [q]
            if len(p):
                sel = slice(None) if len(p) == len(rid) else p
                r_p = rid[sel]
                cp = cur[sel]
                rec = np.take(self.nodes, cp, axis=1)
                cols = ray[:, r_p]
                if nodes_seen is not None:
                    nodes_seen[r_p] += 1

                # Slab test of the K children (lecture §10), float32, all rays at once
                m = len(cp)
                g = rec[: 6 * K].reshape(3, 2 * K, m)
                with np.errstate(invalid="ignore", over="ignore"):
                    t = g - cols[0:3, None, :]
                    t *= cols[3:6, None, :]
                    tn = np.minimum(t[:, :K], t[:, K:])
                    tf = np.maximum(t[:, :K], t[:, K:])
                    tn_all = np.maximum(np.maximum(tn[0], tn[1]), np.maximum(tn[2], cols[6]))
                    tf_all = np.minimum(np.minimum(tf[0], tf[1]), tf[2])
                    tf_all *= _ONE_PLUS
                    hit = (tn_all <= tf_all) & (tn_all <= cols[7])
                child = rec[6 * K :].view(np.int32)

                if K == 2:
                    # Near child first, the other one pushed with its tnear
                    h0, h1 = hit[0], hit[1]
                    first1 = h1 & ~(h0 & (tn_all[0] <= tn_all[1]))
                    nxt = np.where(first1, child[1], child[0])
                    both = h0 & h1
                    nohit = ~(h0 | h1)
                    pos = np.arange(len(rid))[sel]
                    cur[sel] = nxt
                    if both.any():
                        far = np.where(first1, child[0], child[1])[both]
                        far_t = np.where(first1, tn_all[0], tn_all[1])[both]
                        _push(stack, stack_t, sp, r_p[both], depth, far, far_t)
                    to_pop.append(pos[nohit])
                else:
                    # Children sorted by tnear: the nearest next, the others pushed far first
                    key = np.where(hit, tn_all, np.inf)
                    order = np.argsort(key, axis=0, kind="stable")
                    child_s = np.take_along_axis(child, order, axis=0)
                    t_s = np.take_along_axis(key, order, axis=0)
                    count = hit.sum(axis=0)
                    pos = np.arange(len(rid))[sel]
                    for j in range(K - 1, 0, -1):
                        push = count > j
                        if push.any():
                            _push(stack, stack_t, sp, r_p[push], depth, child_s[j][push], t_s[j][push])
                    cur[sel] = child_s[0]
                    to_pop.append(pos[count == 0])

            if len(q):
                r_q = rid[q]
                leaf = -1 - cur[q].astype(np.int64)
                count = self.leaf_count[leaf]
                total = int(count.sum())
                if nodes_seen is not None:
                    nodes_seen[r_q] += 1
                    tests_seen[r_q] += count
                # Pairs (ray, item) of every ray at a leaf, grouped by ray
                offs = np.cumsum(count) - count
                which = np.repeat(np.arange(len(q)), count)
                slot = np.arange(total) - offs[which] + self.leaf_start[leaf][which]
                items = leaf_items[slot]
                pr = r_q[which]
                if mode == "candidates":
                    gid = ids[pr]
                    keep = item_boxes_hit(rays, gid, self.item_lo[items], self.item_hi[items])
                    pairs.append((gid[keep], items[keep]))
                else:
                    gid = ids[pr]
                    t, u, v = pair_test(
                        gid, items, np.take(o64, pr, axis=0), np.take(d64, pr, axis=0),
                        tmin[pr], tmax[pr],
                    )
                    if mode == "nearest":
                        _fold_leaf(t, u, v, items, count, offs, r_q, best_t, best_item, best_u,
                                   best_v, ray, shift)
                    elif mode == "any":
                        got = np.minimum.reduceat(t, offs) < np.inf
                        any_hit[r_q[got]] = True
                        cur[q[got]] = DONE
                        q = q[~got]
                        to_pop[0] = q
                    else:
                        keep = np.isfinite(t)
                        pairs.append((gid[keep], items[keep], t[keep], u[keep], v[keep]))

            # Pop the stacks (skipping entries beyond the closest hit)
            s = np.concatenate(to_pop) if len(to_pop) > 1 else to_pop[0]
            while len(s):
                r = rid[s]
                k = sp[r]
                empty = k == 0
                cur[s[empty]] = DONE
                s, r, k = s[~empty], r[~empty], k[~empty] - 1
                sp[r] = k
                flat = r * depth + k
                cur[s] = stack[flat]
                if not cull_on:
                    break
                again = stack_t[flat] > ray[7, r]
                s = s[again]

            alive = cur != DONE
            if not alive.all():
                rid, cur = rid[alive], cur[alive]

        out.add_chunk(ids, mode, best_t, best_item, best_u, best_v, any_hit, pairs,
                      nodes_seen, tests_seen, self.dedupe)


def _push(stack, stack_t, sp, r, depth, node, t) -> None:
    """Push ``node`` (with its ``tnear``) on the stacks of chunk rows ``r``."""
    k = sp[r]
    flat = r * depth + k
    stack[flat] = node
    stack_t[flat] = t
    sp[r] = k + 1


def _cull32(t: NDArray) -> NDArray:
    """Float32 culling distance no smaller than ``t`` (widened by ``SLAB_EPS32``)."""
    with np.errstate(over="ignore", invalid="ignore"):
        c = (t + np.abs(t) * SLAB_EPS32).astype(np.float32)
        return np.nextafter(c, np.float32(np.inf))


def _fold_leaf(t, u, v, items, count, offs, r_q, best_t, best_item, best_u, best_v, ray, shift):
    """Fold the pair results of rays at leaves into their closest hits (ties: lowest item)."""
    leaf_t = np.minimum.reduceat(t, offs)
    got = leaf_t < np.inf
    if not got.any():
        return
    # Lowest item among the pairs at the leaf's smallest t
    at_min = (t == np.repeat(leaf_t, count)) & (t < np.inf)
    big = np.iinfo(np.int64).max
    leaf_item = np.minimum.reduceat(np.where(at_min, items, big), offs)
    winner = np.flatnonzero(at_min & (items == np.repeat(leaf_item, count)))
    # one winner per ray that got a hit (items are unique within a leaf)
    r = r_q[got]
    wt, wi = leaf_t[got], leaf_item[got]
    wu, wv = u[winner], v[winner]
    better = (wt < best_t[r]) | ((wt == best_t[r]) & (wi < best_item[r]))
    r = r[better]
    best_t[r], best_item[r], best_u[r], best_v[r] = wt[better], wi[better], wu[better], wv[better]
    ray[7, r] = np.minimum(ray[7, r], _cull32(best_t[r] - shift[r]))


class _Output:
    """Per-query results gathered over chunks."""

    def __init__(self, n, mode, stats):
        self.n = n
        self.mode = mode
        self.stats = stats
        self.best_t = np.full(n, np.inf)
        self.best_item = np.full(n, -1, dtype=np.int64)
        self.best_u = np.zeros(n)
        self.best_v = np.zeros(n)
        self.hit = np.zeros(n, dtype=bool)
        self.pairs = []
        if stats is not None:
            stats["nodes"] = np.zeros(n, dtype=np.int64)
            stats["tests"] = np.zeros(n, dtype=np.int64)

    def add_chunk(self, ids, mode, best_t, best_item, best_u, best_v, any_hit, pairs,
                  nodes_seen, tests_seen, dedupe):
        if mode == "nearest":
            self.best_t[ids], self.best_item[ids] = best_t, best_item
            self.best_u[ids], self.best_v[ids] = best_u, best_v
        elif mode == "any":
            self.hit[ids] = any_hit
        else:
            self.pairs.extend(pairs)
        if nodes_seen is not None:
            self.stats["nodes"][ids] += nodes_seen
            self.stats["tests"][ids] += tests_seen
        self.dedupe = dedupe

    def result(self):
        if self.mode == "nearest":
            return self.best_t, self.best_item, self.best_u, self.best_v
        if self.mode == "any":
            return self.hit
        if self.mode == "candidates":
            if not self.pairs:
                return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
            r = np.concatenate([p[0] for p in self.pairs])
            i = np.concatenate([p[1] for p in self.pairs])
            return unique_pairs(r, i)
        ray_idx, item, t, u, v = concat_pairs(self.pairs)
        if getattr(self, "dedupe", False) and len(ray_idx):
            key = ray_idx * (int(item.max()) + 1) + item
            _, first = np.unique(key, return_index=True)
            ray_idx, item, t, u, v = ray_idx[first], item[first], t[first], u[first], v[first]
        return ray_idx, item, t, u, v


def unique_pairs(ray_idx: NDArray, item: NDArray):
    """Distinct ``(ray_idx, item)`` pairs, sorted by ray then item."""
    if len(ray_idx) == 0:
        return ray_idx, item
    key = ray_idx * (int(item.max()) + 1) + item
    key = np.unique(key)
    width = int(item.max()) + 1
    return key // width, key % width
