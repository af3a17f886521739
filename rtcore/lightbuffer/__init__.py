"""Shadow rays to a point or spot light through a light buffer (Haines and Greenberg 1986).

Around the light, a cube of six grids (the faces ``±x, ±y, ±z`` of the directions from the
light, gnomonic coordinates ``u, v`` in ``[-1, 1]``): each cell lists the triangles seen
through it, sorted by their least distance from the light. A shadow ray from a point towards
the light crosses only the cell of that point's direction (up to a margin that bounds how
far its segment strays from the line through the light), and only the triangles of the
cell nearer the light than its origin can block it. Each ray falls in one class,
counted in :data:`CLASSES`: *empty* (nothing nearer the light in its cell: lit, no test),
*covered* (a triangle covers its whole cell nearer the light than its origin: blocked, no test,
:mod:`~rtcore.lightbuffer.cover`) or *mixed* (its cell's list, in rounds).

Exact by contract: a pair is decided in the world by the triangle's edge planes through the
light (:mod:`~rtcore.lightbuffer.edges`) where the verdict is sure by a margin, else by the
selected triangle test (``options.triangle``, ``options.threshold``) on the very rays the
traversal gives the mesh (:func:`rtcore.itembuffer.exact.tested`); the candidates hold every
triangle whose test could hit the ray. Objects other than meshes (analytic shapes,
curves, CSG) answer by their own ``occluded``. So :func:`occluded` is
:meth:`Scene.occluded <rtcore.scene.Scene.occluded>` ray for ray (``tests/test_light_buffer.py``).

A sun's shadow rays go through one orthographic grid across its direction
(:mod:`~rtcore.lightbuffer.sun`).

``shadow_rays`` (:class:`rtcore.rays.TraceOptions`, ``--shadow-rays``, the add-on's Shadow Rays):
``"light-buffer"``, ``"traverse"``, or ``"auto"`` (the light buffer when its estimated pairs per
ray are few and its rays do not stray far from the light).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import Rays, TraceOptions
from . import cover, edges, pairs, sun
from .grid import Buffer, build, cells_of, ray_cells
from .kept import gathered, kept

__all__ = ["Buffer", "CHOSEN", "CLASSES", "Plan", "build", "occluded", "ray_cells", "shadowed"]

EPS = np.finfo(np.float64).eps
_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")


#: What cast each light's shadow rays so far (for reports): choice -> count of calls.
CHOSEN = {"light-buffer": 0, "traverse": 0}
#: Shadow rays the light buffer answered so far, by class: no test (``empty``, ``covered``),
#: its cell's list (``mixed``), other shapes' own test or the traversal (``other``).
CLASSES = {"empty": 0, "covered": 0, "mixed": 0, "other": 0}


def shadowed(scene, rays: Rays, options: TraceOptions, light, traverse=None) -> NDArray:
    """(N,) bool: :meth:`Scene.occluded` of shadow ``rays`` towards ``light`` (a
    :class:`rtcore.scene.Light`), through the light buffer for a point or spot light (the
    orthographic grid of :mod:`~rtcore.lightbuffer.sun` for a sun) when ``options.shadow_rays``
    is ``"light-buffer"``, or ``"auto"`` and its estimated pairs per ray are at most
    :data:`rtcore.tolerances.LIGHT_BUFFER_MAX_PAIRS`; else by the traversal: ``traverse(rays,
    options)`` (default ``scene.occluded``; trace mode defers these rays to one call for all lights)."""
    way, kind = options.shadow_rays, getattr(light, "kind", None)
    traverse = scene.occluded if traverse is None else traverse
    if scene.data_hidden().any():  # objects that cast no shadow (SceneObject.data_faces "none"): the traversal skips them
        way = "traverse"
    if kind == "sun" and way != "traverse" and len(rays):
        with np.errstate(**_QUIET):
            blocked = sun.shadowed(scene, rays, options, light, way)
        if blocked is not None:
            CHOSEN["light-buffer"] += 1
            return blocked
    if kind not in ("point", "spot") or way == "traverse" or not len(rays):
        CHOSEN["traverse"] += 1
        return traverse(rays, options)
    point = np.asarray(light.matrix, dtype=np.float64)[:3, 3]
    with np.errstate(**_QUIET):
        plan = Plan.of(scene, rays, point, auto=way == "auto")
        if way == "auto" and plan.pairs_per_ray > tolerances.LIGHT_BUFFER_MAX_PAIRS:
            CHOSEN["traverse"] += 1
            return traverse(rays, options)
        CHOSEN["light-buffer"] += 1
        return occluded(scene, rays, options, point, plan)


@dataclass
class Plan:
    """The light buffer of one query: its rays' lines and cells, the buffer, the work estimate.

    ``pairs_per_ray``: the listed triangles a ray of a cell not covered meets, on average over
    the valid rays (the triangles near the light included)."""

    batches: list
    others: list
    ids: NDArray
    delta: NDArray
    ahead: tuple
    buffer: Buffer | None
    pairs_per_ray: float
    cell: NDArray | None = None
    distance: NDArray | None = None
    rel: NDArray | None = None

    @classmethod
    def of(cls, scene, rays: Rays, light_point: NDArray, auto: bool = False) -> "Plan":
        """Gather the items, measure the valid rays' lines and build the buffer (mesh triangles),
        or take the one kept from an earlier query of this scene and light (built for rays
        that strayed as far or farther: its margins hold for these); examine the rays' cells
        for a covering triangle. ``auto``: no buffer when the rays stray so far (a soft light's
        samples) that most of their segments would lie within its near distance (``pairs_per_ray``
        is then inf)."""
        ids = np.flatnonzero(rays.valid)
        batches, others = gathered(scene)
        rel = rays.origins[ids] - light_point  # (the origins relative to the light, (R, 3))
        delta, ahead, distance = _lines(rays, ids, rel)
        if not len(ids) or not batches:
            return cls(batches, others, ids, delta, ahead, None, 0.0)
        if auto and _too_stray(batches, delta, ahead[0]):
            return cls(batches, others, ids, delta, ahead, None, np.inf)
        buffer = _kept(scene, batches, light_point, float(delta.max()))
        cell = cells_of(rel, buffer.n)
        cover.examine(buffer, cell)
        listed = buffer.start[cell + 1] - buffer.start[cell]
        per_ray = float(np.where(buffer.cover[cell] >= 0, 0, listed).mean() + len(buffer.near_tri))
        return cls(batches, others, ids, delta, ahead, buffer, per_ray, cell, distance, rel)


def _too_stray(batches, delta: NDArray, s_near: NDArray) -> bool:
    """Whether a buffer for rays straying ``delta`` (R,) would test every ray against the
    triangles near the light: its near distance (:func:`rtcore.lightbuffer.grid.build`, for twice
    the largest stray) beyond half the rays' median distance to the light; or would hold more
    triangles than ``LIGHT_BUFFER_AUTO_TRIANGLES`` (its memory: ~400 bytes a triangle)."""
    T = sum(len(b.mesh.faces) * len(b.objects) for b in batches)
    if T > tolerances.LIGHT_BUFFER_AUTO_TRIANGLES:
        return True
    n = np.clip(3.0 * np.sqrt(T), 4, tolerances.LIGHT_BUFFER_MAX_CELLS)
    return bool(24.0 * float(delta.max()) * n > 0.5 * float(np.median(s_near)))


#: Light buffers kept between queries: id(scene) -> (weak reference, {light point: (objects'
#: shapes, stray, buffer)}); a buffer is made for twice the stray its first rays needed.
_KEPT: dict = {}


def _kept(scene, batches, light_point: NDArray, stray: float) -> Buffer:
    """The buffer of ``scene``'s mesh triangles around ``light_point`` for rays straying up to
    ``stray``: kept from an earlier query when the objects' shapes are the same ones."""
    return kept(_KEPT, scene, light_point, stray, lambda made: build(batches, light_point, made))


def occluded(scene, rays: Rays, options: TraceOptions, light_point: NDArray, plan: Plan | None = None) -> NDArray:
    """(N,) bool: whether anything lies on each ray within ``(tmin, tmax)`` (as
    :meth:`Scene.occluded`), the mesh triangles through a light buffer around ``light_point`` (3,)
    (``plan``: made by :meth:`Plan.of` for these rays, or made here).

    Any rays are answered exactly; rays not aimed at the light (whose segments reach beyond it
    by more than the buffer's near distance) go to the traversal."""
    light_point = np.asarray(light_point, dtype=np.float64)
    with np.errstate(**_QUIET):
        plan = plan or Plan.of(scene, rays, light_point)
        blocked = np.zeros(len(rays), dtype=bool)
        if plan.buffer is not None:
            _through_buffer(scene, rays, options, light_point, plan, blocked)
        for other in plan.others:  # (the other shapes, on the rays the meshes left open)
            ids = plan.ids[~blocked[plan.ids]]
            if len(ids):
                blocked[ids] = scene.objects[other.object].shape.occluded(rays.subset(ids), options)
    return blocked


def _through_buffer(scene, rays: Rays, options, light_point: NDArray, plan: Plan, blocked: NDArray) -> None:
    """Mark in ``blocked`` plan's valid rays that a mesh triangle blocks: the ones not aimed at
    the light by the traversal, the others by their class."""
    buffer, (s_near, s_end) = plan.buffer, plan.ahead
    # Aimed: what lies beyond the line's nearest point to the light stays within `near` of it
    reach = np.sqrt(np.maximum(buffer.near**2 - plan.delta**2, 0.0))
    aimed = ~blocked[plan.ids] & (s_near > 0) & (s_end - s_near <= 0.5 * reach)
    if len(buffer.near_tri) > tolerances.LIGHT_BUFFER_MAX_NEAR:  # (rays straying far: a soft light)
        aimed[:] = False
    wild = plan.ids[~aimed & ~blocked[plan.ids]]
    CLASSES["other"] += int(len(plan.ids) - aimed.sum())
    if len(wild):
        blocked[wild] = scene.occluded(rays.subset(wild), options)
    keep = np.flatnonzero(aimed)
    ids, cell, distance = plan.ids[keep], plan.cell[keep], plan.distance[keep]
    table = edges.ray_table(rays, ids, plan.rel[keep], plan.delta[keep])
    threshold = options.threshold if options.triangle == "lecture" else None
    sure = cover.covered(buffer, cell, (s_near[keep], s_end[keep]), plan.delta[keep], table[:, edges.R_TMIN],
                         table[:, edges.R_LEN], threshold)
    blocked[ids[sure]] = True
    empty = (buffer.start[cell + 1] == buffer.start[cell]) & ~sure
    CLASSES["covered"] += int(sure.sum())
    CLASSES["empty"] += int(empty.sum())
    CLASSES["mixed"] += int(len(ids) - sure.sum() - empty.sum())
    mixed = np.flatnonzero(~sure)
    pairs.test_mixed(plan.batches, buffer, rays, ids[mixed], cell[mixed], distance[mixed] * (1 + 1e-9) + 1e-12,
                     table[mixed], options, blocked)


def _lines(rays: Rays, ids: NDArray, rel: NDArray):
    """``(delta, (s_near, s_end), distance)`` (R,) of rays ``ids`` (origins ``rel`` (R, 3) relative
    to the light): each line's distance from the light (an upper bound), the distances along it
    from the origin to its nearest point to the light and to the segment's end, and the origin's
    distance from the light."""
    ax, ay, az = -rel[:, 0], -rel[:, 1], -rel[:, 2]
    dx, dy, dz = (rays.directions[ids, k] for k in range(3))
    with np.errstate(**_QUIET):
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        cx, cy, cz = ay * dz - az * dy, az * dx - ax * dz, ax * dy - ay * dx  # away × D
        size = np.sqrt(ax * ax + ay * ay + az * az)
        delta = np.sqrt(cx * cx + cy * cy + cz * cz) / length * (1 + 1e-12) + 8 * EPS * size
        s_near = (ax * dx + ay * dy + az * dz) / length
        s_end = rays.tmax[ids] * length
    return np.nan_to_num(delta, nan=np.inf), (s_near, s_end), size
