"""Octree: a voxel tree of the lecture's §15, built level by level.

The box around all items is the root cell. Every cell of a level with more
than ``OCTREE_LEAF_SIZE`` items (and above ``OCTREE_MAX_DEPTH``) is split at
its centre into 8 octants, all such cells at once: each (cell, item) pair
becomes one pair per octant that the item's widened box overlaps (an item may
sit in several cells), and the pairs are regrouped by child with one stable
sort. Empty octants are absent; the others become leaves or the next level's
cells.

The tree is stored as a flat 8-wide :class:`~rtcore.accel._tree.BoxTree` and
traversed as the BVH is: per-ray stacks, nearest octant first, culling by the
closest hit so far. Because items are listed in every cell they overlap, a hit
may be found again in a later cell (same item, same ``t``); the all-hits
answer is deduplicated.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ._slab import margin, to_float32_outward, widen
from ._tree import BoxTree, TreeQueries

K = 8


class Octree(TreeQueries):
    """Octree over item boxes.

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes.
    leaf_size, max_depth : int, optional
        Defaults ``tolerances.OCTREE_LEAF_SIZE``, ``tolerances.OCTREE_MAX_DEPTH``.
    """

    name = "octree"

    def __init__(self, lo: NDArray, hi: NDArray, leaf_size: int | None = None,
                 max_depth: int | None = None):
        self.count = len(lo)
        self.tree = build_octree(
            lo, hi,
            tolerances.OCTREE_LEAF_SIZE if leaf_size is None else leaf_size,
            tolerances.OCTREE_MAX_DEPTH if max_depth is None else max_depth,
        )


def build_octree(lo: NDArray, hi: NDArray, leaf_size: int, max_depth: int) -> BoxTree:
    """Build the flat 8-wide tree (see the module docstring).

    Each level runs two named steps: :func:`_split_pairs` (every (cell, item)
    pair into the octants the item overlaps, regrouped by child) and
    :func:`_emit_level` (node columns, leaves, the next level's cells).

    Parameters
    ----------
    lo, hi : (P, 3) float64
    leaf_size, max_depth : int

    Returns
    -------
    BoxTree
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    P = len(lo)
    wlo, whi = widen(lo, hi, margin(lo, hi))
    empty = np.zeros(0, dtype=np.int64)
    if P == 0:
        return BoxTree(np.zeros((7 * K, 0), np.float32), -1, empty, empty, empty, np.zeros(3),
                       np.zeros(3), np.zeros(3), wlo, whi, K, dedupe=True)
    root_lo = wlo.min(axis=0)
    root_hi = whi.max(axis=0)
    # Cells are cut within the finite part of the scene (unbounded items sit in every cell)
    fin = np.isfinite(wlo) & np.isfinite(whi)
    box_lo = np.where(fin, wlo, np.inf).min(axis=0)
    box_hi = np.where(fin, whi, -np.inf).max(axis=0)
    box_lo = np.where(np.isfinite(box_lo), box_lo, 0.0)
    box_hi = np.where(np.isfinite(box_hi), box_hi, 0.0)
    center = 0.5 * (box_lo + box_hi)
    if P <= leaf_size or max_depth <= 0:
        return BoxTree(np.zeros((7 * K, 0), np.float32), -1, np.zeros(1, np.int64),
                       np.full(1, P, np.int64), np.arange(P, dtype=np.int64), center,
                       root_lo, root_hi, wlo, whi, K, dedupe=True)

    # Open cells of the level and their (cell, item) pairs, grouped by cell
    cells = _Cells(box_lo[None, :].copy(), box_hi[None, :].copy(), np.zeros(P, dtype=np.int64),
                   np.arange(P, dtype=np.int64))
    emitted = _Emitted()
    level = 0
    while len(cells.lo):
        level += 1
        split = _split_pairs(cells, wlo, whi)
        cells = _emit_level(emitted, cells, split, center, level, leaf_size, max_depth)

    tree = BoxTree(
        np.concatenate(emitted.records, axis=1), 0,
        np.concatenate(emitted.leaf_start).astype(np.int64),
        np.concatenate(emitted.leaf_count).astype(np.int64),
        np.concatenate(emitted.leaf_items).astype(np.int64),
        center, root_lo, root_hi, wlo, whi, K, dedupe=True,
    )
    tree.depth = level + 1
    return tree


#: Octant bits ``(3, 8)``: octant ``o`` takes the high half of axis ``a`` where ``bits[a, o]``.
_BITS = np.stack([(np.arange(8) >> a) & 1 for a in range(3)])


class _Cells(NamedTuple):
    """The open cells of one level and their (cell, item) pairs, grouped by cell."""

    lo: NDArray  # (M, 3) float64
    hi: NDArray
    pair_cell: NDArray  # (Q,) int64
    pair_item: NDArray  # (Q,) int64


class _Split(NamedTuple):
    """The level's cells cut into octants: child keys ``cell * 8 + octant``."""

    child: NDArray  # (Q',) int64 child key of each new pair, grouped by child
    item: NDArray  # (Q',) int64 its item (ascending within a child)
    ccount: NDArray  # (8M,) int64 items of each child
    olo: NDArray  # (8M, 3) float64 octant boxes
    ohi: NDArray


class _Emitted:
    """Node columns per level and the leaves emitted so far."""

    def __init__(self):
        self.records = []
        self.leaf_start, self.leaf_count, self.leaf_items = [], [], []
        self.n_inner = 1
        self.n_leaves = 0
        self.n_leaf_items = 0


def _split_pairs(cells: _Cells, wlo: NDArray, whi: NDArray) -> _Split:
    """Every (cell, item) pair becomes one pair per octant the item's widened box
    overlaps (low half if ``lo <= mid``, high half if ``hi >= mid``), regrouped by
    child with one stable sort."""
    M = len(cells.lo)
    mid = 0.5 * (cells.lo + cells.hi)
    ilo, ihi = wlo[cells.pair_item], whi[cells.pair_item]
    m = mid[cells.pair_cell]
    low_ok = ilo <= m  # (Q, 3)
    high_ok = ihi >= m
    ok = np.ones((len(cells.pair_item), 8), dtype=bool)
    for a in range(3):
        ok &= np.where(_BITS[a][None, :] == 1, high_ok[:, a : a + 1], low_ok[:, a : a + 1])
    q_idx, o_idx = np.nonzero(ok)
    child = cells.pair_cell[q_idx] * 8 + o_idx  # child key of each new pair
    item = cells.pair_item[q_idx]
    order = np.argsort(child, kind="stable")  # items stay ascending within a child
    child, item = child[order], item[order]
    ccount = np.bincount(child, minlength=8 * M)
    # Octant boxes
    b = _BITS.T[None, :, :]  # (1, 8, 3)
    olo = np.where(b == 1, mid[:, None, :], cells.lo[:, None, :]).reshape(-1, 3)
    ohi = np.where(b == 1, cells.hi[:, None, :], mid[:, None, :]).reshape(-1, 3)
    return _Split(child, item, ccount, olo, ohi)


def _emit_level(emitted: _Emitted, cells: _Cells, split: _Split, center, level: int, leaf_size: int,
                max_depth: int) -> _Cells:
    """Node emission: the level's node columns and leaves into ``emitted``; returns the
    next level's cells and pairs."""
    M = len(cells.lo)
    child, item, ccount = split.child, split.item, split.ccount
    present = ccount > 0
    # A child stops when small, at the depth limit, or when the split did not
    # separate its items (it kept most of its parent's: splitting further only copies)
    parent_count = np.repeat(np.bincount(cells.pair_cell, minlength=M), 8)
    stuck = ccount > tolerances.OCTREE_SPLIT_GAIN * parent_count
    is_leaf = present & ((ccount <= leaf_size) | (level >= max_depth) | stuck)
    is_inner = present & ~is_leaf
    leaf_rank = np.cumsum(is_leaf) - is_leaf
    inner_rank = np.cumsum(is_inner) - is_inner
    child_id = np.where(is_leaf, -1 - (emitted.n_leaves + leaf_rank),
                        np.where(is_inner, emitted.n_inner + inner_rank, -1))
    # Node columns: absent octants get NaN boxes (never entered)
    rec = np.full((7 * K, M), np.nan, dtype=np.float32)
    for a in range(3):
        l32, h32 = to_float32_outward(split.olo[:, a] - center[a], split.ohi[:, a] - center[a])
        l32 = np.where(present, l32, np.nan).reshape(M, 8).T
        h32 = np.where(present, h32, np.nan).reshape(M, 8).T
        rec[2 * K * a : 2 * K * a + K] = l32
        rec[2 * K * a + K : 2 * K * (a + 1)] = h32
    rec[6 * K :] = child_id.reshape(M, 8).T.astype(np.int32).view(np.float32)
    emitted.records.append(rec)
    # Leaves and their items
    emitted.leaf_items.append(item[is_leaf[child]])
    lc = ccount[is_leaf]
    emitted.leaf_count.append(lc)
    emitted.leaf_start.append(emitted.n_leaf_items + np.cumsum(lc) - lc)
    emitted.n_leaf_items += int(lc.sum())
    emitted.n_leaves += int(is_leaf.sum())
    emitted.n_inner += int(is_inner.sum())
    # Next level
    inner_keys = np.flatnonzero(is_inner)
    remap = np.full(8 * M, -1, dtype=np.int64)
    remap[inner_keys] = np.arange(len(inner_keys))
    keep = is_inner[child]
    return _Cells(split.olo[inner_keys], split.ohi[inner_keys], remap[child[keep]], item[keep])
