"""Bounding volume hierarchy with a binned SAH, built level by level (lecture §15).

Build: all the nodes of one tree level are split at once, in four named steps
(:func:`build_tree`):

1. **binning** (:func:`_bin_items`, :func:`_bin_boxes`): each node's items'
   centroids go into ``BVH_BINS`` bins along the node's longest centroid axis;
   per (bin, node) the item count and box come from ``bincount`` and
   ``np.minimum.at``/``np.maximum.at`` over all items of the level;
2. **split choice** (:func:`_choose_split`): prefix and suffix scans over the
   bins give, for every split position, the surface area heuristic (SAH) cost
   ``N_left * Area_left + N_right * Area_right``; each node takes its cheapest;
3. **partition** (:func:`_partition`): each node's items are partitioned
   stably by counting, left side first;
4. **node emission** (:func:`_emit_level`): the level's node columns, its
   leaves (children of at most ``BVH_LEAF_SIZE`` items) and the next level's
   open nodes.

There is no Python loop over nodes or items, only over levels.

The tree is flat (see :mod:`rtcore.accel._tree`): each inner node's column
holds its two children's boxes (float32, rounded outward) and ids, so one
gather per traversal step serves both child tests.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ._slab import column_reduce, margin, to_float32_outward, widen
from ._tree import BoxTree, TreeQueries

K = 2


class BVH(TreeQueries):
    """Binned-SAH bounding volume hierarchy over item boxes.

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes.
    leaf_size : int, optional
        Largest leaf (default ``tolerances.BVH_LEAF_SIZE``).
    bins : int, optional
        SAH bins per node (default ``tolerances.BVH_BINS``).
    """

    name = "bvh"

    def __init__(self, lo: NDArray, hi: NDArray, leaf_size: int | None = None, bins: int | None = None):
        self.count = len(lo)
        self.tree = build_tree(
            lo, hi,
            tolerances.BVH_LEAF_SIZE if leaf_size is None else leaf_size,
            tolerances.BVH_BINS if bins is None else bins,
        )


class _Frame(NamedTuple):
    """The items' widened boxes and the boxes around them, float64."""

    wlo: NDArray  # (P, 3) widened item boxes
    whi: NDArray
    root_lo: NDArray  # (3,) box around every item (±inf if one is unbounded)
    root_hi: NDArray
    finite_lo: NDArray  # (3,) box around the items' finite parts
    finite_hi: NDArray
    center: NDArray  # (3,) origin of the float32 coordinates
    unbounded: bool  # some item box is infinite


class _Level(NamedTuple):
    """The open nodes of one level, their items' build records node after node."""

    rec: NDArray  # (7, Pa) float32: lo (3), hi (3), item index (int32 bits)
    start: NDArray  # (M,) int64 first record of each node
    count: NDArray  # (M,) int64 items of each node
    nid: NDArray  # (M,) int64 inner-node id of each node


class _Emitted:
    """What the build has emitted so far: node columns per level, and the leaves."""

    def __init__(self):
        self.records = []  # (node ids, (14, M) columns) per level
        self.leaf_start, self.leaf_count, self.leaf_items = [], [], []
        self.n_inner = 1  # ids given so far (the root is 0)
        self.n_leaves = 0
        self.n_leaf_items = 0


def build_tree(lo: NDArray, hi: NDArray, leaf_size: int, bins: int) -> BoxTree:
    """Build the flat binary tree (see the module docstring).

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes.
    leaf_size, bins : int

    Returns
    -------
    BoxTree

    Notes
    -----
    The build works on float32 item records ``(7, P)`` (box corners relative
    to the scene centre, widened and rounded outward, and the item index),
    kept physically in node order: each level gathers them once with
    ``np.take``. Node boxes are unions of these records, so they hold every
    item exactly as the traversal's float32 test needs.
    """
    frame = _frame(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    P = len(frame.wlo)
    if P <= leaf_size:
        return _single_leaf(frame, P)
    # Finite part of the scene, for SAH areas and centroids of unbounded items
    clamp = None
    if frame.unbounded:
        clamp = ((frame.finite_lo - frame.center).astype(np.float32),
                 (frame.finite_hi - frame.center).astype(np.float32))
    level = _Level(_item_records(frame), np.zeros(1, np.int64), np.full(1, P, np.int64),
                   np.zeros(1, np.int64))
    emitted = _Emitted()
    depth = 0
    while len(level.start):
        depth += 1
        M = len(level.start)
        # Fewer bins where the level's nodes are small (the split barely changes)
        level_bins = bins if level.rec.shape[1] >= tolerances.BVH_SMALL_NODE_ITEMS * M else max(2, bins // 2)
        key, node_of = _bin_items(level, level_bins, clamp)
        counts, blo, bhi = _bin_boxes(key, level.rec, M, level_bins)
        split, n_left, boxes = _choose_split(counts, blo, bhi, level.count, clamp)
        perm = _partition(key, split, level.start, n_left, node_of, M)
        level = _emit_level(emitted, level, n_left, boxes, perm, leaf_size, P)
    tree = BoxTree(
        _assemble(emitted), 0,
        np.concatenate(emitted.leaf_start).astype(np.int64),
        np.concatenate(emitted.leaf_count).astype(np.int64),
        np.concatenate(emitted.leaf_items).astype(np.int64),
        frame.center, frame.root_lo, frame.root_hi, frame.wlo, frame.whi, K,
    )
    tree.depth = depth + 1
    return tree


def _frame(lo: NDArray, hi: NDArray) -> _Frame:
    """Widened item boxes, the box around them and its finite part, the centre."""
    wlo, whi = widen(lo, hi, margin(lo, hi))
    if len(lo) == 0:
        zero = np.zeros(3)
        return _Frame(wlo, whi, zero, zero, zero, zero, zero, False)
    root_lo = column_reduce(wlo, np.minimum)
    root_hi = column_reduce(whi, np.maximum)
    fin = np.isfinite(wlo) & np.isfinite(whi)
    if fin.all():
        finite_lo, finite_hi = root_lo.copy(), root_hi.copy()
    else:
        finite_lo = column_reduce(np.where(fin, wlo, np.inf), np.minimum)
        finite_hi = column_reduce(np.where(fin, whi, -np.inf), np.maximum)
    finite_lo = np.where(np.isfinite(finite_lo), finite_lo, 0.0)
    finite_hi = np.where(np.isfinite(finite_hi), finite_hi, 0.0)
    center = 0.5 * (finite_lo + finite_hi)
    return _Frame(wlo, whi, root_lo, root_hi, finite_lo, finite_hi, center, not fin.all())


def _single_leaf(frame: _Frame, P: int) -> BoxTree:
    """A tree that is one leaf of every item (no inner node; none at all for ``P = 0``)."""
    nodes = np.zeros((7 * K, 0), np.float32)
    if P == 0:
        empty = np.zeros(0, dtype=np.int64)
        return BoxTree(nodes, -1, empty, empty, empty, frame.center, frame.root_lo, frame.root_hi,
                       frame.wlo, frame.whi, K)
    return BoxTree(nodes, -1, np.zeros(1, np.int64), np.full(1, P, np.int64),
                   np.arange(P, dtype=np.int64), frame.center, frame.root_lo, frame.root_hi,
                   frame.wlo, frame.whi, K)


def _item_records(frame: _Frame) -> NDArray:
    """(7, P) float32 build records: lo, hi relative to the centre (rounded outward),
    and the item's index as int32 bits."""
    P = len(frame.wlo)
    rec = np.empty((7, P), dtype=np.float32)
    l32, h32 = to_float32_outward(frame.wlo - frame.center, frame.whi - frame.center)
    rec[0:3], rec[3:6] = l32.T, h32.T
    rec[6] = np.arange(P, dtype=np.int32).view(np.float32)
    return rec


def _bin_items(level: _Level, bins: int, clamp):
    """Binning, step 1: the bin of every item along its node's longest centroid axis.

    Returns
    -------
    key : (Pa,) int64
        ``bin * M + node``: bin-major, so scans over bins run along contiguous nodes.
    node_of : (Pa,) int64
        Node (``0 .. M-1``) of each item.
    """
    rec, nstart, ncount = level.rec, level.start, level.count
    M, Pa = len(nstart), rec.shape[1]
    node_of = np.repeat(np.arange(M), ncount)
    # Longest axis of each node's centroid box (twice the centroids: the bins are the same)
    c = rec[0:3] + rec[3:6]  # (3, Pa)
    if clamp is not None:
        with np.errstate(invalid="ignore"):
            c = np.minimum(np.maximum(c, 2 * clamp[0][:, None]), 2 * clamp[1][:, None])
    cmin = np.minimum.reduceat(c, nstart, axis=1)  # (3, M)
    cmax = np.maximum.reduceat(c, nstart, axis=1)
    ext = cmax - cmin
    axis = np.argmax(ext, axis=0)
    rows = np.arange(M)
    span = ext[axis, rows]
    low = cmin[axis, rows]
    ax = axis.astype(np.int8)[node_of]
    c_ax = np.where(ax == 0, c[0], np.where(ax == 1, c[1], c[2]))
    # Bin of each item (by rank where all centroids coincide)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        scale = np.where(span > 0, np.float32(bins) / span, np.float32(0.0)).astype(np.float32)
        bf = c_ax - low[node_of]
        bf *= scale[node_of]
    np.clip(bf, 0, bins - 1, out=bf)
    b = bf.astype(np.int64)
    flat_node = span <= 0
    if flat_node.any():
        flat = flat_node[node_of]
        rank = np.arange(Pa) - nstart[node_of]
        b[flat] = np.minimum((rank[flat] * bins) // ncount[node_of][flat], bins - 1)
    return b * M + node_of, node_of


def _bin_boxes(key: NDArray, rec: NDArray, M: int, bins: int):
    """Binning, step 2: count ``(bins, M)`` and box ``(3, bins, M)`` of every (bin, node)."""
    cnt = np.bincount(key, minlength=M * bins).reshape(bins, M)
    blo = np.full((3, M * bins), np.inf, dtype=np.float32)
    bhi = np.full((3, M * bins), -np.inf, dtype=np.float32)
    for k in range(3):
        np.minimum.at(blo[k], key, rec[k])
        np.maximum.at(bhi[k], key, rec[3 + k])
    return cnt, blo.reshape(3, bins, M), bhi.reshape(3, bins, M)


def _choose_split(cnt, blo, bhi, ncount, clamp):
    """Split choice: the cheapest SAH split of every node, from prefix/suffix scans over bins.

    Returns
    -------
    split : (M,) int64
        Each node splits after bin ``split``.
    n_left : (M,) int64
        Items on the left side.
    boxes : tuple of four (3, M) float32
        ``lo_l, hi_l, lo_r, hi_r``: the children's boxes, unions of the bins on
        each side (exact in float32).
    """
    rows = np.arange(cnt.shape[1])
    pre_lo, pre_hi = _scan(blo, np.minimum), _scan(bhi, np.maximum)
    suf_lo, suf_hi = _scan(blo, np.minimum, True), _scan(bhi, np.maximum, True)
    left_n = _scan(cnt[None], np.add)[0, :-1]
    right_n = ncount[None, :] - left_n
    if clamp is not None:  # areas of the boxes' finite parts
        lim = (clamp[0][:, None, None], clamp[1][:, None, None])
        left_area = _area(np.clip(pre_lo[:, :-1], *lim), np.clip(pre_hi[:, :-1], *lim))
        right_area = _area(np.clip(suf_lo[:, 1:], *lim), np.clip(suf_hi[:, 1:], *lim))
    else:
        left_area = _area(pre_lo[:, :-1], pre_hi[:, :-1])
        right_area = _area(suf_lo[:, 1:], suf_hi[:, 1:])
    cost = left_n * left_area + right_n * right_area
    cost = np.where((left_n > 0) & (right_n > 0), cost, np.inf)
    split = np.argmin(cost, axis=0)
    boxes = (pre_lo[:, split, rows], pre_hi[:, split, rows],
             suf_lo[:, split + 1, rows], suf_hi[:, split + 1, rows])
    return split, left_n[split, rows], boxes


def _partition(key, split, nstart, n_left, node_of, M: int) -> NDArray:
    """Partition: (Pa,) int64 permutation putting each node's left items first, stably.

    New position: a left item at ``i - rights before i in the node``, a right
    item at ``nstart + n_left + rights before i in the node``; one per-node
    table gather.
    """
    Pa = len(key)
    right = key > (split * M + np.arange(M))[node_of]
    r_cum = np.cumsum(right) - right  # rights before each item
    r0 = r_cum[nstart]  # ... before each node
    table = np.concatenate((r0, nstart + n_left - r0))
    idx = np.arange(Pa)
    newpos = np.where(right, r_cum, idx - r_cum)
    newpos += table[node_of + right * M]
    perm = np.empty(Pa, dtype=np.int64)
    perm[newpos] = idx
    return perm


def _emit_level(emitted: _Emitted, level: _Level, n_left, boxes, perm, leaf_size: int, P: int) -> _Level:
    """Node emission: the level's node columns and leaves into ``emitted``; returns the
    next level's open nodes (their records gathered once, in the new order)."""
    M = len(level.start)
    lo_l, hi_l, lo_r, hi_r = boxes
    # Children: 2M of them in position order (left, right of node 0, ...)
    ccount = np.stack((n_left, level.count - n_left), axis=1).ravel()
    is_leaf = ccount <= leaf_size
    leaf_rank = np.cumsum(is_leaf) - is_leaf
    inner_rank = np.cumsum(~is_leaf) - ~is_leaf
    child_id = np.where(is_leaf, -1 - (emitted.n_leaves + leaf_rank), emitted.n_inner + inner_rank)

    # Node columns of this level
    col = np.empty((7 * K, M), dtype=np.float32)
    for a in range(3):
        col[4 * a] = lo_l[a]
        col[4 * a + 1] = lo_r[a]
        col[4 * a + 2] = hi_l[a]
        col[4 * a + 3] = hi_r[a]
    col[6 * K :] = child_id.reshape(M, 2).T.astype(np.int32).view(np.float32)
    emitted.records.append((level.nid, col))

    # Leaves: their items (sorted within each leaf: the lowest item wins ties first)
    lc = ccount[is_leaf]
    if len(lc):
        in_leaf = np.repeat(is_leaf, ccount)  # children are contiguous in the new order
        emitted.leaf_items.append(_sorted_within(_items(level.rec, perm[in_leaf]), lc, P))
    emitted.leaf_count.append(lc)
    emitted.leaf_start.append(emitted.n_leaf_items + np.cumsum(lc) - lc)
    emitted.n_leaf_items += int(lc.sum())
    emitted.n_leaves += int(is_leaf.sum())
    emitted.n_inner += int((~is_leaf).sum())

    # Open nodes of the next level: their items' records, gathered once
    inner = ~is_leaf
    keep = perm if inner.all() else perm[np.repeat(inner, ccount)]
    count = ccount[inner]
    return _Level(np.take(level.rec, keep, axis=1), np.cumsum(count) - count, count, child_id[inner])


def _assemble(emitted: _Emitted) -> NDArray:
    """(14, n_inner) float32: every level's node columns at their ids."""
    nodes = np.empty((7 * K, emitted.n_inner), dtype=np.float32)
    for ids_level, col in emitted.records:
        nodes[:, ids_level] = col
    return nodes


def _scan(a: NDArray, op, reverse: bool = False) -> NDArray:
    """Inclusive scan of ``a`` ``(R, bins, M)`` along the bins with ``op`` (prefix, or
    suffix if ``reverse``): a loop over the bins on contiguous rows, several times
    faster than ``op.accumulate`` along a middle axis."""
    out = np.empty_like(a)
    n = a.shape[1]
    order = range(n - 1, -1, -1) if reverse else range(n)
    prev = None
    for i in order:
        if prev is None:
            out[:, i] = a[:, i]
        else:
            op(out[:, prev], a[:, i], out=out[:, i])
        prev = i
    return out


def _items(rec: NDArray, pos: NDArray) -> NDArray:
    """(M,) int64 item indices of the build records ``rec[:, pos]``."""
    return rec[6].view(np.int32)[pos].astype(np.int64)


def _sorted_within(items: NDArray, counts: NDArray, P: int) -> NDArray:
    """``items`` grouped by ``counts``, sorted ascending within each group."""
    seg = np.repeat(np.arange(len(counts), dtype=np.int64), counts)
    return np.sort(seg * P + items) - seg * P


def _area(lo: NDArray, hi: NDArray) -> NDArray:
    """Surface area of boxes given as ``(3, ...)`` corners (0 for empty boxes)."""
    with np.errstate(invalid="ignore"):
        d = np.maximum(hi - lo, 0.0)
    return 2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
