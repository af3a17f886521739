"""Shadow rays to the sun through one orthographic grid (the light buffer of a distant light).

The rays towards a sun are parallel (up to its angle): the grid lies across the direction
``w`` towards the sun, with axes ``a, b``; each cell lists the triangles whose projection
``(V·a, V·b)`` reaches it (widened by how far a ray strays sideways over the scene's depth),
with their highest point ``max V·w``. A ray tests only its origin's cell's triangles that
reach above its origin. A pair is decided in the world by its exact edge functions
``D·((V_i - O) × (V_j - O))`` and the plane's ``t`` where sure by the rounding bounds of
:mod:`rtcore.lightbuffer.edges`, else by the mesh's own test, so the verdict is
:meth:`Scene.occluded`'s ray for ray (``tests/test_light_buffer.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from . import edges, grid, pairs
from .kept import gathered, kept

_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")


@dataclass
class SunGrid:
    """The orthographic grid of one direction ``w`` (3,) over one scene's mesh triangles.

    ``axes`` (3, 3): rows ``a, b, w``; ``lo`` (2,) and ``size`` the grid's corner and cell size,
    ``n`` cells a side; ``start`` (n² + 1,) and ``tri`` (E,) the lists; ``top`` (T,) each
    triangle's highest ``V·w``; ``table`` (T, 16) as :func:`edges.table` with the corners
    ``V_0, V_1, V_2`` in columns 0:9; ``pad`` the sideways widening it was built for."""

    axes: NDArray
    lo: NDArray
    size: float
    n: int
    start: NDArray
    tri: NDArray
    top: NDArray
    table: NDArray
    batch: NDArray
    item: NDArray
    pad: float


def build(batches, w: NDArray, stray: float) -> SunGrid:
    """The grid of the triangles of ``batches`` across unit direction ``w`` (3,), for rays whose
    directions differ from ``w`` by up to ``stray`` (a length: ``|D/|D| - w|``)."""
    with np.errstate(**_QUIET):
        return _build(batches, w, stray)


def _build(batches, w: NDArray, stray: float) -> SunGrid:
    V, batch, item, condition = grid._light_corners(batches, np.zeros(3))  # (3 corners, 3, T)
    helper = np.eye(3)[np.argmin(np.abs(w))]
    a = np.cross(w, helper)
    a /= np.linalg.norm(a)
    axes = np.array([a, np.cross(w, a), w])
    x, y, z = (np.einsum("k,ckt->ct", axis, V) for axis in axes)  # (3, T) each
    finite = np.isfinite(x + y + z).all(axis=0)
    T = V.shape[2]
    table = edges.table(V, grid._distances(V)[1], condition, np.zeros(3))
    table[:, 0:9] = V.transpose(2, 0, 1).reshape(T, 9)
    table[:, edges.COND] = np.where(finite, table[:, edges.COND], np.inf)
    # Sideways widening: a ray straying by `stray` over the scene's depth, plus rounding
    depth = float(np.ptp(z[:, finite])) if finite.any() else 0.0
    extent = float(np.abs(V[:, :, np.isfinite(V).all(axis=(0, 1))]).max(initial=1.0))
    pad = 1.01 * stray * depth + 1e-9 * extent
    lo = np.array([x[:, finite].min(initial=0.0), y[:, finite].min(initial=0.0)]) - pad
    hi = np.array([x[:, finite].max(initial=0.0), y[:, finite].max(initial=0.0)]) + pad
    n = int(np.clip(2.0 * np.sqrt(T), 4, tolerances.LIGHT_BUFFER_MAX_CELLS))
    size = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-300)) / n
    i0, i1 = _index(x.min(axis=0) - pad, lo[0], size, n), _index(x.max(axis=0) + pad, lo[0], size, n)
    j0, j1 = _index(y.min(axis=0) - pad, lo[1], size, n), _index(y.max(axis=0) + pad, lo[1], size, n)
    i0, j0 = np.where(finite, i0, 0), np.where(finite, j0, 0)  # (non-finite corners: every cell)
    i1, j1 = np.where(finite, i1, n - 1), np.where(finite, j1, n - 1)
    cells, which = grid._expand(i0, i1, j0, j1, n)
    order = np.argsort(cells, kind="stable")
    start = np.searchsorted(cells[order], np.arange(n * n + 1))
    top = np.where(finite, z.max(axis=0), np.inf)
    return SunGrid(axes, lo, size, n, start, which[order], top, table, batch, item, pad)


def _index(x: NDArray, lo: float, size: float, n: int) -> NDArray:
    """Cells (K,) of grid coordinates ``x`` (clipped to the grid)."""
    return np.clip(np.floor((np.nan_to_num(x, nan=0.0) - lo) / size), 0, n - 1).astype(np.int64)


def aimed(rays, ids: NDArray, w: NDArray) -> tuple[NDArray, float]:
    """``(stray (R,), cap)``: each ray's ``|D/|D| - w|``, and the largest a grid takes
    (``LIGHT_BUFFER_SUN_STRAY``)."""
    D = rays.directions[ids]
    with np.errstate(**_QUIET):
        unit = D / np.sqrt((D * D).sum(axis=1))[:, None]
        off = unit - w
        stray = np.sqrt((off * off).sum(axis=1))
    return np.nan_to_num(stray, nan=np.inf), tolerances.LIGHT_BUFFER_SUN_STRAY


def occluded(scene, rays, options, w: NDArray, sun: SunGrid, batches, ids: NDArray, blocked: NDArray) -> None:
    """Mark in ``blocked`` the rays ``ids`` (their directions within ``sun.pad``'s stray of ``w``)
    that a mesh triangle blocks."""
    O = rays.origins[ids]
    x, y, z = (O @ axis for axis in sun.axes)
    inside = (x >= sun.lo[0] - sun.pad) & (y >= sun.lo[1] - sun.pad) & (x <= sun.lo[0] + sun.n * sun.size + sun.pad) \
        & (y <= sun.lo[1] + sun.n * sun.size + sun.pad)
    cell = _index(x, sun.lo[0], sun.size, sun.n) * sun.n + _index(y, sun.lo[1], sun.size, sun.n)
    cell = np.where(inside, cell, -1)
    table = edges.ray_table(rays, ids, O, np.zeros(len(ids)))
    slack = tolerances.LIGHT_BUFFER_EXACT_MARGIN * (np.abs(O).max(axis=1) + 1.0) * 4
    pairs.COUNTS["sun_rays"] = pairs.COUNTS.get("sun_rays", 0) + len(ids)
    _test_cells(sun, batches, rays, ids, cell, z - slack, table, options, blocked)


def _test_cells(sun: SunGrid, batches, rays, ids, cell, floor, ray_table, options, blocked) -> None:
    """Pair each ray of a cell with the cell's triangles reaching above ``floor`` (its origin's
    height, less a slack), a chunk at a time, and decide them."""
    has = cell >= 0
    a = np.where(has, sun.start[np.maximum(cell, 0)], 0)
    b = np.where(has, sun.start[np.maximum(cell, 0) + 1], 0)
    count = b - a
    scale = float(np.abs(rays.origins[ids]).max(initial=0.0))
    threshold = options.threshold if options.triangle == "lecture" else None
    unsure = []
    for part in pairs.chunks(count):  # (loop over chunks of rays)
        k = np.arange(len(ids))[part]
        c = count[k]
        which = np.repeat(k, c)
        tri = sun.tri[np.arange(c.sum()) - np.repeat(np.cumsum(c) - c - a[k], c)]
        keep = (sun.top[tri] >= floor[which]) & ~blocked[ids[which]]
        which, tri = which[keep], tri[keep]
        pairs.COUNTS["pairs"] += len(tri)
        hit, pick = classify(np.take(sun.table, tri, axis=0).T, np.take(ray_table, which, axis=0).T, scale,
                             threshold)
        blocked[ids[which[hit]]] = True
        unsure.append((ids[which[pick]], tri[pick]))
    pairs.retest_all(batches, sun, rays, unsure, options, blocked)


def classify(T: NDArray, R: NDArray, scale: float, threshold):
    """``(hit, unsure)`` (P,) of pairs by their exact edge functions (corners in ``T``'s rows
    0:9, (16, P); rays ``R`` (10, P) with origins in world coordinates)."""
    with np.errstate(**_QUIET):
        size = T[edges.SCALE] + scale
        rounding = tolerances.LIGHT_BUFFER_EXACT_MARGIN * T[edges.COND] * size
        D = R[0:3]
        corner = [T[3 * k:3 * k + 3] - R[3:6] for k in range(3)]  # V_k - O, (3, P) each
        s = [_triple(D, corner[i], corner[j]) for i, j in ((0, 1), (1, 2), (2, 0))]
        m = R[edges.R_LEN] * rounding * size
        return edges.plane_verdict(T, R, s, m, rounding, threshold)


def _triple(D: NDArray, A: NDArray, B: NDArray) -> NDArray:
    """``D·(A × B)`` (P,) of (3, P) columns."""
    return D[0] * (A[1] * B[2] - A[2] * B[1]) + D[1] * (A[2] * B[0] - A[0] * B[2]) + D[2] * (A[0] * B[1] - A[1] * B[0])


#: Sun grids kept between queries: id(scene) -> (weak reference, {direction: (objects' shapes,
#: stray, grid)}).
_KEPT: dict = {}


def shadowed(scene, rays, options, light, way: str):
    """(N,) bool blocked of shadow ``rays`` to sun ``light`` through its grid, or None when
    ``way`` is ``"auto"`` and the grid would not win: its rays stray too far (over the scene's
    depth, by more than a cell of ``2·sqrt(T)`` across its width: ``stray > 1 / (4·sqrt(T))``,
    decided before any build), or its cells list more than ``LIGHT_BUFFER_SUN_MAX_PAIRS``
    triangles a ray."""
    w = np.asarray(light.matrix, dtype=np.float64)[:3, 2]
    w = w / np.linalg.norm(w)
    ids = np.flatnonzero(rays.valid)
    batches, others = gathered(scene)
    stray, cap = aimed(rays, ids, w)
    straight = stray <= cap
    if not batches or not straight.any():
        return None if way == "auto" else scene.occluded(rays, options)
    T = sum(len(b.mesh.faces) * len(b.objects) for b in batches)
    if way == "auto" and (float(stray[straight].max()) * 4.0 * np.sqrt(T) > 1.0
                          or T > tolerances.LIGHT_BUFFER_AUTO_TRIANGLES):
        return None  # (a soft sun whose strays over the scene's depth span cells, or too many triangles)
    sun = _kept(scene, batches, w, float(stray[straight].max()))
    # (and rays whose sideways stray below the scene's top stays within the grid's widening)
    rise = float(np.nan_to_num(sun.top, posinf=-np.inf).max(initial=0.0)) - rays.origins[ids] @ sun.axes[2]
    straight &= (stray == 0) | (1.01 * stray * np.maximum(rise, 0.0) <= sun.pad - 1e-9 * np.abs(rays.origins[ids]).max(
        axis=1))
    if way == "auto" and _pairs_per_ray(sun, rays, ids[straight]) > tolerances.LIGHT_BUFFER_SUN_MAX_PAIRS:
        return None
    blocked = np.zeros(len(rays), dtype=bool)
    occluded(scene, rays, options, w, sun, batches, ids[straight], blocked)
    rest = ids[~straight]
    if len(rest):
        blocked[rest] = scene.occluded(rays.subset(rest), options)
    for other in others:  # (the other shapes, on the rays the meshes left open)
        open_ = ids[straight][~blocked[ids[straight]]]
        if len(open_):
            blocked[open_] = scene.objects[other.object].shape.occluded(rays.subset(open_), options)
    return blocked


def _pairs_per_ray(sun: SunGrid, rays, ids: NDArray) -> float:
    """The listed triangles of the rays' cells, on average."""
    O = rays.origins[ids]
    cell = _index(O @ sun.axes[0], sun.lo[0], sun.size, sun.n) * sun.n + _index(O @ sun.axes[1], sun.lo[1], sun.size,
                                                                                   sun.n)
    return float((sun.start[cell + 1] - sun.start[cell]).mean()) if len(ids) else 0.0


def _kept(scene, batches, w: NDArray, stray: float) -> SunGrid:
    """The grid of ``scene`` across ``w`` for rays straying up to ``stray``, kept between queries
    of the same objects (made for twice the stray, at least 1e-12)."""
    return kept(_KEPT, scene, w, stray, lambda made: build(batches, w, made), least=1e-12)
