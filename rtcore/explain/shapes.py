"""One ray against one shape, with the lecture's numbers (§6-§14): each shape explains itself.

:func:`explain_shape` asks the shape (:meth:`rtcore.shapes.base.Shape.explain`), which runs
its own query on a one-ray :class:`~rtcore.rays.Rays` (the renderer's code path: its ``t``
decides) and adds the numbers the test is made of, computed by the same functions the shape
calls (``sphere_roots_algebraic``, ``plane_t``, ``slab``, ``Quadric.ray_coefficients``,
``lecture_plane_uv``, ...). Instances and CSG nodes explain their children on the rays they
hand them; a mesh lists the nodes its structure visited and every triangle it tested. The
shape is given an :class:`Explainer`: the number formats, the outcome rule and the way back
here for its children. This module knows no kind by name.

Every explanation is a plain dict: ``kind``, the numbers, ``t`` (``inf`` for
a miss) and ``outcome`` (a code of :data:`rtcore.explain.outcome.OUTCOMES`).
"""

from __future__ import annotations

import numpy as np

from ..rays import Rays, TraceOptions
from ..shapes.box import slab
from ..shapes.mesh_explain import MAX_TRIANGLES_LISTED
from .outcome import classify


class Explainer:
    """What a shape's :meth:`~rtcore.shapes.base.Shape.explain` is given: helpers and its children's door."""

    def __init__(self, options: TraceOptions):
        self.options = options

    classify = staticmethod(classify)

    @staticmethod
    def number(x) -> float:
        """The first element of ``x`` as a float (one ray's value)."""
        return float(np.asarray(x).reshape(-1)[0])

    @staticmethod
    def vector(x) -> list[float]:
        """The first three values of ``x`` as floats (one ray's vector)."""
        return [float(c) for c in np.asarray(x, dtype=np.float64).reshape(-1)[:3]]

    def ray_range(self, rays: Rays) -> tuple[float, float]:
        """``(tmin, tmax)`` of the one ray."""
        return self.number(rays.tmin), self.number(rays.tmax)

    @staticmethod
    def first_failed(conditions) -> str | None:
        """The name of the first ``(name, failed)`` pair that failed, or None."""
        for name, failed in conditions:
            if failed:
                return name
        return None

    @staticmethod
    def slab(rays: Rays, lo, hi) -> dict:
        return slab_numbers(rays, lo, hi)

    def shape(self, child, rays: Rays) -> dict:
        """The explanation of ``child`` on ``rays`` (an instance's object-space ray, a CSG operand's)."""
        return explain_shape(child, rays, self.options)


def explain_shape(shape, rays: Rays, options: TraceOptions) -> dict:
    """The explanation of one ray (``rays`` holds exactly one) against ``shape``."""
    return shape.explain(rays, options, Explainer(options))


def slab_numbers(rays: Rays, lo, hi) -> dict:
    """§10's ``tnear, tfar`` (and the axes that gave them) of one ray and one box."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        tnear, tfar, near_axis, far_axis, miss = slab(rays.origins, rays.directions,
                                                      np.asarray(lo, np.float64), np.asarray(hi, np.float64))
    return {"tnear": Explainer.number(tnear), "tfar": Explainer.number(tfar), "near_axis": "xyz-"[int(near_axis[0])],
            "far_axis": "xyz-"[int(far_axis[0])], "miss": bool(miss[0])}


__all__ = ["Explainer", "explain_shape", "slab_numbers", "MAX_TRIANGLES_LISTED"]
