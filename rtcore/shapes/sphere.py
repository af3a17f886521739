"""The sphere, by the lecture's two methods: algebraic (§7) and geometric (§8).

Both are written out below, side by side, as the lecture gives them; the
query option ``TraceOptions.sphere`` picks one. Ray directions are unit (the
:class:`~rtcore.rays.Rays` contract; an :class:`~rtcore.shapes.instance.Instance`
normalises them), which both methods assume, as the lecture does.

Rays start at ``tmin`` (the lecture's ``Threshold`` by default), not at ``O``:
a hit counts only when ``tmin < t < tmax``. The lecture's tests are about
where the ray *starts*, so §8 reads them at the start point ``S = O + tmin·D``:

1. ``(C - S)² < R²``: the ray starts inside, ``t = OK + sqrt(h²)``;
2. else ``OK < tmin``: the centre is behind the start, miss;
3. else ``h² < 0``: the ray passes by, miss;
4. else ``t = OK - sqrt(h²)``; should this near root be ``<= tmin`` (a start
   within rounding of the surface), the start is already past it: take the
   far root, as in step 1.

With ``tmin = 0`` these are the lecture's four steps word for word. ``OC``,
``OK`` and ``h²`` themselves are measured from ``O``, so that the roots are the
same numbers as in the algebraic method up to rounding.

``uv`` of a hit is ``(phi / 2π, theta / π)`` of its unit normal ``n``:
``phi = atan2(ny, nx)`` in ``[0, 2π)``, ``theta = arccos(nz)`` from ``+z``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions, dot, normalize
from .base import Shape, in_range
from ..validate import number, vector


# -- §7, algebraic ----------------------------------------------------------------------


def sphere_roots_algebraic(O: NDArray, D: NDArray, C: NDArray, R: float):
    """Both roots of §7: ``t = -D·(O - C) ± sqrt((D·(O - C))² - (O - C)² + R²)``.

    Parameters
    ----------
    O, D : (N, 3) float64
        Ray origins and unit directions.
    C : (3,) float64
        Centre.
    R : float
        Radius.

    Returns
    -------
    t1, t2 : (N,) float64
        ``t1 <= t2``; NaN where the discriminant is negative (no real root).
    """
    # D²·t² + 2·(D·(O - C))·t + (O - C)² - R² = 0 with D² = 1
    OmC = O - C
    DOmC = dot(D, OmC)
    discriminant = DOmC * DOmC - dot(OmC, OmC) + R * R
    with np.errstate(invalid="ignore"):
        root = np.sqrt(discriminant)
    return -DOmC - root, -DOmC + root


def sphere_nearest_algebraic(rays: Rays, C: NDArray, R: float) -> NDArray:
    """§7 nearest hit: the smaller root if it is past ``tmin``, else the larger.

    Returns
    -------
    t : (N,) float64
        In ``(tmin, tmax)``, ``inf`` for a miss.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        t1, t2 = sphere_roots_algebraic(rays.origins, rays.directions, C, R)
    t = np.where(t1 > rays.tmin, t1, t2)
    return np.where(rays.valid & in_range(t, rays), t, np.inf)


# -- §8, geometric ----------------------------------------------------------------------


def sphere_roots_geometric(O: NDArray, D: NDArray, C: NDArray, R: float):
    """§8's quantities and both roots ``OK ∓ sqrt(h²)``.

    Parameters
    ----------
    O, D : (N, 3) float64
        Ray origins and unit directions.
    C : (3,) float64
        Centre.
    R : float
        Radius.

    Returns
    -------
    OK, h2 : (N,) float64
        ``OK = OC·D`` (the centre projected on the ray, ``OC = C - O``) and
        ``h² = R² - (OC² - OK²)``.
    near, far : (N,) float64
        ``OK - sqrt(h²)`` and ``OK + sqrt(h²)``, NaN where ``h² < 0``.
    """
    OC = C - O
    OK = dot(OC, D)
    OC2 = dot(OC, OC)
    h2 = R * R - (OC2 - OK * OK)
    with np.errstate(invalid="ignore"):
        h = np.sqrt(h2)
    return OK, h2, OK - h, OK + h


def sphere_nearest_geometric(rays: Rays, C: NDArray, R: float) -> NDArray:
    """§8 nearest hit, its four steps read at the start point ``S = O + tmin·D``.

    Returns
    -------
    t : (N,) float64
        In ``(tmin, tmax)``, ``inf`` for a miss.
    """
    tmin = rays.tmin
    with np.errstate(invalid="ignore", over="ignore"):
        OK, h2, near, far = sphere_roots_geometric(rays.origins, rays.directions, C, R)
        S = rays.origins + rays.directions * tmin[:, None]
        SC = C - S
        starts_inside = dot(SC, SC) < R * R

    # 1. The ray starts inside: t = OK + sqrt(h²)
    t = np.where(starts_inside, far, np.inf)
    # 2. Else the centre is behind the start: miss
    behind = ~starts_inside & (OK < tmin)
    # 3. Else h² < 0, the ray passes by: miss
    passes_by = ~starts_inside & ~behind & (h2 < 0)
    # 4. Else t = OK - sqrt(h²) (the far root if the start is already past it)
    outside = ~starts_inside & ~behind & ~passes_by
    t = np.where(outside, np.where(near > tmin, near, far), t)

    return np.where(rays.valid & in_range(t, rays), t, np.inf)


# -- the shape ----------------------------------------------------------------------------


def spherical_uv(n: NDArray) -> NDArray:
    """(..., 2) ``(phi / 2π, theta / π)`` of unit vectors ``n`` (..., 3)."""
    phi = np.arctan2(n[..., 1], n[..., 0])
    phi = np.where(phi < 0, phi + 2 * np.pi, phi)
    theta = np.arccos(np.clip(n[..., 2], -1.0, 1.0))
    return np.stack((phi / (2 * np.pi), theta / np.pi), axis=-1)


class Sphere(Shape):
    """Sphere of centre ``center`` and radius ``radius``; the solid is its inside.

    Parameters
    ----------
    center : (3,) array_like
    radius : float
        Positive.
    """

    kind = "sphere"
    FIELDS = (("center", "radius"), ())

    def __init__(self, center, radius):
        self.center = vector(center, "Sphere center")
        self.radius = number(radius, "Sphere radius", positive=True)

    def to_entry(self, out) -> dict:
        return {"center": out.vector(self.center), "radius": float(self.radius)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Sphere":
        return cls(f["center"].vector(3), f["radius"].number(positive=True))

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        return explain_sphere(self, rays, options, ex)

    def bounds(self) -> NDArray:
        return np.stack((self.center - self.radius, self.center + self.radius))

    def contains(self, points: NDArray) -> NDArray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        with np.errstate(invalid="ignore", over="ignore"):
            PC = p - self.center
            return dot(PC, PC) < self.radius * self.radius

    def roots(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS):
        """(N,) near and far roots by the method of ``options.sphere`` (NaN: none)."""
        with np.errstate(invalid="ignore", over="ignore"):
            if options.sphere == "geometric":
                _, _, near, far = sphere_roots_geometric(rays.origins, rays.directions, self.center, self.radius)
            else:
                near, far = sphere_roots_algebraic(rays.origins, rays.directions, self.center, self.radius)
        return near, far

    def _surface(self, rays: Rays, t: NDArray):
        """Outward normals and uv at the finite ``t`` (N, ...) of the rays."""
        finite = np.isfinite(t)
        shape = t.shape + (3,)
        O = rays.origins.reshape((len(rays),) + (1,) * (t.ndim - 1) + (3,))
        D = rays.directions.reshape(O.shape)
        with np.errstate(invalid="ignore", over="ignore"):
            P = O + D * np.where(finite, t, 0.0)[..., None]
            # (P - C) / R is unit only if P lies exactly on the sphere: normalise it
            normal = np.where(finite[..., None], normalize(P - self.center), 0.0)
        normal = np.broadcast_to(normal, shape)
        uv = np.where(finite[..., None], spherical_uv(normal), 0.0)
        return normal, uv

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        if options.sphere == "geometric":
            t = sphere_nearest_geometric(rays, self.center, self.radius)
        else:
            t = sphere_nearest_algebraic(rays, self.center, self.radius)
        normal, uv = self._surface(rays, t)
        return Hits(t=t, prim=np.where(np.isfinite(t), 0, -1).astype(np.int64), uv=uv, normal=normal)

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        near, far = self.roots(rays, options)
        valid = rays.valid

        # Entering at the near root, leaving at the far one, where they lie in (tmin, tmax)
        t = np.stack((near, far), axis=1)
        t = np.where(valid[:, None] & in_range(t, rays), t, np.inf)
        normal, uv = self._surface(rays, t)

        # Inside just after tmin: near <= tmin < far
        inside0 = valid & (near <= rays.tmin) & (rays.tmin < far)
        n = len(rays)
        return Events.from_candidates(
            t=t,
            entering=np.broadcast_to(np.array([True, False]), (n, 2)) & np.isfinite(t),
            normal=np.ascontiguousarray(normal),
            prim=np.where(np.isfinite(t), 0, -1).astype(np.int64),
            uv=uv,
            inside0=inside0,
        )


def explain_sphere(shape: Sphere, rays: Rays, options: TraceOptions, ex) -> dict:
    """:meth:`Sphere.explain`: §7's discriminant or §8's steps, the roots, ``t`` and the outcome."""
    O, D, C, R = rays.origins, rays.directions, shape.center, shape.radius
    tmin, tmax = ex.ray_range(rays)
    out = {"kind": "sphere", "center": ex.vector(C), "radius": float(R), "method": options.sphere}
    f = ex.number
    with np.errstate(invalid="ignore", over="ignore"):
        if options.sphere == "geometric":
            # §8: OC = C - O, OK = OC·D, h² = R² - (OC² - OK²)
            OK, h2, near, far = sphere_roots_geometric(O, D, C, R)
            OC = C - O
            S = O + D * rays.tmin[:, None]
            starts_inside = f(dot(C - S, C - S)) < R * R
            step = 1 if starts_inside else 2 if f(OK) < tmin else 3 if f(h2) < 0 else 4
            out.update(OC=ex.vector(OC), OC2=f(dot(OC, OC)), OK=f(OK), h2=f(h2), step=step)
        else:
            # §7: t = -D·(O - C) ± sqrt((D·(O - C))² - (O - C)² + R²)
            near, far = sphere_roots_algebraic(O, D, C, R)
            OmC = O - C
            DOmC = dot(D, OmC)
            out.update(O_minus_C=ex.vector(OmC), D_dot_O_minus_C=f(DOmC),
                       discriminant=f(DOmC * DOmC - dot(OmC, OmC) + R * R))
    out["roots"] = [f(near), f(far)]
    out["t"] = f(shape.intersect(rays, options).t)
    out["outcome"] = "behind" if out.get("step") == 2 and not math.isfinite(out["t"]) else ex.classify(
        out["roots"], out["t"], tmin, tmax)
    return out
