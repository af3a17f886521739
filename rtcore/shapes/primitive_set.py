"""The base of the shapes made of many primitives (a mesh's triangles, a point cloud's spheres, curves' segments).

A :class:`PrimitiveSet` owns what every such shape does the same way: the boxes
of its primitives and their union, the acceleration structures built over those
boxes (once per name, cached: :func:`rtcore.accel.build_cached`), the valid
rays it traces, and the one counted query path through the structure
(:func:`rtcore.stats.counted_query`). A subclass gives its primitives' boxes
(:meth:`primitive_bounds`), their count (:meth:`primitive_count`) and its pair
test; :class:`~rtcore.shapes.mesh.Mesh` and
:class:`~rtcore.shapes.convex_set.ConvexSet` (points, curves) are the two.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import accel as accel_module
from .. import stats
from ..rays import DEFAULT_OPTIONS, Rays, TraceOptions
from .base import Shape


class PrimitiveSet(Shape):
    """A shape made of ``primitive_count()`` primitives with boxes, traced through a structure over them."""

    def __init__(self):
        self._structures: dict[str, object] = {}

    # -- what a subclass gives ---------------------------------------------------------

    def primitive_count(self) -> int:
        """How many primitives (``P``)."""
        raise NotImplementedError

    def primitive_bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes of the primitives: ``(lo, hi)``, each (P, 3) float64."""
        raise NotImplementedError

    # -- boxes and structures -----------------------------------------------------------

    def bounds(self) -> NDArray:
        if self.primitive_count() == 0:
            return np.array([[np.inf] * 3, [-np.inf] * 3])
        lo, hi = self.primitive_bounds()
        return np.stack((lo.min(axis=0), hi.max(axis=0)))

    def structure(self, kind: str):
        """The acceleration structure ``kind`` over the primitives' boxes (built once, cached;
        a ValueError naming the known ones for a name no structure is registered under)."""
        return accel_module.build_cached(self._structures, kind, self.primitive_bounds)

    def prepare(self, options: TraceOptions = DEFAULT_OPTIONS) -> None:
        """Build the structure ``options.accel`` now (see :meth:`Shape.prepare
        <rtcore.shapes.base.Shape.prepare>`)."""
        self.structure(options.accel)

    # -- queries -----------------------------------------------------------------------------

    def _structure_query(self, query: str, rays: Rays, options: TraceOptions, pair_test):
        """The structure's ``query`` (``"nearest"``, ``"any"``, ``"all"``) with ``pair_test``: the
        one path of every query, so that the three see the same kernel on the same pairs and ``t``
        agrees to the last bit; counted into :mod:`rtcore.stats` when a collector is active."""
        return stats.counted_query(self.structure(options.accel), query, rays, pair_test)

    def _valid_rays(self, rays: Rays) -> tuple[NDArray, Rays | None]:
        """``(valid, sub)``: the valid rays' mask (N,) and the batch to trace (None: nothing to do)."""
        valid = rays.valid
        if self.primitive_count() == 0 or not valid.any():
            return valid, None
        return valid, (rays if valid.all() else rays.subset(valid))
