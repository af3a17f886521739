"""The scene: objects with names and pass indices, lights, materials, world.

:class:`Scene` answers the nearest-hit and any-hit queries over all its
objects. The top level of the acceleration (§15) works on whole objects: the
chosen structure, built over the objects' world boxes, hands each object only
the rays that meet its box; each object (a mesh, instance, CSG node, ...) then
uses its own bottom-level structure, shared by every instance of a mesh.
Instances of one shared shape are traced a group at a time, all their (ray,
instance) pairs in one batch (:mod:`rtcore.shapes.instances`); every other object in a
call of its own.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import accel, pixel_filter, stats, tolerances
from .shapes import instances
from .materials import Material  # noqa: F401  (a plain material: rtcore.Material)
from .rays import DEFAULT_OPTIONS, Hits, Rays, TraceOptions
from .shapes.base import Shape

LIGHT_KINDS = ("point", "sun", "spot", "area")
#: Which faces of an object the data passes see (:attr:`SceneObject.data_faces`)
DATA_FACES = ("both", "front", "back", "none")


@dataclass
class Light:
    """A light as Blender describes it.

    ``matrix`` is ``world_from_light`` (4, 4); the light shines along its −Z.
    ``size`` is the point/spot radius or the area light's size (``size_y`` for
    rectangles); ``spot_size`` the cone angle in radians; ``angle`` a sun's
    angular diameter (radians); ``soft_falloff`` Blender's Soft Falloff (a point
    or spot of some radius is then Cycles' facing disk, else a sphere);
    ``cast_shadow`` False: nothing blocks its light (Blender's Cast Shadow);
    ``visible_*``: the light object's ray visibility (path mode: seen by, and lighting
    through, camera, diffuse, glossy and transmission rays; :mod:`rtcore.lights`).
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
    visible_camera: bool = True
    visible_diffuse: bool = True
    visible_glossy: bool = True
    visible_transmission: bool = True

    def __post_init__(self):
        if self.kind not in LIGHT_KINDS:
            raise ValueError(f"light {self.name!r} kind {self.kind!r}: expected one of {', '.join(LIGHT_KINDS)}")
        self.matrix = np.asarray(self.matrix, dtype=np.float64)


@dataclass
class World:
    """Background colour and strength; with ``lights_surfaces`` it also lights
    the scene as Cycles' background light (trace mode; the exporter sets it).

    Path mode also reads ``texture`` (an :class:`rtcore.world.EnvironmentTexture`
    replacing the colour, None: uniform), ``film_transparent`` (Blender's Film >
    Transparent: the background seen by camera rays is left out and Combined's alpha
    is 0 there; else alpha is 1 everywhere, as Cycles), ``ao_distance`` (the AO
    pass's reach, Blender's world Ambient Occlusion distance), ``blur_glossy`` (the file's
    Filter Glossy, ``scene.cycles.blur_glossy``: :func:`rtcore.bsdf.sampling.blurred`; 0 off) and
    ``clamp_direct``, ``clamp_indirect`` (Cycles' Clamp Direct and Indirect,
    ``scene.cycles.sample_clamp_*``: each path contribution's channel sum at most three times
    the setting, :func:`rtcore.path.clamp_factor`; 0 off) and ``pixel_filter``, ``filter_width``
    (Film > Pixel Filter, ``scene.cycles.pixel_filter_type``/``filter_width``: where path mode's
    camera samples fall, :mod:`rtcore.pixel_filter`; default a box one pixel wide) and
    ``transparent_bounces`` (Light Paths > Max Bounces > Transparent,
    ``scene.cycles.transparent_max_bounces``: how many transparent surfaces a ray passes straight
    through, :func:`rtcore.see_through.surfaces`; default Cycles' 8)."""

    color: tuple = (0.05, 0.05, 0.05)
    strength: float = 1.0
    lights_surfaces: bool = False
    film_transparent: bool = False
    ao_distance: float = 10.0
    blur_glossy: float = 1.0
    clamp_direct: float = 0.0
    clamp_indirect: float = 0.0
    pixel_filter: str = "BOX"
    filter_width: float = 1.0
    transparent_bounces: int = 8
    texture: object = None

    def __post_init__(self):
        pixel_filter.check(self.pixel_filter, self.filter_width)
        bounces = self.transparent_bounces
        if isinstance(bounces, bool) or not isinstance(bounces, (int, float, np.integer)) or bounces != int(bounces) \
                or bounces < 0:
            raise ValueError(f"world transparent_bounces {bounces!r}: expected a non-negative integer")
        self.transparent_bounces = int(bounces)


@dataclass
class SceneObject:
    """One object of the scene: a shape, a name, a pass index, a material name, and
    optionally its :class:`rtcore.motion.Motion` to the neighbouring frames (None: static);
    ``color`` (RGBA) and ``random`` (in [0, 1)) are what an Object Info node reads
    (:class:`rtcore.procedural.ObjectInfo`).

    ``data_faces``: which of its faces Cycles' data passes (Depth, IndexOB, Normal, ...) see,
    while Combined and the colour passes draw them all (:mod:`rtcore.see_through`): ``"both"``;
    ``"front"`` or ``"back"`` (a single-sided material, transparent from the other side); ``"none"``
    (a surface whose opacity stays below the view layer's alpha threshold: it casts no shadow
    either, rtcore having no partial shadows, and most of its light passing)."""

    shape: Shape
    name: str
    index: int = 0
    material: str | None = None
    motion: object = None
    color: tuple = (1.0, 1.0, 1.0, 1.0)
    random: float = 0.0
    data_faces: str = "both"

    def __post_init__(self):
        if self.data_faces not in DATA_FACES:
            raise ValueError(f"object {self.name!r}: data_faces {self.data_faces!r}: expected one of "
                             f"{', '.join(DATA_FACES)}")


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
        #: Material name -> its shader graph (:mod:`rtcore.materials`; a plain one: ``rtcore.Material(...)``)
        self.materials: dict[str, object] = {}
        self.world = World()
        #: The previous and next frame's cameras for the Vector pass (None: the render's camera, still)
        self.cameras: tuple | None = None
        self._top: dict[str, object] = {}

    def add(self, shape: Shape, name: str | None = None, index: int = 0, material: str | None = None,
            data_faces: str = "both"):
        """Add an object and return its :class:`SceneObject`.

        ``index`` is the pass index written to the IndexOB pass (0 is the
        background's, as in Blender); ``data_faces``: which of its faces the data passes see
        (:attr:`SceneObject.data_faces`).
        """
        if not isinstance(shape, Shape):
            raise TypeError(f"scene.add: expected a Shape, got {type(shape).__name__}")
        if int(index) != index or index < 0:
            raise ValueError(f"object {name!r}: index must be a non-negative integer, got {index!r}")
        obj = SceneObject(shape, name or f"object{len(self.objects)}", int(index), material,
                          data_faces=data_faces)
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
        before its worker processes fork, so they inherit the structures.

        Raises
        ------
        ValueError
            For a structure name no structure is registered under (naming the known ones).
        """
        accel.check(options.accel)
        if options.accel != "none" and self.objects:
            self.top_level(options.accel)
            self._groups()
        for shape in walk(*(o.shape for o in self.objects), once=True):
            shape.prepare(options)

    # -- top level ---------------------------------------------------------------------

    def top_level(self, kind: str):
        """The top level over the objects' boxes, built once per ``kind``:
        ``(structure over bounded objects, their ids (B,), ids of unbounded objects (U,))``.

        With at most ``tolerances.TOP_LEVEL_DIRECT`` objects the "structure" is
        the tuple of the objects' widened boxes ``(lo, hi)``, tested one object
        at a time (:func:`rtcore.accel.boxes_met`), cheaper than any tree over
        so few; ``None`` when no object is bounded. Objects with an empty box
        (an empty mesh, a singular instance) are in neither list: no ray meets them."""
        if len(self.objects) <= tolerances.TOP_LEVEL_DIRECT:
            kind = "none"
        if kind not in self._top:
            boxes = np.array([o.shape.bounds() for o in self.objects]).reshape(-1, 2, 3)
            finite = np.isfinite(boxes).all(axis=(1, 2))
            empty = (boxes[:, 0] > boxes[:, 1]).any(axis=1)
            bounded = np.flatnonzero(finite & ~empty)
            unbounded = np.flatnonzero(~finite & ~empty)
            lo, hi = boxes[bounded, 0], boxes[bounded, 1]
            if kind == "none":
                structure = accel.widened_boxes(lo, hi)
            else:
                params = {"leaf_size": tolerances.TOP_LEVEL_LEAF_SIZE} if kind == "bvh" else {}
                structure = accel.build(kind, lo, hi, **params) if len(bounded) else None
            self._top[kind] = (structure, bounded, unbounded)
        return self._top[kind]

    def _groups(self) -> instances.Plan:
        """The objects traced as groups of instances of one shape (:mod:`rtcore.shapes.instances`)."""
        if "groups" not in self._top:
            self._top["groups"] = instances.plan([o.shape for o in self.objects])
        return self._top["groups"]

    def _pairs(self, rays: Rays, options: TraceOptions) -> tuple[NDArray, NDArray]:
        """``(object ids, ray ids)`` (P,) of every (object, valid ray) pair the top level
        hands out, sorted by object then ray (not for ``accel = "none"``)."""
        valid = np.flatnonzero(rays.valid)
        structure, bounded, unbounded = self.top_level(options.accel)
        pairs_obj = [np.repeat(unbounded, len(valid))]
        pairs_ray = [np.tile(valid, len(unbounded))]
        if isinstance(structure, tuple):
            # Few objects: each object's (widened) box against the rays, object by object
            box, ray = np.nonzero(accel.boxes_met(rays.subset(valid), *structure))
            pairs_obj.append(bounded[box])
            pairs_ray.append(valid[ray])
        elif structure is not None and len(valid):
            ray, item = structure.candidates(rays.subset(valid))
            pairs_obj.append(bounded[item])
            pairs_ray.append(valid[ray])
        obj_ids, ray_ids = np.concatenate(pairs_obj), np.concatenate(pairs_ray)
        order = np.lexsort((ray_ids, obj_ids))
        return obj_ids[order], ray_ids[order]

    def object_rays(self, rays: Rays, options: TraceOptions):
        """The top level's answer: which rays each object is handed.

        Parameters
        ----------
        rays : Rays
            N rays.
        options : TraceOptions
            ``options.accel`` picks the top level's structure.

        Yields
        ------
        k : int
            An object's position in :attr:`objects`, ascending (with ``accel = "none"``
            every object, else those whose box some ray meets).
        ids : (M,) int
            The ray ids that may hit object ``k``.
        """
        if options.accel == "none" or not len(self.objects):
            valid = np.flatnonzero(rays.valid)
            for k in range(len(self.objects)):
                yield k, valid
            return
        yield from _by_object(*self._pairs(rays, options))

    # -- queries ----------------------------------------------------------------------

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS, *, per_object: bool = False,
                  skip: NDArray | None = None) -> Hits:
        """Nearest hit over all objects (but those ``skip`` (K,) bool marks); ``Hits.obj`` is
        the object's position in :attr:`objects`. Equal ``t`` goes to the object added first.

        Instances of a shared shape are traced a group at a time
        (:mod:`rtcore.shapes.instances`); ``per_object=True`` traces every object on its own
        (the slow twin, same answers)."""
        best = Hits.miss(len(rays))
        for k, ids, group in self._parts(rays, options, per_object, skip):
            if group is None:
                self._intersect_object(k, rays, ids, best, options)
                continue
            members, slots = group
            _record_top_visits(rays, ids, members.shape)
            instances.nearest(members, rays, ids, slots, best, options)
        return best

    def _intersect_object(self, k: int, rays: Rays, ids: NDArray, best: Hits, options: TraceOptions) -> None:
        """Fold object ``k``'s nearest hits of rays ``ids`` into ``best`` (in place)."""
        if not len(ids):
            return
        _record_top_visits(rays, ids, self.objects[k].shape)
        # Cull by the closest hit so far
        sub = rays.subset(ids)
        sub.tmax = instances.cull_bound(sub.tmax, best.t[ids])
        hits = self.objects[k].shape.intersect(sub, options)
        closer = (hits.t < best.t[ids]) | ((hits.t == best.t[ids]) & (k < best.obj[ids]))
        if closer.any():
            hits.obj = np.full(len(ids), k, dtype=np.int64)
            best.assign(ids[closer], hits.subset(closer))

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS, *, per_object: bool = False,
                 skip: NDArray | None = None) -> NDArray:
        """(N,) bool: whether any object lies on each ray within ``(tmin, tmax)``
        (groups of instances traced at once unless ``per_object``, as :meth:`intersect`);
        the objects the data passes see through cast no shadow, or those ``skip`` (K,) bool marks
        when given."""
        blocked = np.zeros(len(rays), dtype=bool)
        shadowless = self.data_hidden() if skip is None else np.asarray(skip, bool)
        for k, ids, group in self._parts(rays, options, per_object, shadowless if shadowless.any() else None):
            if group is None:
                self._occluded_object(k, rays, ids, blocked, options)
            else:
                members, slots = group
                instances.any_hit(members, rays, ids, slots, blocked, options)
        return blocked

    def _parts(self, rays: Rays, options: TraceOptions, per_object: bool, skip: NDArray | None = None):
        """The work of one query: ``(object id, its ray ids, None)`` for every
        object traced on its own, ``(None, ray ids, (group, instance slots))`` for
        every group of instances of a shared shape traced at once (none when
        ``per_object``); the objects ``skip`` (K,) bool marks left out."""
        plan = self._groups()
        if per_object or options.accel == "none" or not plan.groups:
            for k, ids in self.object_rays(rays, options):
                if skip is None or not skip[k]:
                    yield k, ids, None
            return
        obj_ids, ray_ids = self._pairs(rays, options)
        if skip is not None:
            kept = ~skip[obj_ids]
            obj_ids, ray_ids = obj_ids[kept], ray_ids[kept]
        group = plan.group_of[obj_ids]
        alone = group < 0
        for k, ids in _by_object(obj_ids[alone], ray_ids[alone]):
            yield k, ids, None
        for g, pairs in _by_group(group, len(plan.groups)):
            yield None, ray_ids[pairs], (plan.groups[g], plan.slot[obj_ids[pairs]])

    def _occluded_object(self, k: int, rays: Rays, ids: NDArray, blocked: NDArray, options: TraceOptions) -> None:
        """Mark in ``blocked`` the rays ``ids`` object ``k`` blocks (in place)."""
        ids = ids[~blocked[ids]]
        if len(ids):
            blocked[ids] = self.objects[k].shape.occluded(rays.subset(ids), options)

    def data_hidden(self) -> NDArray:
        """(K,) bool: the objects the data passes see through everywhere (:attr:`SceneObject.data_faces`
        ``"none"``)."""
        return np.array([o.data_faces == "none" for o in self.objects], dtype=bool)

    def data_sides(self) -> tuple[NDArray, NDArray]:
        """``(front, back)`` (K,) bool each: whether the data passes see the objects' front and back faces."""
        faces = [o.data_faces for o in self.objects]
        return (np.array([f in ("both", "front") for f in faces], dtype=bool),
                np.array([f in ("both", "back") for f in faces], dtype=bool))

    def pass_index(self, obj: NDArray) -> NDArray:
        """(N,) int pass index of object ids ``obj`` (0 where ``obj = -1``)."""
        table = np.array([0] + [o.index for o in self.objects], dtype=np.int64)
        return table[np.asarray(obj) + 1]


def _by_object(obj_ids: NDArray, ray_ids: NDArray) -> Iterator[tuple[int, NDArray]]:
    """``(object id, its ray ids)`` of pairs sorted by object (P,), object by object."""
    if not len(obj_ids):
        return
    cuts = np.flatnonzero(np.diff(obj_ids)) + 1
    for k, rays_of_object in zip(obj_ids[np.r_[0, cuts]], np.split(ray_ids, cuts)):
        yield int(k), rays_of_object


def _by_group(group: NDArray, n_groups: int) -> Iterator[tuple[int, NDArray]]:
    """``(group, positions of its pairs)`` for every group with pairs (``group`` (P,), -1: none)."""
    order = np.argsort(group, kind="stable")
    counts = np.bincount(group + 1, minlength=n_groups + 1)
    ends = np.cumsum(counts)
    for g in range(n_groups):
        if counts[g + 1]:
            yield g, order[ends[g] : ends[g + 1]]


def _record_top_visits(rays: Rays, ids: NDArray, shape: Shape) -> None:
    """Statistics (when recorded): one top-level visit per (ray, object), one
    test per analytic primitive in the object's ``shape``."""
    if stats.active() is not None and rays.ids is not None:
        leaves = _analytic_leaves(shape)
        stats.record(rays.ids[ids], {"nodes": np.ones(len(ids), int), "tests": np.full(len(ids), leaves)})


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
