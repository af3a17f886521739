"""Strand geometry as Cycles makes it, from keys to round segments (bpy-free).

Cycles traces a strand's keys as a Catmull-Rom curve (its "3D curves": a circle
of the interpolated radius swept along it; the end keys are repeated, so the
curve starts and ends at them). rtcore traces round linear segments
(:class:`rtcore.shapes.curves.Curves`), so each span between two keys is
subdivided into pieces on that curve (:data:`ROUND_PIECES` for 3D curves, Cycles'
own ``2^subdivisions`` for ribbons): positions and radii are interpolated with
the same basis.

Particle hair keys get their radius from the particle settings as Cycles'
``shaperadius`` does: with ``time`` the key's length along the strand over the
strand's length, ``r = (1 - time)^p·(root - tip) + tip`` (``p = 1 + shape`` for a
negative shape, ``1 / (1 - shape)`` else), ``root = radius_scale·root_radius / 2``,
``tip = radius_scale·tip_radius / 2``, and 0 at the last key with "close tip".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Pieces per span between two keys for ribbons when the scene does not say (Cycles' default
#: ``cycles_curves.subdivisions`` is 2: 2^2 pieces).
SUBDIVISIONS = 4
#: Pieces per span of a round strand (3D curves). Measured against Cycles (tests/blender/
#: test_points_curves.py, 480 px): 4 pieces gave a 6-key Curves ring IoU 0.9917 and a 3-key arch
#: 0.915, 16 pieces 0.9994 and 0.997 (hair of 9 keys 0.9997 either way); pieces by the tangent's
#: turn (2.5° each) did worse (0.990 on the ring): Cycles' curve bends between the keys.
ROUND_PIECES = 16


def catmull_rom_weights(u: NDArray) -> NDArray:
    """(K, 4) uniform Catmull-Rom weights of the four keys ``P[i-1], P[i], P[i+1], P[i+2]`` at ``u`` (K,)."""
    u2, u3 = u * u, u * u * u
    return 0.5 * np.stack(
        (-u3 + 2 * u2 - u, 3 * u3 - 5 * u2 + 2, -3 * u3 + 4 * u2 + u, u3 - u2), axis=-1
    )


def catmull_rom_derivative_weights(u: NDArray) -> NDArray:
    """(K, 4) the derivatives in ``u`` of :func:`catmull_rom_weights` at ``u`` (K,): the curve's tangent."""
    u2 = u * u
    return 0.5 * np.stack((-3 * u2 + 4 * u - 1, 9 * u2 - 10 * u, -9 * u2 + 8 * u + 1, 3 * u2 - 2 * u), axis=-1)


def subdivide(points: NDArray, radii: NDArray, offsets: NDArray, pieces: int = ROUND_PIECES,
              with_tangents: bool = False):
    """Points of the Catmull-Rom curves through each strand's keys.

    Parameters
    ----------
    points : (P, 3) float
    radii : (P,) float
    offsets : (C + 1,) int
        Strand ``k`` is keys ``offsets[k]:offsets[k + 1]`` (at least one key each).
    pieces : int
        Pieces per span (Cycles' ribbons: ``2^subdivisions``; round strands
        :data:`ROUND_PIECES`).

    Returns
    -------
    points : (Q, 3) float64
    radii : (Q,) float64
        Interpolated the same way, clipped at 0.
    offsets : (C + 1,) int64
        The keys themselves are kept; each span gives its pieces.
    tangents : (Q, 3) float64
        With ``with_tangents``: the curve's derivative at each point (a strand's last
        key: its last span's at ``u = 1``).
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
    values = np.concatenate((points, radii[:, None]), axis=1)[controls]  # (S, 4, 4)
    n = np.full(len(span), int(pieces))
    # Samples u = j / n_s of every span s, j = 0 .. n_s - 1
    of_span = np.repeat(np.arange(len(span)), n)
    j = np.arange(len(of_span)) - np.repeat(np.cumsum(n) - n, n)
    W = catmull_rom_weights(j / n[of_span])  # (Q, 4)
    samples = np.einsum("qj,qjc->qc", W, values[of_span])
    if with_tangents:
        dW = catmull_rom_derivative_weights(j / n[of_span])
        last_span = np.flatnonzero(np.r_[span[1:] != span[:-1] + 1, True]) if len(span) else np.zeros(0, int)
        tangent_end = np.einsum("qj,qjc->qc", catmull_rom_derivative_weights(np.ones(len(last_span))),
                                values[last_span][:, :, :3])
        tangents = np.einsum("qj,qjc->qc", dW, values[of_span][:, :, :3])
    # Order: each strand's span samples, then its last key
    ends = offsets[1:] - 1
    key = np.concatenate((span[of_span], ends))
    order = np.lexsort((np.concatenate((j, np.full(len(ends), int(pieces)))), key))
    out = np.concatenate((samples, values_at(points, radii, ends)))[order]
    if with_tangents:
        # A strand of one key has no tangent; the others end with their last span's
        end_tangent = np.zeros((len(ends), 3))
        end_tangent[counts > 1] = tangent_end
        tangents = np.concatenate((tangents, end_tangent))[order]
    per_curve = np.bincount(curve[span], weights=n, minlength=len(counts)).astype(np.int64) + 1
    new_offsets = np.concatenate(([0], np.cumsum(per_curve)))
    if with_tangents:
        return out[:, :3], np.maximum(out[:, 3], 0.0), new_offsets, tangents
    return out[:, :3], np.maximum(out[:, 3], 0.0), new_offsets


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
