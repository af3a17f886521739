"""Emitting meshes as lights: path mode's next-event estimation of Emission materials, as Cycles' mesh lights.

An object whose material emits (an Emission shader, a Principled BSDF's emission, through
Mix and Add Shaders) lights the scene not only where BSDF rays happen to hit it: path mode
(:mod:`rtcore.path`) samples a point on it at every shaded point, as Cycles samples its
emitting triangles (``kernel/light/triangle.h``), and weighs the two ways of finding its
light by the power heuristic.

- Which objects: those whose graph is constant (no image or colour attribute: the emission
  is the same at every point of the object) and emits at some angle, and whose shape is a
  triangle mesh, placed by instance matrices (the export's objects). Others (a textured
  emission, an emitting sphere primitive) are still found by BSDF rays, in full.
- Sampling: a triangle with probability proportional to its world-space area times its
  emission's mean (the object's power), then a point uniform on it; the density per unit
  solid angle at the shaded point is ``p_triangle / area · t² / |cos θ_l|``. Both sides emit,
  as Cycles' Emission closure does.
- Radiance: the closures' emission at the sampled point seen from the shaded point (the
  material's graph at that view cosine, so that a Principled coat darkens it as on a hit).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import materials
from .rays import Hits, cross, dot
from .scene import Scene

_CACHE: "weakref.WeakKeyDictionary[Scene, tuple]" = weakref.WeakKeyDictionary()


@dataclass
class MeshLights:
    """The scene's emitting triangles, ``T`` of them, in world space.

    Attributes
    ----------
    v0, e1, e2 : (T, 3) a corner and the two edges from it
    normal : (T, 3) unit geometric normals
    area : (T,)
    obj : (T,) the object each triangle belongs to (its position in ``scene.objects``)
    chance : (T,) the probability of drawing each triangle; ``cdf`` (T,) their running sum
    start : (K,) per object of the scene, the row of its first triangle, -1 if not sampled
    graphs : dict object -> its material graph
    """

    v0: NDArray
    e1: NDArray
    e2: NDArray
    normal: NDArray
    area: NDArray
    obj: NDArray
    chance: NDArray
    cdf: NDArray
    start: NDArray
    graphs: dict

    def sample(self, P: NDArray, rand: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """One point on the emitters for each shaded point ``P`` (n, 3) from uniform ``rand`` (n, 3).

        Returns
        -------
        L : (n, 3) unit directions to the points
        distance : (n,)
        pdf : (n,) per unit solid angle at ``P`` (0 where the point is seen edge-on or is ``P``)
        row : (n,) the triangles drawn
        """
        row = np.minimum(np.searchsorted(self.cdf, rand[:, 0] * self.cdf[-1], side="right"), len(self.cdf) - 1)
        # Uniform on the triangle: barycentrics from the square root of one number
        su = np.sqrt(rand[:, 1])
        X = (self.v0[row] + self.e1[row] * (su * (1.0 - rand[:, 2]))[:, None]
             + self.e2[row] * (su * rand[:, 2])[:, None])
        to = X - P
        distance = np.sqrt(dot(to, to))
        with np.errstate(divide="ignore", invalid="ignore"):
            L = to / distance[:, None]
            cos_l = np.abs(dot(self.normal[row], L))
            pdf = self.chance[row] / self.area[row] * distance**2 / cos_l
        ok = (distance > 0) & (cos_l > 0) & np.isfinite(pdf)
        return np.where(ok[:, None], L, 0.0), distance, np.where(ok, pdf, 0.0), row

    def pdf(self, origins: NDArray, directions: NDArray, hits: Hits) -> NDArray:
        """(n,) the density of :meth:`sample` drawing the hits of rays ``origins + t·directions``
        (unit), per unit solid angle at the origins; 0 where the hit object is not sampled."""
        start = np.where(hits.obj >= 0, self.start[np.maximum(hits.obj, 0)], -1)
        sampled = (start >= 0) & (hits.prim >= 0)
        row = np.where(sampled, start + np.maximum(hits.prim, 0), 0)
        row = np.minimum(row, len(self.area) - 1)
        sampled &= self.obj[row] == hits.obj
        cos_l = np.abs(dot(self.normal[row], directions))
        with np.errstate(divide="ignore", invalid="ignore"):
            pdf = self.chance[row] / self.area[row] * hits.t**2 / cos_l
        return np.where(sampled & (cos_l > 0) & np.isfinite(pdf), pdf, 0.0)

    def radiance(self, row: NDArray, L: NDArray) -> NDArray:
        """(n, 3) the emission of triangles ``row`` (n,) seen along ``L`` (n, 3, towards them)."""
        from .bsdf import graph

        out = np.zeros((len(row), 3))
        cos_e = -dot(self.normal[row], L)
        for k in np.unique(self.obj[row]):  # a loop over emitting objects
            rows = np.flatnonzero(self.obj[row] == k)
            found = graph.closures(self.graphs[k], materials.HitContext(len(rows)),
                                   np.clip(np.abs(cos_e[rows]), 1e-6, 1.0), cos_e[rows] < 0)
            out[rows] = found.emission
        return out


def of(scene: Scene) -> MeshLights | None:
    """The scene's :class:`MeshLights` (None when nothing is sampled), built once while its
    objects and materials stay the same."""
    key = ([id(o.shape) for o in scene.objects], [o.material for o in scene.objects],
           [(name, id(g)) for name, g in scene.materials.items()])
    cached = _CACHE.get(scene)
    if cached is not None and cached[0] == key:
        return cached[1]
    found = _build(scene)
    _CACHE[scene] = (key, found)
    return found


def _build(scene: Scene) -> MeshLights | None:
    from .bsdf import graph
    from .shade import constant_surfaces

    graphs, of_object, _, varying = constant_surfaces(scene)
    parts, graph_of, start = [], {}, np.full(len(scene.objects), -1, np.int64)
    rows = 0
    for k, obj in enumerate(scene.objects):  # a loop over objects
        if k in varying:
            continue
        g = graphs[of_object[k]]
        emission = graph.closures(g, materials.HitContext(2), np.array([1.0, 0.5]), np.zeros(2, bool)).emission
        if not np.max(emission, initial=0.0) > 0:
            continue
        corners = world_triangles(obj.shape)
        if corners is None or not len(corners):
            continue
        parts.append((k, corners, float(emission.mean())))
        graph_of[k], start[k] = g, rows
        rows += len(corners)
    if not parts:
        return None
    corners = np.concatenate([c for _, c, _ in parts])
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    n = cross(e1, e2)
    twice = np.sqrt(dot(n, n))
    area = twice / 2
    power = area * np.concatenate([np.full(len(c), p) for _, c, p in parts])
    if not power.sum() > 0:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        normal = np.where(twice[:, None] > 0, n / twice[:, None], 0.0)
    chance = power / power.sum()
    obj = np.concatenate([np.full(len(c), k) for k, c, _ in parts])
    return MeshLights(corners[:, 0], e1, e2, normal, area, obj, chance, np.cumsum(chance), start, graph_of)


def world_triangles(shape, matrix: NDArray | None = None) -> NDArray | None:
    """(F, 3 corners, 3) the world-space triangles of a mesh under instance matrices, in face
    order (so that a hit's ``prim`` is its row); None for any other shape."""
    M = np.eye(4) if matrix is None else matrix
    if shape.kind == "instance":
        return None if shape.singular else world_triangles(shape.shape, M @ shape.matrix)
    if shape.kind != "mesh":
        return None
    vertices = np.asarray(shape.vertices, np.float64) @ M[:3, :3].T + M[:3, 3]
    return vertices[np.asarray(shape.faces)]
