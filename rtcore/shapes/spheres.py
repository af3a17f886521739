"""Many spheres as one shape (a point cloud, as Cycles renders it: each point a sphere of its radius).

The pair test is the lecture's sphere test of :mod:`rtcore.shapes.sphere` itself
(§7 algebraic or §8 geometric, by ``TraceOptions.sphere``), run on the gathered
centres and radii of ``M`` (ray, sphere) pairs at once: a ray gets from
:class:`Spheres` the ``t``, normal and ``uv`` it would get from a scene of
separate :class:`~rtcore.shapes.sphere.Sphere` objects, to the last bit, with
``Hits.prim`` the point's index instead of the object's. The structure over the
spheres' boxes, the queries and the union's crossings are
:class:`~rtcore.shapes.convex_set.ConvexSet`'s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rays import TraceOptions, dot, normalize
from .convex_set import ConvexSet, PairRays
from .sphere import (
    sphere_nearest_algebraic,
    sphere_nearest_geometric,
    sphere_roots_algebraic,
    sphere_roots_geometric,
    spherical_uv,
)


def point_array(value, label: str, shape_tail: tuple, *, positive: bool = False, zero: bool = False) -> NDArray:
    """``value`` as a read-only float64 array ``(N,) + shape_tail``, finite (and > 0 if
    ``positive``, or >= 0 with ``zero`` too).

    Raises ``ValueError`` naming ``label`` (``"Spheres radii"``) otherwise.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: expected numbers") from None
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = "(N" + "".join(f", {s}" for s in shape_tail) + ")"
        raise ValueError(f"{label}: expected shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{label}: holds NaN or infinite values")
    if positive and arr.size and not ((arr >= 0) if zero else (arr > 0)).all():
        what = "non-negative" if zero else "positive"
        raise ValueError(f"{label}: expected {what} values, got minimum {arr.min()!r}")
    arr.setflags(write=False)
    return arr


class Spheres(ConvexSet):
    """``N`` spheres, sphere ``i`` of centre ``centers[i]`` and radius ``radii[i]``; the solid
    is their union.

    Parameters
    ----------
    centers : (N, 3) array_like
    radii : (N,) array_like or float
        Positive; one number gives every sphere that radius.
    """

    kind = "spheres"
    FIELDS = (("centers", "radii"), ())

    def __init__(self, centers, radii):
        super().__init__()
        self.centers = point_array(centers, "Spheres centers", (3,))
        r = np.asarray(radii, dtype=np.float64) if np.ndim(radii) else np.full(len(self.centers), float(radii))
        self.radii = point_array(r, "Spheres radii", (), positive=True)
        if len(self.radii) != len(self.centers):
            raise ValueError(f"Spheres radii: {len(self.radii)} radii for {len(self.centers)} centers")

    def to_entry(self, out) -> dict:
        return {"centers": out.array("centers", self.centers), "radii": out.array("radii", self.radii)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Spheres":
        centers = read.array(f["centers"], "float", ((None, 3),))
        return cls(centers, read.array(f["radii"], "float", ((len(centers),),)))

    def __len__(self) -> int:
        return len(self.centers)

    def __repr__(self) -> str:
        return f"Spheres({len(self)} spheres)"

    def primitive_bounds(self):
        r = self.radii[:, None]
        return self.centers - r, self.centers + r

    # -- the pair test: the lecture's sphere kernels on gathered spheres ------------------

    def pair_nearest(self, item: NDArray, rays: PairRays, options: TraceOptions) -> NDArray:
        C = np.take(self.centers, item, axis=0)
        R = np.take(self.radii, item)
        if options.sphere == "geometric":
            return sphere_nearest_geometric(rays, C, R)
        return sphere_nearest_algebraic(rays, C, R)

    def pair_spans(self, item: NDArray, rays: PairRays, options: TraceOptions):
        C = np.take(self.centers, item, axis=0)
        R = np.take(self.radii, item)
        with np.errstate(invalid="ignore", over="ignore"):
            if options.sphere == "geometric":
                _, _, near, far = sphere_roots_geometric(rays.origins, rays.directions, C, R)
            else:
                near, far = sphere_roots_algebraic(rays.origins, rays.directions, C, R)
        return near, far

    # -- surface ------------------------------------------------------------------------

    def surface(self, points: NDArray, prim: NDArray, directions: NDArray | None = None):
        """Outward unit normals ``(H, 3)`` and ``uv`` ``(H, 2)`` at ``points`` (H, 3) on spheres ``prim``,
        as :class:`~rtcore.shapes.sphere.Sphere` makes them (``directions`` unused)."""
        with np.errstate(invalid="ignore", over="ignore"):
            # (P - C) / R is unit only if P lies exactly on the sphere: normalise it
            normal = normalize(points - np.take(self.centers, prim, axis=0))
        return normal, spherical_uv(normal)

    def inside(self, points: NDArray, prim: NDArray) -> NDArray:
        with np.errstate(invalid="ignore", over="ignore"):
            PC = points - np.take(self.centers, prim, axis=0)
            R = np.take(self.radii, prim)
            return dot(PC, PC) < R * R
