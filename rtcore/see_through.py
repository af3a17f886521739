"""What a camera ray sees through transparent surfaces, as Cycles' film writes it.

A camera ray that meets a surface with a Transparent closure goes on straight
through it (Cycles' transparent bounce: the same ray, its ``tmin`` moved past the
hit, ``integrate_surface_bsdf_bssrdf_bounce``), up to the file's Transparent bounces
(:func:`surfaces`; ``path_state_next``: the surface reached after the last one is not shaded).
Two kinds of pass are written along that path (``film/data_passes.h``):

- the colour passes (DiffCol, GlossCol, TransCol) at every surface on it, each
  times the path's throughput, which every surface multiplies by its transparency:
  a surface of opacity ``a`` adds ``a ×`` its colours, what is behind it
  ``(1 − a) ×`` its own (:func:`colour_passes`);
- the data passes (Depth, IndexOB, Normal, ...) at the first surface whose opacity
  reaches the view layer's alpha threshold. The add-on cuts each surface there;
  the parts below it are objects whose
  :attr:`~rtcore.scene.SceneObject.data_faces` is ``"none"``, and a single-sided material's
  object sees one side only (``"front"``, ``"back"``): the data passes look past those faces
  (:func:`data_hits`) and Combined draws them (a single-sided material's graph makes its other
  side transparent).

Each has a slow twin the tests compare ray for ray, a ray at a time: :func:`data_hits_per_ray`
and :func:`colour_passes_per_ray`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .rays import Hits, Rays, TraceOptions
from .scene import Scene

#: Cycles' default Transparent bounces (Light Paths > Max Bounces > Transparent)
TRANSPARENT_BOUNCES = 8
#: The colour passes summed along the path, by their key in :func:`rtcore.shade.closure_colors`
COLOURS = ("diffuse", "glossy", "transmission")
#: How far past a hit (relative to its distance) the ray goes on, as Cycles' ``intersection_t_offset``
T_OFFSET = 1e-9


def beyond(rays: Rays, t: NDArray) -> Rays:
    """``rays`` going on straight past their hits at ``t`` (N,): the same origins and directions
    (so ``t`` stays the distance from the camera), ``tmin`` just past ``t``."""
    tmin = np.maximum(rays.tmin, t + np.maximum(np.abs(t) * T_OFFSET, 1e-12))
    return Rays(rays.origins, rays.directions, tmin, rays.tmax, rays.ids)


def surfaces(world) -> int:
    """How many surfaces along a camera ray Cycles shades (its passes written) at most: the
    world's ``transparent_bounces`` (the file's Transparent bounces, default
    :data:`TRANSPARENT_BOUNCES`), at least one. A ray that passes through the last of them is
    ended at the next surface (``PATH_RAY_TERMINATE_ON_NEXT_SURFACE``); with a limit of 0 the
    first pass already sets that (Cycles compares the count after the pass), as with 1."""
    return max(int(getattr(world, "transparent_bounces", TRANSPARENT_BOUNCES)), 1)


# -- the data passes ---------------------------------------------------------------------


def hides_any(scene: Scene) -> bool:
    """Whether the data passes see through some faces of the scene (:attr:`SceneObject.data_faces`)."""
    return any(o.data_faces != "both" for o in scene.objects)


def unseen(scene: Scene, rays: Rays, hits: Hits) -> NDArray:
    """(N,) bool: the ``hits`` of ``rays`` on faces the data passes see through (an object's
    :attr:`~rtcore.scene.SceneObject.data_faces`: which side, by its geometric normal)."""
    front, back = scene.data_sides()
    k = np.maximum(hits.obj, 0)
    backfacing = np.einsum("ij,ij->i", hits.normal, rays.directions) > 0
    return hits.hit & np.where(backfacing, ~back[k], ~front[k])


def data_hits(scene: Scene, rays: Rays, hits: Hits, options: TraceOptions,
              bounces: int | None = None) -> Hits:
    """The hits the data passes see: ``hits`` (the nearest, of ``rays``) where it is on faces they
    see, else the next hit along the ray past the faces they see through (of the first ``bounces``
    surfaces; the last of them when all are such faces, as Cycles writes the last surface it
    shades; ``bounces`` default :func:`surfaces`). Only the rays that met such faces are traced
    again; ``hits`` itself when none did."""
    bounces = surfaces(scene.world) if bounces is None else bounces
    rows = np.flatnonzero(unseen(scene, rays, hits)) if hides_any(scene) else np.zeros(0, np.int64)
    if not len(rows):
        return hits
    out = hits.subset(np.arange(len(hits.t)))
    for _ in range(bounces - 1):  # a loop over the surfaces passed
        sub = beyond(rays.subset(rows), out.t[rows])
        found = scene.intersect(sub, options)
        out.assign(rows, found)
        rows = rows[unseen(scene, sub, found)]
        if not len(rows):
            break
    return out


def data_intersect(scene: Scene, rays: Rays, options: TraceOptions) -> Hits:
    """The hits the data passes see along ``rays``: :func:`data_hits` of their nearest."""
    return data_hits(scene, rays, scene.intersect(rays, options), options)


def data_hits_per_ray(scene: Scene, rays: Rays, options: TraceOptions, bounces: int | None = None) -> Hits:
    """The slow twin of :func:`data_hits`: one ray at a time, surface after surface."""
    bounces = surfaces(scene.world) if bounces is None else bounces
    out = Hits.miss(len(rays))
    for i in range(len(rays)):  # the obvious loop, for tests over a few rays
        ray = rays.subset(np.array([i]))
        for _ in range(bounces):
            hit = scene.intersect(ray, options)
            out.assign(np.array([i]), hit)
            if not unseen(scene, ray, hit)[0]:
                break
            ray = beyond(ray, hit.t)
    return out


# -- the colour passes -------------------------------------------------------------------


def colour_passes(scene: Scene, rays: Rays, hits: Hits, options: TraceOptions,
                  bounces: int | None = None) -> dict[str, NDArray]:
    """The colour passes of camera ``rays`` (N) whose nearest hits are ``hits``: each of
    :data:`COLOURS` (N, 3), summed over the surfaces of the straight path through transparent
    closures (:func:`rtcore.shade.closure_colors` at each, times the transparency of those before
    it), at most ``bounces`` surfaces (default :func:`surfaces`). Only the rays some transparency
    lets on are traced on."""
    from .shade import closure_colors

    bounces = surfaces(scene.world) if bounces is None else bounces
    n = len(rays)
    out = {name: np.zeros((n, 3)) for name in COLOURS}
    rows, throughput = np.arange(n), np.ones((n, 3))
    for surface in range(bounces):  # a loop over the surfaces along the paths
        hit = np.flatnonzero(hits.hit)
        rows, throughput, rays, hits = rows[hit], throughput[hit], rays.subset(hit), hits.subset(hit)
        if not len(rows):
            break
        found = closure_colors(scene, hits, rays.directions)
        for name in COLOURS:
            out[name][rows] += throughput * found[name]
        # The rays their surface lets through go on, carrying its transparency
        throughput = throughput * found["transparent"]
        on = np.flatnonzero(throughput.max(axis=1) > 0)
        if not len(on) or surface == bounces - 1:
            break
        rows, throughput, rays = rows[on], throughput[on], beyond(rays.subset(on), hits.t[on])
        hits = scene.intersect(rays, options)
    return out


def colour_passes_per_ray(scene: Scene, rays: Rays, options: TraceOptions,
                          bounces: int | None = None) -> dict[str, NDArray]:
    """The slow twin of :func:`colour_passes`: one ray at a time, surface after surface."""
    from .shade import closure_colors

    bounces = surfaces(scene.world) if bounces is None else bounces
    out = {name: np.zeros((len(rays), 3)) for name in COLOURS}
    for i in range(len(rays)):  # the obvious loop, for tests over a few rays
        ray, throughput = rays.subset(np.array([i])), np.ones(3)
        for _ in range(bounces):
            hit = scene.intersect(ray, options)
            if not hit.hit[0]:
                break
            found = closure_colors(scene, hit, ray.directions)
            for name in COLOURS:
                out[name][i] += throughput * found[name][0]
            throughput = throughput * found["transparent"][0]
            if throughput.max() <= 0:
                break
            ray = beyond(ray, hit.t)
    return out


# -- shadows -----------------------------------------------------------------------------


def shadow_casters(scene: Scene) -> NDArray:
    """(K,) bool: the objects whose material may let a shadow ray through
    (:func:`rtcore.materials.may_be_transparent`, Cycles' ``SD_HAS_TRANSPARENT_SHADOW``)."""
    from .materials import may_be_transparent

    graphs = scene.materials
    return np.array([o.material in graphs and may_be_transparent(graphs[o.material]) for o in scene.objects],
                    dtype=bool)


def shadow_transmission(scene: Scene, rays: Rays, options: TraceOptions, transparency, limit: int,
                        casters: NDArray | None = None) -> NDArray:
    """(N, 3) what of a light's light reaches the origins of shadow ``rays`` (N), as Cycles' transparent
    shadows (``integrate_transparent_shadow``): 0 where an object whose material lets nothing through
    is on the ray, else the product of the transparencies of the surfaces on it (``transparency(hits,
    directions) -> (m, 3)``: the Transparent closures' weight there, seen by a shadow ray), 0 past
    ``limit`` of them (Cycles' ``integrate_shadow_max_transparent_hits``). The opaque objects are one
    any-hit query; only the rays they leave open meet the others, nearest first (``casters``:
    :func:`shadow_casters` if already known)."""
    see = shadow_casters(scene) if casters is None else casters
    out = np.ones((len(rays), 3))
    blocked = scene.occluded(rays, options, skip=see)
    out[blocked] = 0.0
    rows = np.flatnonzero(~blocked) if see.any() else np.zeros(0, np.int64)
    sub = rays.subset(rows)
    for passed in range(limit + 1):  # a loop over the surfaces along the rays
        hits = scene.intersect(sub, options, skip=~see)
        hit = np.flatnonzero(hits.hit)
        rows, sub, hits = rows[hit], sub.subset(hit), hits.subset(hit)
        if not len(rows):
            break
        if passed == limit:  # more transparent surfaces than Cycles passes: the shadow is whole
            out[rows] = 0.0
            break
        out[rows] *= transparency(hits, sub.directions)
        on = np.flatnonzero(out[rows].max(axis=1) > 0)
        rows, sub = rows[on], beyond(sub.subset(on), hits.t[on])
    return out


def shadow_transmission_per_ray(scene: Scene, rays: Rays, options: TraceOptions, transparency,
                                limit: int) -> NDArray:
    """The slow twin of :func:`shadow_transmission`: one ray at a time, every surface along it nearest
    first, each object's material deciding (opaque: the shadow is whole)."""
    see = shadow_casters(scene)
    out = np.ones((len(rays), 3))
    for i in range(len(rays)):  # the obvious loop, for tests over a few rays
        ray = rays.subset(np.array([i]))
        for passed in range(limit + 1):
            hit = scene.intersect(ray, options)
            if not hit.hit[0]:
                break
            if not see[hit.obj[0]] or passed == limit:
                out[i] = 0.0
                break
            out[i] *= transparency(hit, ray.directions)[0]
            if out[i].max() <= 0:
                break
            ray = beyond(ray, hit.t)
    return out
