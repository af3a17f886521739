"""Recognise Blender's primitive meshes as rtcore's analytic shapes (bpy-free).

The exporter hands these functions a mesh in object space (vertices ``(V, 3)``,
triangles ``(F, 3)``) and puts the returned primitive under the object's
matrix. Recognition is strict: a mesh is a sphere, rectangle or box only when
its geometry says so up to float32 rounding, whatever its vertex order.

* UV sphere / icosphere: a closed mesh whose vertices all lie at one distance
  ``r`` from the centre of the sphere fitted through them (least squares) and whose faces hug that sphere (every
  face centroid farther than ``SPHERE_MIN_SAGITTA · r``, which rejects cubes,
  octahedra and the 12-vertex icosahedron), shaded smooth: a flat-shaded one stays
  a faceted mesh, as Cycles shades and writes it (each facet's own normal, in the
  Normal pass, DiffCol and the picture: a flat default UV sphere's normals are up to
  7.5 degrees from the sphere's, and 8% of its Principled DiffCol pixels off by more
  than 0.01 as a sphere, measured on bpy 5.3.1).
* Plane: two triangles over four vertices forming a parallelogram (Blender's
  plane is a rectangle; a sheared one is still one :class:`Rectangle`).
* Cube: a closed 12-triangle mesh over the 8 corners of an axis-aligned box,
  each triangle lying in one face of the box.

This module never imports bpy, so plain pytest tests it alone.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .core import rtcore
from .errors import ExportSkip

#: Relative tolerance (of the mesh's size) for "on the sphere", "coplanar",
#: "on the box face": float32 vertex coordinates are good to ~1e-7.
SHAPE_TOLERANCE = 1e-5
#: A face centroid must lie at least this fraction of the radius from the
#: centre for the mesh to count as a sphere (Blender's default icosphere,
#: 2 subdivisions, gives 0.94; the bare icosahedron 0.79, a cube 0.58).
SPHERE_MIN_SAGITTA = 0.9
#: Fewest vertices a recognised sphere has (the 2-subdivision icosphere has 42).
SPHERE_MIN_VERTICES = 24
#: Auto traces a sphere mesh as a sphere only where its facets' largest gap to the sphere
#: (:func:`sphere_deviation`) projects below this many pixels at the render's resolution
#: (:func:`facets_visible`): Cycles draws the facets, whatever the shading (measured: bp_coco's
#: three 2-subdivision icospheres, IoU 0.92 as spheres).
FACET_PIXELS = 0.5


def _as_arrays(vertices, faces) -> tuple[NDArray, NDArray]:
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return V, F


def is_closed(faces: NDArray) -> bool:
    """Whether every edge of the triangles ``(F, 3)`` is shared by exactly two of them."""
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(F):
        return False
    # Undirected edges as sorted vertex pairs, counted
    edges = np.concatenate((F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]))
    edges.sort(axis=1)
    _, counts = np.unique(edges[:, 0] * (int(F.max()) + 1) + edges[:, 1], return_counts=True)
    return bool((counts == 2).all())


def _size(V: NDArray) -> float:
    return float(np.max(V.max(axis=0) - V.min(axis=0))) if len(V) else 0.0


def match_sphere(vertices, faces, smooth: bool = True) -> tuple[NDArray, float] | None:
    """``(center (3,), radius)`` if the mesh is a UV sphere or icosphere, else None.

    ``smooth``: the mesh is shaded smooth (a flat-shaded one is never the sphere: Cycles
    shades its facets).
    """
    V, F = _as_arrays(vertices, faces)
    if not smooth or len(V) < SPHERE_MIN_VERTICES:
        return None
    # Least-squares sphere through the vertices: |P|² = 2 c·P + k
    scale = _size(V) or 1.0
    origin = V.mean(axis=0)
    P = (V - origin) / scale
    A = np.concatenate((2.0 * P, np.ones((len(P), 1))), axis=1)
    solution = np.linalg.lstsq(A, (P * P).sum(axis=1), rcond=None)[0]
    center = origin + solution[:3] * scale
    # Every vertex at one distance from the centre
    d = V - center
    dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
    radius = float(dist.max())
    if not radius > 0 or dist.min() < radius * (1.0 - SHAPE_TOLERANCE):
        return None
    # Faces hugging the sphere: centroids near the surface
    c = V[F].mean(axis=1) - center
    sagitta = np.sqrt(c[:, 0] ** 2 + c[:, 1] ** 2 + c[:, 2] ** 2) / radius
    if sagitta.min() < SPHERE_MIN_SAGITTA:
        return None
    # Last, the costlier checks: every vertex used, the surface closed
    if len(np.unique(F)) != len(V) or not is_closed(F):
        return None
    return center, radius


def facet_depth(V: NDArray, F: NDArray, center: NDArray) -> float:
    """The smallest distance from ``center`` to the plane of a triangle of ``(V, F)``."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    # Plane distance |n·(a − centre)| / |n| of every triangle
    n = np.cross(b - a, c - a)
    length = np.sqrt(n[:, 0] ** 2 + n[:, 1] ** 2 + n[:, 2] ** 2)
    d = a - center
    good = length > 0
    distance = np.abs(n[:, 0] * d[:, 0] + n[:, 1] * d[:, 1] + n[:, 2] * d[:, 2])[good] / length[good]
    return float(distance.min()) if len(distance) else 0.0


def sphere_deviation(vertices, faces, center) -> float:
    """The largest gap between a sphere mesh and its sphere: the radius (its vertices' largest
    distance to ``center``) less the nearest facet plane's distance (:func:`facet_depth`)."""
    V, F = _as_arrays(vertices, faces)
    d = V - np.asarray(center, dtype=np.float64)
    radius = float(np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2).max())
    return max(radius - facet_depth(V, F, np.asarray(center, dtype=np.float64)), 0.0)


def pixel_footprint(camera, point, distance: float) -> float:
    """The world size of one pixel at ``distance`` from ``camera`` (an :class:`rtcore.Camera` or
    :class:`rtcore.PanoramicCamera`) near ``point`` (3,): the plane's pixel pitch times the depth
    (a pinhole), the pitch (orthographic), a central pixel's angle times the distance (panoramic)."""
    if camera.panoramic:
        cx, cy = camera.width // 2, camera.height // 2
        rays = camera.rays(np.array([cx, cx + 1, cx]), np.array([cy, cy, cy + 1]))
        d = rays.directions
        step = max(float(np.arccos(np.clip(d[0] @ d[k], -1.0, 1.0))) for k in (1, 2))
        return step * distance
    pitch = min(camera.Wp / camera.width, camera.Hp / camera.height) / camera.ProjDist
    return pitch * camera.ProjDist if camera.orthographic else pitch * distance


def facets_visible(deviation: float, center, radius: float, camera) -> bool:
    """Whether a sphere mesh's largest ``deviation`` (world units) from the sphere of ``center``
    (3,) and ``radius`` projects to :data:`FACET_PIXELS` or more where the sphere comes nearest to
    ``camera``; a sphere around or behind the camera counts as near (its facets show)."""
    center = np.asarray(center, dtype=np.float64)
    if camera.panoramic:
        distance = float(np.linalg.norm(center - camera.Loc)) - radius
    else:
        distance = float((center - camera.Loc) @ camera.Dir) - radius
    near = camera.clip_start if camera.clip_start else 1e-6
    footprint = pixel_footprint(camera, center, max(distance, near))
    return bool(deviation >= FACET_PIXELS * footprint)


def match_rectangle(vertices, faces) -> tuple[NDArray, NDArray, NDArray] | None:
    """``(corner, edge_u, edge_v)`` (each (3,)) if the mesh is one parallelogram, else None."""
    V, F = _as_arrays(vertices, faces)
    if len(V) != 4 or len(F) != 2 or len(np.unique(F)) != 4:
        return None
    tol = SHAPE_TOLERANCE * _size(V)
    # The diagonal is the edge both triangles share; the other two vertices are corners
    shared = np.intersect1d(F[0], F[1])
    if len(shared) != 2:
        return None
    a, b = V[shared[0]], V[shared[1]]
    others = [k for k in range(4) if k not in shared]
    corner = V[others[0]]
    edge_u, edge_v = a - corner, b - corner
    opposite = V[others[1]]
    if np.abs(corner + edge_u + edge_v - opposite).max() > tol:
        return None
    # Two edges of non-zero length that are not parallel
    if np.linalg.norm(np.cross(edge_u, edge_v)) <= tol * tol:
        return None
    return corner, edge_u, edge_v


def match_box(vertices, faces) -> tuple[NDArray, NDArray] | None:
    """``(lo, hi)`` (each (3,)) if the mesh is an axis-aligned cube/box, else None."""
    V, F = _as_arrays(vertices, faces)
    if len(V) != 8 or len(F) != 12 or not is_closed(F):
        return None
    lo, hi = V.min(axis=0), V.max(axis=0)
    tol = SHAPE_TOLERANCE * _size(V)
    if not ((hi - lo) > tol).all():
        return None
    # Every vertex a corner, all eight corners present
    at_lo = np.abs(V - lo) <= tol
    at_hi = np.abs(V - hi) <= tol
    if not (at_lo ^ at_hi).all():
        return None
    codes = at_hi[:, 0] * 4 + at_hi[:, 1] * 2 + at_hi[:, 2]
    if len(np.unique(codes)) != 8:
        return None
    # Every triangle within one face of the box
    on_face = (at_lo[F].all(axis=1) | at_hi[F].all(axis=1)).any(axis=1)
    if not on_face.all():
        return None
    return lo, hi


def recognize(vertices, faces, smooth: bool = True) -> tuple[str, object] | None:
    """The analytic primitive a mesh is, in object space, or None.

    ``smooth``: every face is shaded smooth (a flat-shaded sphere mesh stays a mesh,
    see :func:`match_sphere`).

    Returns
    -------
    (kind, shape) or None
        ``kind`` is ``"sphere"``, ``"rectangle"`` or ``"box"`` and ``shape``
        the rtcore primitive.
    """
    found = match_sphere(vertices, faces, smooth)
    if found is not None:
        return "sphere", rtcore.Sphere(center=found[0], radius=found[1])
    found = match_rectangle(vertices, faces)
    if found is not None:
        return "rectangle", rtcore.Rectangle(*found)
    found = match_box(vertices, faces)
    if found is not None:
        return "box", rtcore.Box(*found)
    return None


def forced_primitive(kind: str, vertices, quadric=None):
    """The primitive a user chose in "rtcore primitive", in object space.

    ``SPHERE``: the sphere inscribed in the mesh's bounding box's largest
    extent (centre at the box centre); ``PLANE``: the object's infinite plane
    ``z = 0`` (inside below); ``BOX``: the mesh's bounding box; ``QUADRIC``:
    the ten coefficients ``quadric`` (A..J).

    Raises
    ------
    ExportSkip
        With a one-line reason when the primitive cannot be built from this
        mesh or these coefficients.
    """
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if kind == "PLANE":
        return rtcore.Plane(normal=(0.0, 0.0, 1.0), d=0.0)
    if kind == "QUADRIC":
        letters = rtcore.shapes.quadric.COEFFICIENTS
        if quadric is None or len(quadric) != len(letters):
            raise ExportSkip(f"quadric needs {len(letters)} coefficients {letters[0]}..{letters[-1]}")
        try:
            return rtcore.Quadric(*[float(q) for q in quadric])
        except ValueError as error:  # the constructor only checks the user's coefficients
            raise ExportSkip(str(error)) from None
    if not len(V):
        raise ExportSkip(f"{kind.lower()} from a mesh with no vertices")
    if not np.isfinite(V).all():
        raise ExportSkip(f"{kind.lower()} from a mesh whose vertex positions hold NaN or infinite values")
    lo, hi = V.min(axis=0), V.max(axis=0)
    if kind == "SPHERE":
        radius = float((hi - lo).max()) / 2.0
        if not radius > 0:
            raise ExportSkip("sphere from a mesh of zero size")
        return rtcore.Sphere(center=(lo + hi) / 2.0, radius=radius)
    if kind == "BOX":
        if not ((hi - lo) > 0).all():
            raise ExportSkip("box from a flat mesh (zero extent along an axis)")
        return rtcore.Box(lo, hi)
    raise ValueError(f"primitive {kind!r}: expected one of SPHERE, PLANE, BOX, QUADRIC")
