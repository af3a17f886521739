"""Node-major (stream) traversal of the top levels of a binary box tree, for incoherent rays.

The twin of the per-ray stacks of :mod:`._tree` for the tree's first levels: instead of
every ray walking its own stack from the root, the rays go down level by level all at
once. A level is a list of ``(ray, node)`` pairs; one vectorised slab test (the per-ray
path's own float32 test, :meth:`._tree._Stream.node_test`'s arithmetic) tests every pair's
node's two children, and the children met become the next level's pairs. After
``STREAM_LEVELS`` levels (or when no inner node is left) each ray's pairs (inner nodes
of the last level and the leaves met on the way, each with its ``tnear``) become its
per-ray start: the nearest one its current node, the others its stack, farthest at the
bottom, so the per-ray traversal goes on near to far as if it had walked there itself.

No closest hit is known yet in the top levels (no leaf is tested there), so culling is by
``tmax`` only; every box test is the per-ray path's conservative one, and the fold of
the closest hit does not depend on the order leaves are met in: the answer is the per-ray
traversal's (and brute force's), bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances


def use_node_major(tree, ray_cols: NDArray) -> bool:
    """Whether the near rays ``ray_cols`` (8, Q) float32 start with the node-major top
    levels: binary trees deeper than their root, ``STREAM_LEVELS > 0`` and at least
    ``STREAM_MIN_RAYS`` rays."""
    return (tree.K == 2 and tree.root >= 0 and ray_cols.dtype == np.float32
            and tolerances.STREAM_LEVELS > 0 and ray_cols.shape[1] >= max(1, tolerances.STREAM_MIN_RAYS))


def top_levels(tree, ray_cols: NDArray):
    """The node-major descent of the rays ``ray_cols`` (8, Q) float32 (see
    :meth:`._tree.BoxTree._prepare`) through the tree's top ``STREAM_LEVELS`` levels.

    Returns
    -------
    alive : (Q,) bool
        Rays that met at least one node (the others miss everything).
    start : tuple ``(node, entries, entries_t, offset, count)``
        Per ray still alive (in queue order, ``A`` of them): ``node`` (A,) int32 its
        first node (a column id of ``tree._columns``, or a leaf ``-1 - l``), ``count`` (A,)
        its stack entries ``entries[offset : offset + count]`` (int32 ids) with their
        ``tnear`` ``entries_t`` (float32), bottom (farthest) first.
    """
    q = ray_cols.shape[1]
    parts = []
    block = 2 * tolerances.TRACE_CHUNK  # (bounds the pairs of a level)
    for b0 in range(0, q, block):
        parts.append(_descend(tree, ray_cols[:, b0 : b0 + block], b0))
    ray = np.concatenate([p[0] for p in parts])
    node = np.concatenate([p[1] for p in parts])
    tn = np.concatenate([p[2] for p in parts])
    # Each ray's pairs are contiguous, near-first: the first is its node, the others its
    # stack, reversed (the second pair on top)
    count = np.bincount(ray, minlength=q)
    alive = count > 0
    count = count[alive]
    first = np.cumsum(count) - count
    rest = count - 1
    offset = np.cumsum(rest) - rest
    flip = np.repeat(first + count - 1 + offset, rest) - np.arange(int(rest.sum()))
    return alive, (node[first], node[flip], tn[flip], offset, rest)


def _descend(tree, cols: NDArray, first: int):
    """Level by level descent of the rays ``cols`` (8, m) (numbered from ``first``).

    Returns the pairs ``(ray, node, tn)`` each (E,) at which the rays stop (inner nodes of
    the last level and leaves met on the way), grouped by ray, each ray's in near-first
    order (a pair's children met replace it, the nearer first; a leaf stays as it is).
    """
    m = cols.shape[1]
    ray = np.arange(first, first + m)
    node = np.full(m, tree.root + 1, dtype=np.int32)
    tn = np.full(m, -np.inf, dtype=np.float32)
    for _ in range(tolerances.STREAM_LEVELS):
        inner = node >= 0
        if not inner.any():
            break
        child_t, met, child = _pair_test(tree, cols, ray - first, node)
        # Each pair's next pairs, (P, 2): its children met, nearer first; a leaf itself
        swap = met[1] & ~(met[0] & (child_t[0] <= child_t[1]))
        nxt = np.where(swap, child[::-1], child).T.copy()
        nxt_t = np.where(swap, child_t[::-1], child_t).T.copy()
        keep = np.where(swap, met[::-1], met).T.copy()
        leaf = np.flatnonzero(~inner)
        nxt[leaf, 0], nxt_t[leaf, 0], keep[leaf] = node[leaf], tn[leaf], (True, False)
        p, k = np.nonzero(keep)
        ray, node, tn = ray[p], nxt[p, k], nxt_t[p, k]
    return ray, node, tn


def _pair_test(tree, cols: NDArray, pos: NDArray, node: NDArray):
    """Float32 slab test of the pairs (ray ``pos``, node ``node``) (P,) against the node's
    two children, as the per-ray path's node test. Returns ``tn`` (2, P) float32 each
    child's ``tnear``, ``met`` (2, P) bool, ``child`` (2, P) int32 ids."""
    rec = np.take(tree._columns, node, axis=1)
    ray = np.take(cols, pos, axis=1)
    g = rec[:12].reshape(3, 4, -1)
    child = rec[12:].view(np.int32)
    with np.errstate(invalid="ignore", over="ignore"):
        t = np.subtract(g, ray[0:3, None, :], out=g)
        t *= ray[3:6, None, :]
        tn = np.minimum(t[:, :2], t[:, 2:])
        tf = np.maximum(t[:, :2], t[:, 2:], out=t[:, 2:])
        tn_all = np.maximum(tn[0], tn[1])
        np.maximum(tn_all, tn[2], out=tn_all)
        np.maximum(tn_all, ray[6], out=tn_all)
        tf_all = np.minimum(tf[0], tf[1])
        np.minimum(tf_all, tf[2], out=tf_all)
        tf_all *= np.float32(1.0 + tolerances.SLAB_EPS32)
        np.minimum(tf_all, ray[7], out=tf_all)
        met = tn_all <= tf_all
    return tn_all, met, child
