"""Quadrics, the second-order surfaces (lecture §9), optionally clipped by a box.

``F(x, y, z) = (x y z 1)·Q·(x y z 1)ᵀ`` with the symmetric
``Q = [[A B C D] [B E F G] [C F H I] [D G I J]]``, i.e.
``F = A·x² + 2B·xy + 2C·xz + 2D·x + E·y² + 2F·yz + 2G·y + H·z² + 2I·z + J``.
The solid is ``F < 0``; the normal is the gradient of ``F``, normalised (it
points out of the solid; zero at a singular point such as a cone's apex).

Along a ray ``F(O + D·t) = a·t² + b·t + c`` with the lecture's ``a``, ``b``,
``c``. The roots are taken in the cancellation-free form
``q = -(b + sign(b)·sqrt(b² - 4ac)) / 2``, ``t = q / a`` and ``c / q`` (the
textbook ``(-b ± sqrt(b² - 4ac)) / 2a`` loses the small root to cancellation).
``|a| < Threshold`` is the lecture's degenerate, linear case ``b·t + c = 0``.
To make that test mean the same at any scale, the coefficients are divided by
the largest ``|A|, |B|, |C|, |E|, |F|, |H|`` first (by the largest linear one
if there is no quadratic term); the attributes keep the values given.
Consequence: a direction whose ``a`` is below ``Threshold`` after this scaling
(within about 1e-3 rad of an asymptotic direction, or along the long axis of an
ellipsoid more than about 1000 times longer than wide) takes the linear case,
which drops the far root.

Along each ray the solid is up to two spans of ``t`` (``a > 0``: between the
roots; ``a < 0``: outside them, or the whole line when there is no root; linear:
a half-line). Every query is read from these spans: the nearest hit is their
first end past ``tmin``, ``all_hits`` lists their ends, ``inside0`` says whether
``tmin`` lies in one.

Clipping
    ``clip`` is a box ``[[x1, y1, z1], [x2, y2, z2]]``. The clipped quadric is the
    *capped solid* quadric ∩ box (what a CSG user expects): the spans are cut to
    the box's ``[tnear, tfar]`` (§10), and where a span now ends on the box the
    hit lies on a flat cap, with the box face's normal. ``contains`` is
    ``F < 0`` inside the open box.

``uv``
    On the quadric, ``(phi / 2π, theta / π)`` of the unit normal (as
    :class:`~rtcore.shapes.sphere.Sphere`, so a sphere and its quadric agree);
    on a cap, the position on the box face (as :class:`~rtcore.shapes.box.Box`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions, dot, normalize
from .base import Shape, in_range
from ..validate import finite_array, number
from .box import face_normal, face_uv, slab
from .sphere import spherical_uv
from . import quadric_forms

COEFFICIENTS = ("A", "B", "C", "D", "E", "F", "G", "H", "I", "J")
QUADRATIC = ("A", "B", "C", "E", "F", "H")
LINEAR = ("D", "G", "I")

#: ``src`` of a span end on the quadric itself (0, 1, 2: a cap across that axis).
ON_QUADRIC = -1

#: ``bounds`` treats the quadratic part as positive definite (an ellipsoid, finite
#: bounds) only when its smallest eigenvalue exceeds this fraction of the largest;
#: below it (a cylinder's or paraboloid's zero eigenvalue after rounding) the
#: bounds are infinite, cut to the clip box.
ELLIPSOID_EIGEN = 1e-12


class Quadric(Shape):
    """The quadric ``F = 0`` of §9 bounding the solid ``F < 0``.

    Parameters
    ----------
    A, B, C, D, E, F, G, H, I, J : float
        The ten coefficients of ``Q`` (positional or by name).
    clip : (2, 3) array_like, optional
        Box ``[lower corner, upper corner]``: the solid becomes quadric ∩ box.
    """

    kind = "quadric"
    FIELDS = (COEFFICIENTS, ("clip",))

    def __init__(self, A, B, C, D, E, F, G, H, I, J, clip=None):
        given = dict(zip(COEFFICIENTS, (A, B, C, D, E, F, G, H, I, J)))
        for name, value in given.items():
            setattr(self, name, number(value, f"Quadric {name}"))

        # Scale so that the largest quadratic (else linear) coefficient is 1
        scale = max(abs(getattr(self, k)) for k in QUADRATIC)
        if scale == 0:
            scale = max(abs(getattr(self, k)) for k in LINEAR)
        if scale == 0:
            raise ValueError("Quadric A..I: all zero, the equation has no surface")
        self.coef = {k: getattr(self, k) / scale for k in COEFFICIENTS}

        self.clip = None
        if clip is not None:
            box = finite_array(clip, "Quadric clip", (2, 3), "a (2, 3) box")
            self.clip = box
            self.clip_lo = box.min(axis=0)
            self.clip_hi = box.max(axis=0)

    def to_entry(self, out) -> dict:
        entry = {c: float(getattr(self, c)) for c in COEFFICIENTS}
        entry["clip"] = None if self.clip is None else out.vector(self.clip)
        return entry

    @classmethod
    def from_entry(cls, f: dict, read) -> "Quadric":
        clip = None if "clip" not in f or f["clip"].optional() else f["clip"].matrix(2, 3)
        return cls(*(f[c].number() for c in COEFFICIENTS), clip=clip)

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        return explain_quadric(self, rays, options, ex)

    # -- the matrix ----------------------------------------------------------------------------

    @property
    def matrix(self) -> NDArray:
        """(4, 4) the symmetric ``Q`` of the given coefficients."""
        A, B, C, D, E, F, G, H, I, J = (getattr(self, k) for k in COEFFICIENTS)
        return np.array([[A, B, C, D], [B, E, F, G], [C, F, H, I], [D, G, I, J]], dtype=np.float64)

    # -- constructors (the lecture's named quadrics, :mod:`rtcore.shapes.quadric_forms`) -----------

    from_matrix = classmethod(quadric_forms.from_matrix)
    ellipsoid = classmethod(quadric_forms.ellipsoid)
    cylinder = classmethod(quadric_forms.cylinder)
    cone = classmethod(quadric_forms.cone)
    paraboloid = classmethod(quadric_forms.paraboloid)
    hyperboloid = classmethod(quadric_forms.hyperboloid)

    # -- the equation ---------------------------------------------------------------------

    def value(self, points: NDArray) -> NDArray:
        """(N,) ``F`` (scaled) at ``points`` (N, 3): negative inside."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        A, B, C, D, E, F, G, H, I, J = (self.coef[k] for k in COEFFICIENTS)
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        with np.errstate(invalid="ignore", over="ignore"):
            return (
                A * x * x + 2 * B * x * y + 2 * C * x * z + 2 * D * x
                + E * y * y + 2 * F * y * z + 2 * G * y
                + H * z * z + 2 * I * z + J
            )

    def gradient(self, points: NDArray) -> NDArray:
        """(..., 3) ``∇F / 2`` at ``points`` (..., 3)."""
        A, B, C, D, E, F, G, H, I, J = (self.coef[k] for k in COEFFICIENTS)
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        with np.errstate(invalid="ignore", over="ignore"):
            return np.stack(
                (
                    A * x + B * y + C * z + D,
                    B * x + E * y + F * z + G,
                    C * x + F * y + H * z + I,
                ),
                axis=-1,
            )

    def ray_coefficients(self, rays: Rays):
        """The lecture's ``a, b, c`` (N,) of ``F(O + D·t) = a·t² + b·t + c``."""
        A, B, C, D, E, F, G, H, I, J = (self.coef[k] for k in COEFFICIENTS)
        Ox, Oy, Oz = rays.origins[:, 0], rays.origins[:, 1], rays.origins[:, 2]
        Dx, Dy, Dz = rays.directions[:, 0], rays.directions[:, 1], rays.directions[:, 2]
        with np.errstate(invalid="ignore", over="ignore"):
            a = A * Dx * Dx + 2 * B * Dx * Dy + 2 * C * Dx * Dz + E * Dy * Dy + 2 * F * Dy * Dz + H * Dz * Dz
            b = 2 * (
                A * Ox * Dx + B * (Ox * Dy + Dx * Oy) + C * (Ox * Dz + Dx * Oz) + D * Dx
                + E * Oy * Dy + F * (Oy * Dz + Dy * Oz) + G * Dy + H * Oz * Dz + I * Dz
            )
        c = self.value(rays.origins)
        return a, b, c

    def refine(self, rays: Rays, t: NDArray) -> NDArray:
        """Roots ``t`` (N,) improved by one Newton step on ``F(O + D·t)`` itself.

        The expanded ``a·t² + b·t + c`` loses digits to cancellation when the
        origin is far from the surface (or near-grazing); evaluating ``F`` at
        the point and stepping by ``F / (∇F·D)`` recovers them. Steps larger
        than a thousandth of ``max(1, |t|)`` (near a tangent, where Newton is
        unreliable) are not taken.
        """
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            P = rays.origins + rays.directions * t[:, None]
            slope = dot(self.gradient(P), rays.directions)
            step = self.value(P) / slope
            good = np.isfinite(step) & (np.abs(step) <= 1e-3 * np.maximum(1.0, np.abs(t)))
            return np.where(good, t - step, t)

    # -- spans of the solid along the rays ----------------------------------------------------

    def spans(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS):
        """The solid along each ray as up to two spans ``lo < t < hi``.

        Returns
        -------
        lo, hi : (N, 2) float64
            Span ends, ``±inf`` for unbounded ends; an absent span is
            ``(inf, -inf)``. Spans are in order.
        lo_src, hi_src : (N, 2) int64
            ``ON_QUADRIC`` (-1) for an end on the quadric, else the axis of the
            clip box face it lies on.
        """
        n = len(rays)
        lo, hi = equation_spans(self, rays, options.threshold)
        lo_src = np.full((n, 2), ON_QUADRIC, dtype=np.int64)
        hi_src = np.full((n, 2), ON_QUADRIC, dtype=np.int64)

        # Clip: cut every span to the box's [tnear, tfar]; a cut end lies on a cap
        if self.clip is not None:
            with np.errstate(invalid="ignore", over="ignore"):
                tnear, tfar, near_axis, far_axis, box_miss = slab(
                    rays.origins, rays.directions, self.clip_lo, self.clip_hi
                )
            cut_lo = tnear[:, None] > lo
            cut_hi = tfar[:, None] < hi
            lo = np.where(cut_lo, tnear[:, None], lo)
            hi = np.where(cut_hi, tfar[:, None], hi)
            lo_src = np.where(cut_lo, near_axis[:, None], lo_src)
            hi_src = np.where(cut_hi, far_axis[:, None], hi_src)
            empty = box_miss[:, None] | ~(lo <= hi)
            lo = np.where(empty, np.inf, lo)
            hi = np.where(empty, -np.inf, hi)

        # Invalid rays (and NaN coefficients) have no span
        absent = ~rays.valid[:, None] | np.isnan(lo) | np.isnan(hi)
        lo = np.where(absent, np.inf, lo)
        hi = np.where(absent, -np.inf, hi)
        return lo, hi, lo_src, hi_src

    def _candidates(self, rays: Rays, options: TraceOptions):
        """Span ends as candidate events (N, 4): ``lo0, hi0, lo1, hi1``."""
        lo, hi, lo_src, hi_src = self.spans(rays, options)
        t = np.stack((lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]), axis=1)
        src = np.stack((lo_src[:, 0], hi_src[:, 0], lo_src[:, 1], hi_src[:, 1]), axis=1)
        entering = np.broadcast_to(np.array([True, False, True, False]), t.shape)
        t = np.where(in_range(t, rays), t, np.inf)
        inside0 = ((lo <= rays.tmin[:, None]) & (rays.tmin[:, None] < hi)).any(axis=1)
        return t, src, entering, inside0

    def _surface(self, O: NDArray, D: NDArray, t: NDArray, src: NDArray, entering: NDArray):
        """Normals (M, 3) and uv (M, 2) at ``t`` (M,) along rays ``O, D`` (M, 3)."""
        hit = np.isfinite(t)
        with np.errstate(invalid="ignore", over="ignore"):
            P = O + D * np.where(hit, t, 0.0)[:, None]
        on_quadric = hit & (src == ON_QUADRIC)
        normal = np.where(on_quadric[:, None], normalize(self.gradient(P)), 0.0)
        uv = np.where(on_quadric[:, None], spherical_uv(normal), 0.0)
        if self.clip is not None:
            on_cap = hit & (src >= 0)
            axis = np.where(on_cap, src, -1)
            normal = np.where(on_cap[:, None], face_normal(D, axis, entering), normal)
            uv = np.where(on_cap[:, None], face_uv(P, axis, self.clip_lo, self.clip_hi), uv)
        return normal, uv

    # -- queries ----------------------------------------------------------------------------

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        t, src, entering, _ = self._candidates(rays, options)

        # The first span end past tmin; then its surface record only
        rows = np.arange(len(rays))
        first = np.argmin(t, axis=1)
        t = t[rows, first]
        normal, uv = self._surface(rays.origins, rays.directions, t, src[rows, first], entering[rows, first])
        return Hits(t=t, prim=np.where(np.isfinite(t), 0, -1).astype(np.int64), uv=uv, normal=normal)

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        t, src, entering, inside0 = self._candidates(rays, options)
        n, k = t.shape
        O = np.repeat(rays.origins, k, axis=0)
        D = np.repeat(rays.directions, k, axis=0)
        normal, uv = self._surface(O, D, t.reshape(-1), src.reshape(-1), entering.reshape(-1))
        return Events.from_candidates(
            t=t,
            entering=entering & np.isfinite(t),
            normal=normal.reshape(n, k, 3),
            prim=np.where(np.isfinite(t), 0, -1).astype(np.int64),
            uv=uv.reshape(n, k, 2),
            inside0=inside0,
        )

    def contains(self, points: NDArray) -> NDArray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        inside = self.value(p) < 0
        if self.clip is not None:
            with np.errstate(invalid="ignore"):
                inside &= ((p > self.clip_lo) & (p < self.clip_hi)).all(axis=1)
        return inside

    def bounds(self) -> NDArray:
        """Tight for an ellipsoid (positive-definite quadratic part), else
        infinite; cut to the clip box."""
        box = np.array([[-np.inf] * 3, [np.inf] * 3])
        c = self.coef
        M = np.array([[c["A"], c["B"], c["C"]], [c["B"], c["E"], c["F"]], [c["C"], c["F"], c["H"]]])
        beta = np.array([c["D"], c["G"], c["I"]])
        eig = np.linalg.eigvalsh(M)
        # Positive definite beyond rounding: a cylinder's zero eigenvalue comes out as ±1e-17
        if eig.min() > ELLIPSOID_EIGEN * np.abs(eig).max():
            # F = (p - m)ᵀ M (p - m) - k with the centre m = -M⁻¹β and k = mᵀMm - J
            Minv = np.linalg.inv(M)
            m = -Minv @ beta
            k = max(m @ M @ m - c["J"], 0.0)
            half = np.sqrt(k * np.maximum(np.diag(Minv), 0.0))
            pad = 1e-12 * (np.abs(m) + half)
            box = np.stack((m - half - pad, m + half + pad))
        if self.clip is not None:
            box = np.stack((np.maximum(box[0], self.clip_lo), np.minimum(box[1], self.clip_hi)))
        return box


def equation_spans(quadric: Quadric, rays: Rays, threshold: float) -> tuple[NDArray, NDArray]:
    """``(lo, hi)``, each (N, 2): the spans ``F(O + D·t) < 0`` of the equation alone (no clip box),
    an absent span ``(inf, -inf)``; ``|a| < threshold`` is the linear case."""
    a, b, c = quadric.ray_coefficients(rays)
    inf = np.full(len(rays), np.inf)

    # Quadratic case: roots by the cancellation-free form of the quadratic formula
    linear = ~(np.abs(a) >= threshold)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        discriminant = b * b - 4 * a * c
        q = -0.5 * (b + np.copysign(np.sqrt(discriminant), b))
        r1 = q / a
        r2 = np.where(q == 0, r1, c / q)
    r1, r2 = quadric.refine(rays, r1), quadric.refine(rays, r2)
    real = discriminant >= 0
    t1 = np.minimum(r1, r2)
    t2 = np.maximum(r1, r2)

    # a > 0: inside between the roots; a < 0: outside them, or everywhere without roots
    between = ~linear & (a > 0) & real
    outside = ~linear & (a < 0) & real
    everywhere = ~linear & (a < 0) & ~real
    lo0 = np.where(between, t1, np.where(outside | everywhere, -inf, inf))
    hi0 = np.where(between, t2, np.where(outside, t1, np.where(everywhere, inf, -inf)))
    lo1 = np.where(outside, t2, inf)
    hi1 = np.where(outside, inf, -inf)

    # Linear case |a| < Threshold: b·t + c < 0 before (b > 0) or after (b < 0) t = -c/b
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        t0 = quadric.refine(rays, -c / b)
    lo0 = np.where(linear, np.where(b < 0, t0, np.where((b > 0) | (c < 0), -inf, inf)), lo0)
    hi0 = np.where(linear, np.where(b > 0, t0, np.where((b < 0) | (c < 0), inf, -inf)), hi0)

    return np.stack((lo0, lo1), axis=1), np.stack((hi0, hi1), axis=1)


def explain_quadric(shape: Quadric, rays: Rays, options: TraceOptions, ex) -> dict:
    """:meth:`Quadric.explain`: §9's ``a, b, c``, the discriminant, the spans inside, the clip box's slabs."""
    tmin, tmax = ex.ray_range(rays)
    f = ex.number
    # §9: F(O + D·t) = a·t² + b·t + c
    a, b, c = shape.ray_coefficients(rays)
    with np.errstate(invalid="ignore", over="ignore"):
        discriminant = b * b - 4 * a * c
    lo, hi, _, _ = shape.spans(rays, options)
    spans = [[float(x), float(y)] for x, y in zip(lo[0], hi[0]) if x <= y]
    out = {"kind": "quadric", "a": f(a), "b": f(b), "c": f(c), "discriminant": f(discriminant),
           "linear": not abs(f(a)) >= options.threshold, "spans": spans}
    if shape.clip is not None:
        out["clip"] = ex.slab(rays, shape.clip_lo, shape.clip_hi)
    out["t"] = f(shape.intersect(rays, options).t)
    ends = [e for span in spans for e in span]
    if out.get("clip", {}).get("miss") and not math.isfinite(out["t"]):
        out["outcome"] = "missed_box"
    else:
        out["outcome"] = ex.classify(ends, out["t"], tmin, tmax)
    return out
