"""Instances by their screen boxes: every batch's members projected once, culled, in depth waves.

A scatter of a hundred thousand instances is mostly instances nobody sees: off the screen, or
behind the nearer ones. Before any of its triangles is touched, each member of each
:class:`~rtcore.itembuffer.items.MeshBatch` (an instance, or a row of an instance array) gets the
screen window and least depth of its mesh's box through its matrix, as arrays over all the
members of the batch (:func:`rtcore.itembuffer.raster.cluster_windows` with the whole mesh as one
cluster: the window holds every window a triangle of it can have, the depth bounds all of
theirs). Members whose window is empty are gone. The others, of every batch together, are sorted
by least depth and cut into waves of about equal triangle counts (at most
:data:`rtcore.tolerances.ITEM_BUFFER_WAVES`, of at least
:data:`rtcore.tolerances.ITEM_BUFFER_WAVE_TRIANGLES` each), nearest first; a wave's members whose window lies wholly behind the sure depths
the waves before it left (a max-depth pyramid) are gone too. What is left of a wave goes, batch
by batch, as a :class:`~rtcore.itembuffer.items.MeshBatch` of only those members, to the
triangle work (:mod:`.raster`); its candidates' item numbers are turned back into the whole
batch's. A member is left out only where none of its triangles could be a pixel's nearest
hit, so the frame's hits stay the traversal's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from . import clusters, raster
from .items import MeshBatch
from .screen import Screen


@dataclass
class WholeMesh:
    """A mesh's clusters as one box (what :func:`raster.cluster_windows` reads of clusters)."""

    lo: NDArray
    hi: NDArray

    def __len__(self) -> int:
        return 1


@dataclass
class Wave:
    """Members of one batch in one wave: positions in the batch (K,) and their windows and depths."""

    batch: int
    members: NDArray
    x0: NDArray
    x1: NDArray
    y0: NDArray
    y1: NDArray
    zmin: NDArray


def subset(batch: MeshBatch, members: NDArray) -> MeshBatch:
    """The batch of only ``members`` (K,) (positions in ``batch``), the mesh shared."""
    sub = MeshBatch(batch.mesh, batch.objects[members], batch.object_from_world[:, members],
                    batch.world_from_object[members], batch.condition[members], batch.rows[members])
    if hasattr(batch, "_radius"):
        sub._radius = batch._radius
    return sub


def member_windows(screen: Screen, batch: MeshBatch) -> tuple:
    """``(x0, x1, y0, y1, zmin)`` (G,) of every member of ``batch``: the screen window and least
    depth of its mesh's box (NaN where a triangle has a NaN corner: the whole region)."""
    found = clusters.of(batch.mesh)
    if not len(found):
        empty = np.zeros(len(batch.objects), dtype=np.int64)
        return empty, empty, empty, empty, np.full(len(batch.objects), np.inf)
    # The mesh's box: NaN propagates from any cluster (then the whole region)
    whole = WholeMesh(found.lo.min(axis=0)[None], found.hi.max(axis=0)[None])
    # Windows on the region widened by 2 pixels, then cut to it: a member beyond its edge gets
    # none (clipped to the region first, a window's safety pixel would hold the edge's column)
    rx0, ry0, rx1, ry1 = screen.region
    wide = dataclasses.replace(screen, region=(rx0 - 2, ry0 - 2, rx1 + 2, ry1 + 2))
    step = max(1, tolerances.ITEM_BUFFER_TRIANGLES_CHUNK // 8)
    parts = [raster.cluster_windows(wide, batch, slice(s, min(s + step, len(batch.objects))), whole)
             for s in range(0, len(batch.objects), step)]
    x0, x1, y0, y1, zmin = (np.concatenate([p[k] for p in parts]) for k in range(5))
    x0, x1, y0, y1 = np.maximum(x0, rx0), np.minimum(x1, rx1), np.maximum(y0, ry0), np.minimum(y1, ry1)
    empty = (x1 <= x0) | (y1 <= y0)
    return x0, np.where(empty, x0, x1), y0, np.where(empty, y0, y1), zmin


def waves(screen: Screen, batches: list[MeshBatch]) -> list[list[Wave]]:
    """The members of ``batches`` whose windows hold a pixel, nearest first, in waves of about
    equal triangle counts (each wave a list of :class:`Wave`, one per batch it holds)."""
    found = []
    for b, batch in enumerate(batches):
        x0, x1, y0, y1, zmin = member_windows(screen, batch)
        seen = np.flatnonzero((x1 > x0) & (y1 > y0))
        found.append((np.full(len(seen), b), seen, x0[seen], x1[seen], y0[seen], y1[seen], zmin[seen]))
    if not found:  # (no meshes: only other objects)
        return []
    b, members, x0, x1, y0, y1, zmin = (np.concatenate([f[k] for f in found]) for k in range(7))
    if not len(b):
        return []
    # Nearest first (NaN: first, never culled); cut where the running triangle count crosses a step
    order = np.argsort(np.nan_to_num(zmin, nan=-np.inf), kind="stable")
    faces = np.array([len(batch.mesh.faces) for batch in batches], dtype=np.int64)[b[order]]
    running = np.cumsum(faces)
    count = int(max(1, min(tolerances.ITEM_BUFFER_WAVES, -(-running[-1] // tolerances.ITEM_BUFFER_WAVE_TRIANGLES))))
    wave_of = np.minimum((running - faces) * count // running[-1], count - 1)
    out = []
    for k in range(count):
        at = order[wave_of == k]
        if not len(at):  # (a mesh of many triangles fills more than one wave's share)
            continue
        at = at[np.argsort(b[at], kind="stable")]  # batch by batch, nearest first in each
        cuts = np.r_[0, np.flatnonzero(np.diff(b[at])) + 1, len(at)]
        out.append([Wave(int(b[at[i]]), members[at[i:j]], x0[at[i:j]], x1[at[i:j]], y0[at[i:j]], y1[at[i:j]],
                         zmin[at[i:j]]) for i, j in zip(cuts[:-1], cuts[1:])])
    return out


def live(wave: Wave, levels: list[NDArray] | None) -> NDArray:
    """The members of ``wave`` (positions in its batch) not wholly behind the sure depths of the
    max-depth pyramid ``levels`` (None: all of them)."""
    if levels is None:
        return wave.members
    return wave.members[~(raster.window_max(levels, wave.x0, wave.x1, wave.y0, wave.y1) < wave.zmin)]


def to_batch_items(item: NDArray, members: NDArray, n_faces: int) -> NDArray:
    """Item numbers (P,) of a :func:`subset` of ``members`` (K,) as the whole batch's."""
    slot, face = np.divmod(item, n_faces)
    return members[slot] * n_faces + face
