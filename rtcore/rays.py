"""Ray batches, hit records and the options every query takes (lecture §2).

A ray is ``P(t) = O + D t``. rtcore never handles one ray at a time: a
:class:`Rays` holds ``N`` of them as arrays, and every query answers for all of
them at once.

Three queries, answered by every shape, instance, CSG node and accelerator:

* nearest hit  -> :class:`Hits` (``t = inf`` where nothing is hit),
* any hit      -> ``(N,)`` bool (shadow rays),
* all hits     -> :class:`Events` (every entry and exit in order, for CSG, §14).

Dot products are spelled out component by component (:func:`dot`), never with
``einsum`` or ``@``: every structure must return ``t`` equal to the last bit for
the same primitive test, and element-wise arithmetic is the same whatever the
batch it runs in.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from . import tolerances

# The choices of TraceOptions, defined here only: the CLIs, the scene file and
# the add-on's settings import them. The structure names are the registry's
# (rtcore.accel.available()), which builds on this module.

#: Sphere tests: the lecture's §7 (roots of the quadratic) and §8 (closest approach).
SPHERE_METHODS = ("algebraic", "geometric")
#: Triangle tests: §11's precomputed ``U1, u0, V1, v0`` test, and Woop, Benthin and Wald (2013).
TRIANGLE_TESTS = ("lecture", "watertight")
#: Offset rules of secondary rays (:mod:`rtcore.spawn`).
SPAWN_RULES = ("lecture", "scaled")
#: Render modes (§1): ray casting, Whitted ray tracing (backward), light tracing from the lights (forward).
MODES = ("cast", "trace", "forward", "path")
#: How camera rays find their first hits (:mod:`rtcore.itembuffer`): by an estimate of the work,
#: through the item buffer, or by the traversal of the structure ``accel`` names.
CAMERA_RAYS = ("auto", "item-buffer", "traverse")
#: How shadow rays to point and spot lights find blockers (:mod:`rtcore.lightbuffer`): by an
#: estimate of the work, through the light buffer, or by the traversal of ``accel``.
SHADOW_RAYS = ("auto", "light-buffer", "traverse")


def dot(a: NDArray, b: NDArray) -> NDArray:
    """Row-wise dot product of ``(..., 3)`` arrays, spelled out for bit-exactness."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a: NDArray, b: NDArray) -> NDArray:
    """Row-wise cross product of ``(..., 3)`` arrays."""
    return np.stack(
        (
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ),
        axis=-1,
    )


def normalize(v: NDArray) -> NDArray:
    """Unit vectors along the rows of ``v`` ``(..., 3)``; zero rows stay zero."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        length = np.sqrt(dot(v, v))
        out = v / length[..., None]
    return np.where((length > 0)[..., None] & np.isfinite(out), out, 0.0)


@dataclass(frozen=True)
class TraceOptions:
    """Which of the lecture's algorithms a query uses.

    Attributes
    ----------
    sphere : {"algebraic", "geometric"}
        §7 or §8.
    triangle : {"lecture", "watertight"}
        §11's precomputed ``U1, u0, V1, v0`` test, or Woop, Benthin and Wald (2013).
    accel : str
        Acceleration structure (§15): a name of :func:`rtcore.accel.available`
        (``"none"``, ``"bounds"``, ``"grid"``, ``"octree"``, ``"bvh"`` and any
        registered). Checked where a structure is built (:meth:`Scene.prepare
        <rtcore.scene.Scene.prepare>`, :func:`rtcore.options.trace_options`): the
        registry builds on this module, so this one cannot ask it.
    threshold : float
        The lecture's ``Threshold`` (§5).
    spawn : {"lecture", "scaled"}
        Offset rule for secondary rays (see :mod:`rtcore.tolerances`).
    shadow_rays : {"auto", "light-buffer", "traverse"}
        Shadow rays to point and spot lights through :mod:`rtcore.lightbuffer` or the
        traversal (the same answers either way).
    """

    sphere: str = "algebraic"
    triangle: str = "lecture"
    accel: str = "bvh"
    threshold: float = field(default_factory=lambda: tolerances.Threshold)
    spawn: str = field(default_factory=lambda: tolerances.SPAWN_RULE)
    shadow_rays: str = "auto"

    def __post_init__(self):
        for name, allowed in (
            ("sphere", SPHERE_METHODS),
            ("triangle", TRIANGLE_TESTS),
            ("spawn", SPAWN_RULES),
            ("shadow_rays", SHADOW_RAYS),
        ):
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"{name}={value!r}: expected one of {', '.join(allowed)}")
        if not (np.isfinite(self.threshold) and self.threshold > 0):
            raise ValueError(f"threshold={self.threshold!r}: expected a positive number")

    def with_(self, **changes) -> "TraceOptions":
        """A copy with some fields changed."""
        return replace(self, **changes)


DEFAULT_OPTIONS = TraceOptions()


@dataclass
class Rays:
    """A batch of ``N`` rays ``P(t) = O + D t`` with ``tmin < t < tmax``.

    Attributes
    ----------
    origins : (N, 3) float64
    directions : (N, 3) float64
        Unit directions. Zero, NaN or infinite directions are kept as given and
        miss everything (``valid`` is False for them).
    tmin, tmax : (N,) float64
        The open interval in which a hit counts. ``tmin`` defaults to the
        lecture's ``Threshold`` (a root counts only when ``> Threshold``).
    ids : (N,) int64 or None
        The pixel each ray works for, carried through subsets and transforms
        (used by :mod:`rtcore.stats`).
    """

    origins: NDArray
    directions: NDArray
    tmin: NDArray = None
    tmax: NDArray = None
    ids: NDArray = None

    def __post_init__(self):
        self.origins = np.ascontiguousarray(np.asarray(self.origins, dtype=np.float64).reshape(-1, 3))
        self.directions = np.ascontiguousarray(
            np.asarray(self.directions, dtype=np.float64).reshape(-1, 3)
        )
        n = len(self.origins)
        if len(self.directions) != n:
            raise ValueError(f"{n} origins but {len(self.directions)} directions")
        self.tmin = _per_ray(self.tmin, tolerances.Threshold, n)
        self.tmax = _per_ray(self.tmax, np.inf, n)
        if self.ids is not None:
            self.ids = np.asarray(self.ids, dtype=np.int64).reshape(n)

    def __len__(self) -> int:
        return len(self.origins)

    @property
    def valid(self) -> NDArray:
        """(N,) bool: rays with a finite origin and a finite, non-zero direction."""
        finite = np.isfinite(self.origins).all(axis=1) & np.isfinite(self.directions).all(axis=1)
        return finite & (np.abs(self.directions).max(axis=1) > 0) & ~(self.tmin > self.tmax)

    def subset(self, index: NDArray) -> "Rays":
        """The rays at ``index`` (an int array or a bool mask)."""
        ids = None if self.ids is None else self.ids[index]
        return Rays(self.origins[index], self.directions[index], self.tmin[index], self.tmax[index], ids)

    def point(self, t: NDArray) -> NDArray:
        """(N, 3) points ``O + D t``."""
        return self.origins + self.directions * t[:, None]


def _per_ray(value, default: float, n: int) -> NDArray:
    if value is None:
        return np.full(n, default)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))).copy()


@dataclass
class Hits:
    """Nearest hits of ``N`` rays.

    Attributes
    ----------
    t : (N,) float64
        Ray parameter of the hit, ``inf`` for a miss.
    prim : (N,) int64
        Primitive within the shape (triangle index for meshes, 0 for single
        primitives), ``-1`` for a miss.
    uv : (N, 2) float64
        Barycentric ``(u, v)`` for triangles (``w = 1 - u - v``, §12); surface
        parameters for other shapes.
    normal : (N, 3) float64
        Unit geometric normal, pointing out of the solid (not towards the ray).
    shading_normal : (N, 3) float64
        Interpolated normal (smooth meshes), else equal to ``normal``.
    obj : (N,) int64
        Scene object index, ``-1`` for a miss (set by the scene).
    instance : (N,) int64
        The row of the :class:`~rtcore.shapes.instances.InstanceArray` hit (which of its
        instances: per-instance matrices and Object Info values are read by it), ``-1`` for a
        miss and for a hit on anything else.
    """

    t: NDArray
    prim: NDArray
    uv: NDArray
    normal: NDArray
    shading_normal: NDArray = None
    obj: NDArray = None
    instance: NDArray = None

    def __post_init__(self):
        if self.shading_normal is None:
            self.shading_normal = self.normal
        if self.obj is None:
            self.obj = np.where(np.isfinite(self.t), 0, -1).astype(np.int64)
        if self.instance is None:
            self.instance = np.full(len(self.t), -1, dtype=np.int64)

    @classmethod
    def miss(cls, n: int) -> "Hits":
        """Hits of ``n`` rays that hit nothing."""
        return cls(
            t=np.full(n, np.inf),
            prim=np.full(n, -1, dtype=np.int64),
            uv=np.zeros((n, 2)),
            normal=np.zeros((n, 3)),
            obj=np.full(n, -1, dtype=np.int64),
            instance=np.full(n, -1, dtype=np.int64),
        )

    def __len__(self) -> int:
        return len(self.t)

    @property
    def hit(self) -> NDArray:
        """(N,) bool: rays that hit something."""
        return np.isfinite(self.t)

    def assign(self, mask: NDArray, other: "Hits") -> None:
        """Copy ``other``'s records into this one where ``mask`` is True.

        ``other`` has either the same length as ``self`` or one record per True
        entry of ``mask``.
        """
        if self.shading_normal is self.normal:
            self.shading_normal = self.normal.copy()
        compact = len(other) != len(self)
        for name in ("t", "prim", "uv", "normal", "shading_normal", "obj", "instance"):
            target = getattr(self, name)
            source = getattr(other, name)
            target[mask] = source if compact else source[mask]

    def subset(self, index: NDArray) -> "Hits":
        """The records at ``index`` (an int array or a bool mask)."""
        return Hits(
            self.t[index],
            self.prim[index],
            self.uv[index],
            self.normal[index],
            self.shading_normal[index],
            self.obj[index],
            self.instance[index],
        )


@dataclass
class Events:
    """All the surface crossings of ``N`` rays, in order (lecture §14).

    Each ray has up to ``K`` events, sorted by ``t`` and padded with ``t = inf``.

    Attributes
    ----------
    t : (N, K) float64
    entering : (N, K) bool
        True where the ray enters the solid there, False where it leaves.
    normal : (N, K, 3) float64
        Outward unit normal at each event.
    prim : (N, K) int64
    uv : (N, K, 2) float64
    inside0 : (N,) bool
        Whether the ray's start (``tmin``) lies inside the solid.
    obj : (N, K) int64
        Scene object of each event (set by the scene; ``-1`` for padding).
    """

    t: NDArray
    entering: NDArray
    normal: NDArray
    prim: NDArray
    uv: NDArray
    inside0: NDArray
    obj: NDArray = field(default=None)

    def __post_init__(self):
        if self.obj is None:
            self.obj = np.where(np.isfinite(self.t), 0, -1).astype(np.int64)

    @classmethod
    def from_crossings(cls, n, ray, t, entering, normal, prim, uv, inside0) -> "Events":
        """Events of ``n`` rays from a flat list of crossings sorted by ray then ``t``.

        Parameters
        ----------
        n : int
        ray, t, entering, prim : (E,) arrays
            Which ray crosses, where, whether it enters, and the primitive.
        normal : (E, 3) array
        uv : (E, 2) array
        inside0 : (n,) bool array
            Whether each ray starts inside.

        One column per crossing of a ray, padded with ``t = inf``.
        """
        counts = np.bincount(ray, minlength=n)
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        column = np.arange(len(ray)) - starts[ray]
        k = int(counts.max()) if len(ray) else 0
        T = np.full((n, k), np.inf)
        E = np.zeros((n, k), dtype=bool)
        Nrm = np.zeros((n, k, 3))
        Prm = np.full((n, k), -1, dtype=np.int64)
        UV = np.zeros((n, k, 2))
        T[ray, column] = t
        E[ray, column] = entering
        Nrm[ray, column] = normal
        Prm[ray, column] = prim
        UV[ray, column] = uv
        return cls(t=T, entering=E, normal=Nrm, prim=Prm, uv=UV, inside0=inside0)

    @classmethod
    def none(cls, n: int, inside0: NDArray | None = None) -> "Events":
        """Events of ``n`` rays that cross nothing (``K = 0``)."""
        return cls(
            t=np.zeros((n, 0)),
            entering=np.zeros((n, 0), dtype=bool),
            normal=np.zeros((n, 0, 3)),
            prim=np.zeros((n, 0), dtype=np.int64),
            uv=np.zeros((n, 0, 2)),
            inside0=np.zeros(n, dtype=bool) if inside0 is None else inside0,
        )

    @property
    def count(self) -> NDArray:
        """(N,) int: number of real events per ray."""
        return np.isfinite(self.t).sum(axis=1)

    def first(self) -> Hits:
        """The first event of each ray, as a nearest-hit record."""
        n, k = self.t.shape
        if k == 0:
            return Hits.miss(n)
        rows = np.arange(n)
        return Hits(
            t=self.t[:, 0].copy(),
            prim=np.where(np.isfinite(self.t[:, 0]), self.prim[:, 0], -1),
            uv=self.uv[:, 0].copy(),
            normal=self.normal[rows, 0].copy(),
            obj=np.where(np.isfinite(self.t[:, 0]), self.obj[:, 0], -1),
        )

    def subset(self, index: NDArray) -> "Events":
        """The rays at ``index``."""
        return Events(
            self.t[index],
            self.entering[index],
            self.normal[index],
            self.prim[index],
            self.uv[index],
            self.inside0[index],
            self.obj[index],
        )

    @classmethod
    def from_candidates(
        cls,
        t: NDArray,
        entering: NDArray,
        normal: NDArray,
        prim: NDArray,
        uv: NDArray,
        inside0: NDArray,
        obj: NDArray | None = None,
    ) -> "Events":
        """Sort unordered candidate events (``t = inf`` where absent) per ray.

        Parameters are shaped as the attributes; columns with no event in any
        ray are dropped.
        """
        order = np.argsort(t, axis=1, kind="stable")
        t = np.take_along_axis(t, order, axis=1)
        keep = np.isfinite(t).any(axis=0)
        width = int(keep.sum()) if keep.any() else 0
        order = order[:, :width]
        t = t[:, :width]
        if obj is None:
            obj = np.zeros(t.shape, dtype=np.int64)
        else:
            obj = np.take_along_axis(obj, order, axis=1)
        return cls(
            t=t,
            entering=np.take_along_axis(entering, order, axis=1),
            normal=np.take_along_axis(normal, order[..., None], axis=1),
            prim=np.take_along_axis(prim, order, axis=1),
            uv=np.take_along_axis(uv, order[..., None], axis=1),
            inside0=inside0,
            obj=np.where(np.isfinite(t), obj, -1),
        )
