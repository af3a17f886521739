"""Many instances of one shape, traced together: the vectorised top level (§13 under §15).

A geometry-nodes scatter exports hundreds or thousands of :class:`~rtcore.shapes.instance.Instance`
objects sharing one mesh. Traced object by object, each costs a Python call and a walk
through the mesh's tree for a handful of rays. Here the objects whose shapes are chains of
instances (``Instance(leaf, M)``, or ``Instance(Instance(leaf, A), B)``: the chain's depth)
over the *same* leaf shape object, at the same depth, form a :class:`Group`, and the
(ray, object) pairs the scene's top level hands out for a group are traced at once:

1. **nearest box first**: the pairs are sorted by ray and by where the ray enters the member's
   (widened) world box; each ray's first pair goes in a first round, the others in a second,
   where a pair whose box begins beyond the ray's nearest hit so far is not traced at all
   (the culling that the object-by-object loop gets from its order);
2. **to object space** in one batch per chain level: the pairs' ``object_from_world``
   matrices gathered ``(P, 3, 4)`` and :func:`rtcore.shapes.instance.rays_to_object` (the very
   arithmetic of :meth:`Instance.to_object <rtcore.shapes.instance.Instance.to_object>`, so every
   pair gets the bits its own instance would give);
3. **one call** of the leaf's query per round, whose rays are the concatenation of the pairs'
   object-space rays (the leaf's structure is shared by all the pairs);
4. **back and folded**: ``t / |M⁻¹·D|`` and inverse-transpose normals level by level, then
   the nearest hit per ray (:func:`fold_nearest`: smaller ``t``, or equal ``t`` and the lower
   object id, the scene's rule), with the object id of the pair's instance.

Pairs go in chunks of :data:`rtcore.tolerances.GROUP_CHUNK` (then a round makes one call per chunk). Rays are
culled by the nearest hit found so far, loosened by :data:`rtcore.tolerances.CULL_SLACK` (:func:`cull_bound`)
so that the cull never drops a hit the tie rule would keep. :meth:`Scene.intersect(per_object=True)
<rtcore.scene.Scene.intersect>` is the slow twin (one call per object); the tests compare
both per ray. Any-hit queries (:func:`any_hit`) take the same two rounds, the second for the
rays still open.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import accel, tolerances
from ..accel import inverse_directions, slab64
from .instance import Instance, normals_to_world, rays_to_object
from ..rays import Hits, Rays, TraceOptions
from .base import Shape



@dataclass
class Group:
    """Scene objects that are instance chains of one depth over one shared leaf shape.

    Attributes
    ----------
    shape : Shape
        The shared leaf (a mesh, usually), traced once per chunk of pairs.
    objects : (G,) int64
        The members' scene object ids, ascending.
    object_from_world : (D, G, 3, 4) float64
        Each member's chain of ``object_from_world`` matrices (top three rows), level 0
        the outermost instance (the one the scene holds).
    singular : (G,) bool
        Members with a singular matrix somewhere in the chain (never hit).
    lo, hi : (G, 3) float64
        The members' world boxes, widened as the top level widens them
        (:func:`rtcore.accel.widened_boxes`; ``±inf`` for unbounded members).
    """

    shape: Shape
    objects: NDArray
    object_from_world: NDArray
    singular: NDArray
    lo: NDArray
    hi: NDArray


@dataclass
class Plan:
    """The groups of a scene and, per object, which group it is in.

    Attributes
    ----------
    groups : list of Group
    group_of : (n,) int64
        Group of each scene object, ``-1`` for an object traced on its own.
    slot : (n,) int64
        Position of each object among its group's members (``-1`` when alone).
    """

    groups: list
    group_of: NDArray
    slot: NDArray


def chain(shape: Shape) -> tuple[Shape, list[Instance]]:
    """``(leaf, instances)``: the shape under a chain of instances, and the chain, outermost first."""
    instances = []
    while isinstance(shape, Instance):
        instances.append(shape)
        shape = shape.shape
    return shape, instances


def plan(shapes: Sequence[Shape]) -> Plan:
    """Group the scene's object shapes ``shapes`` by (leaf shape, chain depth).

    Only chains of depth >= 1 group; a group needs :data:`GROUP_MIN` members.
    """
    n = len(shapes)
    members: dict[tuple[int, int], list[int]] = {}
    chains = [chain(s) for s in shapes]
    for k, (leaf, instances) in enumerate(chains):
        if instances:
            members.setdefault((id(leaf), len(instances)), []).append(k)
    groups, group_of, slot = [], np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64)
    for (_, depth), objects in members.items():
        if len(objects) < tolerances.GROUP_MIN:
            continue
        links = [chains[k][1] for k in objects]
        matrices = np.array([[inst.object_from_world[:3] for inst in c] for c in links])  # (G, D, 3, 4)
        singular = np.array([any(inst.singular for inst in c) for c in links])
        group_of[objects] = len(groups)
        slot[objects] = np.arange(len(objects))
        boxes = np.array([shapes[k].bounds() for k in objects])
        lo, hi = accel.widened_boxes(boxes[:, 0], boxes[:, 1])
        groups.append(Group(chains[objects[0]][0], np.array(objects, dtype=np.int64),
                            np.ascontiguousarray(matrices.transpose(1, 0, 2, 3)), singular, lo, hi))
    return Plan(groups, group_of, slot)


def cull_bound(tmax: NDArray, best_t: NDArray) -> NDArray:
    """(N,) ``min(tmax, t + |t| * CULL_SLACK)``: how far a ray whose nearest hit so far is
    at ``best_t`` (``inf``: none) still needs to look."""
    with np.errstate(invalid="ignore"):
        loose = best_t + np.abs(best_t) * tolerances.CULL_SLACK
    return np.minimum(tmax, np.where(np.isfinite(best_t), loose, np.inf))


def fold_nearest(best: Hits, ray_ids: NDArray, hits: Hits) -> None:
    """Fold hit records ``hits`` (one per pair, ``hits.obj`` the object ids, all hits) of rays
    ``ray_ids`` (P,) into ``best`` in place.

    A record wins when its ``t`` is smaller, or equal with a lower object id, so the result
    does not depend on the order objects and groups are traced in.
    """
    if not len(ray_ids):
        return
    # Sort by (ray, t, object): the first record of each ray is its best
    order = np.lexsort((hits.obj, hits.t, ray_ids))
    first = np.ones(len(order), dtype=bool)
    first[1:] = ray_ids[order[1:]] != ray_ids[order[:-1]]
    pick = order[first]
    r, t, k = ray_ids[pick], hits.t[pick], hits.obj[pick]
    better = (t < best.t[r]) | ((t == best.t[r]) & (k < best.obj[r]))
    best.assign(r[better], hits.subset(pick[better]))


def _to_leaf(group: Group, slots: NDArray, rays: Rays, ray_ids: NDArray, tmax: NDArray):
    """The pairs' rays in the leaf's space: ``(leaf rays, matrices per level, scales per level)``."""
    O, D, tmin = rays.origins[ray_ids], rays.directions[ray_ids], rays.tmin[ray_ids]
    matrices, scales = [], []
    for level in group.object_from_world:  # (loop over chain levels)
        M = level[slots]  # (P, 3, 4)
        O, D, tmin, tmax, scale = rays_to_object(M, O, D, tmin, tmax)
        matrices.append(M)
        scales.append(scale)
    ids = None if rays.ids is None else rays.ids[ray_ids]
    return Rays(O, D, tmin, tmax, ids), matrices, scales


def _chunks(group: Group, slots: NDArray, ray_ids: NDArray):
    """``(slots, ray_ids)`` of the group's non-singular pairs, in chunks of :data:`GROUP_CHUNK`."""
    live = ~group.singular[slots]
    slots, ray_ids = slots[live], ray_ids[live]
    for start in range(0, len(slots), tolerances.GROUP_CHUNK):
        yield slots[start : start + tolerances.GROUP_CHUNK], ray_ids[start : start + tolerances.GROUP_CHUNK]


def _by_entry(group: Group, rays: Rays, ray_ids: NDArray, slots: NDArray):
    """The pairs sorted by ray then by box entry: ``ray_ids, slots, tnear, rank`` (P,), ``rank``
    0 for the member whose (widened) world box the ray enters first, 1 for the next, ..."""
    O, D = rays.origins[ray_ids], rays.directions[ray_ids]
    _, tnear, _ = slab64(O, inverse_directions(D), group.lo[slots], group.hi[slots], rays.tmin[ray_ids],
                         rays.tmax[ray_ids])
    order = np.lexsort((tnear, ray_ids))
    ray_ids, slots, tnear = ray_ids[order], slots[order], tnear[order]
    # Rank of each pair among its ray's: position minus the position of the ray's first pair
    position = np.arange(len(order))
    first = np.ones(len(order), dtype=bool)
    first[1:] = ray_ids[1:] != ray_ids[:-1]
    rank = position - np.maximum.accumulate(np.where(first, position, 0))
    return ray_ids, slots, tnear, rank


def _rounds(rank: NDArray):
    """(P,) masks of the pairs of each round: rank 0, 1, .. ENTRY_ROUNDS - 1, then the rest."""
    for r in range(tolerances.ENTRY_ROUNDS):
        yield rank == r
    yield rank >= tolerances.ENTRY_ROUNDS


def nearest(group: Group, rays: Rays, ray_ids: NDArray, slots: NDArray, best: Hits,
            options: TraceOptions) -> None:
    """Trace the group's pairs and fold their nearest hits into ``best`` (in place).

    In rounds: each ray's pair whose box it enters first, then the second, ..., each round
    culled by the hits found before it (a pair whose box the ray enters beyond its nearest
    hit is not traced: no hit inside the box can be nearer, or as near).

    Parameters
    ----------
    group : Group
    rays : Rays
        The scene query's rays (N).
    ray_ids, slots : (P,) int64
        The pairs: a ray and a member (its position in ``group.objects``).
    best : Hits
        (N) records, the nearest hits so far (culls the pairs' rays).
    options : TraceOptions
    """
    ray_ids, slots, tnear, rank = _by_entry(group, rays, ray_ids, slots)
    for this_round in _rounds(rank):
        # Pairs of the round whose box begins before the ray's nearest hit (NaN: kept)
        live = this_round & ~(tnear > cull_bound(rays.tmax[ray_ids], best.t[ray_ids]))
        for slot, ray in _chunks(group, slots[live], ray_ids[live]):
            _trace_nearest(group, rays, ray, slot, best, options)


def _trace_nearest(group: Group, rays: Rays, ray: NDArray, slot: NDArray, best: Hits,
                   options: TraceOptions) -> None:
    """One call of the leaf's nearest-hit query for pairs ``(ray, slot)`` (P,), folded into ``best``."""
    local, matrices, scales = _to_leaf(group, slot, rays, ray, cull_bound(rays.tmax[ray], best.t[ray]))
    # Per-ray traversal even for a camera's rays: the pairs' object-space rays come from many
    # instances' points of view (measured, 240 instances, 320x240: 1.9 s, in packets 2.1-2.5 s)
    with accel.coherent(False):
        hits = group.shape.intersect(local, options)
    rows = np.flatnonzero(np.isfinite(hits.t))
    t, normal, shading = hits.t[rows], hits.normal[rows], hits.shading_normal[rows]
    # Back to the world, innermost level first: t' / |M⁻¹·D|, inverse-transpose normals
    for M, scale in zip(reversed(matrices), reversed(scales)):
        with np.errstate(invalid="ignore", over="ignore"):
            t = t / scale[rows]
        t[~np.isfinite(t)] = np.inf
        normal = normals_to_world(M[rows], normal)
        shading = normals_to_world(M[rows], shading)
    found = np.isfinite(t)
    rows = rows[found]
    folded = Hits(t[found], hits.prim[rows], hits.uv[rows], normal[found], shading[found],
                  group.objects[slot[rows]])
    fold_nearest(best, ray[rows], folded)


def any_hit(group: Group, rays: Rays, ray_ids: NDArray, slots: NDArray, blocked: NDArray,
            options: TraceOptions) -> None:
    """Mark in ``blocked`` (N,) bool, in place, the rays of the group's pairs (``ray_ids``,
    ``slots`` (P,)) that something of the group blocks within ``(tmin, tmax)``.

    In rounds as :func:`nearest` (each ray's nearest box first), each for the rays still
    open: pairs of rays already blocked are skipped."""
    ray_ids, slots, _, rank = _by_entry(group, rays, ray_ids, slots)
    for this_round in _rounds(rank):
        live = this_round & ~blocked[ray_ids]
        for slot, ray in _chunks(group, slots[live], ray_ids[live]):
            local, _, _ = _to_leaf(group, slot, rays, ray, rays.tmax[ray])
            with accel.coherent(False):  # (per ray, as in _trace_nearest)
                blocked[ray[group.shape.occluded(local, options)]] = True
