"""Strand geometry as Cycles makes it, from keys to round segments (bpy-free).

Cycles traces a strand's keys as a Catmull-Rom curve (its "3D curves": a circle
of the interpolated radius swept along it; the end keys are repeated, so the
curve starts and ends at them). rtcore traces round linear segments
(:class:`rtcore.shapes.curves.Curves`), so each span between two keys is
subdivided into ``subdivisions`` pieces on that curve: positions and radii are
interpolated with the same basis.

Particle hair keys get their radius from the particle settings as Cycles'
``shaperadius`` does: with ``time`` the key's length along the strand over the
strand's length, ``r = (1 - time)^p·(root - tip) + tip`` (``p = 1 + shape`` for a
negative shape, ``1 / (1 - shape)`` else), ``root = radius_scale·root_radius / 2``,
``tip = radius_scale·tip_radius / 2``, and 0 at the last key with "close tip".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Pieces per span between two keys when strands are subdivided into round segments (count).
#: Measured against Cycles (3D curves, tests/blender/test_points_curves.py): 4 pieces gave hair
#: IoU 0.997 (8: 0.989, 16: 0.985) and a 6-key Curves ring 0.992 (8: 0.998, 16: 0.999).
SUBDIVISIONS = 4


def catmull_rom_weights(u: NDArray) -> NDArray:
    """(K, 4) uniform Catmull-Rom weights of the four keys ``P[i-1], P[i], P[i+1], P[i+2]`` at ``u`` (K,)."""
    u2, u3 = u * u, u * u * u
    return 0.5 * np.stack(
        (-u3 + 2 * u2 - u, 3 * u3 - 5 * u2 + 2, -3 * u3 + 4 * u2 + u, u3 - u2), axis=-1
    )


def subdivide(points: NDArray, radii: NDArray, offsets: NDArray, subdivisions: int = SUBDIVISIONS):
    """Points of the Catmull-Rom curves through each strand's keys, ``subdivisions`` per span.

    Parameters
    ----------
    points : (P, 3) float
    radii : (P,) float
    offsets : (C + 1,) int
        Strand ``k`` is keys ``offsets[k]:offsets[k + 1]`` (at least one key each).

    Returns
    -------
    points : (Q, 3) float64
    radii : (Q,) float64
        Interpolated the same way, clipped at 0.
    offsets : (C + 1,) int64
        ``Q = sum((n_k - 1)·subdivisions + 1)``; the keys themselves are kept.
    """
    points = np.asarray(points, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    counts = np.diff(offsets)
    curve = np.repeat(np.arange(len(counts)), counts)
    first, last = offsets[:-1][curve], offsets[1:][curve] - 1
    # Spans: keys i with i + 1 on the same strand; their four control keys, the ends repeated
    span = np.flatnonzero(np.arange(len(points)) < last)
    controls = np.stack([np.clip(span + d, first[span], last[span]) for d in (-1, 0, 1, 2)], axis=-1)
    k = int(subdivisions)
    W = catmull_rom_weights(np.arange(k) / k)  # (k, 4)
    values = np.concatenate((points, radii[:, None]), axis=1)[controls]  # (S, 4, 4)
    samples = np.einsum("kj,sjc->skc", W, values).reshape(-1, 4)
    # Order: each strand's span samples, then its last key
    sample_key = np.repeat(span, k) * (k + 1) + np.tile(np.arange(k), len(span))
    end_key = (offsets[1:] - 1) * (k + 1) + k
    order = np.argsort(np.concatenate((sample_key, end_key)), kind="stable")
    values = np.concatenate((samples, values_at(points, radii, offsets[1:] - 1)))[order]
    new_offsets = np.concatenate(([0], np.cumsum((counts - 1) * k + 1)))
    return values[:, :3], np.maximum(values[:, 3], 0.0), new_offsets


def values_at(points: NDArray, radii: NDArray, index: NDArray) -> NDArray:
    """(len(index), 4): position and radius of keys ``index``."""
    return np.concatenate((points[index], radii[index, None]), axis=1)


def hair_radii(points: NDArray, offsets: NDArray, root: float, tip: float, shape: float, close_tip: bool) -> NDArray:
    """(P,) radius of each particle hair key by Cycles' ``shaperadius`` (see the module docstring).

    ``root`` and ``tip`` are radii (``radius_scale·root_radius / 2`` and the tip's).
    """
    points = np.asarray(points, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    counts = np.diff(offsets)
    curve = np.repeat(np.arange(len(counts)), counts)
    # Length along each strand up to each key, over the strand's length
    step = np.zeros(len(points))
    if len(points) > 1:
        step[1:] = np.linalg.norm(points[1:] - points[:-1], axis=1)
    step[offsets[:-1][counts > 0]] = 0.0
    along = np.cumsum(step)
    along -= along[offsets[:-1]][curve]
    total = along[offsets[1:] - 1][curve]
    time = np.where(total > 0, along / np.where(total > 0, total, 1.0), 0.0)
    radius = 1.0 - np.clip(time, 0.0, 1.0)
    if shape < 0:
        radius = radius ** (1.0 + shape)
    elif shape > 0:
        radius = radius ** (1.0 / (1.0 - shape))
    radius = radius * (root - tip) + tip
    if close_tip:
        radius[offsets[1:] - 1] = 0.0
    return radius
