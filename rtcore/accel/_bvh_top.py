"""The top levels of the BVH build, chosen on a sample of the items (rtcore.accel.bvh).

The first levels of a big tree split nodes of up to millions of items, where
the binned SAH needs only an estimate of each bin's count and box: a few
thousand items of the node give the same split. So the top ``T`` levels are
built on a stratified sample of ``P * BVH_TOP_RATE`` items (their own
level-by-level build, :mod:`._bvh_steps`), and every item only follows the
splits chosen: per level one comparison of its centroid with its node's split
plane, the float32 value at which the sample's binning test flips (found by
bisection, :func:`_planes`: a sampled item goes where the sample build put it). There is no partition or gather of the item
records per top level; one stable sort by top node at the end lays the records
out for the levels below, and the top nodes' boxes are unions of the
boxes below them, exact.

The top is a complete binary tree (node ``j`` of level ``d`` has id
``2**d - 1 + j`` and children ``2j, 2j+1`` of level ``d + 1``): a level is
accepted only if every child keeps at least ``BVH_SAMPLE`` sampled items (so
at least as many real ones, far from a leaf).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ._bvh_steps import (Emitted, K, Level, bin_boxes, bin_frames, bin_offsets, binned_positions, centroids,
                         choose_split, gather, unions)

#: Most top levels (count): node indices below ``2**MAX_TOP_LEVELS`` sort by a 16-bit radix sort.
MAX_TOP_LEVELS = 16


def sampled_top(rec: NDArray, bins: int, sample: int, jitter: NDArray, clamp,
                emitted: Emitted) -> Level | None:
    """Build the top levels over the records ``rec`` ``(7, P)``; emit their node columns.

    Returns
    -------
    Level or None
        The open nodes below the top (records sorted node after node), or
        ``None`` where not even the root's split keeps ``sample`` sampled items
        on each side (the caller builds from the root).
    """
    P = rec.shape[1]
    n_sample = int(P * tolerances.BVH_TOP_RATE)
    if n_sample < 4 * sample:
        return None
    # Stratified sample: one item of each stratum of P / n_sample (fixed: the same tree every build)
    strata = np.arange(n_sample) + np.random.default_rng(20261217).random(n_sample)
    picked = (strata * (P / n_sample)).astype(np.int64)
    sub = Level(gather(rec, picked), np.zeros(1, np.int64),
                      np.full(1, n_sample, np.int64), np.zeros(1, np.int64))
    c = centroids(rec, clamp)
    node = np.zeros(P, dtype=np.int64)  # every item's node index in the current top level
    depth = 0
    while depth < MAX_TOP_LEVELS:
        accepted = _sample_level(sub, bins, sample, jitter, clamp)
        if accepted is None:
            break
        sub, (axis, low, scale, threshold) = accepted
        # Every item follows its node's split: one comparison with the split plane
        ax = axis[node]
        x = np.where(ax == 0, c[0], np.where(ax == 1, c[1], c[2]))
        right = x >= _planes(low, scale, threshold)[node]
        node *= 2
        node += right
        depth += 1
    if depth == 0:
        return None
    return _lay_out(rec, node, depth, emitted)


def _sample_level(sub: Level, bins: int, sample: int, jitter: NDArray, clamp):
    """One top level on the sample: each node's split plane, and the sample's next level.

    ``sub.nid`` holds each node's index in its top level. Returns ``None`` if a child
    would keep fewer than ``sample`` sampled items; else the sample's next level and
    the planes ``(axis, low, scale, threshold)``, each ``(M,)`` by top index: an item
    goes right where ``(x - low) * scale >= threshold`` (its bin is past the split).
    """
    c = centroids(sub.rec, clamp)
    axis, low, scale = bin_frames(c, sub.start, bins)
    n = sub.count
    x = bin_offsets(c, np.repeat(axis, n), np.repeat(low, n), np.repeat(scale, n))
    np.clip(x, 0, bins - 1, out=x)
    b = x.astype(np.int32)
    pos = binned_positions(sub, sample, jitter)
    split = choose_split(*bin_boxes(b, sub, pos, bins), clamp)[0]
    right = b > np.repeat(split, n)
    n_right = np.add.reduceat(right.view(np.uint8), sub.start, dtype=np.int64)
    if n_right.min() < sample or (n - n_right).min() < sample:
        return None
    # Planes by top index
    planes = [np.empty_like(v) for v in (axis, low, scale)] + [np.empty(len(n), np.float32)]
    for f, v in zip(planes, (axis, low, scale, split + 1)):
        f[sub.nid] = v
    # The sample's next level: the left children, then the right ones (top index 2j, 2j + 1)
    counts = np.concatenate((n - n_right, n_right))
    nid = np.concatenate((2 * sub.nid, 2 * sub.nid + 1))
    rec = gather(sub.rec, np.argsort(right, kind="stable"))
    return Level(rec, np.cumsum(counts) - counts, counts, nid), planes


def _planes(low: NDArray, scale: NDArray, threshold: NDArray) -> NDArray:
    """(M,) float32 split planes: the least float32 ``x`` with ``(x - low) * scale >=
    threshold`` in float32 arithmetic (monotonic in ``x``), by bisection over the float32
    values in order: comparing a centroid with it is the sample's binning test, to the bit.
    ``+inf`` where none is (``scale = 0``: nothing goes right)."""
    lo = np.full(len(low), _ordered(np.float32(-np.inf)), dtype=np.int64)  # never >= threshold
    hi = np.full(len(low), _ordered(np.float32(np.inf)), dtype=np.int64)  # >= where scale > 0
    with np.errstate(invalid="ignore", over="ignore"):
        while (hi - lo > 1).any():
            mid = (lo + hi) // 2
            ok = (_from_ordered(mid) - low) * scale >= threshold
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid)
    return _from_ordered(hi)


def _ordered(x) -> NDArray:
    """float32 -> int64 keys in the order of the values (-0 and +0 alike)."""
    bits = np.asarray(x, dtype=np.float32).view(np.int32).astype(np.int64)
    return np.where(bits >= 0, bits, -(bits & 0x7FFFFFFF))


def _from_ordered(key: NDArray) -> NDArray:
    """Inverse of :func:`_ordered`."""
    bits = np.where(key >= 0, key, (-key) | 0x80000000).astype(np.uint32)
    return bits.view(np.float32)


def _lay_out(rec: NDArray, node: NDArray, depth: int, emitted: Emitted) -> Level:
    """Sort the records by top node; emit the top's node columns (boxes: exact unions)."""
    n_nodes = 1 << depth
    key = node.astype(np.uint16) if depth <= 16 else node
    order = np.argsort(key, kind="stable")
    counts = np.bincount(node, minlength=n_nodes).astype(np.int64)
    rec = gather(rec, order)
    boxes = unions(rec, counts)  # (6, 2**depth) boxes of the open nodes below the top
    for d in range(depth - 1, -1, -1):
        m = 1 << d
        ids = np.arange(m, dtype=np.int64) + (m - 1)
        col = np.empty((7 * K, m), dtype=np.float32)
        for a in range(3):
            col[4 * a], col[4 * a + 1] = boxes[a, 0::2], boxes[a, 1::2]
            col[4 * a + 2], col[4 * a + 3] = boxes[3 + a, 0::2], boxes[3 + a, 1::2]
        child = (2 * np.arange(m) + (2 * m - 1)).astype(np.int32)
        col[6 * K :] = np.stack((child, child + 1)).view(np.float32)
        emitted.records.append((ids, col))
        boxes = np.concatenate((np.minimum(boxes[:3, 0::2], boxes[:3, 1::2]),
                                np.maximum(boxes[3:, 0::2], boxes[3:, 1::2])))
    emitted.n_inner = 2 * n_nodes - 1
    nid = np.arange(n_nodes, dtype=np.int64) + (n_nodes - 1)
    return Level(rec, np.cumsum(counts) - counts, counts, nid)
