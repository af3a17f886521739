"""Bounding volume hierarchy with a binned SAH, built level by level (lecture §15).

Build: all the nodes of one tree level are split at once. For each node the
items' centroids are put into ``BVH_BINS`` bins along the node's longest
centroid axis; per (node, bin) the item count and box come from ``bincount``
and ``np.minimum.at``/``np.maximum.at`` over all items of the level; prefix and
suffix scans over the bins give, for every split position, the surface area
heuristic (SAH) cost ``N_left * Area_left + N_right * Area_right``; each node
takes its cheapest split and its items are partitioned stably by counting.
Nodes with at most ``BVH_LEAF_SIZE`` items become leaves. There is no Python
loop over nodes or items, only over levels.

The tree is flat (see :mod:`rtcore.accel._tree`): each inner node's column
holds its two children's boxes (float32, rounded outward) and ids, so one
gather per traversal step serves both child tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays
from ._slab import margin, to_float32_outward, widen
from ._tree import BoxTree


class BVH:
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

    def __init__(self, lo: NDArray, hi: NDArray, leaf_size: int | None = None, bins: int | None = None,
                 width: int = 2):
        self.count = len(lo)
        self.tree = build_tree(
            lo, hi,
            tolerances.BVH_LEAF_SIZE if leaf_size is None else leaf_size,
            tolerances.BVH_BINS if bins is None else bins,
        )
        if width == 4:
            self.tree = collapse4(self.tree)

    def nearest(self, rays: Rays, pair_test, stats=None):
        """Closest hit per ray: ``(t, item, u, v)`` each ``(N,)`` (see :mod:`rtcore.accel`)."""
        return self.tree.query(rays, "nearest", pair_test, stats)

    def any(self, rays: Rays, pair_test, stats=None):
        """(N,) bool: whether any item is hit (stops at the first hit)."""
        return self.tree.query(rays, "any", pair_test, stats)

    def all(self, rays: Rays, pair_test, stats=None):
        """Every hit pair ``(ray_idx, item, t, u, v)``, each ``(H,)``."""
        return self.tree.query(rays, "all", pair_test, stats)

    def candidates(self, rays: Rays, stats=None):
        """``(ray_idx, item)``: every pair whose (widened) item box the ray meets."""
        return self.tree.query(rays, "candidates", None, stats)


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
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    P = len(lo)
    K = 2
    wlo, whi = widen(lo, hi, margin(lo, hi))
    if P == 0:
        empty = np.zeros(0, dtype=np.int64)
        return BoxTree(np.zeros((7 * K, 0), np.float32), -1, empty, empty, empty, np.zeros(3),
                       np.zeros(3), np.zeros(3), wlo, whi, K)
    root_lo = wlo.min(axis=0)
    root_hi = whi.max(axis=0)
    finite_lo = np.where(np.isfinite(root_lo), root_lo, 0.0)
    finite_hi = np.where(np.isfinite(root_hi), root_hi, 0.0)
    fin = np.isfinite(wlo) & np.isfinite(whi)
    if fin.any():
        finite_lo = np.where(fin, wlo, np.inf).min(axis=0)
        finite_hi = np.where(fin, whi, -np.inf).max(axis=0)
        finite_lo = np.where(np.isfinite(finite_lo), finite_lo, 0.0)
        finite_hi = np.where(np.isfinite(finite_hi), finite_hi, 0.0)
    center = 0.5 * (finite_lo + finite_hi)

    # Columns (3, P) of the items' boxes, clipped boxes for the SAH, centroids
    box_lo = np.ascontiguousarray(wlo.T)
    box_hi = np.ascontiguousarray(whi.T)
    clip_lo = np.clip(box_lo, finite_lo[:, None], finite_hi[:, None])
    clip_hi = np.clip(box_hi, finite_lo[:, None], finite_hi[:, None])
    cen = 0.5 * (clip_lo + clip_hi)
    unbounded = not fin.all()

    if P <= leaf_size:
        nodes = np.zeros((7 * K, 0), np.float32)
        return BoxTree(nodes, -1, np.zeros(1, np.int64), np.full(1, P, np.int64),
                       np.arange(P, dtype=np.int64), center, root_lo, root_hi, wlo, whi, K)

    ids = np.arange(P, dtype=np.int64)  # items of the open nodes, node after node
    nstart = np.zeros(1, dtype=np.int64)
    ncount = np.full(1, P, dtype=np.int64)
    records = []
    leaf_start_parts, leaf_count_parts, leaf_item_parts = [], [], []
    n_inner = 1  # ids given so far (the open nodes of this level are the last ones)
    n_leaves = 0
    n_leaf_items = 0
    levels = 0

    while len(nstart):
        levels += 1
        M = len(nstart)
        Pa = len(ids)
        node_of = np.repeat(np.arange(M), ncount)

        # Longest axis of each node's centroid box
        c = np.take(cen, ids, axis=1)
        cmin = np.minimum.reduceat(c, nstart, axis=1)
        cmax = np.maximum.reduceat(c, nstart, axis=1)
        ext = cmax - cmin
        axis = np.argmax(ext, axis=0)
        span = ext[axis, np.arange(M)]
        c_ax = c[axis[node_of], np.arange(Pa)]

        # Bin of each item (by rank where all centroids coincide)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(span > 0, bins / span, 0.0)
        b = ((c_ax - cmin[axis, np.arange(M)][node_of]) * scale[node_of]).astype(np.int64)
        flat = span[node_of] <= 0
        if flat.any():
            rank = np.arange(Pa) - nstart[node_of]
            b[flat] = (rank[flat] * bins) // ncount[node_of][flat]
        np.clip(b, 0, bins - 1, out=b)
        key = node_of * bins + b

        # Count and box of every (node, bin)
        cnt = np.bincount(key, minlength=M * bins).reshape(M, bins)
        blo = np.full((3, M * bins), np.inf)
        bhi = np.full((3, M * bins), -np.inf)
        item_lo = np.take(box_lo, ids, axis=1)
        item_hi = np.take(box_hi, ids, axis=1)
        for k in range(3):
            np.minimum.at(blo[k], key, item_lo[k])
            np.maximum.at(bhi[k], key, item_hi[k])
        blo, bhi = blo.reshape(3, M, bins), bhi.reshape(3, M, bins)
        if unbounded:  # the SAH measures areas of boxes clipped to the finite items
            slo = np.clip(blo, finite_lo[:, None, None], finite_hi[:, None, None])
            shi = np.clip(bhi, finite_lo[:, None, None], finite_hi[:, None, None])
        else:
            slo, shi = blo, bhi

        # SAH cost of each split position (after bin i) from prefix/suffix scans
        left_n = np.cumsum(cnt, axis=1)[:, :-1]
        right_n = ncount[:, None] - left_n
        left_area = _area(np.minimum.accumulate(slo, axis=2)[:, :, :-1],
                          np.maximum.accumulate(shi, axis=2)[:, :, :-1])
        right_area = _area(np.minimum.accumulate(slo[:, :, ::-1], axis=2)[:, :, ::-1][:, :, 1:],
                           np.maximum.accumulate(shi[:, :, ::-1], axis=2)[:, :, ::-1][:, :, 1:])
        cost = left_n * left_area + right_n * right_area
        cost = np.where((left_n > 0) & (right_n > 0), cost, np.inf)
        split = np.argmin(cost, axis=1)  # split after bin `split`
        rows = np.arange(M)
        n_left = left_n[rows, split]

        # Children's boxes: unions of the bins on each side
        lo_l = np.minimum.accumulate(blo, axis=2)[:, rows, split]
        hi_l = np.maximum.accumulate(bhi, axis=2)[:, rows, split]
        lo_r = np.minimum.accumulate(blo[:, :, ::-1], axis=2)[:, :, ::-1][:, rows, split + 1]
        hi_r = np.maximum.accumulate(bhi[:, :, ::-1], axis=2)[:, :, ::-1][:, rows, split + 1]

        # Stable partition of each node's items: left side first
        right = b > split[node_of]
        r_cum = np.cumsum(right) - right
        r_before = r_cum - r_cum[nstart][node_of]
        l_before = (np.arange(Pa) - nstart[node_of]) - r_before
        newpos = np.where(right, nstart[node_of] + n_left[node_of] + r_before,
                          nstart[node_of] + l_before)
        ids_new = np.empty_like(ids)
        ids_new[newpos] = ids

        # Children: 2M of them in position order (left, right of node 0, ...)
        cstart = np.stack((nstart, nstart + n_left), axis=1).ravel()
        ccount = np.stack((n_left, ncount - n_left), axis=1).ravel()
        is_leaf = ccount <= leaf_size
        leaf_rank = np.cumsum(is_leaf) - is_leaf
        inner_rank = np.cumsum(~is_leaf) - ~is_leaf
        child_id = np.where(is_leaf, -1 - (n_leaves + leaf_rank), n_inner + inner_rank)

        # Node records of this level (boxes relative to the center, float32 outward)
        rec = np.empty((7 * K, M), dtype=np.float32)
        for a in range(3):
            l32, h32 = to_float32_outward(
                np.stack((lo_l[a], lo_r[a])) - center[a], np.stack((hi_l[a], hi_r[a])) - center[a]
            )
            rec[4 * a : 4 * a + 2] = l32
            rec[4 * a + 2 : 4 * a + 4] = h32
        rec[6 * K :] = child_id.reshape(M, 2).T.astype(np.int32).view(np.float32)
        records.append(rec)

        # Leaves: their items, in position order
        child_of_pos = np.repeat(np.arange(2 * M), ccount)
        in_leaf = is_leaf[child_of_pos]
        lc = ccount[is_leaf]
        # items sorted within each leaf (the lowest item wins ties first)
        seg = np.repeat(np.arange(len(lc), dtype=np.int64), lc)
        leaf_item_parts.append(np.sort(seg * P + ids_new[in_leaf]) - seg * P)
        leaf_count_parts.append(lc)
        leaf_start_parts.append(n_leaf_items + np.cumsum(lc) - lc)
        n_leaf_items += int(lc.sum())
        n_leaves += int(is_leaf.sum())

        # Open nodes of the next level
        n_inner += int((~is_leaf).sum())
        ids = ids_new[~in_leaf]
        ncount = ccount[~is_leaf]
        nstart = np.cumsum(ncount) - ncount

    nodes = np.concatenate(records, axis=1)
    tree = BoxTree(
        nodes, 0,
        np.concatenate(leaf_start_parts).astype(np.int64),
        np.concatenate(leaf_count_parts).astype(np.int64),
        np.concatenate(leaf_item_parts).astype(np.int64),
        center, root_lo, root_hi, wlo, whi, K,
    )
    tree.depth = levels + 1
    return tree


def _area(lo: NDArray, hi: NDArray) -> NDArray:
    """Surface area of boxes given as ``(3, ...)`` corners (0 for empty boxes)."""
    with np.errstate(invalid="ignore"):
        d = np.maximum(hi - lo, 0.0)
    return 2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])


def collapse4(tree: BoxTree) -> BoxTree:
    """A 4-wide tree from a binary one: each node takes its grandchildren.

    Built level by level (all nodes of a level at once): a binary node's inner
    child is replaced by that child's two children; a leaf child stays, next
    to an absent (NaN) slot. Half the traversal steps, each testing 4 boxes.

    Parameters
    ----------
    tree : BoxTree
        Binary (``K = 2``) tree from :func:`build_tree`.

    Returns
    -------
    BoxTree
        Same leaves, ``K = 4``.
    """
    if tree.root < 0:
        out = BoxTree(np.zeros((28, 0), np.float32), tree.root, tree.leaf_start, tree.leaf_count,
                      tree.leaf_items, tree.center, tree.root_lo, tree.root_hi, tree.item_lo,
                      tree.item_hi, 4)
        return out
    nodes2 = tree.nodes
    ids2 = nodes2[12:14].view(np.int32)
    frontier = np.zeros(1, dtype=np.int64)  # binary nodes that become 4-wide nodes
    records = []
    n4 = 1
    levels = 0
    while len(frontier):
        levels += 1
        M = len(frontier)
        col = nodes2[:, frontier]  # (14, M)
        kids = ids2[:, frontier]  # (2, M)
        rec = np.full((28, M), np.nan, dtype=np.float32)
        new_ids = np.full((4, M), -1, dtype=np.int64)
        src_node = np.full((4, M), -1, dtype=np.int64)  # binary inner node of each slot
        for j in range(2):
            inner = kids[j] >= 0
            # Leaf child: keeps its own box in slot 2j
            for a in range(3):
                rec[8 * a + 2 * j, ~inner] = col[4 * a + j, ~inner]
                rec[8 * a + 4 + 2 * j, ~inner] = col[4 * a + 2 + j, ~inner]
            new_ids[2 * j, ~inner] = kids[j, ~inner]
            # Inner child: its two children fill slots 2j, 2j+1
            g = kids[j, inner].astype(np.int64)
            gcol = nodes2[:, g]
            gids = ids2[:, g]
            for s in range(2):
                for a in range(3):
                    rec[8 * a + 2 * j + s, inner] = gcol[4 * a + s]
                    rec[8 * a + 4 + 2 * j + s, inner] = gcol[4 * a + 2 + s]
                new_ids[2 * j + s, inner] = gids[s]
                src_node[2 * j + s, inner] = gids[s]
        # Inner slots become the next level's 4-wide nodes (numbered in order)
        slots = new_ids.T.ravel()  # node-major order
        src = src_node.T.ravel()
        is_inner = src >= 0
        rank = np.cumsum(is_inner) - is_inner
        slots = np.where(is_inner, n4 + rank, slots)
        n4 += int(is_inner.sum())
        rec[24:28] = slots.reshape(M, 4).T.astype(np.int32).view(np.float32)
        records.append(rec)
        frontier = src[is_inner]
    out = BoxTree(np.concatenate(records, axis=1), 0, tree.leaf_start, tree.leaf_count,
                  tree.leaf_items, tree.center, tree.root_lo, tree.root_hi, tree.item_lo,
                  tree.item_hi, 4)
    out.depth = levels + 1
    return out
