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

**Instances as arrays.** A scatter of a hundred thousand instances is not a hundred thousand
objects: :class:`InstanceArray` is one shape placed ``G`` times, its matrices one ``(G, 4, 4)``
array (what the add-on reads from a geometry-nodes scatter and the scene file stores). It is
one scene object (one name, pass index and material); inside it, a structure over its
members' boxes hands out (ray, member) pairs and :func:`nearest` traces them as a
:class:`Group` whose members are the array's rows: the nearest hit, equal ``t`` to the lower
row. Its slow twin is the same placements as ``G`` objects of one :class:`~rtcore.shapes.instance.Instance`
each (``tests/test_instances_grouped.py`` compares the two per pixel).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import accel, tolerances
from ..accel import inverse_directions, slab64
from .instance import SINGULAR_CONDITION, Instance, affine_inverse, normals_to_world, rays_to_object
from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions
from .base import Shape

#: Rays times members tested at once when an :class:`InstanceArray` pairs them without a
#: structure (``accel="none"``).
BRUTE_PAIRS_CHUNK = 1 << 22
#: Rays from one eye (and rows of an array) from which :func:`eye_pairs` pairs them by direction.
EYE_PAIRS_MIN = 64
#: Rays per direction cell of :func:`eye_pairs` (about).
EYE_RAYS_PER_CELL = 4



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


def _by_entry(group: Group, rays: Rays, ray_ids: NDArray, slots: NDArray, tnear: NDArray | None = None):
    """The pairs sorted by ray then by box entry: ``ray_ids, slots, tnear, rank`` (P,), ``rank``
    0 for the member whose (widened) world box the ray enters first, 1 for the next, ...
    (``tnear`` (P,): the entries if the pairing found them already, :func:`eye_pairs`)."""
    if tnear is None:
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
            options: TraceOptions, tnear: NDArray | None = None) -> None:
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
    tnear : (P,) float64, optional
        Where each pair's ray enters its member's widened box, if the pairing found it.
    """
    ray_ids, slots, tnear, rank = _by_entry(group, rays, ray_ids, slots, tnear)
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
                  group.objects[slot[rows]], hits.instance[rows])
    fold_nearest(best, ray[rows], folded)


def any_hit(group: Group, rays: Rays, ray_ids: NDArray, slots: NDArray, blocked: NDArray,
            options: TraceOptions, tnear: NDArray | None = None) -> None:
    """Mark in ``blocked`` (N,) bool, in place, the rays of the group's pairs (``ray_ids``,
    ``slots`` (P,)) that something of the group blocks within ``(tmin, tmax)``.

    In rounds as :func:`nearest` (each ray's nearest box first), each for the rays still
    open: pairs of rays already blocked are skipped."""
    ray_ids, slots, _, rank = _by_entry(group, rays, ray_ids, slots, tnear)
    for this_round in _rounds(rank):
        live = this_round & ~blocked[ray_ids]
        for slot, ray in _chunks(group, slots[live], ray_ids[live]):
            local, _, _ = _to_leaf(group, slot, rays, ray, rays.tmax[ray])
            with accel.coherent(False):  # (per ray, as in _trace_nearest)
                blocked[ray[group.shape.occluded(local, options)]] = True


# -- many instances of one shape as arrays --------------------------------------------------


class InstanceArray(Shape):
    """``shape`` placed in the world once per matrix of ``matrices``: G instances as arrays.

    Parameters
    ----------
    shape : Shape
        The shared shape (a mesh, usually; any shape), never copied.
    matrices : (G, 4, 4) or (G, 3, 4) array_like
        ``world_from_object`` of each instance; a 4x4's last row must be ``(0, 0, 0, 1)``.
    random : (G,) array_like, optional
        Each instance's Object Info Random, in [0, 1] (Blender: its depsgraph ``random_id``,
        :func:`rtcore.procedural.object_random`); None: the scene object's for every row.
    colors : (G, 4) array_like, optional
        Each instance's Object Info Color and Alpha (RGBA); None: the scene object's.

    Attributes
    ----------
    world_from_object, object_from_world : (G, 4, 4) float64
        Each row's matrix and its inverse (zeros for a singular row), the very bits an
        :class:`~rtcore.shapes.instance.Instance` of that matrix holds.
    singular : (G,) bool
        Rows whose matrix flattens space (never hit, as a singular Instance).
    random : (G,) float64 or None
    colors : (G, 4) float64 or None

    A hit on the array names its row (:attr:`rtcore.rays.Hits.instance`): shading reads the
    row's matrix and values there (:func:`placement`).
    """

    kind = "instances"
    FIELDS = (("shape", "matrices"), ("random", "colors"))
    FIELDS_SINCE = {"random": 6, "colors": 6}  # rtcore.scenefile.VERSION_INSTANCE_VALUES
    SINCE = 3  # rtcore.scenefile.VERSION_INSTANCES
    PLURAL = "instance arrays"

    def __init__(self, shape: Shape, matrices, random=None, colors=None):
        if not isinstance(shape, Shape):
            raise TypeError(f"instance array shape: expected a Shape, got {type(shape).__name__}")
        M = _matrices(matrices)
        self.shape = shape
        self.world_from_object = M
        inverse, condition = affine_inverse(M)
        self.singular = ~(condition < SINGULAR_CONDITION)
        inverse[self.singular] = 0.0
        self.object_from_world = inverse
        self.random = None if random is None else _per_row(random, len(M), (), "random", (0.0, 1.0))
        self.colors = None if colors is None else _per_row(colors, len(M), (4,), "colors")
        self._top: dict = {}

    def has_values(self) -> bool:
        """Whether the rows carry Object Info values of their own (a scene file of version 6 holds them)."""
        return self.random is not None or self.colors is not None

    def rows(self, rows: NDArray) -> "InstanceArray":
        """The array of only ``rows`` (K,) (their matrices and values), the shape shared."""
        return InstanceArray(self.shape, self.world_from_object[rows],
                             None if self.random is None else self.random[rows],
                             None if self.colors is None else self.colors[rows])

    def __len__(self) -> int:
        return len(self.world_from_object)

    def children(self):
        return (self.shape,)

    def to_entry(self, out) -> dict:
        """The shared shape's index and the rows' top three matrix rows, (G, 3, 4), in the ``.npz``;
        the rows' Object Info values (G,) and (G, 4) when they have their own."""
        matrices = np.ascontiguousarray(self.world_from_object[:, :3], dtype=np.float64)
        entry = {"shape": out.ref(self.shape), "matrices": out.array("matrices", matrices)}
        for name in ("random", "colors"):
            if getattr(self, name) is not None:
                entry[name] = out.array(name, np.ascontiguousarray(getattr(self, name), dtype=np.float64))
        return entry

    @classmethod
    def from_entry(cls, f: dict, read) -> "InstanceArray":
        shape = read.shape(f["shape"])
        matrices = read.array(f["matrices"], "float", ((None, 3, 4), (None, 4, 4)))
        values = {name: read.array(f[name], "float", (shapes,)) for name, shapes in
                  (("random", (None,)), ("colors", (None, 4))) if name in f}
        try:
            M = _matrices(matrices)
        except (ValueError, TypeError) as exc:  # a row's matrix: the field's error
            f["matrices"].fail(str(exc))
        try:
            return cls(shape, M, **values)
        except (ValueError, TypeError) as exc:  # the rows' values: the field's error
            f[next(name for name in ("random", "colors") if name in str(exc))].fail(str(exc))

    def instances(self) -> list[Instance]:
        """The slow twin: one :class:`~rtcore.shapes.instance.Instance` per row (for tests and explain)."""
        return [Instance(self.shape, M) for M in self.world_from_object]

    # -- bounds ------------------------------------------------------------------------

    def member_boxes(self) -> tuple[NDArray, NDArray]:
        """``(lo, hi)`` (G, 3): each row's world box (the shape's box through its matrix:
        centre moved, half extent through ``|M|``); ``+inf, -inf`` (empty) for a singular row
        or an empty shape, ``-inf, +inf`` for an unbounded shape."""
        if "boxes" not in self._top:
            g = len(self)
            lo, hi = np.asarray(self.shape.bounds(), dtype=np.float64)
            if (lo > hi).any():
                box = np.full((g, 3), np.inf), np.full((g, 3), -np.inf)
            elif not (np.isfinite(lo).all() and np.isfinite(hi).all()):
                box = np.full((g, 3), -np.inf), np.full((g, 3), np.inf)
            else:
                M = self.world_from_object
                centre, half = (lo + hi) / 2, (hi - lo) / 2
                # Centre to the world, half extent through |M|, rounded outward by a few ulps
                c = M[:, :3, :3] @ centre + M[:, :3, 3]
                e = np.abs(M[:, :3, :3]) @ half
                pad = 4 * np.finfo(np.float64).eps * (np.abs(c) + e)
                box = c - e - pad, c + e + pad
                box[0][self.singular], box[1][self.singular] = np.inf, -np.inf
            self._top["boxes"] = box
        return self._top["boxes"]

    def bounds(self) -> NDArray:
        lo, hi = self.member_boxes()
        live = ~(lo > hi).any(axis=1)
        if not live.any():
            return np.array([[np.inf] * 3, [-np.inf] * 3])
        return np.stack((lo[live].min(axis=0), hi[live].max(axis=0)))

    # -- the members as a group, and the pairs a structure over their boxes hands out -----

    def group(self) -> Group:
        """The rows as a :class:`Group` (depth 1, member ids the row numbers)."""
        if "group" not in self._top:
            lo, hi = self.member_boxes()
            wide_lo, wide_hi = accel.widened_boxes(lo, hi)
            self._top["group"] = Group(self.shape, np.arange(len(self), dtype=np.int64),
                                       np.ascontiguousarray(self.object_from_world[None, :, :3]),
                                       self.singular, wide_lo, wide_hi)
        return self._top["group"]

    def structure(self, kind: str):
        """``(structure over the bounded rows or None, their rows (B,), unbounded rows (U,))``,
        built once per ``kind`` (``"none"``: no structure, the boxes tested directly)."""
        if kind not in self._top:
            lo, hi = self.member_boxes()
            finite = np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1)
            empty = (lo > hi).any(axis=1)
            bounded, unbounded = np.flatnonzero(finite & ~empty), np.flatnonzero(~finite & ~empty)
            structure = None
            if kind != "none" and len(bounded):
                params = {"leaf_size": tolerances.TOP_LEVEL_LEAF_SIZE} if kind == "bvh" else {}
                structure = accel.build(kind, lo[bounded], hi[bounded], **params)
            self._top[kind] = (structure, bounded, unbounded)
        return self._top[kind]

    def prepare(self, options: TraceOptions = DEFAULT_OPTIONS) -> None:
        """The rows as a group; the structure over their boxes waits for rays not from one eye
        (:func:`eye_pairs` pairs a camera's rays without it)."""
        self.group()

    def pairs(self, rays: Rays, options: TraceOptions, entry: bool = False) -> tuple:
        """``(ray ids, rows)`` (P,) of every (valid ray, row) whose (widened) box the ray meets
        (a few more from one eye, :func:`eye_pairs`: their traced hits are the same); with
        ``entry``, and ``tnear`` (P,) where each ray enters its row's box (None when the pairing
        did not find it)."""
        valid = np.flatnonzero(rays.valid)
        eye = eye_frame(rays, valid) if options.accel != "none" and len(self) >= EYE_PAIRS_MIN else None
        if eye is not None:
            return eye_pairs(self.group(), rays, valid, *eye, entry=entry)
        found = self._structure_pairs(rays, options, valid)
        return (*found, None) if entry else found

    def _structure_pairs(self, rays: Rays, options: TraceOptions, valid: NDArray) -> tuple[NDArray, NDArray]:
        """:meth:`pairs` of rays not from one eye: through the structure over the rows' boxes."""
        structure, bounded, unbounded = self.structure(options.accel)
        ray_parts, row_parts = [np.tile(valid, len(unbounded))], [np.repeat(unbounded, len(valid))]
        if structure is not None and len(valid):
            ray, item = structure.candidates(rays.subset(valid))
            ray_parts.append(valid[ray])
            row_parts.append(bounded[item])
        elif len(bounded) and len(valid):
            # No structure: every box against every ray, a chunk of rows at a time
            group, sub = self.group(), rays.subset(valid)
            step = max(1, BRUTE_PAIRS_CHUNK // len(valid))
            for start in range(0, len(bounded), step):
                rows = bounded[start : start + step]
                box, ray = np.nonzero(accel.boxes_met(sub, group.lo[rows], group.hi[rows]))
                ray_parts.append(valid[ray])
                row_parts.append(rows[box])
        return np.concatenate(ray_parts), np.concatenate(row_parts)

    # -- queries ---------------------------------------------------------------------------

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        """Nearest hit over the rows; equal ``t`` goes to the lower row. ``Hits.instance`` names
        the row (and ``Hits.obj`` holds it too until the scene sets its object id)."""
        best = Hits.miss(len(rays))
        ray_ids, rows, tnear = self.pairs(rays, options, entry=True)
        if len(ray_ids):
            nearest(self.group(), rays, ray_ids, rows, best, options, tnear)
        best.instance = best.obj.copy()
        return best

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> NDArray:
        blocked = np.zeros(len(rays), dtype=bool)
        ray_ids, rows, tnear = self.pairs(rays, options, entry=True)
        if len(ray_ids):
            any_hit(self.group(), rays, ray_ids, rows, blocked, options, tnear)
        return blocked

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        raise TypeError("an instance array cannot be an operand of CSG (place the CSG node's instances one by one)")

    def contains(self, points: NDArray) -> NDArray:
        raise TypeError("an instance array cannot be an operand of CSG (place the CSG node's instances one by one)")


@dataclass
class Placed:
    """Where hits on a scene object are placed: the matrices of its chain of instances and
    instance arrays (:func:`placement`), and the Object Info values of the rows hit.

    Attributes
    ----------
    world_from_object, object_from_world : (4, 4) or (N, 4, 4) float64
        The chain's product and its inverse (the product of the inverses): one for all hits,
        or one per hit under an :class:`InstanceArray` (its row's).
    random : (N,) float64 or None
        The rows' Object Info Random (None: the scene object's).
    colors : (N, 4) float64 or None
        The rows' Object Info Color and Alpha (None: the scene object's).
    """

    world_from_object: NDArray
    object_from_world: NDArray
    random: NDArray | None = None
    colors: NDArray | None = None


def placement(shape: Shape, rows: NDArray) -> Placed:
    """The matrices of hits on a scene object of ``shape`` (the one place shading reads them):
    its chain of :class:`~rtcore.shapes.instance.Instance` and :class:`InstanceArray` down to the
    shape placed, an array's row per hit by ``rows`` (N,) (:attr:`rtcore.rays.Hits.instance`); a
    bare shape's, the identity.

    Each level multiplies in as the traversal applies it, outermost first:
    ``world_from_object = M0 · M1 · ...``, ``object_from_world = ... · M1⁻¹ · M0⁻¹`` (the inverses
    the instances hold, the very bits each level moved the rays with)."""
    M, inverse, node = np.eye(4), np.eye(4), shape
    random = colors = None
    while isinstance(node, (Instance, InstanceArray)):  # (a loop over chain levels)
        if isinstance(node, Instance):
            W, O = node.world_from_object, node.object_from_world
        else:
            at = np.maximum(np.asarray(rows, dtype=np.int64), 0)  # (-1: no row; never for a hit on the array)
            W, O = node.world_from_object[at], node.object_from_world[at]
            random = random if node.random is None else node.random[at]
            colors = colors if node.colors is None else node.colors[at]
        M, inverse, node = M @ W, O @ inverse, node.shape
    return Placed(M, inverse, random, colors)


def eye_frame(rays: Rays, valid: NDArray):
    """``(eye (3,), frame (3, 3))`` when the ``valid`` rays all lie on lines from one eye, each
    starting at or beyond it (a camera's rays: from the eye, or from its projection plane), within
    about 78 degrees of their mean direction, else None. ``frame``'s rows: two axes across the mean
    direction, then the mean direction ``w``."""
    if len(valid) < EYE_PAIRS_MIN:
        return None
    O, D = rays.origins[valid], rays.directions[valid]
    eye = O[0]
    if not (O == eye).all():
        # The point nearest both the first ray's line and the one most apart from it
        k = int(np.argmin(D @ D[0]))
        b, d, e = D[0] @ D[k], D[0] @ (O[0] - O[k]), D[k] @ (O[0] - O[k])
        if not 1 - b * b > 1e-12:
            return None
        eye = O[0] + D[0] * ((b * e - d) / (1 - b * b))
        away = O - eye
        off = np.cross(away, D)
        size = np.abs(away).max() + np.abs(eye).max() + 1.0
        if not (np.sqrt((off * off).sum(axis=1)).max() <= 1e-9 * size and (away * D).sum(axis=1).min() >= -1e-9 * size):
            return None
    w = D.mean(axis=0)
    w = w / np.sqrt(w @ w)
    if not np.isfinite(w).all() or not (D @ w).min() > 0.2:
        return None
    e1 = np.cross(w, np.eye(3)[np.argmin(np.abs(w))])
    e1 = e1 / np.sqrt(e1 @ e1)
    return np.array(eye, dtype=np.float64), np.stack((e1, np.cross(w, e1), w))


def eye_pairs(group: Group, rays: Rays, valid: NDArray, eye: NDArray, frame: NDArray, entry: bool = False):
    """``(ray ids, rows)`` (and with ``entry`` each pair's ``tnear``, where its ray enters the
    box): the pairs of rays from ``eye`` and the rows whose widened boxes they meet, found through the rays' directions binned on a grid of ``(u, v) = (d·e1, d·e2) / d·w``
    (``frame`` from :func:`eye_frame`): a box wholly in front of the eye covers the cells of its
    corners' ``(u, v)`` rectangle; its rays there get the slab test. A box across the eye's plane
    meets any ray; one wholly behind, none."""
    D = rays.directions[valid] @ frame.T
    uv = D[:, :2] / D[:, 2:]
    side = max(1, int(np.sqrt(len(valid) / EYE_RAYS_PER_CELL)))
    low, step = uv.min(axis=0), np.maximum((uv.max(axis=0) - uv.min(axis=0)) / side, 1e-300)
    cell_xy = np.clip(((uv - low) / step).astype(np.int64), 0, side - 1)
    order = np.argsort(cell_xy[:, 1] * side + cell_xy[:, 0], kind="stable")
    starts = np.searchsorted((cell_xy[:, 1] * side + cell_xy[:, 0])[order], np.arange(side * side + 1))
    # Each live row's widened box: its corners in the eye's frame
    rows = np.flatnonzero(~group.singular & ~(group.lo > group.hi).any(axis=1))
    lo, hi = group.lo[rows] - eye, group.hi[rows] - eye
    corners = np.stack([np.stack((x[:, 0], y[:, 1], z[:, 2]), axis=-1) for x in (lo, hi) for y in (lo, hi)
                        for z in (lo, hi)], axis=1) @ frame.T  # (B, 8, 3)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        front = (corners[..., 2] > 0).all(axis=1)
        across = ~front & ~(corners[..., 2] < 0).all(axis=1)
        cuv = corners[front][..., :2] / corners[front][..., 2:]
        pad = 1e-7 * (np.abs(cuv).max(axis=1) + 1.0)
        first = np.floor((cuv.min(axis=1) - pad - low) / step)
        last = np.floor((cuv.max(axis=1) + pad - low) / step)
    shown = np.isfinite(first).all(axis=1) & np.isfinite(last).all(axis=1) & (last >= 0).all(axis=1) \
        & (first < side).all(axis=1)
    first = np.clip(first[shown], 0, side - 1).astype(np.int64)
    last = np.clip(last[shown], 0, side - 1).astype(np.int64)
    boxes = rows[front][shown]
    # (box, cell) for every cell of each box's rectangle, then (box, ray) for every ray of the cell
    width = last[:, 0] - first[:, 0] + 1
    count = width * (last[:, 1] - first[:, 1] + 1)
    owner = np.repeat(np.arange(len(boxes)), count)
    k = np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count)
    cell = (first[owner, 1] + k // width[owner]) * side + first[owner, 0] + k % width[owner]
    n_rays = starts[cell + 1] - starts[cell]
    pair_box = np.repeat(boxes[owner], n_rays)
    j = np.arange(len(pair_box)) - np.repeat(np.cumsum(n_rays) - n_rays, n_rays)
    pair_ray = valid[order[np.repeat(starts[cell], n_rays) + j]]
    pair_box = np.concatenate((pair_box, np.repeat(rows[across], len(valid))))
    pair_ray = np.concatenate((pair_ray, np.tile(valid, int(across.sum()))))
    # The slab test the structures answer with, on the same widened boxes
    met, inv = np.zeros(len(pair_ray), dtype=bool), inverse_directions(rays.directions)
    tnear = np.empty(len(pair_ray))
    for start in range(0, len(pair_ray), tolerances.GROUP_CHUNK):
        part = slice(start, start + tolerances.GROUP_CHUNK)
        r, b = pair_ray[part], pair_box[part]
        met[part], tnear[part], _ = slab64(rays.origins[r], inv[r], group.lo[b], group.hi[b], rays.tmin[r],
                                           rays.tmax[r])
    if entry:
        return pair_ray[met], pair_box[met], tnear[met]
    return pair_ray[met], pair_box[met]


def _per_row(values, g: int, shape: tuple, name: str, within: tuple | None = None) -> NDArray:
    """``values`` as a finite float64 array of ``(g, *shape)`` (within ``within``, closed), else a ValueError naming ``name``."""
    try:
        v = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"instance array {name}: expected numbers") from None
    if v.shape != (g, *shape):
        raise ValueError(f"instance array {name}: expected shape {(g, *shape)} (one per matrix), got {v.shape}")
    bad = ~np.isfinite(v).reshape(g, -1).all(axis=1)
    if within is not None:
        bad |= ((v < within[0]) | (v > within[1])).reshape(g, -1).any(axis=1)
    if bad.any():
        span = "" if within is None else f" or outside [{within[0]:g}, {within[1]:g}]"
        raise ValueError(f"instance array {name}: row {int(np.flatnonzero(bad)[0])} holds NaN or infinite values{span}")
    return v


def _matrices(matrices) -> NDArray:
    """``matrices`` as a finite (G, 4, 4) float64 array (a (G, 3, 4) one gets its last rows)."""
    try:
        M = np.array(matrices, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("instance array matrices: expected a (G, 4, 4) or (G, 3, 4) array of numbers") from None
    if M.ndim != 3 or M.shape[1:] not in ((4, 4), (3, 4)):
        raise ValueError(f"instance array matrices: expected shape (G, 4, 4) or (G, 3, 4), got {M.shape}")
    if not np.isfinite(M).all():
        bad = int(np.flatnonzero(~np.isfinite(M).all(axis=(1, 2)))[0])
        raise ValueError(f"instance array matrices: row {bad} holds NaN or infinite values")
    if M.shape[1] == 3:
        last = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (len(M), 1, 4))
        return np.concatenate((M, last), axis=1)
    wrong = ~np.isclose(M[:, 3], (0.0, 0.0, 0.0, 1.0)).all(axis=1)
    if wrong.any():
        raise ValueError(f"instance array matrices: row {int(np.flatnonzero(wrong)[0])}: the last row must be (0, 0, 0, 1)")
    return M
