"""The scene: objects with names and pass indices, lights, materials, world.

:class:`Scene` answers the nearest-hit and any-hit queries over all its
objects. The top level of the acceleration (§15) works on whole objects: the
chosen structure, built over the objects' world boxes, hands each object only
the rays that meet its box; each object (a mesh, instance, CSG node, ...) then
uses its own bottom-level structure, shared by every instance of a mesh.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import accel, stats, tolerances
from .rays import DEFAULT_OPTIONS, Hits, Rays, TraceOptions
from .shapes.base import Shape

LIGHT_KINDS = ("point", "sun", "spot", "area")


@dataclass
class Material:
    """The Principled BSDF inputs rtcore keeps (for shading to come)."""

    base_color: tuple = (0.8, 0.8, 0.8)
    metallic: float = 0.0
    roughness: float = 0.5
    transmission: float = 0.0
    ior: float = 1.45
    emission: tuple = (0.0, 0.0, 0.0)
    emission_strength: float = 0.0


@dataclass
class Light:
    """A light as Blender describes it.

    ``matrix`` is ``world_from_light`` (4, 4); the light shines along its −Z.
    ``size`` is the point/spot radius or the area light's size (``size_y`` for
    rectangles); ``spot_size`` the cone angle in radians; ``angle`` a sun's
    angular diameter (radians); ``soft_falloff`` Blender's Soft Falloff (a point
    or spot of some radius is then Cycles' facing disk, else a sphere);
    ``cast_shadow`` False: nothing blocks its light (Blender's Cast Shadow).
    See :mod:`rtcore.lights` for Cycles' units.
    """

    kind: str
    name: str = ""
    color: tuple = (1.0, 1.0, 1.0)
    energy: float = 10.0
    matrix: NDArray = field(default_factory=lambda: np.eye(4))
    size: float = 0.0
    size_y: float = 0.0
    shape: str = "SQUARE"
    spot_size: float = np.pi / 4
    spot_blend: float = 0.15
    angle: float = 0.0
    soft_falloff: bool = True
    cast_shadow: bool = True

    def __post_init__(self):
        if self.kind not in LIGHT_KINDS:
            raise ValueError(f"light {self.name!r} kind {self.kind!r}: expected one of {', '.join(LIGHT_KINDS)}")
        self.matrix = np.asarray(self.matrix, dtype=np.float64)


@dataclass
class World:
    """Background colour and strength; with ``lights_surfaces`` it also lights
    the scene as Cycles' background light (trace mode; the exporter sets it)."""

    color: tuple = (0.05, 0.05, 0.05)
    strength: float = 1.0
    lights_surfaces: bool = False


@dataclass
class SceneObject:
    """One object of the scene: a shape, a name, a pass index, a material name."""

    shape: Shape
    name: str
    index: int = 0
    material: str | None = None


class Scene:
    """A collection of objects, lights and materials.

    Examples
    --------
    >>> scene = Scene()
    >>> scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1)
    """

    def __init__(self):
        self.objects: list[SceneObject] = []
        self.lights: list[Light] = []
        self.materials: dict[str, Material] = {}
        #: Material name -> node graph (rtcore.materials) used instead of its plain inputs
        self.shaders: dict[str, object] = {}
        self.world = World()
        self._top: dict[str, object] = {}

    def add(self, shape: Shape, name: str | None = None, index: int = 0, material: str | None = None):
        """Add an object and return its :class:`SceneObject`.

        ``index`` is the pass index written to the IndexOB pass (0 is the
        background's, as in Blender).
        """
        if not isinstance(shape, Shape):
            raise TypeError(f"scene.add: expected a Shape, got {type(shape).__name__}")
        if int(index) != index or index < 0:
            raise ValueError(f"object {name!r}: index must be a non-negative integer, got {index!r}")
        obj = SceneObject(shape, name or f"object{len(self.objects)}", int(index), material)
        self.objects.append(obj)
        self._top.clear()
        return obj

    def __len__(self) -> int:
        return len(self.objects)

    def bounds(self) -> NDArray:
        """(2, 3) box around every object (``±inf`` if one is unbounded)."""
        if not self.objects:
            return np.zeros((2, 3))
        boxes = np.array([o.shape.bounds() for o in self.objects])
        return np.stack((boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)))

    def prepare(self, options: TraceOptions = DEFAULT_OPTIONS) -> None:
        """Build every acceleration structure ``options`` needs now, rather than
        lazily on first use: the top level, then :meth:`Shape.prepare
        <rtcore.shapes.base.Shape.prepare>` of every shape once (a mesh shared by
        several instances builds once). :func:`rtcore.render.render` calls it
        before its worker processes fork, so they inherit the structures."""
        if options.accel != "none" and self.objects:
            self._top_level(options.accel)
        for shape in walk(*(o.shape for o in self.objects), once=True):
            shape.prepare(options)

    # -- top level ---------------------------------------------------------------------

    def _top_level(self, kind: str):
        """(structure over bounded objects, their ids, ids of unbounded objects).

        With at most ``tolerances.TOP_LEVEL_DIRECT`` objects the "structure" is
        the tuple of the objects' widened boxes ``(lo, hi)``, tested one object
        at a time (:func:`rtcore.accel.boxes_met`), cheaper than any tree over
        so few; ``None`` when no object is bounded."""
        if len(self.objects) <= tolerances.TOP_LEVEL_DIRECT:
            kind = "none"
        if kind not in self._top:
            boxes = np.array([o.shape.bounds() for o in self.objects]).reshape(-1, 2, 3)
            finite = np.isfinite(boxes).all(axis=(1, 2))
            empty = finite & (boxes[:, 0] > boxes[:, 1]).any(axis=1)
            bounded = np.flatnonzero(finite & ~empty)
            unbounded = np.flatnonzero(~finite)
            lo, hi = boxes[bounded, 0], boxes[bounded, 1]
            if kind == "none":
                structure = accel.widened_boxes(lo, hi)
            else:
                structure = accel.build(kind, lo, hi) if len(bounded) else None
            self._top[kind] = (structure, bounded, unbounded)
        return self._top[kind]

    def _object_rays(self, rays: Rays, options: TraceOptions):
        """Yield ``(object id, ray ids)`` for every object and the rays that may hit it,
        in ascending object order."""
        valid = np.flatnonzero(rays.valid)
        if options.accel == "none" or not len(self.objects):
            for k in range(len(self.objects)):
                yield k, valid
            return
        structure, bounded, unbounded = self._top_level(options.accel)
        if isinstance(structure, tuple):
            # Few objects: each object's (widened) box against the rays, object by object
            meets = accel.boxes_met(rays.subset(valid), *structure)
            slot = {int(k): j for j, k in enumerate(bounded)}
            everywhere = set(unbounded.tolist())
            for k in range(len(self.objects)):
                if k in slot:
                    yield k, valid[meets[slot[k]]]
                elif k in everywhere:
                    yield k, valid
            return
        pairs_ray = [np.repeat(valid, len(unbounded))]
        pairs_obj = [np.tile(unbounded, len(valid))]
        if structure is not None and len(valid):
            ray_idx, item = structure.candidates(rays.subset(valid))
            pairs_ray.append(valid[ray_idx])
            pairs_obj.append(bounded[item])
        ray_ids = np.concatenate(pairs_ray)
        obj_ids = np.concatenate(pairs_obj)
        # Group the (ray, object) pairs by object
        order = np.lexsort((ray_ids, obj_ids))
        ray_ids, obj_ids = ray_ids[order], obj_ids[order]
        cuts = np.flatnonzero(np.diff(obj_ids)) + 1
        for rays_of_object, k in zip(np.split(ray_ids, cuts), obj_ids[np.r_[0, cuts]] if len(obj_ids) else []):
            yield int(k), rays_of_object

    # -- queries ----------------------------------------------------------------------

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        """Nearest hit over all objects; ``Hits.obj`` is the object's position in
        :attr:`objects`. Equal ``t`` goes to the object added first."""
        best = Hits.miss(len(rays))
        counting = stats.active() is not None and rays.ids is not None
        for k, ids in self._object_rays(rays, options):
            if not len(ids):
                continue
            if counting:
                # One top-level visit per (ray, object), one test per analytic primitive in it
                leaves = _analytic_leaves(self.objects[k].shape)
                stats.record(rays.ids[ids], {"nodes": np.ones(len(ids), int), "tests": np.full(len(ids), leaves)})
            # Cull by the closest hit so far
            sub = rays.subset(ids)
            sub.tmax = np.minimum(sub.tmax, best.t[ids])
            hits = self.objects[k].shape.intersect(sub, options)
            closer = hits.t < best.t[ids]
            if closer.any():
                hits.obj = np.full(len(ids), k, dtype=np.int64)
                best.assign(ids[closer], hits.subset(closer))
        return best

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> NDArray:
        """(N,) bool: whether any object lies on each ray within ``(tmin, tmax)``."""
        blocked = np.zeros(len(rays), dtype=bool)
        for k, ids in self._object_rays(rays, options):
            ids = ids[~blocked[ids]]
            if len(ids):
                blocked[ids] = self.objects[k].shape.occluded(rays.subset(ids), options)
        return blocked

    def pass_index(self, obj: NDArray) -> NDArray:
        """(N,) int pass index of object ids ``obj`` (0 where ``obj = -1``)."""
        table = np.array([0] + [o.index for o in self.objects], dtype=np.int64)
        return table[np.asarray(obj) + 1]


def _analytic_leaves(shape: Shape) -> int:
    """Number of analytic primitives (not meshes, which count their own tests) in a shape tree."""
    return sum(1 for s in walk(shape) if not s.children() and s.kind != "mesh")


def walk(*roots: Shape, once: bool = False, children_first: bool = False) -> Iterator[Shape]:
    """Every shape of the trees under ``roots``, through instances and CSG nodes.

    The one walker over shape trees (scene preparation, statistics, scene files,
    the headless comparison).

    Parameters
    ----------
    *roots : Shape
        Trees to walk, in order (a scene's ``o.shape for o in scene.objects``).
    once : bool
        Yield a shape reached several times (a mesh under several instances)
        only the first time, and do not walk its children again.
    children_first : bool
        Post-order (children before their parent, as a file that refers back
        needs) instead of pre-order (a shape before its children).

    Yields
    ------
    Shape
        Depth first, children in the order of :meth:`Shape.children`.

    Examples
    --------
    >>> triangles = sum(len(s.faces) for s in walk(shape) if s.kind == "mesh")
    """
    seen: set[int] = set()
    # Stack of (shape, its children already pushed): no recursion, any depth
    stack = [(shape, False) for shape in reversed(roots)]
    while stack:
        shape, expanded = stack.pop()
        if expanded:
            yield shape
            continue
        if once:
            if id(shape) in seen:
                continue
            seen.add(id(shape))
        if children_first:
            stack.append((shape, True))
        else:
            yield shape
        stack.extend((child, False) for child in reversed(shape.children()))
