"""The light buffer's candidate pairs of shadow rays and triangles, made and decided in chunks.

A mixed cell's ray is paired with its cell's triangles nearer the light than its origin (a
first round of the few nearest, then the rest for the rays still open) and with the triangles
near the light. Pairs are made a chunk of rays at a time (about ``LIGHT_BUFFER_CHUNK`` pairs,
so the gathered rows stay in cache), decided in the world by :func:`edges.classify`, and only
the unsure ones re-tested by the mesh's own test on the traversal's rays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..itembuffer import exact
from . import edges
from .grid import Buffer

#: Pairs counted per query, for reports and the benchmark: made, decided sure, re-tested.
COUNTS = {"pairs": 0, "looked": 0, "unsure": 0}


def test_mixed(batches, buffer: Buffer, rays, rows: NDArray, cell: NDArray, reach: NDArray, ray_table: NDArray,
               options, blocked: NDArray) -> None:
    """Mark in ``blocked`` the rays ``rows`` (R,) (cells ``cell``, origins' distances ``reach``,
    rows of ``ray_table`` (R, 10), :func:`edges.ray_table`) that a candidate blocks."""
    a, b = buffer.start[cell], buffer.start[cell + 1]
    rounds = ((0, tolerances.LIGHT_BUFFER_FIRST_ROUND), (tolerances.LIGHT_BUFFER_FIRST_ROUND, None))
    for lo, hi in rounds:  # (the nearest few of each list first, then the rest for the rays still open)
        first = np.minimum(a + lo, b)
        last = b if hi is None else np.minimum(a + hi, b)
        open_ = np.flatnonzero(~blocked[rows] & (last > first))
        for part in _chunks(last[open_] - first[open_]):  # (loop over chunks of rays)
            k = open_[part]
            count = last[k] - first[k]
            which = np.repeat(k, count)
            tri = buffer.tri[np.arange(count.sum()) - np.repeat(np.cumsum(count) - count - first[k], count)]
            keep = buffer.dmin[tri] <= reach[which]
            _decide(batches, buffer, rays, rows, which[keep], tri[keep], ray_table, options, blocked)
    near = buffer.near_tri
    if len(near):
        open_ = np.flatnonzero(~blocked[rows])
        for part in _chunks(np.full(len(open_), len(near))):
            k = open_[part]
            _decide(batches, buffer, rays, rows, np.repeat(k, len(near)), np.tile(near, len(k)), ray_table, options,
                    blocked)


def _chunks(count: NDArray):
    """Slices of consecutive rays with about ``LIGHT_BUFFER_CHUNK`` pairs each (``count`` (R,))."""
    ends = np.cumsum(count)
    step = tolerances.LIGHT_BUFFER_CHUNK
    cuts = np.searchsorted(ends, np.arange(step, ends[-1] if len(ends) else 0, step), side="right")
    edges_ = [0, *np.unique(cuts[(cuts > 0) & (cuts < len(count))]).tolist(), len(count)]
    return [slice(s, e) for s, e in zip(edges_[:-1], edges_[1:]) if e > s]


def _decide(batches, buffer: Buffer, rays, rows, which: NDArray, tri: NDArray, ray_table: NDArray, options,
            blocked: NDArray) -> None:
    """Decide the pairs (ray positions ``which`` into ``rows``, triangles ``tri``) of one chunk:
    a first look at the edges, then the plane's ``t`` for the pairs it leaves, then the exact
    test for the unsure."""
    live = np.flatnonzero(~blocked[rows[which]])
    which, tri = which[live], tri[live]
    COUNTS["pairs"] += len(tri)
    scale = float(np.abs(rays.origins[rows[which]]).max(initial=0.0))
    # (rows gathered whole, then read as columns: the fastest gather NumPy has)
    R = np.take(ray_table, which, axis=0)
    near = np.flatnonzero(~edges.outside(np.take(buffer.edge_table, tri, axis=0).T, R.T, scale))
    which, tri, R = which[near], tri[near], R[near]
    COUNTS["looked"] += len(tri)
    COUNTS["looked"] += len(tri)
    threshold = options.threshold if options.triangle == "lecture" else None
    hit, unsure = edges.classify(np.take(buffer.table, tri, axis=0).T, R.T, scale, threshold)
    blocked[rows[which[hit]]] = True
    unsure &= ~blocked[rows[which]]
    if unsure.any():
        COUNTS["unsure"] += int(unsure.sum())
        retest(batches, buffer, rays, rows[which[unsure]], tri[unsure], options, blocked)


def retest(batches, buffer: Buffer, rays, rows: NDArray, pairs: NDArray, options, blocked: NDArray) -> None:
    """Mark in ``blocked`` the rays ``rows`` (P,) whose pair with triangle ``pairs`` (P,) the
    mesh's own test hits (on the traversal's rays, :func:`rtcore.itembuffer.exact.tested`)."""
    bat = buffer.batch[pairs]
    order = np.argsort(bat, kind="stable")
    bounds = np.searchsorted(bat[order], np.arange(len(batches) + 1))
    for b, batch in enumerate(batches):  # (loop over mesh batches)
        at = order[bounds[b]:bounds[b + 1]]
        if not len(at):
            continue
        slot, face = np.divmod(buffer.item[pairs[at]], len(batch.mesh.faces))
        t, _, _ = exact.tested(batch, rays, rows[at], face, slot, options)
        blocked[rows[at][t < np.inf]] = True
