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
    scale = float(np.abs(rays.origins[rows]).max(initial=0.0))
    edges.set_rounding(buffer.edge_table, buffer.table, scale)
    rounds = ((0, tolerances.LIGHT_BUFFER_FIRST_ROUND), (tolerances.LIGHT_BUFFER_FIRST_ROUND, None))
    for lo, hi in rounds:  # (the nearest few of each list first, then the rest for the rays still open)
        first = np.minimum(a + lo, b)
        last = b if hi is None else np.minimum(a + hi, b)
        open_ = np.flatnonzero(~blocked[rows] & (last > first))
        unsure = []
        for part in chunks(last[open_] - first[open_]):  # (loop over chunks of rays)
            k = open_[part]
            count = last[k] - first[k]
            which = np.repeat(k, count)
            tri = buffer.tri[np.arange(count.sum()) - np.repeat(np.cumsum(count) - count - first[k], count)]
            keep = buffer.dmin[tri] <= reach[which]
            unsure.append(_decide(buffer, rays, rows, which[keep], tri[keep], ray_table, scale, options, blocked))
        retest_all(batches, buffer, rays, unsure, options, blocked)
    near = buffer.near_tri
    if len(near):
        open_ = np.flatnonzero(~blocked[rows])
        unsure = []
        for part in chunks(np.full(len(open_), len(near))):
            k = open_[part]
            unsure.append(_decide(buffer, rays, rows, np.repeat(k, len(near)), np.tile(near, len(k)), ray_table, scale,
                                  options, blocked))
        retest_all(batches, buffer, rays, unsure, options, blocked)


def retest_all(batches, buffer, rays, unsure: list, options, blocked: NDArray) -> None:
    """Re-test the unsure pairs of a round's chunks at once (``(rays, triangles)`` of each),
    those of rays still open."""
    if not unsure:
        return
    ray_ids, tri = np.concatenate([u[0] for u in unsure]), np.concatenate([u[1] for u in unsure])
    live = np.flatnonzero(~blocked[ray_ids])
    COUNTS["unsure"] += len(live)
    if len(live):
        retest(batches, buffer, rays, ray_ids[live], tri[live], options, blocked)


def chunks(count: NDArray):
    """Slices of consecutive rays with about ``LIGHT_BUFFER_CHUNK`` pairs each (``count`` (R,))."""
    ends = np.cumsum(count)
    step = tolerances.LIGHT_BUFFER_CHUNK
    cuts = np.searchsorted(ends, np.arange(step, ends[-1] if len(ends) else 0, step), side="right")
    edges_ = [0, *np.unique(cuts[(cuts > 0) & (cuts < len(count))]).tolist(), len(count)]
    return [slice(s, e) for s, e in zip(edges_[:-1], edges_[1:]) if e > s]


def _decide(buffer: Buffer, rays, rows, which: NDArray, tri: NDArray, ray_table: NDArray, scale: float, options,
            blocked: NDArray) -> tuple[NDArray, NDArray]:
    """Decide the pairs (ray positions ``which`` into ``rows``, triangles ``tri``) of one chunk:
    a first look at the edges, then the plane's ``t`` for the pairs it leaves. Returns the
    unsure pairs ``(ray ids, triangles)``, for the exact test."""
    live = np.flatnonzero(~blocked[rows[which]])
    which, tri = which[live], tri[live]
    COUNTS["pairs"] += len(tri)
    # (rows gathered whole, then read as columns: the fastest gather NumPy has)
    R = np.take(ray_table, which, axis=0)
    near = np.flatnonzero(~edges.outside(np.take(buffer.edge_table, tri, axis=0).T, R.T))
    which, tri, R = which[near], tri[near], R[near]
    COUNTS["looked"] += len(tri)
    threshold = options.threshold if options.triangle == "lecture" else None
    hit, unsure = edges.classify(np.take(buffer.table, tri, axis=0).T, R.T, scale, threshold)
    blocked[rows[which[hit]]] = True
    return rows[which[unsure]], tri[unsure]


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
