"""Packet traversal of a binary box tree for coherent rays (primary rays, shadow rays to a light).

The twin of the per-ray stream of :mod:`._tree` for rays that share work:

1. **packets** (:func:`coherent_order`): the rays are ordered along a Morton curve of their
   origins and directions (projected across the batch's mean direction), and every
   ``PACKET_SIZE`` consecutive rays form a packet (8x8 pixels for a camera's rays);
2. **descent** (:func:`_descend`): all packets go down the tree breadth-first, level by
   level; a node is tested once per packet with interval arithmetic (the packet's
   origins and ``1 / D`` as intervals bound every ray's slab ``t``), and the leaves met
   are listed per packet with a lower bound of their ``tnear``;
3. **leaves** (:func:`_leaf_rounds`): each packet takes its leaves near to far, one a
   round; a per-ray float64 slab test of the leaf box (culled by the ray's closest hit)
   chooses the rays that run the pair test; a packet stops when its next leaf lies
   beyond every ray's closest hit.

Every test is conservative (float64 with the relative slack ``SLAB_EPS`` of the root
test, on the same widened boxes), and the closest hit is folded with the same tie rule,
so the answer is the per-ray traversal's (and brute force's) to the last bit. Only the
"near" rays of :meth:`BoxTree._prepare` take packets; far rays keep the per-ray path.
"""

from __future__ import annotations

import contextlib
import contextvars

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ._slab import inverse_directions
from .results import expand_pairs, reduce_nearest

_COHERENT = contextvars.ContextVar("rtcore_coherent_rays", default=False)


@contextlib.contextmanager
def coherent(enabled: bool = True):
    """Within this block, BVH ``nearest`` and ``any`` queries trace their rays in packets.

    For batches whose rays are coherent (a camera's primary rays, shadow rays towards
    one point); results are the same either way, bit for bit.
    """
    token = _COHERENT.set(bool(enabled))
    try:
        yield
    finally:
        _COHERENT.reset(token)


def coherent_active() -> bool:
    """Whether the current block asked for packets (:func:`coherent`)."""
    return _COHERENT.get()


def coherent_order(origins: NDArray, directions: NDArray, reach: float = 1.0, size: int | None = None):
    """Rays grouped in packets of neighbours: cells of a 2D grid across the rays.

    Each ray ``O + D t`` (``origins, directions`` (Q, 3)) is placed at ``O + D * reach``
    (``reach`` about the scene's size), projected on two axes across the mean
    direction: neighbouring pixels of a camera (pinhole or orthographic) land in
    neighbouring places, and so do shadow rays from neighbouring points towards a
    light. The grid's cells hold about ``size`` (default ``PACKET_SIZE``) rays on
    average; a packet is a cell's rays of one direction octant (a packet never mixes
    signs of ``1 / D``), cut in pieces of ``size``.

    Returns
    -------
    order : (Q,) int64
        The rays packet after packet.
    start : (n,) int64
        First position (in ``order``) of each packet.
    """
    q = len(origins)
    size = tolerances.PACKET_SIZE if size is None else int(size)  # (tests ask for other sizes)
    if q == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    m = directions.sum(axis=0)
    m = m / np.linalg.norm(m) if np.linalg.norm(m) > 0 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(m, np.eye(3)[int(np.argmin(np.abs(m)))])
    e1 /= np.linalg.norm(e1)
    basis = np.stack((e1, np.cross(m, e1)), axis=1)  # (3, 2)
    # Grid cells of about PACKET_SIZE rays over the projected places (Q, 2)
    xy = origins @ basis
    xy += (directions @ basis) * reach
    low, high = xy.min(axis=0), xy.max(axis=0)
    span = np.maximum(high - low, 0.0)
    cell = max(float(np.sqrt(span[0] * span[1] * size / q)), float(span.max()) * size / q, 1e-300)
    cols = np.minimum((span[1] / cell) + 1, 2**20).astype(np.int64)
    ij = np.minimum(((xy - low) / cell), 2**20 - 1).astype(np.int64)
    octant = (directions[:, 0] < 0) * 4 + (directions[:, 1] < 0) * 2 + (directions[:, 2] < 0)
    key = (octant.astype(np.int64) << 42) | (ij[:, 0] * cols + ij[:, 1])
    order = np.argsort(key)
    key = key[order]
    # Cells cut in pieces of PACKET_SIZE
    cell_start = np.concatenate(([0], np.flatnonzero(key[1:] != key[:-1]) + 1))
    cell_len = np.diff(np.append(cell_start, q))
    pieces = (cell_len + size - 1) // size
    which = np.repeat(np.arange(len(cell_start)), pieces)
    rank = np.arange(len(which)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    return order, cell_start[which] + rank * size


def trace_packets(tree, rays, queue: NDArray, mode: str, pair_test, out) -> NDArray:
    """Trace the near rays ``queue`` (Q,) of ``rays`` through ``tree`` in packets.

    ``mode`` is ``"nearest"`` (closest hits folded into ``out``) or ``"any"``
    (``out.hit``); chunks of ``PACKET_CHUNK`` rays bound the memory. A chunk whose
    packets meet more than ``PACKET_LEAF_TARGET`` leaves each on average is left to
    the per-ray traversal: triangles much smaller than a packet's footprint, where
    every ray would test every leaf of its packet (measured: 86 leaves a packet at
    1.3M triangles, packets at half the per-ray speed).

    Returns
    -------
    traced : (Q,) bool
        The rays traced here (the others are left for the per-ray traversal).
    """
    reach = max(tree.extent, 1e-300)
    position, start = coherent_order(rays.origins[queue], rays.directions[queue], reach)
    order = queue[position]
    traced = np.ones(len(queue), dtype=bool)
    # Chunks of whole packets, about PACKET_CHUNK rays each
    bounds = np.searchsorted(start, np.arange(0, len(order), tolerances.PACKET_CHUNK))
    bounds = np.append(np.unique(bounds), len(start))
    for b0, b1 in zip(bounds[:-1], bounds[1:]):
        r0, r1 = start[b0], (start[b1] if b1 < len(start) else len(order))
        first = start[b0:b1] - r0
        if _too_many_leaves(tree, rays, order[r0:r1], first):
            traced[position[r0:r1]] = False
            continue
        pk = _Packets(tree, rays, order[r0:r1], first)
        _leaf_rounds(tree, rays, pk, _descend(tree, pk), mode, pair_test, out)
    return traced


def _too_many_leaves(tree, rays, ids: NDArray, start: NDArray, every: int = 8) -> bool:
    """Whether the packets ``start`` (n,) of rays ``ids`` meet more than ``PACKET_LEAF_TARGET``
    leaves each on average, estimated on every ``every``-th packet (a cheap descent)."""
    pick = np.arange(0, len(start), every)
    length = np.diff(np.append(start, len(ids)))[pick]
    first = np.cumsum(length) - length
    rows = np.repeat(start[pick] - first, length) + np.arange(int(length.sum()))
    sample = _Packets(tree, rays, ids[rows], first)
    return len(_descend(tree, sample)[0]) > tolerances.PACKET_LEAF_TARGET * len(pick)


class _Packets:
    """The rays of one chunk and their packets.

    ``gid`` (R,) rays (query indices), packet after packet; ``o, inv`` (3, R) origins
    relative to the tree's centre and ``1 / D``; ``cull`` (R,) each ray's culling
    distance (``tmax``, then its closest hit; ``-inf`` once an any-hit ray is done);
    ``start, count`` (n,) each packet's rays; ``bounds`` (16, n) the packet's intervals:
    the origin bounds giving the smallest and the largest slab ``t`` (3 + 3), ``1 / D``
    low (3), high (3), lowest ``tmin``, and 1 where ``1 / D > 0`` (3). The rays of a
    packet have no zero direction component and share the signs of their directions
    (:func:`coherent_order`).
    """

    def __init__(self, tree, rays, gid, start):
        r = len(gid)
        self.gid = gid
        self.positions = np.arange(r)
        self.o = (rays.origins[gid] - tree.center).T.copy()
        self.inv = inverse_directions(rays.directions[gid]).T.copy()
        self.tmin = rays.tmin[gid]
        self.cull = _widen_up(rays.tmax[gid])
        self.start = start
        self.count = np.diff(np.append(start, r))
        # Interval bounds of every packet's rays (one sign of 1 / D per axis in a packet)
        b = np.empty((16, len(self.start)))
        olo = np.minimum.reduceat(self.o, self.start, axis=1)
        ohi = np.maximum.reduceat(self.o, self.start, axis=1)
        pos = self.inv[:, self.start] > 0  # (3, n)
        b[0:3] = np.where(pos, ohi, olo)  # the origin bound giving the smallest t
        b[3:6] = np.where(pos, olo, ohi)  # ... the largest
        b[6:9] = np.minimum.reduceat(self.inv, self.start, axis=1)
        b[9:12] = np.maximum.reduceat(self.inv, self.start, axis=1)
        b[12] = np.minimum.reduceat(self.tmin, self.start)
        b[13:16] = pos
        self.bounds = b

    def packet_cull(self) -> NDArray:
        """(n,) the largest culling distance of each packet's rays."""
        return np.maximum.reduceat(self.cull, self.start)


def _widen_up(t: NDArray) -> NDArray:
    """Culling distances no smaller than ``t`` (relative ``SLAB_EPS``, one ulp up)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.nextafter(t + np.abs(t) * tolerances.SLAB_EPS, np.inf)


def _interval_slabs(lo, hi, b):
    """Bounds of every ray's slab interval over boxes ``lo, hi`` (3, K, F) for the packets'
    intervals ``b`` (14, F): ``tn_low, tf_high`` (K, F) with ``tn_low <= tnear`` and
    ``tf_high >= tfar`` of every ray of the packet (NaN for absent boxes).

    A packet's ``1 / D`` has one sign per axis, so on each axis the ray enters through
    one plane ``Xn`` and leaves through the other ``Xf``; ``(X - O) / D`` is monotonic in
    ``O`` and linear in ``1 / D``, so its bounds over the intervals are at their corners:
    ``(Xn - O') * (1/D low if Xn - O' >= 0 else 1/D high)`` (``O'`` the origin bound that
    gives the smallest value, row 0-2 of ``b``), and likewise for the largest.
    """
    tn = tf = None
    with np.errstate(invalid="ignore", over="ignore"):
        for a in range(3):
            pos = b[13 + a] > 0
            near, far = np.where(pos, lo[a], hi[a]), np.where(pos, hi[a], lo[a])
            ilo, ihi = b[6 + a], b[9 + a]
            dn = near - b[a]
            low = dn * np.where(dn >= 0, ilo, ihi)
            df = far - b[3 + a]
            high = df * np.where(df >= 0, ihi, ilo)
            tn = low if tn is None else np.maximum(tn, low)
            tf = high if tf is None else np.minimum(tf, high)
        tn -= np.abs(tn) * tolerances.SLAB_EPS
        tf += np.abs(tf) * tolerances.SLAB_EPS
    return tn, tf


def _descend(tree, pk: _Packets):
    """Breadth-first descent of every packet, one tree level a step.

    Returns
    -------
    leaves : tuple ``(packet, leaf, tn, box)``
        ``packet, leaf`` (L,) int64, ``tn`` (L,) a lower bound of the leaf box's
        ``tnear`` for every ray of the packet, ``box`` (6, L) float64 its corners
        relative to ``center``; sorted by packet, then ``tn``.
    """
    n = len(pk.start)
    cull = pk.packet_cull()
    lp, ll, lt, lb = [], [], [], []
    if tree.root < 0:  # a single leaf: its box is the root box
        box = np.concatenate((tree.root_lo - tree.center, tree.root_hi - tree.center))
        lp.append(np.arange(n))
        ll.append(np.zeros(n, dtype=np.int64))
        lt.append(np.full(n, -np.inf))
        lb.append(np.repeat(box[:, None], n, axis=1))
        front_pk = np.zeros(0, dtype=np.int64)
    else:
        front_pk = np.arange(n)
    front_node = np.full(len(front_pk), tree.root + 1, dtype=np.int64)
    while len(front_pk):
        # The frontier's nodes: both children's boxes (3, 2, F) and ids (2, F)
        rec = np.take(tree._columns, front_node, axis=1)
        box = rec[:12].astype(np.float64).reshape(3, 2, 2, -1)
        lo, hi = box[:, 0], box[:, 1]
        child = rec[12:].view(np.int32).astype(np.int64)
        b = np.take(pk.bounds, front_pk, axis=1)
        tn, tf = _interval_slabs(lo, hi, b)
        tn = np.maximum(tn, b[12])
        met = ~(tn > tf) & ~(tn > cull[front_pk]) & ~np.isnan(lo[0])
        # Leaves met are listed; inner children met are the next frontier
        leaf = met & (child < 0)
        kk, ff = np.nonzero(leaf)
        if len(ff):
            lp.append(front_pk[ff])
            ll.append(-1 - child[kk, ff])
            lt.append(tn[kk, ff])
            lb.append(np.concatenate((lo[:, kk, ff], hi[:, kk, ff])))
        kk, ff = np.nonzero(met & (child >= 0))
        front_pk, front_node = front_pk[ff], child[kk, ff]
    if not lp:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0), np.zeros((6, 0))
    packet, leaf, tn, box = np.concatenate(lp), np.concatenate(ll), np.concatenate(lt), np.concatenate(lb, axis=1)
    with np.errstate(invalid="ignore"):
        order = np.lexsort((np.nan_to_num(tn, nan=-np.inf), packet))
    return packet[order], leaf[order], tn[order], box[:, order]


def _leaf_rounds(tree, rays, pk: _Packets, leaves, mode, pair_test, out) -> None:
    """Every packet's leaves near to far, a few leaves per packet a round (1, 1, 2, 4 ...
    up to ``PACKET_LEAVES``: packets that find no hit soon, as the grazing rays over a
    terrain, take bigger steps); each ray folds its closest hit (or its any-hit) after
    every round and culls the leaves of the next."""
    packet, leaf, leaf_tn, leaf_box = leaves
    n = len(pk.start)
    nxt = np.searchsorted(packet, np.arange(n))
    end = np.searchsorted(packet, np.arange(n), side="right")
    step = np.ones(n, dtype=np.int64)
    active = np.flatnonzero(nxt < end)
    rounds = 0
    while len(active):
        # This round's (packet, leaf) entries; a leaf beyond every ray's closest hit ends its packet
        take = np.minimum(step[active], end[active] - nxt[active])
        e_pk = np.repeat(active, take)
        e_j = np.repeat(nxt[active] - (np.cumsum(take) - take), take) + np.arange(len(e_pk))
        beyond = leaf_tn[e_j] > pk.packet_cull()[e_pk]
        end[e_pk[beyond]] = 0
        e_pk, e_j = e_pk[~beyond], e_j[~beyond]
        # Each entry's rays, tested against the leaf box
        which, _, slots = expand_pairs(pk.start[e_pk], pk.count[e_pk], pk.positions)
        met = _leaf_box_test(pk, slots, np.take(leaf_box, e_j[which], axis=1))
        slots, lid = slots[met], leaf[e_j[which[met]]]
        if len(slots):
            _pair_tests(tree, rays, pk, slots, lid, mode, pair_test, out)
        nxt[active] += take
        rounds += 1
        if rounds > 1:
            step[active] = np.minimum(2 * step[active], tolerances.PACKET_LEAVES)
        active = active[nxt[active] < end[active]]


def _leaf_box_test(pk: _Packets, slots: NDArray, box: NDArray) -> NDArray:
    """(M,) bool: float64 slab test of rays ``slots`` against leaf boxes ``box`` (6, M),
    culled by each ray's closest hit (as :func:`~rtcore.accel._slab.slab64`)."""
    o = np.take(pk.o, slots, axis=1)
    inv = np.take(pk.inv, slots, axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        t1 = (box[0:3] - o) * inv
        t2 = (box[3:6] - o) * inv
        tn = np.minimum(t1, t2)
        tf = np.maximum(t1, t2, out=t2)
        tnear = np.maximum(np.maximum(tn[0], tn[1]), np.maximum(tn[2], pk.tmin[slots]))
        tfar = np.minimum(np.minimum(tf[0], tf[1]), tf[2])
        tfar += np.abs(tfar) * tolerances.SLAB_EPS
        tnear -= np.abs(tnear) * tolerances.SLAB_EPS
        return (tnear <= tfar) & (tnear <= pk.cull[slots])


def _pair_tests(tree, rays, pk: _Packets, slots, lid, mode, pair_test, out) -> None:
    """The pair test of rays ``slots`` (M,) with the items of leaves ``lid`` (M,) (a ray may
    come with several leaves), folded into ``out``; the rays' culling distances follow."""
    which, offs, items = expand_pairs(tree.leaf_start[lid], tree.leaf_count[lid], tree.leaf_items)
    g = pk.gid[slots]
    pr = g[which]
    tt, uu, vv = pair_test(pr, items, np.take(rays.origins, pr, axis=0),
                           np.take(rays.directions, pr, axis=0), rays.tmin[pr], rays.tmax[pr])
    # The closest pair of each (ray, leaf): the first at its smallest t (items sorted in a leaf)
    leaf_t = np.minimum.reduceat(tt, offs)
    got = leaf_t < np.inf
    if mode == "any":
        out.hit[g[got]] = True
        pk.cull[slots[got]] = -np.inf
        return
    at_min = np.flatnonzero((tt == leaf_t[which]) & (tt < np.inf))
    first = np.ones(len(at_min), dtype=bool)
    first[1:] = which[at_min[1:]] != which[at_min[:-1]]
    win = at_min[first]
    # Folded over the ray's leaves and its earlier hits: smaller t, then lower item
    reduce_nearest(pr[win], items[win], tt[win], uu[win], vv[win],
                   out.best_t, out.best_item, out.best_u, out.best_v)
    s = slots[which[win]]
    pk.cull[s] = np.minimum(pk.cull[s], _widen_up(out.best_t[pr[win]]))
