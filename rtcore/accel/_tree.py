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
Rays for which float32 would not be conservative (from far away, where the
moved origin and the pair test round at ``|O|``'s scale, or with tiny direction
components) run the same traversal with float64 node tests from their own
origin, boxes widened by their rounding (:meth:`BoxTree._far`).

The bookkeeping of a step (binary trees) is branch-free: the near and far child,
the pushed entry and the popped one are chosen by bit-selects of whole arrays
(``np.where`` or boolean indexing on a random mask costs 20-50 additions), every
ray writes its far child to its stack whether it pushes or not (a ray that does
not push writes above its top), and the stacks are depth-major, so one step's
pushes and pops touch neighbouring memory. Optionally the top ``STREAM_LEVELS``
levels go node-major first (:mod:`._stream`; off: measured no faster).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays
from ._memory import tune_malloc
from .results import QueryOutput, fold_grouped
from ._slab import HUGE, inverse_directions, item_boxes_hit
from ._packets import coherent_active, trace_packets
from ._stream import top_levels, use_node_major

DONE = np.int32(np.iinfo(np.int32).min)
_F32_BIG = np.float32(1e38)


class TreeQueries:
    """The four queries of the contract, answered by ``self.tree`` (a :class:`BoxTree`);
    shared by the structures built as box trees (BVH, octree)."""

    tree: "BoxTree"

    def nearest(self, rays: Rays, pair_test, stats=None):
        """Closest hit per ray: ``(t, item, u, v)`` each ``(N,)`` (see :mod:`rtcore.accel`)."""
        return self.tree.query(rays, "nearest", pair_test, stats, packets=coherent_active())

    def any(self, rays: Rays, pair_test, stats=None):
        """(N,) bool: whether any item is hit (stops at the first hit)."""
        return self.tree.query(rays, "any", pair_test, stats, packets=coherent_active())

    def all(self, rays: Rays, pair_test, stats=None):
        """Every hit pair ``(ray_idx, item, t, u, v)``, each ``(H,)`` (deduplicated)."""
        return self.tree.query(rays, "all", pair_test, stats)

    def candidates(self, rays: Rays, stats=None):
        """``(ray_idx, item)``: every pair whose (widened) item box the ray meets."""
        return self.tree.query(rays, "candidates", None, stats)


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
        self._columns = _with_nan_column(nodes, K)
        self._columns64 = None  # float64 boxes and int32 ids, made for the first far ray
        self._child = None
        # A lower bound of the widening of the stored boxes (see _slab.margin)
        ext = np.where(np.isfinite(root_hi - root_lo), root_hi - root_lo, 0.0)
        self.pad = 0.5 * tolerances.BOX_MARGIN * float(np.max(ext, initial=0.0))
        self.extent = float(np.max(ext, initial=0.0))

    @property
    def nbytes(self) -> int:
        """Memory held by the tree's arrays (bytes)."""
        return sum(a.nbytes for a in (self.nodes, self.leaf_start, self.leaf_count, self.leaf_items))

    # ------------------------------------------------------------------ queries
    def query(self, rays: Rays, mode: str, pair_test=None, stats=None, packets: bool = False):
        """Run ``mode`` ("nearest", "any", "all", "candidates") for all rays.

        The rays stream through a pool of ``TRACE_CHUNK`` slots (one stack
        each): a finished ray's slot is refilled with the next waiting ray, so
        every step works on a full pool until the last rays drain. With
        ``packets`` (binary trees, ``"nearest"`` and ``"any"``, no ``stats``)
        the near rays go through :mod:`._packets` instead (same answer). Near rays of
        binary trees may first go down the top levels node-major (:mod:`._stream`,
        ``STREAM_LEVELS``, ``STREAM_MIN_RAYS``; not with ``stats``).
        """
        n = len(rays)
        out = QueryOutput(n, mode, stats, self.dedupe)
        if len(self.leaf_count) == 0 or n == 0:
            return out.result()
        tune_malloc()
        shift, parts = self._prepare(rays)
        packets = packets and self.K == 2 and mode in ("nearest", "any") and stats is None
        for queue, ray_cols in parts:
            if packets and ray_cols.dtype == np.float32 and len(queue):
                # Rays with a zero direction component (and chunks of packets meeting
                # too many leaves) go per ray
                rest = ~(rays.directions[queue] != 0).all(axis=1)
                packed = np.flatnonzero(~rest)
                rest[packed[~trace_packets(self, rays, queue[packed], mode, pair_test, out)]] = True
                queue, ray_cols = queue[rest], ray_cols[:, rest]
            start = None
            if len(queue) and stats is None and use_node_major(self, ray_cols):
                # The top levels node-major: rays that meet no node there are done
                alive, start = top_levels(self, ray_cols)
                queue, ray_cols = queue[alive], ray_cols[:, alive]
            if len(queue):
                self._stream(rays, queue, shift, ray_cols, mode, pair_test, out, start)
        return out.result()

    def _prepare(self, rays: Rays):
        """Root-box test (float64) of the valid rays, and their node-test columns.

        Returns
        -------
        shift : (N,) float64
            Each near ray's origin is moved to where it enters the root box
            (``t`` of its node tests are relative to it); 0 for far rays.
        parts : list of (queue, ray_cols)
            ``queue`` (Q,) int64: rays that meet the root box, in order;
            ``ray_cols`` (8, Q): moved origin relative to ``center`` (3),
            ``1 / D`` (3), lowest ``t`` and culling ``t`` (both relative to the
            moved origin). Float32 for the near rays; float64 (origin not
            moved, plus a 9th row: the ray's rounding) for the far ones, see
            :meth:`_far`.
        """
        n = len(rays)
        shift = np.zeros(n)
        near_q, near_c, far_q, far_c = [], [], [], []
        block = 2 * tolerances.TRACE_CHUNK  # (bounds the float64 temporaries)
        for b0 in range(0, n, block):
            b1 = min(n, b0 + block)
            # The block's rays as contiguous (3, m) columns
            ids = np.arange(b0, b1)
            o64 = np.ascontiguousarray(rays.origins[b0:b1].T)
            d64 = np.ascontiguousarray(rays.directions[b0:b1].T)
            tmin, tmax = rays.tmin[b0:b1], rays.tmax[b0:b1]
            inv64 = inverse_directions(d64)
            hit, tnear, tfar = self._root_test(o64, d64, inv64, tmin, tmax)
            if not hit.all():
                ids, tmin, tmax, tnear, tfar = (x[hit] for x in (ids, tmin, tmax, tnear, tfar))
                o64, d64, inv64 = (x[:, hit] for x in (o64, d64, inv64))
            sh = np.maximum(tnear, 0.0)
            err = self._rounding(o64, d64, tfar)
            far = self._far(d64, inv64, err)
            if far.any():
                f = np.flatnonzero(far)
                far_q.append(ids[f])
                far_c.append(self._far_columns(o64[:, f], inv64[:, f], tmin[f], tmax[f], err[f]))
                keep = ~far
                ids, tmin, tmax, sh = (x[keep] for x in (ids, tmin, tmax, sh))
                o64, d64, inv64 = (x[:, keep] for x in (o64, d64, inv64))
            shift[ids] = sh
            near_q.append(ids)
            near_c.append(self._near_columns(o64, d64, inv64, tmin, tmax, sh))
        parts = []
        for q, c in ((near_q, near_c), (far_q, far_c)):
            if q:
                parts.append((np.concatenate(q), np.concatenate(c, axis=1)))
        return shift, parts

    def _root_test(self, o64, d64, inv64, tmin, tmax):
        """Root-box slab test, float64 (as :func:`~rtcore.accel._slab.slab64`, on (3, m)
        columns), of the valid rays (``Rays.valid``: finite, a non-zero direction,
        ``tmin <= tmax``). Returns ``hit, tnear, tfar`` each (m,)."""
        lo, hi = self.root_lo[:, None], self.root_hi[:, None]
        with np.errstate(invalid="ignore", over="ignore"):
            t1 = (lo - o64) * inv64
            t2 = (hi - o64) * inv64
            tn = np.minimum(t1, t2)
            tf = np.maximum(t1, t2, out=t2)
            tnear = np.maximum(np.maximum(tn[0], tn[1]), np.maximum(tn[2], tmin))
            tfar = np.minimum(np.minimum(tf[0], tf[1]), tf[2])
            tfar += np.abs(tfar) * tolerances.SLAB_EPS
            hit = (tnear <= tfar) & (tnear <= tmax)
            hit &= np.isfinite(o64).all(axis=0) & np.isfinite(d64).all(axis=0)
            hit &= (d64 != 0).any(axis=0) & ~(tmin > tmax)
        return hit, tnear, tfar

    def _rounding(self, o64, d64, tfar) -> NDArray:
        """(m,) bound of the position error of the pair test (and of a moved origin)
        along each ray, at the ray's scale."""
        with np.errstate(over="ignore", invalid="ignore"):
            ao, ad = np.abs(o64), np.abs(d64)
            scale = np.maximum(np.maximum(ao[0], ao[1]), ao[2])
            scale += np.maximum(np.maximum(ad[0], ad[1]), ad[2]) * np.abs(tfar)
            scale += float(np.abs(self.center).max()) + self.extent
            return scale * (16 * 2.0**-52)

    def _far_columns(self, o64, inv64, tmin, tmax, err) -> NDArray:
        """(9, f) float64 columns of far rays: node tests from the ray's own origin,
        boxes widened by its rounding ``err`` (row 8)."""
        cols = np.empty((9, o64.shape[1]))
        cols[0:3] = o64 - self.center[:, None]
        cols[3:6] = inv64
        cols[6] = tmin
        cols[7] = _cull64(tmax)
        cols[8] = np.minimum(err, HUGE)
        return cols

    def _near_columns(self, o64, d64, inv64, tmin, tmax, sh) -> NDArray:
        """(8, m) float32 columns of near rays: origin moved by ``sh`` to where it
        enters the root box, relative to ``center``; ``t`` relative to it."""
        cols = np.empty((8, o64.shape[1]), dtype=np.float32)
        with np.errstate(invalid="ignore", over="ignore"):
            start = d64 * sh
            start += o64
            start -= self.center[:, None]
        cols[0:3] = start
        np.clip(inv64, -_F32_BIG, _F32_BIG, out=inv64)
        cols[3:6] = inv64
        low = np.clip(tmin - sh, -_F32_BIG, _F32_BIG)
        cols[6] = np.nextafter((low - np.abs(low) * tolerances.SLAB_EPS32).astype(np.float32),
                               np.float32(-np.inf))
        cols[7] = _cull32(tmax - sh)
        return cols

    def _far(self, d64, inv64, err):
        """(M,) bool: rays (columns of ``d64, inv64`` (3, M)) whose float32 node
        tests would not be conservative.

        The float32 tests see the ray from its moved origin ``o + D * shift``,
        computed in float64 at the scale of ``|O|``, and the pair test itself
        rounds at that scale (``err``, a bound of the position error): it must
        stay well inside the boxes' widening ``pad``, else the ray (from 1e16
        away, say) goes to the float64 tests, whose boxes are widened by the
        ray's ``err`` and whose slack is relative to the full ``t``. So do rays
        with tiny but nonzero direction components, whose slab ``t`` would
        overflow float32 or be distorted by the clipped ``1 / D``.
        """
        fraction = tolerances.FAR_FRACTION
        far = ~(err <= fraction * self.pad)
        with np.errstate(over="ignore", invalid="ignore"):
            steep = np.where(d64 != 0, np.abs(inv64), 0.0).max(axis=0) * self.extent
        far |= ~(steep <= fraction * self.pad * float(_F32_BIG))
        return far

    def _stream(self, rays, queue, shift, ray_cols, mode, pair_test, out, start=None) -> None:
        """Trace the rays ``queue`` through the tree, a pool of slots at a time.

        Each step is the same named steps for every ray in the pool (:class:`_Stream`):
        node test, leaf test (with the fold of the closest hits), advance (push and pop
        in one), refill. ``start`` optionally gives each ray its first node and stack
        (the node-major top levels of :mod:`._stream`).
        """
        if ray_cols.dtype == np.float64 and self._columns64 is None:
            K = self.K
            self._columns64 = self._columns[: 6 * K].astype(np.float64)
            self._child = np.ascontiguousarray(self._columns[6 * K :].view(np.int32))
        walk = _Stream(self, rays, queue, shift, ray_cols, mode, pair_test, out, start)
        while len(walk.cur):
            tn, hit, child = walk.node_test()
            walk.leaf_test()
            walk.advance(tn, hit, child)
            walk.refill()


class _Stream:
    """One stream of rays through a :class:`BoxTree`: the slot pool and its steps.

    Slots hold one ray each (``gid``: its index in the query's rays), with its
    node-test columns ``ray`` (8 or 9, A), current node ``cur`` (int32, ``DONE`` when
    finished) and stack: entry ``k`` of slot ``s`` is ``stack[k * C + s]`` (depth-major,
    so the pushes and pops of one step touch neighbouring memory), depth ``sp``;
    ``slot`` is each position's slot. Finished rays may idle in the pool (their node
    column is the NaN one) until ``POOL_IDLE_FRACTION`` of it is finished: then waiting
    rays take their slots, or, once none wait, the pool is compacted.
    """

    def __init__(self, tree: BoxTree, rays, queue, shift, ray_cols, mode, pair_test, out, start=None):
        K = tree.K
        C = min(tolerances.TRACE_CHUNK, len(queue))
        self.tree, self.rays, self.queue, self.shift, self.ray_cols = tree, rays, queue, shift, ray_cols
        self.mode, self.pair_test, self.out = mode, pair_test, out
        self.K, self.C = K, C
        self.f64 = ray_cols.dtype == np.float64
        self.depth = tree.depth * (K - 1) + 2
        self.root = tree.root + 1 if tree.root >= 0 else tree.root
        self.slab_eps = tolerances.SLAB_EPS
        self.one_plus = np.float32(1.0 + tolerances.SLAB_EPS32)
        self.pop_rounds = tolerances.POP_ROUNDS
        self.idle = max(1, int(tolerances.POOL_IDLE_FRACTION * C))
        if start is not None:  # node-major starts may hold more stack entries
            self.depth = max(self.depth, int(start[4].max(initial=0)) + self.depth)
        self.start = start
        # Slot state: stacks (depth-major, one spare row for the unconditional push)
        self.stack = np.empty((self.depth + 1) * C, dtype=np.int32)
        self.stack_t = np.empty((self.depth + 1) * C, dtype=ray_cols.dtype)
        self.gid = queue[:C].copy()  # ray of each slot
        self.slot = np.arange(C)  # stack of each position
        self.cur = np.empty(C, dtype=np.int32)
        self.sp = np.zeros(C, dtype=np.int64)
        self.ray = ray_cols[:, :C].copy()
        self._begin(np.arange(C), 0)
        self.fed = C

    def _begin(self, pos, first) -> None:
        """Rays ``first, first + 1, ..`` of the queue start at positions ``pos``: at the
        root, or at their node-major start (first node and stack entries)."""
        if self.start is None:
            self.cur[pos] = self.root
            self.sp[pos] = 0
            return
        node, entries, entries_t, offset, count = self.start
        r = np.arange(first, first + len(pos))
        self.cur[pos] = node[r]
        c = count[r]
        self.sp[pos] = c
        # Stack entries j = 0 .. c - 1 of ray r: entries[offset[r] + j] (bottom first)
        which = np.repeat(np.arange(len(pos)), c)
        j = np.arange(len(which)) - np.repeat(np.cumsum(c) - c, c)
        flat = j * self.C + self.slot[pos][which]
        e = offset[r][which] + j
        self.stack[flat] = entries[e]
        self.stack_t[flat] = entries_t[e]

    def node_test(self):
        """Slab test of every ray's current node's K children (lecture §10).

        Float32 (float64 for far rays, boxes widened by the ray's rounding); a
        ray at a leaf (or finished) reads the NaN column 0 and meets nothing.

        Returns
        -------
        tn : (K, A) tnear of each child; hit : (K, A) bool met (and not beyond
        the closest hit); child : (K, A) int32 child ids.
        """
        K, cur, ray, tree = self.K, self.cur, self.ray, self.tree
        if self.out.stats is not None:
            self.out.stats["nodes"][self.gid[cur != DONE]] += 1
        a = len(cur)
        if self.f64:
            g = np.take(tree._columns64, cur, axis=1, mode="clip").reshape(3, 2 * K, a)
            child = np.take(tree._child, cur, axis=1, mode="clip")
        else:
            rec = np.take(tree._columns, cur, axis=1, mode="clip")
            g = rec[: 6 * K].reshape(3, 2 * K, a)
            child = rec[6 * K :].view(np.int32)
        with np.errstate(invalid="ignore", over="ignore"):
            t = np.subtract(g, ray[0:3, None, :], out=g)
            if self.f64:  # boxes widened by the ray's rounding
                t[:, :K] -= ray[8]
                t[:, K:] += ray[8]
            t *= ray[3:6, None, :]
            tn = np.minimum(t[:, :K], t[:, K:])
            tf = np.maximum(t[:, :K], t[:, K:], out=t[:, K:])
            tn_all = np.maximum(tn[0], tn[1])
            np.maximum(tn_all, tn[2], out=tn_all)
            np.maximum(tn_all, ray[6], out=tn_all)
            tf_all = np.minimum(tf[0], tf[1])
            np.minimum(tf_all, tf[2], out=tf_all)
            if self.f64:
                tf_all += np.abs(tf_all) * self.slab_eps
            else:
                tf_all *= self.one_plus
            np.minimum(tf_all, ray[7], out=tf_all)  # culled beyond the closest hit
            hit = tn_all <= tf_all
        return tn_all, hit, child

    def leaf_test(self) -> None:
        """Rays at leaves: the pair test over the leaf's items, folded by mode.

        ``"nearest"`` folds into the closest hits and lowers the rays' culling
        distance; ``"any"`` finishes a ray at its first hit (its stack emptied, so
        that :meth:`advance` finishes it).
        """
        cur = self.cur
        q = np.flatnonzero((cur < 0) & (cur != DONE))
        if not len(q):
            return
        tree, out, mode, rays = self.tree, self.out, self.mode, self.rays
        g_q = self.gid[q]
        leaf = -1 - cur[q].astype(np.int64)
        count = tree.leaf_count[leaf]
        total = int(count.sum())
        if out.stats is not None:
            out.stats["tests"][g_q] += count
        # Pairs (ray, item) of every ray at a leaf, grouped by ray (a leaf's items are contiguous)
        offs = np.cumsum(count) - count
        which = np.repeat(np.arange(len(q)), count)
        slot_i = np.repeat(tree.leaf_start[leaf] - offs, count)
        slot_i += np.arange(total)
        items = tree.leaf_items[slot_i]
        pr = np.repeat(g_q, count)
        if mode == "candidates":
            keep = item_boxes_hit(rays, pr, tree.item_lo[items], tree.item_hi[items])
            out.pairs.append((pr[keep], items[keep]))
            return
        tt, uu, vv = self.pair_test(
            pr, items, np.take(rays.origins, pr, axis=0), np.take(rays.directions, pr, axis=0),
            rays.tmin[pr], rays.tmax[pr],
        )
        if mode == "nearest":
            _fold_leaf(tt, uu, vv, items, which, offs, q, g_q, out, self.ray, self.shift)
        elif mode == "any":
            got = np.minimum.reduceat(tt, offs) < np.inf
            out.hit[g_q[got]] = True
            self.sp[q[got]] = 0  # finished: its empty stack ends it in advance()
        else:
            keep = np.isfinite(tt)
            out.pairs.append((pr[keep], items[keep], tt[keep], uu[keep], vv[keep]))

    def advance(self, tn, hit, child) -> None:
        """Every ray moves to its nearest child met; the other children met are pushed
        (with their ``tnear``); a ray meeting none pops its stack, skipping entries
        beyond its closest hit (up to ``POP_ROUNDS`` pops); an empty stack finishes it."""
        if self.K != 2:
            _pop(self, _push_wide(self, tn, hit, child))
            return
        C, sp, slot = self.C, self.sp, self.slot
        h0, h1 = hit[0], hit[1]
        # Near child first: bit-selects of the two children (no branches on random masks)
        first1 = h0 & (tn[0] <= tn[1])
        np.logical_not(first1, out=first1)
        first1 &= h1
        sel = _mask(first1)
        both = h0 & h1
        c0, c1 = child[0], child[1]
        swap = np.bitwise_xor(c0, c1)
        swap &= sel
        near, far = np.bitwise_xor(c0, swap), np.bitwise_xor(c1, swap, out=swap)
        far_t = _select(sel, tn[0], tn[1])
        # Push the far child for every ray (a ray that met one child or none writes above its
        # top, unused), then the rays that met both are one deeper
        flat = sp * C
        flat += slot
        self.stack[flat] = far
        self.stack_t[flat] = far_t
        sp += both
        # Pop the rays that met no child (the entry below the one just written)
        popm = h0 | h1
        np.logical_not(popm, out=popm)
        flat -= C
        top = self.stack[flat]  # (an empty stack reads a wrapped, unused entry)
        cur = _select(_mask(popm), top, near, out=top)
        for round_ in range(self.pop_rounds):
            empty = popm & (sp == 0)
            popped = popm & ~empty
            sp -= popped
            m = _mask(empty)  # empty stacks: finished (cur = DONE by bits)
            cur &= ~m
            cur |= m & DONE
            if self.mode != "nearest" or round_ == self.pop_rounds - 1:
                break
            # The popped entry lies beyond the closest hit: pop again
            popm = popped & (self.stack_t[flat] > self.ray[7])
            if not popm.any():
                break
            flat -= C
            top = self.stack[flat]  # (an empty stack reads a wrapped, unused entry)
            cur = _select(_mask(popm), top, cur, out=top)
        self.cur = cur

    def refill(self) -> None:
        """Once ``POOL_IDLE_FRACTION`` of the pool (or all of it) is finished: waiting rays
        take the finished slots; once none wait, the pool is compacted."""
        done = self.cur == DONE
        n_done = int(np.count_nonzero(done))
        if not n_done or n_done < min(self.idle, tolerances.POOL_IDLE_FRACTION * len(done)):
            return
        done = np.flatnonzero(done)
        queue, fed = self.queue, self.fed
        take = min(len(done), len(queue) - fed)
        if take:
            d = done[:take]
            self.gid[d] = queue[fed : fed + take]
            self.ray[:, d] = self.ray_cols[:, fed : fed + take]
            self._begin(d, fed)
            self.fed = fed + take
            done = done[take:]
        if len(done):
            keep = np.flatnonzero(self.cur != DONE)
            self.gid, self.slot, self.cur, self.sp = (
                self.gid[keep], self.slot[keep], self.cur[keep], self.sp[keep])
            self.ray = np.take(self.ray, keep, axis=1)


def _push_wide(walk: _Stream, tn, hit, child) -> NDArray:
    """K-wide trees (:meth:`_Stream.advance`): the nearest child met next, the other children
    met pushed (far first). Returns the positions of the rays that met no child."""
    key = np.where(hit, tn, np.inf)
    near = np.argmin(key, axis=0)
    count_hit = np.count_nonzero(hit, axis=0)
    cols = np.arange(len(walk.cur))
    if count_hit.max(initial=0) > 1:
        hit[near, cols] = False
        # pushed far first: the stored tnear orders nothing, but culls on pop
        for j in range(walk.K - 1, -1, -1):
            pos = np.flatnonzero(hit[j])
            if len(pos):
                k = walk.sp[pos]
                flat = k * walk.C + walk.slot[pos]
                walk.stack[flat] = child[j, pos]
                walk.stack_t[flat] = key[j, pos]
                walk.sp[pos] = k + 1
    np.copyto(walk.cur, child[near, cols], where=walk.cur != DONE)
    return np.flatnonzero(count_hit == 0)


def _pop(walk: _Stream, s) -> None:
    """Pop the stacks of rays ``s`` (positions), skipping entries beyond the closest
    hit (up to ``POP_ROUNDS`` times); an empty stack finishes the ray."""
    cur, sp, ray = walk.cur, walk.sp, walk.ray
    for _ in range(walk.pop_rounds):
        if not len(s):
            break
        k = sp[s]
        empty = k == 0
        cur[s[empty]] = DONE
        s, k = s[~empty], k[~empty] - 1
        sp[s] = k
        flat = k * walk.C + walk.slot[s]
        cur[s] = walk.stack[flat]
        if walk.mode != "nearest":
            break
        s = s[walk.stack_t[flat] > ray[7, s]]


def _mask(b: NDArray) -> NDArray:
    """(A,) int32 bit mask of a bool array: all ones where True, 0 where False."""
    m = b.astype(np.int32)
    return np.negative(m, out=m)


def _select(mask: NDArray, a: NDArray, b: NDArray, out=None) -> NDArray:
    """``where(mask, a, b)`` by bits (``mask`` from :func:`_mask`): branch-free, so random
    masks cost no more than any other array operation (``np.where`` on a random mask is
    about 50 times slower than an addition). Float arrays are selected through their bits."""
    wide = a.dtype.itemsize == 8
    ai = a.view(np.int64 if wide else np.int32)
    bi = b.view(np.int64 if wide else np.int32)
    m = mask.astype(np.int64) if wide else mask
    r = np.bitwise_xor(ai, bi, out=None if out is None else out.view(ai.dtype))
    r &= m
    r ^= bi
    return r.view(a.dtype)


def _with_nan_column(nodes: NDArray, K: int) -> NDArray:
    """Node columns shifted by one behind a column 0 of NaN boxes.

    Traversal takes ``np.take(columns, cur, mode="clip")``: a leaf id (negative)
    clips to column 0, whose boxes are never met, so rays at leaves run through
    the same arithmetic as the others without a branch. Inner ids ``i`` become
    ``i + 1``.
    """
    cols = np.empty((7 * K, nodes.shape[1] + 1), dtype=np.float32)
    cols[: 6 * K, 0] = np.nan
    cols[6 * K :, 0] = np.int32(-1).view(np.float32)
    cols[:, 1:] = nodes
    ids = cols[6 * K :, 1:].view(np.int32)
    ids[ids >= 0] += 1
    return cols


def _cull32(t: NDArray) -> NDArray:
    """Float32 culling distance no smaller than ``t`` (widened by ``tolerances.SLAB_EPS32``)."""
    with np.errstate(over="ignore", invalid="ignore"):
        c = (t + np.abs(t) * tolerances.SLAB_EPS32).astype(np.float32)
        return np.nextafter(c, np.float32(np.inf))


def _cull64(t: NDArray) -> NDArray:
    """Float64 culling distance no smaller than ``t`` (widened by ``tolerances.SLAB_EPS``)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.nextafter(t + np.abs(t) * tolerances.SLAB_EPS, np.inf)


def _fold_leaf(t, u, v, items, which, offs, q, g_q, out, ray, shift):
    """:func:`fold_grouped`, then lower the culling distance of the rays that improved."""
    seg = fold_grouped(t, u, v, items, which, offs, g_q, out)
    if len(seg):
        pos, r = q[seg], g_q[seg]
        cull = _cull64 if ray.dtype == np.float64 else _cull32
        ray[7, pos] = np.minimum(ray[7, pos], cull(out.best_t[r] - shift[r]))
