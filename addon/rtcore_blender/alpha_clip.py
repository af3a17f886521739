"""Triangles clipped where a linearly interpolated corner value reaches a threshold (NumPy only).

A colour attribute's alpha is interpolated across each triangle with its
barycentrics, so the part of a triangle where it is ``>= threshold`` is the
triangle cut by one straight line (the iso-line): the whole triangle, nothing,
one triangle (one corner kept) or a quad (two corners kept), split in two.
:func:`clip_triangles` returns the pieces as barycentric corners in their
source triangle, so positions, normals, UVs and colours are all interpolated
the same way (:func:`interpolate`). Pieces keep their source's winding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def clip_triangles(values, threshold: float) -> tuple[NDArray, NDArray]:
    """The parts of triangles where their interpolated corner ``values`` are ``>= threshold``.

    Parameters
    ----------
    values : (F, 3) float
        The value at each triangle's corners.
    threshold : float

    Returns
    -------
    source : (M,) int64
        The triangle each piece comes from.
    bary : (M, 3, 3) float64
        Each piece's corners as barycentric weights of its source's corners
        (``bary[m, c]`` weighs corners 0, 1, 2 of ``source[m]``); pieces of zero area are left out.
    """
    A = np.asarray(values, dtype=np.float64).reshape(-1, 3)
    keep = A >= threshold
    kept = keep.sum(axis=1)
    eye = np.eye(3)
    # Whole triangles: all three corners reach the threshold
    whole = np.flatnonzero(kept == 3)
    pieces = [(whole, np.broadcast_to(eye, (len(whole), 3, 3)))]
    # One or two corners kept: the odd corner o (the kept one, or the dropped one) first, winding kept
    cut = np.flatnonzero((kept == 1) | (kept == 2))
    odd_is_kept = kept[cut] == 1
    o = np.where(odd_is_kept, np.argmax(keep[cut], axis=1), np.argmin(keep[cut], axis=1))
    order = (o[:, None] + np.arange(3)) % 3
    a = np.take_along_axis(A[cut], order, axis=1)
    W = eye[order]  # (C, 3, 3): corners o, o+1, o+2 as barycentrics
    # Where the iso-line crosses the edges o -> o+1 and o -> o+2
    s1 = ((threshold - a[:, 0]) / (a[:, 1] - a[:, 0]))[:, None]
    s2 = ((threshold - a[:, 0]) / (a[:, 2] - a[:, 0]))[:, None]
    p1 = (1 - s1) * W[:, 0] + s1 * W[:, 1]
    p2 = (1 - s2) * W[:, 0] + s2 * W[:, 2]
    one, two = odd_is_kept, ~odd_is_kept
    # One corner kept: the triangle (o, p1, p2); two kept: the quad (p1, o+1, o+2, p2) as two triangles
    pieces.append((cut[one], np.stack((W[one, 0], p1[one], p2[one]), axis=1)))
    pieces.append((cut[two], np.stack((p1[two], W[two, 1], W[two, 2]), axis=1)))
    pieces.append((cut[two], np.stack((p1[two], W[two, 2], p2[two]), axis=1)))
    source = np.concatenate([p[0] for p in pieces]).astype(np.int64)
    bary = np.concatenate([p[1] for p in pieces]).reshape(-1, 3, 3)
    # Pieces of zero area (the iso-line through a corner) left out
    e1, e2 = bary[:, 1] - bary[:, 0], bary[:, 2] - bary[:, 0]
    area = np.abs(np.cross(e1, e2)).sum(axis=1)
    solid = area > 1e-12
    order = np.argsort(source[solid], kind="stable")
    return source[solid][order], bary[solid][order]


def interpolate(corner_values, source: NDArray, bary: NDArray) -> NDArray:
    """``(M, 3, ...)``: per-corner data ``corner_values`` (F, 3, ...) at the pieces' corners."""
    values = np.asarray(corner_values, dtype=np.float64)[source]  # (M, 3, ...)
    return np.einsum("mcj,mj...->mc...", bary, values)
