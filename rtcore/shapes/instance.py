"""Transformed objects (lecture §13): any shape under a 4×4 matrix.

Instead of moving the shape, the rays move: ``O' = M⁻¹·O``,
``D' = Normalize(M⁻¹·D)`` (linear part only). The shape is intersected in its own
space and the found ``t'`` goes back as ``t = t' / |M⁻¹·D|``; normals go back
with the inverse transpose. Non-uniform scale, shear and negative scale need
nothing more. A singular matrix (a zero scale) flattens the shape to nothing:
such an instance is never hit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions, dot, normalize
from .base import Shape
from ..validate import finite_array

#: Matrices whose condition number exceeds this are treated as singular.
SINGULAR_CONDITION = 1e14


class Instance(Shape):
    """``shape`` placed in the world by ``matrix`` (``world_from_object``).

    Parameters
    ----------
    shape : Shape
        Any shape, instance or CSG node; shared, never copied (every instance of
        a mesh shares its acceleration structure).
    matrix : (4, 4) array_like
        ``world_from_object``; the last row must be ``(0, 0, 0, 1)``.
    """

    kind = "instance"
    FIELDS = (("shape", "matrix"), ())

    def __init__(self, shape: Shape, matrix):
        M = finite_array(matrix, "instance matrix", (4, 4), "a 4x4 matrix")
        if not np.allclose(M[3], (0, 0, 0, 1)):
            raise ValueError("instance matrix: the last row must be (0, 0, 0, 1)")
        if not isinstance(shape, Shape):
            raise TypeError(f"instance shape: expected a Shape, got {type(shape).__name__}")
        self.shape = shape
        self.matrix = M
        self.world_from_object = M
        inverse, condition = affine_inverse(M[None])
        self.singular = not condition[0] < SINGULAR_CONDITION
        self.object_from_world = np.zeros((4, 4)) if self.singular else inverse[0]

    def children(self):
        return (self.shape,)

    def to_entry(self, out) -> dict:
        return {"shape": out.ref(self.shape), "matrix": out.vector(self.matrix)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Instance":
        shape = read.shape(f["shape"])
        matrix = f["matrix"].matrix(4, 4)
        if not np.allclose(matrix[3], (0, 0, 0, 1)):  # the tolerance of __init__
            f["matrix"].fail(f"the last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
        return cls(shape, matrix)

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        """§13: ``O' = M⁻¹·O``, ``D' = Normalize(M⁻¹·D)``, ``t = t' / |M⁻¹·D|``; the child on the moved ray."""
        out = {"kind": "instance", "singular": bool(self.singular)}
        if not self.singular:
            local, scale = self.to_object(rays)
            out.update(O_object=ex.vector(local.origins), D_object=ex.vector(local.directions),
                       scale=ex.number(scale), child=ex.shape(self.shape, local))
        out["t"] = ex.number(self.intersect(rays, options).t)
        out["outcome"] = "hit" if math.isfinite(out["t"]) else out.get("child", {}).get("outcome", "missed")
        return out

    # -- bounds ------------------------------------------------------------------------

    def bounds(self) -> NDArray:
        if self.singular:
            return np.array([[np.inf] * 3, [-np.inf] * 3])
        lo, hi = self.shape.bounds()
        if (lo > hi).any():  # nothing inside (an empty mesh, a singular instance)
            return np.array([[np.inf] * 3, [-np.inf] * 3])
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            return np.array([[-np.inf] * 3, [np.inf] * 3])
        # The eight corners of the object's box, to the world
        corners = np.stack(np.meshgrid(*zip(lo, hi), indexing="ij"), axis=-1).reshape(-1, 3)
        world = corners @ self.matrix[:3, :3].T + self.matrix[:3, 3]
        return np.stack((world.min(axis=0), world.max(axis=0)))

    # -- rays to object space and back -----------------------------------------------------

    def to_object(self, rays: Rays) -> tuple[Rays, NDArray]:
        """The rays in object space and the scale ``|M⁻¹·D|`` ``(N,)`` of each."""
        O, D, tmin, tmax, scale = rays_to_object(
            self.object_from_world, rays.origins, rays.directions, rays.tmin, rays.tmax)
        return Rays(O, D, tmin, tmax, rays.ids), scale

    def normals_to_world(self, n: NDArray) -> NDArray:
        """Object-space normals ``(..., 3)`` to unit world normals (inverse transpose)."""
        return normals_to_world(self.object_from_world, n)

    # -- queries ---------------------------------------------------------------------------

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        if self.singular:
            return Hits.miss(len(rays))
        local, scale = self.to_object(rays)
        hits = self.shape.intersect(local, options)
        with np.errstate(invalid="ignore"):
            hits.t = hits.t / scale
        hits.t[~np.isfinite(hits.t)] = np.inf
        hits.normal = self.normals_to_world(hits.normal)
        hits.shading_normal = self.normals_to_world(hits.shading_normal)
        return hits

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> NDArray:
        if self.singular:
            return np.zeros(len(rays), dtype=bool)
        local, _ = self.to_object(rays)
        return self.shape.occluded(local, options)

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        if self.singular:
            return Events.none(len(rays))
        local, scale = self.to_object(rays)
        events = self.shape.all_hits(local, options)
        with np.errstate(invalid="ignore"):
            events.t = events.t / scale[:, None]
        events.t[~np.isfinite(events.t)] = np.inf
        events.normal = self.normals_to_world(events.normal)
        return events

    def contains(self, points: NDArray) -> NDArray:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.singular:
            return np.zeros(len(points), dtype=bool)
        Minv = self.object_from_world
        with np.errstate(invalid="ignore", over="ignore"):
            local = np.stack([dot(points, Minv[i, :3]) + Minv[i, 3] for i in range(3)], axis=-1)
        return self.shape.contains(local)


# -- the transforms, for one matrix or one matrix per ray ----------------------------------


def affine_inverse(M: NDArray) -> tuple[NDArray, NDArray]:
    """Inverses of affine matrices by the adjugate, and their condition numbers.

    The one spelling for an :class:`Instance` and for :class:`rtcore.shapes.instances.InstanceArray`'s
    rows (the same bits for the same matrix), a few array operations for any number of them.

    Parameters
    ----------
    M : (G, 4, 4) float64
        ``world_from_object`` matrices (last rows ``(0, 0, 0, 1)``).

    Returns
    -------
    inverse : (G, 4, 4) float64
        ``[A⁻¹, -A⁻¹·t; 0, 1]`` of ``M = [A, t; 0, 1]`` (NaN or inf where ``A`` is singular).
    condition : (G,) float64
        ``‖A‖_F · ‖A⁻¹‖_F``, at least the 2-norm condition number of ``A`` and at most three
        times it (``inf`` or NaN for a singular ``A``).
    """
    A, t = M[:, :3, :3], M[:, :3, 3]
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 0], A[:, 1, 1], A[:, 1, 2]
    g, h, i = A[:, 2, 0], A[:, 2, 1], A[:, 2, 2]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # The adjugate (transposed cofactors) over the determinant
        adjugate = np.stack([e * i - f * h, c * h - b * i, b * f - c * e,
                             f * g - d * i, a * i - c * g, c * d - a * f,
                             d * h - e * g, b * g - a * h, a * e - b * d], axis=-1).reshape(-1, 3, 3)
        det = a * adjugate[:, 0, 0] + b * adjugate[:, 1, 0] + c * adjugate[:, 2, 0]
        A_inv = adjugate / det[:, None, None]
        inverse = np.zeros_like(M)
        inverse[:, :3, :3] = A_inv
        inverse[:, :3, 3] = -(A_inv[:, :, 0] * t[:, :1] + A_inv[:, :, 1] * t[:, 1:2] + A_inv[:, :, 2] * t[:, 2:])
        inverse[:, 3, 3] = 1.0
        condition = np.sqrt((A * A).sum(axis=(1, 2))) * np.sqrt((A_inv * A_inv).sum(axis=(1, 2)))
    return inverse, np.where(np.isfinite(condition), condition, np.inf)



def rays_to_object(Minv: NDArray, O: NDArray, D: NDArray, tmin: NDArray, tmax: NDArray):
    """Rays to object space: ``O' = M⁻¹·O``, ``D' = Normalize(M⁻¹·D)``, ``t' = t·|M⁻¹·D|``.

    The one spelling of the transform, for an :class:`Instance` (one matrix) and for a
    group of instances (:mod:`rtcore.shapes.instances`, one matrix per ray): component by
    component, so both give the same bits.

    Parameters
    ----------
    Minv : (4, 4) or (3, 4) or (N, 3, 4) or (N, 4, 4) float64
        ``object_from_world``, one for all rays or one per ray.
    O, D : (N, 3) float64
        Origins and directions.
    tmin, tmax : (N,) float64

    Returns
    -------
    O', D' : (N, 3) float64
    tmin', tmax', scale : (N,) float64
        ``scale = |M⁻¹·D|`` (NaN or inf for invalid rays, which then miss).
    """
    m = Minv[..., :3, :]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        # O' = M⁻¹·O and M⁻¹·D, component by component (inf·0 = NaN: an invalid ray)
        O_obj = np.stack([O[:, 0] * m[..., i, 0] + O[:, 1] * m[..., i, 1] + O[:, 2] * m[..., i, 2]
                          + m[..., i, 3] for i in range(3)], axis=-1)
        D_obj = np.stack([D[:, 0] * m[..., i, 0] + D[:, 1] * m[..., i, 1] + D[:, 2] * m[..., i, 2]
                          for i in range(3)], axis=-1)
        scale = np.sqrt(dot(D_obj, D_obj))
        D_unit = D_obj / scale[:, None]
        return O_obj, D_unit, tmin * scale, tmax * scale, scale


def normals_to_world(Minv: NDArray, n: NDArray) -> NDArray:
    """Object-space normals to unit world normals: ``Normalize((M⁻¹)ᵀ·n)``.

    Parameters
    ----------
    Minv : (4, 4) or (3, 4) or (N, 3, 4) float64
        ``object_from_world``, one for all normals or one per normal (then ``n`` is (N, 3)).
    n : (..., 3) float64

    Returns
    -------
    (..., 3) float64
    """
    m = Minv[..., :3, :3]
    # (M⁻¹)ᵀ·n: column i of M⁻¹ dotted with n
    return normalize(np.stack([n[..., 0] * m[..., 0, i] + n[..., 1] * m[..., 1, i] + n[..., 2] * m[..., 2, i]
                               for i in range(3)], axis=-1))
