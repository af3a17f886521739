"""The one protocol every shape answers (bounds, nearest, any and all hits)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions


class Shape:
    """Base class of everything that can be intersected.

    Subclasses implement :meth:`bounds` and :meth:`all_hits`, and usually a
    faster :meth:`intersect`; :meth:`occluded` defaults to ``intersect``.
    All methods are vectorised over a :class:`~rtcore.rays.Rays` batch. Rays
    that are not ``valid`` (zero, NaN or infinite components) always miss.
    """

    #: Name of the shape in scene files.
    kind: str = "shape"

    def bounds(self) -> NDArray:
        """(2, 3) float64: the lower and upper corners of an axis-aligned box
        holding the shape (``±inf`` for unbounded shapes)."""
        raise NotImplementedError

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        """Nearest hit with ``tmin < t < tmax`` for each ray.

        Returns
        -------
        Hits
            ``N`` records; ``t = inf`` where the ray misses.
        """
        return self.all_hits(rays, options).first()

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> NDArray:
        """(N,) bool: whether anything lies on the ray within ``(tmin, tmax)``."""
        return self.intersect(rays, options).hit

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        """Every crossing with ``tmin < t < tmax``, in order, plus whether the
        ray starts inside (§14)."""
        raise NotImplementedError

    def contains(self, points: NDArray) -> NDArray:
        """(N,) bool: whether the points ``(N, 3)`` lie inside the solid."""
        raise NotImplementedError

    def children(self) -> tuple["Shape", ...]:
        """Shapes this one is made of (instances and CSG nodes), for traversal
        (:func:`rtcore.scene.walk`)."""
        return ()

    def prepare(self, options: TraceOptions = DEFAULT_OPTIONS) -> None:
        """Build now whatever answering queries with ``options`` needs (a mesh's
        acceleration structure and triangle records), instead of on first use.

        :meth:`rtcore.scene.Scene.prepare` calls it once per shape before a render
        starts its worker processes, which then inherit what was built. Only this
        shape: :func:`rtcore.scene.walk` reaches the children. Nothing by default.
        """


def in_range(t: NDArray, rays: Rays) -> NDArray:
    """(N, ...) bool: ``tmin < t < tmax`` (and finite) per ray."""
    shape = (-1,) + (1,) * (np.ndim(t) - 1)
    return (t > rays.tmin.reshape(shape)) & (t < rays.tmax.reshape(shape))
