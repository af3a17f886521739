"""The light buffer's cube of six grids around a point light: which triangles each cell lists.

The faces ``±x, ±y, ±z`` of the directions from the light, gnomonic coordinates ``u, v`` in
``[-1, 1]``; each cell lists the triangles whose projection (widened by the rays' strays)
reaches it, by ascending least distance from the light. Triangles crossing a face's plane are
clipped there; triangles nearer the light than the strays allow are left to every ray.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from . import edges

_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")
#: The cube's faces: (axis of z, sign, axis of u, axis of v).
FACES = [(a, s, (a + 1) % 3, (a + 2) % 3) for a in range(3) for s in (1.0, -1.0)]


@dataclass
class Buffer:
    """The light buffer of one light and one scene's mesh triangles.

    Attributes
    ----------
    n : int
        Cells along each side of a face (``6·n²`` cells).
    start : (6·n² + 1,) int64
        Where each cell's list begins in :attr:`tri` (and the end).
    tri : (E,) int64
        The lists: triangle numbers (into :attr:`batch`, :attr:`item`), each cell's by
        ascending :attr:`dmin`.
    dmin, dmax : (T,) float64
        Each triangle's least and greatest distance from the light (bounds).
    batch, item : (T,) int64
        Each triangle's mesh batch and item number in it (``member · faces + face``).
    corners : (3 corners, 3, T) float64
        The triangles' corners relative to the light.
    table : (T, 16) float64
        The triangles' edge planes through the light (:mod:`rtcore.lightbuffer.edges`);
        ``edge_table`` (T, 12) the columns of its first look.
    margin : float
        The cells' widening in face units (the rays' strays from the light).
    near : float
        Triangles nearer the light than this are tested by every ray (``near_tri``).
    near_tri : (K,) int64
    listed : (T,) int64
        In how many cells each triangle is listed.
    cover, cover_far : (6·n²,) int64, float64
        A triangle covering the whole cell (-1: none) and its greatest distance from the
        light; found for a cell when a query first has rays in it (``cover_done``).
    """

    n: int
    start: NDArray
    tri: NDArray
    dmin: NDArray
    dmax: NDArray
    batch: NDArray
    item: NDArray
    corners: NDArray
    table: NDArray
    margin: float
    near: float
    near_tri: NDArray
    cover: NDArray = field(default=None)
    cover_far: NDArray = field(default=None)
    cover_done: NDArray = field(default=None)
    listed: NDArray = field(default=None)
    edge_table: NDArray = field(default=None)


def build(batches, light_point: NDArray, stray: float) -> Buffer:
    """The light buffer of the triangles of ``batches`` (:func:`rtcore.itembuffer.items.gather`)
    around ``light_point`` (3,), for rays whose lines pass within ``stray`` of it."""
    with np.errstate(**_QUIET):
        return _build(batches, light_point, stray)


def _build(batches, light_point: NDArray, stray: float) -> Buffer:
    Q, batch, item, condition = _light_corners(batches, light_point)
    T = Q.shape[2]
    n = int(np.clip(3.0 * np.sqrt(T), 4, tolerances.LIGHT_BUFFER_MAX_CELLS))
    # Triangles nearer than `near` are left to every ray; the others' cells are widened by
    # how far (an angle) a ray's segment beyond `near` strays from its origin's direction
    dmin, dmax = _distances(Q)
    cell = 2.0 / n
    near = max(6.0 * stray / (0.25 * cell), 0.0)
    angle = np.arcsin(min(1.0, stray / near)) if near > 0 else 0.0
    margin = 3.5 * angle + 1e-9  # (the gnomonic coordinates' slope near a face: at most ~3.3)
    near_tri = np.flatnonzero(~(dmin >= near))
    far = np.flatnonzero(dmin >= near)
    cells, tris = _lists(Q, far, n, margin, dmin)
    order = np.lexsort((dmin[tris], cells))
    cells, tris = cells[order], tris[order]
    start = np.searchsorted(cells, np.arange(6 * n * n + 1))
    table = edges.table(Q, dmax, condition, light_point)
    cells = 6 * n * n
    return Buffer(n, start, tris, dmin, dmax, batch, item, Q, table, margin, near, near_tri,
                  np.full(cells, -1, dtype=np.int64), np.full(cells, np.inf), np.zeros(cells, dtype=bool),
                  np.bincount(tris, minlength=T), edges.edge_table(table))


def _light_corners(batches, light_point: NDArray):
    """Every triangle's corners relative to the light, (3 corners, 3, T), its batch, its item and
    the condition number of its member's transform (T,)."""
    parts, batch_of, item_of, condition = [], [], [], []
    for b, batch in enumerate(batches):
        mesh = batch.mesh
        world = np.einsum("gij,vj->gvi", batch.world_from_object[:, :, :3], mesh.vertices)
        world += batch.world_from_object[:, None, :, 3] - light_point
        g, f = len(batch.objects), len(mesh.faces)
        corners = world[:, mesh.faces]  # (G, F, 3 corners, 3)
        parts.append(corners.reshape(-1, 3, 3).transpose(1, 2, 0))
        batch_of.append(np.full(g * f, b, dtype=np.int64))
        item_of.append(np.arange(g * f, dtype=np.int64))
        condition.append(np.repeat(batch.condition, f))
    return (np.concatenate(parts, axis=2), np.concatenate(batch_of), np.concatenate(item_of),
            np.concatenate(condition))


def _distances(Q: NDArray) -> tuple[NDArray, NDArray]:
    """``(dmin, dmax)`` (T,): bounds of the distances of triangles ``Q`` from the light (the
    distance to their boxes, less rounding; the farthest corner); NaN corners: 0 and inf."""
    lo, hi = Q.min(axis=0), Q.max(axis=0)  # (3, T)
    gap = np.maximum(np.maximum(lo, -hi), 0.0)
    size = np.sqrt((np.maximum(np.abs(lo), np.abs(hi)) ** 2).sum(axis=0))
    dmin = np.sqrt((gap * gap).sum(axis=0)) * (1 - 1e-9) - 1e-9 * size
    dmax = np.sqrt((Q * Q).sum(axis=1)).max(axis=0) * (1 + 1e-9)
    bad = ~np.isfinite(dmin + dmax)
    return np.where(bad, 0.0, np.maximum(dmin, 0.0)), np.where(bad, np.inf, dmax)


def face_coordinates(P: NDArray, face: int):
    """``(z, u, v)`` (3, K) of corners ``P`` (3, 3, K) on cube face ``face``."""
    a, s, bu, bv = FACES[face]
    z = s * P[:, a]
    return z, P[:, bu] / z, P[:, bv] / z


def _lists(Q: NDArray, tri: NDArray, n: int, margin: float, dmin: NDArray):
    """(cell, triangle) entries of triangles ``tri`` on the six faces."""
    cells, tris = [], []
    P = Q[:, :, tri]
    for f, (a, s, bu, bv) in enumerate(FACES):  # (loop over the cube's six faces)
        z, u, v = face_coordinates(P, f)
        front = (z > 0).all(axis=0)
        u_lo, u_hi, v_lo, v_hi = u.min(axis=0), u.max(axis=0), v.min(axis=0), v.max(axis=0)
        # Across the face's plane: the part nearer it than dmin/2 is outside the face (|u| or
        # |v| > 1.2), so the triangle clipped there bounds what the face's rays can reach
        cross = np.flatnonzero(~front & ~(z <= 0).all(axis=0))
        eps = 0.5 * dmin[tri[cross]] * (1 - 1e-9)
        u_lo[cross], u_hi[cross], v_lo[cross], v_hi[cross] = _clipped(P[:, :, cross], a, s, bu, bv, eps)
        bad = ~np.isfinite(u_lo + u_hi + v_lo + v_hi)  # (NaN corners, a triangle at the light)
        touches = front | ~(z <= 0).all(axis=0)
        i0 = np.where(bad, 0, cell_index(u_lo - margin, n))
        i1 = np.where(bad, n - 1, cell_index(u_hi + margin, n))
        j0 = np.where(bad, 0, cell_index(v_lo - margin, n))
        j1 = np.where(bad, n - 1, cell_index(v_hi + margin, n))
        on = np.flatnonzero(touches & (i1 >= i0) & (j1 >= j0) & ~(u_lo > 1.5) & ~(u_hi < -1.5) & ~(v_lo > 1.5)
                            & ~(v_hi < -1.5))
        c, t = _expand(i0[on], i1[on], j0[on], j1[on], n)
        cells.append(f * n * n + c)
        tris.append(tri[on[t]])
    return np.concatenate(cells), np.concatenate(tris)


def _clipped(P: NDArray, a: int, s: float, bu: int, bv: int, eps: NDArray):
    """Face-coordinate bounds of triangles ``P`` (3, 3, K) clipped to ``z >= eps`` (K,) (one
    plane of Sutherland-Hodgman: the corners beyond it and where the edges cross it), widened
    by a relative 1e-7; empty where nothing is left, NaN where ``eps`` is not positive or the
    arithmetic failed (then the whole face)."""
    z = s * P[:, a]
    points_u, points_v, keep = [], [], []
    for k in range(3):
        points_u.append(P[k, bu] / z[k])
        points_v.append(P[k, bv] / z[k])
        keep.append(z[k] >= eps)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        t = (eps - z[i]) / (z[j] - z[i])
        points_u.append((P[i, bu] + (P[j, bu] - P[i, bu]) * t) / eps)
        points_v.append((P[i, bv] + (P[j, bv] - P[i, bv]) * t) / eps)
        keep.append((z[i] >= eps) != (z[j] >= eps))
    U, V, K = np.stack(points_u), np.stack(points_v), np.stack(keep)
    u_lo, u_hi = np.where(K, U, np.inf).min(axis=0), np.where(K, U, -np.inf).max(axis=0)
    v_lo, v_hi = np.where(K, V, np.inf).min(axis=0), np.where(K, V, -np.inf).max(axis=0)
    widen = 1e-7 * (np.abs(u_lo) + np.abs(u_hi) + np.abs(v_lo) + np.abs(v_hi) + 1.0)
    widen = np.where(K.any(axis=0), widen, 0.0)  # (nothing left: empty bounds, +inf to -inf)
    out = [u_lo - widen, u_hi + widen, v_lo - widen, v_hi + widen]
    return tuple(np.where(eps > 0, b, np.nan) for b in out)


def cell_index(u: NDArray, n: int) -> NDArray:
    """Cells (T,) of face coordinates ``u`` (clipped to the face)."""
    u = np.clip(np.nan_to_num(u, nan=0.0), -2.0, 2.0)  # (NaN: only where the whole face is taken)
    return np.clip(np.floor((u + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)


def _expand(i0, i1, j0, j1, n: int):
    """``(cell, which)``: every cell ``i·n + j`` of each range (which: its position)."""
    wi, wj = i1 - i0 + 1, j1 - j0 + 1
    count = wi * wj
    which = np.repeat(np.arange(len(count)), count)
    k = np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count)
    di, dj = np.divmod(k, wj[which])
    return (i0[which] + di) * n + j0[which] + dj, which


def ray_cells(rays, ids: NDArray, light_point: NDArray, n: int) -> tuple[NDArray, NDArray]:
    """``(cell, distance)`` (R,) of rays ``ids``: the cell of each origin's direction from the
    light, and its distance from it."""
    d = rays.origins[ids] - light_point
    return cells_of(d, n), np.sqrt((d * d).sum(axis=1))


def cells_of(d: NDArray, n: int) -> NDArray:
    """Cells (R,) of directions ``d`` (R, 3) from the light."""
    axis = np.argmax(np.abs(d), axis=1)
    rows = np.arange(len(d))
    z = d[rows, axis]
    sign = np.where(z >= 0, 0, 1)
    with np.errstate(**_QUIET):
        u = np.nan_to_num(d[rows, (axis + 1) % 3] / np.abs(z))
        v = np.nan_to_num(d[rows, (axis + 2) % 3] / np.abs(z))
    face = axis * 2 + sign
    return face * n * n + cell_index(u, n) * n + cell_index(v, n)
