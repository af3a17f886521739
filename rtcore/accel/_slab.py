"""Conservative ray-box slab tests shared by the structures (lecture §10).

A structure may only skip a box when no hit of the pair test can lie in it,
otherwise it would not return exactly what brute force returns. Two things make
the box tests conservative:

* boxes are widened by ``margin(lo, hi)`` (a relative ``tolerances.BOX_MARGIN`` of the
  scene's size) before they are stored, and rounded outward when stored as
  float32 (``np.nextafter``);
* a box's ``tfar`` is scaled by ``1 + tolerances.SLAB_EPS`` before it is compared, which
  covers the relative rounding error of ``t = (X1 - Ox) / Dx``.

A zero direction component (the lecture's ``Dx = 0`` case) gets ``1 / Dx =
±inf``: then ``(X1 - Ox) * inf`` is ``±inf`` with the right sign, which is the
"``Ox`` outside the slab: no hit" rule without a branch, at any distance of the
origin (a finite stand-in such as 1e300 would make a slab finite for a ray from
1e300 away). ``Ox`` exactly on a slab plane gives ``0 * inf = nan``, and a NaN
slab is never met: sound, because stored boxes are widened (the ray lies a
widening away from every item inside). A subnormal ``Dx`` whose inverse
overflows gets the largest finite float instead.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays

#: Largest finite float64: the stand-in for ``1 / Dx`` where it overflows.
HUGE = float(np.finfo(np.float64).max)



def margin(lo: NDArray, hi: NDArray) -> float:
    """Absolute widening of stored boxes.

    ``BOX_MARGIN`` times the extent of all finite boxes, plus a few float64 ulps
    of the largest coordinate (pair tests round relative to the coordinates).
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if lo.ndim == 2 and len(lo) and np.isfinite(lo).all() and np.isfinite(hi).all():
        # All finite (the usual case): per-axis extremes, one contiguous pass each
        low = column_reduce(lo, np.minimum)
        high = column_reduce(hi, np.maximum)
        biggest = max(float(np.abs(low).max()), float(np.abs(high).max()), float(lo.max()),
                      float(-hi.min()))
        return tolerances.BOX_MARGIN * float((high - low).max()) + 1e-12 * biggest + 1e-300
    finite = np.isfinite(lo) & np.isfinite(hi)
    if not finite.any():
        return 0.0
    low = np.where(finite, lo, np.inf).min(axis=0)
    high = np.where(finite, hi, -np.inf).max(axis=0)
    extent = float(np.nanmax(np.where(np.isfinite(high - low), high - low, 0.0)))
    biggest = max(float(np.abs(lo[finite]).max()), float(np.abs(hi[finite]).max()))
    return tolerances.BOX_MARGIN * extent + 1e-12 * biggest + 1e-300


def column_reduce(a: NDArray, op) -> NDArray:
    """``op.reduce(a, axis=0)`` of an ``(N, 3)`` array, axis by axis (several times faster)."""
    return np.array([op.reduce(a[:, k]) for k in range(a.shape[1])])


def inverse_directions(directions: NDArray) -> NDArray:
    """(N, 3) ``1 / D``: ``±inf`` where a component is zero, ``±HUGE`` where it overflows."""
    with np.errstate(divide="ignore", over="ignore"):
        inv = 1.0 / directions
    return np.where((directions != 0) & np.isinf(inv), np.copysign(HUGE, directions), inv)


def slab64(origins: NDArray, inv: NDArray, lo: NDArray, hi: NDArray, tmin: NDArray, tmax: NDArray):
    """Float64 slab test of ray rows against box rows (broadcasting).

    Parameters
    ----------
    origins, inv : (M, 3) float64
        Ray origins and ``1 / D`` (from :func:`inverse_directions`).
    lo, hi : (M, 3) float64
        Box corners (already widened by the caller if needed).
    tmin, tmax : (M,) float64
        The rays' intervals.

    Returns
    -------
    hit : (M,) bool
    tnear, tfar : (M,) float64
        ``tnear`` clipped to ``tmin``.
    """
    # (NaN where an origin lies on the plane of a zero-direction slab, -inf + inf
    # for a slab missed: never met)
    with np.errstate(invalid="ignore", over="ignore"):
        t1 = (lo - origins) * inv
        t2 = (hi - origins) * inv
        tn = np.minimum(t1, t2)
        tf = np.maximum(t1, t2)
        # tnear = max over the slabs, tfar = min over the slabs (lecture §10)
        tnear = np.maximum(np.maximum(tn[..., 0], tn[..., 1]), np.maximum(tn[..., 2], tmin))
        tfar = np.minimum(np.minimum(tf[..., 0], tf[..., 1]), tf[..., 2])
        tfar = tfar + np.abs(tfar) * tolerances.SLAB_EPS
        hit = (tnear <= tfar) & (tnear <= tmax)
    return hit, tnear, tfar


def item_boxes_hit(rays: Rays, ray_idx: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """(M,) bool: whether each ray meets each (widened) item box, pair by pair.

    The exact test that ``candidates`` answers with, whatever the structure.
    """
    O, D, tmin, tmax = rays.origins[ray_idx], rays.directions[ray_idx], rays.tmin[ray_idx], rays.tmax[ray_idx]
    hit, _, _ = slab64(O, inverse_directions(D), lo, hi, tmin, tmax)
    # Rays.valid of the pairs' rows only (not of the whole batch, once per chunk)
    valid = np.isfinite(O).all(axis=1) & np.isfinite(D).all(axis=1) & (np.abs(D).max(axis=1) > 0) & ~(tmin > tmax)
    return hit & valid


def boxes_met(rays: Rays, lo: NDArray, hi: NDArray) -> NDArray:
    """(B, N) bool: whether each ray meets each box, one float64 slab test each.

    The object-box test of a scene's top level: the same test ``candidates``
    answers with, for a few boxes (``lo, hi`` ``(B, 3)``, already widened, see
    :func:`widened_boxes`) against many rays, box by box. Invalid rays meet none.
    """
    lo = np.asarray(lo, dtype=np.float64).reshape(-1, 3)
    hi = np.asarray(hi, dtype=np.float64).reshape(-1, 3)
    met = np.zeros((len(lo), len(rays)), dtype=bool)
    if not len(rays):
        return met
    inv = inverse_directions(rays.directions)
    for j in range(len(lo)):
        met[j], _, _ = slab64(rays.origins, inv, lo[j], hi[j], rays.tmin, rays.tmax)
    met &= rays.valid
    return met


def widened_boxes(lo: NDArray, hi: NDArray):
    """``(lo, hi)`` ``(P, 3)`` float64: the boxes as every structure stores them, widened by
    :func:`margin` of the whole set (what :func:`boxes_met` and ``candidates`` test)."""
    return widen(lo, hi, margin(lo, hi))


def widen(lo: NDArray, hi: NDArray, pad: float):
    """Boxes widened by ``pad`` on every side, as float64 copies."""
    return np.asarray(lo, dtype=np.float64) - pad, np.asarray(hi, dtype=np.float64) + pad


def to_float32_outward(lo: NDArray, hi: NDArray):
    """Float32 copies of boxes rounded outward (never smaller than the float64 box)."""
    lo32 = np.asarray(lo, dtype=np.float32)
    hi32 = np.asarray(hi, dtype=np.float32)
    lo32 = lo32.copy() if lo32 is lo else lo32
    hi32 = hi32.copy() if hi32 is hi else hi32
    with np.errstate(invalid="ignore"):
        np.nextafter(lo32, np.float32(-np.inf), out=lo32, where=lo32 > lo)
        np.nextafter(hi32, np.float32(np.inf), out=hi32, where=hi32 < hi)
    return lo32, hi32
