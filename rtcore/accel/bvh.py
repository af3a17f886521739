"""Bounding volume hierarchy with a binned SAH, built level by level (lecture §15).

Build: all the nodes of one tree level are split at once, in four named steps
(:func:`build_tree`, the steps in :mod:`rtcore.accel._bvh_steps`):

1. **binning**: each node's items' centroids go into ``BVH_BINS`` bins along
   the node's longest centroid axis; per (bin, node) the item count and box come
   from ``bincount`` and ``np.minimum.at``/``np.maximum.at``, over all the items
   of nodes of at most ``BVH_SAMPLE`` items and over a stratified sample of
   ``BVH_SAMPLE`` items of bigger nodes;
2. **split choice**: prefix and suffix scans over the bins give, for every
   split position, the surface area heuristic (SAH) cost
   ``N_left * Area_left + N_right * Area_right``; each node takes its cheapest;
3. **partition**: every item goes to the side of its bin (by rank where a side
   would be empty); one stable sort of these flags lays out the level's left
   children, then its right children, each child's items contiguous;
4. **node emission**: the children's boxes (exact unions of their items'
   float32 records), the level's node columns, its leaves (children of at most
   ``BVH_LEAF_SIZE`` items) and the next level's open nodes.

Big trees build their top levels on a sample of the items first
(:mod:`rtcore.accel._bvh_top`), then go on level by level from the nodes below.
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
from ._bvh_steps import Emitted, Level, bin_boxes, bin_items, binned_positions, choose_split, emit_level, partition
from ._bvh_top import sampled_top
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
    sample : int, optional
        Items binned per big node (default ``tolerances.BVH_SAMPLE``).
    """

    name = "bvh"

    def __init__(self, lo: NDArray, hi: NDArray, leaf_size: int | None = None, bins: int | None = None,
                 sample: int | None = None):
        self.count = len(lo)
        self.tree = build_tree(
            lo, hi,
            tolerances.BVH_LEAF_SIZE if leaf_size is None else leaf_size,
            tolerances.BVH_BINS if bins is None else bins,
            sample,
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


def build_tree(lo: NDArray, hi: NDArray, leaf_size: int, bins: int, sample: int | None = None,
               top: bool = True) -> BoxTree:
    """Build the flat binary tree (see the module docstring).

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes.
    leaf_size, bins : int
    sample : int, optional
        Items binned per big node (default ``tolerances.BVH_SAMPLE``).
    top : bool, optional
        Build the top levels on a sample (:mod:`._bvh_top`) where the tree is big enough.

    Returns
    -------
    BoxTree

    Notes
    -----
    The build works on float32 item records ``(7, P)`` (box corners relative
    to the scene centre, widened and rounded outward, and the item index),
    kept physically in node order: each level gathers them once, row by row.
    Node boxes are unions of these records, so they hold every item exactly as
    the traversal's float32 test needs.
    """
    frame = _frame(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    P = len(frame.wlo)
    leaf_size = max(1, int(leaf_size))
    if P <= leaf_size:
        return _single_leaf(frame, P)
    sample = max(2 * bins, int(tolerances.BVH_SAMPLE if sample is None else sample))
    jitter = np.random.default_rng(20261216).random(sample)  # fixed: the same tree every build
    # Finite part of the scene, for SAH areas and centroids of unbounded items
    clamp = None
    if frame.unbounded:
        clamp = ((frame.finite_lo - frame.center).astype(np.float32),
                 (frame.finite_hi - frame.center).astype(np.float32))
    rec = _item_records(frame)
    emitted = Emitted()
    level = sampled_top(rec, bins, sample, jitter, clamp, emitted) if top else None
    if level is None:
        level = Level(rec, np.zeros(1, np.int64), np.full(1, P, np.int64), np.zeros(1, np.int64))
    top_levels = depth = len(level.start).bit_length() - 1  # (the top is complete: 2**T nodes)
    while len(level.start):
        depth += 1
        M = len(level.start)
        # Fewer bins where the level's nodes are small (the split barely changes)
        level_bins = bins if level.rec.shape[1] >= tolerances.BVH_SMALL_NODE_ITEMS * M else max(2, bins // 2)
        b = bin_items(level, level_bins, clamp)
        pos = binned_positions(level, sample, jitter)
        split, n_right, boxes = choose_split(*bin_boxes(b, level, pos, level_bins), clamp)
        exact = pos is None  # every item binned: the bins' counts and boxes are the children's
        perm, n_left, n_right, by_rank = partition(b, split, level, n_right if exact else None)
        exact = exact and not by_rank.any()
        level = emit_level(emitted, level, perm, n_left, n_right, boxes if exact else None,
                                 leaf_size, P)
    tree = BoxTree(
        _assemble(emitted), 0,
        np.concatenate(emitted.leaf_start).astype(np.int64),
        np.concatenate(emitted.leaf_count).astype(np.int64),
        np.concatenate(emitted.leaf_items).astype(np.int64),
        frame.center, frame.root_lo, frame.root_hi, frame.wlo, frame.whi, K,
    )
    tree.depth = depth + 1
    tree.top_levels = top_levels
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


def _assemble(emitted: Emitted) -> NDArray:
    """(14, n_inner) float32: every level's node columns at their ids."""
    nodes = np.empty((7 * K, emitted.n_inner), dtype=np.float32)
    for ids_level, col in emitted.records:
        nodes[:, ids_level] = col
    return nodes
