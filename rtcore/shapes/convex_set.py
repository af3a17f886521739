"""Shapes made of many convex primitives behind one structure: the common half of
:class:`~rtcore.shapes.spheres.Spheres` (points) and :class:`~rtcore.shapes.curves.Curves` (strands).

Like :class:`~rtcore.shapes.mesh.Mesh` for triangles, a :class:`ConvexSet` holds its
primitives as arrays (never one Python object per primitive), builds an
acceleration structure over their boxes with :func:`rtcore.accel.build` (once per
kind, cached, built in :meth:`ConvexSet.prepare`) and answers every query in two
phases:

1. the structure runs a vectorised *pair test* over (ray, primitive) pairs;
2. only for the winning primitive of each ray, the normal and ``uv`` are made.

Each primitive is a convex solid, so a ray meets it in one span ``[near, far]``
(the two roots of its test). A subclass gives

* ``primitive_bounds()`` -> ``(lo, hi)``, each ``(P, 3)``;
* ``pair_spans(item, rays, options)`` -> ``(near, far)``, each ``(M,)``, NaN or
  ``near > far`` where the pair misses (``rays`` is a :class:`PairRays`);
* ``pair_nearest(item, rays, options)`` -> ``t`` ``(M,)`` in ``(tmin, tmax)``,
  ``inf`` for a miss (by default the first end of the span past ``tmin``);
* ``surface(points, prim, directions)`` -> outward unit normals ``(H, 3)`` and ``uv``
  ``(H, 2)`` at points hit along ``directions`` ``(H, 3)``;
* ``inside(points, prim)`` -> ``(H,)`` bool, the point lies in that primitive.

The solid is the union of the primitives: :meth:`ConvexSet.all_hits` lists the
entries and exits of the union (overlapping primitives merged), ``inside0`` says
whether the ray's start lies in any primitive, ``contains`` whether a point does.
``Hits.prim`` is the primitive's index.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions
from .base import in_range
from .primitive_set import PrimitiveSet


class PairRays:
    """The rays of ``M`` (ray, primitive) pairs, rows gathered by a structure.

    Read by the kernels as a :class:`~rtcore.rays.Rays` (``origins``, ``directions``
    ``(M, 3)``, ``tmin``, ``tmax`` ``(M,)``); every row is valid (the shape traces
    only valid rays), so ``valid`` is the scalar True.
    """

    __slots__ = ("origins", "directions", "tmin", "tmax")
    valid = True

    def __init__(self, origins, directions, tmin, tmax):
        self.origins, self.directions, self.tmin, self.tmax = origins, directions, tmin, tmax


class ConvexSet(PrimitiveSet):
    """Base of the shapes made of many convex primitives (see the module docstring)."""

    kind = "convex-set"

    # -- what a subclass gives ---------------------------------------------------------

    def __len__(self) -> int:
        raise NotImplementedError

    def primitive_count(self) -> int:
        return len(self)

    def pair_spans(self, item: NDArray, rays: PairRays, options: TraceOptions):
        raise NotImplementedError

    def surface(self, points: NDArray, prim: NDArray, directions: NDArray):
        raise NotImplementedError

    def inside(self, points: NDArray, prim: NDArray) -> NDArray:
        raise NotImplementedError

    def pair_nearest(self, item: NDArray, rays: PairRays, options: TraceOptions) -> NDArray:
        """(M,) the span's first end past ``tmin``, if before ``tmax``; ``inf`` otherwise."""
        near, far = self.pair_spans(item, rays, options)
        with np.errstate(invalid="ignore"):
            t = np.where(near > rays.tmin, near, far)
            return np.where(in_range(t, rays), t, np.inf)

    # -- the pair test ------------------------------------------------------------------

    def pair_test(self, options: TraceOptions, spans: bool = False):
        """A pair test for :mod:`rtcore.accel`: ``(t, 0, 0)`` of :meth:`pair_nearest`, or
        with ``spans`` ``(t, near, far)`` with ``t = far`` where ``far > tmin`` (every
        primitive the ray has not left yet, for :meth:`all_hits`)."""

        def kernel(item, rays):
            if not spans:
                t = self.pair_nearest(item, rays, options)
                return t, np.zeros(len(t)), np.zeros(len(t))
            near, far = self.pair_spans(item, rays, options)
            with np.errstate(invalid="ignore"):
                t = np.where(in_range(far, rays) & (near <= far), far, np.inf)
            return t, near, far

        def pair_test(ray_idx, item_idx, origins, directions, tmin, tmax):
            m = len(item_idx)
            t, u, v = np.empty(m), np.empty(m), np.empty(m)
            # Blocks of tolerances.PAIR_BLOCK pairs: the gathered primitives stay in cache
            block = tolerances.PAIR_BLOCK
            for start in range(0, m, block):
                sl = slice(start, start + block)
                rays = PairRays(origins[sl], directions[sl], tmin[sl], tmax[sl])
                t[sl], u[sl], v[sl] = kernel(item_idx[sl], rays)
            return t, u, v

        return pair_test

    # -- queries -----------------------------------------------------------------------------

    def _query(self, query: str, rays: Rays, options: TraceOptions, spans: bool = False):
        """The structure's ``query`` (``"nearest"``, ``"any"``, ``"all"``) with this shape's
        pair test (:meth:`PrimitiveSet._structure_query`)."""
        return self._structure_query(query, rays, options, self.pair_test(options, spans))

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        hits = Hits.miss(len(rays))
        valid, sub = self._valid_rays(rays)
        if sub is None:
            return hits
        # Phase 1: t and primitive of the nearest hit
        t, prim, _, _ = self._query("nearest", sub, options)
        found = prim >= 0
        rows = np.flatnonzero(valid)[found]
        t, prim = t[found], prim[found]
        # Phase 2: normals and uv of the winners only
        with np.errstate(invalid="ignore", over="ignore"):
            points = sub.origins[found] + sub.directions[found] * t[:, None]
        normal, uv = self.surface(points, prim, sub.directions[found])
        hits.t[rows] = t
        hits.prim[rows] = prim
        hits.normal[rows] = normal
        hits.uv[rows] = uv
        hits.obj[rows] = 0
        return hits

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> NDArray:
        hit = np.zeros(len(rays), dtype=bool)
        valid, sub = self._valid_rays(rays)
        if sub is not None:
            hit[valid] = self._query("any", sub, options)
        return hit

    def union_events(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS):
        """The union's crossings along the whole of each ray past ``tmin`` (``tmax`` ignored).

        Returns
        -------
        ray, t, step, prim : (E,)
            Sorted by ray then ``t`` (:func:`union_crossings`), ``ray`` indexing ``rays``.
        depth0 : (N,) int
            Primitives holding each ray's start.
        """
        n = len(rays)
        valid, sub = self._valid_rays(rays)
        if sub is None:
            empty = np.zeros(0, dtype=np.int64)
            return empty, np.zeros(0), empty, empty, np.zeros(n, dtype=np.int64)
        whole = Rays(sub.origins, sub.directions, sub.tmin, np.inf, sub.ids)
        ray, prim, _, near, far = self._query("all", whole, options, spans=True)
        ray = np.flatnonzero(valid)[ray]
        # Primitives holding the start (near <= tmin < far) and the union's depth there
        holds_start = near <= rays.tmin[ray]
        depth0 = np.bincount(ray[holds_start], minlength=n)
        return (*union_crossings(ray, prim, near, far, holds_start, depth0), depth0)

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        n = len(rays)
        ray, t, step, prim, depth0 = self.union_events(rays, options)
        keep = t < rays.tmax[ray]
        ray, t, step, prim = ray[keep], t[keep], step[keep], prim[keep]
        if len(ray) == 0:
            return Events.none(n, depth0 > 0)
        with np.errstate(invalid="ignore", over="ignore"):
            normal, uv = self.surface(rays.origins[ray] + rays.directions[ray] * t[:, None], prim,
                                      rays.directions[ray])
        return Events.from_crossings(n, ray, t, step > 0, normal, prim, uv, depth0 > 0)

    def contains(self, points: NDArray) -> NDArray:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        inside = np.zeros(len(points), dtype=bool)
        if len(self) == 0 or not len(points):
            return inside
        # Candidate primitives: those whose box a ray from the point meets
        rays = Rays(points, np.broadcast_to([1.0, 0.0, 0.0], points.shape), tmin=0.0)
        ray, item = self.structure(DEFAULT_OPTIONS.accel).candidates(rays)
        held = self.inside(points[ray], item)
        inside[ray[held]] = True
        return inside


def union_crossings(ray, prim, near, far, holds_start, depth0):
    """The crossings of the union of primitives from the spans of its (ray, primitive) pairs.

    Parameters
    ----------
    ray, prim : (H,) int
        Pairs whose span ends past the start (``far > tmin``).
    near, far : (H,) float64
        The spans.
    holds_start : (H,) bool
        ``near <= tmin``: the primitive holds the ray's start (no entry crossing).
    depth0 : (N,) int
        Primitives holding each ray's start.

    Returns
    -------
    ray, t, step, prim : (E,)
        Crossings of the union sorted by ray then ``t``; ``step`` +1 entering, -1 leaving.
        An exit and an entry at one ``t`` (touching primitives) cancel.
    """
    # Every span's entry (+1, unless it holds the start) and exit (-1)
    enters = ~holds_start
    ev_ray = np.concatenate((ray[enters], ray))
    ev_t = np.concatenate((near[enters], far))
    ev_step = np.concatenate((np.ones(int(enters.sum()), np.int64), -np.ones(len(ray), np.int64)))
    ev_prim = np.concatenate((prim[enters], prim))
    # Sorted by ray, t, entries before exits at one t, then primitive
    order = np.lexsort((ev_prim, -ev_step, ev_t, ev_ray))
    ev_ray, ev_t, ev_step, ev_prim = ev_ray[order], ev_t[order], ev_step[order], ev_prim[order]
    # Depth of the union after each event: depth at the start plus the ray's running sum
    running = np.cumsum(ev_step)
    first = np.searchsorted(ev_ray, ev_ray, side="left")
    depth_after = depth0[ev_ray] + running - (running[first] - ev_step[first])
    depth_before = depth_after - ev_step
    # The union is crossed where its depth leaves or reaches zero
    crossing = ((ev_step > 0) & (depth_before == 0)) | ((ev_step < 0) & (depth_after == 0))
    return ev_ray[crossing], ev_t[crossing], ev_step[crossing], ev_prim[crossing]
