"""Exact by contract: the item buffer's candidates re-tested as the traversal tests them.

The candidates of a pixel hold every triangle whose selected test could hit its ray at or
before the nearest hit (:mod:`rtcore.itembuffer.raster`). Each is re-tested with the mesh's
own pair test (``options.triangle``, ``options.threshold``) on the very rays the traversal
would give it: the camera ray itself for a mesh object, or the ray moved to the mesh's space
by :func:`rtcore.instance.rays_to_object` level by level for an instance. Then the
traversal's rules pick the winner: per object the smallest ``t`` in the mesh's space, ties
to the lowest triangle; across objects the smallest world ``t``, ties to the lowest object
(:func:`rtcore.instances.fold_nearest`). The hit records are made as
:meth:`Mesh.intersect <rtcore.shapes.mesh.Mesh.intersect>` and the instances make them, so
every field is the traversal's to the last bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..instance import normals_to_world, rays_to_object
from ..instances import fold_nearest
from ..rays import Hits, Rays, TraceOptions
from .items import MeshBatch


def _local_rays(batch: MeshBatch, rays: Rays, rows: NDArray, slot: NDArray):
    """The pairs' rays in the mesh's space: ``(rays, matrices per level, scales per level)``."""
    O, D, tmin, tmax = rays.origins[rows], rays.directions[rows], rays.tmin[rows], rays.tmax[rows]
    matrices, scales = [], []
    for level in batch.object_from_world:  # (loop over chain levels)
        M = level[slot]
        O, D, tmin, tmax, scale = rays_to_object(M, O, D, tmin, tmax)
        matrices.append(M)
        scales.append(scale)
    return Rays(O, D, tmin, tmax), matrices, scales


def _tested(batch: MeshBatch, rays: Rays, rows: NDArray, face: NDArray, slot: NDArray, options: TraceOptions):
    """``(t, u, v)`` (P,) of the pairs' selected triangle test in the mesh's space, chunk by chunk."""
    t, u, v = np.empty(len(rows)), np.empty(len(rows)), np.empty(len(rows))
    step = tolerances.GROUP_CHUNK
    for start in range(0, len(rows), step):
        part = slice(start, start + step)
        local, _, _ = _local_rays(batch, rays, rows[part], slot[part])
        pair_test = batch.mesh.pair_test(options, local)
        n = len(local)
        t[part], u[part], v[part] = pair_test(np.arange(n), face[part], local.origins, local.directions,
                                              local.tmin, local.tmax)
    return t, u, v


def batch_nearest(batch: MeshBatch, rays: Rays, rows: NDArray, item: NDArray, best: Hits,
                  options: TraceOptions) -> None:
    """Re-test the candidate pairs ``(rows, item)`` (P,) of one batch and fold the nearest hit of
    each (ray, member) into ``best`` (N rays), in place."""
    if not len(rows):
        return
    n_faces = len(batch.mesh.faces)
    slot, face = np.divmod(item, n_faces)
    t, u, v = _tested(batch, rays, rows, face, slot, options)
    # Per (ray, member): the smallest t in the mesh's space, ties to the lowest triangle
    hit = np.flatnonzero(np.isfinite(t))
    key = rows[hit] * len(batch.objects) + slot[hit]
    order = hit[np.lexsort((face[hit], t[hit], key))]
    first = np.ones(len(order), dtype=bool)
    keys = rows[order] * len(batch.objects) + slot[order]
    first[1:] = keys[1:] != keys[:-1]
    win = order[first]
    if not len(win):
        return
    _fold(batch, rays, rows[win], slot[win], face[win], t[win], u[win], v[win], best)


def _fold(batch, rays, rows, slot, face, t, u, v, best: Hits) -> None:
    """The winners' hit records, as the mesh and its instances make them, folded into ``best``."""
    mesh = batch.mesh
    uv = np.stack((u, v), axis=-1)
    normal = np.take(mesh.face_normals, face, axis=0)
    shading = mesh.shading_normals(face, uv)
    if batch.depth:
        _, matrices, scales = _local_rays(batch, rays, rows, slot)
        # Back to the world, innermost level first: t' / |M⁻¹·D|, inverse-transpose normals
        for M, scale in zip(reversed(matrices), reversed(scales)):
            with np.errstate(invalid="ignore", over="ignore"):
                t = t / scale
            t[~np.isfinite(t)] = np.inf
            normal = normals_to_world(M, normal)
            shading = normals_to_world(M, shading)
    found = np.isfinite(t)
    hits = Hits(t[found], face[found], uv[found], normal[found], shading[found], batch.objects[slot[found]])
    fold_nearest(best, rows[found], hits)


def object_nearest(scene, k: int, rays: Rays, rows: NDArray, best: Hits, options: TraceOptions) -> None:
    """Object ``k``'s own nearest-hit test of rays ``rows``, folded into ``best`` (in place)."""
    if not len(rows):
        return
    hits = scene.objects[k].shape.intersect(rays.subset(rows), options)
    found = np.flatnonzero(np.isfinite(hits.t))
    hits = hits.subset(found)
    hits.obj = np.full(len(found), k, dtype=np.int64)
    fold_nearest(best, rows[found], hits)
