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
from ._slab import column_reduce, margin, to_float32_outward, widen
from ._tree import BoxTree, TreeQueries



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

    def __init__(self, lo: NDArray, hi: NDArray, leaf_size: int | None = None, bins: int | None = None,
                 width: int = 2, sah_min: int | None = None):
        self.count = len(lo)
        self.tree = build_tree(
            lo, hi,
            tolerances.BVH_LEAF_SIZE if leaf_size is None else leaf_size,
            tolerances.BVH_BINS if bins is None else bins,
            sah_min,
        )
        if width == 4:
            self.tree = collapse4(self.tree)


def build_tree(lo: NDArray, hi: NDArray, leaf_size: int, bins: int,
               sah_min: int | None = None) -> BoxTree:
    """Build the flat binary tree (see the module docstring).

    Parameters
    ----------
    lo, hi : (P, 3) float64
        Item boxes.
    leaf_size, bins : int
    sah_min : int, optional
        Nodes of at most this many items are split at the median of their
        items' Morton order instead of by the SAH (default ``BVH_SAH_MIN``).

    Returns
    -------
    BoxTree

    Notes
    -----
    The build works on float32 item records ``(P, 6)`` (box corners relative
    to the scene centre, widened and rounded outward), kept physically in node
    order: each level gathers them once with ``np.take(..., axis=0)``. Node
    boxes are unions of these records, so they hold every item exactly as the
    traversal's float32 test needs.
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

    if P <= leaf_size:
        nodes = np.zeros((7 * K, 0), np.float32)
        return BoxTree(nodes, -1, np.zeros(1, np.int64), np.full(1, P, np.int64),
                       np.arange(P, dtype=np.int64), center, root_lo, root_hi, wlo, whi, K)

    # Item records (P, 6) float32: lo, hi relative to the center, rounded outward
    rec = np.empty((7, P), dtype=np.float32)  # + row 6: the item's index (int32 bits)
    l32, h32 = to_float32_outward(wlo - center, whi - center)
    rec[0:3], rec[3:6] = l32.T, h32.T
    rec[6] = np.arange(P, dtype=np.int32).view(np.float32)
    box_min = (finite_lo - center).astype(np.float32)  # finite part, for SAH areas
    box_max = (finite_hi - center).astype(np.float32)
    unbounded = not fin.all()

    sah_min = 0 if sah_min is None else sah_min
    bins_top = bins
    ids = np.arange(P, dtype=np.int64)  # items of the open nodes, node after node
    nstart = np.zeros(1, dtype=np.int64)
    ncount = np.full(1, P, dtype=np.int64)
    nid = np.zeros(1, dtype=np.int64)  # inner node id of each open node
    records = []  # (node ids, columns) per level
    parked = [], [], []  # small nodes for the Morton phase: items, counts, node ids
    if P <= sah_min:
        parked[0].append(ids)
        parked[1].append(ncount)
        parked[2].append(nid)
        nstart = nstart[:0]
    leaf_start_parts, leaf_count_parts, leaf_item_parts = [], [], []
    n_inner = 1  # ids given so far
    n_leaves = 0
    n_leaf_items = 0
    levels = 0

    while len(nstart):
        levels += 1
        M = len(nstart)
        Pa = rec.shape[1]
        node_of = np.repeat(np.arange(M), ncount)
        # Fewer bins where the level's nodes are small (the split barely changes)
        bins = bins_top if Pa >= tolerances.BVH_SMALL_NODE_ITEMS * M else max(2, bins_top // 2)

        # Longest axis of each node's centroid box (twice the centroids: the bins are the same)
        c = rec[0:3] + rec[3:6]  # (3, Pa)
        if unbounded:
            with np.errstate(invalid="ignore"):
                c = np.minimum(np.maximum(c, 2 * box_min[:, None]), 2 * box_max[:, None])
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
        key = b * M + node_of  # bin-major: scans over bins run along contiguous nodes

        # Count and box of every (bin, node)
        cnt = np.bincount(key, minlength=M * bins).reshape(bins, M)
        blo = np.full((3, M * bins), np.inf, dtype=np.float32)
        bhi = np.full((3, M * bins), -np.inf, dtype=np.float32)
        for k in range(3):
            np.minimum.at(blo[k], key, rec[k])
            np.maximum.at(bhi[k], key, rec[3 + k])
        blo, bhi = blo.reshape(3, bins, M), bhi.reshape(3, bins, M)

        # SAH cost of each split position (after bin i) from prefix/suffix scans
        pre_lo, pre_hi = _scan(blo, np.minimum), _scan(bhi, np.maximum)
        suf_lo, suf_hi = _scan(blo, np.minimum, True), _scan(bhi, np.maximum, True)
        left_n = _scan(cnt[None], np.add)[0, :-1]
        right_n = ncount[None, :] - left_n
        if unbounded:  # areas of the boxes' finite parts
            lim = (box_min[:, None, None], box_max[:, None, None])
            left_area = _area(np.clip(pre_lo[:, :-1], *lim), np.clip(pre_hi[:, :-1], *lim))
            right_area = _area(np.clip(suf_lo[:, 1:], *lim), np.clip(suf_hi[:, 1:], *lim))
        else:
            left_area = _area(pre_lo[:, :-1], pre_hi[:, :-1])
            right_area = _area(suf_lo[:, 1:], suf_hi[:, 1:])
        cost = left_n * left_area + right_n * right_area
        cost = np.where((left_n > 0) & (right_n > 0), cost, np.inf)
        split = np.argmin(cost, axis=0)  # split after bin `split`
        n_left = left_n[split, rows]

        # Children's boxes: unions of the bins on each side (float32, exact)
        lo_l, hi_l = pre_lo[:, split, rows], pre_hi[:, split, rows]
        lo_r, hi_r = suf_lo[:, split + 1, rows], suf_hi[:, split + 1, rows]

        # Stable partition of each node's items: left side first
        # (new position: left items i - rights before i in the node, right items
        # nstart + n_left + rights before i in the node; one per-node table gather)
        right = key > (split * M + rows)[node_of]
        r_cum = np.cumsum(right) - right  # rights before each item
        r0 = r_cum[nstart]  # ... before each node
        table = np.concatenate((r0, nstart + n_left - r0))
        idx = np.arange(Pa)
        newpos = np.where(right, r_cum, idx - r_cum)
        newpos += table[node_of + right * M]
        perm = np.empty(Pa, dtype=np.int64)
        perm[newpos] = idx

        # Children: 2M of them in position order (left, right of node 0, ...)
        ccount = np.stack((n_left, ncount - n_left), axis=1).ravel()
        is_leaf = ccount <= leaf_size
        leaf_rank = np.cumsum(is_leaf) - is_leaf
        inner_rank = np.cumsum(~is_leaf) - ~is_leaf
        child_id = np.where(is_leaf, -1 - (n_leaves + leaf_rank), n_inner + inner_rank)

        # Node records of this level
        col = np.empty((7 * K, M), dtype=np.float32)
        for a in range(3):
            col[4 * a] = lo_l[a]
            col[4 * a + 1] = lo_r[a]
            col[4 * a + 2] = hi_l[a]
            col[4 * a + 3] = hi_r[a]
        col[6 * K :] = child_id.reshape(M, 2).T.astype(np.int32).view(np.float32)
        records.append((nid, col))

        # Leaves: their items (sorted within each leaf: the lowest item wins ties first)
        lc = ccount[is_leaf]
        if len(lc):
            in_leaf = np.repeat(is_leaf, ccount)  # children are contiguous in the new order
            leaf_item_parts.append(_sorted_within(_items(rec, perm[in_leaf]), lc, P))
        leaf_count_parts.append(lc)
        leaf_start_parts.append(n_leaf_items + np.cumsum(lc) - lc)
        n_leaf_items += int(lc.sum())
        n_leaves += int(is_leaf.sum())
        n_inner += int((~is_leaf).sum())

        # Small inner children wait for the Morton phase
        small = ~is_leaf & (ccount <= sah_min)
        if small.any():
            parked[0].append(_items(rec, perm[np.repeat(small, ccount)]))
            parked[1].append(ccount[small])
            parked[2].append(child_id[small])

        # Open nodes of the next level: their items' records, gathered once
        big = ~is_leaf & ~small
        keep = perm if big.all() else perm[np.repeat(big, ccount)]
        rec = np.take(rec, keep, axis=1)
        ncount = ccount[big]
        nstart = np.cumsum(ncount) - ncount
        nid = child_id[big]
    sah_levels = levels

    # Morton phase: small nodes split at the median of their items' Morton order
    if parked[0]:
        items = np.concatenate(parked[0])
        counts = np.concatenate(parked[1])
        nid = np.concatenate(parked[2])
        group = np.repeat(np.arange(len(counts)), counts)
        cen = 0.5 * (np.clip(wlo[items], finite_lo, finite_hi) + np.clip(whi[items], finite_lo, finite_hi))
        order = np.lexsort((_morton(cen, finite_lo, finite_hi), group))
        items = items[order]
        rec2 = np.empty((len(items) + 1, 6), dtype=np.float32)  # + a dummy row for reduceat
        rec2[:-1, 0:3], rec2[:-1, 3:6] = to_float32_outward(wlo[items] - center, whi[items] - center)
        rec2[-1] = 0.0
        starts = np.cumsum(counts) - counts
        levels2 = 0
        while len(starts):
            levels2 += 1
            M = len(starts)
            n_left = counts // 2
            cstart = np.stack((starts, starts + n_left), axis=1).ravel()
            ccount = np.stack((n_left, counts - n_left), axis=1).ravel()
            # Children's boxes: unions of their item ranges
            bounds_idx = np.stack((cstart, cstart + ccount), axis=1).ravel()
            c_lo = np.minimum.reduceat(rec2[:, 0:3], bounds_idx, axis=0)[0::2]  # (2M, 3)
            c_hi = np.maximum.reduceat(rec2[:, 3:6], bounds_idx, axis=0)[0::2]
            is_leaf = ccount <= leaf_size
            leaf_rank = np.cumsum(is_leaf) - is_leaf
            inner_rank = np.cumsum(~is_leaf) - ~is_leaf
            child_id = np.where(is_leaf, -1 - (n_leaves + leaf_rank), n_inner + inner_rank)
            col = np.empty((7 * K, M), dtype=np.float32)
            c_lo = c_lo.reshape(M, 2, 3)
            c_hi = c_hi.reshape(M, 2, 3)
            for a in range(3):
                col[4 * a : 4 * a + 2] = c_lo[:, :, a].T
                col[4 * a + 2 : 4 * a + 4] = c_hi[:, :, a].T
            col[6 * K :] = child_id.reshape(M, 2).T.astype(np.int32).view(np.float32)
            records.append((nid, col))
            lc = ccount[is_leaf]
            ls = cstart[is_leaf]
            pos = np.repeat(ls - (np.cumsum(lc) - lc), lc) + np.arange(int(lc.sum()))
            leaf_item_parts.append(_sorted_within(items[pos], lc, P))
            leaf_count_parts.append(lc)
            leaf_start_parts.append(n_leaf_items + np.cumsum(lc) - lc)
            n_leaf_items += int(lc.sum())
            n_leaves += int(is_leaf.sum())
            n_inner += int((~is_leaf).sum())
            starts, counts, nid = cstart[~is_leaf], ccount[~is_leaf], child_id[~is_leaf]
        levels = sah_levels + levels2

    nodes = np.empty((7 * K, n_inner), dtype=np.float32)
    for ids_level, col in records:
        nodes[:, ids_level] = col
    tree = BoxTree(
        nodes, 0,
        np.concatenate(leaf_start_parts).astype(np.int64),
        np.concatenate(leaf_count_parts).astype(np.int64),
        np.concatenate(leaf_item_parts).astype(np.int64),
        center, root_lo, root_hi, wlo, whi, K,
    )
    tree.depth = levels + 1
    return tree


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


def _morton(points: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """(M,) int64 Morton codes (21 bits per axis) of points in the box ``lo, hi``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        q = (points - lo) / np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(np.nan_to_num(q) * (2**21 - 1), 0, 2**21 - 1).astype(np.int64)
    code = np.zeros(len(points), dtype=np.int64)
    for a in range(3):
        x = q[:, a]
        # spread 21 bits to every third bit
        x = (x | (x << 32)) & 0x1F00000000FFFF
        x = (x | (x << 16)) & 0x1F0000FF0000FF
        x = (x | (x << 8)) & 0x100F00F00F00F00F
        x = (x | (x << 4)) & 0x10C30C30C30C30C3
        x = (x | (x << 2)) & 0x1249249249249249
        code |= x << a
    return code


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
