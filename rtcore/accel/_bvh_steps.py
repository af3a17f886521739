"""The steps of one level of the BVH build (:func:`rtcore.accel.bvh.build_tree`).

A level is every open node of one tree depth; its items' build records sit
node after node (``start``, ``count``), in no particular order inside a node.
One level is split in four steps, with no Python loop over nodes or items:

1. **binning** (:func:`bin_items`, :func:`binned_positions`, :func:`bin_boxes`):
   every item gets the bin of its centroid along its node's longest centroid
   axis; the count and box of every (bin, node) come from ``bincount`` and
   ``ufunc.at`` over the items of small nodes and a fixed-size sample of the
   items of big ones (``BVH_SAMPLE``: the SAH cost of a node of a million items
   is estimated as well from a thousand of them);
2. **split choice** (:func:`choose_split`): prefix and suffix scans over the
   bins give the surface area heuristic cost of every split position;
3. **partition** (:func:`partition`): every item goes right if its bin is past
   its node's split (or, where that leaves a side empty, by rank: the upper
   half); one stable sort of these flags puts the left children of every node
   first, then the right ones, so every child's items are contiguous;
4. **emission** (:func:`emit_level`): child boxes as exact unions of their
   items' records (``reduceat``), the node columns, the leaves, and the next
   level's records (one gather per row).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

K = 2


class Level(NamedTuple):
    """The open nodes of one level, their items' build records node after node."""

    rec: NDArray  # (7, Pa) float32: lo (3), hi (3), item index (int32 bits)
    start: NDArray  # (M,) int64 first record of each node
    count: NDArray  # (M,) int64 items of each node
    nid: NDArray  # (M,) int64 inner-node id of each node


class Emitted:
    """What the build has emitted so far: node columns per level, and the leaves."""

    def __init__(self):
        self.records = []  # (node ids, (14, M) columns) per level
        self.leaf_start, self.leaf_count, self.leaf_items = [], [], []
        self.n_inner = 1  # ids given so far (the root is 0)
        self.n_leaves = 0
        self.n_leaf_items = 0


def centroids(rec: NDArray, clamp) -> NDArray:
    """(3, Pa) float32: twice the items' box centres (clamped to the scene's finite part)."""
    c = rec[0:3] + rec[3:6]
    if clamp is not None:
        with np.errstate(invalid="ignore"):
            c = np.minimum(np.maximum(c, 2 * clamp[0][:, None]), 2 * clamp[1][:, None])
    return c


def bin_frames(c: NDArray, start: NDArray, bins: int):
    """Each node's binning frame: its longest centroid axis and the affine map to bins.

    Returns
    -------
    axis : (M,) int8
    low, scale : (M,) float32
        The bin of a centroid ``x`` on ``axis`` is ``(x - low) * scale``, clipped to
        ``0 .. bins-1`` and truncated (``scale = 0`` where the centroids coincide).
    """
    cmin = np.stack([np.minimum.reduceat(c[a], start) for a in range(3)])  # (3, M)
    cmax = np.stack([np.maximum.reduceat(c[a], start) for a in range(3)])
    ext = cmax - cmin
    axis = np.argmax(ext, axis=0)
    rows = np.arange(len(start))
    span = ext[axis, rows]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        scale = np.where(span > 0, np.float32(bins) / span, np.float32(0.0)).astype(np.float32)
    return axis.astype(np.int8), cmin[axis, rows], scale


def bin_offsets(c: NDArray, axis: NDArray, low: NDArray, scale: NDArray) -> NDArray:
    """(Pa,) float32 ``(x - low) * scale`` of every item's centroid ``x`` on its node's axis,
    given per item (``axis``, ``low``, ``scale`` each ``(Pa,)``)."""
    x = np.where(axis == 0, c[0], np.where(axis == 1, c[1], c[2]))
    with np.errstate(invalid="ignore", over="ignore"):
        x -= low
        x *= scale
    return x


def bin_items(level: Level, bins: int, clamp) -> NDArray:
    """Binning, step 1: (Pa,) int32 bin ``0 .. bins-1`` of every item along its node's
    longest centroid axis (all 0 in a node whose centroids coincide)."""
    c = centroids(level.rec, clamp)
    axis, low, scale = bin_frames(c, level.start, bins)
    n = level.count
    x = bin_offsets(c, np.repeat(axis, n), np.repeat(low, n), np.repeat(scale, n))
    np.clip(x, 0, bins - 1, out=x)
    return x.astype(np.int32)


def binned_positions(level: Level, sample: int, jitter: NDArray) -> NDArray | None:
    """Binning, step 2: positions of the items that are binned, ``None`` for all of them.

    Nodes of more than ``sample`` items are binned on ``sample`` of them, spread
    evenly over the node (stratified, a fixed ``jitter`` ``(sample,)`` in
    ``[0, 1)`` within each stratum); smaller nodes on all their items.
    """
    big = level.count > sample
    if not big.any():
        return None
    # Stratified sample of each big node
    strata = (np.arange(sample) + jitter) / sample  # (S,) in [0, 1)
    picked = level.start[big, None] + (strata[None, :] * level.count[big, None]).astype(np.int64)
    if big.all():
        return picked.ravel()
    return np.concatenate((np.flatnonzero(np.repeat(~big, level.count)), picked.ravel()))


def bin_boxes(b: NDArray, level: Level, pos: NDArray | None, bins: int):
    """Binning, step 3: count ``(bins, M)`` and box ``(3, bins, M)`` of every (bin, node),
    over the binned items ``pos`` (all if ``None``)."""
    M = len(level.start)
    key = np.repeat(np.arange(M, dtype=np.int64) * bins, level.count)  # node-major (local)
    key += b
    rows = level.rec
    if pos is not None:
        key = key[pos]
        rows = [level.rec[k][pos] for k in range(6)]
    cnt = np.bincount(key, minlength=M * bins).reshape(M, bins).T
    blo = np.full((3, M * bins), np.inf, dtype=np.float32)
    bhi = np.full((3, M * bins), -np.inf, dtype=np.float32)
    for k in range(3):
        np.minimum.at(blo[k], key, rows[k])
        np.maximum.at(bhi[k], key, rows[3 + k])
    # bin-major, for scans along contiguous rows
    blo = blo.reshape(3, M, bins).transpose(0, 2, 1).copy()
    bhi = bhi.reshape(3, M, bins).transpose(0, 2, 1).copy()
    return np.ascontiguousarray(cnt), blo, bhi


def choose_split(cnt: NDArray, blo: NDArray, bhi: NDArray, clamp):
    """Split choice: each node's cheapest SAH split, from prefix/suffix scans over the
    bins; cost ``N_left * Area_left + N_right * Area_right``.

    Returns
    -------
    split : (M,) int32
        Each node splits after bin ``split``.
    n_right : (M,) int64
        Binned items on the right side.
    boxes : (6, 2M) float32
        The children's boxes as unions of the binned items (lo 3, hi 3; left
        children, then right ones): exact where every item was binned.
    """
    pre_lo, pre_hi = _scan(blo, np.minimum), _scan(bhi, np.maximum)
    suf_lo, suf_hi = _scan(blo, np.minimum, True), _scan(bhi, np.maximum, True)
    left_n = _scan(cnt[None], np.add)[0, :-1]
    right_n = cnt.sum(axis=0)[None, :] - left_n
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
    rows = np.arange(len(split))
    boxes = np.concatenate((np.concatenate((pre_lo[:, split, rows], suf_lo[:, split + 1, rows]), axis=1),
                            np.concatenate((pre_hi[:, split, rows], suf_hi[:, split + 1, rows]), axis=1)))
    return split.astype(np.int32), right_n[split, rows], boxes


def partition(b: NDArray, split: NDArray, level: Level, n_right: NDArray | None):
    """Partition: every node's items into a left and a right child.

    ``n_right`` ``(M,)``: the right side's items if known (every item binned), else
    ``None`` (counted here).

    Returns
    -------
    perm : (Pa,) int64
        The items in their new order: the left children of every node (node
        after node), then the right children; stable.
    n_left, n_right : (M,) int64
        Items of each node's children, both ``>= 1``.
    by_rank : (M,) bool
        Nodes split by rank (their sides by bins would leave one empty).
    """
    right = b > np.repeat(split, level.count)
    if n_right is None:
        n_right = np.add.reduceat(right.view(np.uint8), level.start, dtype=np.int64)
    # A side left empty (coinciding centroids, or a sample that missed): split by rank
    by_rank = (n_right == 0) | (n_right == level.count)
    if by_rank.any():
        node_of = np.repeat(np.arange(len(level.count)), level.count)
        items = np.flatnonzero(by_rank[node_of])
        node = node_of[items]
        right[items] = items - level.start[node] >= level.count[node] // 2
        n_right = np.where(by_rank, level.count - level.count // 2, n_right)
    return np.argsort(right, kind="stable"), level.count - n_right, n_right, by_rank


def emit_level(emitted: Emitted, level: Level, perm: NDArray, n_left: NDArray, n_right: NDArray,
               boxes: NDArray | None, leaf_size: int, P: int) -> Level:
    """Node emission: the level's node columns and leaves into ``emitted``; returns the
    next level's open nodes (their records gathered once, in the new order).

    Children are in ``perm``'s order: the left child of every node, then the right
    ones. ``boxes`` ``(6, 2M)``: their boxes if known exactly (from the bins), else
    ``None`` (unions of their records, here).
    """
    M = len(level.start)
    ccount = np.concatenate((n_left, n_right))  # (2M,) children in record order
    is_leaf = ccount <= leaf_size
    inner = ~is_leaf
    # Children in the order of their parents' ids (left, right): the ids' order
    by_id = np.argsort(np.concatenate((2 * level.nid, 2 * level.nid + 1)))
    child_id = _child_ids(emitted, is_leaf, by_id)
    # Records of the children: leaves' (their boxes, or only their items) and inner nodes'
    if is_leaf.any():
        in_leaf = np.repeat(is_leaf, ccount)
        leaf_rec = gather(level.rec, perm[in_leaf], 0 if boxes is None else 6)
        _emit_leaves(emitted, leaf_rec[6], ccount[is_leaf], np.argsort(-1 - child_id[is_leaf]), P)
        perm = perm[~in_leaf]
    next_rec = gather(level.rec, perm)
    # Child boxes: exact unions of their items' records
    if boxes is None:
        boxes = np.empty((6, 2 * M), dtype=np.float32)
        if inner.any():
            boxes[:, inner] = unions(next_rec, ccount[inner])
        if is_leaf.any():
            boxes[:, is_leaf] = unions(leaf_rec, ccount[is_leaf])
    # Node columns of this level: per axis lo_l, lo_r, hi_l, hi_r, then the child ids
    col = np.empty((7 * K, M), dtype=np.float32)
    for a in range(3):
        col[4 * a], col[4 * a + 1] = boxes[a, :M], boxes[a, M:]
        col[4 * a + 2], col[4 * a + 3] = boxes[3 + a, :M], boxes[3 + a, M:]
    col[6 * K :] = child_id.reshape(2, M).astype(np.int32).view(np.float32)
    emitted.records.append((level.nid, col))
    count = ccount[inner]
    return Level(next_rec, np.cumsum(count) - count, count, child_id[inner])


def _child_ids(emitted: Emitted, is_leaf: NDArray, by_id: NDArray) -> NDArray:
    """(2M,) ids of the children (in record order), given in ``by_id`` in the order of
    their parents' ids: inner nodes numbered in that order (a subtree's nodes stay close
    in memory), leaves ``-1 - l`` too."""
    leaf_sorted = is_leaf[by_id]
    inner_sorted = ~leaf_sorted
    child_id = np.empty(len(is_leaf), dtype=np.int64)
    child_id[by_id] = np.where(leaf_sorted, -1 - (emitted.n_leaves + np.cumsum(leaf_sorted) - leaf_sorted),
                               emitted.n_inner + np.cumsum(inner_sorted) - inner_sorted)
    emitted.n_inner += int(inner_sorted.sum())
    emitted.n_leaves += int(leaf_sorted.sum())
    return child_id


def _emit_leaves(emitted: Emitted, ids: NDArray, lc: NDArray, order: NDArray, P: int) -> None:
    """The leaves of a level (``ids`` ``(L,)`` their records' item rows, leaf after leaf,
    ``lc`` their sizes), stored in ``order`` (their leaf ids' order); their items sorted
    within each leaf (the lowest item wins ties first)."""
    items = ids.view(np.int32).astype(np.int64)
    start = np.cumsum(lc) - lc
    lc = lc[order]
    pos = np.repeat(start[order] - (np.cumsum(lc) - lc), lc) + np.arange(len(items))
    emitted.leaf_items.append(_sorted_within(items[pos], lc, P))
    emitted.leaf_count.append(lc)
    emitted.leaf_start.append(emitted.n_leaf_items + np.cumsum(lc) - lc)
    emitted.n_leaf_items += int(lc.sum())


def gather(rec: NDArray, pos: NDArray, first: int = 0) -> NDArray:
    """``rec[:, pos]`` (rows ``first ..`` only, the others left empty), row by row (several
    times faster than ``take`` along axis 1)."""
    out = np.empty((rec.shape[0], len(pos)), dtype=rec.dtype)
    for k in range(first, rec.shape[0]):
        np.take(rec[k], pos, out=out[k], mode="clip")  # (indices valid; "raise" buffers)
    return out


def unions(rec: NDArray, counts: NDArray) -> NDArray:
    """(6, G) boxes of contiguous groups of ``counts`` records: lo (3) then hi (3)."""
    starts = np.cumsum(counts) - counts
    out = np.empty((6, len(counts)), dtype=np.float32)
    for k in range(3):
        np.minimum.reduceat(rec[k], starts, out=out[k])
        np.maximum.reduceat(rec[3 + k], starts, out=out[3 + k])
    return out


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


def _sorted_within(items: NDArray, counts: NDArray, P: int) -> NDArray:
    """``items`` grouped by ``counts``, sorted ascending within each group."""
    seg = np.repeat(np.arange(len(counts), dtype=np.int64), counts)
    return np.sort(seg * P + items) - seg * P


def _area(lo: NDArray, hi: NDArray) -> NDArray:
    """Surface area of boxes given as ``(3, ...)`` corners (0 for empty boxes)."""
    with np.errstate(invalid="ignore"):
        d = np.maximum(hi - lo, 0.0)
    return 2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
