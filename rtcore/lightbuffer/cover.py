"""Covered cells of the light buffer: a triangle covers the whole cell, so its rays need no test.

A cell is *covered* when one of its triangles, in front of the light on the cell's face, holds
the cell's four corners (widened by the buffer's margin) inside its projection with a relative
margin: every ray through the cell crosses it. A ray of that cell whose origin lies beyond the
triangle's farthest point, and whose segment reaches past its nearest, is blocked with no test,
when the lecture's ``|N·D| >= Threshold`` holds at every crossing (a bound on the cosine from
the light). Cells are examined the first time a query has rays in them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from . import edges
from .grid import Buffer, face_coordinates

_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")


def examine(buffer: Buffer, cells: NDArray) -> None:
    """Find the covering triangle (the nearest-ending one) of each of ``cells`` (K,) not yet
    examined, into ``buffer.cover`` and ``buffer.cover_far``."""
    cells = np.unique(cells[~buffer.cover_done[cells]])
    buffer.cover_done[cells] = True
    count = buffer.start[cells + 1] - buffer.start[cells]
    if not count.sum():
        return
    with np.errstate(**_QUIET):
        _examine(buffer, np.repeat(cells, count), _ranges(buffer.start[cells], count))


def _ranges(first: NDArray, count: NDArray) -> NDArray:
    """The positions ``first[k] .. first[k] + count[k] - 1`` of every range, concatenated."""
    return np.arange(count.sum()) - np.repeat(np.cumsum(count) - count - first, count)


def _examine(buffer: Buffer, cell: NDArray, at: NDArray) -> None:
    tri = buffer.tri[at]
    n = buffer.n
    table = buffer.table
    # Candidates: sound triangles far enough from the light for their projections' rounding,
    # listed in 3 x 3 cells at least (a covering one reaches a margin beyond its cell's sides)
    cond = table[tri, edges.COND]
    sound = np.isfinite(cond) & (buffer.dmin[tri] > 1e-7 * cond * table[tri, edges.SCALE]) & (buffer.listed[tri] >= 9)
    cell, tri = cell[sound], tri[sound]
    face, local = np.divmod(cell, n * n)
    ci, cj = np.divmod(local, n)
    size = 2.0 / n
    found = np.zeros(len(tri), dtype=bool)
    for f in np.unique(face):  # (loop over the cube's faces in use)
        k = np.flatnonzero(face == f)
        z, u, v = face_coordinates(buffer.corners[:, :, tri[k]], int(f))
        x, y = -1.0 + ci[k] * size, -1.0 + cj[k] * size
        lo, hi = -buffer.margin, size + buffer.margin
        corners = [(x + du, y + dv) for du in (lo, hi) for dv in (lo, hi)]  # (the cell's four corners)
        found[k] = (z > 0).all(axis=0) & _in_triangle(u, v, corners)
    cell, tri = cell[found], tri[found]
    far = buffer.dmax[tri]
    order = np.lexsort((far, cell))[::-1]  # the nearest-ending triangle of a cell written last
    buffer.cover[cell[order]] = tri[order]
    buffer.cover_far[cell[order]] = far[order]


def _in_triangle(U: NDArray, V: NDArray, corners) -> NDArray:
    """Whether all of the points ``corners`` (``(x, y)`` pairs, each (E,)) lie inside triangles
    ``(U, V)`` (3, E) with a relative margin (NaN and overflowing corners are never inside)."""
    scale = 1e-6 * (np.abs(U).max(axis=0) + np.abs(V).max(axis=0) + 1.0) ** 2
    edge = [(U[j] - U[i], V[j] - V[i], U[i], V[i]) for i, j in ((0, 1), (1, 2), (2, 0))]
    inside = np.ones(U.shape[1], dtype=bool)
    for x, y in corners:
        e = [du * (y - v0) - dv * (x - u0) for du, dv, u0, v0 in edge]
        inside &= ((e[0] > scale) & (e[1] > scale) & (e[2] > scale)) | ((e[0] < -scale) & (e[1] < -scale)
                                                                         & (e[2] < -scale))
    return inside


def covered(buffer: Buffer, cell: NDArray, ahead, delta: NDArray, rays_tmin: NDArray, length: NDArray,
            threshold: float | None) -> NDArray:
    """(R,) bool: rays (their cells ``cell``, ``ahead = (s_near, s_end)``, line distances
    ``delta``, ``tmin``, ``|D|``) that surely cross their cell's covering triangle within
    ``(tmin, tmax)``: blocked with no test."""
    tri = buffer.cover[cell]
    has = tri >= 0
    tri = np.where(has, tri, 0)
    s_near, s_end = ahead
    far, dmin = buffer.dmax[tri], buffer.dmin[tri]
    with np.errstate(**_QUIET):
        slack = tolerances.LIGHT_BUFFER_EXACT_MARGIN * (buffer.table[tri, edges.SCALE] + s_near) + delta
        # The crossing's distance along the ray lies in [s_near - far, s_near - dmin + delta]
        ok = has & (s_near - far > rays_tmin * length + slack) & (s_near - dmin + slack < s_end)
        if threshold is not None:  # (the cosine at every crossing, less the stray's angle)
            cosine = np.abs(buffer.table[tri, edges.C_PLANE]) / far - 1.01 * delta / dmin
            ok &= cosine / buffer.table[tri, edges.COND] > threshold * (1 + 1e-6) + 1e-12
    return ok
