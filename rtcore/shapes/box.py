"""Axis-aligned box by the slab method (lecture §10).

The box between the corners ``B1 = (X1, Y1, Z1)`` and ``B2 = (X2, Y2, Z2)`` is
the intersection of three slabs ``X1 <= x <= X2``, ... . Along a ray each slab
is crossed between ``t1`` and ``t2``; the ray is in the box between
``tnear = max(t1)`` and ``tfar = min(t2)``.

Conventions
-----------
* ``Dx = 0`` is tested exactly, as in the lecture (not ``|Dx| < Threshold``): a
  tiny but non-zero ``Dx`` gives large, correct ``t1, t2``.
* The solid is the open box ``X1 < x < X2`` (``contains``); the slabs are closed,
  so a ray sliding along a face (``Dx = 0``, ``Ox = X1``) is in the slab.
* Corners may be given in any order: ``Box`` sorts them per axis (the
  attributes ``b1, b2`` keep what was given).
* ``uv`` of a hit is its position on the face hit, in ``[0, 1]²``: for a face
  across axis ``k`` the coordinates along axes ``k + 1`` and ``k + 2`` (mod 3),
  relative to the box.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions
from ..limits import MIN_POSITIVE
from ..validate import vector
from .base import Shape, in_range


def slab(O: NDArray, D: NDArray, lo: NDArray, hi: NDArray):
    """The lecture's slab method (§10) for ``N`` rays against one box.

    Parameters
    ----------
    O, D : (N, 3) float64
        Ray origins and directions.
    lo, hi : (3,) float64
        The corners ``B1 <= B2``.

    Returns
    -------
    tnear, tfar : (N,) float64
        Where the ray enters and leaves the box (``-inf``/``+inf`` when no slab
        limits it).
    near_axis, far_axis : (N,) int64
        The axis whose slab gave ``tnear`` / ``tfar`` (``-1`` if none).
    miss : (N,) bool
        The line misses the box (``Dx = 0`` outside a slab, or ``tnear > tfar``).
        "Behind the ray" (``tfar < tmin``) is left to the caller's ``tmin``.
    """
    n = len(O)
    tnear = np.full(n, -np.inf)
    tfar = np.full(n, np.inf)
    near_axis = np.full(n, -1, dtype=np.int64)
    far_axis = np.full(n, -1, dtype=np.int64)
    miss = np.zeros(n, dtype=bool)
    for axis in range(3):
        Ox, Dx = O[:, axis], D[:, axis]
        X1, X2 = lo[axis], hi[axis]

        # Dx = 0: no hit when the origin is outside the slab, else next axis
        parallel = Dx == 0
        miss |= parallel & ((Ox < X1) | (Ox > X2))

        # t1 = (X1 - Ox)/Dx, t2 = (X2 - Ox)/Dx, swapped so that t1 <= t2
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t1 = (X1 - Ox) / Dx
            t2 = (X2 - Ox) / Dx
        swap = t1 > t2
        t1, t2 = np.where(swap, t2, t1), np.where(swap, t1, t2)

        # tnear = max(tnear, t1), tfar = min(tfar, t2)
        later = ~parallel & (t1 > tnear)
        tnear = np.where(later, t1, tnear)
        near_axis = np.where(later, axis, near_axis)
        sooner = ~parallel & (t2 < tfar)
        tfar = np.where(sooner, t2, tfar)
        far_axis = np.where(sooner, axis, far_axis)

    # tnear > tfar: the ray misses
    with np.errstate(invalid="ignore"):
        miss |= ~(tnear <= tfar)
    return tnear, tfar, near_axis, far_axis, miss


def face_normal(D: NDArray, axis: NDArray, entering: NDArray) -> NDArray:
    """(N, 3) outward normal of the face across ``axis`` (N,) that a ray along
    ``D`` (N, 3) enters (``entering`` True) or leaves; zero where ``axis = -1``."""
    n = len(D)
    rows = np.arange(n)
    safe = np.maximum(axis, 0)
    sign = np.sign(D[rows, safe])
    normal = np.zeros((n, 3))
    normal[rows, safe] = np.where(entering, -sign, sign)
    normal[axis < 0] = 0.0
    return normal


def face_uv(P: NDArray, axis: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """(N, 2) position of points ``P`` (N, 3) on the face across ``axis`` (N,),
    as fractions of the box's extent along the two other axes."""
    rows = np.arange(len(P))
    size = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(size > 0, (P - lo) / np.where(size > 0, size, 1.0), 0.0)
    safe = np.maximum(axis, 0)
    uv = np.stack((frac[rows, (safe + 1) % 3], frac[rows, (safe + 2) % 3]), axis=-1)
    return np.where((axis >= 0)[:, None] & np.isfinite(uv), uv, 0.0)


class Box(Shape):
    """Axis-aligned box between the corners ``b1`` and ``b2`` (lecture §10).

    Parameters
    ----------
    b1, b2 : (3,) array_like
        Opposite corners ``B1``, ``B2`` (any order per axis; finite).
    """

    kind = "box"
    FIELDS = (("b1", "b2"), ())

    def __init__(self, b1, b2):
        b1 = vector(b1, "Box b1")
        b2 = vector(b2, "Box b2")
        self.b1 = b1
        self.b2 = b2
        self.lo = np.minimum(b1, b2)
        self.hi = np.maximum(b1, b2)

    def to_entry(self, out) -> dict:
        return {"b1": out.vector(self.b1), "b2": out.vector(self.b2)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Box":
        b1, b2 = f["b1"].vector(3), f["b2"].vector(3)
        extent = np.abs(b2 - b1)
        if ((extent > 0) & (extent < MIN_POSITIVE * np.maximum(1.0, np.abs(b1)))).any():  # 1/extent overflows
            f["b2"].fail(f"the box's extent {extent.tolist()} is below {MIN_POSITIVE:g} on an axis (and not 0)")
        return cls(b1, b2)

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        out = ex.slab(rays, self.lo, self.hi)
        out.update(kind="box", lo=ex.vector(self.lo), hi=ex.vector(self.hi))
        out["t"] = ex.number(self.intersect(rays, options).t)
        tmin, tmax = ex.ray_range(rays)
        out["outcome"] = "missed_box" if out["miss"] else ex.classify([out["tnear"], out["tfar"]], out["t"], tmin, tmax)
        return out

    def bounds(self) -> NDArray:
        return np.stack((self.lo, self.hi))

    def contains(self, points: NDArray) -> NDArray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        with np.errstate(invalid="ignore"):
            return ((p > self.lo) & (p < self.hi)).all(axis=1)

    def _slab(self, rays: Rays):
        """Slab results with invalid rays turned into misses."""
        with np.errstate(invalid="ignore", over="ignore"):
            tnear, tfar, near_axis, far_axis, miss = slab(rays.origins, rays.directions, self.lo, self.hi)
        miss |= ~rays.valid
        return tnear, tfar, near_axis, far_axis, miss

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        tnear, tfar, near_axis, far_axis, miss = self._slab(rays)

        # The answer is tnear, or tfar when the ray starts inside (tnear <= tmin)
        use_near = tnear > rays.tmin
        t = np.where(use_near, tnear, tfar)
        hit = ~miss & in_range(t, rays)
        t = np.where(hit, t, np.inf)

        # Normal and uv of the face hit
        axis = np.where(hit, np.where(use_near, near_axis, far_axis), -1)
        with np.errstate(invalid="ignore", over="ignore"):
            P = rays.point(np.where(hit, t, 0.0))
        return Hits(
            t=t,
            prim=np.where(hit, 0, -1).astype(np.int64),
            uv=face_uv(P, axis, self.lo, self.hi),
            normal=face_normal(rays.directions, axis, use_near),
        )

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        tnear, tfar, near_axis, far_axis, miss = self._slab(rays)
        n = len(rays)

        # Two candidate events: entering at tnear, leaving at tfar
        t = np.stack((tnear, tfar), axis=1)
        t = np.where(~miss[:, None] & in_range(t, rays), t, np.inf)
        entering = np.broadcast_to(np.array([True, False]), (n, 2))
        axis = np.where(np.isfinite(t), np.stack((near_axis, far_axis), axis=1), -1)
        with np.errstate(invalid="ignore", over="ignore"):
            P = rays.origins[:, None, :] + rays.directions[:, None, :] * np.where(np.isfinite(t), t, 0.0)[..., None]
        D2 = np.repeat(rays.directions, 2, axis=0)
        normal = face_normal(D2, axis.reshape(-1), entering.reshape(-1)).reshape(n, 2, 3)
        uv = face_uv(P.reshape(-1, 3), axis.reshape(-1), self.lo, self.hi).reshape(n, 2, 2)

        # Inside just after tmin: tnear <= tmin < tfar
        inside0 = ~miss & (tnear <= rays.tmin) & (rays.tmin < tfar)
        return Events.from_candidates(
            t=t,
            entering=entering & np.isfinite(t),
            normal=normal,
            prim=np.where(np.isfinite(t), 0, -1).astype(np.int64),
            uv=uv,
            inside0=inside0,
        )
