"""Exact by contract: the item buffer's candidates re-tested as the traversal tests them.

The candidates of a pixel hold every triangle whose selected test could hit its ray at or
before the nearest hit (:mod:`rtcore.itembuffer.raster`). Each is re-tested with the mesh's
own pair test (``options.triangle``, ``options.threshold``) on the very rays the traversal
would give it: the camera ray itself for a mesh object, or the ray moved to the mesh's space
by :func:`rtcore.shapes.instance.rays_to_object` level by level for an instance. Then the
traversal's rules pick the winner: per object the smallest ``t`` in the mesh's space, ties
to the lowest triangle; across objects the smallest world ``t``, ties to the lowest object
(:func:`rtcore.shapes.instances.fold_nearest`). The hit records are made as
:meth:`Mesh.intersect <rtcore.shapes.mesh.Mesh.intersect>` and the instances make them, so
every field is the traversal's to the last bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..shapes.instance import normals_to_world, rays_to_object
from ..rays import Hits, Rays, TraceOptions
from .items import MeshBatch

#: The fields of a hit record, in :class:`~rtcore.rays.Hits`' order.
FIELDS = ("t", "prim", "uv", "normal", "shading_normal", "obj", "instance")


def _local_rays(batch: MeshBatch, rays: Rays, rows, slot: NDArray):
    """The pairs' rays in the mesh's space: ``(rays, matrices per level, scales per level)``
    (``rows`` (P,) int, or a slice of ``rays``: then a plain mesh's rays are views of them)."""
    if isinstance(rows, slice):
        O, D, tmin, tmax = rays.origins[rows], rays.directions[rows], rays.tmin[rows], rays.tmax[rows]
    else:
        O, D = np.take(rays.origins, rows, axis=0), np.take(rays.directions, rows, axis=0)
        tmin, tmax = np.take(rays.tmin, rows), np.take(rays.tmax, rows)
    matrices, scales = [], []
    for level in batch.object_from_world:  # (loop over chain levels)
        M = level[slot]
        O, D, tmin, tmax, scale = rays_to_object(M, O, D, tmin, tmax)
        matrices.append(M)
        scales.append(scale)
    return Rays(O, D, tmin, tmax), matrices, scales


def tested(batch: MeshBatch, rays: Rays, rows: NDArray, face: NDArray, slot: NDArray, options: TraceOptions):
    """``(t, u, v)`` (P,) of the pairs' selected triangle test in the mesh's space, chunk by chunk
    (``rows`` (P,) the pairs' rays; ``rows == arange(len(rays))``: the rays are read in place)."""
    return tested_with_scales(batch, rays, rows, face, slot, options)[:3]


def tested_with_scales(batch: MeshBatch, rays: Rays, rows: NDArray, face: NDArray, slot: NDArray,
                       options: TraceOptions):
    """:func:`tested`'s ``(t, u, v)`` and ``scales``, one (P,) array per chain level: the length
    of the ray's direction there (:func:`rtcore.shapes.instance.rays_to_object`)."""
    t, u, v = np.empty(len(rows)), np.empty(len(rows)), np.empty(len(rows))
    scales = [np.empty(len(rows)) for _ in range(batch.depth)]
    step = tolerances.GROUP_CHUNK
    in_place = len(rows) == len(rays) and bool(len(rows)) and rows[0] == 0 and (np.diff(rows) == 1).all()
    for start in range(0, len(rows), step):
        part = slice(start, start + step)
        local, _, scale = _local_rays(batch, rays, part if in_place else rows[part], slot[part])
        for kept, level in zip(scales, scale):
            kept[part] = level
        pair_test = batch.mesh.pair_test(options, local)
        n = len(local)
        t[part], u[part], v[part] = pair_test(np.arange(n), face[part], local.origins, local.directions,
                                              local.tmin, local.tmax)
    return t, u, v, scales


def by_row(rows: NDArray, count: NDArray) -> NDArray:
    """The permutation (P,) putting pairs of rays ``rows`` (P,) in ascending order of their row,
    stable, ``count`` (N,) the pairs of each row: a counting sort (a pixel has one candidate
    pair but for a few, which alone are sorted)."""
    start = np.cumsum(count) - count
    dest = start[rows]
    several = np.flatnonzero((count > 1).view(np.uint8)[rows])  # (a table of bytes: in cache)
    if len(several):
        # Rank of each pair among its row's, for the rows with several pairs
        several = several[np.argsort(rows[several], kind="stable")]
        r = rows[several]
        first = np.r_[0, np.flatnonzero(r[1:] != r[:-1]) + 1]
        rank = np.arange(len(r)) - np.repeat(first, np.diff(np.r_[first, len(r)]))
        dest[several] += rank
    order = np.empty(len(rows), dtype=np.int64)
    order[dest] = np.arange(len(rows))
    return order


def batch_nearest(batch: MeshBatch, rays: Rays, rows: NDArray, item: NDArray, options: TraceOptions,
                  lean: bool = False):
    """Re-test the candidate pairs ``(rows, item)`` (P,) of one batch: the nearest hit of each
    (ray, member), as ``(rows, Hits)`` (one record per ray and member that hits); ``lean``: the
    records without ``uv`` and normals (None, see :func:`rtcore.itembuffer.frame_hits`)."""
    n_faces = len(batch.mesh.faces)
    if len(batch.objects) == 1:  # (one member: every item is its triangle)
        slot, face = np.zeros(len(item), dtype=np.int64), item
    else:
        slot, face = np.divmod(item, n_faces)
    t, u, v, scales = tested_with_scales(batch, rays, rows, face, slot, options)
    # Per (ray, member): the smallest t in the mesh's space, ties to the lowest triangle
    hit = np.flatnonzero(np.isfinite(t))
    if len(batch.objects) == 1:
        win = _nearest_per_row(rows[hit], t[hit], face[hit], len(rays))
    else:
        win = nearest_per_member(rows[hit], slot[hit], t[hit], face[hit], len(batch.objects))
    win = hit[win]
    # The winners' numbers (all of them, in order, where every pair hit and won: most frames)
    pick = (lambda a: a) if len(win) == len(t) else (lambda a: a[win])  # (win is then arange)
    uv = (None, None) if lean else (pick(u), pick(v))
    rows, hits, slot = _records(batch, rays, pick(rows), pick(slot), pick(face), pick(t), *uv,
                                [pick(scale) for scale in scales], lean)
    if len(batch.objects) > 1 and (batch.objects[1:] == batch.objects[:-1]).any():
        # Members of one object (an instance array's rows): per (ray, object) the smallest world t,
        # ties to the lowest member, as the array's own traversal folds them
        order = np.lexsort((slot, hits.t, hits.obj, rows))
        first = np.ones(len(order), dtype=bool)
        first[1:] = (rows[order[1:]] != rows[order[:-1]]) | (hits.obj[order[1:]] != hits.obj[order[:-1]])
        keep = order[first]
        rows, hits = rows[keep], subset(hits, keep)
    return rows, hits


#: Whether :func:`nearest_per_member` sorts only the rows with several hits (False: every
#: (ray, member) key sorted, the slow twin; the same winners in the same order).
SORT_SEVERAL_ONLY = True


def nearest_per_member(rows: NDArray, slot: NDArray, t: NDArray, face: NDArray, members: int) -> NDArray:
    """Positions of the nearest record (smallest ``t``, ties to the lowest ``face``) of each
    (row, member) of records ``rows, slot, t, face`` (P,), in ascending order of ``rows * members +
    slot``; with ``rows`` ascending, the rows of one record (most) need no sort."""
    key = rows * members + slot
    if not SORT_SEVERAL_ONLY or not (rows[1:] >= rows[:-1]).all():
        return _first_by_key(key, t, face)
    split = _alone_and_several(rows)
    if split is None:
        return np.arange(len(rows))
    alone, folded = split
    folded = folded[_first_by_key(key[folded], t[folded], face[folded])]
    # Merged by key (the two sets' rows differ)
    return np.insert(alone, np.searchsorted(key[alone], key[folded]), folded)


def _alone_and_several(rows: NDArray):
    """For ``rows`` (P,) ascending: ``(positions of the rows' only records, positions of the
    records of rows with several)``, or None when no row has several."""
    same = rows[1:] == rows[:-1]
    if not same.any():
        return None
    several = np.zeros(len(rows), dtype=bool)
    several[1:] |= same
    several[:-1] |= same
    return np.flatnonzero(~several), np.flatnonzero(several)


def _first_by_key(key: NDArray, t: NDArray, face: NDArray) -> NDArray:
    """Positions of each ``key``'s record of smallest ``t``, ties to the lowest ``face``, by key."""
    order = np.lexsort((face, t, key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order[1:]] != key[order[:-1]]
    return order[first]


def _nearest_per_row(rows: NDArray, t: NDArray, face: NDArray, n: int) -> NDArray:
    """:func:`first_of` (ties to the lowest ``face``), quicker for ``rows`` ascending: a row
    with one record (most) is its own nearest, only the rows with several are folded."""
    if not (rows[1:] >= rows[:-1]).all():
        return first_of(rows, t, face, n)
    split = _alone_and_several(rows)
    if split is None:
        return np.arange(len(rows))
    alone, folded = split
    folded = folded[first_of(rows[folded], t[folded], face[folded], n)]
    # The alone and the folded winners in ascending order (a mask: no sort)
    keep = np.zeros(len(rows), dtype=bool)
    keep[alone] = True
    keep[folded] = True
    return np.flatnonzero(keep)


def first_of(rows: NDArray, t: NDArray, tie: NDArray, n: int) -> NDArray:
    """Positions of the record of each row (``rows`` (P,) in ``[0, n)``) with the smallest ``t``,
    ties to the smallest ``tie`` (unique per row among its records at that ``t``)."""
    t_min = np.full(n, np.inf)
    np.minimum.at(t_min, rows, t)
    at_min = np.flatnonzero(t == t_min[rows])
    tie_min = np.full(n, np.iinfo(np.int64).max)
    np.minimum.at(tie_min, rows[at_min], tie[at_min])
    return at_min[tie[at_min] == tie_min[rows[at_min]]]


#: Whether :func:`_records` takes the chain's direction scales that :func:`tested` kept (False:
#: the winners' rays moved to the mesh's space again; the same scales bit for bit).
KEPT_SCALES = True


def _records(batch, rays, rows, slot, face, t, u, v, scales=None, lean: bool = False):
    """The winners' hit records, as the mesh and its instances make them: ``(rows, Hits, members)``;
    ``scales`` the winners' direction scales per chain level (:func:`tested_with_scales`; None:
    found again);
    ``lean``: without ``uv`` and normals (None)."""
    mesh = batch.mesh
    uv = normal = shading = None
    if not lean:
        uv = np.stack((u, v), axis=-1)
        normal = np.take(mesh.face_normals, face, axis=0)
        # (flat shading: the geometric normal, as Mesh.shading_normals gives it, without a second gather)
        shading = normal.copy() if mesh.corner_normals() is None else mesh.shading_normals(face, uv)
    if batch.depth:
        matrices = [None] * batch.depth if lean else [level[slot] for level in batch.object_from_world]
        if scales is None or not KEPT_SCALES:
            _, matrices, scales = _local_rays(batch, rays, rows, slot)
        # Back to the world, innermost level first: t' / |M⁻¹·D|, inverse-transpose normals
        for M, scale in zip(reversed(matrices), reversed(scales)):
            with np.errstate(invalid="ignore", over="ignore"):
                t = t / scale
            t[~np.isfinite(t)] = np.inf
            if not lean:
                normal = normals_to_world(M, normal)
                shading = normals_to_world(M, shading)
    found = np.flatnonzero(np.isfinite(t))
    if len(found) < len(t):
        rows, t, face, slot = (np.take(a, found, axis=0) for a in (rows, t, face, slot))
        if not lean:
            uv, normal, shading = (np.take(a, found, axis=0) for a in (uv, normal, shading))
    return rows, Hits(t, face, uv, normal, shading, batch.objects[slot], batch.rows[slot]), slot


def subset(hits: Hits, index: NDArray) -> Hits:
    """:meth:`Hits.subset` of records that may be lean (their ``uv`` and normals None)."""
    return Hits(*(None if getattr(hits, f) is None else getattr(hits, f)[index] for f in FIELDS))


def object_nearest(scene, k: int, rays: Rays, rows: NDArray, options: TraceOptions, lean: bool = False):
    """Object ``k``'s own nearest-hit test of rays ``rows``: ``(rows, Hits, keep)``, the records
    ``keep`` of ``Hits`` (one per ray of ``rows``) those of the rays that hit (``lean``: their
    ``uv`` and normals dropped, None)."""
    hits = scene.objects[k].shape.intersect(rays.subset(rows), options)
    hits.obj = np.full(len(rows), k, dtype=np.int64)
    if lean:
        hits = Hits(hits.t, hits.prim, None, None, None, hits.obj, hits.instance)
    found = np.flatnonzero(np.isfinite(hits.t))
    return rows[found], hits, found


#: Whether :func:`fold` gathers only the winning records of its parts (False: every part's
#: records joined first, then the winners taken; the same records bit for bit).
FOLD_WINNERS_ONLY = True


def fold(n: int, parts) -> tuple[NDArray, Hits]:
    """The nearest hit of each of ``n`` rays from records ``parts`` (``(rows, Hits)`` pairs, one
    record per ray and object, or ``(rows, Hits, keep)``: the records ``keep`` of ``Hits``): the
    smallest ``t``, ties to the lowest object, the scene's rule
    (:func:`rtcore.shapes.instances.fold_nearest`). Returns ``(rows, Hits)``, one record per ray hit."""
    parts = [(p[0], p[1], p[2] if len(p) > 2 else None) for p in parts if len(p[0])]
    if not parts:
        return np.zeros(0, dtype=np.int64), Hits.miss(0)
    if len(parts) == 1:  # one batch or object: a record per ray already
        rows, hits, keep = parts[0]
        return rows, hits if keep is None else subset(hits, keep)
    if not FOLD_WINNERS_ONLY:
        joined = [(rows, hits if keep is None else subset(hits, keep)) for rows, hits, keep in parts]
        rows = np.concatenate([p[0] for p in joined])
        hits = Hits(*(join([getattr(p[1], f) for p in joined]) for f in FIELDS))
        win = first_of(rows, hits.t, hits.obj, n)
        return rows[win], subset(hits, win)
    rows = np.concatenate([p[0] for p in parts])
    t = np.concatenate([_field(hits, "t", keep) for _, hits, keep in parts])
    obj = np.concatenate([_field(hits, "obj", keep) for _, hits, keep in parts])
    win = first_of(rows, t, obj, n)  # ascending: each part's winners are one run of it
    # Each field of the winners, gathered part by part
    starts = np.cumsum([0] + [len(p[0]) for p in parts])
    cuts = np.searchsorted(win, starts)
    fields = {}
    for name in FIELDS:
        if any(getattr(hits, name) is None for _, hits, _ in parts):  # lean records
            fields[name] = None
            continue
        pieces = []
        for (_, hits, keep), a, b, start in zip(parts, cuts[:-1], cuts[1:], starts[:-1]):
            at = win[a:b] - start
            pieces.append(np.take(getattr(hits, name), at if keep is None else np.take(keep, at), axis=0))
        fields[name] = np.concatenate(pieces)
    return rows[win], Hits(**fields)


def join(arrays) -> NDArray | None:
    """``np.concatenate(arrays)``, or None when one of them is None (lean records)."""
    return None if any(a is None for a in arrays) else np.concatenate(arrays)


def _field(hits: Hits, name: str, keep) -> NDArray:
    """Field ``name`` of ``hits``' records ``keep`` (None: all)."""
    values = getattr(hits, name)
    return values if keep is None else np.take(values, keep, axis=0)


def put(target: Hits, index: NDArray, source: Hits) -> None:
    """``target[index] = source`` for every field (``index`` (K,) int, ``source`` K records)."""
    if target.shading_normal is target.normal:  # (Hits.miss shares the two arrays)
        target.shading_normal = target.normal.copy()
    for name in FIELDS:
        getattr(target, name)[index] = getattr(source, name)
