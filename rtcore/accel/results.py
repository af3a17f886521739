"""The answers of the structures' queries, gathered and folded the same way by every structure.

Every structure returns what brute force returns, to the last bit; these helpers
are the one place where pair results become answers, so the rules (ties in
``t`` go to the lowest item, all-hits deduplicated, candidates sorted) are
written once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class QueryOutput:
    """Per-query results gathered over chunks of rays.

    Parameters
    ----------
    n : int
        Rays of the query.
    mode : str
        ``"nearest"``, ``"any"``, ``"all"`` or ``"candidates"``.
    stats : dict or None
        Receives ``(n,)`` int64 ``"nodes"`` and ``"tests"`` counters.
    dedupe : bool
        Items may be found more than once per ray (octree, grid): the all-hits
        answer keeps one pair per (ray, item).
    """

    def __init__(self, n, mode, stats, dedupe=False):
        self.n = n
        self.dedupe = dedupe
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

    def result(self):
        """The query's answer, in the form of the contract (see :mod:`rtcore.accel`)."""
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
        if self.dedupe and len(ray_idx):
            key = ray_idx * (int(item.max()) + 1) + item
            _, first = np.unique(key, return_index=True)
            ray_idx, item, t, u, v = ray_idx[first], item[first], t[first], u[first], v[first]
        return ray_idx, item, t, u, v


def reduce_nearest(ray_idx, item_idx, t, u, v, best_t, best_item, best_u, best_v) -> None:
    """Fold pair results (each ``(M,)``, in any order) into per-ray bests ``(N,)``, in place.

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


def fold_grouped(t, u, v, items, which, offs, g_q, out: QueryOutput):
    """Fold pair results, grouped by ray, into the closest hits in ``out``.

    Parameters
    ----------
    t, u, v, items : (M,)
        Pair results and items, the pairs of one ray contiguous.
    which : (M,) int
        Group (ray) of each pair, ``0 .. Q-1``.
    offs : (Q,) int
        First pair of each group.
    g_q : (Q,) int
        Ray (index into the query's rays) of each group.
    out : QueryOutput

    Returns
    -------
    seg : (W,) int
        Groups whose ray got a closer hit; ``out.best_t[g_q[seg]]`` holds it.

    Items are sorted within each group, so the first pair at a ray's smallest
    ``t`` has the lowest item (the tie rule of :func:`reduce_nearest`).
    """
    leaf_t = np.minimum.reduceat(t, offs)
    at_min = np.flatnonzero((t == leaf_t[which]) & (t < np.inf))
    if not len(at_min):
        return at_min
    seg = which[at_min]
    first = np.ones(len(seg), dtype=bool)
    first[1:] = seg[1:] != seg[:-1]
    win = at_min[first]
    seg = seg[first]
    r = g_q[seg]
    wt, wi = t[win], items[win]
    best_t, best_item = out.best_t[r], out.best_item[r]
    better = (wt < best_t) | ((wt == best_t) & (wi < best_item))
    win, r, seg = win[better], r[better], seg[better]
    out.best_t[r], out.best_item[r] = t[win], items[win]
    out.best_u[r], out.best_v[r] = u[win], v[win]
    return seg


def expand_pairs(starts: NDArray, counts: NDArray, item_list: NDArray):
    """Pairs of groups with item ranges: ``item_list[starts[g] : starts[g] + counts[g]]``.

    Returns
    -------
    which : (M,) int64
        Group of each pair (groups contiguous).
    offs : (G,) int64
        First pair of each group.
    items : (M,) int64
    """
    total = int(counts.sum())
    offs = np.cumsum(counts) - counts
    which = np.repeat(np.arange(len(counts)), counts)
    items = item_list[np.arange(total) - offs[which] + starts[which]]
    return which, offs, items


def concat_pairs(parts):
    """Concatenate lists of ``(ray_idx, item, t, u, v)`` tuples."""
    if not parts:
        empty_i = np.zeros(0, dtype=np.int64)
        empty_f = np.zeros(0)
        return empty_i, empty_i.copy(), empty_f, empty_f.copy(), empty_f.copy()
    return tuple(np.concatenate(col) for col in zip(*parts))


def unique_pairs(ray_idx: NDArray, item: NDArray):
    """Distinct ``(ray_idx, item)`` pairs, sorted by ray then item."""
    if len(ray_idx) == 0:
        return ray_idx, item
    key = ray_idx * (int(item.max()) + 1) + item
    key = np.unique(key)
    width = int(item.max()) + 1
    return key // width, key % width
