"""The one protocol every shape answers (bounds, nearest, any and all hits), and the registry of shape kinds.

A shape class owns what it means: besides its queries, its scene-file entry
(:attr:`Shape.FIELDS`, :meth:`Shape.to_entry`, :meth:`Shape.from_entry`) and its
explanation of one ray (:meth:`Shape.explain`). A class that declares its own
``kind`` and ``FIELDS`` is registered in :data:`KINDS` when it is defined;
:mod:`rtcore.scenefile` and :mod:`rtcore.explain` loop over that registry and
know no kind by name, so a new shape touches only its own module.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions


#: Every shape class with a scene-file form, by its ``kind``, in the order they were defined
#: (filled by :meth:`Shape.__init_subclass__`).
KINDS: dict[str, type["Shape"]] = {}


class Shape:
    """Base class of everything that can be intersected.

    Subclasses implement :meth:`bounds` and :meth:`all_hits`, and usually a
    faster :meth:`intersect`; :meth:`occluded` defaults to ``intersect``.
    All methods are vectorised over a :class:`~rtcore.rays.Rays` batch. Rays
    that are not ``valid`` (zero, NaN or infinite components) always miss.
    """

    #: Name of the shape in scene files.
    kind: str = "shape"
    #: The fields of its scene-file entry besides ``kind``: ``(required, optional)``; None: the
    #: shape has no scene-file form (a class declaring its own ``kind`` and ``FIELDS`` is in :data:`KINDS`).
    FIELDS: tuple[tuple[str, ...], tuple[str, ...]] | None = None
    #: Optional fields that came with a later scene-file version: name -> the first version that has it.
    FIELDS_SINCE: dict[str, int] = {}
    #: The first scene-file version with this kind (a file holding it is written as that version at least).
    SINCE: int = 1
    #: What the kind is called in a message ("version 2 files have no instance arrays").
    PLURAL: str = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__ and cls.__dict__.get("FIELDS") is not None:
            other = KINDS.get(cls.kind)
            if other is not None and other.__qualname__ != cls.__qualname__:
                raise TypeError(f"shape kind {cls.kind!r} of {cls.__qualname__} is already {other.__qualname__}'s")
            KINDS[cls.kind] = cls

    # -- the scene file -------------------------------------------------------------------

    @classmethod
    def entry_fields(cls, version: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """``(required, optional)`` field names of the entry in a scene file of ``version``."""
        required, optional = cls.FIELDS
        return required, tuple(n for n in optional if cls.FIELDS_SINCE.get(n, 0) <= version)

    def to_entry(self, out) -> dict:
        """The scene-file entry's fields (without ``kind``), JSON-ready.

        ``out`` is the writer (:class:`rtcore.scenefile.shapes.EntryWriter`): ``out.array(name,
        array)`` stores an array in the ``.npz`` and returns the field's value, ``out.ref(shape)``
        the table index of a child shape, ``out.vector(a)`` a list of floats.
        """
        raise NotImplementedError

    @classmethod
    def from_entry(cls, f: dict, read) -> "Shape":
        """The shape of a scene-file entry whose fields ``f`` (name -> checked-JSON node, see
        :class:`rtcore.scenefile.checker.Node`) are those of :meth:`entry_fields`.

        ``read`` is the reader (:class:`rtcore.scenefile.shapes.EntryReader`): ``read.array(node,
        kind, shapes)`` an array inline or in the ``.npz``, ``read.shape(node)`` an earlier shape
        of the table, ``read.version`` the file's version. A ``ValueError`` or ``TypeError`` of the
        constructor becomes a one-line error naming the entry; ``node.fail(message)`` names a field.
        """
        raise NotImplementedError

    # -- explain --------------------------------------------------------------------------

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        """The explanation of one ray (``rays`` holds one) against this shape: a dict with
        ``kind``, the lecture's numbers, ``t`` (``inf`` for a miss) and ``outcome`` (a code of
        :data:`rtcore.explain.outcome.OUTCOMES`).

        ``ex`` is the explainer (:class:`rtcore.explain.shapes.Explainer`): ``ex.number(x)``,
        ``ex.vector(x)``, ``ex.ray_range(rays)``, ``ex.classify(roots, t, tmin, tmax)``,
        ``ex.first_failed(conditions)``, ``ex.slab(rays, lo, hi)`` and ``ex.shape(child, rays)``
        (a child's explanation). By default: the shape's ``t``, hit or missed.
        """
        t = ex.number(self.intersect(rays, options).t)
        return {"kind": self.kind, "t": t, "outcome": "hit" if math.isfinite(t) else "missed"}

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
