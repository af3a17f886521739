"""Pixels where a ray meets two coincident faces of one object with different normals (no bpy).

A mesh may hold the same surface twice: an n-gon and the quads over it (Godot's "living_room":
a 16-corner wall face whose corners leave its plane by a bevel, its flat normal 0.3° off the
quads' that cover the same triangles). Which of the two faces a ray reports is each engine's
tie-break, so IndexOB and Depth agree there and the Normal pass holds one face's normal or the
other's. compare does not count such a pixel against the flat-face normal limit when rtcore's
other face there is the one Cycles shows: its normal within :data:`.metrics.NORMAL_LIMIT_DEG`
of Cycles', at the same depth.
"""

from __future__ import annotations

import numpy as np

from .metrics import NORMAL_LIMIT_DEG

#: Relative distance within which the other face's hit is the same point (float32 vertices: 1e-7).
SAME_POINT = 1e-6
#: Pixels looked at again by :func:`coincident_faces` at most (more: none is).
MAX_CHECKS = 4096
#: Triangles hit on those pixels looked at at most, each a query of its mesh without it (more: none is).
MAX_TRIANGLES = 64


def coincident_faces(scene, camera, cy, pixels, options) -> np.ndarray:
    """(H, W) bool: the pixels of ``pixels`` (H, W) where the triangle mesh rtcore hit, without
    its faces of the normal rtcore shows there (the hit triangle's, and its neighbours' in the
    same plane), meets the ray at the same point (:data:`SAME_POINT`) with Cycles' normal
    (``cy.normal``, within :data:`.metrics.NORMAL_LIMIT_DEG`): coincident faces, a tie."""
    from rtcore import Instance, Mesh, see_through

    out = np.zeros(pixels.shape, dtype=bool)
    ys, xs = np.nonzero(pixels)
    if not len(ys) or len(ys) > MAX_CHECKS:
        return out
    rays = camera.rays(xs, ys)
    hits = see_through.data_intersect(scene, rays, options)  # as the data passes see
    pairs = np.unique(np.stack((hits.obj, hits.prim), axis=1)[hits.hit], axis=0)
    if len(pairs) > MAX_TRIANGLES:
        return out
    # One query per (object, triangle) hit: the object's mesh without the faces of its normal
    for obj, prim in pairs.tolist():
        shape, matrix = scene.objects[obj].shape, np.eye(4)
        if shape.kind == "instance":
            shape, matrix = shape.shape, shape.matrix
        if shape.kind != "mesh" or len(shape.faces) < 2:
            continue
        own = shape.normals.mean(axis=1) if shape.normals is not None and shape.normals.ndim == 3 \
            else shape.face_normals
        keep = ~(_angle_deg(own, np.broadcast_to(own[prim], own.shape)) <= NORMAL_LIMIT_DEG)
        keep[prim] = False
        if not keep.any():
            continue
        normals = shape.normals[keep] if shape.normals is not None and shape.normals.ndim == 3 else shape.normals
        others = Instance(Mesh(shape.vertices, shape.faces[keep], normals=normals, smooth=shape.smooth), matrix)
        rows = np.flatnonzero(hits.hit & (hits.obj == obj) & (hits.prim == prim))
        found = others.intersect(rays.subset(rows), options)
        with np.errstate(invalid="ignore"):
            same = found.hit & (np.abs(found.t - hits.t[rows]) <= SAME_POINT * hits.t[rows])
        agree = same & (_angle_deg(found.shading_normal, cy.normal[ys[rows], xs[rows]]) <= NORMAL_LIMIT_DEG)
        out[ys[rows[agree]], xs[rows[agree]]] = True
    return out


def _angle_deg(a, b) -> np.ndarray:
    """(N,) degrees between the rows of ``a`` and ``b`` (N, 3); NaN where one is zero."""
    with np.errstate(invalid="ignore", divide="ignore"):
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        return np.degrees(np.arctan2(cross, (a * b).sum(axis=1)))
