"""Clusters of a mesh's triangles: the item buffer's one camera-independent build.

A mesh's triangles are sorted along a Morton curve of their centroids and cut into runs of
:data:`rtcore.tolerances.ITEM_BUFFER_CLUSTER_SIZE`, each with the box of its triangles. Built
once per mesh (cached beside it, never per frame or camera), they let a frame decide per
cluster, before any per-triangle work, whether its triangles can matter: a cluster off the
screen, or wholly behind the sure depths of the pixels its screen bounds cover (a max-depth
pyramid), is skipped with all its triangles (:func:`rtcore.itembuffer.raster.cluster_windows`).
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..shapes.mesh import Mesh


@dataclass
class Clusters:
    """Runs of a mesh's triangles in Morton order, with their boxes.

    Attributes
    ----------
    faces : (F',) int64
        The mesh's triangle numbers in Morton order: cluster ``c`` holds
        ``faces[start[c]:start[c + 1]]``. Triangles that can never be hit (a zero normal:
        degenerate) are left out.
    corners : (3, F') int32 (int64 for meshes of 2^31 vertices or more)
        Their corners' vertex numbers, in the same order.
    start : (C + 1,) int64
        Where each cluster begins in :attr:`faces` (and the end).
    lo, hi : (C, 3) float64
        The clusters' boxes in the mesh's space (NaN where a triangle of it has a NaN corner).
    seconds : float
        Time the build took.
    """

    faces: NDArray
    corners: NDArray
    start: NDArray
    lo: NDArray
    hi: NDArray
    seconds: float

    def __len__(self) -> int:
        return len(self.lo)

    def members(self, cluster: NDArray) -> tuple[NDArray, NDArray]:
        """The triangles of clusters ``cluster`` (K,): ``(which (T,), at (T,))``, ``which`` the
        position in ``cluster`` each triangle comes from, ``at`` its place in :attr:`faces`."""
        size = self.start[cluster + 1] - self.start[cluster]
        which = np.repeat(np.arange(len(cluster)), size)
        first = np.repeat(self.start[cluster] - np.cumsum(size) + size, size)
        return which, first + np.arange(len(which))


_CACHE: "weakref.WeakKeyDictionary[Mesh, Clusters]" = weakref.WeakKeyDictionary()


def of(mesh: Mesh) -> Clusters:
    """The clusters of ``mesh``, built on first use and kept as long as the mesh lives."""
    found = _CACHE.get(mesh)
    if found is None:
        found = _CACHE[mesh] = build(mesh)
    return found


def build(mesh: Mesh, size: int | None = None) -> Clusters:
    """Cluster ``mesh``'s triangles (see :class:`Clusters`), ``size`` triangles a cluster
    (default :data:`rtcore.tolerances.ITEM_BUFFER_CLUSTER_SIZE`)."""
    began = time.perf_counter()
    size = size or tolerances.ITEM_BUFFER_CLUSTER_SIZE
    lo, hi = mesh.triangle_bounds()
    # Morton codes of the centroids, 10 bits an axis (non-finite corners: anywhere)
    with np.errstate(invalid="ignore", over="ignore"):
        centre = np.nan_to_num(0.5 * (lo + hi), nan=0.0, posinf=0.0, neginf=0.0)
    low, high = centre.min(axis=0, initial=0.0), centre.max(axis=0, initial=0.0)
    cells = np.clip((centre - low) / np.maximum(high - low, 1e-300) * 1023, 0, 1023).astype(np.int64)
    code = _spread(cells[:, 0]) | (_spread(cells[:, 1]) << 1) | (_spread(cells[:, 2]) << 2)
    faces = np.argsort(code, kind="stable")
    normal = mesh.face_normals[faces]
    faces = faces[(normal[:, 0] != 0) | (normal[:, 1] != 0) | (normal[:, 2] != 0)]
    start = np.r_[np.arange(0, len(faces), size), len(faces)].astype(np.int64)
    # Boxes of the runs (NaN propagates: such a cluster is never culled)
    c_lo = np.minimum.reduceat(lo[faces], start[:-1], axis=0) if len(faces) else np.zeros((0, 3))
    c_hi = np.maximum.reduceat(hi[faces], start[:-1], axis=0) if len(faces) else np.zeros((0, 3))
    corners = np.ascontiguousarray(mesh.faces[faces].T)
    if len(mesh.vertices) < np.iinfo(np.int32).max:  # (half the bytes to gather a frame)
        corners = corners.astype(np.int32)
    return Clusters(faces, corners, start, c_lo, c_hi, time.perf_counter() - began)


def _spread(v: NDArray) -> NDArray:
    """The bits of ``v`` (10 bits) two places apart (a Morton code's interleaving)."""
    v = (v | (v << 16)) & 0x030000FF
    v = (v | (v << 8)) & 0x0300F00F
    v = (v | (v << 4)) & 0x030C30C3
    return (v | (v << 2)) & 0x09249249
