"""The plane (lecture §6) and a bounded rectangle on one.

Plane
    ``N·P + D = 0``; ``t = -(N·O + D) / (N·D_ray)``, no hit when
    ``|N·D_ray| < Threshold`` (the ray is parallel). ``N`` and ``D`` are divided
    by ``|N|`` first, so that the threshold compares the cosine between the ray
    and the plane whatever the length of the given normal (the equation, hence
    ``t``, is unchanged). The solid is the half-space ``N·P + D < 0``: the
    normal points out of it.
Rectangle
    The parallelogram ``corner + a·edge_u + b·edge_v``, ``a, b`` in ``[0, 1]``,
    with normal ``normalize(edge_u × edge_v)``. The point in the plane is
    located with §11's precomputed vectors: ``a = P·U1 - u0``, ``b = P·V1 - v0``.
    A rectangle is a surface, not a solid: it has zero thickness.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions, cross, dot
from .base import Shape, in_range
from ..validate import number, vector


def plane_t(O: NDArray, D_ray: NDArray, N: NDArray, D: float, threshold: float):
    """Lecture §6 for ``N`` rays: ``t = -(N·O + D) / (N·D_ray)``.

    Parameters
    ----------
    O, D_ray : (N, 3) float64
        Ray origins and directions.
    N : (3,) float64
        Unit plane normal.
    D : float
        Plane constant (``N·P + D = 0``).
    threshold : float
        ``|N·D_ray| < threshold`` counts as parallel.

    Returns
    -------
    t : (N,) float64
        ``inf`` where the ray is parallel (or not finite).
    NO_D, ND : (N,) float64
        ``N·O + D`` (signed distance of the origin) and ``N·D_ray``.
    """
    NO_D = dot(O, N) + D
    ND = dot(D_ray, N)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = -NO_D / ND
    parallel = ~(np.abs(ND) >= threshold)
    return np.where(parallel | ~np.isfinite(t), np.inf, t), NO_D, ND


def tangent_frame(N: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors ``T1, T2`` (3,) with ``T1 × T2 = N`` (unit ``N``)."""
    helper = np.eye(3)[np.argmin(np.abs(N))]
    T1 = cross(N, helper)
    T1 = T1 / np.sqrt(dot(T1, T1))
    return T1, cross(N, T1)


class Plane(Shape):
    """Infinite plane ``N·P + D = 0`` bounding the half-space ``N·P + D < 0``.

    Parameters
    ----------
    normal : (3,) array_like
        ``N = (A, B, C)``, any non-zero length.
    d : float
        ``D``.

    Notes
    -----
    ``uv`` of a hit is its position ``(P·T1, P·T2)`` along a fixed orthonormal
    frame of the plane. ``bounds`` encloses the *solid* half-space (so that a
    CSG intersection may intersect boxes): infinite, except along the normal's
    axis when ``N`` is axis-aligned (e.g. ``N = (0, 0, 1)``, ``D = -2`` gives
    ``z < 2``: upper z bound 2).
    """

    kind = "plane"
    FIELDS = (("normal", "d"), ())

    def __init__(self, normal, d):
        self.normal = vector(normal, "Plane normal")
        self.d = d = number(d, "Plane d")
        length = np.sqrt(dot(self.normal, self.normal))
        if not length > 0:
            raise ValueError("Plane normal: must not be the zero vector")
        self.N = self.normal / length
        self.D = d / length
        self.T1, self.T2 = tangent_frame(self.N)

    def to_entry(self, out) -> dict:
        return {"normal": out.vector(self.normal), "d": float(self.d)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Plane":
        return cls(f["normal"].vector(3), f["d"].number())

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        tmin, tmax = ex.ray_range(rays)
        # §6: t = -(N·O + D) / (N·D_ray)
        with np.errstate(invalid="ignore", over="ignore"):
            t_plane, NO_D, ND = plane_t(rays.origins, rays.directions, self.N, self.D, options.threshold)
        out = {"kind": "plane", "N": ex.vector(self.N), "D": float(self.D), "N_dot_O_plus_D": ex.number(NO_D),
               "N_dot_D": ex.number(ND), "t_plane": ex.number(t_plane)}
        out["t"] = ex.number(self.intersect(rays, options).t)
        parallel = not abs(out["N_dot_D"]) >= options.threshold
        out["outcome"] = "parallel" if parallel else ex.classify([out["t_plane"]], out["t"], tmin, tmax)
        return out

    def bounds(self) -> NDArray:
        box = np.array([[-np.inf] * 3, [np.inf] * 3])
        axis = np.flatnonzero(self.N)
        if len(axis) == 1:
            k = axis[0]
            limit = -self.D / self.N[k]
            box[0 if self.N[k] < 0 else 1, k] = limit
        return box

    def contains(self, points: NDArray) -> NDArray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        with np.errstate(invalid="ignore", over="ignore"):
            return dot(p, self.N) + self.D < 0

    def _crossing(self, rays: Rays, options: TraceOptions):
        with np.errstate(invalid="ignore", over="ignore"):
            t, NO_D, ND = plane_t(rays.origins, rays.directions, self.N, self.D, options.threshold)
        hit = rays.valid & in_range(t, rays)
        return np.where(hit, t, np.inf), hit, NO_D, ND

    def _uv(self, rays: Rays, t: NDArray, hit: NDArray) -> NDArray:
        with np.errstate(invalid="ignore", over="ignore"):
            P = rays.point(np.where(hit, t, 0.0))
            uv = np.stack((dot(P, self.T1), dot(P, self.T2)), axis=-1)
        return np.where(hit[:, None], uv, 0.0)

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        t, hit, _, _ = self._crossing(rays, options)
        return Hits(
            t=t,
            prim=np.where(hit, 0, -1).astype(np.int64),
            uv=self._uv(rays, t, hit),
            normal=np.where(hit[:, None], self.N, 0.0),
        )

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        t, hit, NO_D, ND = self._crossing(rays, options)
        with np.errstate(invalid="ignore", over="ignore"):
            t_cross = -NO_D / np.where(ND == 0, 1.0, ND)
            start_side = dot(rays.point(np.where(np.isfinite(rays.tmin), rays.tmin, 0.0)), self.N) + self.D

        # Inside just after tmin: leaving (N·D > 0) before the crossing, entering after it;
        # parallel rays stay on the side of their start
        parallel = ~(np.abs(ND) >= options.threshold)
        inside0 = np.where(
            parallel,
            start_side < 0,
            np.where(ND > 0, rays.tmin < t_cross, t_cross <= rays.tmin),
        )
        inside0 &= rays.valid
        return Events(
            t=t[:, None],
            entering=(ND < 0)[:, None] & hit[:, None],
            normal=np.where(hit[:, None], self.N, 0.0)[:, None, :],
            prim=np.where(hit, 0, -1).astype(np.int64)[:, None],
            uv=self._uv(rays, t, hit)[:, None, :],
            inside0=inside0,
        )


class Rectangle(Shape):
    """The parallelogram ``corner + a·edge_u + b·edge_v``, ``a, b`` in ``[0, 1]``.

    Parameters
    ----------
    corner, edge_u, edge_v : (3,) array_like
        One corner and the two edges leaving it (not parallel).

    Notes
    -----
    The normal is ``normalize(edge_u × edge_v)`` whichever side the ray comes
    from; ``uv = (a, b)``. A rectangle has no inside: ``contains`` is all False,
    and ``all_hits`` reports each crossing as an entry immediately followed by
    an exit at the same ``t`` (a zero-thickness solid, both events with the
    normal above), with ``inside0`` False. CSG therefore treats it as having
    no volume (a union with it adds nothing), while its nearest hit is the
    first of the two events.
    """

    kind = "rectangle"
    FIELDS = (("corner", "edge_u", "edge_v"), ())

    def __init__(self, corner, edge_u, edge_v):
        self.corner = vector(corner, "Rectangle corner")
        self.edge_u = vector(edge_u, "Rectangle edge_u")
        self.edge_v = vector(edge_v, "Rectangle edge_v")
        n = cross(self.edge_u, self.edge_v)
        length = np.sqrt(dot(n, n))
        s1, s2 = self.edge_u, self.edge_v
        s1s1, s2s2, s1s2 = dot(s1, s1), dot(s2, s2), dot(s1, s2)
        den = s1s1 * s2s2 - s1s2 * s1s2
        if not (length > 0 and den > 0):
            raise ValueError("Rectangle edge_u, edge_v: must be non-zero and not parallel")

        # Plane of the rectangle: N·P + D = 0
        self.N = n / length
        self.D = -dot(self.N, self.corner)

        # §11's vectors: r = P - corner = a·s1 + b·s2 gives a = P·U1 - u0, b = P·V1 - v0
        self.U1 = (s1 * s2s2 - s2 * s1s2) / den
        self.u0 = dot(self.corner, self.U1)
        self.V1 = (s2 * s1s1 - s1 * s1s2) / den
        self.v0 = dot(self.corner, self.V1)

    def to_entry(self, out) -> dict:
        return {"corner": out.vector(self.corner), "edge_u": out.vector(self.edge_u), "edge_v": out.vector(self.edge_v)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Rectangle":
        return cls(*(f[n].vector(3) for n in ("corner", "edge_u", "edge_v")))

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        tmin, tmax = ex.ray_range(rays)
        with np.errstate(invalid="ignore", over="ignore"):
            t_plane, _, ND = plane_t(rays.origins, rays.directions, self.N, self.D, options.threshold)
            P = rays.point(np.where(np.isfinite(t_plane), t_plane, 0.0))
            a = dot(P, self.U1) - self.u0
            b = dot(P, self.V1) - self.v0
        out = {"kind": "rectangle", "N": ex.vector(self.N), "N_dot_D": ex.number(ND), "t_plane": ex.number(t_plane),
               "a": ex.number(a), "b": ex.number(b)}
        out["t"] = ex.number(self.intersect(rays, options).t)
        if not abs(out["N_dot_D"]) >= options.threshold:
            out["outcome"] = "parallel"
        elif math.isfinite(out["t"]) or not (0 <= out["a"] <= 1 and 0 <= out["b"] <= 1):
            out["outcome"] = "hit" if math.isfinite(out["t"]) else "outside_rectangle"
            out["decided_by"] = ex.first_failed([("a = P·U1 - u0 < 0", out["a"] < 0), ("a > 1", out["a"] > 1),
                                                 ("b = P·V1 - v0 < 0", out["b"] < 0), ("b > 1", out["b"] > 1)])
        else:
            out["outcome"] = ex.classify([out["t_plane"]], out["t"], tmin, tmax)
        return out

    def corners(self) -> NDArray:
        """(4, 3) the corners at ``(a, b) = (0,0), (1,0), (1,1), (0,1)``."""
        c, u, v = self.corner, self.edge_u, self.edge_v
        return np.stack((c, c + u, c + u + v, c + v))

    def bounds(self) -> NDArray:
        corners = self.corners()
        return np.stack((corners.min(axis=0), corners.max(axis=0)))

    def contains(self, points: NDArray) -> NDArray:
        return np.zeros(len(np.asarray(points).reshape(-1, 3)), dtype=bool)

    def _hit(self, rays: Rays, options: TraceOptions):
        with np.errstate(invalid="ignore", over="ignore"):
            # 1. The hit with the plane
            t, _, _ = plane_t(rays.origins, rays.directions, self.N, self.D, options.threshold)
            P = rays.point(np.where(np.isfinite(t), t, 0.0))
            # 2. Inside the rectangle: 0 <= a <= 1 and 0 <= b <= 1
            a = dot(P, self.U1) - self.u0
            b = dot(P, self.V1) - self.v0
        inside = (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)
        hit = rays.valid & inside & in_range(t, rays)
        uv = np.where(hit[:, None], np.stack((a, b), axis=-1), 0.0)
        return np.where(hit, t, np.inf), hit, uv

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        t, hit, uv = self._hit(rays, options)
        return Hits(
            t=t,
            prim=np.where(hit, 0, -1).astype(np.int64),
            uv=uv,
            normal=np.where(hit[:, None], self.N, 0.0),
        )

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        t, hit, uv = self._hit(rays, options)
        n = len(rays)
        normal = np.where(hit[:, None], self.N, 0.0)
        return Events(
            t=np.stack((t, t), axis=1),
            entering=np.stack((hit, np.zeros(n, dtype=bool)), axis=1),
            normal=np.stack((normal, normal), axis=1),
            prim=np.repeat(np.where(hit, 0, -1).astype(np.int64)[:, None], 2, axis=1),
            uv=np.stack((uv, uv), axis=1),
            inside0=np.zeros(n, dtype=bool),
        )
